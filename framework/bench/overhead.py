"""Loop overhead (`--overhead`): where a real training run's wall time goes at one update per
env step."""
from __future__ import annotations

import contextlib
import os
import tempfile
import time

import torch

from framework.bench.build import compose_cfg, row_overrides
from framework.bench.machine import torch_threads
from framework.bench.settings import BenchSettings, parse_algo
from framework.config import CONF_DIR
from framework.train import Trainer


class _CallTimer:
    """Wraps bound methods on instances to accumulate their wall time."""

    def __init__(self):
        self.seconds: dict[str, float] = {}
        self.first: float | None = None
        self.last_eval_start: float | None = None
        self.in_eval = False
        self.between_s = 0.0  # checkpoints and evaluations before the final one

    def wrap(self, obj, attr: str, key: str) -> None:
        fn = getattr(obj, attr)
        self.seconds.setdefault(key, 0.0)

        def timed(*args, **kwargs):
            t = time.perf_counter()
            if self.first is None:
                self.first = t
            try:
                return fn(*args, **kwargs)
            finally:
                if not self.in_eval:
                    self.seconds[key] += time.perf_counter() - t

        setattr(obj, attr, timed)

    def wrap_excluded(self, obj, attr: str, final_check) -> None:
        """Evaluations and checkpoints: outside the measured loop time."""
        fn = getattr(obj, attr)

        def timed(*args, **kwargs):
            t = time.perf_counter()
            final = final_check()
            if final and self.last_eval_start is None:
                self.last_eval_start = t
            self.in_eval = True
            try:
                return fn(*args, **kwargs)
            finally:
                self.in_eval = False
                if self.last_eval_start is None:
                    self.between_s += time.perf_counter() - t

        setattr(obj, attr, timed)


def loop_overhead(settings: BenchSettings, task: str, algo: str, device: torch.device) -> dict:
    """Where a real training run's wall time goes at one update per env step (see framework/bench/README.md)."""
    spec = parse_algo(algo)
    warmup_updates = 10
    warmup = max(settings.overhead_warmup, settings.batch + 8)  # the buffer must fill a batch (n-step lag)
    first_phase = warmup + warmup_updates
    overrides = row_overrides(settings, spec, device) + [
        f"env={task}", f"warmup_steps={warmup}", f"total_steps={first_phase}",
        "updates_per_step=1", f"eval_every={10**9}", "eval_episodes=1", f"checkpoint_every={10**9}",
        "progress=false"]
    cfg = compose_cfg(overrides)
    with torch_threads(settings.threads), tempfile.TemporaryDirectory(prefix="bench_overhead_") as run_dir, \
            open(os.devnull, "w") as devnull, contextlib.redirect_stdout(devnull), \
            contextlib.redirect_stderr(devnull):  # the trainer's own "run directory" lines
        trainer = Trainer(cfg, run_dir)
        trainer.train()  # random warm-up steps and a few warm-up updates, not measured
        timer = _CallTimer()
        timer.wrap(trainer.env, "reset", "env_s")
        timer.wrap(trainer.env, "step", "env_s")
        timer.wrap(trainer.agent, "act", "act_s")
        timer.wrap(trainer.source.buffer, "sample", "sample_s")
        timer.wrap(trainer.agent, "update", "update_s")
        total = first_phase + settings.overhead_steps
        timer.wrap_excluded(trainer, "_evaluate", lambda: trainer.state.step >= total)
        timer.wrap_excluded(trainer, "save_checkpoint", lambda: trainer.state.step >= total)
        cfg.total_steps = total
        trainer.train()
        updates = trainer.agent.updates
    wall = timer.last_eval_start - timer.first - timer.between_s
    s = timer.seconds
    out = {"task": task, "algo": spec.name, "steps": settings.overhead_steps,
           "updates": settings.overhead_steps, "total_updates": updates, "wall_s": wall, **s}
    out["other_s"] = wall - sum(s.values())
    for key in ("update", "env", "act", "sample", "other"):
        out[f"{key}_frac"] = out[f"{key}_s"] / wall
    out["inside_frac"] = out["update_frac"] + out["env_frac"]
    return out


def overhead_tasks(shapes) -> list[str]:
    return [name for name, _, _ in shapes if (CONF_DIR / "env" / f"{name}.yaml").exists()]

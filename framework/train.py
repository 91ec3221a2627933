"""The learner loop: take a step of the source, update, evaluate, call back, log, checkpoint.

One loop serves every source (framework/sources.py): online a step is an env step, offline a
gradient step on a dataset. `eval_every`, `log_every`, `checkpoint_every` and `total_steps` count
the source's steps.

Reproducibility: every random draw comes from generators seeded by `seed` (the source's, torch's)
and all of them are in the checkpoint. Periodic checkpoints are written where the source says a
checkpoint resumes exactly (online: at episode ends), so a run resumed from one reproduces the
uninterrupted run's metrics exactly on the CPU. A checkpoint written mid-episode (Ctrl-C, a
callback's stop, the end of the run) resumes with a fresh episode.

Stopping signals: Ctrl-C (SIGINT) and what a scheduler sends before it stops a job (SIGTERM on
preemption, scancel or the time limit, SIGKILL following after a grace period; SIGUSR1 from
`sbatch --signal=B:USR1@<s>`, or SIGUSR2, ahead of the time limit) end the run after
the current step with a checkpoint: exit code 130 for Ctrl-C, EXIT_PREEMPTED for the others, so a
job script can tell "resume me" from a failure.

A run works in-process, several times in one process and off the main thread (SIGINT is caught
only on the main thread, where Python delivers it). Runs in threads of one process share torch's
global RNG and thread count: for concurrent runs use processes.
"""
from __future__ import annotations

import math
import signal
import sys
import threading
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Callable, Iterable

import numpy as np
import torch
from omegaconf import OmegaConf

from framework import checkpoint
from framework.agents.diagnostics import NonFiniteLoss
from framework.analysis import config_differences, plot_curve
from framework.build import build_agent, build_source
from framework.envs import make_env
from framework.errors import ConfigError
from framework.hardware import describe, machine_report, resolve_device
from framework.loggers import open_logger
from framework.naming import run_title
from framework.nets.precision import run_compile, run_precision
from framework.report_lines import evaluation_line, summary_line
from framework.resolution import active_bin_count, grow_if_due
from framework.results import (RUNTIME_KEYS, RunDir, append_jsonl, atomic_write_text, read_jsonl,
                               write_jsonl, write_metrics)
from framework.sources import EVAL_EPISODES, TRAIN_EPISODES, episode_seed
from framework.value_accuracy import EpisodeTrace, value_accuracy
from framework.video import EvaluationVideos

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGUSR1, signal.SIGUSR2)
EXIT_INTERRUPTED = 130  # Ctrl-C
EXIT_PREEMPTED = 75     # sysexits' EX_TEMPFAIL: stopped by the scheduler with a checkpoint; resume to continue


class RunningMeans:
    """Means of scalar diagnostics over a window of updates."""

    def __init__(self):
        self.sums: dict[str, float] = {}
        self.counts: dict[str, int] = {}

    def add(self, values: dict[str, float]) -> None:
        for k, v in values.items():
            self.sums[k] = self.sums.get(k, 0.0) + v
            self.counts[k] = self.counts.get(k, 0) + 1

    def means(self) -> dict[str, float]:
        return {k: self.sums[k] / self.counts[k] for k in self.sums}

    def get(self, key: str) -> float:
        return self.sums[key] / self.counts[key] if key in self.counts else math.nan


@dataclass
class LoopState:
    step: int = 0
    update_credit: float = 0.0
    wall_s: float = 0.0
    metrics: list = field(default_factory=list)
    eval_window: RunningMeans = field(default_factory=RunningMeans)
    log_window: RunningMeans = field(default_factory=RunningMeans)


class Stop(Exception):
    """Ends a run early with a message and an exit code (non-finite loss, interruption); `signal`
    names the stopping signal (SIGTERM, ...), if one stopped it."""

    def __init__(self, message: str, code: int, signal: str | None = None):
        super().__init__(message)
        self.code = code
        self.signal = signal


@dataclass
class EvalEvent:
    """What a callback sees after each evaluation."""
    step: int
    row: dict           # the metrics.csv row just written
    run_dir: Path
    agent: object       # the learner's agent (e.g. to snapshot its policy)


# A callback returns True to stop the run (a checkpoint is saved first).
Callback = Callable[[EvalEvent], "bool | None"]


def evaluate(policy: Callable[[np.ndarray], np.ndarray], env, cfg, eval_index: int,
             observe: Callable[[np.ndarray], np.ndarray] = lambda obs: obs,
             traces: list[EpisodeTrace] | None = None) -> np.ndarray:
    """Returns of `cfg.eval_episodes` episodes of `policy(observe(obs))`; evaluation `eval_index`'s
    episode seeds, so two policies evaluated at one index start from the same states. `traces`: a
    list that gets each episode's observations, actions and rewards (framework/value_accuracy.py)."""
    returns = np.zeros(cfg.eval_episodes)
    for ep in range(cfg.eval_episodes):
        obs, _ = env.reset(seed=episode_seed(cfg.seed, EVAL_EPISODES, eval_index * cfg.eval_episodes + ep))
        seen, actions, rewards = [], [], []
        done = False
        while not done:
            observed = observe(obs)
            action = policy(observed)
            obs, reward, terminated, truncated, _ = env.step(action)
            returns[ep] += reward
            done = terminated or truncated
            if traces is not None:
                seen.append(observed)
                actions.append(action)
                rewards.append(reward)
        if traces is not None:
            traces.append(EpisodeTrace(np.stack(seen), np.stack(actions), np.asarray(rewards, dtype=np.float64),
                                       observe(obs), bool(terminated)))
    return returns


def greedy_policy(agent) -> Callable[[np.ndarray], np.ndarray]:
    return lambda obs: agent.act(obs, evaluate=True)


# A weight beyond this in magnitude has exploded. Adam moves a weight by about lr per update at most,
# so a healthy run's weights stay within their init + lr * updates (100 after 1e6 updates at 1e-4).
EXPLODED_WEIGHT = 1e6
def exploded_weights(agent) -> str | None:
    """What is wrong with the agent's network weights (non-finite, or beyond EXPLODED_WEIGHT), or None."""
    modules = [m for m in vars(agent).values() if isinstance(m, torch.nn.Module)]
    modules += [m for d in vars(agent).values() if isinstance(d, dict) for m in d.values()
                if isinstance(m, torch.nn.Module)]
    largest = 0.0
    for module in modules:
        for p in module.parameters():
            if p.numel():
                largest = max(largest, p.detach().abs().max().item())
    if not math.isfinite(largest):
        return "the agent's weights are non-finite"
    if largest > EXPLODED_WEIGHT:
        return f"the agent's weights exploded (largest |w| {largest:.3g}, judged exploded above {EXPLODED_WEIGHT:.0e})"
    return None


class Trainer:
    def __init__(self, cfg, out_dir: str | Path, callbacks: Iterable[Callback] = ()):
        self.cfg = cfg
        self.run = RunDir(out_dir)
        cfg.out_dir = str(self.run.path.absolute())  # the saved config names where it lives, Hydra or not
        self.callbacks = list(callbacks)
        self.device = resolve_device(cfg.device)
        if cfg.threads:
            torch.set_num_threads(cfg.threads)
        torch.manual_seed(cfg.seed)
        self.env = make_env(cfg.env, episode_seed(cfg.seed, TRAIN_EPISODES, 0), cfg.action_space)
        self.eval_env = make_env(cfg.env, episode_seed(cfg.seed, EVAL_EPISODES, 0), cfg.action_space,
                                 render=cfg.video_every > 0, width=cfg.video.width,
                                 height=cfg.video.height).record_actions()
        self.videos = EvaluationVideos(cfg, self.eval_env, self.run.path)
        self.agent = build_agent(cfg, self.env, self.device)
        if cfg.compile == "auto" and run_compile(cfg, self.device):  # compile=true: the agent compiled itself
            self.agent.compile()
        self.source = build_source(cfg, self.env, self.agent)
        self.adaptive = getattr(self.agent, "conditioning", None)  # an adaptive strategy's, else None
        self.state = LoopState()
        self.stopped = False  # a callback ended the run
        self._started = False  # a second train() call continues in memory (e.g. after raising total_steps)
        self._interrupted: int | None = None  # the stopping signal received, once one is
        self._checkpoint_step: int | None = None  # the step of the checkpoint on disk, once there is one

    def close(self) -> None:
        """Close the two envs this trainer opened (a dm_control or gymnasium env holds its simulator and
        any renderer). The trainer trains no more after it; `train()` may be called again before."""
        self.env.close()
        self.eval_env.close()

    def __enter__(self) -> "Trainer":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # -- checkpoint --------------------------------------------------------------------------------
    def last_good_checkpoint(self) -> str:
        """Where the run can be resumed from, for a message: only a file that exists."""
        if self._checkpoint_step is None or not self.run.checkpoint.exists():
            return "no checkpoint was written before it"
        return f"the last good checkpoint is {self.run.checkpoint} (step {self._checkpoint_step})"

    def save_checkpoint(self) -> None:
        """Write the checkpoint, unless the weights have exploded since the last one: then the run
        stops (Stop, code 3) and the checkpoint on disk stays the last good one."""
        s = self.state
        exploded = exploded_weights(self.agent)
        if exploded:
            raise Stop(f"stopped at step {s.step}: {exploded}; {self.last_good_checkpoint()}", 3)
        payload = {
            "config": OmegaConf.to_container(self.cfg, resolve=True),
            "agent": self.agent.state_dict(),
            "source": self.source.state_dict(),
            "rng": checkpoint.rng_states(self.device),
            "loop": {**asdict(s), "eval_window": vars(s.eval_window), "log_window": vars(s.log_window)},
        }
        checkpoint.save(self.run.checkpoint, payload)
        self._checkpoint_step = s.step

    def load_checkpoint(self) -> None:
        path = self.run.checkpoint
        payload = checkpoint.load(path)  # the restricted unpickler: nothing in the file can run
        saved = payload.get("config")
        differences = list(config_differences(saved, self.cfg, RUNTIME_KEYS).items())[:3] if isinstance(
            saved, dict) else []
        if differences:
            raise ConfigError(f"resume: checkpoint {path} does not fit this config: it was written with "
                              f"{', '.join(f'{k}={a}' for k, (a, _) in differences)}; this config has "
                              f"{', '.join(f'{k}={b}' for k, (_, b) in differences)}")
        try:
            self.agent.load_state_dict(payload["agent"])
            self.source.load_state_dict(payload["source"])
        except KeyError as e:
            raise ConfigError(f"resume: checkpoint {path} does not fit this config: this config's agent expects "
                              f"{e.args[0]!r}, the checkpoint holds {', '.join(sorted(payload['agent']))}") from None
        except (RuntimeError, ValueError) as e:
            first = str(e).strip().splitlines()[0]
            raise ConfigError(f"resume: checkpoint {path} does not fit this config: {first}") from None
        checkpoint.restore_rng(payload["rng"], self.device)
        loop = payload["loop"]
        windows = {k: loop.pop(k) for k in ("eval_window", "log_window")}
        self.state = LoopState(**loop)
        self._checkpoint_step = self.state.step
        for key, saved in windows.items():
            vars(getattr(self.state, key)).update(saved)

    # -- the loop --------------------------------------------------------------------------------
    def train(self, resume: bool = False) -> list[dict]:
        """Run to `total_steps` (from the checkpoint if `resume`); returns the metrics rows. The renderer
        evaluation videos need is held for this call only (a GL context each: a process running many
        runs must not keep them)."""
        self.videos.open()
        try:
            return self._train(resume)
        finally:
            self.videos.close()

    def _train(self, resume: bool) -> list[dict]:
        self.run.claim()
        try:
            if not self._started:
                if self._start(resume) == "finished":
                    return self.state.metrics
                self._started = True
                # The machine of this start (a resume may run elsewhere), the precision and compilation it uses.
                machine = {"step": self.state.step, "started": time.strftime("%Y-%m-%dT%H:%M:%S"),
                           "precision": run_precision(self.cfg, self.device), "precision_config": self.cfg.precision,
                           "compile": run_compile(self.cfg, self.device), "compile_config": self.cfg.compile,
                           **machine_report(self.device)}
                self.run.record_machine(machine, fresh=not resume)
                print(f"machine: {describe(machine)}; precision={self.cfg.precision}: {machine['precision']}; "
                      f"compile={str(self.cfg.compile).lower()}: {str(machine['compile']).lower()}", file=sys.stderr)
            s = self.state
            self.logger = open_logger(self.cfg, self.run, resume, s.step)
            print(f"run directory: {self.run.path} ({'resuming at step ' + str(s.step) if resume else 'new run'})",
                  file=sys.stderr)
            on_main_thread = threading.current_thread() is threading.main_thread()
            previous = {sig: signal.signal(sig, self._on_interrupt) for sig in STOP_SIGNALS} if on_main_thread else {}
            try:
                self._loop()
                print(summary_line(s.metrics, s.step, s.wall_s, self.run.path, self.stopped), file=sys.stderr)
            finally:
                for sig, handler in previous.items():
                    signal.signal(sig, handler)
                self.logger.close()
        finally:
            self.run.release()
        return self.state.metrics

    def _start(self, resume: bool) -> str:
        """"finished" for a resume of a run already at total_steps (nothing to do), else "started"."""
        if resume:
            self.load_checkpoint()
            step, total = self.state.step, self.cfg.total_steps
            if step > total:
                raise ConfigError(f"resume: the run is already at step {step}, past total_steps={total}; "
                                  "pass a larger total_steps to extend it")
            if step == total:
                print(f"{self.run.path} is finished at step {step} (total_steps={total}); pass a larger "
                      "total_steps to extend it", file=sys.stderr)
                return "finished"
            # Drop anything written after the checkpoint, so the resumed run appends to the same history
            # (read before anything is written: a damaged history refuses the resume with the run unchanged).
            logs = {self.run.train_log: read_jsonl(self.run.train_log, through_step=step)}
            if self.run.conditioning_log.exists():
                logs[self.run.conditioning_log] = read_jsonl(self.run.conditioning_log, through_step=step)
            # The run is now what this resume says (a longer total_steps, another machine's threads):
            # its record says so too, for load_runs and the next plain resume.
            atomic_write_text(self.run.config, OmegaConf.to_yaml(self.cfg, resolve=True))
            write_metrics(self.run.metrics, self.state.metrics)
            for log, rows in logs.items():
                write_jsonl(log, rows)
            return "started"
        if self.run.has_results():
            if not self.cfg.overwrite:
                raise self.run.holds_results()
            self.run.clear()
        atomic_write_text(self.run.config, OmegaConf.to_yaml(self.cfg, resolve=True))
        return "started"

    def _on_interrupt(self, signum, frame) -> None:
        self._interrupted = signum

    def _loop(self) -> None:
        from tqdm import tqdm

        cfg, s, source = self.cfg, self.state, self.source
        next_checkpoint = (s.step // cfg.checkpoint_every + 1) * cfg.checkpoint_every
        bar = tqdm(total=cfg.total_steps, initial=s.step, disable=not cfg.progress, dynamic_ncols=True,
                   unit="step", mininterval=1.0, file=sys.stderr)
        window = {"start": time.perf_counter(), "steps": 0, "updates": 0, "update_s": 0.0}
        wall_start, wall_before = time.perf_counter(), s.wall_s
        while s.step < cfg.total_steps:
            resumable = source.advance(s.step)  # act and store (online) or nothing to collect (offline)
            s.step += 1
            window["steps"] += 1

            # Learn: `updates_per_step` updates per step on average, once the source can fill a batch.
            if source.can_update(s.step):
                s.update_credit += source.updates_per_step
                t0 = time.perf_counter()
                while s.update_credit >= 1.0:
                    s.update_credit -= 1.0
                    try:
                        diagnostics = self.agent.update(source.sample(cfg.batch_size))
                    except NonFiniteLoss as e:
                        raise Stop(f"stopped at step {s.step}: {e}; {self.last_good_checkpoint()}", 3) from None
                    s.eval_window.add(diagnostics)
                    s.log_window.add(diagnostics)
                    window["updates"] += 1
                window["update_s"] += time.perf_counter() - t0

            # Adaptive C_i: at the strategy's steps its selection revises the critics' conditioning sets.
            if self.adaptive is not None and self.adaptive.due(s.step):
                record = self.agent.revise_conditioning(source.sample(cfg.batch_size), s.step)
                if record is not None:  # None: a check of the ranking that kept the sets
                    append_jsonl(self.run.conditioning_log, record)
            grow_if_due(self.agent, s.step)  # a growing action grid's linear schedule (framework/resolution.py)

            s.wall_s = wall_before + time.perf_counter() - wall_start
            if s.step % cfg.log_every == 0:
                self._log_train()
            if s.step % cfg.eval_every == 0 or s.step == cfg.total_steps:
                self._evaluate(window)
                bar.set_postfix(eval=f"{s.metrics[-1]['eval_return_mean']:.1f}",
                                ups=f"{s.metrics[-1]['updates_per_s']:.1f}")
                window = {"start": time.perf_counter(), "steps": 0, "updates": 0, "update_s": 0.0}
                self.stopped = self._call_back()
            bar.update(1)
            if resumable and s.step >= next_checkpoint:
                self.save_checkpoint()
                next_checkpoint = (s.step // cfg.checkpoint_every + 1) * cfg.checkpoint_every
            if self.stopped:
                break
            if self._interrupted:
                self.save_checkpoint()
                bar.close()
                name = signal.Signals(self._interrupted).name
                ctrl_c = self._interrupted == signal.SIGINT
                raise Stop(f"{'interrupted' if ctrl_c else f'stopped by {name}'} at step {s.step}; checkpoint saved, "
                           f"continue with python -m framework resume={self.run.path}",
                           EXIT_INTERRUPTED if ctrl_c else EXIT_PREEMPTED, name)
        bar.close()
        self.save_checkpoint()  # the curve is already drawn: the last step is always evaluated

    def _call_back(self) -> bool:
        """Every callback sees the evaluation; True if any asks to stop."""
        event = EvalEvent(self.state.step, self.state.metrics[-1], self.run.path, self.agent)
        answers = [callback(event) for callback in self.callbacks]
        return any(bool(a) for a in answers)

    def _log_train(self) -> None:
        s = self.state
        row = {"step": s.step, **self.source.log_row(s.step), "bins_active": active_bin_count(self.agent),
               **s.log_window.means()}
        append_jsonl(self.run.train_log, row)  # truncated back to the checkpoint on resume
        self.logger.train(row, s.step)
        s.log_window = RunningMeans()

    def _evaluate(self, window: dict) -> None:
        s, index, observe = self.state, len(self.state.metrics), self.source.eval_obs
        self.eval_env.reset_action_stats()
        traces: list[EpisodeTrace] = []
        returns = evaluate(greedy_policy(self.agent), self.videos.env_for(self.eval_env, index), self.cfg, index,
                           observe, traces)
        actions = self.eval_env.action_stats()  # the greedy episodes' mean |a| and |a_t - a_(t-1)|
        # An agent with both an actor and a critic is also evaluated greedily on its critic, from the
        # same start states: the gap between the two returns is the actor's lag behind its critic.
        critic_greedy = math.nan
        if hasattr(self.agent, "act_critic_greedy") and self.agent.actor is not None:
            critic_greedy = float(evaluate(self.agent.act_critic_greedy, self.eval_env, self.cfg, index,
                                           observe).mean())
        elapsed = time.perf_counter() - window["start"]
        row = {"step": s.step, "episodes": self.source.episodes,
               "eval_return_mean": float(returns.mean()), "eval_return_std": float(returns.std()),
               "eval_return_critic_greedy": critic_greedy, **self.source.eval_columns(returns),
               "q_mean": s.eval_window.get("q_mean"), "critic_loss": s.eval_window.get("critic_loss"),
               "actor_loss": s.eval_window.get("actor_loss"), "bins_active": active_bin_count(self.agent),
               "eval_action_abs": actions["action_abs"], "eval_action_change": actions["action_change"],
               **value_accuracy(self.agent, traces, self.cfg.gamma),
               "updates_per_s": window["updates"] / window["update_s"] if window["update_s"] else math.nan,
               "env_steps_per_s": window["steps"] / elapsed, "wall_s": s.wall_s}
        s.metrics.append(row)
        s.eval_window = RunningMeans()
        write_metrics(self.run.metrics, s.metrics)
        self.logger.evaluation(row, s.step)
        self.videos.finish(s.step, self.logger)
        plot_curve(s.metrics, self.run.curve, run_title(self.cfg))
        if not self.cfg.progress:  # no bar to show the run is alive: a line per evaluation instead
            print(evaluation_line(row, self.cfg.total_steps), file=sys.stderr)
        grow_if_due(self.agent, s.step, row["eval_return_mean"])  # the adaptive schedule's

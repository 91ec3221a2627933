"""The framework functions a study calls, in one place: compose, run, resume, action_dims (all `framework.api`'s).

`action_dims` is N, to clip k to N-1 before the grid is made (`api.env_spec`). `slurm` submits and
watches the worker jobs of `launcher=slurm` and requeues a job after a time-limit warning; `plan`
estimates a dry run's compute.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Callable

from omegaconf import DictConfig

from framework import api

slurm, plan = api.slurm, api.plan
EXIT_PREEMPTED = api.EXIT_PREEMPTED
# on_eval(step, metrics row) -> True stops the run (a pruned trial)
OnEval = Callable[[int, dict], bool]


@dataclass
class RunOutcome:
    rows: list[dict]  # the run's metrics.csv rows
    stopped: bool     # on_eval ended it early


def compose(overrides: list[str]) -> DictConfig:
    """The validated config `python -m framework <overrides>` would run; ConfigError (one line) if not."""
    return api.compose(list(overrides))


def compose_all(jobs: list[list[str]]) -> list[DictConfig]:
    """`compose` of every job, composed together (one Hydra composition per distinct group choice)."""
    return api.compose_all(jobs)


def action_dims(cfg: DictConfig) -> int:
    return api.env_spec(cfg).n_dims


def env_spec(cfg: DictConfig) -> api.EnvSpec:
    return api.env_spec(cfg)


class Preempted(Exception):
    """The run was stopped by a scheduler's signal (SIGTERM, SIGUSR1, SIGUSR2) with a checkpoint."""

    def __init__(self, stop: api.Stop):
        super().__init__(str(stop))
        self.signal = stop.signal


def run(cfg: DictConfig, out_dir: Path, on_eval: OnEval) -> RunOutcome:
    """Train `cfg` in this process into `out_dir`, calling on_eval after every evaluation.
    Ctrl-C (the trainer's own handler stops the run) raises KeyboardInterrupt: the study stops too;
    a scheduler's stopping signal raises Preempted."""
    return _outcome(lambda callbacks: api.run(cfg, out_dir=out_dir, callbacks=callbacks), on_eval)


def resume(cfg: DictConfig, run_dir: Path, on_eval: OnEval) -> RunOutcome:
    """Continue the unfinished run of `cfg` in `run_dir` from its checkpoint, on this machine's threads;
    on_eval sees the evaluations made from there on. Stops as `run` does."""
    threads = "null" if cfg.threads is None else cfg.threads
    overrides = [f"total_steps={cfg.total_steps}", f"threads={threads}"]
    return _outcome(lambda callbacks: api.resume(run_dir, overrides, callbacks=callbacks), on_eval)


def _outcome(start: Callable[[list], api.RunResult], on_eval: OnEval) -> RunOutcome:
    try:
        result = start([lambda event: on_eval(event.step, event.row)])
    except api.Stop as e:
        if e.code == 130:
            raise KeyboardInterrupt from None
        if e.code == api.EXIT_PREEMPTED:
            raise Preempted(e) from None
        raise
    return RunOutcome(result.metrics, result.stopped)

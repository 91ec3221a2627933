"""The framework's public API: what `ablations/`, `paper_figures/` and a researcher's script use.

    cfg = compose(["algo=dac_ac", "env=cheetah_run", "total_steps=20000"])
    result = run(cfg, out_dir="runs/mine", callbacks=[stop_when_good])
    result = resume("runs/mine", ["total_steps=40000"])
    frame = load_runs(["runs/", "studies/context_size_cheetah_run/"])

`compose` checks a config the way the command line does (the same one-line ConfigErrors: keys,
values, the env and the strategy's fit to it); `compose_all` checks every job before any runs.
A callback is called after every evaluation with an `EvalEvent` (step, the metrics row, the run
directory, the agent) and stops the run by returning True: Optuna's `trial.report` and
`should_prune` go through one. `run` works in-process, several times in one process and off the
main thread. A non-finite loss or an interruption raises `Stop` (its `code` is the exit status
the command line uses; EXIT_PREEMPTED after SIGTERM, SIGUSR1 or SIGUSR2, with a checkpoint).
`slurm` and `plan` are what the launchers of figures and studies share: requeueing a job after a
time-limit warning, submitting and watching sbatch arrays; a dry run's compute estimate.
"""
from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path
from typing import Iterable, Sequence

from omegaconf import DictConfig, OmegaConf

from framework import config as _config
from framework import plan, slurm
from framework.errors import ConfigError
from framework.results import config_differences, load_runs
from framework.train import EXIT_PREEMPTED, Callback, EvalEvent, Stop, Trainer

__all__ = ["compose", "compose_all", "env_spec", "EnvSpec", "config_differences", "run", "resume", "resume_config", "load_runs", "RunResult", "EvalEvent",
           "Callback", "Stop", "EXIT_PREEMPTED", "ConfigError", "RESUME_OVERRIDABLE", "plan", "slurm"]

# Keys that do not change a run's arithmetic, or extend it: the only ones a resume may change.
RESUME_OVERRIDABLE = ("total_steps", "progress", "device", "threads")


@dataclass
class RunResult:
    run_dir: Path
    metrics: list[dict]  # the rows of metrics.csv
    stopped: bool        # a callback ended the run before total_steps


def compose(overrides: Sequence[str] = ()) -> DictConfig:
    """The config `python -m framework <overrides>` would run, checked: keys, values, env, strategy fit."""
    cfg = _config.compose(overrides)
    _config.validate(cfg)
    _config.check_buildable(cfg)
    return cfg


@dataclass(frozen=True)
class EnvSpec:
    obs_dim: int
    n_dims: int                     # N, the action dimensions
    actuator_names: tuple[str, ...]


def env_spec(cfg: DictConfig) -> EnvSpec:
    """The shape of the env `cfg` names (e.g. to clip a study's k to N-1), from the env `compose` built."""
    env = _config.built_env(cfg)
    return EnvSpec(env.obs_dim, env.n_dims, tuple(env.structure.actuator_names))


def compose_all(jobs: Iterable[Sequence[str]]) -> list[DictConfig]:
    """`compose` for every job (a list of overrides each), all checked before the caller runs any."""
    return [compose(job) for job in jobs]


def default_run_dir(cfg: DictConfig) -> Path:
    """runs/<date>_<time>_<algo>_<env>_s<seed>, as the command line names a run's directory."""
    from framework.envs import env_label

    return Path("runs") / f"{time.strftime('%Y-%m-%d_%H-%M-%S')}_{cfg.algo}_{env_label(cfg.env)}_s{cfg.seed}"


def run(cfg: DictConfig, out_dir: str | Path | None = None, callbacks: Iterable[Callback] = ()) -> RunResult:
    """Train `cfg` into `out_dir` (else cfg.out_dir, else a new directory under runs/).

    A directory that holds an earlier run's results is refused unless cfg.overwrite is true."""
    _config.validate(cfg)
    target = out_dir or cfg.get("out_dir") or default_run_dir(cfg)
    trainer = Trainer(cfg, target, callbacks)
    metrics = trainer.train()
    return RunResult(trainer.run.path, metrics, trainer.stopped)


def resume_config(run_dir: str | Path, overrides: Sequence[str] = ()) -> DictConfig:
    """The saved config of `run_dir` with `overrides` applied; only RESUME_OVERRIDABLE keys may
    change (any key may be given its saved value)."""
    run_dir = Path(run_dir)
    for name in ("config.yaml", "checkpoint.pt"):
        if not (run_dir / name).is_file():
            raise ConfigError(f"resume: {run_dir} has no {name}; pass a run directory")
    path = run_dir / "config.yaml"
    try:
        saved = OmegaConf.load(path)
    except Exception as e:  # noqa: BLE001  (any unreadable file is the same user error)
        raise ConfigError(f"resume: cannot read {path}: {type(e).__name__}") from None
    if not isinstance(saved, DictConfig):
        raise ConfigError(f"resume: {path} is not a run config")
    if not all(key in saved for key in ("algo", "agent", "env", "strategy")):
        raise ConfigError(f"resume: {path} is not a run config (it has no algo, agent, env or strategy)")
    _config.with_added_defaults(saved)  # keys added to the framework since the run take their defaults
    saved_keys = set(_config.leaf_keys(saved))
    for o in _config.parse_overrides(overrides):
        key, value = o.key_or_group, o.value()
        if key == "resume" or key.startswith("hydra"):
            continue
        if key in RESUME_OVERRIDABLE:
            OmegaConf.update(saved, key, value)
        elif key not in saved_keys or OmegaConf.select(saved, key) != value:
            raise ConfigError(f"resume: only {', '.join(RESUME_OVERRIDABLE)} can be changed when resuming, "
                              f"got '{key}'")
    _config.validate(saved)
    return saved


def resume(run_dir: str | Path, overrides: Sequence[str] = (), callbacks: Iterable[Callback] = ()) -> RunResult:
    """Continue `run_dir` from its checkpoint (e.g. overrides=["total_steps=2000000"] extends it)."""
    cfg = resume_config(run_dir, overrides)
    trainer = Trainer(cfg, run_dir, callbacks)
    metrics = trainer.train(resume=True)
    return RunResult(trainer.run.path, metrics, trainer.stopped)

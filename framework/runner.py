"""Composing, running and resuming runs: the functions framework.api exports (see its docstring)."""
from __future__ import annotations

import csv
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Iterable, Sequence

import numpy as np
from omegaconf import DictConfig, OmegaConf

from framework import build as _build
from framework import config as _config
from framework.analysis import config_differences
from framework.envs import env_label, make_env
from framework.naming import run_label
from framework.errors import ConfigError, Problems
from framework.results import OUTPUT_KEYS, RESUME_OVERRIDABLE, RUNTIME_KEYS, RunDir
from framework.train import Callback, Trainer


@dataclass
class RunResult:
    """What `run` and `resume` return: the run directory, its metrics.csv rows, whether a callback stopped it."""
    run_dir: Path
    metrics: list[dict]  # the rows of metrics.csv
    stopped: bool        # a callback ended the run before total_steps


def compose(overrides: Sequence[str] = ()) -> DictConfig:
    """The config `python -m framework <overrides>` would run, checked: keys, values, env, strategy fit."""
    return _checked(_config.compose(overrides))


def _checked(cfg: DictConfig) -> DictConfig:
    _config.validate(cfg)
    _build.check_buildable(cfg)
    return cfg


@dataclass(frozen=True)
class EnvSpec:
    """The shape and structure of an env (`env_spec`): sizes, actuator names, kinematic tree, coupling graph."""
    obs_dim: int
    n_dims: int                     # N, the action dimensions
    actuator_names: tuple[str, ...]
    # [N, N] the kinematic-tree edges between the bodies two actuators drive; None without a tree
    tree_distances: tuple[tuple[int, ...], ...] | None
    # [N, N] the coupling graph G (row i = G_i) of a coordination task (env=coord_*, game_*); None where undeclared
    coupling: tuple[tuple[bool, ...], ...] | None = None


def env_spec(cfg: DictConfig) -> EnvSpec:
    """The shape of the env `cfg` names (e.g. to clip a study's k to N-1), from the env `compose` built."""
    env = _build.built_env(cfg)
    structure = env.structure
    distances = None
    if structure is not None and structure.has_tree and structure.actuator_bodies is not None:
        distances = tuple(tuple(int(d) for d in row) for row in structure.actuator_tree_distances())
    return EnvSpec(env.obs_dim, env.n_dims, tuple(structure.actuator_names), distances, structure.coupling)


def first_observation(cfg: DictConfig) -> np.ndarray:
    """The first observation of an episode of the env `cfg` names (seeded by cfg.seed): a matrix
    game's one state, where a callback reads the agent's policy (env=game_*)."""
    return make_env(cfg.env, cfg.seed, cfg.action_space).reset()[0]


def coordination_summary(cfg: DictConfig) -> dict:
    """A coordination task's optimal return, uniform random return and additive share (exact;
    framework/envs/COORDINATION.md), a matrix game's also its payoff table (`table`, rows: the row
    player's bin); ConfigError for any other env."""
    task = getattr(_build.built_env(cfg), "task", None)
    if task is None or not hasattr(task, "summary"):
        raise ConfigError(f"{env_label(cfg.env)} is not a coordination task (env=coord_* or game_*)")
    return task.summary()


def compose_all(jobs: Iterable[Sequence[str]]) -> list[DictConfig]:
    """`compose` for every job (a list of overrides each), all checked before the caller runs any
    (composed together: framework.config.compose_all); the problems of every job, each said once."""
    cfgs = _config.compose_all([list(job) for job in jobs])
    problems = Problems()
    for cfg in cfgs:
        with problems.check():
            _checked(cfg)
    problems.raise_any()
    return cfgs


def default_run_dir(cfg: DictConfig) -> Path:
    """runs/<date>_<time>_<algo>_<strategy>[_k<k>]_<env>_s<seed>, as the command line names a run's
    directory (framework.naming.run_label)."""
    return Path("runs") / f"{time.strftime('%Y-%m-%d_%H-%M-%S')}_{run_label(cfg)}"


def run(cfg: DictConfig, out_dir: str | Path | None = None, callbacks: Iterable[Callback] = ()) -> RunResult:
    """Train `cfg` into `out_dir` (else cfg.out_dir, else a new directory under runs/).

    A directory that holds an earlier run's results is refused unless cfg.overwrite is true."""
    _config.validate(cfg)
    target = out_dir or cfg.get("out_dir") or default_run_dir(cfg)
    with Trainer(cfg, target, callbacks) as trainer:
        metrics = trainer.train()
    return RunResult(trainer.run.path, metrics, trainer.stopped)


def saved_config(path: Path) -> DictConfig:
    """A run's config.yaml, read as plain values. OmegaConf reads YAML with its safe loader (no
    object is built), but would resolve an interpolation when the config is used: `${oc.env:NAME}`
    copies this machine's environment into the run's files and messages. The framework writes the
    config resolved, so an interpolation in it came from elsewhere: refused, unresolved."""
    try:
        saved = OmegaConf.load(path)
    except Exception as e:  # noqa: BLE001  (any unreadable file is the same user error)
        raise ConfigError(f"resume: cannot read {path}: {type(e).__name__}") from None
    if not isinstance(saved, DictConfig):
        raise ConfigError(f"resume: {path} is not a run config")
    found = _interpolation(saved)
    if found:
        raise ConfigError(f"resume: {path} holds an interpolation at {found} (a run's saved config is fully "
                          f"resolved; this one is not resolved here)")
    return saved


def _interpolation(node, path: str = "") -> str | None:
    """The first key (a.b[2].c) of `node` whose value is an interpolation (${...}), or None."""
    is_dict = isinstance(node, DictConfig)
    for key in (node.keys() if is_dict else range(len(node))):
        where = (f"{path}.{key}" if path else str(key)) if is_dict else f"{path}[{key}]"
        if OmegaConf.is_interpolation(node, key):
            return where
        child = node._get_node(key)
        found = _interpolation(child, where) if OmegaConf.is_config(child) else None
        if found:
            return found
    return None


def resume_config(run_dir: str | Path, overrides: Sequence[str] = ()) -> DictConfig:
    """The saved config of `run_dir` with `overrides` applied; only RESUME_OVERRIDABLE keys may
    change (any key may be given its saved value)."""
    run_dir = Path(run_dir)
    RunDir(run_dir).check_no_links("resume")
    for name in ("config.yaml", "checkpoint.pt"):
        if not (run_dir / name).is_file():
            raise ConfigError(f"resume: {run_dir} has no {name}; pass a run directory")
    path = run_dir / "config.yaml"
    saved = saved_config(path)
    if not all(key in saved for key in ("algo", "agent", "env", "strategy")):
        raise ConfigError(f"resume: {path} is not a run config (it has no algo, agent, env or strategy)")
    _config.with_added_defaults(saved)  # keys added to the framework since the run take their defaults
    saved_keys = set(_config.leaf_keys(saved))
    given = set()
    for o in _config.parse_overrides(overrides):
        key, value = o.key_or_group, o.value()
        given.add(key)
        if key == "resume" or key.startswith("hydra"):
            continue
        if key in RESUME_OVERRIDABLE:
            OmegaConf.update(saved, key, value)
        elif key not in saved_keys or OmegaConf.select(saved, key) != value:
            machine = [k for k in RESUME_OVERRIDABLE if k not in OUTPUT_KEYS]
            raise ConfigError(f"resume: only {', '.join(machine)} can be changed when resuming (and what is "
                              f"filmed and logged: video_every, video.*, logger, wandb.*), got '{key}'")
    # A gymnasium id "module:Env-v0" imports the module (which registers the env), and importing runs
    # it: from a run directory of someone else's, only once the user names it again themselves.
    env_id = OmegaConf.select(saved, "env.id")
    if isinstance(env_id, str) and ":" in env_id and "env.id" not in given:
        raise ConfigError(f"resume: {path} names env.id={env_id}, whose module {env_id.split(':')[0]!r} would be "
                          f"imported (running its code); if you trust it, repeat env.id={env_id} on the command line")
    _config.validate(saved)
    return saved


def resume(run_dir: str | Path, overrides: Sequence[str] = (), callbacks: Iterable[Callback] = ()) -> RunResult:
    """Continue `run_dir` from its checkpoint (e.g. overrides=["total_steps=2000000"] extends it)."""
    cfg = resume_config(run_dir, overrides)
    with Trainer(cfg, run_dir, callbacks) as trainer:
        metrics = trainer.train(resume=True)
    return RunResult(trainer.run.path, metrics, trainer.stopped)


def run_state(run_dir: str | Path, cfg: DictConfig, hint: str = "move it away") -> str:
    """"missing", "finished" or "unfinished" (resumable from its checkpoint) for the run `cfg` asks for
    in `run_dir`. A directory made with another config (beyond RUNTIME_KEYS; keys only one side has,
    added to the framework since, are not compared) is a ConfigError that ends with `hint`: reusing
    it would mix two experiments."""
    run_dir = Path(run_dir)
    RunDir(run_dir).check_no_links()
    config, metrics, checkpoint = (run_dir / n for n in ("config.yaml", "metrics.csv", "checkpoint.pt"))
    if not config.is_file() or not checkpoint.is_file():
        return "missing"
    for key, (saved, wanted) in config_differences(saved_config(config), cfg, RUNTIME_KEYS).items():
        raise ConfigError(f"{run_dir} was made with {key}={saved!r}, this job asks for {wanted!r}; {hint}")
    if not metrics.is_file() or not metrics.stat().st_size:
        return "unfinished"
    with metrics.open(newline="") as f:
        steps = [float(row["step"]) for row in csv.DictReader(f)]
    return "finished" if steps and steps[-1] >= cfg.total_steps else "unfinished"


def ensure_run(run_dir: str | Path, cfg: DictConfig, callbacks: Iterable[Callback] = (),
               hint: str = "move it away", on_state: Callable[[str], None] | None = None) -> str:
    """Skip a finished run, resume an unfinished one, start a missing one; returns which it found
    (`run_state`), after telling `on_state` before it acts. Results without a checkpoint are a run
    killed before its first one: nothing to resume, so they are replaced (a directory a live run
    holds is still refused)."""
    state = run_state(run_dir, cfg, hint)
    if on_state is not None:
        on_state(state)
    if state == "unfinished":
        resume(run_dir, overrides=[f"total_steps={cfg.total_steps}"], callbacks=callbacks)
    elif state == "missing":
        if Path(run_dir).exists():
            cfg = cfg.copy()
            cfg.overwrite = True
        run(cfg, out_dir=run_dir, callbacks=callbacks)
    return state

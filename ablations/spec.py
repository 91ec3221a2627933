"""A study's specification: its YAML (`ablations/conf/study/<name>.yaml`) plus the command line.

The YAML keys (every one but `space` has a default):
    description  one line for `show` and the README
    env          the task when the command line names none
    base         framework overrides every trial gets (e.g. [algo=dac_ac])
    sampler      grid (every point once, the paper's figures) | tpe (TPE, `trials` of them)
    space        grid: {key: [values]} or a list of such (their union); tpe: {key: [choices] or
                 {low, high, log}} (ints give an int range). A key is any framework key.
    clip_k       true: a k above N-1 becomes N-1 and duplicate points go (one file serves every task)
    seeds        runs per trial (seeds 0..seeds-1; default 3)
    trials       tpe: how many trials the study runs
    objective    final (mean over seeds of the last evaluation) | auc (mean over seeds of the mean
                 evaluation return under the curve)
    direction    maximize | minimize
    pruner       none | median (optuna's MedianPruner; `pruner_startup` trials first, default 4)
    scales       {smoke: {...}, paper: {...}}: per scale, `overrides` (framework keys) and any of
                 env, seeds, trials, space (the scale's own points, replacing the study's)
    plot         the figures' axes, {x: <space key>, hue: <space key>} (default: the first two keys)

On the command line, after `study=<name>`: the study's keys (seeds, trials, workers, storage (or
storage_env, storage_file: ablations/storage.py), scale, out_dir, name, heartbeat, retry_failed, launcher, partition, sbatch, dry_run, bench), a space key (`k=0,2,4` replaces its values), and
any framework key, which every trial gets. Everything is checked here, before any trial runs:
every grid point (tpe: every choice and both ends of every range) is composed and validated by
the framework.
"""
from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import yaml
from omegaconf import DictConfig

from ablations import _framework
from ablations.storage import STORAGE_KEYS, Storage, resolve_storage
from framework import api
from framework.api import ConfigError

STUDY_DIR = Path(__file__).parent / "conf" / "study"
STUDY_KEYS = ("study", "seeds", "trials", "workers", *STORAGE_KEYS, "scale", "out_dir", "name", "heartbeat",
              "retry_failed", "launcher", "partition", "sbatch", "dry_run", "bench")
LAUNCHERS = ("local", "slurm")
SCALE_KEYS = ("overrides", "env", "seeds", "trials", "space")  # what a study's scale may set
# Framework keys that say how a run uses this machine, not what it computes: not part of a study's identity.
MACHINE_KEYS = ("threads", "progress", "device")
YAML_KEYS = ("description", "env", "base", "sampler", "space", "clip_k", "seeds", "trials", "objective",
             "direction", "pruner", "pruner_startup", "scales", "plot")
SAMPLERS = ("grid", "tpe")
OBJECTIVES = ("final", "auc")
PRUNERS = ("none", "median")
DIRECTIONS = ("maximize", "minimize")


def study_names() -> list[str]:
    return sorted(p.stem for p in STUDY_DIR.glob("*.yaml"))


def format_value(value) -> str:
    """A value as a framework override writes it (true/false, null)."""
    if isinstance(value, bool):
        return str(value).lower()
    return "null" if value is None else str(value)


def point_overrides(point: dict) -> list[str]:
    return [f"{key}={format_value(value)}" for key, value in point.items()]


def point_name(point: dict) -> str:
    """A grid point as a directory name and its id in the storage: strategy=knn_k=4 (strategy knn, k=4)."""
    return "_".join(point_overrides(point)).replace("/", "-")


def point_label(point: dict) -> str:
    """A grid point as its overrides, for people to read: "strategy=knn k=4"."""
    return " ".join(point_overrides(point))


@dataclass
class Study:
    study: str                      # the YAML's name
    description: str
    env: str
    scale: str
    seeds: int
    workers: int
    storage: Storage | None         # None: the journal file in the study directory
    out_dir: Path
    name: str                       # the study's name in the storage
    heartbeat: int                  # seconds between a running trial's heartbeats
    retry_failed: bool              # rerun points whose trial raised
    sampler: str
    objective: str
    direction: str
    pruner: str
    pruner_startup: int
    base: list[str]                 # framework overrides every trial gets (env included)
    machine: list[str]              # the user's MACHINE_KEYS and OUTPUT_KEYS (videos, loggers) overrides
    points: list[dict] = field(default_factory=list)        # grid
    distributions: dict = field(default_factory=dict)       # tpe: key -> optuna distribution
    trials: int | None = None       # tpe
    plot: dict = field(default_factory=dict)                # the figures' axes (ablations.plots)
    launcher: str = "local"         # local: `workers` processes here; slurm: `workers` SLURM jobs (one array)
    partition: str | None = None    # slurm: the partition the worker jobs go to
    sbatch: list[str] = field(default_factory=list)         # slurm: more sbatch options (--time=..., --gres=...)
    dry_run: bool = False           # print the jobs and their estimated compute, run nothing
    bench: Path | None = None       # dry_run: the bench.json its estimate reads (default ./bench.json)
    point_configs: list[DictConfig] | None = None  # grid, when checked: each point's composed config at seed 0, 1 thread

    def run_overrides(self, params: dict, seed: int, threads: int) -> list[str]:
        machine = self.machine if any(o.startswith("threads=") for o in self.machine) else [
            *self.machine, f"threads={threads}"]
        return [*self.base, *point_overrides(params), f"seed={seed}", *machine]

    def signature(self) -> dict:
        """What makes two commands the same study: a stored study with another signature is refused."""
        from optuna.distributions import distribution_to_json

        space = self.points if self.sampler == "grid" else {
            k: json.loads(distribution_to_json(d)) for k, d in self.distributions.items()}
        return {"sampler": self.sampler, "space": space, "overrides": self.base, "seeds": self.seeds,
                "objective": self.objective, "direction": self.direction}

    def choices(self) -> dict[str, list]:
        """Grid: every value each key takes, in first-seen order (the trials' categorical distributions)."""
        values: dict[str, list] = {}
        for point in self.points:
            for key, value in point.items():
                if value not in values.setdefault(key, []):
                    values[key].append(value)
        return values


def _value(key: str, text: str):
    """A command-line value, by the framework's one rule for every command (framework.api.parse_value)."""
    return api.parse_value(key, text)


def _positive_int(key: str, value) -> int:
    api.keys.positive_int(key, value)
    return value


def _choice(key: str, value, allowed) -> str:
    api.keys.one_of(*allowed)(key, value)
    return value


def load_yaml(study: str) -> tuple[str, dict]:
    path = Path(study) if study.endswith(".yaml") else STUDY_DIR / f"{study}.yaml"
    if not path.is_file():
        raise ConfigError(f"unknown study '{study}'; allowed: {', '.join(study_names())} (or a path to a study .yaml)")
    data = yaml.safe_load(path.read_text()) or {}
    unknown = sorted(set(data) - set(YAML_KEYS))
    if unknown:
        raise ConfigError(f"{path}: unknown key '{unknown[0]}'; allowed: {', '.join(YAML_KEYS)}")
    if "space" not in data:
        raise ConfigError(f"{path}: a study needs a 'space'")
    for scale, at_scale in (data.get("scales") or {}).items():
        unknown = sorted(set(at_scale or {}) - set(SCALE_KEYS))
        if unknown:
            raise ConfigError(f"{path}: unknown key '{unknown[0]}' in scale '{scale}'; allowed: {', '.join(SCALE_KEYS)}")
    return path.stem, data


# Where each kind of key a study's command line takes is listed, for a key that is neither.
WHERE_KEYS_ARE = ("study keys: seeds, trials, workers, storage, scale, out_dir, name, heartbeat, retry_failed, launcher, "
                  "partition, sbatch, dry_run, bench (ablations/README.md, the command line); framework keys: "
                  "framework/conf/config.yaml and each piece's own (framework/keys.py)")


def split_command_line(args: list[str]) -> tuple[dict, list[str]]:
    """(study keys, the other `key=value` arguments: framework keys) of a command line. A key that is
    neither is refused by the framework's one front end (framework.arguments): the closest study or
    framework key, else where each kind is listed."""
    _, framework = api.arguments.parse(args, {key: _no_check for key in STUDY_KEYS},
                                       forward=api.arguments.is_config_key, otherwise=WHERE_KEYS_ARE,
                                       also_known=api.arguments.config_keys())
    study_args = dict(api.arguments.split(arg) for arg in args if api.arguments.split(arg)[0] in STUDY_KEYS)
    if "study" not in study_args:
        raise ConfigError(f"name a study: study=<name>; allowed: {', '.join(study_names())}")
    return study_args, framework


def _no_check(key: str, value) -> None:
    """Study keys are checked as the study is built, each by its own rule."""


def _grids(space) -> list[dict]:
    grids = space if isinstance(space, list) else [space]
    for grid in grids:
        if not isinstance(grid, dict) or not all(isinstance(v, list) and v for v in grid.values()):
            raise ConfigError("a grid space maps each key to a non-empty list of values")
    return grids


def _expand(grid: dict) -> list[dict]:
    points = [{}]
    for key, values in grid.items():
        points = [{**p, key: v} for p in points for v in values]
    return points


def _distribution(key: str, spec):
    from optuna.distributions import CategoricalDistribution, FloatDistribution, IntDistribution

    if isinstance(spec, list) and spec:
        return CategoricalDistribution(spec)
    if isinstance(spec, dict) and {"low", "high"} <= set(spec) <= {"low", "high", "log"}:
        low, high, log = spec["low"], spec["high"], bool(spec.get("log", False))
        if not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in (low, high)) or low > high:
            raise ConfigError(f"space {key}: low and high must be numbers with low <= high, got {low!r}, {high!r}")
        if isinstance(low, int) and isinstance(high, int):
            return IntDistribution(low, high, log=log)
        return FloatDistribution(float(low), float(high), log=log)
    raise ConfigError(f"space {key}: expected a list of choices or {{low, high[, log]}}, got {spec!r}")


def _clip_k(values: list, n_dims: int) -> list:
    """k above N-1 becomes N-1, duplicates removed (order kept); anything else is left for validation."""
    out = []
    for k in values:
        if isinstance(k, int) and not isinstance(k, bool):
            k = min(k, n_dims - 1)
        if k not in out:
            out.append(k)
    return out


def _validate(label: str, overrides: list[str], check: bool = True) -> None:
    if not check:
        return
    try:
        _framework.compose(overrides)
    except ConfigError as e:
        raise ConfigError(f"{label}: {e}") from None


def _composed_points(spec: Study) -> list[DictConfig]:
    """Every grid point's config (its seed-0 run) composed and checked: all together
    (framework.api.compose_all, one Hydra composition per distinct group choice), and one at a time
    only to name the first bad point."""
    jobs = [spec.run_overrides(point, 0, 1) for point in spec.points]
    try:
        return _framework.compose_all(jobs)
    except ConfigError:
        for point, job in zip(spec.points, jobs):
            _validate(f"study {spec.study}, point {point_label(point)}", job)
        raise


def build(args: list[str], check: bool = True) -> Study:
    """The study a command line asks for, fully checked (ConfigError, one line, before any trial).
    `check=False` skips composing every point: for worker processes of a command that checked them."""
    study_args, framework = split_command_line(args)
    study, data = load_yaml(study_args["study"])
    scales = data.get("scales") or {"paper": {}}
    scale = _choice("scale", study_args.get("scale", "paper"), list(scales))
    at_scale = scales[scale] or {}
    space = at_scale.get("space", data["space"])  # a scale may sample its own points (a cheaper k grid)
    space_keys = {k for grid in (space if isinstance(space, list) else [space]) for k in grid}
    space_given, user_overrides, machine = {}, [], []
    env = None
    for arg in framework:
        key, value = arg.split("=", 1)
        if key in space_keys:
            values = _value(key, value)
            space_given[key] = values if isinstance(values, list) else [values]
        elif key == "seed":
            raise ConfigError("seed is set by the study (seeds 0..seeds-1); use seeds=<how many>")
        elif key == "env":
            env = value
        elif key in MACHINE_KEYS or key in api.OUTPUT_KEYS:  # neither changes what the study computes
            machine.append(arg)
        else:
            user_overrides.append(arg)

    env = env or at_scale.get("env") or data.get("env") or "finger_spin"
    seeds = _positive_int("seeds", _value("seeds", study_args.get("seeds", str(at_scale.get("seeds", data.get("seeds", 3))))))
    workers = _positive_int("workers", _value("workers", study_args.get("workers", "1")))
    heartbeat = _positive_int("heartbeat", _value("heartbeat", study_args.get("heartbeat", "30")))
    retry_failed = _value("retry_failed", study_args.get("retry_failed", "false"))
    api.keys.boolean("retry_failed", retry_failed)
    storage = resolve_storage(study_args)
    launcher = _choice("launcher", study_args.get("launcher", "local"), LAUNCHERS)
    if launcher == "local" and ("partition" in study_args or "sbatch" in study_args):
        raise ConfigError("partition and sbatch apply to launcher=slurm")
    dry_run = _value("dry_run", study_args.get("dry_run", "false"))
    api.keys.boolean("dry_run", dry_run)
    if dry_run:  # the bench is read before every point is composed (a paper-scale grid takes a while)
        _framework.plan.check_bench(Path(study_args["bench"]) if study_args.get("bench") else None)
    sampler = _choice("sampler", data.get("sampler", "grid"), SAMPLERS)
    objective = _choice("objective", data.get("objective", "final"), OBJECTIVES)
    direction = _choice("direction", data.get("direction", "maximize"), DIRECTIONS)
    pruner = _choice("pruner", str(data.get("pruner", "none")), PRUNERS)
    trials = None
    if sampler == "tpe":
        trials = _positive_int("trials", _value("trials", study_args.get("trials", str(at_scale.get("trials", data.get("trials", 32))))))
    elif "trials" in study_args:
        raise ConfigError(f"trials applies to sampler=tpe studies; study {study} is a grid: it runs every point once")

    suffix = "" if scale == "paper" else f"_{scale}"
    out_dir = Path(study_args.get("out_dir") or Path("studies") / f"{study}_{env}{suffix}")
    base = [f"env={env}", *data.get("base", []), *at_scale.get("overrides", []), *user_overrides]
    if not any(o.startswith("progress=") for o in machine):
        machine.append("progress=false")
    spec = Study(study=study, description=str(data.get("description", "")), env=env, scale=scale, seeds=seeds,
                 workers=workers, storage=storage, out_dir=out_dir,
                 name=study_args.get("name") or f"{study}_{env}_{scale}", heartbeat=heartbeat,
                 retry_failed=retry_failed, sampler=sampler, objective=objective, direction=direction, pruner=pruner,
                 pruner_startup=_positive_int("pruner_startup", data.get("pruner_startup", 4)), base=base,
                 machine=machine, trials=trials, plot=dict(data.get("plot") or {}), launcher=launcher,
                 partition=study_args.get("partition") or None, sbatch=study_args.get("sbatch", "").split(),
                 dry_run=dry_run, bench=Path(study_args["bench"]) if study_args.get("bench") else None)
    if "logger=wandb" in machine and not any(o.startswith("wandb.group=") for o in machine):
        machine.append(f"wandb.group={spec.name}")  # the trials side by side in W&B: one group, the study's

    try:
        base_cfg = _framework.compose([*base, *machine])
    except ConfigError as e:
        raise ConfigError(f"study {study}: {e}") from None
    n_dims = _framework.action_dims(base_cfg) if data.get("clip_k") else None
    if sampler == "grid":
        points = []
        for grid in _grids(space):
            grid = {k: space_given.get(k, v) for k, v in grid.items()}
            if n_dims is not None and "k" in grid:
                grid["k"] = _clip_k(grid["k"], n_dims)
            points += [p for p in _expand(grid) if p not in points]
        spec.points = points
        if check:
            spec.point_configs = _composed_points(spec)
    else:
        if isinstance(space, list):
            raise ConfigError(f"study {study}: a tpe space is one mapping of keys to distributions")
        for key, value in space.items():
            dist_spec = space_given.get(key, value)
            if n_dims is not None and key == "k":
                dist_spec = _clip_k(dist_spec, n_dims) if isinstance(dist_spec, list) else {
                    **dist_spec, "high": min(dist_spec["high"], n_dims - 1)}
            dist = _distribution(key, dist_spec)
            ends = dist.choices if hasattr(dist, "choices") else (dist.low, dist.high)
            for value in ends:
                _validate(f"study {study}, {key}={format_value(value)}", [*base, f"{key}={format_value(value)}", *machine],
                          check)
            spec.distributions[key] = dist
    return spec

"""The command line: `python -m framework [key=value ...] [-m sweeps]`, through Hydra.

Every job a command line asks for is composed and checked before Hydra starts any of them
(`framework.api.compose_all`: keys, values, the env and the strategy's fit to it), so a misspelt
key, an unknown piece or a bad value stops at once with one line and exit code 2.
"""
from __future__ import annotations

import itertools
import shutil
import sys
from pathlib import Path

import hydra
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig

from framework import api
from framework.allocator import tune_allocator
from framework.build import describe_conditioning, run_config
from framework.config import CONF_DIR, GROUPS, check_group_choice, dataset_env_overrides, parse_overrides
from framework.errors import ConfigError, asks_for_help, print_error
from framework.naming import run_label
from framework.registry import STRATEGIES
from framework.results import RunDir, WriteFailed, check_writable


# Hydra's flags that take the next argument as their value (`--cfg job`), and --info's optional one.
VALUE_FLAGS = {"-c", "--cfg", "-p", "--package", "-cp", "--config-path", "-cn", "--config-name", "-cd",
               "--config-dir", "--experimental-rerun"}
INFO_FLAGS, INFO_VALUES = {"-i", "--info"}, {"all", "config", "defaults", "defaults-tree", "plugins", "searchpath"}


def override_args(argv: list[str]) -> list[str]:
    """The key=value overrides of a command line: its arguments less Hydra's flags and their values."""
    overrides, skip = [], False
    for i, arg in enumerate(argv):
        if skip:
            skip = False
        elif arg.startswith("-"):
            following = argv[i + 1] if i + 1 < len(argv) else ""
            skip = arg in VALUE_FLAGS or (arg in INFO_FLAGS and following in INFO_VALUES)
        else:
            overrides.append(arg)
    return overrides


def expand_sweeps(argv: list[str]) -> list[list[str]]:
    """The jobs of a command line: one override list per point of its sweeps (Hydra's order)."""
    parsed = [o for o in parse_overrides(override_args(argv)) if not o.key_or_group.startswith("hydra")]
    choices = []
    for o in parsed:
        if not o.is_sweep_override():
            choices.append([o.input_line])
            continue
        values = list(o.sweep_string_iterator())
        if o.key_or_group in GROUPS:  # name the unknown option, not Hydra's "Could not load"
            for v in values:
                check_group_choice(o.key_or_group, v)
        prefix = o.input_line.split("=", 1)[0]
        choices.append([f"{prefix}={v}" for v in values])
    return [list(job) for job in itertools.product(*choices)]


def _hydra_dir(argv: list[str], key: str) -> str | None:
    """The value of a `hydra.run.dir=` / `hydra.sweep.dir=` argument, if given."""
    values = [a.split("=", 1)[1] for a in argv if a.startswith(f"{key}=")]
    if values and not values[-1]:
        raise ConfigError(f"{key} must be a directory path, got ''")
    return values[-1] if values else None


def _sweep_subdir(number: int, job: list[str], cfg: DictConfig) -> str:
    """A job's directory under an explicit hydra.sweep.dir, as framework/conf/config.yaml names it:
    <job number>_<algo>_<strategy>[_k<k>]_<env>_s<seed> (framework.naming.run_label, with the
    strategy file the job names, else the one its preset chose)."""
    strategy = next((a.split("=", 1)[1] for a in reversed(job) if a.startswith("strategy=")), None)
    return f"{number}_{run_label(cfg, strategy=strategy)}"


def warn_unread_strategy_keys(jobs: list[list[str]], cfgs: list[DictConfig]) -> None:
    """A root key of the strategies (`k`) that a job sets while its strategy reads none (k=5 with
    strategy=empty) changes nothing: one warning line on stderr per key and strategy, not an error,
    since a sweep over strategies may set k for those that read it."""
    strategy_keys = {key for name in STRATEGIES.names() for key in STRATEGIES.root_keys(name)}
    warned = set()
    for job, cfg in zip(jobs, cfgs):
        name = cfg.strategy.get("name")
        given = {arg.split("=", 1)[0].lstrip("+~") for arg in job}
        for key in sorted((given & strategy_keys) - set(STRATEGIES.root_keys(name))):
            if (key, name) in warned:
                continue
            warned.add((key, name))
            readers = ", ".join(n for n in STRATEGIES.names() if key in STRATEGIES.root_keys(n))
            print(f"warning: {key}={cfg[key]} has no effect: strategy={name} reads no {key} (the strategies "
                  f"that do: {readers})", file=sys.stderr)


def check_command_line(argv: list[str]) -> list[DictConfig]:
    """Compose and validate every job of this command line (all points of a sweep) before any runs,
    and the directories they will write: writable, not held by a live run, and (fresh runs) holding
    no earlier results unless overwrite=true. All before Hydra writes its .hydra/ folder anywhere.
    Returns the fresh jobs' configs ([] for resumes)."""
    multirun = any(a in ("-m", "--multirun") for a in argv)
    if not multirun:  # Hydra would refuse it later, over several lines (and show_mask would print every job)
        for o in parse_overrides(override_args(argv)):
            if o.is_sweep_override() and not o.key_or_group.startswith("hydra"):
                raise ConfigError(f"{o.input_line} is a sweep: add -m (python -m framework -m {o.input_line} ...), "
                                  "or give one value")
    jobs = expand_sweeps(argv)
    resumes = [job for job in jobs if any(a.startswith("resume=") for a in job)]
    if resumes:
        for job in resumes:
            run_dir = Path(next(a for a in job if a.startswith("resume=")).split("=", 1)[1])
            RunDir(run_dir).check_available(fresh=False, key="resume")
            api.resume_config(run_dir, [a for a in job if not a.startswith("resume=")])
        return []
    cfgs = api.compose_all(jobs)
    warn_unread_strategy_keys(jobs, cfgs)
    if any(cfg.show_mask for cfg in cfgs):
        if not all(cfg.show_mask for cfg in cfgs):
            raise ConfigError("show_mask=true prints the sets and runs nothing: sweep it with the other jobs "
                              "out (show_mask=true for every job, or none)")
        return cfgs  # nothing is written: the directories below are not checked
    owners: dict[Path, int] = {}
    for number, cfg in enumerate(cfgs):
        if cfg.out_dir is None:
            continue
        out_dir = Path(cfg.out_dir).absolute()
        if out_dir in owners:
            raise ConfigError(f"jobs {owners[out_dir]} and {number} of this sweep both write out_dir={cfg.out_dir}; "
                              "leave out_dir unset (Hydra gives each job its own directory) or sweep it too")
        owners[out_dir] = number
        RunDir(out_dir).check_available(fresh=True, overwrite=cfg.overwrite)
    if multirun:
        sweep_dir = _hydra_dir(argv, "hydra.sweep.dir")
        check_writable(Path(sweep_dir or "multirun"), "hydra.sweep.dir")
        if sweep_dir is not None and _hydra_dir(argv, "hydra.sweep.subdir") is None:
            for number, (job, cfg) in enumerate(zip(jobs, cfgs)):
                if cfg.out_dir is None:  # Hydra's job directory is the run's (config.yaml's sweep.subdir)
                    RunDir(Path(sweep_dir) / _sweep_subdir(number, job, cfg)).check_available(
                        fresh=True, overwrite=cfg.overwrite, key="hydra.sweep.dir")
    elif cfgs[0].out_dir is None:  # the run writes where Hydra puts it
        run_dir = _hydra_dir(argv, "hydra.run.dir")
        if run_dir is None:
            check_writable(Path("runs"), "out_dir")
        else:
            RunDir(run_dir).check_available(fresh=True, overwrite=cfgs[0].overwrite, key="hydra.run.dir")
    return cfgs


# What the run directory held before Hydra started (main), by absolute path, where the command line
# names it; a directory Hydra names itself (runs/<time>_..., a sweep's job) did not exist. And the
# folders Hydra's naming puts it in that did not exist either (runs/ on a first run).
_held_before: dict[Path, set[str]] = {}
_absent_before: set[Path] = set()


def _remove_what_hydra_made() -> None:
    """After a job that stopped before training (a bad dataset, say): Hydra's files for it (its
    .hydra/ and <job>.log) removed where this call made them, and the directory too where Hydra
    made it and it holds nothing else, so runs/ keeps only directories of runs."""
    hydra_cfg = HydraConfig.get()
    run_dir = Path(hydra_cfg.runtime.output_dir).absolute()
    held = _held_before.get(run_dir)
    made = {".hydra", f"{hydra_cfg.job.name}.log"} - (held or set())
    present = {p.name for p in run_dir.iterdir()} if run_dir.is_dir() else set()
    if held is None and not present <= made:
        return  # a directory of Hydra's naming that something else writes into: left as it is
    for name in made & present:
        path = run_dir / name
        shutil.rmtree(path) if path.is_dir() else path.unlink()
    if held is None:
        run_dir.rmdir()
        if run_dir.parent in _absent_before and not any(run_dir.parent.iterdir()):
            run_dir.parent.rmdir()


@hydra.main(config_path=str(CONF_DIR), config_name="config", version_base=None)
def hydra_entry(cfg: DictConfig) -> None:
    tune_allocator()  # keep freed update buffers for reuse instead of page-faulting them in again
    try:
        if cfg.resume:
            overrides = [o for o in HydraConfig.get().overrides.task if not o.startswith("resume=")]
            api.resume(cfg.resume, overrides)
        else:
            api.run(cfg, out_dir=cfg.out_dir)
    except ConfigError as e:  # found before training started
        _remove_what_hydra_made()
        print_error(e)
        sys.exit(2)
    except api.Stop as e:
        print(str(e), file=sys.stderr)
        sys.exit(e.code)
    except WriteFailed as e:  # a full disk, say: the files written before are intact
        print_error(e)
        sys.exit(1)


def main(argv: list[str] | None = None) -> None:
    argv = list(sys.argv[1:] if argv is None else argv)
    if asks_for_help(argv):  # Hydra's help: the config groups, their options and the default config
        sys.argv = [sys.argv[0], "--help"]
        hydra_entry()
        return
    try:
        given = {o.key_or_group: o.value() for o in parse_overrides(override_args(argv))}
        if given.get("resume") and given.get("show_mask") is True:  # a run's final sets; nothing runs
            print(describe_conditioning(run_config(given["resume"]), run_dir=given["resume"]))
            return
        cfgs = check_command_line(argv)
        if cfgs and cfgs[0].show_mask:  # each job's C_i printed, and nothing else: no run directory
            jobs = expand_sweeps(argv) if len(cfgs) > 1 else [[]]
            print("\n\n".join((f"#{n} {' '.join(job)}\n" if len(cfgs) > 1 else "") + describe_conditioning(cfg)
                               for n, (job, cfg) in enumerate(zip(jobs, cfgs))))
            return
        # `dataset=` without an env: the env the dataset was made on, as compose takes it.
        argv += dataset_env_overrides(parse_overrides(override_args(argv)))
        for arg in argv:
            if arg.startswith("resume="):
                # Continue in the run's own directory, without a second .hydra folder.
                argv += [f"hydra.run.dir={arg.split('=', 1)[1]}", "hydra.output_subdir=null"]
        single = not any(a in ("-m", "--multirun") for a in argv)
        out_dirs = [a.split("=", 1)[1] for a in argv if a.startswith("out_dir=")]
        if single and out_dirs and _hydra_dir(argv, "hydra.run.dir") is None:
            argv.append(f"hydra.run.dir={out_dirs[-1]}")  # Hydra's .hydra/ and log beside the results, not in runs/
        run_dir = _hydra_dir(argv, "hydra.run.dir")
        if single and run_dir is not None and Path(run_dir).is_dir():
            _held_before[Path(run_dir).absolute()] = {p.name for p in Path(run_dir).iterdir()}
        if single and run_dir is None and not Path("runs").exists():  # conf/config.yaml's hydra.run.dir
            _absent_before.add(Path("runs").absolute())
    except ConfigError as e:
        print_error(e)
        sys.exit(2)
    # Hydra's parser wants its flags before the overrides; accept `... algo=decqn -m seed=0,1` as typed.
    multirun = [a for a in argv if a in ("-m", "--multirun")]
    sys.argv = [sys.argv[0], *multirun, *(a for a in argv if a not in multirun)]
    hydra_entry()

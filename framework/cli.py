"""The command line: `python -m framework [key=value ...] [-m sweeps]`, through Hydra.

Every job a command line asks for is composed and checked before Hydra starts any of them, so
a misspelt key, an unknown piece or a bad value stops at once with one line and exit code 2.
"""
from __future__ import annotations

import difflib
import itertools
import sys
from pathlib import Path

import hydra
from omegaconf import DictConfig, OmegaConf

from framework.config import validate
from framework.errors import ConfigError

CONF_DIR = Path(__file__).parent / "conf"
GROUPS = ("algo", "env", "strategy")
RESUME_OVERRIDABLE = ("total_steps", "progress", "device")


def group_options(group: str) -> list[str]:
    return sorted(p.stem for p in (CONF_DIR / group).glob("*.yaml"))


def _leaf_keys(cfg) -> list[str]:
    """Every key path of a config ("critic", "critic.lr", ...), without resolving interpolations."""
    def walk(node: dict, prefix: str) -> list[str]:
        keys = []
        for key, value in node.items():
            keys.append(f"{prefix}{key}")
            if isinstance(value, dict):
                keys += walk(value, f"{prefix}{key}.")
        return keys

    return walk(OmegaConf.to_container(cfg, resolve=False), "")


def _check_keys(cfg: DictConfig, overrides) -> None:
    for o in overrides:
        key = o.key_or_group
        if key in GROUPS or key.startswith("hydra") or o.input_line.startswith(("+", "~")):
            continue
        known = _leaf_keys(cfg)
        if key not in known:
            close = difflib.get_close_matches(key, known, n=1)
            hint = f"; did you mean '{close[0]}'?" if close else "; see framework/conf/config.yaml"
            raise ConfigError(f"unknown key '{key}'{hint}")


def check_command_line(argv: list[str]) -> None:
    """Compose and validate every job of this command line (all points of a sweep)."""
    from hydra import compose, initialize_config_dir
    from hydra.core.override_parser.overrides_parser import OverridesParser
    from hydra.errors import HydraException

    args = [a for a in argv if not a.startswith("-")]
    try:
        parsed = OverridesParser.create().parse_overrides(args)
    except HydraException as e:
        raise ConfigError(f"cannot parse the command line: {str(e).splitlines()[0]}") from None
    choices = []
    for o in parsed:
        if o.key_or_group.startswith("hydra"):
            continue
        values = list(o.sweep_string_iterator()) if o.is_sweep_override() else [None]
        if o.key_or_group in GROUPS:
            allowed = group_options(o.key_or_group)
            for v in values if values != [None] else [o.value()]:
                if v not in allowed:
                    raise ConfigError(f"unknown {o.key_or_group} '{v}'; allowed: {', '.join(allowed)}")
        prefix = o.input_line.split("=", 1)[0]
        choices.append([o.input_line] if values == [None] else [f"{prefix}={v}" for v in values])
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base=None):
        for job in itertools.product(*choices):
            try:
                # Keys are checked against the config the chosen pieces compose, so a misspelt
                # key gets a suggestion instead of Hydra's "Could not override".
                pieces = compose("config", overrides=[a for a in job if a.split("=", 1)[0] in GROUPS])
                _check_keys(pieces, parsed)
                cfg = compose("config", overrides=list(job))
            except HydraException as e:
                raise ConfigError(str(e).strip().splitlines()[0]) from None
            if not cfg.resume:
                validate(cfg)


def _resume_config(cfg: DictConfig) -> DictConfig:
    from hydra.core.hydra_config import HydraConfig

    path = Path(cfg.resume) / "config.yaml"
    try:
        saved = OmegaConf.load(path)
    except Exception as e:  # noqa: BLE001  (any unreadable file is the same user error)
        raise ConfigError(f"resume: cannot read {path}: {type(e).__name__}") from None
    current = {k for k in _leaf_keys(cfg) if k not in ("resume", "out_dir")}
    missing = sorted(current - set(_leaf_keys(saved))) if isinstance(saved, DictConfig) else ["(all)"]
    if missing:
        raise ConfigError(f"resume: {path} is not a run config of this version (missing key '{missing[0]}')")
    for override in HydraConfig.get().overrides.task:
        key = override.split("=", 1)[0]
        if key == "resume":
            continue
        if key not in RESUME_OVERRIDABLE:
            raise ConfigError(f"resume: only {', '.join(RESUME_OVERRIDABLE)} can be changed when resuming, got '{key}'")
        saved[key] = cfg[key]
    validate(saved)
    return saved


@hydra.main(config_path=str(CONF_DIR), config_name="config", version_base=None)
def hydra_entry(cfg: DictConfig) -> None:
    from framework.allocator import tune_allocator
    from framework.train import Stop, Trainer, describe_conditioning

    tune_allocator()  # keep freed update buffers for reuse instead of page-faulting them in again
    try:
        if cfg.show_mask:
            print(describe_conditioning(cfg))
        elif cfg.resume:
            saved = _resume_config(cfg)
            Trainer(saved, cfg.resume).train(resume=True)
        else:
            validate(cfg)
            Trainer(cfg, cfg.out_dir).train()
    except ConfigError as e:
        print(f"error: {e}", file=sys.stderr)
        sys.exit(2)
    except Stop as e:
        print(str(e), file=sys.stderr)
        sys.exit(e.code)


def main(argv: list[str] | None = None) -> None:
    argv = list(sys.argv[1:] if argv is None else argv)
    try:
        check_command_line(argv)
        for arg in argv:
            if arg.startswith("resume="):
                run_dir = Path(arg.split("=", 1)[1])
                for name in ("config.yaml", "checkpoint.pt"):
                    if not (run_dir / name).is_file():
                        raise ConfigError(f"resume: {run_dir} has no {name}; pass a run directory")
                # Continue in the run's own directory, without a second .hydra folder.
                argv += [f"hydra.run.dir={run_dir}", "hydra.output_subdir=null"]
    except ConfigError as e:
        print(f"error: {e}", file=sys.stderr)
        sys.exit(2)
    # Hydra's parser wants its flags before the overrides; accept `... algo=decqn -m seed=0,1` as typed.
    multirun = [a for a in argv if a in ("-m", "--multirun")]
    sys.argv = [sys.argv[0], *multirun, *(a for a in argv if a not in multirun)]
    hydra_entry()

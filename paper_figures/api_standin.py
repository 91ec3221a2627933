"""A stand-in for `framework.api` (compose, compose_all, run, resume, load_runs) with the same
contract, used only until the lead's `framework/api.py` lands; `paper_figures.common` imports
the real module when it exists. Delete this file then.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from omegaconf import OmegaConf

import framework
from framework.config import validate
from framework.errors import ConfigError
from framework.results import load_runs  # noqa: F401  (re-exported: api.load_runs)
from framework.train import Trainer

CONF_DIR = Path(framework.__file__).parent / "conf"
RESUMABLE = ("total_steps", "progress", "device")


@dataclass
class RunResult:
    run_dir: Path
    metrics: list[dict]
    stopped: bool = False


def compose(overrides):
    from hydra import compose as hydra_compose, initialize_config_dir
    from hydra.errors import HydraException

    try:
        with initialize_config_dir(config_dir=str(CONF_DIR), version_base=None):
            cfg = hydra_compose("config", overrides=list(overrides))
    except HydraException as e:
        raise ConfigError(str(e).strip().splitlines()[0]) from None
    validate(cfg)
    return cfg


def compose_all(jobs):
    return [compose(job) for job in jobs]


def run(cfg, out_dir, callbacks=()):
    return RunResult(Path(out_dir), Trainer(cfg, out_dir).train())


def resume(run_dir, overrides=(), callbacks=()):
    saved = OmegaConf.load(Path(run_dir) / "config.yaml")
    for override in overrides:
        key, value = override.split("=", 1)
        if key not in RESUMABLE:
            raise ConfigError(f"resume: only {', '.join(RESUMABLE)} can be changed when resuming, got '{key}'")
        OmegaConf.update(saved, key, OmegaConf.create(f"v: {value}").v)  # parsed as YAML, as Hydra does
    return RunResult(Path(run_dir), Trainer(saved, run_dir).train(resume=True))

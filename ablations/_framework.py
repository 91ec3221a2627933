"""The framework functions a study calls, in one place: compose, run, action_dims.

Studies use the framework's public API (`framework.api`: compose a validated config, run it
with a callback after every evaluation). Until that API has landed this module holds its
stand-ins: the command line's checks for compose, and the trainer with its evaluation hooked
for run. `action_dims` (N, to clip k to N-1) builds the env once: the API offers no env spec.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Callable

from omegaconf import DictConfig

from framework.errors import ConfigError

# on_eval(step, metrics row) -> True stops the run (a pruned trial)
OnEval = Callable[[int, dict], bool]


@dataclass
class RunOutcome:
    rows: list[dict]  # the run's metrics.csv rows
    stopped: bool     # on_eval ended it early


def compose(overrides: list[str]) -> DictConfig:
    """The validated config `python -m framework <overrides>` would run; ConfigError (one line) if not."""
    from hydra import compose as hydra_compose, initialize_config_dir
    from hydra.errors import HydraException

    from framework.cli import CONF_DIR, check_command_line

    check_command_line(list(overrides))
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base=None):
        try:
            return hydra_compose("config", overrides=list(overrides))
        except HydraException as e:
            raise ConfigError(str(e).strip().splitlines()[0]) from None


def action_dims(cfg: DictConfig) -> int:
    from framework.envs import make_env

    return make_env(cfg.env, 0, cfg.action_space).n_dims


class _Stopped(Exception):
    pass


def run(cfg: DictConfig, out_dir: Path, on_eval: OnEval) -> RunOutcome:
    """Train `cfg` in this process into `out_dir`, calling on_eval after every evaluation."""
    from framework.train import Stop, Trainer

    class HookedTrainer(Trainer):
        def _evaluate(self, window: dict) -> None:
            super()._evaluate(window)
            if on_eval(self.state.step, self.state.metrics[-1]):
                raise _Stopped

    trainer = HookedTrainer(cfg, out_dir)
    try:
        trainer.train()
    except _Stopped:
        return RunOutcome(list(trainer.state.metrics), True)
    except Stop as e:
        if e.code == 130:  # the trainer's own Ctrl-C handler: the study stops too
            raise KeyboardInterrupt from None
        raise
    return RunOutcome(list(trainer.state.metrics), False)

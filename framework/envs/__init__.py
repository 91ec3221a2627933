"""Environments: continuous-control tasks behind integer bin-index actions.

`make_env(env_cfg, seed)` builds a FactorisedEnv from the `env` config group: dm_control tasks
(`suite: dmc`, `domain`, `task`) or any gymnasium env with a bounded Box action space
(`suite: gym`, `id`), plus `bins` (default 3) and `action_repeat` (default 1).
"""
from __future__ import annotations

from typing import Any

from framework.envs import dmc, gym  # noqa: F401  (both register their suite on import)
from framework.envs.base import FactorisedEnv, cfg_get, check_int
from framework.envs.structure import EnvStructure
from framework.errors import ConfigError
from framework.registry import ENV_SUITES

__all__ = ["make_env", "FactorisedEnv", "EnvStructure"]


def make_env(env_cfg: Any, seed: int) -> FactorisedEnv:
    """Build the env named by `env_cfg`; its first reset() (without a seed) uses `seed`.

    Raises ConfigError (one line, naming the key) on bad input, before building anything.
    """
    check_int(env_cfg, "bins", 3, 2)
    check_int(env_cfg, "action_repeat", 1, 1)
    suite = cfg_get(env_cfg, "suite")
    if suite is None:
        raise ConfigError(f"env.suite is required; allowed: {', '.join(ENV_SUITES.names())}")
    return ENV_SUITES.get(str(suite))(env_cfg, seed)

"""Environments: continuous-control tasks behind integer bin-index actions.

`make_env(env_cfg, seed)` builds a FactorisedEnv from the `env` config group: dm_control tasks
(`suite: dmc`, `domain`, `task`) or any gymnasium env with a bounded Box action space
(`suite: gym`, `id`), plus `bins` (default 3), `action_repeat` (default 1) and `action_cost`
(default 0: reward minus action_cost * mean squared action per step, FactorisedEnv).
Coordination tasks with a known coupling graph (`suite: coord`, `structure`, env=coord_*): coord.py.
`action_space="continuous"` (the root key an algorithm preset sets) gives the continuous-action
variant of the same env instead: floats in [-1, 1]^N rescaled to the env's bounds, `bins` unused.
"""
from __future__ import annotations

from typing import Any

from framework.envs import coord, dmc, gym  # noqa: F401  (each registers its suite on import)
from framework.envs.base import FactorisedEnv, cfg_get, check_action_cost, check_int
from framework.envs.mujoco_log import route_mujoco_warnings
from framework.envs.structure import EnvStructure
from framework.errors import ConfigError
from framework.registry import ENV_SUITES

__all__ = ["make_env", "env_label", "FactorisedEnv", "EnvStructure", "ACTION_SPACES"]


ACTION_SPACES = ("discrete", "continuous")


DEFAULT_BINS = 3


def env_bins(env_cfg: Any) -> int:
    """The bins per dimension an env of `env_cfg` is built with: env.bins, DEFAULT_BINS where null."""
    return check_int(env_cfg, "bins", DEFAULT_BINS, 2)


def make_env(env_cfg: Any, seed: int, action_space: str = "discrete", render: bool = False,
             width: int | None = None, height: int | None = None) -> FactorisedEnv:
    """Build the env named by `env_cfg`; its first reset() (without a seed) uses `seed`.
    `action_space`: "discrete" (bin indices) or "continuous" ([-1, 1]^N, see FactorisedEnv).
    `render`: an env whose `frames()` can draw it (gymnasium's render_mode="rgb_array", at `width` x
    `height` where the env takes a size); dm_control tasks draw from their physics either way.

    Raises ConfigError (one line, naming the key) on bad input, before building anything.
    """
    if action_space not in ACTION_SPACES:
        raise ConfigError(f"action_space must be one of {', '.join(ACTION_SPACES)}, got {action_space!r}")
    bins = env_bins(env_cfg)
    action_repeat = check_int(env_cfg, "action_repeat", 1, 1)
    action_cost = check_action_cost(env_cfg)
    suite = cfg_get(env_cfg, "suite")
    if suite is None:
        raise ConfigError(f"env.suite is required; allowed: {', '.join(ENV_SUITES.names())}")
    route_mujoco_warnings()  # before the model compiles: compiling can warn
    # A suite's builder reads its own keys (domain/task, id); bins and action_repeat come checked.
    builder = ENV_SUITES.get(str(suite))
    env = (builder(env_cfg, seed, bins, action_repeat, render=True, width=width, height=height) if render
           else builder(env_cfg, seed, bins, action_repeat))
    route_mujoco_warnings()  # again: importing dm_control (on the first dmc env) installs its own handler
    if action_cost:
        env.set_action_cost(action_cost)
    return env.use_continuous_actions() if action_space == "continuous" else env


def env_label(env_cfg: Any) -> str:
    """The env as the command line names it: `env.id` for gym, `<domain>_<task>` for dm_control,
    `coord_<structure>` for a coordination task."""
    env_id, domain, task = (cfg_get(env_cfg, key) for key in ("id", "domain", "task"))
    if env_id:
        return str(env_id)
    if cfg_get(env_cfg, "suite") == "coord":
        return f"coord_{cfg_get(env_cfg, 'structure')}"
    return f"{domain}_{task}" if domain and task else "this environment"

"""A validated config -> the run's pieces: its env, the strategy's conditioning, the agent, the source.

`check_buildable(cfg)` builds the env and the conditioning once per distinct env config in this
process, so env keys (`env.bins`, gym ids) and a strategy that does not fit the env fail when a
config is composed, not when a sweep's job comes up.
"""
from __future__ import annotations

import torch
from omegaconf import OmegaConf

import framework.agents  # noqa: F401  (registers the agent kinds)
import strategies  # noqa: F401  (registers the strategies)
from framework.datasets.source import DatasetSource
from framework.envs import env_label, make_env
from framework.registry import AGENTS, STRATEGIES
from framework.sources import OnlineSource
from strategies.show import format_mask


def build_conditioning(cfg, env):
    """The strategy's boolean mask [N, N], or its learned context module built for this env."""
    built = STRATEGIES.get(cfg.strategy.name)(cfg, env.n_dims, env.structure)
    return built if isinstance(built, torch.Tensor) else built(obs_dim=env.obs_dim)


def build_agent(cfg, env, device: torch.device):
    """The agent kind the preset names (registry AGENTS): discrete agents take the bin table and the
    strategy's conditioning, continuous ones ([-1, 1]^N actions) the number of dimensions."""
    agent_class = AGENTS.get(cfg.agent)
    if cfg.action_space == "continuous":
        return agent_class(cfg, env.obs_dim, env.n_dims, device)
    return agent_class(cfg, env.obs_dim, env.bin_values, build_conditioning(cfg, env), device)


def build_source(cfg, env, agent):
    """The source the config asks for: online unless a dataset is named."""
    if cfg.get("dataset"):
        return DatasetSource(cfg, env, agent)
    return OnlineSource(cfg, env, agent)


def describe_conditioning(cfg) -> str:
    """The text `show_mask=true` prints: each dimension's C_i on this env."""
    env = make_env(cfg.env, 0)
    built = build_conditioning(cfg, env)
    learned = not isinstance(built, torch.Tensor)
    mask = built.mask if learned else built
    note = " (learned: attention weights over these)" if learned else ""
    header = f"strategy={cfg.strategy.name} k={cfg.k} on {env_label(cfg.env)}: C_i per row, N={env.n_dims}{note}"
    return header + "\n" + format_mask(mask, env.structure.actuator_names)


_built_envs: dict[str, object] = {}  # checking only: one env per distinct env config in this process


def built_env(cfg):
    """The env the config names, built once per distinct env config in this process."""
    key = OmegaConf.to_yaml(cfg.env) + cfg.action_space
    if key not in _built_envs:
        _built_envs[key] = make_env(cfg.env, 0, cfg.action_space)
    return _built_envs[key]


def check_buildable(cfg) -> None:
    """Build the env the config names and, for discrete agents, the strategy's conditioning on it."""
    env = built_env(cfg)
    if cfg.action_space == "discrete":
        build_conditioning(cfg, env)

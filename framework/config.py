"""Checks on a composed config, run before any work starts: one ConfigError line per problem."""
from __future__ import annotations

import torch
from omegaconf import DictConfig

from framework.errors import ConfigError

POSITIVE_INTS = ("total_steps", "eval_every", "eval_episodes", "batch_size", "n_step", "replay_capacity",
                 "checkpoint_every", "log_every", "critic.ensemble", "critic.hidden", "critic.layers",
                 "actor_freq")
NON_NEGATIVE_INTS = ("warmup_steps", "seed")


def get(cfg: DictConfig, key: str):
    node = cfg
    for part in key.split("."):
        node = node[part]
    return node


def _is_int(value) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def _check_range(cfg, key: str, low: float, high: float, low_open: bool = True) -> None:
    value = get(cfg, key)
    ok = isinstance(value, (int, float)) and not isinstance(value, bool) and value <= high and (
        value > low if low_open else value >= low)
    if not ok:
        bracket = "(" if low_open else "["
        raise ConfigError(f"{key} must be a number in {bracket}{low}, {high}], got {value!r}")


def resolve_device(name: str) -> torch.device:
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    if name == "cuda" and not torch.cuda.is_available():
        raise ConfigError("device=cuda but no CUDA device is available; use device=cpu or device=auto")
    if name not in ("cpu", "cuda"):
        raise ConfigError(f"device must be one of auto, cpu, cuda, got '{name}'")
    return torch.device(name)


def validate(cfg: DictConfig) -> None:
    """Value checks that Hydra's schema-free composition cannot make."""
    import strategies  # noqa: F401  (registers the strategies)
    from framework.registry import ACTOR_RULES, EXTRA_LOSSES, STRATEGIES
    from framework.template import LOSS_MODES  # importing the template registers rules and losses

    for key in POSITIVE_INTS:
        value = get(cfg, key)
        if not _is_int(value) or value <= 0:
            raise ConfigError(f"{key} must be a positive integer, got {value!r}")
    for key in NON_NEGATIVE_INTS:
        value = get(cfg, key)
        if not _is_int(value) or value < 0:
            raise ConfigError(f"{key} must be a non-negative integer, got {value!r}")
    _check_range(cfg, "gamma", 0.0, 1.0)
    _check_range(cfg, "critic.tau", 0.0, 1.0)
    _check_range(cfg, "critic.lr", 0.0, float("inf"))
    _check_range(cfg, "updates_per_step", 0.0, float("inf"))
    _check_range(cfg, "explore.epsilon_start", 0.0, 1.0, low_open=False)
    _check_range(cfg, "explore.epsilon_min", 0.0, 1.0, low_open=False)
    _check_range(cfg, "explore.epsilon_decay", 0.0, 1.0)
    if cfg.threads is not None and (not _is_int(cfg.threads) or cfg.threads <= 0):
        raise ConfigError(f"threads must be a positive integer or null, got {cfg.threads!r}")
    if cfg.critic.grad_clip is not None:
        _check_range(cfg, "critic.grad_clip", 0.0, float("inf"))
    if cfg.batch_size > cfg.replay_capacity:
        raise ConfigError(f"batch_size ({cfg.batch_size}) must not exceed replay_capacity ({cfg.replay_capacity})")
    if cfg.critic.loss_mode not in LOSS_MODES:
        raise ConfigError(f"critic.loss_mode must be one of {', '.join(LOSS_MODES)}, got '{cfg.critic.loss_mode}'")
    STRATEGIES.get(cfg.strategy.name)
    ACTOR_RULES.get(cfg.actor.rule)
    for name in cfg.extra_losses:
        EXTRA_LOSSES.get(name)
    resolve_device(cfg.device)

"""A row's config, agent and batches, built without an environment: the config is composed
exactly as the command line composes it, the agent sees only the shape (obs_dim, n_dims)."""
from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import torch

from framework import config
from framework.bench.offline import config_overrides
from framework.bench.settings import AlgoSpec, BenchSettings
from framework.build import build_conditioning
from framework.envs.structure import EnvStructure
from framework.registry import AGENTS


def compose_cfg(overrides):
    """The config `python -m framework <overrides>` would run."""
    return config.compose(overrides)


def row_overrides(settings: BenchSettings, spec: AlgoSpec, device: torch.device, fp32_eager: bool = False) -> list[str]:
    """The row's config overrides; `fp32_eager` drops the bench's precision and compile choice."""
    o = [*spec.overrides, f"batch_size={settings.batch}", f"critic.ensemble={settings.ensemble}",
         f"device={device.type}", f"seed={settings.seed}"]
    if not fp32_eager:
        o += [f"precision={settings.dtype}", f"compile={str(settings.compile).lower()}"]
        if settings.dtype == "bf16":  # the bench measures bf16 where asked, native or not (its header says which)
            o.append("precision_force=true")
    if settings.hidden is not None:
        o += [f"critic.hidden={settings.hidden}", f"actor.hidden={settings.hidden}"]
    if settings.layers is not None:
        o += [f"critic.layers={settings.layers}", f"actor.layers={settings.layers}"]
    return o + config_overrides(spec.preset) + list(settings.overrides)


def build_agent(cfg, obs_dim: int, n_dims: int, bins: int, device: torch.device, seed: int):
    if cfg.compile is True:
        # One process builds many agents; Dynamo caches compiled code per function (all critics
        # share Critic.forward) and falls back to eager past its recompile limit. A training run
        # has one agent and stays well under it. The on-disk graph cache keeps recompiling quick.
        torch._dynamo.reset()
    torch.manual_seed(seed)
    shape_env = SimpleNamespace(obs_dim=obs_dim, n_dims=n_dims,
                                structure=EnvStructure(actuator_names=tuple(f"a{i}" for i in range(n_dims))))
    conditioning = build_conditioning(cfg, shape_env)
    bin_values = np.tile(np.linspace(-1.0, 1.0, bins, dtype=np.float32), (n_dims, 1))
    return AGENTS.get(cfg.agent)(cfg, obs_dim, bin_values, conditioning, device)  # template, or BC's actor_only


def make_batches(n: int, batch: int, obs_dim: int, n_dims: int, bins: int, discount: float,
                 device: torch.device, seed: int) -> list[dict]:
    """`n` fixed random batches (seeded, the same for every row of a shape), on `device`."""
    g = torch.Generator().manual_seed(seed)
    out = []
    for _ in range(n):
        b = {"obs": torch.randn(batch, obs_dim, generator=g),
             "action": torch.randint(0, bins, (batch, n_dims), generator=g),
             "reward": torch.randn(batch, generator=g),
             "discount": torch.full((batch,), discount),
             "next_obs": torch.randn(batch, obs_dim, generator=g)}
        out.append({k: v.to(device) for k, v in b.items()})
    return out

"""`--drift-updates`: how far the bf16/compile variant's losses drift from fp32 eager's."""
from __future__ import annotations

import numpy as np
import torch

from framework.bench.build import build_agent, compose_cfg, make_batches, row_overrides
from framework.bench.settings import AlgoSpec, BenchSettings

DRIFT_KEYS = ("critic_loss", "actor_loss")


def _losses_drift(ref: list[dict], var: list[dict]) -> dict:
    """Relative differences of the total critic and actor losses, update by update, and of their
    means over all updates."""
    rels, means = [], {}
    for key in DRIFT_KEYS:
        pairs = [(a[key], b[key]) for a, b in zip(ref, var) if key in a and key in b]
        if not pairs:
            continue
        rels += [abs(v - r) / max(abs(r), 1e-6) for r, v in pairs]
        mr, mv = np.mean([p[0] for p in pairs]), np.mean([p[1] for p in pairs])
        means[key] = float(abs(mv - mr) / max(abs(mr), 1e-6))
    worst = max(rels) if rels else 0.0
    return {"updates": len(ref), "max_rel": worst, "median_rel": float(np.median(rels)) if rels else 0.0,
            "mean_loss_rel": means, "ok": worst <= 0.01}


def loss_drift(settings: BenchSettings, spec: AlgoSpec, shape, device: torch.device, n_updates: int) -> dict:
    """fp32 eager vs this run's precision/compile variant: same weights, batches and random draws.
    Every update gets a fresh batch, as from replay: on a few repeated batches the critic loss
    collapses towards zero (memorised), and the relative difference of that residual grows
    without saying anything about the arithmetic (the per-dimension rows of
    framework/bench/README.md#update-throughput-and-the-speed-up-over-a-straightforward-update)."""
    name, obs_dim, n_dims = shape
    logs = []
    for fp32_eager in (True, False):
        cfg = compose_cfg(row_overrides(settings, spec, device, fp32_eager=fp32_eager))
        agent = build_agent(cfg, obs_dim, n_dims, settings.bins, device, settings.seed)
        log = []
        for u in range(n_updates):
            (batch,) = make_batches(1, settings.batch, obs_dim, n_dims, settings.bins, cfg.gamma ** cfg.n_step,
                                    device, settings.seed + 1 + u)
            torch.manual_seed(settings.seed + 1000 + u)
            log.append(agent.update(batch))
        logs.append(log)
        del agent
    return _losses_drift(*logs)

"""`cql`: DecQN-CQL's per-dimension conservative penalty (Beeson et al. 2024), a critic-side term:

    alpha * mean_{batch, i} [ logsumexp_b Ubar_i(s, b) - Ubar_i(s, a_D,i) ]

with Ubar the mean of the online critics' utilities and a_D the dataset's bins. It pushes down
the utilities of bins the dataset never took at s relative to the one it did.
"""
from __future__ import annotations

from dataclasses import dataclass

import torch

from framework.interfaces import UpdateContext
from framework.keys import INF, key, number_in, piece_keys
from framework.registry import EXTRA_LOSSES


def cql_penalty(q: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
    """q [K, B, N, bins], action [B, N] bins -> the unweighted penalty (a scalar)."""
    q_mean = q.mean(0)  # [B, N, bins]
    taken = q_mean.gather(-1, action.unsqueeze(-1)).squeeze(-1)
    return (torch.logsumexp(q_mean, -1) - taken).mean()


@piece_keys("cql")
@dataclass
class CQLKeys:
    alpha: float = key(0.25, number_in(0.0, INF, low_open=False))  # the penalty's weight (Beeson et al. 2024, DMC)


@EXTRA_LOSSES.register("cql")
class CQLPenalty:
    name = "cql"
    adds_to = "critic"
    offline = True

    def __init__(self, cfg, agent):
        self.alpha = float(cfg.cql.alpha)

    def __call__(self, ctx: UpdateContext) -> torch.Tensor:
        return self.alpha * cql_penalty(ctx.q, ctx.action)

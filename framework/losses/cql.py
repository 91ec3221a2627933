"""`cql`: DecQN-CQL's per-dimension conservative penalty (Beeson et al. 2024), a critic-side term:

    alpha * mean_{batch, i} [ logsumexp_b Ubar_i(s, b) - Ubar_i(s, a_D,i) ]

with Ubar the mean of the online critics' utilities and a_D the dataset's bins. It pushes down
the utilities of bins the dataset never took at s relative to the one it did.
"""
from __future__ import annotations

import torch

from framework.registry import EXTRA_LOSSES
from framework.interfaces import UpdateContext


def cql_penalty(q: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
    """q [K, B, N, bins], action [B, N] bins -> the unweighted penalty (a scalar)."""
    q_mean = q.mean(0)  # [B, N, bins]
    taken = q_mean.gather(-1, action.unsqueeze(-1)).squeeze(-1)
    return (torch.logsumexp(q_mean, -1) - taken).mean()


@EXTRA_LOSSES.register("cql")
class CQLPenalty:
    name = "cql"
    adds_to = "critic"
    offline = True

    def __init__(self, cfg, agent):
        self.alpha = float(cfg.cql.alpha)

    def __call__(self, ctx: UpdateContext) -> torch.Tensor:
        return self.alpha * cql_penalty(ctx.q, ctx.action)

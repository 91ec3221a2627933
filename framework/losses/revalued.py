"""REValueD's regulariser (Ireland & Montana 2024), an extra critic loss term:

    beta * mean_i w_i (U_i(s, a_i) - U_i_target(s, a_i))^2,   w_i = 1 - exp(-|y - U_i(s, a_i)|)

with w_i detached, per ensemble member against that member's own target network, averaged
over members, batch and dimensions. The weight grows with a dimension's own TD error (w_i near 1
where |y - U_i| is large, near 0 where it is small): a utility that one update would move far, as
when other dimensions' exploratory actions make the shared target y a poor fit for it, is held
near its target network's value; a utility that already fits y is left to the TD loss.
"""
from __future__ import annotations

from dataclasses import dataclass

import torch

from framework.interfaces import UpdateContext
from framework.keys import INF, key, number_in, piece_keys
from framework.registry import EXTRA_LOSSES


@piece_keys("revalued")
@dataclass
class REValueDKeys:
    beta: float = key(0.5, number_in(0.0, INF, low_open=False))  # the regulariser's weight (the paper's value is not public)


@EXTRA_LOSSES.register("revalued")
class REValueDRegulariser:
    name = "revalued"
    adds_to = "critic"

    def __init__(self, cfg, agent):
        self.beta = float(cfg.revalued.beta)
        self.agent = agent

    def __call__(self, ctx: UpdateContext) -> torch.Tensor:
        with torch.no_grad():
            target_q = self.agent.critic_target(ctx.obs, ctx.action_values)
            target_taken = target_q.gather(-1, ctx.action.expand(target_q.shape[0], -1, -1).unsqueeze(-1))
            weight = 1.0 - torch.exp(-(ctx.per_dimension_targets - ctx.q_taken).abs())
        return self.beta * (weight * (ctx.q_taken - target_taken.squeeze(-1)).square()).mean()

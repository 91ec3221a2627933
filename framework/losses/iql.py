"""DecQN-IQL (Beeson et al. 2024), its loss term `iql`: V(s) learnt by expectile regression (the rule
`iql` in framework/rules/iql.py bootstraps from it and extracts the policy per dimension).

    Qhat(s, a_D) = mean_k mean_i Ubar'_{k,i}(s, a_D,i)       (target critics, dataset bins)
    e = Qhat(s, a_D) - V(s);   L_V = mean_batch |tau - 1(e < 0)| e^2      (tau = iql.expectile)
    critic target: y = r + gamma^n (1 - d) V(s_n)                          (the rule's next_values)
    acting: a_i = argmax_b [ Ubar_i(s, b) / lambda + log pi_BC,i(b | s) ]  (lambda = iql.temperature)
with Ubar the online critics' mean and pi_BC the factorised actor trained by the `bc` term alone.
V is a plain MLP (iql.hidden x iql.layers, ReLU); it is stepped with the critic (same Adam, critic.lr).
"""
from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import nn

from framework.interfaces import UpdateContext
from framework.keys import key, number_in, piece_keys, positive_int
from framework.registry import EXTRA_LOSSES


@piece_keys("iql")
@dataclass
class ExpectileValueKeys:
    expectile: float = key(0.5, number_in(0.0, 1.0))  # tau of V(s)'s expectile loss (Beeson et al. 2024, DMC)
    hidden: int = key(512, positive_int)               # V(s): `layers` ReLU layers of `hidden` units (Beeson: 2x512)
    layers: int = key(2, positive_int)


def expectile_loss(error: torch.Tensor, tau: float) -> torch.Tensor:
    """mean |tau - 1(e < 0)| e^2: weight tau where Qhat > V, 1 - tau where Qhat < V."""
    weight = torch.where(error > 0, tau, 1.0 - tau)
    return (weight * error.square()).mean()


class StateValue(nn.Module):
    def __init__(self, obs_dim: int, hidden: int, layers: int):
        super().__init__()
        blocks: list[nn.Module] = []
        width = obs_dim
        for _ in range(layers):
            blocks += [nn.Linear(width, hidden), nn.ReLU()]
            width = hidden
        self.net = nn.Sequential(*blocks, nn.Linear(width, 1))

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return self.net(obs).squeeze(-1).float()  # [B]


@EXTRA_LOSSES.register("iql")
class ExpectileValue:
    name = "iql"
    adds_to = "critic"
    offline = True

    def __init__(self, cfg, agent):
        self.agent, self.tau = agent, float(cfg.iql.expectile)
        self.module = StateValue(agent.obs_dim, cfg.iql.hidden, cfg.iql.layers).to(agent.device)

    def __call__(self, ctx: UpdateContext) -> torch.Tensor:
        with torch.no_grad():
            target_q = self.agent.critic_target(ctx.obs, ctx.action_values if self.agent.critic.needs_actions else None)
            taken = target_q.mean(0).gather(-1, ctx.action.unsqueeze(-1)).squeeze(-1)  # [B, N]
            q_hat = taken.mean(-1)  # [B]: the mean-decomposed Q
        return expectile_loss(q_hat - self.module(ctx.obs), self.tau)

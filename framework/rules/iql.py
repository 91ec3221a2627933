"""DecQN-IQL (Beeson et al. 2024): a loss term `iql` that learns V(s) by expectile regression and a
rule `iql` that bootstraps from it and extracts the policy per dimension.

    Qhat(s, a_D) = mean_k mean_i Ubar'_{k,i}(s, a_D,i)       (target critics, dataset bins)
    e = Qhat(s, a_D) - V(s);   L_V = mean_batch |tau - 1(e < 0)| e^2      (tau = iql.expectile)
    critic target: y = r + gamma^n (1 - d) V(s_n)                          (the rule's next_values)
    acting: a_i = argmax_b [ Ubar_i(s, b) / lambda + log pi_BC,i(b | s) ]  (lambda = iql.temperature)
with Ubar the online critics' mean and pi_BC the factorised actor trained by the `bc` term alone.
V is a plain MLP (iql.hidden x iql.layers, ReLU); it is stepped with the critic (same Adam, critic.lr).
"""
from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

from framework.errors import ConfigError
from framework.registry import ACTOR_RULES, EXTRA_LOSSES
from framework.rules.actor_rule import ActorRule
from framework.rules.base import UpdateContext


def expectile_loss(error: torch.Tensor, tau: float) -> torch.Tensor:
    """mean |tau - 1(e < 0)| e^2: weight tau where Qhat > V, 1 - tau where Qhat < V."""
    weight = torch.where(error > 0, tau, 1.0 - tau)
    return (weight * error.square()).mean()


def extract_actions(q_mean: torch.Tensor, logits: torch.Tensor, temperature: float) -> torch.Tensor:
    """q_mean [B, N, bins] (Ubar), logits [B, N, bins] of pi_BC -> [B, N] argmax_b Ubar/lambda + log pi_BC."""
    return (q_mean / temperature + F.log_softmax(logits, -1)).argmax(-1)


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


@ACTOR_RULES.register("iql")
class IQLRule(ActorRule):
    def __init__(self, cfg, agent):
        super().__init__(cfg, agent)
        values = [t for t in agent.extra_losses if isinstance(t, ExpectileValue)]
        if not values or agent.critic.needs_actions:
            raise ConfigError("actor.rule=iql needs extra_losses with iql (its V(s)) and bc, and strategy=empty")
        self.value = values[0].module
        self.temperature = float(cfg.iql.temperature)

    @torch.no_grad()
    def greedy_actions(self, obs: torch.Tensor) -> torch.Tensor:
        return extract_actions(self.agent.critic(obs).mean(0), self.agent.actor(obs), self.temperature)

    behaviour_actions = greedy_actions  # offline only: epsilon noise, if asked, goes on top

    @torch.no_grad()
    def next_values(self, next_obs: torch.Tensor) -> torch.Tensor:
        """V(s_n) for every dimension: the joint target is then r + gamma^n (1 - d) V(s_n)."""
        return self.value(next_obs).unsqueeze(-1).expand(-1, self.agent.n_dims)

    def next_action_values(self, next_obs: torch.Tensor) -> None:
        return None  # the targets read V(s_n), no next actions

    def actor_loss(self, obs: torch.Tensor, logits: torch.Tensor | None = None) -> torch.Tensor:
        return obs.new_zeros(())  # pi_BC learns from the `bc` term alone

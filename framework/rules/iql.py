"""DecQN-IQL (Beeson et al. 2024), its rule `iql`: bootstrap from the `iql` term's V(s) and extract
the policy per dimension (the loss term is framework/losses/iql.py; the equations are there).

    critic target: y = r + gamma^n (1 - d) V(s_n)                          (next_values)
    acting: a_i = argmax_b [ Ubar_i(s, b) / lambda + log pi_BC,i(b | s) ]  (lambda = iql.temperature)
with Ubar the online critics' mean and pi_BC the factorised actor trained by the `bc` term alone.
"""
from __future__ import annotations

from dataclasses import dataclass

import torch
import torch.nn.functional as F

from framework.errors import ConfigError
from framework.keys import INF, key, number_in, piece_keys
from framework.losses.iql import ExpectileValue
from framework.registry import ACTOR_RULES
from framework.rules.actor_rule import ActorRule


@piece_keys("iql")
@dataclass
class IQLExtractionKeys:
    temperature: float = key(1.0, number_in(0.0, INF))  # lambda in argmax_b [U_i(s, b) / lambda + log pi_BC,i(b|s)]


def extract_actions(q_mean: torch.Tensor, logits: torch.Tensor, temperature: float) -> torch.Tensor:
    """q_mean [B, N, bins] (Ubar), logits [B, N, bins] of pi_BC -> [B, N] argmax_b Ubar/lambda + log pi_BC."""
    return (q_mean / temperature + F.log_softmax(logits, -1)).argmax(-1)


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

"""What the actor-based rules share: acting through the factorised actor."""
from __future__ import annotations

import torch

from framework.rules.base import Rule


class ActorRule(Rule):
    has_actor = True

    def __init__(self, cfg, agent):
        self.agent = agent

    @torch.no_grad()
    def greedy_actions(self, obs: torch.Tensor) -> torch.Tensor:
        return self.agent.actor.greedy(obs)

    @torch.no_grad()
    def behaviour_actions(self, obs: torch.Tensor) -> torch.Tensor:
        """Exploration samples from the actor (epsilon-greedy noise is added on top)."""
        return self.agent.actor.sample(obs)

    @torch.no_grad()
    def next_action_values(self, next_obs: torch.Tensor) -> torch.Tensor | None:
        """The others' next actions in the targets: a' ~ pi(.|s_n)."""
        if not self.agent.critic.needs_actions:
            return None
        return self.agent.action_values(self.agent.actor.sample(next_obs))

"""What the actor-based rules share: acting through the factorised actor.

Two choices the paper leaves open are keys: `actor.behaviour` (the action the agent explores
around: a sample of the actor, or its argmax; epsilon-greedy noise goes on top of either) and
`actor.next_actions` (the others' next actions a' in the targets: a sample or the argmax).
"""
from __future__ import annotations

import torch

from framework.rules.base import Rule

ACTOR_CHOICES = ("sample", "greedy")


class ActorRule(Rule):
    has_actor = True

    def __init__(self, cfg, agent):
        self.agent = agent
        self.behaviour = cfg.actor.behaviour
        self.next_actions = cfg.actor.next_actions

    def _pick(self, obs: torch.Tensor, how: str) -> torch.Tensor:
        return self.agent.actor.sample(obs) if how == "sample" else self.agent.actor.greedy(obs)

    @torch.no_grad()
    def greedy_actions(self, obs: torch.Tensor) -> torch.Tensor:
        return self.agent.actor.greedy(obs)

    @torch.no_grad()
    def behaviour_actions(self, obs: torch.Tensor) -> torch.Tensor:
        """What the agent explores around (epsilon-greedy noise is added on top)."""
        return self._pick(obs, self.behaviour)

    @torch.no_grad()
    def next_action_values(self, next_obs: torch.Tensor) -> torch.Tensor | None:
        """The others' next actions in the targets: a' ~ pi(.|s_n), or pi's argmax."""
        if not self.agent.critic.needs_actions:
            return None
        return self.agent.action_values(self._pick(next_obs, self.next_actions))

"""`none`: no actor. Act greedily on the ensemble-mean utilities; targets max over them (DecQN)."""
from __future__ import annotations

import torch

from framework.errors import ConfigError
from framework.registry import ACTOR_RULES


@ACTOR_RULES.register("none")
class GreedyRule:
    has_actor = False

    def __init__(self, cfg, agent):
        if agent.critic.needs_actions:
            raise ConfigError(f"actor.rule=none acts greedily on utilities and needs strategy=empty, "
                              f"got strategy={cfg.strategy.name}")
        self.agent = agent

    @torch.no_grad()
    def greedy_actions(self, obs: torch.Tensor) -> torch.Tensor:
        """[B, obs_dim] -> [B, N] argmax of the ensemble-mean online utilities."""
        return self.agent.critic(obs).mean(0).argmax(-1)

    def next_action_values(self, next_obs: torch.Tensor) -> None:
        return None  # the target critic conditions on no actions

    def actor_loss(self, batch) -> None:
        return None

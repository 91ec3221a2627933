"""`none`: no actor. Act greedily on the ensemble-mean utilities; targets max over them (DecQN).

With a conditioning set the utilities of dimension i depend on the others' actions, so the
greedy joint action is found by best responses: start from every dimension's argmax with the
others' actions at zero, then let each dimension re-pick its argmax given the others' current
choices, `actor.best_response_rounds` times. With C_i empty one pass is exact.
"""
from __future__ import annotations

import torch

from framework.registry import ACTOR_RULES
from framework.rules.base import Rule


def best_responses(agent, critic, obs: torch.Tensor, rounds: int) -> torch.Tensor:
    """[B, obs_dim] -> [B, N] greedy bins on the ensemble mean of `critic` (`rounds` best-response
    passes after the first where C_i is non-empty)."""
    if not critic.needs_actions:
        return critic(obs).mean(0).argmax(-1)
    zeros = torch.zeros(obs.shape[0], agent.n_dims, device=obs.device)
    action = critic(obs, zeros).mean(0).argmax(-1)
    for _ in range(rounds):
        action = critic(obs, agent.action_values(action)).mean(0).argmax(-1)
    return action


@ACTOR_RULES.register("none")
class GreedyRule(Rule):

    def __init__(self, cfg, agent):
        self.agent = agent
        self.rounds = int(cfg.actor.best_response_rounds) if agent.critic.needs_actions else 0

    def _greedy(self, critic, obs: torch.Tensor) -> torch.Tensor:
        return best_responses(self.agent, critic, obs, self.rounds)

    @torch.no_grad()
    def greedy_actions(self, obs: torch.Tensor) -> torch.Tensor:
        return self._greedy(self.agent.critic, obs)

    behaviour_actions = greedy_actions  # exploration adds epsilon-greedy noise on top

    @torch.no_grad()
    def next_action_values(self, next_obs: torch.Tensor) -> torch.Tensor | None:
        if not self.agent.critic.needs_actions:
            return None  # the target critic conditions on no actions
        return self.agent.action_values(self._greedy(self.agent.critic_target, next_obs))

"""`none`: no actor. Act greedily on the ensemble-mean utilities; targets max over them (DecQN).

With a conditioning set the utilities of dimension i depend on the others' actions, so the
greedy joint action is found by best responses: start from every dimension's argmax with the
others' actions at zero, then let each dimension re-pick its argmax given the others' current
choices, `actor.best_response_rounds` times. With C_i empty one pass is exact. Where C_i holds
i itself (`full`), dimension i's output b is trained only for the input a_i = b, so a round scores
bin b of dimension i with a_i set to b (the others' actions as they are), not the outputs of an
input that names another bin.
"""
from __future__ import annotations

from dataclasses import dataclass

import torch

from framework.keys import key, non_negative_int, piece_keys
from framework.registry import ACTOR_RULES
from framework.rules.base import Rule


@piece_keys("actor")
@dataclass
class GreedyKeys:
    best_response_rounds: int = key(2, non_negative_int)  # passes to find the greedy joint action given C_i


def best_responses(agent, critic, obs: torch.Tensor, rounds: int) -> torch.Tensor:
    """[B, obs_dim] -> [B, N] greedy bins on the ensemble mean of `critic` (`rounds` best-response
    passes after the first where C_i is non-empty)."""
    if not critic.needs_actions:
        return critic(obs).mean(0).argmax(-1)
    zeros = torch.zeros(obs.shape[0], agent.n_dims, device=obs.device)
    action = critic(obs, zeros).mean(0).argmax(-1)
    for _ in range(rounds):
        action = utilities_given(agent, critic, obs, action).argmax(-1)
    return action


def critic_greedy(agent, obs: torch.Tensor, critic=None) -> torch.Tensor:
    """[B, N] greedy bins of `critic` (default: the online one) with the configured best-response
    rounds: how the `none` rule acts and picks next actions; for an actor rule, its critic-greedy
    evaluation and `actor.behaviour=critic`."""
    critic = agent.critic if critic is None else critic
    return best_responses(agent, critic, obs, int(agent.cfg.actor.best_response_rounds))


def utilities_given(agent, critic, obs: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
    """[B, N, bins]: dimension i's ensemble-mean utilities given the others' actions `action`; for a
    dimension whose C_i holds i, bin b is scored with a_i = b (its only trained output for that input)."""
    if not critic.needs_actions:
        return critic(obs).mean(0)  # C_i empty everywhere: the actions change nothing
    own = critic.mask.diagonal()  # [N]: C_i holds i
    if own.all():
        return own_consistent_utilities(agent, critic, obs, action)
    utilities = critic(obs, agent.action_values(action)).mean(0)
    if own.any():
        utilities = torch.where(own.unsqueeze(-1), own_consistent_utilities(agent, critic, obs, action), utilities)
    return utilities


def own_consistent_utilities(agent, critic, obs: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
    """[B, N, bins]: entry (i, b) = mean_k Q_{k,i}(s, a with a_i = b)[b], every (i, b) in one batch."""
    B, N, bins = action.shape[0], agent.n_dims, agent.bins
    candidates = action[:, None, None, :].repeat(1, N, bins, 1)  # [B, i, b, N]: a, then a_i = b
    dims = torch.arange(N, device=action.device)
    candidates[:, dims, :, dims] = torch.arange(bins, device=action.device).expand(N, B, bins)
    flat = candidates.reshape(B * N * bins, N)
    q = critic(obs.repeat_interleave(N * bins, 0), agent.action_values(flat)).mean(0)  # [B*N*bins, N, bins]
    q = q.view(B, N, bins, N, bins)[:, dims, :, dims, :]  # [N, B, b, c]: dimension i's outputs, a_i = b
    return q.diagonal(dim1=-2, dim2=-1).transpose(0, 1)  # c = b


@ACTOR_RULES.register("none")
class GreedyRule(Rule):

    def __init__(self, cfg, agent):
        self.agent = agent

    def _greedy(self, critic, obs: torch.Tensor) -> torch.Tensor:
        return critic_greedy(self.agent, obs, critic)

    @torch.no_grad()
    def greedy_actions(self, obs: torch.Tensor) -> torch.Tensor:
        return self._greedy(self.agent.critic, obs)

    behaviour_actions = greedy_actions  # exploration adds epsilon-greedy noise on top

    @torch.no_grad()
    def next_action_values(self, next_obs: torch.Tensor) -> torch.Tensor | None:
        if not self.agent.critic.needs_actions:
            return None  # the target critic conditions on no actions
        return self.agent.action_values(self._greedy(self.agent.critic_target, next_obs))

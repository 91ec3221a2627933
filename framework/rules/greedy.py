"""`none`: no actor. Act greedily on the ensemble-mean utilities; targets max over them (DecQN).

This module owns "the critic's greedy joint action" (`critic_greedy`): acting, the targets' next
actions, the imitation rule's joint labels, `actor.behaviour=critic` and the critic-greedy
evaluation all ask it. With C_i empty it is every dimension's argmax. With a conditioning set the
utilities of dimension i depend on the others' actions, and what "greedy" means follows the loss
(`actor.greedy=auto`):
- per-dimension loss: each Q_i is a full Q, and the greedy joint action is found by best responses:
  start from every dimension's argmax with the others' actions at zero, then let each dimension
  re-pick its argmax given the others' current choices, `actor.best_response_rounds` times. Where
  C_i holds i itself (`full`), dimension i's output b is trained only for the input a_i = b, so a
  round scores bin b of dimension i with a_i set to b (the others' actions as they are), not the
  outputs of an input that names another bin;
- joint loss: Q(s, a) = mean_i Q_i(s, a_{C_i})[a_i], and the greedy joint action maximises that sum
  over the factor graph of the mask (framework/rules/joint_greedy.py: enumeration, max-sum, coordinate
  ascent; `algo=dcg`). A best response of one Q_i is no longer a best response of the trained mean.
Targets: with the joint greedy, y = R + gamma^n * Qbar'(s_n, a*) with a* the greedy joint action of
the target critic (`actor.target_greedy=target`, as DecQN_N's max over target utilities) or of the
online one (`online`: double Q, as DCG); under the per-dimension loss each dimension bootstraps from
max_b Qbar'_i(s_n, a*_{C_i})[b], and with `actor.own_next_value=picked` a dimension whose C_i holds i
from Qbar'_i(s_n, a*_{C_i})[a*_i], the output the best responses scored a*_i by (its other outputs at
that input are never trained), as the actor rules read it.
"""
from __future__ import annotations

from dataclasses import dataclass

import torch

from framework.keys import key, non_negative_int, one_of, piece_keys, positive_int, positive_int_or_auto
from framework.registry import ACTOR_RULES
from framework.rules.base import Rule
from framework.rules.joint_greedy import JOINT_METHODS, JointGreedyLimits, joint_greedy, plan

GREEDY_METHODS = ("auto", "best_responses") + JOINT_METHODS
TARGET_GREEDY = ("target", "online")



@piece_keys("actor")
@dataclass
class GreedyKeys:
    best_response_rounds: int = key(2, non_negative_int)  # passes to find the greedy joint action given C_i
    # the critic's greedy joint action where C_i is used: auto (best_responses under the per-dimension loss,
    # the joint maximiser under the joint loss) | best_responses | enumerate | max_sum | ascent
    greedy: str = key("auto", one_of(*GREEDY_METHODS))
    enumerate_limit: int = key(729, positive_int)  # joint actions a state greedy=enumerate may score (bins^N)
    table_limit: int = key(27, positive_int)  # critic rows a state greedy=max_sum may evaluate for its tables
    # greedy=max_sum: message-passing iterations; auto: the forest's depth (exact there), 8 with loops (DCG's)
    max_sum_iterations: int | str = key("auto", positive_int_or_auto)
    ascent_rounds: int = key(3, non_negative_int)  # greedy=ascent: rounds of coordinate ascent
    target_greedy: str = key("target", one_of(*TARGET_GREEDY))  # a* in the targets: the target critic's | online's


def greedy_method(cfg) -> str:
    """The method `actor.greedy` names, `auto` resolved by the loss: best responses under the
    per-dimension loss; under the joint loss `auto` stays, resolved per mask (joint_greedy.plan)."""
    method = cfg.actor.greedy
    return "best_responses" if method == "auto" and cfg.critic.loss_mode == "per_dimension" else method


def greedy_limits(cfg) -> JointGreedyLimits:
    a = cfg.actor
    iterations = None if a.max_sum_iterations == "auto" else int(a.max_sum_iterations)
    return JointGreedyLimits(int(a.enumerate_limit), int(a.table_limit), iterations, int(a.ascent_rounds))


def check_greedy(cfg, mask: torch.Tensor, bins: int) -> None:
    """ConfigError where the configured joint greedy cannot afford the shapes of `mask` (checks only)."""
    method = greedy_method(cfg)
    if method != "best_responses" and bool(mask.any()):
        plan(mask, bins, method, greedy_limits(cfg))


class CriticGreedy:
    """The critic's greedy joint action for one agent: the method its config and loss ask for, each
    critic's factor graph kept until its mask changes (an adaptive strategy's revision). Built with
    the agent, so that a method the shapes cannot afford stops the run before it starts."""

    def __init__(self, cfg, agent, critic):
        self.agent = agent
        self.method = greedy_method(cfg)
        self.limits = greedy_limits(cfg)
        self.rounds = int(cfg.actor.best_response_rounds)
        self._plans: dict[int, tuple] = {}
        if self.method != "best_responses" and critic.needs_actions:
            self.plan(critic)

    def plan(self, critic) -> tuple:
        """(method, factor graph) for `critic`'s current mask."""
        version = (critic.mask._version, critic.mask.data_ptr())
        cached = self._plans.get(id(critic))
        if cached is None or cached[0] != version:
            cached = self._plans[id(critic)] = (version, *plan(critic.mask, self.agent.bins, self.method, self.limits))
        return cached[1:]

    def __call__(self, obs: torch.Tensor, critic) -> torch.Tensor:
        if not critic.needs_actions:
            return critic(obs).mean(0).argmax(-1)
        if self.method == "best_responses":
            return best_responses(self.agent, critic, obs, self.rounds)
        return joint_greedy(self.agent, critic, obs, *self.plan(critic), self.limits)

    @property
    def joint(self) -> bool:
        """The greedy maximises the joint Q (its targets read Qbar' at a*, not a max per dimension)."""
        return self.method != "best_responses"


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
    """[B, N] the greedy joint action of `critic` (default: the online one) by the configured method:
    how the `none` rule acts and picks next actions; for an actor rule, its critic-greedy evaluation,
    `actor.behaviour=critic` and the imitation rule's joint labels."""
    return agent.greedy(obs, agent.critic if critic is None else critic)


def utilities_given(agent, critic, obs: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
    """[B, N, bins]: dimension i's ensemble-mean utilities given the others' actions `action`; for a
    dimension whose C_i holds i, bin b is scored with a_i = b (its only trained output for that input)."""
    if not critic.needs_actions:
        return critic(obs).mean(0)  # C_i empty everywhere: the actions change nothing
    own = critic.mask.diagonal()  # [N]: C_i holds i
    if own.all():
        return own_consistent_utilities(critic, agent.bin_values, obs, action)
    utilities = critic(obs, agent.action_values(action)).mean(0)
    if own.any():
        utilities = torch.where(own.unsqueeze(-1), own_consistent_utilities(critic, agent.bin_values, obs, action),
                                utilities)
    return utilities


def own_consistent_utilities(critic, bin_values: torch.Tensor, obs: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
    """[B, N, bins]: entry (i, b) = mean_k Q_{k,i}(s, a with a_i = b)[b], every (i, b) in one batch
    (`bin_values` [N, bins]: the grid the bin indices of `action` [B, N] name)."""
    B, (N, bins) = action.shape[0], bin_values.shape
    candidates = action[:, None, None, :].repeat(1, N, bins, 1)  # [B, i, b, N]: a, then a_i = b
    dims = torch.arange(N, device=action.device)
    candidates[:, dims, :, dims] = torch.arange(bins, device=action.device).expand(N, B, bins)
    flat = candidates.reshape(B * N * bins, N)
    q = critic(obs.repeat_interleave(N * bins, 0), bin_values.gather(1, flat.T).T).mean(0)  # [B*N*bins, N, bins]
    q = q.view(B, N, bins, N, bins)[:, dims, :, dims, :]  # [N, B, b, c]: dimension i's outputs, a_i = b
    return q.diagonal(dim1=-2, dim2=-1).transpose(0, 1)  # c = b


@ACTOR_RULES.register("none")
class GreedyRule(Rule):

    def __init__(self, cfg, agent):
        self.agent = agent
        self.target_greedy = cfg.actor.target_greedy
        self.own_next_value = cfg.actor.own_next_value

    @torch.no_grad()
    def greedy_actions(self, obs: torch.Tensor) -> torch.Tensor:
        return critic_greedy(self.agent, obs)

    behaviour_actions = greedy_actions  # exploration adds epsilon-greedy noise on top

    def _next_greedy(self, next_obs: torch.Tensor) -> torch.Tensor:
        """a* at s_n: the greedy joint action of the target critic, or of the online one (double Q)."""
        agent = self.agent
        return critic_greedy(agent, next_obs, agent.critic_target if self.target_greedy == "target" else agent.critic)

    @torch.no_grad()
    def next_action_values(self, next_obs: torch.Tensor) -> torch.Tensor | None:
        if not self.agent.critic.needs_actions and self.target_greedy == "target":
            return None  # the target critic conditions on no actions
        return self.agent.action_values(self._next_greedy(next_obs))

    def next_values(self, next_obs: torch.Tensor) -> torch.Tensor:
        """[B, N]: under the joint greedy (or double Q), Qbar'_i(s_n, a*_{C_i})[a*_i], whose mean over
        dimensions is Qbar'(s_n, a*); else max_b Qbar'_i(s_n, a*_{C_i})[b] (Rule.next_values), with
        `own_next_value=picked` Qbar'_i(s_n, a*_{C_i})[a*_i] for the dimensions whose C_i holds i."""
        agent = self.agent
        own = agent.critic.mask.diagonal() if self.own_next_value == "picked" else None  # [N] C_i holds i
        every_picked = (agent.greedy.joint and agent.critic.needs_actions) or self.target_greedy == "online"
        if not every_picked and (own is None or not own.any()):
            return super().next_values(next_obs)
        greedy = self._next_greedy(next_obs)
        values = agent.action_values(greedy) if agent.critic.needs_actions else None
        q = agent.critic_target(next_obs, values).mean(0)  # [B, N, bins]
        picked = q.gather(-1, greedy.unsqueeze(-1)).squeeze(-1)
        return picked if every_picked else torch.where(own, picked, q.max(-1).values)

"""What the actor-based rules share: acting through the actor (factorised, or autoregressive where the
rule declares `trains_autoregressive`: framework/actor.py).

Choices the paper leaves open are keys: `actor.behaviour` (the action the agent explores
around: a sample of the actor, its argmax, or the critic's greedy action (best responses, as the
`none` rule acts: the data then follow the critic, not the actor's lag behind it); epsilon-greedy
noise goes on top of each; `actor.behaviour_temperature` T samples from softmax(logits / T)),
`actor.next_actions` (the others' next actions a' in the targets: a sample or the argmax) and
`actor.own_next_value` for a dimension whose C_i holds i itself (DAC-DDPG's `full`): its critic
sees a'_i among its inputs, so only the output at a'_i is ever trained for that input; `max`
bootstraps from max_b Qbar_i(s_n, a'_{C_i})[b] as Algorithm 1 writes it (the other outputs are
untrained there), `picked` from Qbar_i(s_n, a'_{C_i})[a'_i] (MADDPG's Q'(s', mu'(s'))).
"""
from __future__ import annotations

from dataclasses import dataclass

import torch

from framework.keys import INF, key, number_in, one_of, piece_keys
from framework.rules.base import Rule
from framework.rules.greedy import critic_greedy

ACTOR_CHOICES = ("sample", "greedy")
BEHAVIOURS = ACTOR_CHOICES + ("critic",)
OWN_NEXT_VALUES = ("max", "picked")


@piece_keys("actor")
@dataclass
class ActorRuleKeys:
    # the action explored around: a sample of the actor | its argmax (greedy) | the critic's greedy action
    # (critic); epsilon-greedy noise on top
    behaviour: str = key("sample", one_of(*BEHAVIOURS))
    behaviour_temperature: float = key(1.0, number_in(0.0, INF))  # behaviour=sample: from softmax(logits / T)
    next_actions: str = key("sample", one_of(*ACTOR_CHOICES))  # the others' next actions in the targets
    # C_i holding i (full): bootstrap from max_b Qbar_i(s', a')[b] (Algorithm 1) | picked: Qbar_i(s', a')[a'_i]
    # (a': the actor's next actions; actor.rule=none: the critic's greedy a*)
    own_next_value: str = key("max", one_of(*OWN_NEXT_VALUES))


class ActorRule(Rule):
    has_actor = True
    # Whether `actor_logits_and_loss` trains an autoregressive actor (actor.kind=autoregressive): the
    # rule draws the actions its heads are conditioned on; a rule that does not is refused that kind.
    trains_autoregressive = False

    def __init__(self, cfg, agent):
        self.agent = agent
        self.behaviour = cfg.actor.behaviour
        self.next_actions = cfg.actor.next_actions
        self.own_next_value = cfg.actor.own_next_value
        self.behaviour_temperature = float(cfg.actor.behaviour_temperature)

    def _pick(self, obs: torch.Tensor, how: str) -> torch.Tensor:
        return self.agent.actor.sample(obs) if how == "sample" else self.agent.actor.greedy(obs)

    @torch.no_grad()
    def greedy_actions(self, obs: torch.Tensor) -> torch.Tensor:
        return self.agent.actor.greedy(obs)

    @torch.no_grad()
    def behaviour_actions(self, obs: torch.Tensor) -> torch.Tensor:
        """What the agent explores around (epsilon-greedy noise is added on top)."""
        if self.behaviour == "critic":
            return critic_greedy(self.agent, obs)
        if self.behaviour == "sample" and self.behaviour_temperature != 1.0:
            return self.agent.actor.sample(obs, self.behaviour_temperature)
        return self._pick(obs, self.behaviour)

    def actor_logits_and_loss(self, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """(the actor's logits [B, N, bins] at `obs`, the actor loss): what each actor update asks for.
        Here one factorised pass and `actor_loss(obs, logits)`; a rule that trains an autoregressive
        actor says which actions its heads are conditioned on."""
        logits = self.agent.actor(obs)
        return logits, self.actor_loss(obs, logits)

    def next_values(self, next_obs: torch.Tensor) -> torch.Tensor:
        """[B, N]: max_b Qbar_i(s_n, a'_{C_i})[b]; with `own_next_value=picked`, Qbar_i(...)[a'_i] for
        the dimensions whose C_i holds i."""
        if self.own_next_value == "max":
            return super().next_values(next_obs)
        agent = self.agent
        own = agent.critic.mask.diagonal()  # [N] C_i holds i
        if not own.any():
            return super().next_values(next_obs)
        next_actions = self._pick(next_obs, self.next_actions)  # [B, N]
        q = agent.critic_target(next_obs, agent.action_values(next_actions)).mean(0)  # [B, N, bins]
        picked = q.gather(-1, next_actions.unsqueeze(-1)).squeeze(-1)
        return torch.where(own, picked, q.max(-1).values)

    @torch.no_grad()
    def next_action_values(self, next_obs: torch.Tensor) -> torch.Tensor | None:
        """The others' next actions in the targets: a' ~ pi(.|s_n), or pi's argmax."""
        if not self.agent.critic.needs_actions:
            return None
        return self.agent.action_values(self._pick(next_obs, self.next_actions))

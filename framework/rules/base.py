"""The base of the actor-update rules (registry ACTOR_RULES; the contract is framework.interfaces.ActorRule)."""
from __future__ import annotations

import torch


class Rule:
    """What every actor-update rule shares. A rule also defines `greedy_actions`, `behaviour_actions`,
    `next_action_values` and, with an actor, `actor_logits_and_loss(obs)` (ActorRule forms it from
    `actor_loss(obs, logits)`: framework/rules/actor_rule.py); a rule whose loss pulls each dimension
    towards a bin leaves those bins [B, N] in `steered_bins` (imitation's labels, gumbel's best
    responses), and the template logs how often the actor's argmax agrees with them."""
    has_actor = False

    def next_values(self, next_obs: torch.Tensor) -> torch.Tensor:
        """[B, N] what each dimension bootstraps from at s_n: max_b Qbar_i(s_n, a'_{C_i})[b], Qbar the
        ensemble-mean target critic and a' the next actions this rule picks."""
        agent = self.agent
        return agent.critic_target(next_obs, self.next_action_values(next_obs)).mean(0).max(-1).values

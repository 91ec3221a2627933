"""What a rule and a loss term see of one update, and what a loss term declares.

A loss term (registry `EXTRA_LOSSES`, listed in `extra_losses`) is a callable `term(ctx) -> scalar`
with a `name` (its diagnostic is `<name>_loss`) and `adds_to`: "critic" (summed into the critic loss,
formed with the critic update) or "actor" (summed into the actor loss, formed at each actor update).
A term that learns a network of its own (IQL's V(s)) exposes it as `module`; its parameters are
stepped with the side the term adds to and saved in the agent's checkpoint.
`offline = True` marks a term that only makes sense on a fixed dataset (its batch actions are the
dataset's): a preset using one needs `dataset=`.
"""
from __future__ import annotations

from dataclasses import dataclass

import torch

LOSS_SIDES = ("critic", "actor")


@dataclass
class UpdateContext:
    """Tensors of one update, shared with the loss terms.

    Shapes: K members, B batch, N dimensions, `bins` choices per dimension.
    """
    batch: dict[str, torch.Tensor]  # obs, action (the batch's, i.e. the dataset's offline), reward, discount, next_obs
    action_values: torch.Tensor     # [B, N] the continuous values of batch["action"] (the critics' context)
    q: torch.Tensor | None          # [K, B, N, bins] Q_i(s, a_{C_i}) of every member, with grad; None without a critic
    q_taken: torch.Tensor | None    # [K, B, N] q at the batch's bins
    per_dimension_targets: torch.Tensor | None  # [B, N] y_i (the joint target broadcast in joint mode)
    logits: torch.Tensor | None = None  # [B, N, bins] the actor's logits at obs, with grad: set at the actor update

    @property
    def obs(self) -> torch.Tensor:
        return self.batch["obs"]

    @property
    def action(self) -> torch.Tensor:
        return self.batch["action"]


class Rule:
    """What every actor-update rule shares. A rule also defines `greedy_actions`, `behaviour_actions`,
    `next_action_values` and, with an actor, `actor_loss(obs, logits)`; a rule whose loss pulls each
    dimension towards a bin leaves those bins [B, N] in `steered_bins` (imitation's labels, gumbel's
    best responses), and the template logs how often the actor's argmax agrees with them."""
    has_actor = False

    def next_values(self, next_obs: torch.Tensor) -> torch.Tensor:
        """[B, N] what each dimension bootstraps from at s_n: max_b Qbar_i(s_n, a'_{C_i})[b], Qbar the
        ensemble-mean target critic and a' the next actions this rule picks."""
        agent = self.agent
        return agent.critic_target(next_obs, self.next_action_values(next_obs)).mean(0).max(-1).values

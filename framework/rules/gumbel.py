"""`gumbel` (DAC-DDPG): maximise the critics through a Gumbel-softmax sample of the actor.

    y_i = gumbel_softmax(logits_i, temperature)      (soft, no straight-through)
    v_i = sum_b y_ib * bin_value_i(b)                 (the critics see the expected bin value)
    L_actor = -mean_{k, batch} sum_i sum_b y_ib Q_{k,i}(s, v)[b]
The critic's parameters are frozen while this loss is formed: only the actor learns from it.
The critics' best response to the sample, argmax_b mean_k Q_{k,i}(s, v)[b], is left in
`steered_bins` for the actor-critic agreement diagnostic.
"""
from __future__ import annotations

import torch
import torch.nn.functional as F

from framework.nets import frozen
from framework.registry import ACTOR_RULES
from framework.rules.actor_rule import ActorRule


@ACTOR_RULES.register("gumbel")
class GumbelRule(ActorRule):
    def __init__(self, cfg, agent):
        super().__init__(cfg, agent)
        self.temperature = float(cfg.actor.gumbel_temperature)

    def loss_from_sample(self, obs: torch.Tensor, soft_sample: torch.Tensor) -> torch.Tensor:
        values = (soft_sample * self.agent.bin_values).sum(-1)  # [B, N]
        q = self.agent.critic(obs, values if self.agent.critic.needs_actions else None)  # [K, B, N, bins]
        self.steered_bins = q.detach().mean(0).argmax(-1)  # the critics' best response to the sample
        return -(soft_sample * q).sum((-1, -2)).mean()

    def actor_loss(self, obs: torch.Tensor, logits: torch.Tensor | None = None) -> torch.Tensor:
        logits = self.agent.actor(obs) if logits is None else logits
        soft_sample = F.gumbel_softmax(logits, tau=self.temperature, hard=False)
        with frozen(self.agent.critic):
            return self.loss_from_sample(obs, soft_sample)

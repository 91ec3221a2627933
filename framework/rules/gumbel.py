"""`gumbel` (DAC-DDPG): maximise the critics through a Gumbel-softmax sample of the actor.

    y_i = gumbel_softmax(logits_i, temperature)      (soft, as MADDPG's code; `actor.gumbel_hard`:
                                                      one-hot forward, soft gradient: straight-through)
    v_i = sum_b y_ib * bin_value_i(b)                 (the critics see the expected bin value)
    L_actor = -mean_{k, batch} sum_i sum_b w_ib Q_{k,i}(s, v)[b],   w_i = y_i
The critic's parameters are frozen while this loss is formed: only the actor learns from it.
Where C_i holds i (DAC-DDPG's `full`), dimension i's critic sees v_i among its inputs, and for
the input bin_value(a_i) only its output at a_i is ever trained. `actor.gumbel_own_output=sampled`
then reads only that output, w_i = one_hot(argmax_b y_ib) (no gradient through w_i: the actor
learns through the critic's input v_i, as DDPG's dQ/da), instead of every output (`all`).
`actor.gumbel_q_scale=mean_abs` divides L_actor by its batch mean magnitude, detached (TD3+BC's
normalisation, Fujimoto & Gu 2021): the critics' term is then about 1 in size whatever the
returns' scale, so a BC term's lambda weighs the same against it early and late, on every task.
The critics' best response to the sample, argmax_b mean_k Q_{k,i}(s, v)[b], is left in
`steered_bins` for the actor-critic agreement diagnostic.
An autoregressive actor (actor.kind=autoregressive) draws y in order, y_i = gumbel_softmax(logits_i)
with logits_i from pi_i(.|s, y_<i) given the earlier relaxed (or straight-through) samples, so the
loss reaches an earlier head through every later head's input; the critics' part is the same.
"""
from __future__ import annotations

from dataclasses import dataclass

import torch
import torch.nn.functional as F

from framework.keys import INF, boolean, key, number_in, one_of, piece_keys
from framework.nets import frozen
from framework.registry import ACTOR_RULES
from framework.rules.actor_rule import ActorRule

OWN_OUTPUTS = ("all", "sampled")
Q_SCALES = ("raw", "mean_abs")


@piece_keys("actor")
@dataclass
class GumbelKeys:
    gumbel_temperature: float = key(1.0, number_in(0.0, INF))  # not given by the paper; MADDPG's code uses 1
    gumbel_hard: bool = key(False, boolean)  # one-hot sample forward, soft gradient; false: soft (MADDPG's code)
    # C_i holding i (full): the loss reads all of Q_i's outputs weighted by the sample | sampled: only the
    # output at the sampled bin, the one trained for that input
    gumbel_own_output: str = key("all", one_of(*OWN_OUTPUTS))
    # the critics' term as it is | mean_abs: over its detached batch mean |value| (TD3+BC's normalisation)
    gumbel_q_scale: str = key("raw", one_of(*Q_SCALES))


@ACTOR_RULES.register("gumbel")
class GumbelRule(ActorRule):
    trains_autoregressive = True

    def __init__(self, cfg, agent):
        super().__init__(cfg, agent)
        self.temperature = float(cfg.actor.gumbel_temperature)
        self.hard = bool(cfg.actor.gumbel_hard)
        own = agent.critic.mask.diagonal()  # [N]: C_i holds i
        self.normalise = cfg.actor.gumbel_q_scale == "mean_abs"
        self.read_sampled = own.unsqueeze(-1) if cfg.actor.gumbel_own_output == "sampled" and own.any() else None

    def loss_from_sample(self, obs: torch.Tensor, soft_sample: torch.Tensor) -> torch.Tensor:
        values = (soft_sample * self.agent.bin_values).sum(-1)  # [B, N]
        q = self.agent.critic(obs, values if self.agent.critic.needs_actions else None)  # [K, B, N, bins]
        self.steered_bins = q.detach().mean(0).argmax(-1)  # the critics' best response to the sample
        weights = soft_sample
        if self.read_sampled is not None:  # [N, 1] against [B, N, bins]
            sampled = F.one_hot(soft_sample.argmax(-1), self.agent.bins).to(soft_sample.dtype)
            weights = torch.where(self.read_sampled, sampled, soft_sample)
        value = (weights * q).sum((-1, -2))  # [K, B]: sum_i sum_b w_ib Q_{k,i}(s, v)[b]
        if self.normalise:
            return -value.mean() / value.detach().abs().mean().clamp_min(1e-6)
        return -value.mean()

    def relax(self, logits: torch.Tensor) -> torch.Tensor:
        """The differentiable sample of logits [..., bins]: Gumbel-softmax (straight-through if hard)."""
        return F.gumbel_softmax(logits, tau=self.temperature, hard=self.hard)

    def actor_loss(self, obs: torch.Tensor, logits: torch.Tensor | None = None) -> torch.Tensor:
        logits = self.agent.actor(obs) if logits is None else logits
        return self._critics_loss(obs, self.relax(logits))

    def actor_logits_and_loss(self, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        soft_sample, logits = self.agent.actor.relaxed_sample(obs, self.relax)  # autoregressive: drawn in order
        return logits, self._critics_loss(obs, soft_sample)

    def _critics_loss(self, obs: torch.Tensor, soft_sample: torch.Tensor) -> torch.Tensor:
        with frozen(self.agent.critic):
            return self.loss_from_sample(obs, soft_sample)

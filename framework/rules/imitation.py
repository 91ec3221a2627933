"""`imitation` (DAC-AC): the actor imitates each dimension's best response to the others' actions.

    a ~ pi(.|s) (or a = argmax pi(.|s));   label_i = argmax_b Qbar_i(s, a_{C_i})[b]   (Qbar the online ensemble mean)
    L_actor = mean_i CE(pi_i(.|s), label_i)
`actor.label_others`: the others' actions sampled from the actor (`sample`, default: best responses
to teammates as random as the actor) or its argmax (`greedy`: best responses to the joint action the
agent is evaluated with; why `sample` is the default: paper_figures/RESULTS.md). With
`actor.imitation_tau > 0` the labels are soft: softmax(Qbar_i / tau). `actor.labels=joint_greedy`
imitates the critic's greedy joint action a* instead (label_i = a*_i, framework/rules/greedy.py): under
the joint loss, where a best response of one Q_i is not one of the trained mean, this executes the
coordination graph's greedy decentralised (hard labels only). Where C_i holds i (`full`),
Qbar_i(s, a)[b] is trained only for a_i = b, so dimension i's label scores bin b with a_i set to b
(framework/rules/greedy.py; N x bins critic passes, paid only by such strategies).
The labels' bins (the argmax of soft labels) are left in `steered_bins` for the agreement diagnostic.

An autoregressive actor (actor.kind=autoregressive) draws a in order, a_i ~ pi_i(.|s, a_<i) (or the
sequential argmax), the labels are the same best responses to a_-i, and the loss is the cross-entropy
of each head's logits given a_<i (one teacher-forced pass): L = mean_i CE(pi_i(.|s, a_<i), label_i).
With `labels=joint_greedy` the heads are conditioned on a* itself: the loss is then -log pi(a*|s)/N,
the likelihood of the joint action imitated (heads given other earlier actions would learn a*_i after
earlier dimensions that left a*).
"""
from __future__ import annotations

from dataclasses import dataclass

import torch
import torch.nn.functional as F

from framework.errors import ConfigError
from framework.keys import INF, key, number_in, one_of, piece_keys
from framework.registry import ACTOR_RULES
from framework.rules.actor_rule import ACTOR_CHOICES, ActorRule
from framework.rules.greedy import critic_greedy, utilities_given

LABELS = ("best_response", "joint_greedy")


@piece_keys("actor")
@dataclass
class ImitationKeys:
    imitation_tau: float = key(0.0, number_in(0.0, INF, low_open=False))  # 0: hard argmax labels; > 0: softmax(Q / tau)
    label_others: str = key("sample", one_of(*ACTOR_CHOICES))  # the others' actions the labels best-respond to
    labels: str = key("best_response", one_of(*LABELS))  # each dimension's best response | the critic's greedy a*

    @staticmethod
    def check_together(actor) -> None:
        if actor.labels == "joint_greedy" and actor.imitation_tau != 0:
            raise ConfigError("actor.labels=joint_greedy gives hard labels: it needs actor.imitation_tau=0, "
                              f"got {actor.imitation_tau}")


@ACTOR_RULES.register("imitation")
class ImitationRule(ActorRule):
    trains_autoregressive = True

    def __init__(self, cfg, agent):
        super().__init__(cfg, agent)
        self.tau = float(cfg.actor.imitation_tau)
        self.label_others = cfg.actor.label_others
        self.joint_labels = cfg.actor.labels == "joint_greedy"

    @torch.no_grad()
    def labels_given(self, obs: torch.Tensor, others: torch.Tensor) -> torch.Tensor:
        """Each dimension's best response (or soft labels) to the others' actions `others` [B, N]."""
        q_mean = utilities_given(self.agent, self.agent.critic, obs, others)  # [B, N, bins]
        return q_mean.argmax(-1) if self.tau == 0 else (q_mean / self.tau).softmax(-1)

    def logits_and_labels(self, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """(the actor's logits [B, N, bins] at `obs`, with their gradient; the labels they imitate, [B, N]
        bins or [B, N, bins] soft labels): best responses to the others' actions drawn from the actor in
        the same pass (an autoregressive actor: drawn in order, then one teacher-forced pass given
        them), or the critic's greedy joint action a* (the heads then given a* itself)."""
        actor = self.agent.actor
        if self.joint_labels:
            with torch.no_grad():
                labels = critic_greedy(self.agent, obs)
            return actor(obs, labels), labels
        others, logits = actor.pick_with_logits(obs, self.label_others)
        return logits, self.labels_given(obs, others)

    def actor_logits_and_loss(self, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        logits, labels = self.logits_and_labels(obs)
        return logits, self._loss(logits, labels)

    def _loss(self, logits: torch.Tensor, labels: torch.Tensor) -> torch.Tensor:
        self.steered_bins = labels if self.tau == 0 else labels.argmax(-1)
        return F.cross_entropy(logits.flatten(0, 1), labels.flatten(0, 1))  # over [B*N, bins]

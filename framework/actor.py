"""The actors: categorical policies over the bins of every action dimension, logits [B, N, bins].

`actor.kind=factorised` (the default): pi(a|s) = prod_i pi_i(a_i | s), each dimension's choice
depending on s alone, so execution is decentralised. `actor.kind=autoregressive`: a centralised
policy pi(a|s) = prod_i pi_i(a_i | s, a_<i) over the dimensions in `actor.order` (`index`: 0, 1, ...,
N-1; `kinematic`: parents before children in the env's MuJoCo body tree,
framework.envs.EnvStructure.kinematic_order), acting by sampling in that order and evaluating by
the sequential argmax.

Both kinds answer the same calls: `forward(obs, action)` is the logits of every dimension with the
earlier dimensions' actions taken from `action` (teacher forcing; the factorised actor reads no
action), `sample`, `greedy`, `pick_with_logits` (an action and the logits that produced it, for the
imitation rule), `relaxed_sample` (the Gumbel rule's differentiable sample) and `joint_probabilities`.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from framework.critic import head_width
from framework.errors import ConfigError
from framework.keys import key, one_of, piece_keys
from framework.resolution import Resolution, mask_inactive, uniform_bins

KINDS = ("factorised", "autoregressive")
ORDERS = ("index", "kinematic")
JOINT_LIMIT = 4096  # joint actions `joint_probabilities` enumerates a state (bins^N)


@piece_keys("actor")
@dataclass
class ActorKeys:
    # factorised: pi_i(a_i | s) (decentralised) | autoregressive: pi_i(a_i | s, a_<i) (centralised)
    kind: str = key("factorised", one_of(*KINDS))
    # autoregressive: the dimensions' order, index | kinematic (parents before children in the MuJoCo body tree)
    order: str = key("index", one_of(*ORDERS))

    @staticmethod
    def check_together(actor) -> None:
        if actor.kind == "factorised" and actor.order != "index":
            raise ConfigError(f"actor.order={actor.order} orders an autoregressive actor's dimensions: it needs "
                              "actor.kind=autoregressive")


def mlp(in_features: int, out_features: int, hidden: int, layers: int) -> nn.Sequential:
    """`layers` hidden Linear -> ReLU blocks of width `hidden`, then a linear output layer (the actors'
    network here and in framework/agents/td3.py, sac.py)."""
    blocks: list[nn.Module] = []
    width = in_features
    for _ in range(layers):
        blocks += [nn.Linear(width, hidden), nn.ReLU()]
        width = hidden
    blocks.append(nn.Linear(width, out_features))
    return nn.Sequential(*blocks)


def sample_categorical(logits: torch.Tensor) -> torch.Tensor:
    """One bin index per row of logits [..., bins], by the inverse CDF: one uniform per row against the
    cumulative unnormalised probabilities, cheaper than torch.multinomial over many rows of `bins`
    choices (framework/bench/README.md#choices-made-from-a-measurement)."""
    cumulative = (logits - logits.amax(-1, keepdim=True)).exp().cumsum(-1)
    threshold = torch.rand_like(cumulative[..., -1:]) * cumulative[..., -1:]
    return (cumulative < threshold).sum(-1).clamp_max(logits.shape[-1] - 1)


def dimension_order(order: str, n_dims: int, structure) -> list[int]:
    """The autoregressive actor's order of the dimensions (`actor.order`); ConfigError where
    `kinematic` is asked of an env without a MuJoCo body tree."""
    if order == "index":
        return list(range(n_dims))
    if structure is None or not structure.has_tree or structure.actuator_bodies is None:
        raise ConfigError("actor.order=kinematic needs an environment with a MuJoCo kinematic tree; "
                          "this one has none (use actor.order=index)")
    return structure.kinematic_order()


def build_actor(actor_cfg, obs_dim: int, n_dims: int, bins: int, structure=None) -> nn.Module:
    """The actor `actor.kind` names (`structure`: the env's, for `actor.order=kinematic`)."""
    if actor_cfg.kind == "factorised":
        return FactorisedActor(obs_dim, n_dims, bins, actor_cfg.hidden, actor_cfg.layers)
    return AutoregressiveActor(obs_dim, n_dims, bins, actor_cfg.hidden, actor_cfg.layers,
                               dimension_order(actor_cfg.order, n_dims, structure))


class FactorisedActor(nn.Module):
    autoregressive = False

    def __init__(self, obs_dim: int, n_dims: int, bins: int, hidden: int, layers: int):
        super().__init__()
        self.net = mlp(obs_dim, n_dims * bins, hidden, layers)
        self.n_dims, self.bins = n_dims, bins
        self.active_bins: torch.Tensor | None = None  # a growing grid's active bins [bins]; None: all

    def forward(self, obs: torch.Tensor, action: torch.Tensor | None = None) -> torch.Tensor:
        """Logits [B, N, bins] (fp32 under bf16 autocast), a growing grid's inactive bins at
        framework.resolution.MASKED: softmax, samples and argmax give them exactly zero probability.
        `action` is not read: no dimension conditions on another's."""
        return mask_inactive(self.net(obs).view(obs.shape[0], self.n_dims, self.bins).float(), self.active_bins)

    def set_active_bins(self, active: torch.Tensor | None) -> None:
        self.active_bins = None if active is None else active.to(next(self.parameters()).device)

    def sample(self, obs: torch.Tensor, temperature: float = 1.0) -> torch.Tensor:
        """a ~ pi(.|s) (from softmax(logits / temperature)), independently per dimension: [B, N] bin
        indices. This runs in every DAC-AC / DAC-DDPG update (the others' next actions, the labels)."""
        logits = self(obs)
        return self.sample_from_logits(logits if temperature == 1.0 else logits / temperature)

    def sample_from_logits(self, logits: torch.Tensor) -> torch.Tensor:
        """`sample` from logits [B, N, bins] the actor has already computed."""
        return sample_categorical(logits)

    def greedy(self, obs: torch.Tensor) -> torch.Tensor:
        return self(obs).argmax(-1)

    def pick_with_logits(self, obs: torch.Tensor, how: str) -> tuple[torch.Tensor, torch.Tensor]:
        """(a [B, N], logits [B, N, bins]): a sampled from (`how=sample`) or the argmax of (`greedy`)
        the logits, which keep their gradient; one actor pass."""
        logits = self(obs)
        picked = self.sample_from_logits(logits.detach()) if how == "sample" else logits.detach().argmax(-1)
        return picked, logits

    def relaxed_sample(self, obs: torch.Tensor, relax: Callable[[torch.Tensor], torch.Tensor]):
        """(relax(logits) [B, N, bins], logits): `relax` maps logits [..., bins] to a differentiable
        sample (the Gumbel rule's)."""
        logits = self(obs)
        return relax(logits), logits

    @torch.no_grad()
    def joint_probabilities(self, obs: torch.Tensor) -> torch.Tensor:
        """pi(a | s) of every joint action at one state obs [1, obs_dim]: [bins] * N, axis i = a_i."""
        marginals = self(obs)[0].softmax(-1)
        joint = marginals[0]
        for marginal in marginals[1:]:
            joint = joint.unsqueeze(-1) * marginal
        return joint


class AutoregressiveActor(nn.Module):
    """pi(a|s) = prod_i pi_i(a_i | s, a_<i) over the dimensions in `order`, as one MADE-style network:

        t = torso(s)                                          [B, N*width]: each head's state part
        u_i = t_i + sum_{j before i} one_hot(a_j) C_ji        C masked to zero for j not before i
        logits_i = ReLU(u_i) H_i + c_i                        [B, bins]

    `width` units a head (the critic's torso_heads width, framework.critic.head_width), `layers - 1`
    hidden layers in the torso, so the head's layer makes the depth the factorised actor's. Given a
    joint action (teacher forcing) every head's logits come from one pass: the masked matmul and the
    heads as one batched matmul. Sampling and the argmax are sequential (head i needs a_<i): the
    torso runs once and each step adds its choice's row of C to every later head's `u`, a
    [B, bins] x [bins, N*width] matmul, and reads one head. Under `compile=true` the teacher-forced
    pass (`forward`) is compiled; the sequential steps run eager (N small steps a call).
    """
    autoregressive = True

    def __init__(self, obs_dim: int, n_dims: int, bins: int, hidden: int, layers: int, order: list[int]):
        super().__init__()
        if sorted(order) != list(range(n_dims)):
            raise ValueError(f"order must be a permutation of 0..{n_dims - 1}, got {order}")
        self.n_dims, self.bins, self.order = n_dims, bins, list(order)
        self.width = width = head_width("auto", hidden, n_dims)
        self.torso = mlp(obs_dim, n_dims * width, hidden, layers - 1)
        bound = 1.0 / math.sqrt(n_dims * bins)
        self.context = nn.Parameter(torch.empty(n_dims, bins, n_dims * width).uniform_(-bound, bound))
        position = torch.empty(n_dims, dtype=torch.long)
        position[torch.tensor(order)] = torch.arange(n_dims)
        before = position.unsqueeze(1) < position.unsqueeze(0)  # [N_j, N_i]: j comes before i
        self.register_buffer("context_mask", before.repeat_interleave(width, dim=1).unsqueeze(1).float())  # [N, 1, N*width]
        bound = 1.0 / math.sqrt(width)  # nn.Linear's default, per head
        self.head_weight = nn.Parameter(torch.empty(n_dims, width, bins).uniform_(-bound, bound))
        self.head_bias = nn.Parameter(torch.empty(n_dims, bins).uniform_(-bound, bound))
        self.active_bins: torch.Tensor | None = None  # a growing grid's active bins [bins]; None: all

    def set_active_bins(self, active: torch.Tensor | None) -> None:
        self.active_bins = None if active is None else active.to(self.head_bias.device)

    def masked_context(self) -> torch.Tensor:
        """C [N_j, bins, N_i*width], zero wherever j is not before i."""
        return self.context * self.context_mask

    def forward(self, obs: torch.Tensor, action: torch.Tensor | None = None) -> torch.Tensor:
        """Logits [B, N, bins] of every head given the earlier dimensions' actions in `action` [B, N]
        (teacher forcing; fp32, inactive bins masked as FactorisedActor.forward masks them)."""
        if action is None:
            raise ValueError("the autoregressive actor's logits depend on the earlier actions: pass action=")
        return self.logits_given(obs, F.one_hot(action, self.bins).to(self.context.dtype))

    def logits_given(self, obs: torch.Tensor, one_hot: torch.Tensor) -> torch.Tensor:
        """`forward` from one-hot (or relaxed) actions [B, N, bins]."""
        B = obs.shape[0]
        u = self.torso(obs) + one_hot.flatten(1) @ self.masked_context().flatten(0, 1)  # [B, N*width]
        hidden = torch.relu(u).view(B, self.n_dims, self.width).transpose(0, 1)  # [N, B, width]
        logits = torch.baddbmm(self.head_bias.unsqueeze(1), hidden, self.head_weight).transpose(0, 1)
        return mask_inactive(logits.float(), self.active_bins)

    def _in_order(self, obs: torch.Tensor, choose: Callable[[torch.Tensor], torch.Tensor]):
        """Run the heads in order, head i given the earlier choices: `choose` maps head i's logits
        [B, bins] to its choice as a one-hot (or relaxed) row [B, bins]. Returns (choices [B, N, bins],
        logits [B, N, bins]), dimension i at index i. Out of place, so gradients flow through the chain."""
        u = self.torso(obs)  # [B, N*width]
        context = self.masked_context()
        choices, logits = [None] * self.n_dims, [None] * self.n_dims
        for i in self.order:
            head = torch.relu(u[:, i * self.width:(i + 1) * self.width])
            logits[i] = mask_inactive(torch.addmm(self.head_bias[i], head, self.head_weight[i]).float(),
                                      self.active_bins)
            choices[i] = choose(logits[i])
            u = u + choices[i].to(context.dtype) @ context[i]
        return torch.stack(choices, 1), torch.stack(logits, 1)

    def _one_hot(self, pick: Callable[[torch.Tensor], torch.Tensor]):
        return lambda logits: F.one_hot(pick(logits), self.bins).to(logits.dtype)

    @torch.no_grad()
    def sample(self, obs: torch.Tensor, temperature: float = 1.0) -> torch.Tensor:
        """a ~ pi(.|s) in order (each head's softmax(logits / temperature)): [B, N] bin indices."""
        scale = (lambda z: z) if temperature == 1.0 else (lambda z: z / temperature)
        return self._in_order(obs, self._one_hot(lambda z: sample_categorical(scale(z))))[0].argmax(-1)

    @torch.no_grad()
    def greedy(self, obs: torch.Tensor) -> torch.Tensor:
        """The sequential argmax: each head's argmax given the earlier heads' argmaxes."""
        return self._in_order(obs, self._one_hot(lambda z: z.argmax(-1)))[0].argmax(-1)

    def pick_with_logits(self, obs: torch.Tensor, how: str) -> tuple[torch.Tensor, torch.Tensor]:
        """(a [B, N], logits [B, N, bins]): a sampled in order (`how=sample`) or the sequential argmax
        (`greedy`), without gradient; then the logits of every head given a's earlier dimensions in one
        teacher-forced pass, with gradient."""
        picked = self.sample(obs) if how == "sample" else self.greedy(obs)
        return picked, self(obs, picked)

    def relaxed_sample(self, obs: torch.Tensor, relax: Callable[[torch.Tensor], torch.Tensor]):
        """(y [B, N, bins], logits [B, N, bins]): y_i = relax(logits_i), drawn in order with head i
        given the relaxed y_<i, so the gradient reaches an earlier head through a later head's input."""
        return self._in_order(obs, relax)

    @torch.no_grad()
    def joint_probabilities(self, obs: torch.Tensor) -> torch.Tensor:
        """pi(a | s) of every joint action at one state obs [1, obs_dim]: [bins] * N, axis i = a_i, by
        enumeration (bins^N teacher-forced rows; ValueError above JOINT_LIMIT)."""
        count = self.bins ** self.n_dims
        if count > JOINT_LIMIT:
            raise ValueError(f"joint_probabilities enumerates bins^N = {count} joint actions; at most {JOINT_LIMIT}")
        grids = torch.meshgrid(*[torch.arange(self.bins, device=obs.device)] * self.n_dims, indexing="ij")
        actions = torch.stack([g.flatten() for g in grids], 1)  # [bins^N, N], row-major
        log_pi = self(obs.expand(count, -1), actions).log_softmax(-1).gather(-1, actions.unsqueeze(-1)).sum((1, 2))
        return log_pi.exp().view([self.bins] * self.n_dims)


def with_epsilon_noise(action: np.ndarray, epsilon: float, rng: np.random.Generator | None, bins: int,
                       resolution: Resolution | None = None) -> np.ndarray:
    """Each dimension of `action` independently replaced by a uniformly random bin with probability
    epsilon: any of `bins`, or an active one of a growing grid (framework.resolution.uniform_bins)."""
    if epsilon == 0:
        return action
    if rng is None:  # the noise must come from the caller's generator, or a seed would not fix it
        raise ValueError(f"epsilon={epsilon} needs rng, a numpy Generator to draw the noise from")
    explore = rng.random(action.shape[0]) < epsilon
    return np.where(explore, uniform_bins(rng, action.shape[0], bins, resolution), action)

"""The factorised categorical actor: logits [B, N, bins] from the state alone.

Execution is decentralised: each dimension's choice depends on s only, never on the other
dimensions' actions, so the actor acts without the critics at evaluation time.
"""
from __future__ import annotations

import numpy as np
import torch
from torch import nn

from framework.resolution import Resolution, mask_inactive, uniform_bins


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


class FactorisedActor(nn.Module):
    def __init__(self, obs_dim: int, n_dims: int, bins: int, hidden: int, layers: int):
        super().__init__()
        self.net = mlp(obs_dim, n_dims * bins, hidden, layers)
        self.n_dims, self.bins = n_dims, bins
        self.active_bins: torch.Tensor | None = None  # a growing grid's active bins [bins]; None: all

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        """Logits [B, N, bins] (fp32 under bf16 autocast), a growing grid's inactive bins at
        framework.resolution.MASKED: softmax, samples and argmax give them exactly zero probability."""
        return mask_inactive(self.net(obs).view(obs.shape[0], self.n_dims, self.bins).float(), self.active_bins)

    def set_active_bins(self, active: torch.Tensor | None) -> None:
        self.active_bins = None if active is None else active.to(next(self.parameters()).device)

    def sample(self, obs: torch.Tensor) -> torch.Tensor:
        """a ~ pi(.|s), independently per dimension: [B, N] bin indices.

        By the inverse CDF, one uniform per dimension against the cumulative unnormalised
        probabilities: cheaper than torch.multinomial over B*N rows of `bins` choices
        (framework/bench/README.md#choices-made-from-a-measurement), and this runs in every
        DAC-AC / DAC-DDPG update (the others' next actions, the labels)."""
        return self.sample_from_logits(self(obs))

    def sample_from_logits(self, logits: torch.Tensor) -> torch.Tensor:
        """`sample` from logits [B, N, bins] the actor has already computed."""
        cumulative = (logits - logits.amax(-1, keepdim=True)).exp().cumsum(-1)  # [B, N, bins]
        threshold = torch.rand_like(cumulative[..., -1:]) * cumulative[..., -1:]
        return (cumulative < threshold).sum(-1).clamp_max(self.bins - 1)

    def greedy(self, obs: torch.Tensor) -> torch.Tensor:
        return self(obs).argmax(-1)


def with_epsilon_noise(action: np.ndarray, epsilon: float, rng: np.random.Generator | None, bins: int,
                       resolution: Resolution | None = None) -> np.ndarray:
    """Each dimension of `action` independently replaced by a uniformly random bin with probability
    epsilon: any of `bins`, or an active one of a growing grid (framework.resolution.uniform_bins)."""
    if epsilon == 0:
        return action
    explore = rng.random(action.shape[0]) < epsilon
    return np.where(explore, uniform_bins(rng, action.shape[0], bins, resolution), action)

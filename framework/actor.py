"""The factorised categorical actor: logits [B, N, bins] from the state alone.

Execution is decentralised: each dimension's choice depends on s only, never on the other
dimensions' actions, so the actor acts without the critics at evaluation time.
"""
from __future__ import annotations

import torch
from torch import nn


class FactorisedActor(nn.Module):
    def __init__(self, obs_dim: int, n_dims: int, bins: int, hidden: int, layers: int):
        super().__init__()
        blocks: list[nn.Module] = []
        width = obs_dim
        for _ in range(layers):
            blocks += [nn.Linear(width, hidden), nn.ReLU()]
            width = hidden
        blocks.append(nn.Linear(width, n_dims * bins))
        self.net = nn.Sequential(*blocks)
        self.n_dims, self.bins = n_dims, bins

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return self.net(obs).view(obs.shape[0], self.n_dims, self.bins).float()  # fp32 under bf16 autocast

    def sample(self, obs: torch.Tensor) -> torch.Tensor:
        """a ~ pi(.|s), independently per dimension: [B, N] bin indices."""
        logits = self(obs)
        return torch.multinomial(logits.softmax(-1).flatten(0, 1), 1).view(obs.shape[0], self.n_dims)

    def greedy(self, obs: torch.Tensor) -> torch.Tensor:
        return self(obs).argmax(-1)

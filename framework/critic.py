"""The decomposed critic: Q[K, B, N, bins] from the state and each dimension's conditioning set.

Dimension i's critic sees `[s, a_values * M[i]]`: the state and the actions of the dimensions
in C_i (row i of the boolean conditioning mask M), the others pinned to zero. It outputs one
value per choice of a_i. Backbones (all batched, no loop over members or dimensions):
- `shared`: one MLP per member with N*bins outputs on `[s, a_values[:, C]]`; exact only when
  every row of M is the same C (empty, full). With C empty this is DecQN's network.
- `per_dimension`: K*N MLPs, one per (member, dimension), each on its own masked input; exact
  for any M (the paper's DAC critic).
`auto` picks `shared` where it is exact and `per_dimension` otherwise.
"""
from __future__ import annotations

import torch
from torch import nn

from framework.errors import ConfigError
from framework.nets import EnsembleMLP

BACKBONES = ("auto", "shared", "per_dimension")


def rows_all_equal(mask: torch.Tensor) -> bool:
    return bool((mask == mask[:1]).all())


class Critic(nn.Module):
    def __init__(self, obs_dim: int, n_dims: int, bins: int, mask: torch.Tensor, *,
                 ensemble: int, hidden: int, layers: int, layer_norm: bool, backbone: str = "auto"):
        super().__init__()
        mask = torch.as_tensor(mask, dtype=torch.bool)
        if mask.shape != (n_dims, n_dims):
            raise ValueError(f"conditioning mask must be [{n_dims}, {n_dims}], got {tuple(mask.shape)}")
        if backbone not in BACKBONES:
            raise ConfigError(f"critic.backbone must be one of {', '.join(BACKBONES)}, got '{backbone}'")
        if backbone == "auto":
            backbone = "shared" if rows_all_equal(mask) else "per_dimension"
        if backbone == "shared" and not rows_all_equal(mask):
            raise ConfigError("critic.backbone=shared needs a strategy whose C_i is the same for every i "
                              "(empty, full); use per_dimension or auto")
        self.backbone, self.ensemble, self.n_dims, self.bins = backbone, ensemble, n_dims, bins
        self.register_buffer("mask", mask)
        if backbone == "shared":
            # Columns of the action vector every dimension conditions on (the common row of M).
            self.register_buffer("context_columns", mask[0].nonzero().flatten())
            in_dim = obs_dim + len(self.context_columns)
            self.net = EnsembleMLP(ensemble, in_dim, n_dims * bins, hidden, layers, layer_norm)
        else:
            self.register_buffer("mask_values", mask.float())
            self.net = EnsembleMLP(ensemble * n_dims, obs_dim + n_dims, bins, hidden, layers, layer_norm)

    @property
    def needs_actions(self) -> bool:
        return bool(self.mask.any())

    def forward(self, obs: torch.Tensor, action_values: torch.Tensor | None = None) -> torch.Tensor:
        """obs [B, obs_dim], action_values [B, N] (None when no C_i is used) -> Q [K, B, N, bins]."""
        K, N, B = self.ensemble, self.n_dims, obs.shape[0]
        if self.backbone == "shared":
            x = obs
            if len(self.context_columns):
                x = torch.cat([obs, action_values[:, self.context_columns]], dim=-1)
            return self.net(x).view(K, B, N, self.bins)
        # per_dimension: input of (member k, dimension i) is [s, a_values * M[i]].
        context = action_values.unsqueeze(0) * self.mask_values.unsqueeze(1)  # [N, B, N]
        x = torch.cat([obs.unsqueeze(0).expand(N, -1, -1), context], dim=-1)  # [N, B, obs+N]
        x = x.unsqueeze(0).expand(K, -1, -1, -1).reshape(K * N, B, -1)
        return self.net(x).view(K, N, B, self.bins).transpose(1, 2)

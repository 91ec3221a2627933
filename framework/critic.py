"""The decomposed critic: Q[K, B, N, bins] from the state and each dimension's conditioning set.

Dimension i's critic sees the state and a context c_i built from the actions of the
dimensions in C_i, and outputs one value per choice of a_i. The context is either
- fixed: `a_values * M[i]` for a boolean conditioning mask M (row i = C_i; the others pinned
  to zero), or
- learned: a module from the strategy (e.g. attention) returning c_i of its own width.
Backbones, all batched (no loop over members or dimensions):
- `shared`: one MLP per member with N*bins outputs on `[s, a_values[:, C]]`; exact only when
  every row of M is the same C (empty, full). With C empty this is DecQN's network.
- `per_dimension`: K*N MLPs, one per (member, dimension), each on `[s, c_i]`; exact for any
  context (the paper's DAC critic), at K*N times the hidden-layer work.
- `torso_heads`: per member, a state torso (layers-1 hidden layers) ending in a small embedding
  e_i(s) per dimension, then per (member, dimension) a one-hidden-layer head on `[e_i(s), c_i]`.
  Exact for any context too (head i sees only c_i), at about the cost of the shared network.
`auto` picks `shared` where it is exact and `per_dimension` otherwise.
"""
from __future__ import annotations

import torch
from torch import nn

from framework.errors import ConfigError
from framework.nets import EnsembleMLP

BACKBONES = ("auto", "shared", "per_dimension", "torso_heads")


def rows_all_equal(mask: torch.Tensor) -> bool:
    return bool((mask == mask[:1]).all())


class MaskContext(nn.Module):
    """c_i = a_values * M[i]: the same for every member, so its member axis has size 1."""

    def __init__(self, mask: torch.Tensor):
        super().__init__()
        self.register_buffer("mask_values", mask.float())
        self.context_dim = mask.shape[0]

    def forward(self, obs: torch.Tensor, action_values: torch.Tensor) -> torch.Tensor:
        return (action_values.unsqueeze(0) * self.mask_values.unsqueeze(1)).unsqueeze(0)  # [1, N, B, N]


class Critic(nn.Module):
    def __init__(self, obs_dim: int, n_dims: int, bins: int, conditioning, *, ensemble: int, hidden: int,
                 layers: int, layer_norm: bool, backbone: str = "auto", embed_dim: int = 8, head_hidden: int = 32):
        """`conditioning`: a boolean mask [N, N], or a learned context module (with `context_dim`
        and `mask`, the C_i it may read) from the strategy."""
        super().__init__()
        if backbone not in BACKBONES:
            raise ConfigError(f"critic.backbone must be one of {', '.join(BACKBONES)}, got '{backbone}'")
        if isinstance(conditioning, nn.Module):
            self.context, mask = conditioning, conditioning.mask
        else:
            mask = torch.as_tensor(conditioning, dtype=torch.bool)
            self.context = MaskContext(mask)
        if mask.shape != (n_dims, n_dims):
            raise ValueError(f"conditioning mask must be [{n_dims}, {n_dims}], got {tuple(mask.shape)}")
        fixed = isinstance(self.context, MaskContext)
        if backbone == "auto":
            backbone = "shared" if fixed and rows_all_equal(mask) else "per_dimension"
        if backbone == "shared" and not (fixed and rows_all_equal(mask)):
            raise ConfigError("critic.backbone=shared needs a fixed strategy whose C_i is the same for every i "
                              "(empty, full); use per_dimension, torso_heads or auto")
        self.backbone, self.ensemble, self.n_dims, self.bins = backbone, ensemble, n_dims, bins
        self.register_buffer("mask", mask.clone())
        context_dim = self.context.context_dim
        if backbone == "shared":
            # Columns of the action vector every dimension conditions on (the common row of M).
            self.register_buffer("context_columns", mask[0].nonzero().flatten())
            self.net = EnsembleMLP(ensemble, obs_dim + len(self.context_columns), n_dims * bins,
                                   hidden, layers, layer_norm)
        elif backbone == "per_dimension":
            self.net = EnsembleMLP(ensemble * n_dims, obs_dim + context_dim, bins, hidden, layers, layer_norm)
        else:
            self.embed_dim = embed_dim
            self.torso = EnsembleMLP(ensemble, obs_dim, n_dims * embed_dim, hidden, layers - 1, layer_norm)
            self.heads = EnsembleMLP(ensemble * n_dims, embed_dim + context_dim, bins, head_hidden, 1, layer_norm)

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
            return self.net(x).view(K, B, N, self.bins).float()  # fp32 out under bf16 autocast too
        if action_values is None:
            action_values = obs.new_zeros(B, N)
        context = self.context(obs, action_values)  # [K or 1, N, B, C]
        context = context.expand(K, -1, -1, -1)
        if self.backbone == "per_dimension":
            state = obs.expand(K, N, -1, -1)
        else:
            state = self.torso(obs).view(K, B, N, self.embed_dim).transpose(1, 2)  # e_i(s): [K, N, B, E]
        x = torch.cat([state, context], dim=-1).reshape(K * N, B, -1)
        q = (self.net if self.backbone == "per_dimension" else self.heads)(x)
        return q.view(K, N, B, self.bins).transpose(1, 2).float()

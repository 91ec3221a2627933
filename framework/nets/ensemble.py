"""Batched ensembles: one weight tensor [members, in, out] per layer, no Python loop over members.

A "member" is any independent network: an ensemble member of a shared critic, or one
(member, dimension) pair of a per-dimension critic. Inputs are [members, batch, features].
"""
from __future__ import annotations

import contextlib
import math

import torch
import torch.nn.functional as F
from torch import nn


class EnsembleLinear(nn.Module):
    def __init__(self, members: int, in_features: int, out_features: int):
        super().__init__()
        self.weight = nn.Parameter(torch.empty(members, in_features, out_features))
        self.bias = nn.Parameter(torch.empty(members, 1, out_features))
        # nn.Linear's default initialisation, drawn independently for every member.
        bound = 1.0 / math.sqrt(in_features)
        nn.init.uniform_(self.weight, -bound, bound)
        nn.init.uniform_(self.bias, -bound, bound)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return torch.baddbmm(self.bias, x, self.weight)

    def extra_repr(self) -> str:
        m, i, o = self.weight.shape
        return f"members={m}, in_features={i}, out_features={o}"


class EnsembleLayerNorm(nn.Module):
    """LayerNorm over features with its own scale and shift for every member."""

    def __init__(self, members: int, features: int, eps: float = 1e-5):
        super().__init__()
        self.weight = nn.Parameter(torch.ones(members, 1, features))
        self.bias = nn.Parameter(torch.zeros(members, 1, features))
        self.eps = eps

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        x = F.layer_norm(x, x.shape[-1:], eps=self.eps)
        return torch.addcmul(self.bias, x, self.weight)


class EnsembleMLP(nn.Module):
    """`layers` hidden blocks of Linear -> [LayerNorm] -> ReLU, then a linear output layer."""

    def __init__(self, members: int, in_features: int, out_features: int,
                 hidden: int, layers: int, layer_norm: bool):
        super().__init__()
        blocks: list[nn.Module] = []
        width = in_features
        for _ in range(layers):
            blocks.append(EnsembleLinear(members, width, hidden))
            if layer_norm:
                blocks.append(EnsembleLayerNorm(members, hidden))
            blocks.append(nn.ReLU())
            width = hidden
        blocks.append(EnsembleLinear(members, width, out_features))
        self.net = nn.Sequential(*blocks)
        self.members = members

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """x: [members, B, in] (or [B, in], shared by all members) -> [members, B, out]."""
        if x.dim() == 2:
            x = x.unsqueeze(0).expand(self.members, -1, -1)
        return self.net(x)


@contextlib.contextmanager
def frozen(module: nn.Module):
    """Treat `module`'s parameters as constants inside the block: a loss formed there moves
    everything but them (an actor's loss through its critic)."""
    module.requires_grad_(False)
    try:
        yield module
    finally:
        module.requires_grad_(True)

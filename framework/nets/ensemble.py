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


class EnsembleInputLinear(nn.Module):
    """A first layer whose input comes in parts, each handled by its cheapest matmul:

        y_m = x_m W_m  +  s W^s_m  +  (a * mask_m) W^a_m  +  b_m

    - `member` x [M, B, P]: a different input per member (a batched matmul);
    - `state` s [B, S]: one input for all members, one GEMM against [S, M * out];
    - `actions` a [B, A]: one input for all members, each member reading only the features its
      mask row allows; the mask zeroes weight rows rather than inputs (exactly the same result),
      so the input is never copied per member: one GEMM against [A, M * out].
    For a per-dimension critic (M = K*N members, K ensemble members x N dimensions) this avoids
    building a [K*N, B, features] concatenation of state and masked actions in every pass.
    The member dimension of the weights is in the middle ([features, M, out]) so each part is one
    GEMM without copies; `member_weight` is [M, P, out] like `EnsembleLinear`.
    """

    def __init__(self, members: int, out_features: int, *, member_features: int = 0, state_features: int = 0,
                 action_mask: torch.Tensor | None = None):
        super().__init__()
        self.members, self.out_features = members, out_features
        self.member_features, self.state_features = member_features, state_features
        self.action_features = 0 if action_mask is None else action_mask.shape[1]
        self.in_features = member_features + state_features + self.action_features
        bound = 1.0 / math.sqrt(self.in_features)  # nn.Linear's default over the whole input

        def weight(*shape):
            return nn.Parameter(torch.empty(*shape).uniform_(-bound, bound))

        self.member_weight = weight(members, member_features, out_features) if member_features else None
        self.state_weight = weight(state_features, members, out_features) if state_features else None
        self.action_weight = weight(self.action_features, members, out_features) if self.action_features else None
        if action_mask is not None:
            if action_mask.shape[0] != members:
                raise ValueError(f"action_mask must be [{members}, A], got {tuple(action_mask.shape)}")
            self.register_buffer("action_mask", action_mask.T.float().unsqueeze(-1).contiguous())  # [A, M, 1]
        self.bias = weight(members, 1, out_features)

    def forward(self, member: torch.Tensor | None = None, state: torch.Tensor | None = None,
                actions: torch.Tensor | None = None) -> torch.Tensor:
        M, out = self.members, self.out_features
        shared = None  # [B, M * out]: the parts every member reads from the same input
        if self.state_weight is not None:
            shared = state @ self.state_weight.view(self.state_features, M * out)
        if self.action_weight is not None:
            w = (self.action_weight * self.action_mask).view(self.action_features, M * out)
            shared = actions @ w if shared is None else torch.addmm(shared, actions, w)
        y = self.bias if self.member_weight is None else torch.baddbmm(self.bias, member, self.member_weight)
        if shared is not None:
            y = y + shared.view(-1, M, out).transpose(0, 1)
        return y

    def member_rows(self, m: int) -> torch.Tensor:
        """Member m's weight [in, out] over its whole input in the order [member, state, actions],
        mask applied: the nn.Linear it equals on `cat([x_m, s, a * mask_m])`."""
        parts = []
        if self.member_weight is not None:
            parts.append(self.member_weight[m])
        if self.state_weight is not None:
            parts.append(self.state_weight[:, m])
        if self.action_weight is not None:
            parts.append(self.action_weight[:, m] * self.action_mask[:, m])
        return torch.cat(parts)

    def extra_repr(self) -> str:
        return (f"members={self.members}, member_features={self.member_features}, "
                f"state_features={self.state_features}, action_features={self.action_features}, "
                f"out_features={self.out_features}")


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
    """`layers` hidden blocks of Linear -> [LayerNorm] -> ReLU, then a linear output layer.

    `in_features` is an int (the first layer an EnsembleLinear) or an `EnsembleInputLinear` to
    use as the first layer; the forward then takes that layer's inputs (by keyword)."""

    def __init__(self, members: int, in_features, out_features: int,
                 hidden: int, layers: int, layer_norm: bool):
        super().__init__()
        blocks: list[nn.Module] = []
        width = in_features
        for j in range(layers):
            if j == 0 and isinstance(in_features, EnsembleInputLinear):
                blocks.append(in_features)
            else:
                blocks.append(EnsembleLinear(members, width, hidden))
            if layer_norm:
                blocks.append(EnsembleLayerNorm(members, hidden))
            blocks.append(nn.ReLU())
            width = hidden
        blocks.append(EnsembleLinear(members, width, out_features))
        self.net = nn.Sequential(*blocks)
        self.members = members

    def forward(self, x: torch.Tensor | None = None, **parts: torch.Tensor) -> torch.Tensor:
        """x: [members, B, in] (or [B, in], shared by all members) -> [members, B, out]; or, with
        an EnsembleInputLinear first layer, its parts (member=, state=, actions=)."""
        if parts:
            first, *rest = self.net
            x = first(**parts)
            for block in rest:
                x = block(x)
            return x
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

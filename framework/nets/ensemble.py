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
    def __init__(self, members: int, in_features: int, out_features: int, bias: bool = True):
        super().__init__()
        self.weight = nn.Parameter(torch.empty(members, in_features, out_features))
        self.bias = nn.Parameter(torch.empty(members, 1, out_features)) if bias else None
        # nn.Linear's default initialisation, drawn independently for every member.
        bound = 1.0 / math.sqrt(in_features)
        nn.init.uniform_(self.weight, -bound, bound)
        if bias:
            nn.init.uniform_(self.bias, -bound, bound)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return torch.bmm(x, self.weight) if self.bias is None else torch.baddbmm(self.bias, x, self.weight)

    def member_rows(self, m: int) -> torch.Tensor:
        """Member m's weight [in, out]: the nn.Linear it equals (as EnsembleInputLinear's)."""
        return self.weight[m]

    def extra_repr(self) -> str:
        m, i, o = self.weight.shape
        return f"members={m}, in_features={i}, out_features={o}"


class EnsembleInputLinear(nn.Module):
    """A first layer whose input comes in two parts:

        y_m = x_m W_m  +  (u * mask_m) U_m  +  b_m

    - `member` x [M, B, P]: a different input per member;
    - `shared` u [B, F]: one input for all members, each member reading only the features its
      mask row allows. The mask multiplies the weights, not the input (the same result), and
      the input enters every member's batched matmul as a stride-0 view: no per-member copy.
    For a per-dimension critic (M = K*N members: K ensemble members x N dimensions) `shared` is
    `[s, a]` with member (k, i) masked to `[s, a_{C_i}]`, so no [K*N, B, features] concatenation
    of state and masked actions is ever built. Under compile=true the mask multiply fuses with
    the weights' bf16 cast.
    """

    def __init__(self, members: int, out_features: int, *, member_features: int = 0, shared_features: int = 0,
                 shared_mask: torch.Tensor | None = None, bias: bool = True):
        """`shared_mask` (bool): which shared features each member reads, [members, shared_features],
        or [members, shared_features, out_features] where outputs read different features (None: all)."""
        super().__init__()
        if not member_features and not shared_features:
            raise ValueError("EnsembleInputLinear needs member_features or shared_features")
        self.members, self.out_features = members, out_features
        self.member_features, self.shared_features = member_features, shared_features
        self.in_features = member_features + shared_features
        bound = 1.0 / math.sqrt(self.in_features)  # nn.Linear's default over the whole input

        def weight(*shape):
            return nn.Parameter(torch.empty(*shape).uniform_(-bound, bound))

        self.member_weight = weight(members, member_features, out_features) if member_features else None
        self.shared_weight = weight(members, shared_features, out_features) if shared_features else None
        if shared_mask is not None:
            if shared_mask.shape not in ((members, shared_features), (members, shared_features, out_features)):
                raise ValueError(f"shared_mask must be [{members}, {shared_features}] or "
                                 f"[{members}, {shared_features}, {out_features}], got {tuple(shared_mask.shape)}")
            shared_mask = shared_mask.float()
            shared_mask = shared_mask.unsqueeze(-1) if shared_mask.dim() == 2 else shared_mask  # [M, F, 1 or O]
        self.register_buffer("shared_mask", shared_mask)
        self.bias = weight(members, 1, out_features) if bias else None

    def effective_shared_weight(self) -> torch.Tensor:
        return self.shared_weight if self.shared_mask is None else self.shared_weight * self.shared_mask

    def forward(self, member: torch.Tensor | None = None, shared: torch.Tensor | None = None) -> torch.Tensor:
        y = self.bias
        if self.member_weight is not None:
            y = torch.bmm(member, self.member_weight) if y is None else torch.baddbmm(y, member, self.member_weight)
        if self.shared_weight is not None:
            shared, weight = shared.expand(self.members, -1, -1), self.effective_shared_weight()
            y = torch.bmm(shared, weight) if y is None else torch.baddbmm(y, shared, weight)
        return y

    def member_rows(self, m: int) -> torch.Tensor:
        """Member m's weight [in, out] over its whole input `cat([x_m, u])`, mask applied: the
        nn.Linear it equals."""
        parts = [] if self.member_weight is None else [self.member_weight[m]]
        if self.shared_weight is not None:
            shared = self.shared_weight[m]
            parts.append(shared if self.shared_mask is None else shared * self.shared_mask[m])
        return torch.cat(parts)

    def extra_repr(self) -> str:
        return (f"members={self.members}, member_features={self.member_features}, "
                f"shared_features={self.shared_features}, masked={self.shared_mask is not None}, "
                f"out_features={self.out_features}")


class EnsembleLayerNorm(nn.Module):
    """LayerNorm over features with its own scale and shift for every member.

    The normalisation is given a unit scale and a zero shift (constants, not in the state_dict):
    torch's CPU kernel takes a scalar loop when either is missing and its vectorised loop when both
    are given, with the same formula, so the numbers are bitwise those of no affine at all
    (x * 1 and x + 0 are exact) in half the time, forward and backward. The members' own scale and
    shift follow in one addcmul."""

    def __init__(self, members: int, features: int, eps: float = 1e-5):
        super().__init__()
        self.weight = nn.Parameter(torch.ones(members, 1, features))
        self.bias = nn.Parameter(torch.zeros(members, 1, features))
        self.register_buffer("unit_scale", torch.ones(features), persistent=False)
        self.register_buffer("zero_shift", torch.zeros(features), persistent=False)
        self.eps = eps

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        x = F.layer_norm(x, x.shape[-1:], self.unit_scale, self.zero_shift, eps=self.eps)
        return torch.addcmul(self.bias, x, self.weight)


class EnsembleMLP(nn.Module):
    """`layers` hidden blocks of Linear -> [LayerNorm] -> ReLU, then a linear output layer.

    `in_features` is an int (the first layer an EnsembleLinear) or an `EnsembleInputLinear` to
    use as the first layer; the forward then takes that layer's inputs (by keyword)."""

    def __init__(self, members: int, in_features, out_features: int,
                 hidden: int, layers: int, layer_norm: bool):
        super().__init__()
        if isinstance(in_features, EnsembleInputLinear) and layers < 1:
            raise ValueError("an EnsembleInputLinear first layer needs layers >= 1")
        blocks: list[nn.Module] = []
        width = in_features
        for j in range(layers):
            if j == 0 and isinstance(in_features, EnsembleInputLinear):
                blocks.append(in_features)
            else:
                blocks.append(EnsembleLinear(members, width, hidden))
            if layer_norm:
                blocks.append(EnsembleLayerNorm(members, hidden))
            # In place: its input is the fresh output of the layer (or LayerNorm affine) before it,
            # whose backward does not read it; one [members, B, hidden] buffer fewer per layer.
            blocks.append(nn.ReLU(inplace=True))
            width = hidden
        blocks.append(EnsembleLinear(members, width, out_features))
        self.net = nn.Sequential(*blocks)
        self.members = members

    def forward(self, x: torch.Tensor | None = None, **parts: torch.Tensor) -> torch.Tensor:
        """x: [members, B, in] (or [B, in], shared by all members) -> [members, B, out]; or, with
        an EnsembleInputLinear first layer, its parts (member=, shared=)."""
        if parts:
            first, *rest = self.net
            x = first(**parts)
            for block in rest:
                x = block(x)
            return x
        if x.dim() == 2:
            x = x.unsqueeze(0).expand(self.members, -1, -1)
        return self.net(x)


class EnsembleBlockHeads(nn.Module):
    """`heads` small output heads per member, side by side: head h owns the hidden units
    h*width ... (h+1)*width - 1 of its input and nothing else.

        x [members, B, heads*width] (pre-activations) -> ReLU -> head h: Linear(width, out_features)
          -> [members, B, heads*out_features]

    The heads' linear layers run as one block-diagonal matmul per member: `heads` times the
    FLOPs of one small matmul per head, but one well-shaped GEMM instead of members*heads tiny
    ones, and no transposes. (No LayerNorm here: a per-head one over `width` units, or one over
    the state part of all heads' units, made the compiled critic's passes far slower on CPU
    (framework/bench/README.md#where-the-time-goes), for a layer whose inputs come from
    LayerNorm-ed torso features anyway.)
    """

    def __init__(self, members: int, heads: int, width: int, out_features: int):
        super().__init__()
        self.heads, self.width, self.out_features = heads, width, out_features
        bound = 1.0 / math.sqrt(width)  # nn.Linear's default, per head
        self.weight = nn.Parameter(torch.empty(members, heads, width, out_features).uniform_(-bound, bound))
        self.bias = nn.Parameter(torch.empty(members, 1, heads * out_features).uniform_(-bound, bound))

    def block_diagonal_weight(self) -> torch.Tensor:
        """[members, heads*width, heads*out]: head h's weight in block (h, h), zeros elsewhere.
        (diag_embed, not a multiply by an identity: the latter's backward is a reduction over
        heads, which Inductor's CPU code runs as thousands of tiny parallel regions.)"""
        M, H, W, O = self.weight.shape
        blocks = torch.diag_embed(self.weight.permute(0, 2, 3, 1))  # [M, W, O, H, H]: (i, j) = weight[i] iff i == j
        return blocks.permute(0, 3, 1, 4, 2).reshape(M, H * W, H * O)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return torch.baddbmm(self.bias, torch.relu(x), self.block_diagonal_weight())

    def extra_repr(self) -> str:
        M, H, W, O = self.weight.shape
        return f"members={M}, heads={H}, width={W}, out_features={O}"


@contextlib.contextmanager
def frozen(module: nn.Module):
    """Treat `module`'s parameters as constants inside the block: a loss formed there moves
    everything but them (an actor's loss through its critic)."""
    module.requires_grad_(False)
    try:
        yield module
    finally:
        module.requires_grad_(True)

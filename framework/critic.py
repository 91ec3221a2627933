"""The decomposed critic: Q[K, B, N, bins] from the state and each dimension's conditioning set.

Dimension i's critic sees the state and a context c_i built from the actions of the
dimensions in C_i, and outputs one value per choice of a_i. The context is either
- fixed: `a_values * M[i]` for a boolean conditioning mask M (row i = C_i; the others pinned
  to zero). The first layer applies M to its weights instead (`EnsembleInputLinear`): the same
  numbers, without a masked copy of state and actions per (member, dimension); or
- learned: a module from the strategy (e.g. attention) returning c_i of its own width.
Backbones, all batched (no loop over members or dimensions):
- `shared`: one MLP per member with N*bins outputs on `[s, a_values[:, C]]`; exact only when
  every row of M is the same C (empty, full). With C empty this is DecQN's network.
- `per_dimension`: K*N MLPs, one per (member, dimension), each on `[s, c_i]`; exact for any
  context (the paper's DAC critic), at K*N times the hidden-layer work.
- `torso_heads`: per member, a state torso (layers-1 hidden layers) whose output layer gives
  each dimension's head the state part of its hidden layer, `head_hidden` units (`auto`: see
  `head_width`); head i adds the part from its context c_i (a masked matmul), then ReLU -> bins
  outputs (LayerNorm, where on, is in the torso's hidden layers). The heads together are one
  more hidden layer, N*head_hidden wide, block-structured so that head i sees only c_i
  (`EnsembleBlockHeads`): exact for any context, at about `shared`'s matmul work for small N and
  more for large N (per task: framework/bench/README.md#flop-shares-what-each-critic-costs-in-matmul-work).
`auto` picks `shared` where it is exact and `per_dimension` otherwise.
"""
from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import nn

from framework.errors import ConfigError
from framework.keys import key, one_of, piece_keys, positive_int_or_auto
from framework.nets import EnsembleBlockHeads, EnsembleInputLinear, EnsembleLinear, EnsembleMLP
from framework.resolution import mask_inactive

BACKBONES = ("auto", "shared", "per_dimension", "torso_heads")



@piece_keys("critic")
@dataclass
class BackboneKeys:
    backbone: str = key("auto", one_of(*BACKBONES))  # auto | shared | per_dimension | torso_heads (above)
    # torso_heads: units of each (member, dimension) head; auto = max(16, ceil(hidden / N))
    head_hidden: int | str = key("auto", positive_int_or_auto)


# auto's floor, chosen from learning runs: paper_figures/RESULTS.md#which-head-width-for-torso_heads
MIN_HEAD_HIDDEN = 16


def head_width(head_hidden: int | str, hidden: int, n_dims: int) -> int:
    """torso_heads' units per head. `auto`: the heads together at least as wide as the hidden layer
    they replace, so that a small N does not squeeze every Q_i through a few units, and at least
    MIN_HEAD_HIDDEN each, so that large N (dog: 38 x 16) keeps its cost (the runs behind it:
    paper_figures/RESULTS.md#which-head-width-for-torso_heads)."""
    if head_hidden == "auto":
        return max(MIN_HEAD_HIDDEN, -(-hidden // n_dims))
    return int(head_hidden)


def rows_all_equal(mask: torch.Tensor) -> bool:
    return bool((mask == mask[:1]).all())


def resolved_backbone(backbone: str, fixed: bool, mask: torch.Tensor) -> str:
    """The backbone `critic.backbone` names for this conditioning (`auto`: shared where a fixed mask's
    rows are all equal, else per_dimension); ConfigError where it cannot hold the mask."""
    if backbone not in BACKBONES:
        raise ConfigError(f"critic.backbone must be one of {', '.join(BACKBONES)}, got '{backbone}'")
    if backbone == "auto":
        return "shared" if fixed and rows_all_equal(mask) else "per_dimension"
    if backbone == "shared" and not (fixed and rows_all_equal(mask)):
        raise ConfigError("critic.backbone=shared needs a fixed strategy whose C_i is the same for every i "
                          "(empty, full); use per_dimension, torso_heads or auto")
    return backbone


class Critic(nn.Module):
    def __init__(self, obs_dim: int, n_dims: int, bins: int, conditioning, *, ensemble: int, hidden: int,
                 layers: int, layer_norm: bool, backbone: str = "auto", head_hidden: int | str = "auto"):
        """`conditioning`: a boolean mask [N, N], or a learned context module (with `context_dim`
        and `mask`, the C_i it may read) from the strategy."""
        super().__init__()
        if isinstance(conditioning, nn.Module):  # learned: c_i = context(s, a) [K or 1, N, B, C]
            self.context, mask = conditioning, conditioning.mask
        else:
            self.context, mask = None, torch.as_tensor(conditioning, dtype=torch.bool)
        if mask.shape != (n_dims, n_dims):
            raise ValueError(f"conditioning mask must be [{n_dims}, {n_dims}], got {tuple(mask.shape)}")
        fixed = self.context is None
        backbone = resolved_backbone(backbone, fixed, mask)
        self.backbone, self.ensemble, self.n_dims, self.bins = backbone, ensemble, n_dims, bins
        # A growing grid's active bins [bins] (framework/resolution.py); None: every bin, nothing masked.
        # Not a buffer: the level is the agent's state, and a fixed grid's checkpoint stays as it was.
        self.active_bins: torch.Tensor | None = None
        self.register_buffer("mask", mask.clone())
        if backbone == "shared":
            # Columns of the action vector every dimension conditions on (the common row of M).
            self.register_buffer("context_columns", mask[0].nonzero().flatten())
            self.net = EnsembleMLP(ensemble, obs_dim + len(self.context_columns), n_dims * bins,
                                   hidden, layers, layer_norm)
        elif backbone == "per_dimension":
            if fixed:  # shared input [s, a], member (k, i) masked to [s, a_{C_i}]
                member_masks = mask.repeat(ensemble, 1)  # row k*N + i is M[i]
                reads = torch.cat([torch.ones(ensemble * n_dims, obs_dim, dtype=torch.bool), member_masks], 1)
                first = EnsembleInputLinear(ensemble * n_dims, hidden, shared_features=obs_dim + n_dims,
                                            shared_mask=reads)
            else:  # shared s, learned per-member context c_i
                first = EnsembleInputLinear(ensemble * n_dims, hidden, member_features=self.context.context_dim,
                                            shared_features=obs_dim)
            self.net = EnsembleMLP(ensemble * n_dims, first, bins, hidden, layers, layer_norm)
        else:
            self.head_hidden = head_hidden = head_width(head_hidden, hidden, n_dims)
            width = n_dims * head_hidden  # all heads' hidden units side by side: column i*head_hidden + h
            self.torso = EnsembleMLP(ensemble, obs_dim, width, hidden, layers - 1, layer_norm)
            if fixed:  # a [B, N] -> [K, B, N*head_hidden] matmul; head i's columns read only a_{C_i}
                reads = mask.T.repeat_interleave(head_hidden, dim=1).repeat(ensemble, 1, 1)  # [K, N_j, width]
                self.head_context = EnsembleInputLinear(ensemble, width, shared_features=n_dims, shared_mask=reads,
                                                        bias=False)
            else:  # per (member, dimension): c_i -> head i's hidden units
                self.head_context = EnsembleLinear(ensemble * n_dims, self.context.context_dim, head_hidden, bias=False)
            self.heads = EnsembleBlockHeads(ensemble, n_dims, head_hidden, bins)

    @property
    def needs_actions(self) -> bool:
        return bool(self.mask.any())

    def set_mask(self, mask: torch.Tensor) -> None:
        """Revise the conditioning sets in place (an adaptive strategy's selection): the mask buffer and
        the first layer's weight mask, which are the only places a fixed context reads it."""
        if self.context is not None or self.backbone == "shared":
            raise ValueError(f"a {self.backbone} critic with a {'learned' if self.context is not None else 'shared'} "
                             "context cannot change its conditioning sets")
        mask = mask.to(self.mask.device, torch.bool)
        self.mask.copy_(mask)
        if self.backbone == "per_dimension":  # member k*N + i reads [s, a_{C_i}]
            first = self.net.net[0]
            first.shared_mask[:, first.shared_features - self.n_dims:, 0] = mask.repeat(self.ensemble, 1)
        else:  # head i's columns read a_{C_i}
            self.head_context.shared_mask.copy_(mask.T.repeat_interleave(self.head_hidden, dim=1).expand_as(
                self.head_context.shared_mask))

    def action_weight_norms(self) -> torch.Tensor:
        """[N_i, N_j]: the norm of the first-layer weights through which a_j reaches dimension i's critic
        (over hidden units; mean over members), whether or not the mask lets a_j in now."""
        if self.context is not None or self.backbone == "shared":
            raise ValueError(f"a {self.backbone} critic has no per-dimension weights reading each a_j")
        if self.backbone == "per_dimension":  # [K*N_i, obs + N_j, hidden]: the rows reading the actions
            weight = self.net.net[0].shared_weight[:, -self.n_dims:]
            return weight.norm(dim=-1).view(self.ensemble, self.n_dims, self.n_dims).mean(0)
        weight = self.head_context.shared_weight  # [K, N_j, N_i * head_hidden]
        norms = weight.view(self.ensemble, self.n_dims, self.n_dims, self.head_hidden).norm(dim=-1)  # [K, N_j, N_i]
        return norms.mean(0).T

    def forward(self, obs: torch.Tensor, action_values: torch.Tensor | None = None) -> torch.Tensor:
        """obs [B, obs_dim], action_values [B, N] (None when no C_i is used) -> Q [K, B, N, bins], the
        inactive bins of a growing grid at framework.resolution.MASKED: the one place the mask is applied
        for every consumer of the critics (framework/resolution.py says why that suffices)."""
        return mask_inactive(self._all_bins(obs, action_values), self.active_bins)

    def at_actions(self, obs: torch.Tensor, action_values: torch.Tensor) -> torch.Tensor:
        """obs [B, obs_dim], action_values [B, J, N] (J joint actions a state) -> Q [K, B, J, N, bins],
        masked as `forward` masks it. torso_heads computes its state torso once a state, not once a row
        (what the joint greedy's tables and enumeration ask for); the others evaluate every row."""
        B, J, N = action_values.shape
        flat = action_values.reshape(B * J, N)
        if self.backbone != "torso_heads" or self.context is not None:
            q = self(obs.repeat_interleave(J, 0), flat)
        else:
            torso = self.torso(obs).repeat_interleave(J, 1)  # [K, B*J, N*head_hidden]
            q = mask_inactive(self.heads(torso + self.head_context(shared=flat)).view(
                self.ensemble, B * J, N, self.bins).float(), self.active_bins)
        return q.view(self.ensemble, B, J, N, self.bins)

    def set_active_bins(self, active: torch.Tensor | None) -> None:
        self.active_bins = None if active is None else active.to(self.mask.device)

    def _all_bins(self, obs: torch.Tensor, action_values: torch.Tensor | None = None) -> torch.Tensor:
        """Q [K, B, N, bins] at every bin of the finest grid, active or not: `forward` masks it, and
        nothing else reads it."""
        K, N, B = self.ensemble, self.n_dims, obs.shape[0]
        if self.backbone == "shared":
            x = obs
            if len(self.context_columns):
                x = torch.cat([obs, action_values[:, self.context_columns]], dim=-1)
            return self.net(x).view(K, B, N, self.bins).float()  # fp32 out under bf16 autocast too
        if action_values is None:
            action_values = obs.new_zeros(B, N)
        context = None
        if self.context is not None:
            context = self.context(obs, action_values).expand(K, -1, -1, -1).reshape(K * N, B, -1)
        if self.backbone == "per_dimension":
            q = (self.net(shared=torch.cat([obs, action_values], dim=-1)) if context is None
                 else self.net(shared=obs, member=context))
            return q.view(K, N, B, self.bins).transpose(1, 2).float()
        # torso_heads: head i's pre-activations = its state part (the torso's output) + the part from c_i.
        if context is None:
            context_part = self.head_context(shared=action_values)  # [K, B, N*head_hidden]
        else:
            context_part = self.head_context(context).view(K, N, B, self.head_hidden).transpose(1, 2).reshape(K, B, -1)
        return self.heads(self.torso(obs) + context_part).view(K, B, N, self.bins).float()

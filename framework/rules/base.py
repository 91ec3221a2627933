"""What a rule and an extra loss term see of one update."""
from __future__ import annotations

from dataclasses import dataclass

import torch


@dataclass
class UpdateContext:
    """Tensors of one critic update, shared with the extra loss terms.

    Shapes: K members, B batch, N dimensions.
    """
    obs: torch.Tensor               # [B, obs_dim]
    action: torch.Tensor            # [B, N] bin indices taken
    action_values: torch.Tensor     # [B, N] their continuous values (the critics' context)
    q_taken: torch.Tensor           # [K, B, N] Q_i(s, a_{C_i})[a_i] of every member, with grad
    per_dimension_targets: torch.Tensor  # [B, N] y_i (the joint target broadcast in joint mode)

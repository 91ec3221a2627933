"""What every agent's update reports: scalar diagnostics, and a stop on a non-finite or exploding loss."""
from __future__ import annotations

import numpy as np
import torch


class NonFiniteLoss(RuntimeError):
    """A non-finite or exploding loss: the update that produced it has already moved the weights."""


# A critic or actor loss above this in magnitude is judged exploding, like a non-finite one. The losses
# are Huber TD errors and cross-entropies: 1e10 needs returns of 1e10, far beyond any task here
# (humanoid's best returns are ~1e3, their Q values at most ~1e5), while a diverging run passes it
# on its way to inf within a few updates.
EXPLODING_LOSS = 1e10


def scalar_diagnostics(values: dict[str, torch.Tensor], updates: int) -> dict[str, float]:
    """Tensors -> floats in one device sync; a non-finite or exploding (|loss| > EXPLODING_LOSS)
    critic or actor loss raises NonFiniteLoss."""
    out = dict(zip(values, torch.stack([v.detach().float() for v in values.values()]).tolist()))
    for key in ("critic_loss", "actor_loss"):
        value = out.get(key, 0.0)
        if not np.isfinite(value):
            raise NonFiniteLoss(f"non-finite {key} at update {updates}: {out}")
        if abs(value) > EXPLODING_LOSS:
            raise NonFiniteLoss(f"exploding {key} {value:.3g} at update {updates} (judged exploding above "
                                f"{EXPLODING_LOSS:.0e}): {out}")
    return out

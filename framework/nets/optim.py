"""The one optimiser every agent uses."""
from __future__ import annotations

import torch


def adam(params, lr: float) -> torch.optim.Adam:
    """Adam with the fused kernel (CPU and CUDA): one pass over each parameter, its gradient and
    moments instead of a dozen elementwise ops, which matters where the per-dimension critic's tens
    of millions of parameters make the step a large part of an update
    (framework/bench/README.md#choices-made-from-a-measurement)."""
    return torch.optim.Adam(params, lr=lr, fused=True)

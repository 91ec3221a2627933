"""C_i = {}: every dimension's critic sees the state only (DecQN, REValueD)."""
import torch

from framework.registry import STRATEGIES


@STRATEGIES.register("empty")
def empty(cfg, n_dims: int, structure) -> torch.Tensor:
    return torch.zeros(n_dims, n_dims, dtype=torch.bool)

"""C_i = every dimension, i included: each critic sees the whole joint action (DAC-DDPG)."""
import torch

from framework.registry import STRATEGIES


@STRATEGIES.register("full")
def full(cfg, n_dims: int, structure) -> torch.Tensor:
    return torch.ones(n_dims, n_dims, dtype=torch.bool)

"""C_i = every dimension but i: each critic sees the other dimensions' actions (DAC-AC)."""
import torch

from framework.registry import STRATEGIES


@STRATEGIES.register("others")
def others(cfg, n_dims: int, structure) -> torch.Tensor:
    return ~torch.eye(n_dims, dtype=torch.bool)

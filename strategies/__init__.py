"""Conditioning-set strategies: each module registers one builder of the mask M[N, N] (row i = C_i).

A builder is `(cfg, n_dims, structure) -> torch.BoolTensor [N, N]`; M[i, i] is true only where
the strategy includes i itself. Importing this package registers every strategy.
"""
from strategies import empty  # noqa: F401

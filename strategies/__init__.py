"""Conditioning-set strategies: each module registers one builder of the mask M[N, N] (row i = C_i).

A builder is `(cfg, n_dims, structure) -> torch.BoolTensor [N, N]`; M[i, i] is true only where
the strategy includes i itself. Importing this package registers every strategy. The k-sized
ones (knn, kinematic, random) read the root key `k` (|C_i| excluding i) through
`strategies._neighbours.nearest_mask`; `strategies.show.format_mask` renders a mask as text.
"""
# random_subset registers "random" (a module named random would shadow the standard library one).
from strategies import attention, empty, full, kinematic, knn, others, random_subset  # noqa: F401

"""Actor-update rules and extra loss terms; importing this package registers them all."""
from framework.rules import greedy, gumbel, imitation, revalued  # noqa: F401  (registration side effects)

"""Extra loss terms (registry EXTRA_LOSSES, key `extra_losses`); importing this package registers them all."""
from framework.losses import bc, cql, iql, revalued  # noqa: F401  (registration)

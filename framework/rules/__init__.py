"""Actor-update rules, loss terms and the actor-only agent; importing this package registers them all."""
from framework.rules import actor_only, bc, cql, greedy, gumbel, imitation, iql, revalued  # noqa: F401  (registration)

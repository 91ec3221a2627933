"""Actor-update rules (registry ACTOR_RULES, key `actor.rule`); importing this package registers them all."""
from framework.rules import greedy, gumbel, imitation, iql  # noqa: F401  (registration)

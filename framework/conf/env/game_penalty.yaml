# Matrix game, the penalty game (k = -100): optima (0, 0) and (2, 2) = 10, their mix-up -100.
# One-step episodes in a constant state; N = 2 * pairs dimensions as independent pairs laid over a
# permutation drawn from graph_seed (G as coord_pairs). Tables and numbers: framework/envs/COORDINATION.md.
suite: game
game: penalty
pairs: 1           # N = 2 * pairs action dimensions; the return is the mean of the pairs' payoffs
graph_seed: 0      # draws the permutation the pairs are laid over (the same for every run seed)
bins: 3            # the table's 3 actions a player (no other value)
action_repeat: 1
action_cost: 0.0   # reward minus action_cost * mean squared action per step

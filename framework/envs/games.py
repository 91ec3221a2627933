"""Matrix games of the coordination family (env.suite=game; env=game_climbing, game_penalty, game_xor):
one-step cooperative games of 3 actions a player (the 3 bins), played by N = 2 * env.pairs dimensions
as independent pairs. Tables, optima, equilibria and what a value decomposition learns: COORDINATION.md.

The pairs are consecutive two of a permutation of 0..N-1 drawn from `env.graph_seed` (the coupling graph
G as coord_pairs declares it); in each pair the lower-indexed dimension is the table's row player, the
other its column player (at N = 2: dimension 0 picks the row, 1 the column). The state is constant (the observation [1.0]), an episode is one step that ends the game
(a termination: nothing to bootstrap), and its reward is the mean over the pairs of the table at the
pair's joint action, so the optimal return is the game's optimum for every N.
"""
from __future__ import annotations

from typing import Any

import numpy as np

from framework.envs.base import FactorisedEnv, cfg_get, check_int
from framework.envs.coord import bilinear, coupling_graph
from framework.envs.structure import EnvStructure
from framework.errors import ConfigError
from framework.registry import ENV_SUITES

# Rows: the row player's bin (0, 1, 2 = -1, 0, +1), columns: the column player's.
GAMES = {
    # Claus & Boutilier (1998): the optimum (0, 0) sits beside the -30 penalties.
    "climbing": np.array([[11.0, -30.0, 0.0], [-30.0, 7.0, 6.0], [0.0, 0.0, 5.0]]),
    # Claus & Boutilier (1998) with k = -100: two optima whose mix-up costs k.
    "penalty": np.array([[10.0, 0.0, -100.0], [0.0, 2.0, 0.0], [-100.0, 0.0, 10.0]]),
    # Anti-coordination: the two optima (0, 1) and (1, 0) off a bad diagonal; bin 0 meets bin 2 for 2
    # where bin 1 meets it for 0, so every best response is unique and bin 0 has the better mean.
    "xor": np.array([[0.0, 10.0, 2.0], [10.0, 0.0, 0.0], [2.0, 0.0, -10.0]]),
}
OBSERVATION = np.ones(1, dtype=np.float32)  # the one state


class MatrixGame:
    """A game's rules, checked: the table, the pairs (row and column players) and G."""

    def __init__(self, cfg: Any, bins: int):
        name = cfg_get(cfg, "game")
        if name not in GAMES:
            raise ConfigError(f"env.game must be one of {', '.join(GAMES)}, got {name!r}")
        if bins != 3:
            raise ConfigError(f"env.bins must be 3 for the matrix games (3 actions a player), got {bins}")
        self.name = str(name)
        self.table = GAMES[self.name]
        self.pairs = check_int(cfg, "pairs", 1, 1)
        self.n_dims = 2 * self.pairs
        order = np.random.default_rng(check_int(cfg, "graph_seed", 0, 0)).permutation(self.n_dims)
        self.rows, self.cols = np.minimum(order[0::2], order[1::2]), np.maximum(order[0::2], order[1::2])
        self.graph = coupling_graph("pairs", order, self.n_dims, 2)

    def reward(self, action: np.ndarray) -> float:
        """The mean over pairs of the table at the pairs' actions (the actions as values in [-1, 1], on the grid)."""
        return float(bilinear(self.table, action[self.rows], action[self.cols]).mean())

    def summary(self) -> dict:
        """The optimal return, uniform random play's, the share of the payoff's variance under uniform
        play that a sum of per-dimension terms explains (as CoordTask.summary), and the table."""
        t = self.table
        main = t.mean(1).var() + t.mean(0).var()
        return {"optimum": float(t.max()), "random": float(t.mean()), "additive_share": float(main / t.var()),
                "table": t.tolist()}


class GameEnv(FactorisedEnv):
    def __init__(self, game: MatrixGame, seed: int | None):
        self.name = f"game:{game.name}"
        self.task = game  # the rules (api.coordination_summary reads its summary)
        n = game.n_dims
        structure = EnvStructure(actuator_names=tuple(f"a{i}" for i in range(n)),
                                 coupling=tuple(tuple(bool(c) for c in row) for row in game.graph))
        self._setup(low=-np.ones(n), high=np.ones(n), bins=3, action_repeat=1, obs_dim=len(OBSERVATION),
                    structure=structure, max_episode_steps=1, seed=seed)

    def _reset(self, seed: int | None) -> tuple[np.ndarray, dict]:
        return OBSERVATION.copy(), {}

    def _step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict]:
        return OBSERVATION.copy(), self.task.reward(np.asarray(action, float)), True, False, {"env_steps": 1}


@ENV_SUITES.register("game")
def make_game(env_cfg: Any, seed: int | None, bins: int, action_repeat: int) -> GameEnv:
    if action_repeat != 1:
        raise ConfigError(f"env.action_repeat must be 1 for the matrix games (one-step episodes), got {action_repeat}")
    return GameEnv(MatrixGame(env_cfg, bins), seed=seed)

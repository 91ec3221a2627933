"""Coordination tasks with a known coupling graph G (env.suite=coord; env=coord_pairs, coord_chain,
coord_hub, coord_blocks): the instrument on which conditioning is known to matter and the right C_i
is known. Rules, keys and each task's optimum, random play and additive share: COORDINATION.md.

Each step the state draws a sign sigma_i in {-1, +1} per coupled dimension and a target t_i (one of
the bin values) per distractor dimension; the observation is those N numbers plus Gaussian noise of
std `noise`. With x_i = sigma_i * a_i (the action read in the state's frame) the step's reward is

    r = (1/N) * [ sum_{i coupled} mean_{j in G_i} g(x_i, x_j)  +  sum_{i distractor} d(a_i, t_i) ]
    g(x, y) = strength * T(x, y) + (1 - strength) * (x + y) / 2        d(a, t) = 1 - (a - t)^2 / 2

T is the symmetric payoff on the grid {-1, 0, +1}^2 below, read between grid points by bilinear
interpolation (so any bins work). Its best response to a partner's y is +1 for y in {0, +1} and 0 for
y = -1, so (+1, +1) is the one equilibrium; but averaged over a uniformly random partner, 0 beats +1
(the miscoordination penalty T(+1, -1) = -2): a critic that marginalises over the partner's
exploration (C_i empty) learns to stay at 0, one that sees a_j learns the best response. Every step
the optimum is r = 1 (a_i = sigma_i coupled, a_i = t_i distractor), so the optimal return is the horizon.
"""
from __future__ import annotations

import itertools
import math
from typing import Any

import numpy as np

from framework.envs.base import FactorisedEnv, cfg_get, check_int
from framework.envs.structure import EnvStructure
from framework.errors import ConfigError
from framework.registry import ENV_SUITES

# T[x + 1, y + 1] for x, y in {-1, 0, +1}: rows x (this dimension), columns y (its partner). Symmetric:
# `reward` and `summary` count an edge's g(x_u, x_v) once for both its ends (asserted there).
PAYOFF = np.array([[-1.0, -0.5, -2.0],
                   [-0.5, 0.0, 0.1],
                   [-2.0, 0.1, 1.0]])
STRUCTURES = ("pairs", "chain", "hub", "blocks")
MIN_COUPLED = {"pairs": 2, "chain": 3, "hub": 3}  # blocks need one block: env.block
SYMMETRIC = "PAYOFF must be symmetric: each edge's g(x_u, x_v) is counted once for both its ends"
NOISE_MAX = 2.0


def bilinear(table: np.ndarray, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """A 3 x 3 table on the grid {-1, 0, +1}^2 (rows x, columns y) read elementwise at x, y in [-1, 1]:
    exact on the grid points, bilinear between them."""
    u, v = np.clip(np.asarray(x, float) + 1, 0, 2), np.clip(np.asarray(y, float) + 1, 0, 2)
    i, j = np.minimum(np.floor(u), 1).astype(int), np.minimum(np.floor(v), 1).astype(int)
    fu, fv = u - i, v - j
    return (table[i, j] * (1 - fu) * (1 - fv) + table[i + 1, j] * fu * (1 - fv)
            + table[i, j + 1] * (1 - fu) * fv + table[i + 1, j + 1] * fu * fv)


def payoff(x: np.ndarray, y: np.ndarray, strength: float) -> np.ndarray:
    """g(x, y) elementwise for x, y in [-1, 1]: strength * T (bilinear between grid points) plus
    (1 - strength) * (x + y) / 2."""
    return strength * bilinear(PAYOFF, x, y) + (1 - strength) * (np.asarray(x, float) + np.asarray(y, float)) / 2


def distractor_reward(a: np.ndarray, t: np.ndarray) -> np.ndarray:
    """d(a, t) = 1 - (a - t)^2 / 2: a distractor dimension's own term, 1 at a = t."""
    return 1 - (np.asarray(a, float) - t) ** 2 / 2


def _number(cfg: Any, key: str, default: float, low: float, high: float) -> float:
    value = cfg_get(cfg, key, default)
    ok = isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
    if not ok or not low <= value <= high:
        raise ConfigError(f"env.{key} must be a number in [{low:g}, {high:g}], got {value!r}")
    return float(value)


def coupling_graph(structure: str, coupled: np.ndarray, n_dims: int, block: int) -> np.ndarray:
    """Bool [N, N] G over the dimensions `coupled` (in the order the permutation drew them):
    pairs (consecutive two), a chain through them, a hub (the first) joined to the rest, or blocks of
    `block` fully joined. Symmetric, no diagonal; distractor rows and columns stay empty."""
    graph = np.zeros((n_dims, n_dims), dtype=bool)
    if structure == "pairs":
        edges = [(coupled[k], coupled[k + 1]) for k in range(0, len(coupled), 2)]
    elif structure == "chain":
        edges = list(zip(coupled[:-1], coupled[1:]))
    elif structure == "hub":
        edges = [(coupled[0], leaf) for leaf in coupled[1:]]
    else:
        edges = [pair for k in range(0, len(coupled), block)
                 for pair in itertools.combinations(coupled[k:k + block], 2)]
    for u, v in edges:
        graph[u, v] = graph[v, u] = True
    return graph


class CoordTask:
    """A coordination task's rules, checked: structure, graph, which dimensions are distractors."""

    def __init__(self, cfg: Any, bins: int):
        structure = cfg_get(cfg, "structure")
        if structure not in STRUCTURES:
            raise ConfigError(f"env.structure must be one of {', '.join(STRUCTURES)}, got {structure!r}")
        self.structure = str(structure)
        self.n_dims = check_int(cfg, "dims", 8, 2)
        self.distractors = check_int(cfg, "distractors", 0, 0)
        self.block = check_int(cfg, "block", 4, 2)
        self.horizon = check_int(cfg, "horizon", 50, 1)
        graph_seed = check_int(cfg, "graph_seed", 0, 0)
        self.strength = _number(cfg, "strength", 1.0, 0.0, 1.0)
        self.noise = _number(cfg, "noise", 0.0, 0.0, NOISE_MAX)
        coupled = self.n_dims - self.distractors
        least = self.block if self.structure == "blocks" else MIN_COUPLED[self.structure]
        if coupled < least:
            raise ConfigError(f"env.dims={self.n_dims} with env.distractors={self.distractors} leaves {coupled} "
                              f"coupled dimensions; structure={self.structure} needs at least {least}")
        if self.structure == "pairs" and coupled % 2:
            raise ConfigError(f"env.structure=pairs needs an even number of coupled dimensions (env.dims - "
                              f"env.distractors), got {coupled}")
        if self.structure == "blocks" and coupled % self.block:
            raise ConfigError(f"env.structure=blocks needs the coupled dimensions (env.dims - env.distractors = "
                              f"{coupled}) to be a multiple of env.block={self.block}; no remainder block is made")
        self.bin_values = np.linspace(-1.0, 1.0, bins)
        # The layout is the graph seed's, not the run's: every seed of a study plays the same task.
        order = np.random.default_rng(graph_seed).permutation(self.n_dims)
        self.coupled, self.distractor = np.sort(order[:coupled]), np.sort(order[coupled:])
        self.graph = coupling_graph(self.structure, order[:coupled], self.n_dims, self.block)
        degree = self.graph.sum(1)
        u, v = np.nonzero(np.triu(self.graph))
        self.edges = (u, v)
        self.edge_weight = (1 / degree[u] + 1 / degree[v]) / self.n_dims  # r_i = mean_j g: both ends' shares
        self.dim_weight = np.zeros(self.n_dims)  # sum of the edge weights at each dimension (its main effect's scale)
        np.add.at(self.dim_weight, u, self.edge_weight)
        np.add.at(self.dim_weight, v, self.edge_weight)

    def reward(self, action: np.ndarray, sign: np.ndarray, target: np.ndarray) -> float:
        """One step's reward for continuous actions [N] in the state (signs [N], targets [N])."""
        assert np.array_equal(PAYOFF, PAYOFF.T), SYMMETRIC  # r_u's g(x_u, x_v) stands for r_v's g(x_v, x_u)
        x = sign * action
        u, v = self.edges
        coupled = float(self.edge_weight @ payoff(x[u], x[v], self.strength))
        d = self.distractor
        return coupled + float(distractor_reward(action[d], target[d]).sum()) / self.n_dims

    def summary(self) -> dict[str, float]:
        """Exact, by enumeration over the bins of one pair and one distractor: the optimal return, the
        return of uniformly random bins, and the share of the step reward's variance under uniform
        random bins (mean over states) that a sum of per-dimension terms explains."""
        assert np.array_equal(PAYOFF, PAYOFF.T), SYMMETRIC  # one main effect (g's row means) for both ends
        b = self.bin_values
        g = payoff(b[:, None], b[None, :], self.strength)  # x = sigma * a is uniform over the bins too
        main = g.mean(1) - g.mean()
        inter = g - g.mean(1, keepdims=True) - g.mean(0, keepdims=True) + g.mean()
        d = distractor_reward(b[:, None], b[None, :])  # [a, t]
        d_var = d.var(0).mean()  # Var over a given t, mean over t
        additive = float((self.dim_weight ** 2).sum() * (main ** 2).mean() + len(self.distractor) * d_var / self.n_dims ** 2)
        interaction = float((self.edge_weight ** 2).sum() * (inter ** 2).mean())
        step_mean = float(self.edge_weight.sum() * g.mean() + len(self.distractor) * d.mean() / self.n_dims)
        total = additive + interaction
        return {"optimum": float(self.horizon), "random": self.horizon * step_mean,
                "additive_share": additive / total if total > 0 else 1.0}


class CoordEnv(FactorisedEnv):
    """A CoordTask as an environment: states drawn afresh each step, episodes of `horizon` steps
    (time-limit ends: truncations)."""

    def __init__(self, task: CoordTask, bins: int, seed: int | None):
        self.name = f"coord:{task.structure}"
        self.task = task
        n = task.n_dims
        structure = EnvStructure(actuator_names=tuple(f"a{i}" for i in range(n)),
                                 coupling=tuple(tuple(bool(c) for c in row) for row in task.graph))
        self._setup(low=-np.ones(n), high=np.ones(n), bins=bins, action_repeat=1, obs_dim=n,
                    structure=structure, max_episode_steps=task.horizon, seed=seed)

    def _draw_state(self) -> np.ndarray:
        task, rng = self.task, self.np_random
        self._sign = np.ones(task.n_dims)
        self._sign[task.coupled] = rng.integers(0, 2, len(task.coupled)) * 2 - 1
        self._target = np.zeros(task.n_dims)
        self._target[task.distractor] = task.bin_values[rng.integers(0, len(task.bin_values), len(task.distractor))]
        signal = np.where(np.isin(np.arange(task.n_dims), task.distractor), self._target, self._sign)
        noise = rng.normal(0.0, task.noise, task.n_dims) if task.noise > 0 else 0.0
        return (signal + noise).astype(np.float32)

    def _reset(self, seed: int | None) -> tuple[np.ndarray, dict]:
        self._t = 0
        return self._draw_state(), {}

    def _step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict]:
        reward = self.task.reward(np.asarray(action, float), self._sign, self._target)
        self._t += 1
        return self._draw_state(), reward, False, self._t >= self.task.horizon, {"env_steps": 1}


@ENV_SUITES.register("coord")
def make_coord(env_cfg: Any, seed: int | None, bins: int, action_repeat: int) -> CoordEnv:
    if action_repeat != 1:
        raise ConfigError(f"env.action_repeat must be 1 for the coordination tasks (a state lasts one step), "
                          f"got {action_repeat}")
    return CoordEnv(CoordTask(env_cfg, bins), bins=bins, seed=seed)

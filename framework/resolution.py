"""Growing action resolution: nested bin grids, the active-bin mask and the schedules that grow it.

After Seyde et al. 2024 (Growing Q-Networks): the networks output the finest grid from the start
(`env.bins` bins per dimension) and a coarse subset of it is active; the grid grows during training,
level by level, so exploration starts bang-bang and control ends fine. `resolution.levels` lists
the bins of each level, e.g. [2, 3, 5, 9]; each level's values are a subset of the next one's
(linspace(-1, 1, L) inside linspace(-1, 1, F) exactly when F - 1 is a multiple of L - 1: 2 = {-1, +1},
3 adds 0, 5 the midpoints, ...), so an action recorded at a coarse level is a valid finest-grid
index and the replay stores finest-grid indices throughout. Unset (null): the env's bins alone,
nothing masked, the arithmetic of a fixed grid.

The mask is applied where the outputs are formed, in one function (`mask_inactive`) that the
critic's and the actor's `forward` call: inactive bins' Q values and logits are set to MASKED, a
finite value so far below any return that it never wins a max or argmax, and whose softmax weight,
exp(MASKED - max), is exactly 0 in float32. Finite, not -inf, so that a weight of 0 times a masked
value stays 0 (Gumbel-softmax expectations, soft cross-entropy labels) instead of NaN; the gradient
of torch.where is 0 at masked entries. So every max, argmax, softmax, sample, logsumexp and
softmax-weighted sum over bins of a critic or actor output sees only the active bins, and a loss
term built from those cannot forget the mask. What reads a masked output at a bin index instead (Q
at the batch's action: the TD loss, REValueD's regulariser) reads an active bin, as every stored
action is active: levels only grow and a resume cannot change them. A plain mean, sum, square or
norm over bins of a masked output is NOT safe: it adds the masked constant once per inactive bin (a
mean of Q^2 adds (1e9)^2 for each). A loss term takes those over `UpdateContext.active(values)`, the
active bins alone (framework/interfaces.py; framework/EXTENDING.md), and nothing in the framework
takes them over raw outputs. Inputs are another matter: the critics' context reads action values,
correct at every level (a coarse bin's value is its finest-grid value), and two consumers feed the
critics every finest-grid value of a dimension, active or not: own-consistent best responses (C_i
holding i) score bin b with a_i = b, and read only output b, masked where b is inactive; the
adaptive strategy's influence measures vary a_j over the active bins only (`active_bins(agent)`)
and read Q_i's active outputs only (strategies.adaptive._variant_q: the interaction measure's mean
over a_i would otherwise be swamped by the masked constant).

Draws over bins that do not come from a network come from one function, `uniform_bins`: epsilon-greedy
exploration (framework.actor.with_epsilon_noise), warm-up's uniform actions (framework.sources) and
an env's own random action (FactorisedEnv.random_action, its full grid). On a growing grid it draws
`active[rng.integers(0, len(active))]`, which draws what `rng.integers(0, bins)` draws when every
bin is active.

Names: `active_bins` is a bool tensor [bins] wherever it appears (the networks', the agent's, the
update context's); `active_indices` the same bins as finest-grid indices; the metrics column
`bins_active` their count (`active_bin_count`).

A newly activated bin starts from what the network outputs there (it was computed all along and
shares the torso with the active bins; it received no gradient while masked): no initialisation.

Schedules (`resolution.schedule`):
- `linear`: level j + 1 from step `grow_at[j]` (after that step's updates); `grow_at` null spreads
  the levels evenly over the run, level j from total_steps * j / len(levels), fixed when the run
  starts (a run extended by resume keeps the steps it started with).
- `adaptive`: grow when the evaluation return stops improving, a rule defined here after GQN's idea
  (grow once returns plateau): after an evaluation at the current level (evaluations during warm-up
  not counted), with R_1..R_m the returns evaluated at this level, grow if m > patience and
  max(R_{m-patience+1..m}) < max(R_1..R_{m-patience}) + min_improvement * max(1, |max(R_1..R_{m-patience})|),
  that is, the last `patience` evaluations did not beat the level's earlier best by a relative
  `min_improvement`. Each level thus runs at least patience + 1 evaluations.
The level is agent state (checkpointed with the agent), logged as `bins_active` in train.jsonl and
metrics.csv. The finest level is the networks' grid, `env.bins` (its default too, where env.bins is null):
checked when a config is composed (`check_run`) and by `Resolution` itself.
"""
from __future__ import annotations

import sys
from dataclasses import dataclass

import numpy as np
import torch
from omegaconf import ListConfig

from framework.errors import ConfigError
from framework.keys import INF, key, number_in, one_of, piece_keys, positive_int

SCHEDULES = ("linear", "adaptive")
# Inactive bins' value: below any Q or logit a run meets, exp(MASKED - anything finite) == 0 in float32,
# and still finite after division by a temperature down to 1e-20.
MASKED = -1.0e9


def _int_list(key_path: str, value, what: str) -> list[int]:
    if not isinstance(value, (list, tuple, ListConfig)):
        raise ConfigError(f"{key_path} must be a list of {what} or null, got {value!r}")
    items = list(value)
    if not items or not all(isinstance(v, int) and not isinstance(v, bool) for v in items):
        raise ConfigError(f"{key_path} must be a non-empty list of {what} or null, got {items!r}")
    return items


def check_levels(key_path: str, value) -> None:
    """Increasing bins, the first >= 2, each level's grid inside the next one's."""
    if value is None:
        return
    levels = _int_list(key_path, value, "bins per level")
    if levels[0] < 2:
        raise ConfigError(f"{key_path} must start at 2 bins or more, got {levels}")
    for coarse, fine in zip(levels, levels[1:]):
        if fine <= coarse:
            raise ConfigError(f"{key_path} must be increasing, got {levels}")
        if (fine - 1) % (coarse - 1):
            raise ConfigError(f"{key_path} must be nested (each level's bins - 1 a multiple of the previous "
                              f"level's, e.g. [2, 3, 5, 9]): {coarse} bins are not a subset of {fine}, got {levels}")


def check_grow_at(key_path: str, value) -> None:
    if value is None:
        return
    steps = _int_list(key_path, value, "steps")
    if any(s <= 0 for s in steps) or any(b <= a for a, b in zip(steps, steps[1:])):
        raise ConfigError(f"{key_path} must be positive steps in increasing order, got {steps}")


@piece_keys("resolution")
@dataclass
class ResolutionKeys:
    levels: list | None = key(None, check_levels)  # bins per level, e.g. [2, 3, 5, 9]; null: env.bins alone
    schedule: str = key("linear", one_of(*SCHEDULES))  # linear (grow_at) | adaptive (when returns plateau)
    grow_at: list | None = key(None, check_grow_at)  # linear: the step each next level starts; null: evenly
    patience: int = key(2, positive_int)  # adaptive: evaluations without improvement before growing
    min_improvement: float = key(0.05, number_in(0.0, INF, low_open=False))  # adaptive: relative improvement

    @staticmethod
    def check_together(node) -> None:
        if node.levels is None:
            return
        if node.grow_at is not None:
            if node.schedule != "linear":
                raise ConfigError(f"resolution.grow_at is the linear schedule's; resolution.schedule="
                                  f"{node.schedule} takes grow_at=null")
            if len(node.grow_at) != len(node.levels) - 1:
                raise ConfigError(f"resolution.grow_at must give one step per growth: {len(node.levels) - 1} for "
                                  f"levels={list(node.levels)}, got {list(node.grow_at)}")


def check_finest(levels: list[int], finest: int) -> None:
    """The last level is the grid the networks output (`env.bins`)."""
    if levels[-1] != finest:
        raise ConfigError(f"resolution.levels must end at env.bins={finest} (the finest grid the networks "
                          f"output), got {list(levels)}; pass env.bins={levels[-1]}")


def check_run(cfg, env_bins: int) -> None:
    """The checks across pieces: levels end at the env's bins (`env_bins`, env.bins or its default);
    growth needs a discrete agent and online data."""
    levels = cfg.resolution.levels
    if levels is None:
        return
    if cfg.action_space == "continuous":
        raise ConfigError(f"resolution.levels grows a bin grid; algo={cfg.algo} acts in continuous actions "
                          "(take resolution.levels=null)")
    if cfg.get("dataset") is not None:
        raise ConfigError("resolution.levels grows the grid of the actions an online run explores; a dataset's "
                          "actions lie on the finest grid, where a coarse level masks bins it took (take "
                          "resolution.levels=null offline)")
    check_finest(list(levels), env_bins)


def level_indices(levels: list[int], finest: int, level: int) -> np.ndarray:
    """Indices into the finest grid of level `level`'s bins: every (finest - 1) / (L - 1)-th."""
    stride = (finest - 1) // (levels[level] - 1)
    return np.arange(0, finest, stride)


def mask_inactive(values: torch.Tensor, active: torch.Tensor | None) -> torch.Tensor:
    """values [..., bins] with the inactive bins (active[b] false) set to MASKED; as they are if
    `active` is None (a fixed grid: not a single operation added)."""
    if active is None:
        return values
    return torch.where(active, values, values.new_tensor(MASKED))


class Resolution:
    """The current level of a growing grid and its schedule."""

    def __init__(self, res_cfg, finest: int, total_steps: int, warmup_steps: int):
        self.levels = [int(v) for v in res_cfg.levels]
        check_finest(self.levels, finest)
        self.finest, self.schedule = finest, res_cfg.schedule
        self.warmup_steps = int(warmup_steps)
        self.patience, self.min_improvement = int(res_cfg.patience), float(res_cfg.min_improvement)
        if res_cfg.grow_at is not None:
            self.grow_at = [int(s) for s in res_cfg.grow_at]
        elif self.schedule == "linear":
            n = len(self.levels)
            self.grow_at = [max(1, total_steps * j // n) for j in range(1, n)]
        else:
            self.grow_at = None
        self.level = 0
        self.level_returns: list[float] = []  # adaptive: the returns evaluated at the current level
        self.changes: list[dict] = [{"step": 0, "bins": self.levels[0]}]

    @property
    def bins(self) -> int:
        return self.levels[self.level]

    @property
    def final(self) -> bool:
        return self.level == len(self.levels) - 1

    def active_indices(self) -> np.ndarray:
        """The current level's bins as finest-grid indices."""
        return level_indices(self.levels, self.finest, self.level)

    def active_bins(self) -> torch.Tensor:
        """The current level's bins as a bool tensor [finest] (what the networks mask with)."""
        mask = torch.zeros(self.finest, dtype=torch.bool)
        mask[torch.from_numpy(self.active_indices())] = True
        return mask

    def due_at_step(self, step: int) -> bool:
        """Linear: the step the next level starts has come."""
        return self.schedule == "linear" and not self.final and step >= self.grow_at[self.level]

    def record_evaluation(self, step: int, eval_return: float) -> None:
        """Adaptive: note an evaluation's return at this level (none during warm-up, none at the last level)."""
        if self.schedule == "adaptive" and not self.final and step > self.warmup_steps:
            self.level_returns.append(float(eval_return))

    def plateaued(self) -> bool:
        """Adaptive: the returns recorded at this level have stopped improving (the rule above)."""
        if self.schedule != "adaptive" or self.final:
            return False
        earlier, recent = self.level_returns[:-self.patience], self.level_returns[-self.patience:]
        if not earlier:
            return False
        best = max(earlier)
        return max(recent) < best + self.min_improvement * max(1.0, abs(best))

    def grow(self, step: int) -> None:
        self.level += 1
        self.level_returns = []
        self.changes.append({"step": int(step), "bins": self.bins})

    def state_dict(self) -> dict:
        return {"levels": list(self.levels), "level": self.level, "grow_at": self.grow_at,
                "level_returns": list(self.level_returns), "changes": [dict(c) for c in self.changes]}

    def load_state_dict(self, state: dict) -> None:
        if list(state["levels"]) != self.levels:
            raise ValueError(f"resolution.levels is {list(state['levels'])} in the checkpoint, {self.levels} now")
        self.level, self.grow_at = int(state["level"]), state["grow_at"]
        self.level_returns = list(state["level_returns"])
        self.changes = [dict(c) for c in state["changes"]]


def growing_resolution(cfg, finest: int) -> Resolution | None:
    """The run's Resolution, or None where `resolution.levels` is unset (a fixed grid)."""
    res = cfg.get("resolution")
    if res is None or res.levels is None:
        return None
    return Resolution(res, finest, int(cfg.total_steps), int(cfg.warmup_steps))


def resolution_of(agent) -> Resolution | None:
    """The agent's growing grid; None for a fixed grid or a continuous agent."""
    return getattr(agent, "resolution", None)


def active_bin_count(agent) -> float:
    """Active bins per dimension of `agent`, the `bins_active` column (NaN for a continuous agent)."""
    resolution = resolution_of(agent)
    if resolution is not None:
        return float(resolution.bins)
    bins = getattr(agent, "bins", None)
    return float(bins) if bins is not None else float("nan")


def active_bins(agent) -> torch.Tensor | None:
    """The agent's active bins, bool [bins] on the CPU (None: every bin)."""
    resolution = resolution_of(agent)
    return None if resolution is None else resolution.active_bins()


def uniform_bins(rng: np.random.Generator, size: int, bins: int, resolution: Resolution | None = None) -> np.ndarray:
    """`size` bin indices drawn uniformly from `rng`: any of `bins` on a fixed grid (`resolution` None),
    else one of the growing grid's active bins. Draws what rng.integers(0, bins, size) draws where every
    bin is active, so a fixed grid's random numbers are those of a grid that never grows."""
    if resolution is None:
        return rng.integers(0, bins, size)
    active = resolution.active_indices()
    return active[rng.integers(0, len(active), size)]


def grow_if_due(agent, step: int, eval_return: float | None = None) -> bool:
    """The learner loop's hook, after a step's updates (linear: `eval_return` None) and after each
    evaluation (adaptive: recorded, then judged): grow the agent's grid where its schedule says so.
    False for a fixed grid."""
    resolution = resolution_of(agent)
    if resolution is None:
        return False
    if eval_return is None:
        due = resolution.due_at_step(step)
    else:
        resolution.record_evaluation(step, eval_return)
        due = resolution.plateaued()
    if due:
        agent.grow_resolution(step)
        print(f"step {step}: resolution {resolution.bins} bins per dimension", file=sys.stderr)
    return due

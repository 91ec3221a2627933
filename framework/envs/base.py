"""FactorisedEnv: a continuous-control env seen through per-dimension discrete bins."""
from __future__ import annotations

from typing import Any

import gymnasium
import numpy as np
from gymnasium import spaces

from framework.envs.structure import EnvStructure
from framework.errors import ConfigError
from framework.resolution import uniform_bins

_MISSING = object()


def cfg_get(cfg: Any, key: str, default: Any = None) -> Any:
    """Read `key` from a DictConfig, a dict, or any object with attributes; `default` if absent."""
    getter = getattr(cfg, "get", None)
    if callable(getter):
        value = getter(key, _MISSING)
    else:
        value = getattr(cfg, key, _MISSING)
    return default if value is _MISSING else value


def check_action_cost(cfg: Any) -> float:
    """env.action_cost as a number >= 0 (default 0: the task's own reward), or a one-line ConfigError."""
    value = cfg_get(cfg, "action_cost", 0.0)
    value = 0.0 if value is None else value
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not value >= 0 or value == float("inf"):
        raise ConfigError(f"env.action_cost must be a number >= 0 (0: the task's own reward), got {value!r}")
    return float(value)


def check_int(cfg: Any, key: str, default: int, minimum: int) -> int:
    """env.<key> as an int >= minimum, or a one-line ConfigError."""
    value = cfg_get(cfg, key, default)
    if value is None:
        value = default
    ok = isinstance(value, (int, np.integer)) and not isinstance(value, bool) and value >= minimum
    if not ok:
        raise ConfigError(f"env.{key} must be an integer >= {minimum}, got {value!r}")
    return int(value)


class FactorisedEnv(gymnasium.Env):
    """Base class: integer bin indices [N] in, flat float32 observations out.

    Subclasses call `_setup(...)` from their constructor and implement `_reset(seed)` and
    `_step(continuous_action)` (which repeats the action `action_repeat` times).

    Action cost (`set_action_cost(c)`, env.action_cost): each inner step's reward minus c times the
    mean over dimensions of the squared action, the action in [-1, 1] units (bin value or continuous
    action rescaled by the env's bounds), so an agent step of `action_repeat` inner steps pays it that
    many times. c = 0 (the default) leaves the reward untouched.

    Action statistics (`record_actions()`, the evaluation env's): per episode the sums behind the
    mean |a| and the mean |a_t - a_(t-1)| (over dimensions and steps, [-1, 1] units), read with
    `action_stats()`; the smoothness that growing action resolution is about.

    Continuous variant (`use_continuous_actions()`, what `make_env(..., action_space="continuous")`
    returns): actions are floats in [-1, 1]^N (a Box action space), rescaled affinely per dimension
    to the env's [low, high]; observations, seeding, episode ends and structure are unchanged.
    """

    metadata = {"render_modes": []}
    name: str = "env"  # e.g. "dmc:cheetah_run", "gym:Hopper-v5"

    # filled by _setup
    obs_dim: int
    n_dims: int
    bins: int
    action_repeat: int
    bin_values: np.ndarray
    structure: EnvStructure
    max_episode_steps: int | None
    action_low: np.ndarray   # [N] float64, the env's own bounds
    action_high: np.ndarray
    continuous: bool = False  # True after use_continuous_actions()

    def _setup(
        self,
        low: np.ndarray,
        high: np.ndarray,
        bins: int,
        action_repeat: int,
        obs_dim: int,
        structure: EnvStructure,
        max_episode_steps: int | None,
        seed: int | None,
        action_dtype: Any = np.float64,
    ) -> None:
        low = np.asarray(low, dtype=np.float64).reshape(-1)
        high = np.asarray(high, dtype=np.float64).reshape(-1)
        self.n_dims = int(low.shape[0])
        self.bins = int(bins)
        self.action_repeat = int(action_repeat)
        self.obs_dim = int(obs_dim)
        self.structure = structure
        self.max_episode_steps = max_episode_steps
        table = np.linspace(low, high, self.bins, axis=-1)  # [N, bins], endpoints exact
        self.bin_values = table.astype(np.float32)
        self.bin_values.setflags(write=False)
        # lookup in the inner env's action dtype, flattened: index = dim * bins + bin
        self._flat_table = table.astype(action_dtype).reshape(-1)
        self._offsets = np.arange(self.n_dims, dtype=np.int64) * self.bins
        self._action_shape = (self.n_dims,)
        self.action_space = spaces.MultiDiscrete(np.full(self.n_dims, self.bins, dtype=np.int64), seed=seed)
        self.action_low, self.action_high = low, high
        self._action_dtype, self._space_seed = action_dtype, seed
        self.observation_space = spaces.Box(-np.inf, np.inf, shape=(self.obs_dim,), dtype=np.float32)
        self._pending_seed = seed
        self._needs_reset = True
        # The bins in [-1, 1] units (the action cost's and the statistics' scale), flattened as _flat_table.
        self._unit_table = np.linspace(-1.0, 1.0, self.bins)[None].repeat(self.n_dims, 0).reshape(-1)
        self.action_cost = 0.0
        self._stats: dict | None = None  # record_actions(): sums of |a|, |a_t - a_(t-1)| and their counts
        self._previous: np.ndarray | None = None

    # -- subclass hooks ------------------------------------------------------------------------
    def _reset(self, seed: int | None) -> tuple[np.ndarray, dict]:
        raise NotImplementedError

    def _step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict]:
        raise NotImplementedError

    # -- gymnasium API -------------------------------------------------------------------------
    def reset(self, seed: int | None = None, options: dict | None = None) -> tuple[np.ndarray, dict]:
        """Start an episode. With a seed the episode is fully repeatable; without one the env's
        own RNG continues (the first episode uses the seed given to make_env)."""
        if seed is None:
            seed = self._pending_seed
        self._pending_seed = None
        if seed is not None:
            super().reset(seed=seed)
        obs, info = self._reset(seed)
        self._needs_reset = False
        self._previous = None
        return obs, info

    def set_action_cost(self, cost: float) -> "FactorisedEnv":
        self.action_cost = float(cost)
        return self

    def record_actions(self) -> "FactorisedEnv":
        """Keep the sums behind `action_stats()` from now on (cleared by `reset_action_stats()`)."""
        self.reset_action_stats()
        return self

    def reset_action_stats(self) -> None:
        self._stats = {"abs": 0.0, "steps": 0, "change": 0.0, "changes": 0}

    def action_stats(self) -> dict[str, float]:
        """mean |a| and mean |a_t - a_(t-1)| (within episodes) since the last reset, [-1, 1] units."""
        s = self._stats
        return {"action_abs": s["abs"] / s["steps"] if s["steps"] else float("nan"),
                "action_change": s["change"] / s["changes"] if s["changes"] else float("nan")}

    def unit_action(self, action) -> np.ndarray:
        """The agent's action in [-1, 1] units: bin values of linspace(-1, 1, bins), or the continuous action."""
        a = self._flat(action)
        if self.continuous:
            return np.asarray(a, dtype=np.float64)
        return self._unit_table[self._offsets + a]

    def use_continuous_actions(self) -> "FactorisedEnv":
        """Switch to the continuous variant: actions in [-1, 1]^N, a -> centre + half_width * a
        per dimension (so -1 -> low and +1 -> high), in the inner env's action dtype. Returns self."""
        self.continuous = True
        self._centre = (self.action_low + self.action_high) / 2
        self._half_width = (self.action_high - self.action_low) / 2
        self.action_space = spaces.Box(-1.0, 1.0, shape=self._action_shape, dtype=np.float32, seed=self._space_seed)
        return self

    def random_action(self, rng: np.random.Generator) -> np.ndarray:
        """A uniformly random action of this env's action space drawn from `rng` (not the env's own RNG,
        so a caller that checkpoints `rng` can resume exactly): bin indices [N] of its whole grid, or
        floats in [-1, 1]^N. A learner's growing grid draws over its active bins instead
        (framework.resolution.uniform_bins, which this draw is too)."""
        if self.continuous:
            return rng.uniform(-1.0, 1.0, self.n_dims).astype(np.float32)
        return uniform_bins(rng, self.n_dims, self.bins)

    def _flat(self, action) -> np.ndarray:
        """The action as an array of shape [N] (a [1, N] or [N, 1] one is flattened)."""
        a = np.asarray(action)
        if a.shape != self._action_shape:
            a = a.reshape(-1) if a.size == self.n_dims else a
            if a.shape != self._action_shape:
                raise ValueError(f"action must have shape ({self.n_dims},), got {np.shape(action)}")
        return a

    def _rescale(self, action) -> np.ndarray:
        a = self._flat(action)
        if a.dtype.kind not in "fiu":
            raise TypeError(f"action must hold real numbers in [-1, 1], got dtype {a.dtype}")
        a = a.astype(np.float64)
        if not (np.all(a >= -1.0) and np.all(a <= 1.0)):  # also rejects NaN
            raise ValueError(f"continuous actions must lie in [-1, 1], got {a.tolist()}")
        # the clip only guards against rounding past the bounds
        return np.clip(self._centre + self._half_width * a, self.action_low, self.action_high).astype(
            self._action_dtype)

    def continuous_action(self, action) -> np.ndarray:
        """Map the agent's action to the inner env's continuous action: integer bin indices [N]
        to bin_values[i, action[i]], or (continuous variant) [-1, 1]^N rescaled to [low, high]."""
        if self.continuous:
            return self._rescale(action)
        a = self._flat(action)
        if a.dtype.kind not in "iu":
            raise TypeError(f"action must hold integer bin indices, got dtype {a.dtype}")
        values = a.tolist()  # min/max over a short Python list beat two numpy reductions
        if min(values) < 0 or max(values) >= self.bins:
            raise ValueError(f"action bin indices must lie in [0, {self.bins}), got {values}")
        return self._flat_table[self._offsets + a]

    def step(self, action) -> tuple[np.ndarray, float, bool, bool, dict]:
        """One agent step (action_repeat inner steps). `terminated` and `truncated` are never both
        true: a physics termination wins over a time limit reached on the same step."""
        if self._needs_reset:
            raise RuntimeError("step() called before reset() or after the episode ended; call reset()")
        obs, reward, terminated, truncated, info = self._step(self.continuous_action(action))
        if self.action_cost or self._stats is not None:
            unit = self.unit_action(action)
            if self.action_cost:  # per inner step taken (the last agent step of an episode may take fewer)
                reward = reward - self.action_cost * info.get("env_steps", self.action_repeat) * float(
                    np.mean(unit * unit))
            if self._stats is not None:
                self._record(unit)
        if terminated or truncated:
            self._needs_reset = True
        return obs, reward, terminated, truncated, info

    def _record(self, unit: np.ndarray) -> None:
        s = self._stats
        s["abs"] += float(np.abs(unit).sum())
        s["steps"] += unit.size
        if self._previous is not None:
            s["change"] += float(np.abs(unit - self._previous).sum())
            s["changes"] += unit.size
        self._previous = unit

    # -- frames (framework/envs/offscreen.py) -----------------------------------------------------
    def frames(self, width: int, height: int, camera: str | int | None = None):
        """An object whose `frame()` is the current state as RGB [height, width, 3] uint8 (and `close()`);
        a ConfigError where this env cannot draw itself."""
        raise ConfigError(f"{self.name} cannot render frames")

    @property
    def steps_per_second(self) -> float | None:
        """Agent steps per second of simulated time (action_repeat included), where the env knows it."""
        return None

    def __str__(self) -> str:
        return self.__repr__()

    def __repr__(self) -> str:
        return (
            f"{type(self).__name__}({self.name}, obs_dim={self.obs_dim}, n_dims={self.n_dims}, "
            f"{'continuous' if self.continuous else f'bins={self.bins}'}, action_repeat={self.action_repeat})"
        )

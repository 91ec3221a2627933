"""Any registered gymnasium env with a bounded Box action space (env.suite=gym, env.id)."""
from __future__ import annotations

import difflib
import importlib
import math
from typing import Any

import gymnasium
import numpy as np
from gymnasium import spaces

from framework.envs.base import FactorisedEnv, cfg_get
from framework.envs.offscreen import backend_for_gymnasium
from framework.envs.structure import EnvStructure, generic_structure, structure_from_mujoco
from framework.errors import ConfigError
from framework.registry import ENV_SUITES


def _check_id(cfg: Any) -> str:
    for key in ("domain", "task"):
        if cfg_get(cfg, key) is not None:
            raise ConfigError(f"env.{key} is only used with env.suite=dmc; gymnasium envs take env.id")
    env_id = cfg_get(cfg, "id")
    if env_id is None or env_id == "":
        raise ConfigError("env.id is required with env=gym, e.g. env=gym env.id=Pendulum-v1")
    if not isinstance(env_id, str):
        raise ConfigError(f"env.id must be a gymnasium id string, got {env_id!r}")
    name = env_id
    if ":" in env_id:  # "package.module:Env-v0": the module registers the env on import
        module, _, name = env_id.partition(":")
        try:
            importlib.import_module(module)
        except ImportError as e:
            raise ConfigError(f"env.id {env_id!r}: cannot import module {module!r} ({e})") from None
    registry = gymnasium.envs.registration.registry
    if name not in registry:
        close = difflib.get_close_matches(name, list(registry), n=3)
        hint = f"; close matches: {', '.join(close)}" if close else ""
        raise ConfigError(f"env.id {env_id!r} is not a registered gymnasium id{hint}")
    return env_id


def _one_line(space: Any) -> str:
    return " ".join(str(space).split())


def _mujoco_structure(env: gymnasium.Env, n_dims: int) -> EnvStructure:
    model = getattr(env.unwrapped, "model", None)
    if model is None:
        return generic_structure(n_dims)
    try:
        import mujoco
    except ImportError:
        return generic_structure(n_dims)
    if not isinstance(model, mujoco.MjModel) or model.nu != n_dims:
        return generic_structure(n_dims)
    return structure_from_mujoco(model)


class GymEnv(FactorisedEnv):
    """Wraps a gymnasium env (made with gymnasium.make, so its TimeLimit gives truncations)."""

    def __init__(self, env: gymnasium.Env, env_id: str, bins: int, action_repeat: int, seed: int | None):
        self.name = f"gym:{env_id}"
        self.env = env
        box = env.action_space
        self._inner_action_shape = box.shape
        obs_space = env.observation_space
        if isinstance(obs_space, spaces.Box):
            self._flat_obs_space = None
            obs_dim = int(np.prod(obs_space.shape, dtype=np.int64))
        else:
            self._flat_obs_space = obs_space
            obs_dim = int(spaces.flatdim(obs_space))
        spec_steps = env.spec.max_episode_steps if env.spec is not None else None
        self._setup(
            low=box.low,
            high=box.high,
            bins=bins,
            action_repeat=action_repeat,
            obs_dim=obs_dim,
            structure=_mujoco_structure(env, int(np.prod(box.shape, dtype=np.int64))),
            max_episode_steps=None if spec_steps is None else math.ceil(spec_steps / action_repeat),
            seed=seed,
            action_dtype=box.dtype,
        )
        self._reshape = box.shape != (self.n_dims,)

    def _flatten(self, obs) -> np.ndarray:
        if self._flat_obs_space is None:
            return np.array(obs, dtype=np.float32).reshape(-1)  # np.array copies: no aliasing
        return np.asarray(spaces.flatten(self._flat_obs_space, obs), dtype=np.float32)

    def _reset(self, seed: int | None) -> tuple[np.ndarray, dict]:
        obs, info = self.env.reset(seed=seed)
        return self._flatten(obs), info

    def _step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict]:
        if self._reshape:
            action = action.reshape(self._inner_action_shape)
        env_step = self.env.step
        reward = 0.0
        k = 0
        for k in range(1, self.action_repeat + 1):
            obs, r, terminated, truncated, info = env_step(action)
            reward += r
            if terminated or truncated:
                break
        info["env_steps"] = k
        terminated = bool(terminated)
        return self._flatten(obs), float(reward), terminated, bool(truncated) and not terminated, info

    def frames(self, width: int, height: int, camera: str | int | None = None) -> "GymFrames":
        return GymFrames(self)

    @property
    def steps_per_second(self) -> float | None:
        fps = self.env.metadata.get("render_fps")
        return fps / self.action_repeat if fps else None

    def close(self) -> None:
        self.env.close()


# What a renderer that cannot start raises: a missing package (pygame), an OpenGL library or device missing.
CANNOT_START = (ImportError, gymnasium.error.DependencyNotInstalled, RuntimeError, OSError, AttributeError)


class GymFrames:
    """Frames of a gymnasium env made with render_mode="rgb_array" (make_env's `render`), at the
    env's own size where it takes no width and height, and from its own camera."""

    def __init__(self, env: GymEnv):
        if env.env.render_mode != "rgb_array":
            raise ConfigError(f"{env.name} was made without render_mode='rgb_array'; make it with make_env(render=True)")
        self._env = env.env
        self._id = env.name.removeprefix("gym:")
        # Start the renderer now, so that one that cannot start says so before any work: drawn on the
        # unwrapped env (the wrappers refuse a render before the first reset) and moving nothing.
        with backend_for_gymnasium():
            try:
                self._env.unwrapped.render()
            except CANNOT_START as e:
                raise self._cannot(e) from None
            except Exception:  # noqa: BLE001  (an env that draws only once reset, e.g. Pendulum: its first frame tells)
                pass

    def _cannot(self, e: BaseException) -> ConfigError:
        first = (str(e).strip().splitlines() or [type(e).__name__])[0]
        return ConfigError(f"video: {self._id} cannot render: {first}")

    def frame(self) -> np.ndarray:
        try:
            frame = self._env.render()
        except Exception as e:  # noqa: BLE001  (a missing pygame, no OpenGL: one line)
            raise self._cannot(e) from None
        return np.asarray(frame, dtype=np.uint8)

    def close(self) -> None:
        """Release the GL context of a MuJoCo env's renderer (gymnasium's MujocoRenderer, which opens
        another on the next render); other envs' rgb_array frames hold none."""
        renderer = getattr(self._env.unwrapped, "mujoco_renderer", None)
        if renderer is not None:
            renderer.close()


def _make(env_id: str, render: bool, width: int | None, height: int | None) -> gymnasium.Env:
    """gymnasium.make, with render_mode="rgb_array" (and the size, where the env takes one) if `render`."""
    if not render:
        return gymnasium.make(env_id)
    try:
        env = gymnasium.make(env_id, render_mode="rgb_array", width=width, height=height)
    except TypeError:  # an env without a width and height of its own (classic control)
        env = gymnasium.make(env_id, render_mode="rgb_array")
    modes = list(env.metadata.get("render_modes", []))
    if "rgb_array" not in modes:
        env.close()
        raise ConfigError(f"env.id {env_id!r} cannot render rgb_array frames (its render modes: "
                          f"{', '.join(modes) or 'none'})")
    return env


@ENV_SUITES.register("gym")
def make_gym(env_cfg: Any, seed: int | None, bins: int, action_repeat: int, render: bool = False,
             width: int | None = None, height: int | None = None) -> GymEnv:
    env_id = _check_id(env_cfg)
    env = _make(env_id, render, width, height)
    box = env.action_space
    if not isinstance(box, spaces.Box):
        env.close()
        raise ConfigError(
            f"env.id {env_id!r} has action space {_one_line(box)}; only Box action spaces can be discretised"
        )
    if not (np.all(np.isfinite(box.low)) and np.all(np.isfinite(box.high))):
        env.close()
        raise ConfigError(
            f"env.id {env_id!r} has unbounded action space {_one_line(box)}; only finite Box bounds can be discretised"
        )
    obs_space = env.observation_space
    if not isinstance(obs_space, spaces.Box):
        try:
            spaces.flatdim(obs_space)
        except (NotImplementedError, ValueError):
            env.close()
            raise ConfigError(
                f"env.id {env_id!r} has observation space {_one_line(obs_space)}, which cannot be flattened to a vector"
            ) from None
    return GymEnv(env, env_id, bins=bins, action_repeat=action_repeat, seed=seed)

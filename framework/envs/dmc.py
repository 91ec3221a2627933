"""dm_control suite tasks as FactorisedEnvs (env.suite=dmc, env.domain, env.task)."""
from __future__ import annotations

import difflib
import logging
import math
import os
from typing import Any

import numpy as np

from framework.envs.base import FactorisedEnv, cfg_get
from framework.envs.mujoco_log import DropDeprecatedSettotalmass
from framework.envs.offscreen import MujocoFrames
from framework.envs.structure import structure_from_mujoco
from framework.errors import ConfigError
from framework.registry import ENV_SUITES

_suite_module = None


def _suite():
    """Import dm_control.suite once, lazily (it is slow)."""
    global _suite_module
    if _suite_module is None:
        # dm_control's own renderer is not used (videos draw the physics with framework/envs/offscreen.py):
        # without one dm_control neither probes GLFW (which warns on a machine with no display) nor
        # logs its backend choice.
        os.environ.setdefault("MUJOCO_GL", "disable")
        logging.getLogger("absl").setLevel(logging.WARNING)  # its INFO lines on import are noise here
        from dm_control import suite
        logging.getLogger("absl").addFilter(DropDeprecatedSettotalmass())  # dm_control's own warning handler logs via absl
        _suite_module = suite
    return _suite_module


def dmc_tasks() -> dict[str, list[str]]:
    """domain -> its task names, from dm_control.suite.ALL_TASKS."""
    tasks: dict[str, list[str]] = {}
    for domain, task in _suite().ALL_TASKS:
        tasks.setdefault(domain, []).append(task)
    return tasks


def _check_domain_task(cfg: Any) -> tuple[str, str]:
    if cfg_get(cfg, "id") is not None:
        raise ConfigError("env.id is only used with env.suite=gym; dm_control tasks take env.domain and env.task")
    domain, task = cfg_get(cfg, "domain"), cfg_get(cfg, "task")
    if domain is None or task is None:
        raise ConfigError("env.domain and env.task are required with env.suite=dmc, e.g. env=cheetah_run")
    tasks = dmc_tasks()
    if domain not in tasks:
        close = difflib.get_close_matches(str(domain), list(tasks), n=3)
        hint = f" (did you mean {', '.join(close)}?)" if close else ""
        raise ConfigError(
            f"env.domain {domain!r} is not a dm_control domain{hint}; allowed: {', '.join(sorted(tasks))}"
        )
    if task not in tasks[domain]:
        raise ConfigError(
            f"env.task {task!r} is not a task of dm_control domain {domain!r}; allowed: {', '.join(tasks[domain])}"
        )
    return str(domain), str(task)


class DMCEnv(FactorisedEnv):
    """A dm_control suite task. Episodes end on the time limit (truncated) or when a LAST timestep
    has discount 0 (terminated)."""

    def __init__(self, domain: str, task: str, bins: int, action_repeat: int, seed: int | None):
        self.name = f"dmc:{domain}_{task}"
        # environment_kwargs left at defaults: the standard suite time limits and control steps
        self.env = _suite().load(domain, task, task_kwargs={"random": seed})
        self.physics = self.env.physics
        spec = self.env.action_spec()
        obs_spec = self.env.observation_spec()
        self._obs_keys = tuple(obs_spec)
        slices, start = [], 0
        for key in self._obs_keys:
            size = int(np.prod(obs_spec[key].shape, dtype=np.int64))
            slices.append(slice(start, start + size))
            start += size
        self._obs_slices = tuple(slices)
        self._obs_fields = tuple(zip(self._obs_keys, self._obs_slices))
        step_limit = getattr(self.env, "_step_limit", math.inf)
        max_steps = None if not math.isfinite(step_limit) else math.ceil(round(step_limit, 6) / action_repeat)
        self._setup(
            low=spec.minimum * np.ones(spec.shape),
            high=spec.maximum * np.ones(spec.shape),
            bins=bins,
            action_repeat=action_repeat,
            obs_dim=start,
            structure=structure_from_mujoco(self.physics.model.ptr),
            max_episode_steps=max_steps,
            seed=seed,
            action_dtype=spec.dtype,
        )

    def _flatten(self, observation) -> np.ndarray:
        out = np.empty(self.obs_dim, dtype=np.float32)
        for key, sl in self._obs_fields:
            out[sl] = np.ravel(observation[key])
        return out

    def _reset(self, seed: int | None) -> tuple[np.ndarray, dict]:
        if seed is not None:
            # the task draws initial states from task.random; re-seeding it in place (physics is
            # reset inside env.reset) makes the episode independent of anything that came before
            self.env.task.random.seed(seed)
        ts = self.env.reset()
        return self._flatten(ts.observation), {}

    def _step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict]:
        env_step = self.env.step
        reward = 0.0
        k = 0
        for k in range(1, self.action_repeat + 1):
            ts = env_step(action)
            reward += ts.reward
            if ts.step_type == 2:  # dm_env.StepType.LAST
                terminated = ts.discount == 0.0
                return self._flatten(ts.observation), float(reward), terminated, not terminated, {"env_steps": k}
        return self._flatten(ts.observation), float(reward), False, False, {"env_steps": k}

    def frames(self, width: int, height: int, camera: str | int | None = None) -> MujocoFrames:
        return MujocoFrames(self.physics.model.ptr, self.physics.data.ptr, width, height, camera)

    @property
    def steps_per_second(self) -> float:
        return 1.0 / (self.env.control_timestep() * self.action_repeat)

    def close(self) -> None:
        self.env.close()


@ENV_SUITES.register("dmc")
def make_dmc(env_cfg: Any, seed: int | None, bins: int, action_repeat: int, render: bool = False,
             width: int | None = None, height: int | None = None) -> DMCEnv:
    """`render` and the size are not needed: a dm_control task is drawn from its physics (DMCEnv.frames)."""
    domain, task = _check_domain_task(env_cfg)
    return DMCEnv(domain, task, bins=bins, action_repeat=action_repeat, seed=seed)

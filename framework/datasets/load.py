"""A dataset for one env: read, checked against the env, actions as bin indices, in replay layout."""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from framework.datasets.naming import env_name
from framework.datasets.store import Episodes, data_root, read, read_metadata, resolve, to_bins
from framework.errors import ConfigError
from framework.replay import ReplayBuffer

NORMALISATION_EPS = 1e-3  # Beeson: std + 1e-3


@dataclass
class Dataset:
    name: str           # as given (an id or a path)
    data_dir: Path
    episodes: Episodes  # actions as int64 bin indices
    checksum: str       # of the content as read (verified against the stored one where it has one)
    reference: tuple[float, float] | None  # (ref_min_score, ref_max_score) as stored

    @property
    def meta(self) -> dict:
        return self.episodes.metadata.get("framework", {})

    def state_statistics(self) -> tuple[np.ndarray, np.ndarray]:
        """(mean, std + 1e-3) of the dataset's states, per feature (Beeson's normalisation)."""
        obs = self.episodes.obs
        return obs.mean(0), obs.std(0) + NORMALISATION_EPS


def check_env_config(name: str, made_on: dict, env_cfg) -> None:
    """A dataset made here records the env config it was collected with: the run's must be the same
    task, bins and action repeat (another action repeat is another MDP; another bin count another
    action set and other reference returns, even where the stored values lie on its grid too)."""
    if made_on.get("env") is not None and made_on["env"] != env_name(env_cfg):
        raise ConfigError(f"dataset {name} was made on env={made_on['env']}, the run has env={env_name(env_cfg)}; "
                          f"pass env={made_on['env']}")
    recorded = made_on.get("env_config") or {}
    for key in sorted(set(recorded) & set(env_cfg.keys())):
        if recorded[key] != env_cfg[key]:
            raise ConfigError(f"dataset {name} was made with env.{key}={recorded[key]}, the run has "
                              f"env.{key}={env_cfg[key]}; pass env.{key}={recorded[key]}")


def find(name: str, data_path: str | None = None) -> Path:
    """The data directory of dataset `name` (an id under offline.data_path / MINARI_DATASETS_PATH, or a
    path); a one-line ConfigError where there is none."""
    return resolve(name, data_root(data_path))


def recorded_env(name: str, data_path: str | None = None) -> dict | None:
    """What a dataset made here records of the env it was collected on ({"env": task, "env_config":
    {...}}); None for a dataset from elsewhere, or one not found (the dataset source says why, later)."""
    try:
        made_on = read_metadata(find(name, data_path)).get("framework", {})
    except ConfigError:
        return None
    return made_on if made_on.get("env") is not None else None


def load(name: str, env, data_path: str | None = None, env_cfg=None) -> Dataset:
    """Dataset `name` (an id under offline.data_path / MINARI_DATASETS_PATH, or a path) for `env`
    (a FactorisedEnv, built from `env_cfg`): a dataset made here must have been made with the same env
    config (when `env_cfg` is given); any dataset's observation and action shapes must be the env's,
    its actions on the env's bin grid. Every problem is a one-line ConfigError."""
    data_dir = find(name, data_path)
    episodes = read(data_dir)
    if env_cfg is not None:
        check_env_config(name, episodes.metadata.get("framework", {}), env_cfg)
    if episodes.obs.shape[1] != env.obs_dim:
        raise ConfigError(f"dataset {name}: observations have {episodes.obs.shape[1]} features, the env "
                          f"({env.name}) has {env.obs_dim}")
    episodes.action = to_bins(episodes.action, np.asarray(env.bin_values, np.float64), name)
    meta = episodes.metadata
    reference = None
    if meta.get("ref_min_score") is not None and meta.get("ref_max_score") is not None:
        reference = (float(meta["ref_min_score"]), float(meta["ref_max_score"]))
    return Dataset(name, data_dir, episodes, episodes.checksum, reference)


def fill_replay(episodes: Episodes, n_step: int, gamma: float, obs_mean: np.ndarray | None = None,
                obs_std: np.ndarray | None = None) -> ReplayBuffer:
    """A ReplayBuffer holding every transition of `episodes` in n-step form: `ReplayBuffer.add_episodes`,
    which stores exactly what the online replay's `add` would, episode by episode (terminations and
    truncations as stored; an episode cut short without a flag ends there too), without a Python loop
    per transition. States normalised by (mean, std) when given, in place in float32 (no temporaries:
    float64 arithmetic on 1M dog-sized states took a minute and two more copies of them)."""
    buffer = ReplayBuffer(len(episodes), episodes.obs.shape[1], episodes.action.shape[1], n_step, gamma,
                          action_dtype=episodes.action.dtype)
    buffer.add_episodes(episodes.obs, episodes.action, episodes.reward, episodes.next_obs, episodes.terminated,
                        episodes.truncated, episodes.lengths)
    if obs_mean is not None:
        mean, std = np.asarray(obs_mean, np.float32), np.asarray(obs_std, np.float32)
        for array in (buffer.obs, buffer.next_obs):
            np.subtract(array, mean, out=array)
            np.divide(array, std, out=array)
    return buffer

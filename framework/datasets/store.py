"""Datasets on disk as Minari datasets, and loading them into arrays.

A dataset is a Minari dataset directory `<root>/<id>/data/{main_data.hdf5, metadata.json}`, so
`minari.load_dataset(id)` and `minari show id` read it (with MINARI_DATASETS_PATH=<root>). Its
actions are the continuous bin values the env was driven with (`linspace(low, high, bins)` per
dimension); `load` maps them back to bin indices and refuses values off the env's bin grid.
The framework's own metadata sits under the metadata key "framework" (env, bins, level, size,
behaviour run, seed, framework version, the content checksum, ...); the reference returns are
Minari's `ref_min_score` / `ref_max_score`.
The content checksum is a SHA-256 over the arrays as stored (observations, actions, rewards,
terminations, truncations, episode lengths); `load` recomputes it and refuses a mismatch.
"""
from __future__ import annotations

import contextlib
import hashlib
import json
import os
import shutil
import threading
import uuid
import warnings
from dataclasses import dataclass, field
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path

import numpy as np

from framework.errors import ConfigError

_ENV_LOCK = threading.Lock()  # MINARI_DATASETS_PATH is process-global
ACTION_TOLERANCE = 1e-5  # stored float32 bin values vs the env's float64 grid


def framework_version() -> str:
    try:
        return version("dac-framework")
    except PackageNotFoundError:
        return "unknown"


def data_root(path: str | None = None) -> Path:
    """Where dataset ids live: `path` (the key offline.data_path), else $MINARI_DATASETS_PATH, else
    Minari's default ~/.minari/datasets."""
    if path:
        return Path(path).expanduser()
    if os.environ.get("MINARI_DATASETS_PATH"):
        return Path(os.environ["MINARI_DATASETS_PATH"])
    return Path.home() / ".minari" / "datasets"


def resolve(name: str, root: Path) -> Path:
    """A dataset id under `root`, or a path to a Minari dataset directory (or its `data/`) -> its data dir."""
    for candidate in (Path(name).expanduser(), root / name):
        for data in (candidate / "data", candidate):
            if (data / "metadata.json").is_file():
                return data
    raise ConfigError(f"dataset={name}: no such dataset under {root} (offline.data_path / MINARI_DATASETS_PATH) "
                      "and no Minari dataset directory at that path; see python -m framework.datasets list")


@dataclass
class Episodes:
    """Whole episodes, concatenated: transition t of the dataset is (obs[t], action[t], reward[t], next_obs[t]).

    `lengths[e]` transitions belong to episode e, in order; terminations / truncations as stored."""
    obs: np.ndarray            # [T, obs_dim] float32
    next_obs: np.ndarray       # [T, obs_dim] float32
    action: np.ndarray         # [T, N] float32 bin values as stored, or int64 bin indices after `to_bins`
    reward: np.ndarray         # [T] float64
    terminated: np.ndarray     # [T] bool
    truncated: np.ndarray      # [T] bool
    lengths: np.ndarray        # [E] int64
    metadata: dict = field(default_factory=dict)
    checksum: str | None = None  # of the content as read (`read` sets it)

    def __len__(self) -> int:
        return len(self.reward)

    @property
    def ends(self) -> np.ndarray:
        """[E] index one past each episode's last transition."""
        return np.cumsum(self.lengths)


def checksum(obs_per_episode: list[np.ndarray], episodes: Episodes) -> str:
    digest = hashlib.sha256()
    for o in obs_per_episode:
        digest.update(np.ascontiguousarray(o, np.float32).tobytes())
    return _finish_checksum(digest, episodes)


@contextlib.contextmanager
def _minari_root(root: Path):
    with _ENV_LOCK:
        before = os.environ.get("MINARI_DATASETS_PATH")
        os.environ["MINARI_DATASETS_PATH"] = str(root)
        try:
            yield
        finally:
            if before is None:
                del os.environ["MINARI_DATASETS_PATH"]
            else:
                os.environ["MINARI_DATASETS_PATH"] = before


def write(dataset_id: str, root: Path, episode_obs: list[np.ndarray], episodes: Episodes, *, obs_dim: int,
          action_low: np.ndarray, action_high: np.ndarray, ref_min_score: float, ref_max_score: float,
          framework_meta: dict, description: str, overwrite: bool = False) -> Path:
    """Write a Minari dataset `<root>/<dataset_id>`; `episode_obs[e]` holds episode e's lengths[e] + 1
    observations, `episodes.action` the bin values. Written into a temporary directory under `root`
    and renamed into place; an existing dataset is replaced only with `overwrite`. -> the data dir."""
    import gymnasium
    import minari
    from minari.data_collector import EpisodeBuffer

    final = root / dataset_id
    if final.exists() and not overwrite:
        raise ConfigError(f"dataset {dataset_id} already exists in {root}; pass overwrite=true to replace it")
    root.mkdir(parents=True, exist_ok=True)
    starts = np.concatenate([[0], episodes.ends[:-1]])
    buffers = [EpisodeBuffer(id=e, observations=np.asarray(episode_obs[e], np.float32),
                             actions=np.asarray(episodes.action[s:s + n], np.float32),
                             rewards=np.asarray(episodes.reward[s:s + n], np.float64),
                             terminations=np.asarray(episodes.terminated[s:s + n], bool),
                             truncations=np.asarray(episodes.truncated[s:s + n], bool))
               for e, (s, n) in enumerate(zip(starts, episodes.lengths))]
    action_space = gymnasium.spaces.Box(np.asarray(action_low, np.float32), np.asarray(action_high, np.float32),
                                        dtype=np.float32)
    observation_space = gymnasium.spaces.Box(-np.inf, np.inf, (obs_dim,), np.float32)
    meta = {**framework_meta, "checksum": checksum(episode_obs, episodes), "framework_version": framework_version()}
    staging = root / f".staging-{uuid.uuid4().hex}"
    try:
        with _minari_root(staging), warnings.catch_warnings():
            warnings.simplefilter("ignore")  # Minari warns about every optional field left out
            dataset = minari.create_dataset_from_buffers(
                dataset_id, buffers, action_space=action_space, observation_space=observation_space,
                algorithm_name=str(framework_meta.get("behaviour_algo", "unknown")), author="dac-framework",
                author_email="n/a", code_permalink="framework/datasets", description=description)
            dataset.storage.update_metadata({"ref_min_score": float(ref_min_score),
                                             "ref_max_score": float(ref_max_score), "framework": meta})
        if final.exists():
            shutil.rmtree(final)
        os.replace(staging / dataset_id, final)
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    return final / "data"


def read_metadata(data_dir: Path) -> dict:
    """The metadata.json of the dataset at `data_dir` (Minari's, with the framework's record), or a ConfigError."""
    try:
        return json.loads((data_dir / "metadata.json").read_text())
    except (OSError, ValueError) as e:
        raise ConfigError(f"dataset {data_dir.parent.name}: cannot read its metadata.json ({type(e).__name__})") from None


def read(data_dir: Path) -> Episodes:
    """Every episode of the dataset at `data_dir`, its checksum verified (when it records one).
    Episodes are read one at a time into arrays allocated once (at 1M dog-sized transitions, holding
    every episode and then their concatenation took another GiB and most of the time). A corrupt or
    truncated file is a one-line ConfigError."""
    from minari.dataset.minari_storage import MinariStorage

    name = data_dir.parent.name
    metadata = read_metadata(data_dir)
    # Without both spaces Minari rebuilds them with gym.make(metadata's env_spec), which imports and
    # calls the spec's entry_point: a dataset from elsewhere could name any function. This framework
    # writes both spaces (JSON, read without importing anything), so a dataset lacking one is refused.
    missing = [key for key in ("observation_space", "action_space") if not isinstance(metadata.get(key), str)]
    if missing:
        raise ConfigError(f"dataset {name}: its metadata.json has no {' or '.join(missing)} (Minari would build it "
                          f"by making the environment its env_spec names, which runs that code): not read")
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            storage = MinariStorage.read(data_dir)
            episodes, obs_digest = _read_episodes(storage, name, metadata)
    except ConfigError:
        raise
    except Exception as e:  # noqa: BLE001  (h5py / Minari raise many kinds for a damaged file)
        raise ConfigError(f"dataset {name}: cannot read {data_dir} (corrupt or truncated? "
                          f"{type(e).__name__}: {str(e).splitlines()[0] if str(e) else ''})") from None
    episodes.checksum = _finish_checksum(obs_digest, episodes)
    stored = metadata.get("framework", {}).get("checksum")
    if stored is not None and episodes.checksum != stored:
        raise ConfigError(f"dataset {name}: content checksum does not match its metadata (corrupt or changed)")
    return episodes


def _read_episodes(storage, name: str, metadata: dict):
    """-> (Episodes, the checksum's digest over the per-episode observations so far)."""
    total, count = int(storage.total_steps), int(storage.total_episodes)
    if count == 0:
        raise ConfigError(f"dataset {name}: no episodes")
    digest = hashlib.sha256()
    arrays, lengths, t = None, np.zeros(count, np.int64), 0
    for e, ep in enumerate(storage.get_episodes(range(count))):
        obs = np.asarray(ep["observations"], np.float32)
        n = len(ep["rewards"])
        if obs.ndim != 2 or len(obs) != n + 1 or t + n > total:
            raise ConfigError(f"dataset {name}: malformed episodes (episode {e}: observations are not "
                              f"[steps + 1, obs_dim], or more steps than the {total} its metadata gives)")
        if arrays is None:
            width = int(np.prod(np.shape(ep["actions"])[1:]))
            arrays = {"obs": np.empty((total, obs.shape[1]), np.float32),
                      "next_obs": np.empty((total, obs.shape[1]), np.float32),
                      "action": np.empty((total, width), np.float32), "reward": np.empty(total, np.float64),
                      "terminated": np.empty(total, bool), "truncated": np.empty(total, bool)}
        if obs.shape[1] != arrays["obs"].shape[1]:
            raise ConfigError(f"dataset {name}: malformed episodes (episode {e} has {obs.shape[1]} state features)")
        digest.update(np.ascontiguousarray(obs).tobytes())
        arrays["obs"][t:t + n], arrays["next_obs"][t:t + n] = obs[:-1], obs[1:]
        try:
            arrays["action"][t:t + n] = np.asarray(ep["actions"], np.float32).reshape(n, -1)
        except ValueError as err:
            raise ConfigError(f"dataset {name}: malformed episodes ({err})") from None
        arrays["reward"][t:t + n] = ep["rewards"]
        arrays["terminated"][t:t + n] = ep["terminations"]
        arrays["truncated"][t:t + n] = ep["truncations"]
        lengths[e], t = n, t + n
    if t != total:
        raise ConfigError(f"dataset {name}: malformed episodes ({t} steps, its metadata gives {total})")
    return Episodes(**arrays, lengths=lengths, metadata=metadata), digest


def _finish_checksum(digest, episodes: Episodes) -> str:
    """`checksum`'s digest, continued after the observations (the same bytes in the same order)."""
    for array, dtype in ((episodes.action, np.float32), (episodes.reward, np.float64),
                         (episodes.terminated, np.uint8), (episodes.truncated, np.uint8), (episodes.lengths, np.int64)):
        digest.update(np.ascontiguousarray(array, dtype).tobytes())
    return digest.hexdigest()


def to_bins(values: np.ndarray, bin_values: np.ndarray, name: str) -> np.ndarray:
    """Continuous bin values [T, N] -> bin indices [T, N] on the env's grid `bin_values` [N, bins];
    a value off the grid (a dataset made with other `env.bins`) is a one-line ConfigError."""
    n_dims, bins = bin_values.shape
    if values.ndim != 2 or values.shape[1] != n_dims:
        raise ConfigError(f"dataset {name}: actions have shape {values.shape[1:]}, the env has {n_dims} dimensions")
    low, high = bin_values[:, 0], bin_values[:, -1]
    index = np.rint((values - low) / (high - low) * (bins - 1)).clip(0, bins - 1).astype(np.int64)  # [T, N]
    error = np.abs(np.take_along_axis(bin_values.T, index, 0) - values)
    if error.max(initial=0.0) > ACTION_TOLERANCE:
        t, i = np.unravel_index(error.argmax(), error.shape)
        raise ConfigError(f"dataset {name}: action value {values[t, i]:.4g} (dimension {i}) is off the grid of "
                          f"env.bins={bins} {np.round(bin_values[i], 4).tolist()}; was it made with another env.bins?")
    return index


def list_datasets(root: Path) -> list[dict]:
    """One row per dataset directory under `root`: id, env, level, transitions, episodes, MiB, reference returns."""
    rows = []
    for meta_file in sorted(root.glob("*/data/metadata.json")) if root.is_dir() else []:
        data_dir = meta_file.parent
        try:
            meta = json.loads(meta_file.read_text())
        except (OSError, ValueError):
            rows.append({"id": data_dir.parent.name, "env": "?", "level": "(unreadable metadata)"})
            continue
        own = meta.get("framework", {})
        size = sum(f.stat().st_size for f in data_dir.iterdir() if f.is_file())
        rows.append({"id": data_dir.parent.name, "env": own.get("env", "?"), "level": own.get("level", "?"),
                     "transitions": meta.get("total_steps"), "episodes": meta.get("total_episodes"),
                     "MiB": round(size / 2**20, 1), "ref_min_score": meta.get("ref_min_score"),
                     "ref_max_score": meta.get("ref_max_score")})
    return rows

"""The dataset source: the learner loop's batches from a fixed dataset (framework/sources.py).

A step is one gradient step: nothing is collected, every step is a point a checkpoint resumes
exactly, and `total_steps`, `eval_every`, `log_every`, `checkpoint_every` count gradient steps.
The dataset is loaded once into the online replay's layout (n-step returns through
`ReplayBuffer.add_episodes`, which stores what `add` would, terminations and truncations as stored;
framework/datasets/load.py) and is never copied into a checkpoint: the checkpoint names the dataset and its content checksum, and a
resume refuses a dataset whose content changed. With `offline.normalise_states` the replay's
states and the evaluation's observations are normalised by the dataset's mean and std + 1e-3.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from framework.datasets.load import fill_replay, load
from framework.datasets.references import normalised_score
from framework.errors import ConfigError
from framework.keys import boolean, key, optional, piece_keys, text


@piece_keys("offline")
@dataclass
class OfflineKeys:
    # where dataset ids live; null: $MINARI_DATASETS_PATH, else Minari's ~/.minari/datasets
    data_path: str | None = key(None, optional(text))
    # Beeson: states (dataset and evaluation) normalised by the dataset's mean and std + 1e-3
    normalise_states: bool = key(True, boolean)


class DatasetSource:
    updates_per_step = 1.0
    episodes = 0  # no env episodes offline

    def __init__(self, cfg, env, agent):
        self.cfg = cfg
        self.dataset = load(cfg.dataset, env, cfg.offline.data_path, cfg.env)
        self.obs_mean = self.obs_std = None
        if cfg.offline.normalise_states:
            # float32, as the replay's states are normalised (and so the evaluation's match them)
            self.obs_mean, self.obs_std = (s.astype(np.float32) for s in self.dataset.state_statistics())
        self.buffer = fill_replay(self.dataset.episodes, cfg.n_step, cfg.gamma, self.obs_mean, self.obs_std)
        self.replay_rng = np.random.default_rng(np.random.SeedSequence([cfg.seed, 3]))

    def advance(self, step: int) -> bool:
        return True  # nothing to collect; any step resumes exactly

    def can_update(self, step: int) -> bool:
        return True

    def sample(self, batch_size: int) -> dict[str, torch.Tensor]:
        return self.buffer.sample(batch_size, self.replay_rng)

    def eval_obs(self, obs: np.ndarray) -> np.ndarray:
        """An evaluation observation as the agent learnt them (normalised like the dataset's states)."""
        if self.obs_mean is None:
            return obs
        return (np.asarray(obs, np.float32) - self.obs_mean) / self.obs_std

    def eval_columns(self, returns: np.ndarray) -> dict:
        """`normalised_score` of the evaluation's mean return, with the dataset's reference returns."""
        ref = self.dataset.reference
        return {"normalised_score": normalised_score(float(returns.mean()), *ref) if ref else float("nan")}

    def log_row(self, step: int) -> dict:
        return {"dataset_size": len(self.buffer)}

    def state_dict(self) -> dict:
        return {"dataset": {"name": self.cfg.dataset, "checksum": self.dataset.checksum},
                "rng": {"replay": self.replay_rng.bit_generator.state}}

    def load_state_dict(self, state: dict) -> None:
        saved = state["dataset"]
        if saved["checksum"] != self.dataset.checksum:
            raise ConfigError(f"dataset {self.cfg.dataset} changed since the checkpoint was written (content "
                              f"checksum {saved['checksum'][:12]}... then, {self.dataset.checksum[:12]}... now)")
        self.replay_rng.bit_generator.state = state["rng"]["replay"]


"""Where the learner's batches come from (DESIGN section 3, "Sources and the learner loop").

A source advances one step at a time and fills batches; the learner loop (framework/train.py)
is the same for every source: it counts the source's steps, schedules updates on them,
evaluates every `eval_every` of them, logs and checkpoints.

    OnlineSource   a step is one env step: act (uniform random during warm-up, then the agent's
                   exploration), store the n-step transition, sample the replay.
    dataset source a step is one gradient step on a fixed dataset, loaded once into the same
                   replay layout (framework/datasets).

The interface the loop uses is `framework.interfaces.Source`.
"""
from __future__ import annotations

import numpy as np
import torch

from framework.replay import ReplayBuffer
from framework.resolution import resolution_of, uniform_bins

TRAIN_EPISODES, EVAL_EPISODES = 0, 1  # seed streams


def episode_seed(seed: int, stream: int, index: int) -> int:
    return int(np.random.SeedSequence([seed, stream, index]).generate_state(1)[0])


def epsilon_at(cfg, step: int) -> float:
    e = cfg.explore
    return max(e.epsilon_min, e.epsilon_start * e.epsilon_decay ** step)


class OnlineSource:
    """Acts in `env` with `agent`, stores n-step transitions in a replay buffer, samples it.

    Every random draw comes from generators seeded by `seed` (episode seeds, exploration, replay
    sampling), all of them in `state_dict`. An episode cut by a checkpoint mid-episode (Ctrl-C, a
    callback's stop, the end of the run) is over on resume: its tail is kept as a truncation.
    """

    def __init__(self, cfg, env, agent):
        self.cfg, self.env, self.agent = cfg, env, agent
        self.updates_per_step = cfg.updates_per_step
        self.continuous = cfg.action_space == "continuous"
        self.buffer = ReplayBuffer(cfg.replay_capacity, env.obs_dim, env.n_dims, cfg.n_step, cfg.gamma,
                                   action_dtype=np.float32 if self.continuous else np.int64)
        self.explore_rng = np.random.default_rng(np.random.SeedSequence([cfg.seed, 2]))
        self.replay_rng = np.random.default_rng(np.random.SeedSequence([cfg.seed, 3]))
        self.episodes = 0
        self.obs = None  # None between episodes

    def advance(self, step: int) -> bool:
        """One env step at loop step `step` (0-based); True if it ended the episode."""
        cfg, env = self.cfg, self.env
        if self.obs is None:
            self.obs, _ = env.reset(seed=episode_seed(cfg.seed, TRAIN_EPISODES, self.episodes))
        if step < cfg.warmup_steps:
            action = self._uniform_action()
        else:
            action = self.agent.act(self.obs, epsilon_at(cfg, step), self.explore_rng)
        next_obs, reward, terminated, truncated, _ = env.step(action)
        self.buffer.add(self.obs, action, reward, next_obs, terminated, truncated)
        self.obs = next_obs
        if terminated or truncated:
            self.episodes += 1
            self.obs = None
            return True
        return False

    def _uniform_action(self) -> np.ndarray:
        """Warm-up's action, uniform over what the learner acts in: [-1, 1]^N, or its grid's active bins."""
        if self.continuous:
            return self.env.random_action(self.explore_rng)
        return uniform_bins(self.explore_rng, self.env.n_dims, self.env.bins, resolution_of(self.agent))

    def can_update(self, step: int) -> bool:
        """After `step` steps: warm-up is over and the buffer can fill a batch."""
        return step >= self.cfg.warmup_steps and len(self.buffer) >= self.cfg.batch_size

    def sample(self, batch_size: int) -> dict[str, torch.Tensor]:
        return self.buffer.sample(batch_size, self.replay_rng)

    def log_row(self, step: int) -> dict:
        return {"episodes": self.episodes, "epsilon": epsilon_at(self.cfg, step), "replay_size": len(self.buffer)}

    def eval_obs(self, obs: np.ndarray) -> np.ndarray:
        return obs  # the agent learns from the env's own observations

    def eval_columns(self, returns: np.ndarray) -> dict:
        return {"normalised_score": float("nan")}  # no reference returns online

    def state_dict(self) -> dict:
        return {"replay": self.buffer.state_dict(), "episodes": self.episodes, "mid_episode": self.obs is not None,
                "rng": {"explore": self.explore_rng.bit_generator.state,
                        "replay": self.replay_rng.bit_generator.state}}

    def load_state_dict(self, state: dict) -> None:
        self.buffer.load_state_dict(state["replay"])
        self.explore_rng.bit_generator.state = state["rng"]["explore"]
        self.replay_rng.bit_generator.state = state["rng"]["replay"]
        self.episodes = state["episodes"]
        if state["mid_episode"]:  # the cut episode is over: keep its tail as a truncation, and the
            self.buffer.flush()   # next episode takes the next seed, not the cut one's again
            self.episodes += 1
        self.obs = None


"""The online loop: act, explore, store, update, evaluate, log, checkpoint.

Reproducibility: every random draw comes from generators seeded by `seed` (episode seeds,
exploration, replay sampling, torch) and all of them are in the checkpoint. Periodic
checkpoints are written at episode ends, so a run resumed from one reproduces the
uninterrupted run's metrics exactly on the CPU. A checkpoint written mid-episode (Ctrl-C,
the end of the run) resumes with a fresh episode; the cut episode's last transitions are kept
as a time-limit truncation.
"""
from __future__ import annotations

import json
import math
import signal
import sys
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import torch
from omegaconf import OmegaConf

import framework.continuous  # noqa: F401  (registers the agent kinds: template, td3, sac)
import strategies  # noqa: F401  (registers the strategies)
from framework.config import resolve_device
from framework.envs import env_label, make_env
from framework.errors import ConfigError
from framework.registry import AGENTS, STRATEGIES
from framework.replay import ReplayBuffer
from framework.results import (RunDir, atomic_write, atomic_write_text, plot_curve, read_jsonl, write_jsonl,
                               write_metrics)
from framework.template import Agent, NonFiniteLoss

CHECKPOINT_FORMAT = 1
TRAIN_EPISODES, EVAL_EPISODES = 0, 1  # seed streams


def episode_seed(seed: int, stream: int, index: int) -> int:
    return int(np.random.SeedSequence([seed, stream, index]).generate_state(1)[0])


class RunningMeans:
    """Means of scalar diagnostics over a window of updates."""

    def __init__(self):
        self.sums: dict[str, float] = {}
        self.counts: dict[str, int] = {}

    def add(self, values: dict[str, float]) -> None:
        for k, v in values.items():
            self.sums[k] = self.sums.get(k, 0.0) + v
            self.counts[k] = self.counts.get(k, 0) + 1

    def means(self) -> dict[str, float]:
        return {k: self.sums[k] / self.counts[k] for k in self.sums}

    def get(self, key: str) -> float:
        return self.sums[key] / self.counts[key] if key in self.counts else math.nan


@dataclass
class LoopState:
    step: int = 0
    episodes: int = 0
    update_credit: float = 0.0
    wall_s: float = 0.0
    mid_episode: bool = False
    metrics: list = field(default_factory=list)
    eval_window: RunningMeans = field(default_factory=RunningMeans)
    log_window: RunningMeans = field(default_factory=RunningMeans)


class Stop(Exception):
    """Ends a run early with a message and an exit code (non-finite loss, interruption)."""

    def __init__(self, message: str, code: int):
        super().__init__(message)
        self.code = code


def build_conditioning(cfg, env):
    """The strategy's boolean mask [N, N], or its learned context module built for this env."""
    built = STRATEGIES.get(cfg.strategy.name)(cfg, env.n_dims, env.structure)
    return built if isinstance(built, torch.Tensor) else built(obs_dim=env.obs_dim)


def describe_conditioning(cfg) -> str:
    """The text `show_mask=true` prints: each dimension's C_i on this env."""
    from strategies.show import format_mask

    env = make_env(cfg.env, 0)
    built = build_conditioning(cfg, env)
    learned = not isinstance(built, torch.Tensor)
    mask = built.mask if learned else built
    note = " (learned: attention weights over these)" if learned else ""
    header = f"strategy={cfg.strategy.name} k={cfg.k} on {env_label(cfg.env)}: C_i per row, N={env.n_dims}{note}"
    return header + "\n" + format_mask(mask, env.structure.actuator_names)


def epsilon_at(cfg, step: int) -> float:
    e = cfg.explore
    return max(e.epsilon_min, e.epsilon_start * e.epsilon_decay ** step)


def evaluate(agent: Agent, env, cfg, eval_index: int) -> np.ndarray:
    returns = np.zeros(cfg.eval_episodes)
    for ep in range(cfg.eval_episodes):
        obs, _ = env.reset(seed=episode_seed(cfg.seed, EVAL_EPISODES, eval_index * cfg.eval_episodes + ep))
        done = False
        while not done:
            obs, reward, terminated, truncated, _ = env.step(agent.act(obs, 0.0, None))
            returns[ep] += reward
            done = terminated or truncated
    return returns


class Trainer:
    def __init__(self, cfg, out_dir: str | Path):
        self.cfg = cfg
        self.run = RunDir(out_dir)
        cfg.out_dir = str(self.run.path)  # the saved config names where it lives, Hydra or not
        self.device = resolve_device(cfg.device)
        if cfg.threads:
            torch.set_num_threads(cfg.threads)
        torch.manual_seed(cfg.seed)
        continuous = cfg.action_space == "continuous"
        self.env = make_env(cfg.env, episode_seed(cfg.seed, TRAIN_EPISODES, 0), cfg.action_space)
        self.eval_env = make_env(cfg.env, episode_seed(cfg.seed, EVAL_EPISODES, 0), cfg.action_space)
        # The agent kind the preset names (registry AGENTS): discrete agents take the bin table and the
        # strategy's conditioning, continuous ones ([-1, 1]^N actions) the number of dimensions.
        agent_class = AGENTS.get(cfg.agent)
        if continuous:
            self.agent = agent_class(cfg, self.env.obs_dim, self.env.n_dims, self.device)
        else:
            self.agent = agent_class(cfg, self.env.obs_dim, self.env.bin_values, build_conditioning(cfg, self.env),
                                     self.device)
        self.buffer = ReplayBuffer(cfg.replay_capacity, self.env.obs_dim, self.env.n_dims, cfg.n_step, cfg.gamma,
                                   action_dtype=np.float32 if continuous else np.int64)
        self.explore_rng = np.random.default_rng(np.random.SeedSequence([cfg.seed, 2]))
        self.replay_rng = np.random.default_rng(np.random.SeedSequence([cfg.seed, 3]))
        self.state = LoopState()
        self._interrupted = False

    # -- checkpoint --------------------------------------------------------------------------------
    def save_checkpoint(self) -> None:
        s = self.state
        payload = {
            "format": CHECKPOINT_FORMAT,
            "config": OmegaConf.to_container(self.cfg, resolve=True),
            "agent": self.agent.state_dict(),
            "replay": self.buffer.state_dict(),
            "rng": {"explore": self.explore_rng.bit_generator.state, "replay": self.replay_rng.bit_generator.state,
                    "torch": torch.get_rng_state(),
                    "cuda": torch.cuda.get_rng_state_all() if self.device.type == "cuda" else None},
            "loop": {**asdict(s), "eval_window": vars(s.eval_window), "log_window": vars(s.log_window)},
        }
        atomic_write(self.run.checkpoint, lambda f: torch.save(payload, f))

    def load_checkpoint(self) -> None:
        path = self.run.checkpoint
        try:
            # On the CPU: the replay arrays and RNG states must stay there; modules and
            # optimisers copy their tensors onto their own device as they load.
            payload = torch.load(path, map_location="cpu", weights_only=False)
        except Exception as e:  # noqa: BLE001  (any unreadable file is the same user error)
            raise ConfigError(f"resume: cannot read checkpoint {path}: {type(e).__name__}") from None
        if not isinstance(payload, dict) or payload.get("format") != CHECKPOINT_FORMAT:
            raise ConfigError(f"resume: {path} is not a checkpoint of format {CHECKPOINT_FORMAT}")
        try:
            self.agent.load_state_dict(payload["agent"])
            self.buffer.load_state_dict(payload["replay"])
        except (RuntimeError, ValueError, KeyError) as e:
            first = str(e).strip().splitlines()[0]
            raise ConfigError(f"resume: checkpoint {path} does not fit this config: {first}") from None
        rng = payload["rng"]
        self.explore_rng.bit_generator.state = rng["explore"]
        self.replay_rng.bit_generator.state = rng["replay"]
        torch.set_rng_state(rng["torch"])
        if rng["cuda"] is not None and self.device.type == "cuda":
            torch.cuda.set_rng_state_all(rng["cuda"])
        loop = payload["loop"]
        windows = {k: loop.pop(k) for k in ("eval_window", "log_window")}
        self.state = LoopState(**loop)
        for key, saved in windows.items():
            vars(getattr(self.state, key)).update(saved)
        if self.state.mid_episode:  # the cut episode is over: keep its tail as a truncation
            self.buffer.flush()
            self.state.mid_episode = False
        # Drop anything written after the checkpoint, so the resumed run appends to the same history.
        write_metrics(self.run.metrics, self.state.metrics)
        write_jsonl(self.run.train_log, [r for r in read_jsonl(self.run.train_log) if r["step"] <= self.state.step])

    # -- the loop --------------------------------------------------------------------------------
    def train(self, resume: bool = False) -> list[dict]:
        cfg, s = self.cfg, self.state
        if resume:
            self.load_checkpoint()
            s = self.state
        else:
            atomic_write_text(self.run.config, OmegaConf.to_yaml(self.cfg, resolve=True))
        from torch.utils.tensorboard import SummaryWriter

        self.tb = SummaryWriter(str(self.run.tensorboard), purge_step=s.step if resume else None)
        print(f"run directory: {self.run.path} ({'resuming at step ' + str(s.step) if resume else 'new run'})",
              file=sys.stderr)
        previous_handler = signal.signal(signal.SIGINT, self._on_interrupt)
        try:
            self._loop()
        finally:
            signal.signal(signal.SIGINT, previous_handler)
            self.tb.close()
        return s.metrics

    def _on_interrupt(self, signum, frame) -> None:
        self._interrupted = True

    def _loop(self) -> None:
        from tqdm import tqdm

        cfg, s, env = self.cfg, self.state, self.env
        next_checkpoint = (s.step // cfg.checkpoint_every + 1) * cfg.checkpoint_every
        bar = tqdm(total=cfg.total_steps, initial=s.step, disable=not cfg.progress, dynamic_ncols=True,
                   unit="step", mininterval=1.0, file=sys.stderr)
        window = {"start": time.perf_counter(), "steps": 0, "updates": 0, "update_s": 0.0}
        wall_start, wall_before = time.perf_counter(), s.wall_s
        obs = None
        while s.step < cfg.total_steps:
            if obs is None:
                obs, _ = env.reset(seed=episode_seed(cfg.seed, TRAIN_EPISODES, s.episodes))
            # Act: uniform random during warm-up, then the agent's exploration.
            if s.step < cfg.warmup_steps:
                action = env.random_action(self.explore_rng)
            else:
                action = self.agent.act(obs, epsilon_at(cfg, s.step), self.explore_rng)
            next_obs, reward, terminated, truncated, _ = env.step(action)
            self.buffer.add(obs, action, reward, next_obs, terminated, truncated)
            obs = next_obs
            s.step += 1
            window["steps"] += 1
            episode_over = terminated or truncated
            if episode_over:
                s.episodes += 1
                obs = None

            # Learn: `updates_per_step` updates per env step on average, once the buffer can fill a batch.
            if s.step >= cfg.warmup_steps and len(self.buffer) >= cfg.batch_size:
                s.update_credit += cfg.updates_per_step
                t0 = time.perf_counter()
                while s.update_credit >= 1.0:
                    s.update_credit -= 1.0
                    try:
                        diagnostics = self.agent.update(self.buffer.sample(cfg.batch_size, self.replay_rng))
                    except NonFiniteLoss as e:
                        raise Stop(f"stopped at step {s.step}: {e}; the last good checkpoint is "
                                   f"{self.run.checkpoint}", 3) from None
                    s.eval_window.add(diagnostics)
                    s.log_window.add(diagnostics)
                    window["updates"] += 1
                window["update_s"] += time.perf_counter() - t0

            s.wall_s = wall_before + time.perf_counter() - wall_start
            if s.step % cfg.log_every == 0:
                self._log_train()
            if s.step % cfg.eval_every == 0 or s.step == cfg.total_steps:
                self._evaluate(window)
                bar.set_postfix(eval=f"{s.metrics[-1]['eval_return_mean']:.1f}",
                                ups=f"{s.metrics[-1]['updates_per_s']:.1f}")
                window = {"start": time.perf_counter(), "steps": 0, "updates": 0, "update_s": 0.0}
            bar.update(1)
            if episode_over and s.step >= next_checkpoint:
                self.save_checkpoint()
                next_checkpoint = (s.step // cfg.checkpoint_every + 1) * cfg.checkpoint_every
            if self._interrupted:
                s.mid_episode = obs is not None
                self.save_checkpoint()
                bar.close()
                raise Stop(f"interrupted at step {s.step}; checkpoint saved, continue with "
                           f"python -m framework resume={self.run.path}", 130)
        bar.close()
        s.mid_episode = obs is not None
        self.save_checkpoint()  # the curve is already drawn: the last step is always evaluated

    def _log_train(self) -> None:
        s = self.state
        row = {"step": s.step, "episodes": s.episodes, "epsilon": epsilon_at(self.cfg, s.step),
               "replay_size": len(self.buffer), **s.log_window.means()}
        with open(self.run.train_log, "a") as f:  # append-only; truncated back to the checkpoint on resume
            f.write(json.dumps(row) + "\n")
        for key, value in row.items():
            if key != "step":
                self.tb.add_scalar(f"train/{key}", value, s.step)
        s.log_window = RunningMeans()

    def _evaluate(self, window: dict) -> None:
        s = self.state
        returns = evaluate(self.agent, self.eval_env, self.cfg, len(s.metrics))
        elapsed = time.perf_counter() - window["start"]
        row = {"step": s.step, "episodes": s.episodes,
               "eval_return_mean": float(returns.mean()), "eval_return_std": float(returns.std()),
               "q_mean": s.eval_window.get("q_mean"), "critic_loss": s.eval_window.get("critic_loss"),
               "actor_loss": s.eval_window.get("actor_loss"),
               "updates_per_s": window["updates"] / window["update_s"] if window["update_s"] else math.nan,
               "env_steps_per_s": window["steps"] / elapsed, "wall_s": s.wall_s}
        s.metrics.append(row)
        s.eval_window = RunningMeans()
        write_metrics(self.run.metrics, s.metrics)
        for key in ("eval_return_mean", "eval_return_std"):
            self.tb.add_scalar(f"eval/{key.removeprefix('eval_')}", row[key], s.step)
        plot_curve(s.metrics, self.run.curve, f"{self.cfg.algo} on {env_label(self.cfg.env)} (seed {self.cfg.seed})")

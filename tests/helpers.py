"""What several test modules share: the command-line runner, tiny configs, hand-made critics and data."""
import json
import os
import queue
import shutil
import signal
import subprocess
import sys
import tempfile
import threading

import numpy as np
import pandas as pd
import torch
from hydra import compose, initialize_config_dir
from torch import nn

from framework.agents.template import Agent
from framework.config import CONF_DIR
from framework.datasets import store
from framework.replay import ReplayBuffer
from framework.results import TIMING_COLUMNS

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


class CommandServer:
    """tests/command_server.py: a process that imported the command line once and forks a fresh child
    per command, so a command costs its own work and not the seconds of importing torch (one server
    per test process, started at its first command)."""

    _server = None

    @classmethod
    def run(cls, module: str, args, cwd, env, timeout: float) -> subprocess.CompletedProcess:
        if cls._server is None or cls._server.process.poll() is not None:
            cls._server = cls()
        return cls._server._run(module, [str(a) for a in args], str(cwd), env, timeout)

    def __init__(self):
        self.process = subprocess.Popen([sys.executable, os.path.join(ROOT, "tests", "command_server.py")],
                                        stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True, cwd=ROOT,
                                        env={**os.environ, "PYTHONPATH": ROOT})
        self.lines: queue.Queue = queue.Queue()
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self):
        for line in self.process.stdout:
            self.lines.put(line)
        self.lines.put(None)  # the server ended

    def _line(self, timeout: float) -> list[int]:
        line = self.lines.get(timeout=timeout)
        if line is None:
            raise RuntimeError(f"tests/command_server.py ended with code {self.process.wait()}")
        return [int(word) for word in line.split()]

    def _run(self, module, args, cwd, env, timeout):
        with tempfile.TemporaryDirectory() as tmp:
            out, err = os.path.join(tmp, "stdout"), os.path.join(tmp, "stderr")
            request = {"module": module, "argv": args, "cwd": cwd, "env": env, "stdout": out, "stderr": err}
            self.process.stdin.write(json.dumps(request) + "\n")
            self.process.stdin.flush()
            [pid] = self._line(timeout=60)
            try:
                _, code = self._line(timeout)
            except queue.Empty:
                os.kill(pid, signal.SIGKILL)
                self._line(timeout=60)
                raise subprocess.TimeoutExpired([module, *args], timeout) from None
            with open(out) as stdout, open(err) as stderr:
                return subprocess.CompletedProcess([sys.executable, "-m", module, *args], code, stdout.read(),
                                                   stderr.read())


def run_module(module: str, *args, cwd=None, timeout=300) -> subprocess.CompletedProcess:
    """`python -m <module> <args>` in `cwd` (the repository by default): its exit code, stdout and
    stderr, from a process of its own forked by CommandServer."""
    return CommandServer.run(module, args, cwd or ROOT, {**os.environ, "PYTHONPATH": ROOT}, timeout)


def run_cli(*args, cwd=None, timeout=300):
    """`python -m framework <args>` (run_module)."""
    return run_module("framework", *args, cwd=cwd, timeout=timeout)



def tiny_run(run_dir, total_steps: int):
    """A tiny DecQN_N run (TINY_RUN) made by the command line into `run_dir`, checkpointed at its end."""
    result = run_cli("algo=decqn", *TINY_RUN, f"total_steps={total_steps}", f"out_dir={run_dir}")
    assert result.returncode == 0, result.stderr
    return run_dir


def copy_run(run_dir, to):
    """A copy of a run directory to change, its lock left behind."""
    shutil.copytree(run_dir, to, ignore=shutil.ignore_patterns(".lock"))
    return to


def assert_one_line_error(result, *fragments):
    assert result.returncode == 2, result.stderr
    assert "Traceback" not in result.stderr
    errors = [line for line in result.stderr.splitlines() if line.startswith("error:")]
    assert len(errors) == 1, result.stderr
    for fragment in fragments:
        assert fragment in errors[0]


def make_cfg(*overrides: str):
    """The config `python -m framework <overrides>` would run (out_dir excepted)."""
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base=None):
        return compose("config", overrides=list(overrides))


def learning_columns(run_dir):
    """A run's metrics.csv without the columns that time the machine: what a seed fixes."""
    return pd.read_csv(os.path.join(run_dir, "metrics.csv")).drop(columns=list(TIMING_COLUMNS))


# A run of a few seconds: cartpole with action repeat 8 (125-step episodes), two tiny critics.
TINY_RUN = ["env=cartpole_swingup", "env.action_repeat=8", "critic.ensemble=2", "critic.hidden=32", "batch_size=32",
        "warmup_steps=100", "eval_every=125", "eval_episodes=1", "checkpoint_every=125", "log_every=50",
        "progress=false", "seed=7", "threads=1"]

# The benchmark on one tiny shape.
CPU = torch.device("cpu")
OBS, N, K, B, HIDDEN = 5, 2, 2, 16, 4
TINY_BENCH = dict(shapes=[f"tiny={OBS}x{N}"], ensemble=K, batch=B, hidden=HIDDEN, layers=1, threads=1,
            allocator="default", gemm_n=64, repeats=2, min_time=0.0, verbose=False,
            overrides=["critic.head_hidden=3"])


ENV_KEYS = ["env=cartpole_swingup", "env.action_repeat=8"]  # 5-d obs, 1 dim; 125-step episodes


def collect(env, episodes, rng, cut_last=0):
    """Random play as the online loop stores it -> (per-episode obs, Episodes with bin values, online buffer)."""
    online = ReplayBuffer(10_000, env.obs_dim, env.n_dims, 3, 0.9)
    episode_obs, parts = [], {k: [] for k in ("action", "reward", "terminated", "truncated")}
    lengths = []
    for e in range(episodes):
        obs, _ = env.reset(seed=e)
        seq, done, n = [obs], False, 0
        while not done:
            action = env.random_action(rng)
            next_obs, reward, terminated, truncated, _ = env.step(action)
            online.add(obs, action, reward, next_obs, terminated, truncated)
            parts["action"].append(env.bin_values[np.arange(env.n_dims), action])
            parts["reward"].append(reward)
            parts["terminated"].append(terminated)
            parts["truncated"].append(truncated)
            seq.append(next_obs)
            obs, n = next_obs, n + 1
            done = terminated or truncated or (e == episodes - 1 and cut_last and n == cut_last)
        online.flush()
        episode_obs.append(np.array(seq, np.float32))
        lengths.append(n)
    arrays = {k: np.array(v) for k, v in parts.items()}
    episodes_ = store.Episodes(obs=np.concatenate([o[:-1] for o in episode_obs]),
                               next_obs=np.concatenate([o[1:] for o in episode_obs]),
                               action=arrays["action"].astype(np.float32), reward=arrays["reward"].astype(np.float64),
                               terminated=arrays["terminated"], truncated=arrays["truncated"],
                               lengths=np.array(lengths, np.int64))
    return episode_obs, episodes_, online


BIN_VALUES = np.tile(np.array([-1.0, 0.0, 1.0], np.float32), (2, 1))


class TwoDimCritic(nn.Module):
    """Q_0 depends on a_1's value, Q_1 on a_0's (the `others` structure), two members:
    member k: Q_0 = table0[k][a_1 > 0], Q_1 = table1[k] * a_0 + offset1[k]."""

    def __init__(self):
        super().__init__()
        # If a_1 = +1: member 0 -> [0, 4, 5], member 1 -> [0, 6, -3]: mean [0, 5, 1], label 1 (member 0 alone: 2).
        self.table0 = nn.Parameter(torch.tensor([[[9.0, 0, 0], [0, 4, 5]], [[9.0, 0, 0], [0, 6, -3]]]))
        self.table1 = nn.Parameter(torch.tensor([[-3.0, 0, 1], [-1.0, 0, 1]]))
        self.ensemble, self.needs_actions = 2, True
        self.register_buffer("mask", ~torch.eye(2, dtype=torch.bool))

    def forward(self, obs, action_values):
        up = (action_values[:, 1] > 0).long()  # [B]
        q0 = self.table0[:, up]  # [K, B, bins]
        q1 = self.table1[:, None] * action_values[None, :, 0:1]  # [K, B, bins]
        return torch.stack([q0, q1], dim=2)


def agent_for(*overrides, device=CPU):
    cfg = make_cfg("algo=dac_ac", "critic.ensemble=2", "critic.hidden=8", "actor.hidden=8", *overrides)
    agent = Agent(cfg, obs_dim=1, bin_values=BIN_VALUES, conditioning=~torch.eye(2, dtype=torch.bool),
                  device=device)
    agent.critic = TwoDimCritic().to(device)
    return agent


def pin_actor(agent, bins):
    """Make the actor choose `bins` (one per dimension) with probability ~1."""
    last = agent.actor.net[-1]
    with torch.no_grad():
        last.weight.zero_()
        last.bias.copy_(torch.full((2, 3), -50.0).scatter(1, torch.tensor(bins)[:, None], 50.0).flatten())

"""Loading a dataset from disk into training memory: seconds and peak RSS (a benchmark, not a test).

    python -m framework.bench.loading                      # 1M dog-trot-shaped transitions
    python -m framework.bench.loading transitions=100000 compare_add=true

Writes a synthetic dataset of `transitions` with dog-trot's shapes (223 state features, 38
dimensions, 3 bins, 1000-step episodes ending in truncation) into `data_path` (default a folder
under the system's temporary directory; reused when present), then, each in a fresh process so
its peak RSS is its own, loads it the way the dataset source does (`load`: Minari read, checksum,
bin indices; `fill_replay`: n-step replay, normalised states) and prints the seconds per phase and
the process's peak RSS. `compare_add=true` adds the per-transition `ReplayBuffer.add` fill the
source used before `add_episodes`, on the same episodes.
"""
from __future__ import annotations

import json
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from framework import arguments, keys
from framework.datasets import store
from framework.errors import ConfigError, asks_for_help
from framework.datasets.load import fill_replay, load
from framework.replay import ReplayBuffer

OBS_DIM, N_DIMS, EPISODE = 223, 38, 1000  # dog-trot
DEFAULTS = {"transitions": 1_000_000, "data_path": str(Path(tempfile.gettempdir()) / "dac-loading-bench"),
            "compare_add": False, "n_step": 3}
KEYS = {"transitions": keys.positive_int, "data_path": keys.text, "compare_add": keys.boolean,
        "n_step": keys.positive_int}


def dataset_name(transitions: int) -> str:
    return f"dog_trot-expert-v{transitions}"


def write_synthetic(root: Path, transitions: int) -> None:
    """Random states and 3-bin actions in 1000-step truncated episodes (content does not matter here)."""
    rng = np.random.default_rng(0)
    lengths = np.full(-(-transitions // EPISODE), EPISODE, np.int64)
    lengths[-1] = transitions - EPISODE * (len(lengths) - 1)
    episode_obs = [rng.normal(size=(n + 1, OBS_DIM)).astype(np.float32) for n in lengths]
    truncated = np.zeros(transitions, bool)
    truncated[np.cumsum(lengths) - 1] = True
    episodes = store.Episodes(obs=np.empty((0, OBS_DIM)), next_obs=np.empty((0, OBS_DIM)),
                              action=(rng.integers(0, 3, (transitions, N_DIMS)) - 1).astype(np.float32),
                              reward=rng.random(transitions), terminated=np.zeros(transitions, bool),
                              truncated=truncated, lengths=lengths)
    store.write(dataset_name(transitions), root, episode_obs, episodes, obs_dim=OBS_DIM,
                action_low=-np.ones(N_DIMS), action_high=np.ones(N_DIMS), ref_min_score=0.0, ref_max_score=1.0,
                framework_meta={"env": "dog_trot", "level": "expert", "bins": 3}, description="loading benchmark")


class Grid:
    """What `load` needs of an env: its name, shapes and bin grid (building dog itself takes seconds)."""
    name, obs_dim, n_dims, bins = "dog_trot (shapes only)", OBS_DIM, N_DIMS, 3
    bin_values = np.tile(np.linspace(-1.0, 1.0, 3), (N_DIMS, 1))


def rss_mib() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024  # Linux: KiB


def measure(root: str, transitions: int, n_step: int, fill: str) -> dict:
    """In this process: load + fill; -> seconds per phase and peak RSS."""
    start_rss = rss_mib()
    t0 = time.perf_counter()
    ds = load(dataset_name(transitions), Grid(), root)
    t1 = time.perf_counter()
    mean, std = ds.state_statistics()
    if fill == "add_episodes":
        buffer = fill_replay(ds.episodes, n_step, 0.99, mean, std)
    else:  # the per-transition path, states normalised first as it did
        e = ds.episodes
        obs = ((e.obs - mean) / std).astype(np.float32)
        next_obs = ((e.next_obs - mean) / std).astype(np.float32)
        buffer = ReplayBuffer(len(e), OBS_DIM, N_DIMS, n_step, 0.99, action_dtype=e.action.dtype)
        for s, end in zip(np.concatenate([[0], e.ends[:-1]]), e.ends):
            for t in range(s, end):
                buffer.add(obs[t], e.action[t], e.reward[t], next_obs[t], e.terminated[t], e.truncated[t])
            buffer.flush()
    t2 = time.perf_counter()
    batch = buffer.sample(256, np.random.default_rng(0))
    t3 = time.perf_counter()
    assert len(buffer) == transitions and batch["obs"].shape == (256, OBS_DIM)
    return {"fill": fill, "read_s": t1 - t0, "fill_s": t2 - t1, "total_s": t2 - t0, "sample_ms": 1e3 * (t3 - t2),
            "start_rss_mib": start_rss, "peak_rss_mib": rss_mib(),
            "replay_mib": sum(getattr(buffer, k).nbytes for k in buffer._ARRAYS) / 2**20}


def main(argv: list[str]) -> int:
    if asks_for_help(argv):
        print(__doc__.strip())
        return 0
    try:
        settings = {**DEFAULTS, **arguments.parse(argv, KEYS)[0]}
    except ConfigError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    transitions, root = settings["transitions"], Path(settings["data_path"])
    if not (root / dataset_name(transitions)).exists():
        print(f"writing {transitions} dog-trot-shaped transitions to {root} ...", file=sys.stderr)
        t = time.perf_counter()
        write_synthetic(root, transitions)
        print(f"  written in {time.perf_counter() - t:.1f} s", file=sys.stderr)
    size = sum(f.stat().st_size for f in (root / dataset_name(transitions) / "data").iterdir()) / 2**20
    fills = ["add_episodes"] + (["add"] if settings["compare_add"] else [])
    print(f"dataset: {transitions} transitions, {OBS_DIM} state features, {N_DIMS} dims, {size:.0f} MiB on disk; "
          f"n_step {settings['n_step']}")
    print(f"{'fill':<13} {'read s':>7} {'fill s':>7} {'total s':>8} {'sample ms':>9} {'peak RSS MiB':>12} "
          f"{'(start)':>8} {'replay MiB':>10}")
    for fill in fills:
        code = (f"import json; from framework.bench.loading import measure; "
                f"print(json.dumps(measure({str(root)!r}, {transitions}, {int(settings['n_step'])}, {fill!r})))")
        out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
        r = json.loads(out.strip().splitlines()[-1])
        print(f"{r['fill']:<13} {r['read_s']:7.1f} {r['fill_s']:7.1f} {r['total_s']:8.1f} {r['sample_ms']:9.2f} "
              f"{r['peak_rss_mib']:12.0f} {r['start_rss_mib']:8.0f} {r['replay_mib']:10.0f}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))

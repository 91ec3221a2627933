"""A run directory and its files (DESIGN section 5); loading many runs into one tidy frame.

    config.yaml    the resolved config
    metrics.csv    one row per evaluation, columns METRIC_COLUMNS
    train.jsonl    periodic training diagnostics, one JSON object per line
    checkpoint.pt  everything needed to resume
    curve.png      the learning curve so far
    machine.json   the machine of each start of the run (fresh, then each resume): its hardware
                   report (framework.hardware), torch, threads, the precision used, the start step
    tb/            TensorBoard events
    .lock          held (flock) by the live run that owns the directory
Every file is replaced atomically (written beside, then renamed), so a killed run never
leaves a half-written one. A run directory belongs to one run: a live run holds its lock,
and a fresh run never writes into a directory that holds results (resume it, or replace it
with overwrite=true).
"""
from __future__ import annotations

import csv
import fcntl
import io
import json
import os
import shutil
import tempfile
from pathlib import Path
from typing import Iterable

from omegaconf import OmegaConf

from framework.errors import ConfigError

METRIC_COLUMNS = ("step", "episodes", "eval_return_mean", "eval_return_std", "eval_return_critic_greedy",
                  "normalised_score", "q_mean", "critic_loss", "actor_loss", "updates_per_s", "env_steps_per_s",
                  "wall_s")
# Columns that measure the machine, not the learning: they differ between identical runs.
TIMING_COLUMNS = ("updates_per_s", "env_steps_per_s", "wall_s")


class RunDir:
    def __init__(self, path: str | os.PathLike):
        self.path = Path(path)
        self.config = self.path / "config.yaml"
        self.metrics = self.path / "metrics.csv"
        self.train_log = self.path / "train.jsonl"
        self.checkpoint = self.path / "checkpoint.pt"
        self.curve = self.path / "curve.png"
        self.machine = self.path / "machine.json"
        self.tensorboard = self.path / "tb"
        self.lock = self.path / ".lock"
        self._lock_fd: int | None = None

    @property
    def files(self) -> tuple[Path, ...]:
        return self.config, self.metrics, self.train_log, self.checkpoint, self.curve, self.machine

    def has_results(self) -> bool:
        return any(p.exists() for p in (self.metrics, self.train_log, self.checkpoint))

    def check_available(self, fresh: bool, overwrite: bool = False, key: str = "out_dir") -> None:
        """What `claim` and a fresh run would refuse, checked without changing anything (the command
        line asks before Hydra writes its .hydra/ folder into the directory): a place that cannot be
        written, a live run's lock and, for a `fresh` run without `overwrite`, an earlier run's results."""
        check_writable(self.path, key)
        if self.lock.exists():
            with open(self.lock, "rb+") as f:
                try:
                    fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
                except BlockingIOError:
                    raise self._in_use(f.read(32)) from None
                fcntl.flock(f, fcntl.LOCK_UN)
        if fresh and not overwrite and self.has_results():
            raise self.holds_results()

    def holds_results(self) -> ConfigError:
        return ConfigError(f"{self.path} holds an earlier run's results; continue it with resume={self.path}, "
                           "or replace them with overwrite=true")

    def _in_use(self, holder: bytes) -> ConfigError:
        pid = holder.decode(errors="replace").strip() or "unknown"
        return ConfigError(f"{self.path} is in use by a live run (pid {pid}); wait for it to end or choose "
                           "another out_dir")

    def claim(self) -> None:
        """Take the directory's lock for this run's lifetime, or refuse with the holder's pid.

        flock is released by the OS when the process dies, so kill -9 leaves no stale lock."""
        try:
            self.path.mkdir(parents=True, exist_ok=True)
            fd = os.open(self.lock, os.O_RDWR | os.O_CREAT, 0o644)
        except OSError as e:
            raise ConfigError(f"out_dir: cannot write to {self.path}: {e.strerror}") from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.read(fd, 32)
            os.close(fd)
            raise self._in_use(holder) from None
        os.ftruncate(fd, 0)
        os.write(fd, str(os.getpid()).encode())
        self._lock_fd = fd
        # Temporaries of a write that a kill -9 interrupted: nobody else can be writing them now.
        for path in self.files:
            for stale in self.path.glob(f".{path.name}.*.tmp"):
                stale.unlink(missing_ok=True)

    def release(self) -> None:
        if self._lock_fd is not None:
            os.close(self._lock_fd)  # closing the descriptor releases the flock
            self._lock_fd = None

    def record_machine(self, entry: dict, fresh: bool) -> None:
        """machine.json: a fresh run starts its list of starts with `entry`; a resume appends it (the
        run may continue on another machine), keeping the earlier entries if the file reads back."""
        starts = []
        if not fresh:
            try:
                starts = json.loads(self.machine.read_text())["starts"]
            except (OSError, ValueError, KeyError, TypeError):
                starts = []  # a run from before machine.json, or a damaged file: its history starts here
        atomic_write_text(self.machine, json.dumps({"starts": [*starts, entry]}, indent=1) + "\n")

    def clear(self) -> None:
        """Remove an earlier run's files (overwrite=true)."""
        for path in self.files:
            path.unlink(missing_ok=True)
        shutil.rmtree(self.tensorboard, ignore_errors=True)


def check_writable(path: Path, key: str) -> None:
    """ConfigError naming `key` unless `path` is, or can be made, a directory this process writes in.

    Probed by creating (and removing) a temporary entry in `path` or its nearest existing ancestor:
    permission bits alone say nothing for root, or for /proc and read-only mounts."""
    path = Path(path).absolute()
    existing = next(p for p in (path, *path.parents) if p.exists())
    if not existing.is_dir():
        raise ConfigError(f"{key}: cannot write to {path}: {existing} is not a directory")
    try:
        os.rmdir(tempfile.mkdtemp(dir=existing, prefix=".write_probe."))
    except OSError as e:
        raise ConfigError(f"{key}: cannot write to {path}: {e.strerror or e}") from None


class WriteFailed(OSError):
    """A result file could not be written (a full disk, a quota, a file-size limit, a vanished
    directory); the earlier version of the file is intact. One line: str() names the file and why."""

    def __str__(self) -> str:
        return self.strerror


def _os_error_in(error: BaseException) -> OSError | None:
    """The OSError behind `error`: itself, or one in its chain (torch.save's zip writer reports a
    failed write as a RuntimeError raised while handling the OSError)."""
    seen = set()
    while error is not None and id(error) not in seen:
        if isinstance(error, OSError):
            return error
        seen.add(id(error))
        error = error.__cause__ or error.__context__
    return None


def atomic_write(path: Path, write) -> None:
    """Call write(file object) on a temporary file beside `path`, fsync, then rename over it.

    A write that fails for want of space (or any OSError) leaves `path` as it was, removes the
    temporary and raises WriteFailed: one line naming the file, not the writer's chained errors."""
    tmp = None
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
        os.fchmod(fd, 0o644)  # mkstemp's 0600 would hide results from other users of a shared machine
        with os.fdopen(fd, "wb") as f:
            write(f)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException as e:
        if tmp is not None:
            Path(tmp).unlink(missing_ok=True)
        cause = _os_error_in(e)
        if cause is None or isinstance(e, WriteFailed):
            raise
        raise WriteFailed(cause.errno, f"cannot write {path}: {cause.strerror or cause}") from None


def atomic_write_text(path: Path, text: str) -> None:
    atomic_write(path, lambda f: f.write(text.encode()))


def write_metrics(path: Path, rows: Iterable[dict]) -> None:
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=METRIC_COLUMNS, lineterminator="\n")
    writer.writeheader()
    writer.writerows(rows)
    atomic_write_text(path, buffer.getvalue())


def write_jsonl(path: Path, rows: Iterable[dict]) -> None:
    atomic_write_text(path, "".join(json.dumps(r) + "\n" for r in rows))


def append_jsonl(path: Path, row: dict) -> None:
    """Append one JSON line (train.jsonl is append-only; a resume truncates it back with write_jsonl)."""
    try:
        with open(path, "a") as f:
            f.write(json.dumps(row) + "\n")
    except OSError as e:
        raise WriteFailed(e.errno, f"cannot write {path}: {e.strerror or e}") from None


def read_jsonl(path: Path) -> list[dict]:
    if not path.exists():
        return []
    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]


def plot_curve(rows: list[dict], path: Path, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    steps = [r["step"] for r in rows]
    mean = [r["eval_return_mean"] for r in rows]
    std = [r["eval_return_std"] for r in rows]
    fig, ax = plt.subplots(figsize=(6, 4))
    ax.plot(steps, mean, marker="o")
    ax.fill_between(steps, [m - s for m, s in zip(mean, std)], [m + s for m, s in zip(mean, std)], alpha=0.25)
    ax.set(xlabel="environment steps", ylabel="evaluation return", title=title)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    atomic_write(path, lambda f: fig.savefig(f, format="png", dpi=100))
    plt.close(fig)


def _flatten(config: dict, prefix: str = "") -> dict:
    flat = {}
    for key, value in config.items():
        if isinstance(value, dict):
            flat.update(_flatten(value, f"{prefix}{key}."))
        else:
            flat[f"{prefix}{key}"] = str(value) if isinstance(value, list) else value
    return flat


def flat_config(cfg) -> dict:
    """key.path -> value of a config, resolved; `out_dir` dropped (it names where a run lives, and
    outside Hydra its default does not resolve). Lists become their text, as in load_runs."""
    container = OmegaConf.to_container(cfg, resolve=False)
    container.pop("out_dir", None)
    return _flatten(OmegaConf.to_container(OmegaConf.create(container), resolve=True))


def config_differences(saved, wanted, may_differ: Iterable[str] = ()) -> dict[str, tuple]:
    """{key: (saved value, wanted value)} for the keys both configs have whose values differ, except
    `may_differ` (keys only one side has, e.g. added to the framework since, are not compared)."""
    a, b = flat_config(saved), flat_config(wanted)
    skip = set(may_differ)
    return {k: (a[k], b[k]) for k in sorted(set(a) & set(b)) if k not in skip and a[k] != b[k]}


def load_runs(paths: Iterable[str | os.PathLike]):
    """One tidy pandas frame: a row per (run, evaluation), config keys as columns, `run` = its dir.

    A path may be a run directory or any directory above run directories.
    """
    import pandas as pd

    from framework.config import with_added_defaults

    frames = []
    for root in paths:
        root = Path(root)
        for metrics in sorted([root / "metrics.csv"] if (root / "metrics.csv").exists() else root.rglob("metrics.csv")):
            run = RunDir(metrics.parent)
            frame = pd.read_csv(metrics)
            # A key the run predates reads as its default, the value the run had in effect.
            config = _flatten(OmegaConf.to_container(with_added_defaults(OmegaConf.load(run.config))))
            for key, value in config.items():
                if key not in frame.columns:
                    frame[key] = value
            frame["run"] = str(run.path)
            frames.append(frame)
    if not frames:
        raise FileNotFoundError(f"no metrics.csv under {[str(p) for p in paths]}")
    return pd.concat(frames, ignore_index=True)

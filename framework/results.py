"""A run directory and its files (DESIGN section 5): its lock, atomic writes, the metrics and logs.

    config.yaml    the resolved config
    metrics.csv    one row per evaluation, columns METRIC_COLUMNS
    train.jsonl    periodic training diagnostics, one JSON object per line
    conditioning.jsonl  an adaptive strategy's selections (step, influence matrix, the chosen C_i)
    checkpoint.pt  everything needed to resume
    curve.png      the learning curve so far
    machine.json   the machine of each start of the run (fresh, then each resume): its hardware
                   report (framework.hardware), torch, threads, the precision used, the start step
    tb/            TensorBoard events
    videos/        evaluation videos, step_<step>.mp4 (video_every, framework/video.py)
    wandb/, wandb_run_id   the W&B run's local files and id (logger=wandb, framework/loggers.py)
    .lock          held (flock) by the live run that owns the directory; it stays when the run ends
                   (free, holding the last holder's pid): unlinking it at release would let a run that
                   opened the old file and one that creates a new one both take "the" lock
Every file is replaced atomically (written beside, then renamed), so a killed run never
leaves a half-written one; the JSON-lines logs are appended, and a resume reads past the torn
end of an append that a kill cut short (`read_jsonl`). A run directory belongs to one run: a live
run holds its lock, and a fresh run never writes into a directory that holds results (resume it,
or replace it with overwrite=true).

A run directory may come from elsewhere (a shared filesystem, a collaborator's tarball), like its
checkpoint: a run reads and writes only its directory's own entries, never through a symbolic
link (`check_no_links`), so a link planted in it can neither feed another file into the run's
history nor take the run's writes outside it.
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

from framework.errors import ConfigError

# The critic's value against the return that followed (framework/value_accuracy.py computes them).
VALUE_COLUMNS = ("eval_q_mean", "eval_return_discounted", "eval_q_bias", "eval_q_abs_error", "eval_q_bias_dim_min",
                 "eval_q_bias_dim_max")

METRIC_COLUMNS = ("step", "episodes", "eval_return_mean", "eval_return_std", "eval_return_critic_greedy",
                  "normalised_score", "q_mean", "critic_loss", "actor_loss", "bins_active", "eval_action_abs",
                  "eval_action_change", *VALUE_COLUMNS, "updates_per_s", "env_steps_per_s", "wall_s")
# Columns that measure the machine, not the learning: they differ between identical runs.
TIMING_COLUMNS = ("updates_per_s", "env_steps_per_s", "wall_s")
# Config keys that change neither what a run computes nor what its checkpoint holds: a run's saved
# config and the job that continues or reuses it may differ in these (and only these).
# What is filmed and where it is logged only records (framework/video.py, framework/loggers.py).
OUTPUT_KEYS = ("video_every", "video.width", "video.height", "video.camera", "video.fps", "logger", "wandb.project",
               "wandb.entity", "wandb.group", "wandb.mode")
RUNTIME_KEYS = ("total_steps", "progress", "device", "threads", "precision_force", "out_dir", "resume", "overwrite",
                *OUTPUT_KEYS)
# Of those, the ones a resume may set (framework.api.resume_config): a longer budget, another machine
# (and on it, bf16 insisted on where it is not native), videos and loggers.
RESUME_OVERRIDABLE = ("total_steps", "progress", "device", "threads", "precision_force", *OUTPUT_KEYS)


class RunDir:
    def __init__(self, path: str | os.PathLike):
        self.path = Path(path)
        self.config = self.path / "config.yaml"
        self.metrics = self.path / "metrics.csv"
        self.train_log = self.path / "train.jsonl"
        self.conditioning_log = self.path / "conditioning.jsonl"  # an adaptive strategy's selections
        self.checkpoint = self.path / "checkpoint.pt"
        self.curve = self.path / "curve.png"
        self.machine = self.path / "machine.json"
        self.tensorboard = self.path / "tb"
        self.videos = self.path / "videos"
        self.wandb_id = self.path / "wandb_run_id"
        self.wandb = self.path / "wandb"  # W&B's own folder (wandb.init(dir=<run dir>))
        self.hydra = self.path / ".hydra"  # Hydra's record of the command, where the run directory is Hydra's
        self.lock = self.path / ".lock"
        self._lock_fd: int | None = None

    @property
    def files(self) -> tuple[Path, ...]:
        return (self.config, self.metrics, self.train_log, self.conditioning_log, self.checkpoint, self.curve,
                self.machine, self.wandb_id)

    @property
    def entries(self) -> tuple[Path, ...]:
        """Everything in the directory that a run reads or writes."""
        return (*self.files, self.tensorboard, self.videos, self.wandb, self.hydra, self.lock)

    def check_no_links(self, key: str = "out_dir") -> None:
        """ConfigError, one line naming the entry, if an entry a run reads or writes is a symbolic link,
        or anything inside tb/ or videos/ (which the run fills itself) is one. Refused rather than
        replaced: the run never changes a directory it was not meant to write. Inside wandb/, W&B
        makes links of its own (latest-run, debug.log), which it replaces rather than follows."""
        inside = (Path(root) / name for folder in (self.tensorboard, self.videos) if folder.is_dir()
                  for root, folders, files in os.walk(folder) for name in (*folders, *files))
        for entry in (*self.entries, *inside):
            if entry.is_symlink():
                raise ConfigError(f"{key}: {entry} is a symbolic link (to {os.readlink(entry)}); a run reads and "
                                  "writes only its own directory's files, never through a link: replace the link "
                                  "with a copy of what it points to, or remove it")

    def has_results(self) -> bool:
        return any(p.exists() for p in (self.metrics, self.train_log, self.checkpoint))

    def check_available(self, fresh: bool, overwrite: bool = False, key: str = "out_dir") -> None:
        """What `claim` and a fresh run would refuse, checked without changing anything (the command
        line asks before Hydra writes its .hydra/ folder into the directory): a place that cannot be
        written, a link among its entries, a live run's lock and, for a `fresh` run without `overwrite`, an
        earlier run's results."""
        check_writable(self.path, key)
        self.check_no_links(key)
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
        self.check_no_links()  # before the lock is opened (and truncated): .lock is an entry too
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
        shutil.rmtree(self.videos, ignore_errors=True)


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
    """`atomic_write` of a text (UTF-8)."""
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


def read_jsonl(path: Path, through_step: int | None = None) -> list[dict]:
    """The rows of JSON-lines file `path` (none if there is none); with `through_step` (a resume
    truncating the log back to its checkpoint), only the rows at or before that step.

    The logs are appended a line at a time, so a kill or a full disk can leave a torn line; lines
    are written in step order, so such a line lies past every row written before it. A line that
    does not read as a row is dropped where no row kept follows it (it is the torn end, or past the
    checkpoint like the rows after it), and is a ConfigError naming the file and line where one does
    (the history the run keeps is damaged)."""
    if not path.exists():
        return []
    rows, unreadable = [], None
    for number, line in enumerate(path.read_text().splitlines(), 1):
        if not line.strip():
            continue
        try:
            row = json.loads(line)
        except ValueError:
            row = None
        step = row.get("step") if isinstance(row, dict) else None
        if not isinstance(step, int) or isinstance(step, bool):
            unreadable = unreadable or number
            continue
        if through_step is not None and step > through_step:
            continue
        if unreadable is not None:
            raise ConfigError(f"{path}:{unreadable}: not a JSON row with a step, before the row of step {step} "
                              f"(line {number}); repair or remove that line")
        rows.append(row)
    return rows

"""Where a study lives: an Optuna journal file (one machine) or PostgreSQL (many), with a heartbeat
and a lock.

Heartbeat: a worker records one for its running trial every `heartbeat` seconds; a running trial
without one for 3x that is stale: `optuna.storages.fail_stale_trials` marks it failed and
`RetryHeartbeatStaleTrialCallback(max_retry=1)` queues it once more. RDBStorage has this
built in; the journal storage gets it here (`HeartbeatJournalStorage`), the heartbeat stored as a
trial system attribute.

Lock: the few steps that must not interleave between workers (creating the study and queueing
its grid, popping the next trial, failing stale ones) run under one lock per study: an flock on a
file beside the journal, or a PostgreSQL advisory lock (works across machines).
"""
from __future__ import annotations

import fcntl
import threading
import time
import warnings
import zlib
from contextlib import contextmanager
from pathlib import Path

import optuna
from optuna.storages import JournalStorage, RDBStorage, RetryHeartbeatStaleTrialCallback
from optuna.storages._heartbeat import BaseHeartbeat  # optuna's own heartbeat interface (no public name)
from optuna.storages.journal import JournalFileBackend
from optuna.trial import TrialState

from framework.api import ConfigError

# Heartbeats outside Study.optimize, fail_stale_trials and the retry callback are what studies are built on.
warnings.filterwarnings("ignore", category=optuna.exceptions.ExperimentalWarning)
warnings.filterwarnings("ignore", message="Heartbeat of storage is supposed to be used with Study.optimize")

JOURNAL = "journal.log"
GRACE = 3  # heartbeats a running trial may miss before it is stale
POSTGRES_SCHEMES = ("postgresql://", "postgresql+psycopg://")


class HeartbeatJournalStorage(JournalStorage, BaseHeartbeat):
    def __init__(self, path: Path, interval: int):
        super().__init__(JournalFileBackend(str(path)))
        self._interval = interval
        self._retry = RetryHeartbeatStaleTrialCallback(max_retry=1)

    def record_heartbeat(self, trial_id: int) -> None:
        self.set_trial_system_attr(trial_id, "heartbeat", time.time())

    def _get_stale_trial_ids(self, study_id: int) -> list[int]:
        now = time.time()
        return [t._trial_id for t in self.get_all_trials(study_id, deepcopy=False, states=(TrialState.RUNNING,))
                if now - t.system_attrs.get("heartbeat", t.datetime_start.timestamp()) > GRACE * self._interval]

    def get_heartbeat_interval(self) -> int:
        return self._interval

    def get_heartbeat_stale_trial_callback(self):
        return self._retry


def redact(url: str) -> str:
    """The URL without its password, for messages."""
    head, sep, tail = url.partition("@")
    if not sep or ":" not in head.split("//", 1)[-1]:
        return url
    scheme, _, user = head.partition("//")
    return f"{scheme}//{user.split(':', 1)[0]}:***@{tail}"


def _postgres_conninfo(url: str) -> str:
    """The libpq URL (postgresql://...), checked for form and reachability: ConfigError (one line) if not."""
    import psycopg
    from sqlalchemy.engine import make_url

    conninfo = "postgresql://" + url.split("://", 1)[1]
    try:
        parsed = make_url(conninfo)
        parsed.port  # noqa: B018  (parsing the port is what checks it)
        if not parsed.host and not parsed.query.get("host"):
            raise ValueError("no host")
    except (ValueError, TypeError) as e:
        raise ConfigError(f"storage: malformed URL {redact(url)}: {e}; expected "
                          "postgresql://user[:password]@host[:port]/database") from None
    try:
        psycopg.connect(conninfo, connect_timeout=5).close()
    except psycopg.Error as e:
        lines = [line for line in str(e).strip().splitlines() if line.strip()]
        raise ConfigError(f"storage: cannot connect to {redact(url)}: {lines[-1] if lines else type(e).__name__}") from None
    return conninfo


class FileLock:
    def __init__(self, path: Path):
        self.path = path

    @contextmanager
    def held(self):
        with open(self.path, "a") as f:
            fcntl.flock(f, fcntl.LOCK_EX)
            try:
                yield
            finally:
                fcntl.flock(f, fcntl.LOCK_UN)


class AdvisoryLock:
    """A PostgreSQL session advisory lock keyed by the study's name, on a connection of its own."""

    def __init__(self, conninfo: str, name: str):
        import psycopg

        self.connection = psycopg.connect(conninfo, autocommit=True)
        self.key = zlib.crc32(name.encode())
        self._thread_lock = threading.Lock()

    @contextmanager
    def held(self):
        with self._thread_lock:
            self.connection.execute("SELECT pg_advisory_lock(%s)", (self.key,))
            try:
                yield
            finally:
                self.connection.execute("SELECT pg_advisory_unlock(%s)", (self.key,))


def check_url(url: str | None) -> None:
    if url is not None and not url.startswith(POSTGRES_SCHEMES):
        raise ConfigError(f"storage must be a postgresql:// URL (or left out: a journal file in the study "
                          f"directory), got '{redact(url)}'")


def open_storage(url: str | None, study_dir: Path, name: str, heartbeat: int):
    """(optuna storage, lock) for a study: the journal in `study_dir`, or PostgreSQL at `url`."""
    check_url(url)
    if url is None:
        study_dir.mkdir(parents=True, exist_ok=True)
        return HeartbeatJournalStorage(study_dir / JOURNAL, heartbeat), FileLock(study_dir / ".study.lock")
    conninfo = _postgres_conninfo(url)
    lock = AdvisoryLock(conninfo, name)
    with lock.held():  # the first RDBStorage on a fresh database creates its tables: one at a time
        storage = RDBStorage("postgresql+psycopg://" + url.split("://", 1)[1], heartbeat_interval=heartbeat,
                             grace_period=GRACE * heartbeat,
                             heartbeat_stale_trial_callback=RetryHeartbeatStaleTrialCallback(max_retry=1))
    return storage, lock


class Heartbeat:
    """Records the running trial's heartbeat every `interval` seconds on a thread, until stopped."""

    def __init__(self, storage, trial_id: int, interval: int):
        self._stop = threading.Event()
        storage.record_heartbeat(trial_id)
        self._thread = threading.Thread(target=self._beat, args=(storage, trial_id, interval), daemon=True)
        self._thread.start()

    def _beat(self, storage, trial_id: int, interval: int) -> None:
        while not self._stop.wait(interval):
            try:
                storage.record_heartbeat(trial_id)
            except optuna.exceptions.UpdateFinishedTrialError:
                return  # another worker judged it stale and failed it; the trial's end will say so

    def stop(self) -> None:
        self._stop.set()
        self._thread.join()

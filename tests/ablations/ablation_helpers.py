"""Helpers for the ablations tests: tiny study files, the command line, waiting."""
import os
import subprocess
import sys
import time
from pathlib import Path

import yaml

from tests.helpers import CommandServer

ROOT = Path(__file__).resolve().parents[2]
# A tiny real run on cartpole: a few seconds (the same settings as tests/test_train.py's).
TINY = ["env.action_repeat=8", "critic.ensemble=2", "critic.hidden=32", "batch_size=32", "warmup_steps=100",
        "total_steps=250", "eval_every=125", "eval_episodes=1"]


def write_study(path: Path, space, seeds: int = 1, **keys) -> Path:
    """A study YAML: DAC-AC on cartpole_swingup with TINY budgets and the given space; `keys` adds or replaces keys."""
    data = {"description": "a test study", "env": "cartpole_swingup", "base": ["algo=dac_ac", *TINY],
            "sampler": "grid", "seeds": seeds, "space": space, **keys}
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def _environment() -> dict[str, str]:
    return {**os.environ, "PYTHONPATH": str(ROOT), "MUJOCO_GL": "disable"}


def cli(*args, timeout=300) -> subprocess.CompletedProcess:
    """`python -m ablations <args>`, finished (a child of tests/command_server.py)."""
    return CommandServer.run("ablations", args, ROOT, _environment(), timeout)


def start(*args, log: Path) -> subprocess.Popen:
    """`python -m ablations <args>`, running, its output going to `log`."""
    with open(log, "w") as out:
        return subprocess.Popen([sys.executable, "-m", "ablations", *args], cwd=ROOT, env=_environment(),
                                stdout=out, stderr=subprocess.STDOUT)


def wait_for(condition, timeout: float, what: str, step: float = 0.05):
    deadline = time.time() + timeout
    while time.time() < deadline:
        value = condition()
        if value:
            return value
        time.sleep(step)
    raise AssertionError(f"timed out after {timeout} s waiting for {what}")


def processes_mentioning(marker: str) -> dict[int, tuple[bytes, bytes]]:
    """pid -> (cmdline, environ) of every process whose command line contains `marker`."""
    found = {}
    for proc in Path("/proc").iterdir():
        if not proc.name.isdigit():
            continue
        try:
            cmdline = (proc / "cmdline").read_bytes()
            if marker.encode() in cmdline:
                found[int(proc.name)] = (cmdline, (proc / "environ").read_bytes())
        except OSError:  # ended meanwhile, or not ours to read
            continue
    return found


def files_holding(directory: Path, spellings: list[str]) -> list[str]:
    return [str(p) for p in directory.rglob("*") if p.is_file()
            and any(s.encode() in p.read_bytes() for s in spellings)]


def forked_from_a_worker(pid: int) -> bool:
    """Whether `pid`'s parent is itself a worker: a child a worker forks shows the worker's command
    line until it execs (a subprocess started on a loaded machine can be caught in that window)."""
    try:
        ppid = int((Path("/proc") / str(pid) / "stat").read_text().rsplit(")", 1)[1].split()[1])
        return b"--worker" in (Path("/proc") / str(ppid) / "cmdline").read_bytes()
    except (OSError, IndexError, ValueError):  # ended meanwhile
        return False


def workers_while_running(parent: subprocess.Popen, marker: str) -> dict[int, tuple[bytes, bytes]]:
    """pid -> (cmdline, environ) of every worker process (`--worker`) whose command line holds `marker`,
    seen while `parent` ran (not a worker's own forked child); returns once it has ended (killed if
    the watch is interrupted)."""
    workers = {}
    try:
        while parent.poll() is None:
            workers |= {pid: seen for pid, seen in processes_mentioning(marker).items()
                        if b"--worker" in seen[0] and pid not in workers and not forked_from_a_worker(pid)}
            time.sleep(0.05)
    finally:
        if parent.poll() is None:
            parent.kill()
        parent.wait()
    return workers

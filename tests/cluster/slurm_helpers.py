"""Helpers for the tests on the SLURM test cluster: its script, its partition, job states."""
import os
import signal
import subprocess
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
SCRIPT = ROOT / ".ci" / "slurm_cluster.sh"
PARTITION = "debug"  # the script's one partition


def job_field(job_id: str, field: str) -> str:
    """One field of `scontrol show job` (JobState, Restarts, ExitCode, ...)."""
    text = subprocess.run(["scontrol", "show", "job", job_id], capture_output=True, text=True).stdout
    return next((word.split("=", 1)[1] for word in text.split() if word.startswith(f"{field}=")), "")


def wait_until_gone(job_ids, timeout: float) -> None:
    """Until no job of `job_ids` is queued or running."""
    began = time.monotonic()
    while subprocess.run(["squeue", "-h", "-j", ",".join(job_ids)], capture_output=True, text=True).stdout.strip():
        assert time.monotonic() - began < timeout, f"jobs {job_ids} still queued or running after {timeout} s"
        time.sleep(0.2)


def kill_job_processes(job_id: str) -> None:
    """SIGKILL every process of a running job on this node, as when its node or process dies: no
    signal handler runs and nothing is checkpointed (scancel --signal=KILL cancels with SIGTERM first)."""
    raw = subprocess.run(["squeue", "-h", "-j", job_id, "-o", "%A"], capture_output=True, text=True).stdout.split()
    listed = subprocess.run(["scontrol", "listpids", raw[0]], capture_output=True, text=True, check=True).stdout
    for line in listed.splitlines()[1:]:
        os.kill(int(line.split()[0]), signal.SIGKILL)

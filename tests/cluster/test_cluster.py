"""The test cluster itself: it accepts a batch job and runs it within seconds, and its script is
idempotent (a second start finds it up)."""
import subprocess

from slurm_helpers import SCRIPT, job_field, wait_until_gone


def test_a_batch_job_runs_within_seconds(slurm_cluster, tmp_path):
    out = tmp_path / "job.out"
    job = subprocess.run(["sbatch", "--parsable", f"--partition={slurm_cluster.partition}", f"--output={out}",
                          "--wrap", "echo ran on $SLURM_JOB_PARTITION"], capture_output=True, text=True, check=True)
    job_id = job.stdout.strip().split(";")[0]
    wait_until_gone([job_id], timeout=30)
    assert (job_field(job_id, "JobState"), job_field(job_id, "ExitCode")) == ("COMPLETED", "0:0")
    assert out.read_text().strip() == f"ran on {slurm_cluster.partition}"


def test_start_again_finds_it_up(slurm_cluster):
    again = subprocess.run([str(SCRIPT), "start"], capture_output=True, text=True, timeout=60)
    assert again.returncode == 0 and "already up" in again.stdout
    assert subprocess.run([str(SCRIPT), "status"], capture_output=True).returncode == 0

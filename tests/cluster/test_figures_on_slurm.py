"""Figures through SLURM (`--launcher slurm`) on the test cluster: a cut-down Figure 2 submits its
runs as one array, draws the figure from their run directories, and submits nothing when rerun; a
run stopped by SIGUSR1 (`scancel --signal`) or requeued (`scontrol requeue`) resumes in its
requeued job; a job cancelled before its run ends is reported with its id and log, and the rerun
resumes the run; bad launcher input is one line before anything is submitted."""
import re
import subprocess
import threading
import time

import pandas as pd
import pytest

from framework.errors import ConfigError
from framework.train import Trainer
from paper_figures import common, fig2_online
from slurm_helpers import job_field
from tests.helpers import make_cfg
from tests.paper_figures.runs import TINY, TINY_ENV_STEPS

ALGOS = ("decqn", "dac_ac")


def launcher_args(cluster):
    return ["--launcher", "slurm", "--partition", cluster.partition, "--sbatch=--time=10"]


def launcher(cluster, *sbatch):
    return common.Launcher("slurm", cluster.partition, ("--time=10", *sbatch))


@pytest.fixture
def cut_down_figure2(monkeypatch):
    """Figure 2 at smoke scale with TINY budgets, one seed and two algorithms."""
    monkeypatch.setitem(common.BUDGETS, "smoke", TINY)
    monkeypatch.setitem(common.SEEDS, "smoke", 1)
    for algo in set(common.ALGORITHMS) - set(ALGOS):
        monkeypatch.delitem(common.ALGORITHMS, algo)


def submitted_jobs(root):
    """The array tasks whose logs are under `root` (<run set>/slurm/figure_<array>_<task>.log)."""
    return sorted(p.stem.removeprefix("figure_") for p in root.rglob("slurm/figure_*.log"))


def job_log(root, job_id):
    return next(root.rglob(f"slurm/figure_{job_id}.log")).read_text()


def test_figure2_through_slurm_submits_an_array_and_nothing_when_rerun(slurm_cluster, cut_down_figure2, tmp_path,
                                                                       capsys):
    root, out = tmp_path / "runs", tmp_path / "out"
    argv = ["--tasks", "cartpole_swingup", "--run-root", str(root), "--out", str(out), *launcher_args(slurm_cluster)]
    began = time.monotonic()
    assert fig2_online.main(argv) == 0
    print(f"\nfigure 2 through SLURM: {time.monotonic() - began:.1f} s")
    jobs = submitted_jobs(root)
    assert len(jobs) == 2 and len({j.split("_")[0] for j in jobs}) == 1, jobs  # one array of two tasks
    frame = pd.read_csv(out / "fig2_online.csv")
    assert set(frame["algorithm"]) == {common.ALGORITHMS[a] for a in ALGOS}
    assert sorted(frame["env_steps"].unique()) == TINY_ENV_STEPS
    for job in jobs:
        assert job_field(job, "JobState") == "COMPLETED"
    capsys.readouterr()
    assert fig2_online.main(argv) == 0
    assert submitted_jobs(root) == jobs and "submitted" not in capsys.readouterr().err


def _cut_step(log: str) -> int:
    return int(re.search(r"stopped by SIG\w+ at step (\d+)", log).group(1))


def test_a_signalled_or_requeued_job_resumes_its_run_in_the_requeued_job(slurm_cluster, tmp_path):
    overrides = ["algo=decqn", "env=cartpole_swingup", "seed=0",
                 *[o for o in TINY if not o.startswith("total_steps")], "total_steps=500", "checkpoint_every=125"]
    jobs = [common.Job(tmp_path / "runs" / name, overrides) for name in ("usr1", "requeue")]
    launch = threading.Thread(target=common.ensure_runs, args=(jobs, launcher(slurm_cluster)))
    began = time.monotonic()
    launch.start()
    deadline = time.monotonic() + 120
    while not all((job.run_dir / "checkpoint.pt").exists() for job in jobs):
        assert time.monotonic() < deadline and launch.is_alive(), "the runs did not reach their first checkpoint"
        time.sleep(0.1)
    array = submitted_jobs(tmp_path / "runs")[0].split("_")[0]
    usr1, requeue = f"{array}_0", f"{array}_1"
    subprocess.run(["scancel", "--batch", "--signal=USR1", usr1], check=True)  # the time-limit warning: the
    # job requeues itself
    subprocess.run(["scontrol", "requeue", requeue], check=True)    # SLURM sends SIGTERM and requeues it
    twin = tmp_path / "twin"  # the uninterrupted run, trained while the requeued jobs wait to start again
    Trainer(make_cfg(*overrides), twin).train()
    launch.join(timeout=240)
    assert not launch.is_alive(), "the requeued jobs did not finish"
    print(f"\ntwo runs, one signalled and one requeued, finished in {time.monotonic() - began:.1f} s")
    expected = pd.read_csv(twin / "metrics.csv").drop(columns=["updates_per_s", "env_steps_per_s", "wall_s"])
    for job, task in zip(jobs, (usr1, requeue)):
        assert job_field(task, "Restarts") == "1" and job_field(task, "JobState") == "COMPLETED"
        log = job_log(tmp_path / "runs", task)
        cut = _cut_step(log)
        assert f"resuming at step {cut}" in log
        got = pd.read_csv(job.run_dir / "metrics.csv").drop(columns=["updates_per_s", "env_steps_per_s", "wall_s"])
        assert got["step"].tolist() == expected["step"].tolist()
        before = got["step"] <= cut  # identical up to the cut; after it too where the cut fell on an episode end
        pd.testing.assert_frame_equal(got[before], expected[before])
        print(f"{job.run_dir.name}: cut at step {cut} ({'an episode end' if cut % 125 == 0 else 'mid-episode'}), "
              f"rows after it identical: {got[~before].equals(expected[~before])}")


def test_a_job_cancelled_mid_run_is_reported_and_its_run_resumed_on_rerun(slurm_cluster, tmp_path):
    overrides = ["algo=decqn", "env=cartpole_swingup", "seed=0",
                 *[o for o in TINY if not o.startswith("total_steps")], "total_steps=1000", "checkpoint_every=125"]
    job = common.Job(tmp_path / "runs" / "cancelled", overrides)
    failure = []

    def launch():
        try:
            common.ensure_runs([job], launcher(slurm_cluster))
        except common.JobsFailed as e:
            failure.append(str(e))

    thread = threading.Thread(target=launch)
    thread.start()
    deadline = time.monotonic() + 120
    while not (job.run_dir / "checkpoint.pt").exists():
        assert time.monotonic() < deadline and thread.is_alive(), "the run did not reach its first checkpoint"
        time.sleep(0.1)
    task = submitted_jobs(tmp_path / "runs")[0]
    subprocess.run(["scancel", task], check=True)
    thread.join(timeout=120)
    assert not thread.is_alive(), "the launch still waits on a cancelled job"
    assert failure and f"job {task} ended CANCELLED" in failure[0], failure
    assert f"log {tmp_path / 'runs' / 'slurm' / f'figure_{task}.log'}" in failure[0]
    assert common.run_state(job.run_dir, make_cfg(*overrides)) == "unfinished"
    common.ensure_runs([job], launcher(slurm_cluster))  # the rerun resumes it in a new job
    rerun = [t for t in submitted_jobs(tmp_path / "runs") if t != task]
    assert len(rerun) == 1 and "resuming at step" in job_log(tmp_path / "runs", rerun[0])
    assert common.run_state(job.run_dir, make_cfg(*overrides)) == "finished"


def test_bad_launcher_input_is_one_line_before_any_job(slurm_cluster, tmp_path, monkeypatch):
    job = [common.Job(tmp_path / "a", ["algo=decqn", "env=cartpole_swingup", *TINY])]
    with pytest.raises(ConfigError, match="partition=nope: SLURM has no such partition; it has debug"):
        common.ensure_runs(job, common.Launcher("slurm", "nope"))
    with pytest.raises(ConfigError, match="sbatch refused the jobs: allocation failure"):
        common.ensure_runs(job, launcher(slurm_cluster, "--mem=100000G"))
    with pytest.raises(ConfigError, match="--launcher must be one of local, slurm, got submitit_slurm"):
        common.ensure_runs(job, common.Launcher("submitit_slurm"))
    monkeypatch.setenv("PATH", "/nonexistent")
    with pytest.raises(ConfigError, match="sbatch is not on PATH"):
        common.ensure_runs(job, common.Launcher("slurm"))
    assert not (tmp_path / "a").exists()

"""Figures through SLURM (hydra-submitit-launcher) on the test cluster: a cut-down Figure 2 submits
its runs as one array, draws the figure from their run directories, and submits nothing when rerun;
a run stopped by SIGUSR1 (`scancel --signal`) or requeued (`scontrol requeue`) resumes in its
requeued job; bad launcher input is one line before anything is submitted."""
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

pytest.importorskip("hydra_plugins.hydra_submitit_launcher", reason="the cluster extra: pip install -e .[cluster]")

ALGOS = ("decqn", "dac_ac")


def launcher_args(cluster):
    return ["--launcher", "submitit_slurm", "--launcher-arg", f"hydra.launcher.partition={cluster.partition}",
            "--launcher-arg", "hydra.launcher.timeout_min=10"]


@pytest.fixture
def cut_down_figure2(monkeypatch):
    """Figure 2 at smoke scale with TINY budgets, one seed and two algorithms."""
    monkeypatch.setitem(common.BUDGETS, "smoke", TINY)
    monkeypatch.setitem(common.SEEDS, "smoke", 1)
    for algo in set(common.ALGORITHMS) - set(ALGOS):
        monkeypatch.delitem(common.ALGORITHMS, algo)


def submitted_jobs(root):
    """The array tasks submitit made folders for under `root` (<sweep dir>/.submitit/<array>_<task>)."""
    return sorted(p.name for folder in root.rglob(".submitit") for p in folder.iterdir() if "_" in p.name and p.is_dir())


def job_log(root, job_id):
    return next(root.rglob(f".submitit/{job_id}/*_log.err")).read_text()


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
    assert submitted_jobs(root) == jobs and "launching" not in capsys.readouterr().err


def _cut_step(log: str) -> int:
    return int(re.search(r"stopped by SIG\w+ at step (\d+)", log).group(1))


def test_a_signalled_or_requeued_job_resumes_its_run_in_the_requeued_job(slurm_cluster, tmp_path):
    overrides = ["algo=decqn", "env=cartpole_swingup", "seed=0",
                 *[o for o in TINY if not o.startswith("total_steps")], "total_steps=1000", "checkpoint_every=125"]
    jobs = [common.Job(tmp_path / "runs" / name, overrides) for name in ("usr1", "requeue")]
    launch = threading.Thread(target=common.ensure_runs,
                              args=(jobs, "submitit_slurm", launcher_args(slurm_cluster)[3::2]))
    began = time.monotonic()
    launch.start()
    deadline = time.monotonic() + 120
    while not all((job.run_dir / "checkpoint.pt").exists() for job in jobs):
        assert time.monotonic() < deadline and launch.is_alive(), "the runs did not reach their first checkpoint"
        time.sleep(0.1)
    array = submitted_jobs(tmp_path / "runs")[0].split("_")[0]
    usr1, requeue = f"{array}_0", f"{array}_1"
    subprocess.run(["scancel", "--signal=USR1", usr1], check=True)  # the time-limit warning: the job requeues itself
    subprocess.run(["scontrol", "requeue", requeue], check=True)    # SLURM sends SIGTERM and requeues it
    launch.join(timeout=240)
    assert not launch.is_alive(), "the requeued jobs did not finish"
    print(f"\ntwo runs, one signalled and one requeued, finished in {time.monotonic() - began:.1f} s")
    twin = tmp_path / "twin"
    Trainer(make_cfg(*overrides), twin).train()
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


def test_bad_launcher_input_is_one_line_before_any_job(slurm_cluster, tmp_path, monkeypatch):
    job = [common.Job(tmp_path / "a", ["algo=decqn", "env=cartpole_swingup", *TINY])]
    with pytest.raises(ConfigError, match="partition=nope: SLURM has no such partition; it has debug"):
        common.ensure_runs(job, "submitit_slurm", ["hydra.launcher.partition=nope"])
    with pytest.raises(ConfigError, match="--launcher submitit_slurm: .*partitionn"):
        common.ensure_runs(job, "submitit_slurm", ["hydra.launcher.partitionn=debug"])
    with pytest.raises(ConfigError, match="the jobs were not submitted: Memory specification can not be satisfied"):
        common.ensure_runs(job, "submitit_slurm", [f"hydra.launcher.partition={slurm_cluster.partition}",
                                                   "hydra.launcher.mem_gb=100000"])
    monkeypatch.setenv("PATH", "/nonexistent")
    with pytest.raises(ConfigError, match="sbatch is not on PATH"):
        common.ensure_runs(job, "submitit_slurm", [])
    assert not (tmp_path / "a").exists()

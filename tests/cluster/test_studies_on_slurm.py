"""Studies through SLURM on the test cluster: `launcher=slurm workers=2` submits two worker jobs
(one array) on one storage (the journal file, and PostgreSQL), and one job is stopped mid-trial.
scancel (SIGTERM, as preemption sends) checkpoints the run: its trial ends as preempted, its point
is queued at once and the other worker resumes the run. SIGKILL leaves no checkpoint and no
heartbeat: the trial is failed as stale and retried once. Either way every grid point completes
exactly once."""
import time
import uuid

import optuna
import pandas as pd
from optuna.trial import TrialState

from ablations.storage import JOURNAL, HeartbeatJournalStorage
from slurm_helpers import job_field, kill_job_processes
from tests.ablations.ablation_helpers import (TINY, cli, files_holding, start, wait_for, workers_while_running,
                                              write_study)

POINTS = [1, 2, 4, 8]  # two trials a job: time enough for the watch to catch one of them mid-trial


def _load(storage_factory, name):
    try:
        return optuna.load_study(study_name=name, storage=storage_factory())
    except (KeyError, FileNotFoundError):  # not created yet
        return None


def _cancel_one_worker_job(cluster, tmp_path, extra_args, storage_factory, name, kill=False):
    import subprocess

    # 500 steps: the job is stopped after the run's first evaluation (step 125), well before its end
    base = ["algo=dac_ac", *[o for o in TINY if not o.startswith("total_steps")], "total_steps=500"]
    study_file = write_study(tmp_path / "w.yaml", {"actor_freq": POINTS}, seeds=1, base=base)
    args = [f"study={study_file}", f"out_dir={tmp_path / 'study'}", f"name={name}", "heartbeat=1", "threads=1",
            "launcher=slurm", "workers=2", f"partition={cluster.partition}", *extra_args]
    began = time.monotonic()
    parent = start(*args, log=tmp_path / "parent.log")

    def a_job_mid_trial():  # a worker job whose run is past its first evaluation (its signal handlers are set)
        study = _load(storage_factory, name)
        running = study.get_trials(states=(TrialState.RUNNING,)) if study else []
        return next(((t.number, t.user_attrs["slurm_job"]) for t in running
                     if "slurm_job" in t.user_attrs and "seed_0" in t.user_attrs
                     and (tmp_path / "study" / t.user_attrs["seed_0"]["run_dir"] / "metrics.csv").is_file()), None)

    try:
        killed, job = wait_for(a_job_mid_trial, 120, "a worker job inside a trial's run")
        if kill:
            kill_job_processes(job)
        else:
            subprocess.run(["scancel", job], check=True)
        assert parent.wait(timeout=300) == 0, (tmp_path / "parent.log").read_text()[-3000:]
    finally:
        if parent.poll() is None:
            parent.kill()
            parent.wait()
    log = (tmp_path / "parent.log").read_text()
    ended = "FAILED" if kill else "CANCELLED"
    assert f"worker job {job} ended {ended}" in log
    assert job_field(job, "JobState") == ended
    trials = pd.read_csv(tmp_path / "study" / "trials.csv").drop_duplicates("trial").set_index("trial")
    complete = trials[trials["state"] == "COMPLETE"]
    counts = complete["actor_freq"].value_counts().to_dict()
    print(f"\n{name}: {time.monotonic() - began:.1f} s; points complete {len(counts)}/{len(POINTS)}, duplicated "
          f"{sum(n - 1 for n in counts.values())}, lost {len(POINTS) - len(counts)}; trials "
          f"{trials[['actor_freq', 'state', 'retry_of', 'retried_by']].to_dict('index')}")
    assert counts == {p: 1 for p in POINTS}
    reason = "worker lost" if kill else "preempted: stopped by SIGTERM"
    assert trials.loc[killed, "state"] == "FAIL" and trials.loc[killed, "reason"].startswith(reason)
    retry = int(trials.loc[killed, "retried_by"])
    if not kill:  # the run went on from its checkpoint, in the other worker's job
        logs = "".join(path.read_text() for path in (tmp_path / "study" / "slurm").glob("*.log"))
        assert "resuming at step" in logs
    assert trials.loc[retry, "state"] == "COMPLETE" and trials.loc[retry, "actor_freq"] == trials.loc[killed, "actor_freq"]
    assert len(trials) == len(POINTS) + 1  # every point and one retry: nothing else ran


def test_journal_two_worker_jobs_one_cancelled_mid_trial_its_run_resumed(slurm_cluster, tmp_path):
    _cancel_one_worker_job(slurm_cluster, tmp_path, [],
                           lambda: HeartbeatJournalStorage(tmp_path / "study" / JOURNAL, 1), "slurm_journal")


def test_postgresql_two_worker_jobs_one_killed_mid_trial_its_trial_retried(slurm_cluster, tmp_path, postgres_url):
    name = f"slurm_pg_{uuid.uuid4().hex[:8]}"
    url = "postgresql+psycopg://" + postgres_url.split("://", 1)[1]
    _cancel_one_worker_job(slurm_cluster, tmp_path, [f"storage={postgres_url}"],
                           lambda: optuna.storages.RDBStorage(url), name, kill=True)


def test_bad_slurm_input_is_one_line_before_any_job(slurm_cluster, tmp_path):
    study_file = write_study(tmp_path / "w.yaml", {"actor_freq": [1]}, seeds=1)
    base = [f"study={study_file}", f"out_dir={tmp_path / 'study'}", "launcher=slurm"]
    for args, message in [(["partition=nope"], "partition=nope: SLURM has no such partition"),
                          (["launcher=pbs"], "launcher must be one of local, slurm"),
                          (["sbatch=--mem=100000G"], "sbatch refused the jobs: allocation failure")]:
        result = cli(*base, *args)
        assert result.returncode == 2 and message in result.stderr, result.stderr
        assert len(result.stderr.strip().splitlines()) == 1


def test_postgresql_password_in_no_job_script_command_line_or_file_and_a_rerun_submits_nothing(
        slurm_cluster, tmp_path, postgres_password_user):
    import re
    import subprocess

    user = postgres_password_user
    study_file = write_study(tmp_path / "w.yaml", {"actor_freq": [1, 2]}, seeds=1)
    out_dir = tmp_path / "study"
    args = [f"study={study_file}", f"out_dir={out_dir}", f"name=slurm_pw_{uuid.uuid4().hex[:8]}", "heartbeat=1",
            "threads=1", "launcher=slurm", "workers=2", f"partition={slurm_cluster.partition}"]
    parent = start(*args, f"storage={user.url_with_password}", log=tmp_path / "parent.log")
    workers = workers_while_running(parent, str(out_dir))  # the jobs run on this node: their processes show here
    log = (tmp_path / "parent.log").read_text()
    assert parent.returncode == 0, log[-3000:]
    array = re.search(r"submitted 2 worker jobs \(of workers=2\): 2 trials remain as array (\d+)", log).group(1)
    scripts = [subprocess.run(["scontrol", "write", "batch_script", f"{array}_{task}", "-"], capture_output=True,
                              text=True, check=True).stdout for task in (0, 1)]
    assert all(f"storage={user.url}" in script for script in scripts), scripts
    assert not any(s in script for s in user.spellings() for script in scripts)
    assert workers and not any(s.encode() in cmdline for s in user.spellings() for cmdline, _ in workers.values())
    assert sorted(pd.read_csv(out_dir / "trials.csv")["state"]) == ["COMPLETE", "COMPLETE"]
    assert files_holding(out_dir, user.spellings()) == []  # trials.csv, study.yaml, the jobs' logs, the runs
    assert not any(s in log for s in user.spellings())
    print(f"\nchecked: 2 job scripts, {len(workers)} job processes' /proc/<pid>/cmdline, "
          f"{sum(1 for p in out_dir.rglob('*') if p.is_file())} files under the study directory: no password")

    again = cli(*args, f"storage={user.url_with_password}")
    assert again.returncode == 0, again.stderr
    assert "submitted no worker jobs (of workers=2): no trial remains, 2 complete or pruned" in again.stderr

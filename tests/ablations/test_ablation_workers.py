"""Workers as separate processes on one storage (a journal file, and a real PostgreSQL server): a
tiny grid completes every point exactly once, also when one worker is SIGKILLed mid-trial (its
trial goes stale, is failed and retried once); `workers=2` on the smoke context_size study."""
import pytest
import itertools
import uuid

import optuna
import pandas as pd
from optuna.trial import TrialState

from ablation_helpers import cli, start, wait_for, write_study
from ablations.storage import JOURNAL, HeartbeatJournalStorage

POINTS = [1, 2, 4, 8]  # two trials a worker: time enough for the watch to catch the victim inside one
TINY_CHEETAH = ["env.action_repeat=8", "critic.ensemble=2", "critic.hidden=32", "actor.hidden=32", "batch_size=32",
                "warmup_steps=100", "total_steps=250", "eval_every=125", "eval_episodes=1", "threads=1"]


def _load(storage_factory, name):
    try:
        return optuna.load_study(study_name=name, storage=storage_factory())
    except (KeyError, FileNotFoundError):  # not created yet
        return None


def _kill_one_of_two_workers(tmp_path, extra_args, storage_factory, name):
    study_file = write_study(tmp_path / "w.yaml", {"actor_freq": POINTS}, seeds=1)
    args = [f"study={study_file}", f"out_dir={tmp_path / 'study'}", f"name={name}", "heartbeat=1", "threads=1",
            *extra_args]
    victim = start(*args, log=tmp_path / "victim.log")
    survivor = start(*args, log=tmp_path / "survivor.log")

    def victim_mid_trial():
        study = _load(storage_factory, name)
        running = study.get_trials(states=(TrialState.RUNNING,)) if study else []
        return next((t.number for t in running
                     if t.user_attrs.get("worker", "").endswith(f":{victim.pid}") and "seed_0" in t.user_attrs), None)

    try:
        killed = wait_for(victim_mid_trial, 120, "the victim to be inside a trial's run")
        victim.kill()
        victim.wait()
        assert survivor.wait(timeout=240) == 0, (tmp_path / "survivor.log").read_text()[-3000:]
    finally:
        for proc in (victim, survivor):
            if proc.poll() is None:
                proc.kill()
                proc.wait()
    trials = pd.read_csv(tmp_path / "study" / "trials.csv").drop_duplicates("trial").set_index("trial")
    complete = trials[trials["state"] == "COMPLETE"]
    counts = complete["actor_freq"].value_counts().to_dict()
    print(f"\n{name}: points complete {len(counts)}/{len(POINTS)}, "
          f"duplicated {sum(n - 1 for n in counts.values())}, lost {len(POINTS) - len(counts)}; "
          f"trials: {trials[['actor_freq', 'state', 'retry_of', 'retried_by']].to_dict('index')}")
    assert counts == {p: 1 for p in POINTS}  # every point complete exactly once
    assert trials.loc[killed, "state"] == "FAIL" and trials.loc[killed, "reason"].startswith("worker lost")
    retry = int(trials.loc[killed, "retried_by"])
    assert trials.loc[retry, "state"] == "COMPLETE" and trials.loc[retry, "retry_of"] == killed
    assert trials.loc[retry, "actor_freq"] == trials.loc[killed, "actor_freq"]
    assert len(trials) == len(POINTS) + 1  # every point and one retry: nothing else ran
    runs = pd.read_csv(tmp_path / "study" / "trials.csv")
    runs = runs[runs["state"] == "COMPLETE"]
    for run_dir in runs["run_dir"]:
        assert pd.read_csv(tmp_path / "study" / run_dir / "metrics.csv")["step"].iloc[-1] == 250


def test_journal_two_workers_one_killed_mid_trial(tmp_path):
    _kill_one_of_two_workers(tmp_path, [], lambda: HeartbeatJournalStorage(tmp_path / "study" / JOURNAL, 1),
                             "journal_kill")


@pytest.mark.slow
def test_postgresql_two_workers_one_killed_mid_trial(tmp_path, postgres_url):
    name = f"pg_kill_{uuid.uuid4().hex[:8]}"
    url = "postgresql+psycopg://" + postgres_url.split("://", 1)[1]
    _kill_one_of_two_workers(tmp_path, [f"storage={postgres_url}"], lambda: optuna.storages.RDBStorage(url), name)


@pytest.mark.slow
def test_smoke_context_size_with_two_workers_has_one_row_per_point_and_seed(tmp_path):
    result = cli("study=context_size", "scale=smoke", "workers=2", "seeds=2", "strategy=knn", "k=2,30", "heartbeat=2",
                 f"out_dir={tmp_path / 'study'}", *TINY_CHEETAH)
    assert result.returncode == 0, result.stderr[-3000:]
    trials = pd.read_csv(tmp_path / "study" / "trials.csv")
    # strategy=knn replaces both sub-grids' strategies: their points coincide and are run once; cheetah: k=30 -> N-1=5
    expected = set(itertools.product(["knn"], [2, 5], [0, 1]))
    assert len(trials) == len(expected)
    assert set(zip(trials["strategy"], trials["k"], trials["seed"])) == expected
    assert (trials["state"] == "COMPLETE").all()
    assert "strategy | k | state | seeds" in result.stdout

"""The driver in one process: real tiny runs make ordinary run directories; hand-made runners check
pruning, failures, resuming without duplicates and refusing another space under the same name."""
import pandas as pd
import pytest
import yaml

from ablation_helpers import write_study
from ablations import driver, report, run_study, study_dir
from ablations import _framework
from ablations._framework import RunOutcome
from ablations.spec import build
from framework import api
from framework.errors import ConfigError
from framework.analysis import load_runs


class HandMade:
    """A runner without training: return = slope(params) * step at steps 1..evals; records its calls."""

    def __init__(self, slope, evals=5, fail=None, interrupt=None):
        self.slope, self.evals, self.fail, self.interrupt = slope, evals, fail, interrupt
        self.calls = []

    def __call__(self, overrides, run_dir, on_eval):
        params = dict(o.split("=", 1) for o in overrides)
        self.calls.append(params["actor_freq"])
        if params["actor_freq"] == self.fail:
            raise RuntimeError(f"non-finite critic loss at step 3 (actor_freq={self.fail})\nsecond line")
        if params["actor_freq"] == self.interrupt:
            raise KeyboardInterrupt
        rows = []
        for step in range(1, self.evals + 1):
            rows.append({"step": step, "eval_return_mean": self.slope(int(params["actor_freq"])) * step,
                         "q_mean": 0.5})
            if on_eval(step, rows[-1]):
                return RunOutcome(rows, True)
        return RunOutcome(rows, False)


def _study(tmp_path, values, **keys):
    path = write_study(tmp_path / "hand.yaml", {"actor_freq": values}, **keys)
    return [f"study={path}", f"out_dir={tmp_path / 'study'}", "heartbeat=1"]


def _trials(tmp_path):
    return pd.read_csv(tmp_path / "study" / "trials.csv")


def test_real_tiny_study_writes_ordinary_run_dirs_and_its_tables(tmp_path):
    write_study(tmp_path / "real.yaml", {"actor_freq": [1, 4]}, seeds=2)
    args = [f"out_dir={tmp_path / 'study'}", "threads=1"]
    assert study_dir(str(tmp_path / "real.yaml"), args) == tmp_path / "study"
    path = run_study(str(tmp_path / "real.yaml"), args)
    trials = pd.read_csv(path / "trials.csv")
    assert {"trial", "actor_freq", "seed", "objective", "state", "reason", "run_dir"} <= set(trials.columns)
    assert sorted(zip(trials["actor_freq"], trials["seed"])) == [(1, 0), (1, 1), (4, 0), (4, 1)]
    assert (trials["state"] == "COMPLETE").all()
    runs = load_runs([path])
    assert sorted(runs.groupby("run")["actor_freq"].first()) == [1, 1, 4, 4]
    assert set(runs["seed"]) == {0, 1} and (runs["total_steps"] == 250).all()
    for _, row in trials.iterrows():  # the objective is the mean over seeds of the last evaluation
        finals = trials[trials["trial"] == row["trial"]]["final_return"]
        assert row["objective"] == pytest.approx(finals.mean())
        last = pd.read_csv(path / row["run_dir"] / "metrics.csv").iloc[-1]
        assert row["final_return"] == pytest.approx(last["eval_return_mean"]) and last["step"] == 250
    best = yaml.safe_load((path / "best.yaml").read_text())
    assert best["objective"] == pytest.approx(trials["objective"].max())
    assert f"actor_freq={best['params']['actor_freq']}" in best["overrides"]
    for name in ("final.png", "curves.png", "q_values.png"):
        assert (path / name).stat().st_size > 0


def test_pruning_stops_a_trial_early_and_keeps_its_partial_curve(tmp_path):
    # Points run in queue order: 8 and 4 (the startup trials) complete; 2 and 1 report less than their
    # median at the first evaluation and stop there.
    runner = HandMade(slope=lambda freq: freq)
    driver.run(build(_study(tmp_path, [8, 4, 2, 1], pruner="median", pruner_startup=2)), [], runner)
    trials = _trials(tmp_path).set_index("actor_freq")
    assert trials.loc[[8, 4], "state"].tolist() == ["COMPLETE", "COMPLETE"]
    assert trials.loc[[2, 1], "state"].tolist() == ["PRUNED", "PRUNED"]
    assert trials.loc[[8, 4], "steps"].tolist() == [5, 5] and trials.loc[[2, 1], "steps"].tolist() == [1, 1]
    assert trials.loc[2, "final_return"] == 2.0  # its partial curve: the one evaluation it had


def test_a_failing_trial_is_recorded_and_the_study_goes_on(tmp_path):
    runner = HandMade(slope=lambda freq: 1.0, fail="2")
    driver.run(build(_study(tmp_path, [1, 2, 4])), [], runner)
    trials = _trials(tmp_path).set_index("actor_freq")
    assert trials.loc[2, "state"] == "FAIL"
    assert trials.loc[2, "reason"] == "RuntimeError: non-finite critic loss at step 3 (actor_freq=2)"
    assert trials.loc[[1, 4], "state"].tolist() == ["COMPLETE", "COMPLETE"]
    # A rerun runs nothing: finished points stay finished, and a point that raised is not retried...
    again = HandMade(slope=lambda freq: 1.0)
    driver.run(build(_study(tmp_path, [1, 2, 4])), [], again)
    assert again.calls == []
    # ... unless asked.
    driver.run(build([*_study(tmp_path, [1, 2, 4]), "retry_failed=true"]), [], again)
    assert again.calls == ["2"]
    states = _trials(tmp_path).groupby("actor_freq")["state"].apply(list).to_dict()
    assert states == {1: ["COMPLETE"], 2: ["FAIL", "COMPLETE"], 4: ["COMPLETE"]}


def test_an_interrupted_study_resumes_without_running_a_point_twice(tmp_path):
    runner = HandMade(slope=lambda freq: freq, interrupt="2")
    with pytest.raises(driver.Interrupted):
        driver.run(build(_study(tmp_path, [1, 2, 4], seeds=2)), [], runner)
    assert runner.calls == ["1", "1", "2"]
    rest = HandMade(slope=lambda freq: freq)
    driver.run(build(_study(tmp_path, [1, 2, 4], seeds=2)), [], rest)
    assert sorted(rest.calls) == ["2", "2", "4", "4"]  # 4 was still queued; 2 is queued again
    trials = _trials(tmp_path)
    complete = trials[trials["state"] == "COMPLETE"]
    assert sorted(complete.groupby("actor_freq")["trial"].nunique().items()) == [(1, 1), (2, 1), (4, 1)]
    assert trials[trials["state"] == "FAIL"]["reason"].tolist() == ["interrupted"]


def test_a_stored_study_with_another_space_or_a_directory_of_another_study_is_refused(tmp_path):
    driver.run(build(_study(tmp_path, [1, 2])), [], HandMade(slope=lambda freq: 1.0))
    with pytest.raises(ConfigError, match=r"exists in the storage with a different space"):
        driver.run(build(_study(tmp_path, [1, 2, 4])), [], HandMade(slope=lambda freq: 1.0))
    with pytest.raises(ConfigError, match=r"with a different overrides"):
        driver.run(build([*_study(tmp_path, [1, 2]), "critic.lr=0.001"]), [], HandMade(slope=lambda freq: 1.0))
    with pytest.raises(ConfigError, match=r"holds study 'hand_cartpole_swingup_paper'; a study directory holds one"):
        driver.run(build([*_study(tmp_path, [1, 2]), "name=other"]), [], HandMade(slope=lambda freq: 1.0))


def test_a_retried_seed_reuses_its_finished_run_resumes_an_unfinished_one_and_replaces_another(tmp_path, capsys):
    from ablation_helpers import TINY

    overrides = ["algo=dac_ac", "env=cartpole_swingup", *TINY, "seed=0", "threads=1", "progress=false"]
    run_dir = tmp_path / "run"
    first = driver.framework_runner(overrides, run_dir, lambda step, row: False)
    seen = []
    again = driver.framework_runner(overrides, run_dir, lambda step, row: seen.append(step) or False)
    assert seen == [125, 250] and not again.stopped
    assert [r["eval_return_mean"] for r in again.rows] == pytest.approx([r["eval_return_mean"] for r in first.rows])
    # unfinished (stopped after its first evaluation, checkpointed): its evaluation is replayed, then it resumes
    cut = tmp_path / "cut"
    assert driver.framework_runner(overrides, cut, lambda step, row: True).stopped
    seen.clear()
    resumed = driver.framework_runner(overrides, cut, lambda step, row: seen.append(step) or False)
    assert seen == [125, 250] and "resuming at step 125" in capsys.readouterr().err
    assert resumed.rows[0]["eval_return_mean"] == first.rows[0]["eval_return_mean"]
    # another config in the same directory is not this run: it is run again, replacing it
    other = driver.framework_runner([*overrides, "critic.lr=0.002"], run_dir, lambda step, row: False)
    assert [r["step"] for r in other.rows] == [125, 250]
    assert load_runs([run_dir])["critic.lr"].unique().tolist() == [0.002]


class PreemptedFirst(HandMade):
    """HandMade, but the first `times` runs of point `freq` are stopped by a scheduler's SIGTERM."""

    def __init__(self, slope, freq, times):
        super().__init__(slope)
        self.freq, self.left = freq, times

    def __call__(self, overrides, run_dir, on_eval):
        if f"actor_freq={self.freq}" in overrides and self.left:
            self.left -= 1
            self.calls.append(str(self.freq))
            raise _framework.Preempted(api.Stop("stopped by SIGTERM at step 3; checkpoint saved", 75, "SIGTERM"))
        return super().__call__(overrides, run_dir, on_eval)


def test_a_preempted_trial_is_queued_at_once_and_resumed_however_often_it_is_preempted(tmp_path):
    runner = PreemptedFirst(slope=lambda freq: 1.0, freq=2, times=2)
    for _ in range(2):  # the worker stops with the preempted run; its requeued job joins the study again
        with pytest.raises(_framework.Preempted):
            driver.run(build(_study(tmp_path, [1, 2, 4])), [], runner)
    driver.run(build(_study(tmp_path, [1, 2, 4])), [], runner)
    trials = _trials(tmp_path).drop_duplicates("trial").set_index("trial")
    complete = trials[trials["state"] == "COMPLETE"]
    assert sorted(complete["actor_freq"]) == [1, 2, 4] and len(trials) == 5
    preempted = trials[trials["state"] == "FAIL"]
    assert preempted["actor_freq"].tolist() == [2, 2]
    assert preempted["reason"].str.startswith("preempted: stopped by SIGTERM at step 3").all()
    first, second = preempted.index
    assert trials.loc[first, "retried_by"] == second and trials.loc[second, "retry_of"] == first
    final = int(trials.loc[second, "retried_by"])
    assert trials.loc[final, "state"] == "COMPLETE" and trials.loc[final, "point"] == trials.loc[first, "point"]
    assert runner.calls.count("2") == 3


def test_a_tpe_study_runs_its_trials_budget_within_its_space(tmp_path, capsys):
    from ablations.__main__ import main

    space = {"actor_freq": [1, 2, 4, 8], "critic.lr": {"low": 1.0e-4, "high": 1.0e-3, "log": True}}
    path = write_study(tmp_path / "tpe.yaml", space, sampler="tpe", trials=5, pruner="median", pruner_startup=2)
    args = [f"study={path}", f"out_dir={tmp_path / 'study'}", "heartbeat=1"]
    runner = HandMade(slope=lambda freq: 1.0 / freq)
    driver.run(build(args), [], runner)
    trials = _trials(tmp_path)
    assert len(trials) == 5 and len(runner.calls) == 5  # one seed per trial
    assert set(trials["actor_freq"]) <= {1, 2, 4, 8}
    assert trials["critic.lr"].between(1.0e-4, 1.0e-3).all()
    assert set(trials["state"]) <= {"COMPLETE", "PRUNED"}
    # a rerun of a finished tpe study runs nothing more; trials= raises the budget
    driver.run(build(args), [], runner)
    assert len(_trials(tmp_path)) == 5
    driver.run(build([*args, "trials=6"]), [], runner)
    assert len(_trials(tmp_path)) == 6
    for name in ("history.png", "importances.png", "final.png"):
        assert (tmp_path / "study" / name).stat().st_size > 0
    assert main(["show", str(tmp_path / "study")]) == 0
    out = capsys.readouterr().out
    assert out.splitlines()[1] == "actor_freq | critic.lr | state | seeds | steps | return (mean +- std)"


def test_the_summary_says_at_which_steps_a_pruned_points_returns_were_reached():
    frame = pd.DataFrame({"point": ["a", "a", "b", "b"], "k": [1, 1, 2, 2], "seed": [0, 1, 0, 1],
                          "state": ["PRUNED", "PRUNED", "COMPLETE", "COMPLETE"], "objective": [None] * 4,
                          "final_return": [800.0, 50.0, 10.0, 20.0],
                          "steps": pd.array([100000, 20000, 100000, 100000], dtype="Int64")})
    lines = report.format_summary(report.summary(frame, ["k"]), ["k"]).splitlines()
    assert lines == ["k | state | seeds | steps | return (mean +- std)",
                     "1 | PRUNED | 2 | 20000-100000 | 425.0 +- 530.3",  # seed 1 stopped at 20k
                     "2 | COMPLETE | 2 | 100000 | 15.0 +- 7.1"]

"""IQM, stratified bootstrap intervals, performance profiles and normalisation on hand-made data
with known answers; the script end to end on tiny real runs."""
import numpy as np
import pandas as pd
import pytest

from paper_figures import aggregate, common
from tests.paper_figures.runs import make_runs


def test_iqm_is_the_mean_of_the_middle_half():
    assert aggregate.iqm(np.arange(1.0, 9.0)) == pytest.approx(4.5)  # mean(3, 4, 5, 6)
    assert aggregate.iqm(np.array([100.0, 1, 2, 3, 4, 5])) == pytest.approx(3.5)  # int(6/4)=1 cut: mean(2..5)
    assert aggregate.iqm(np.array([[1.0, 2, 3, 4], [10, 20, 30, 40]])).tolist() == pytest.approx([2.5, 25])


def test_iqm_agrees_with_rliable():
    metrics = pytest.importorskip("rliable.metrics")
    scores = np.random.default_rng(1).normal(size=(7, 3))
    assert aggregate.iqm(scores.ravel()) == pytest.approx(metrics.aggregate_iqm(scores))


def test_the_bootstrap_is_stratified_by_task():
    # Task A's runs all score 0, task B's all 1: a stratified replicate always holds two of each, so
    # its mean is exactly 0.5 (a pooled resample would range from 0 to 1).
    point, low, high = aggregate.interval([np.zeros(2), np.ones(2)], aggregate.mean, reps=500)
    assert point == low == high == 0.5


def test_bootstrap_replicates_follow_the_resampling_distribution():
    # One task with runs {0, 1}: a replicate's mean is 0, 0.5 or 1 with probabilities 1/4, 1/2, 1/4.
    reps = aggregate.stratified_bootstrap([np.array([0.0, 1.0])], aggregate.mean, 20000, np.random.default_rng(0))
    values, counts = np.unique(reps, return_counts=True)
    assert values.tolist() == [0.0, 0.5, 1.0]
    assert (counts / counts.sum()).tolist() == pytest.approx([0.25, 0.5, 0.25], abs=0.01)
    point, low, high = aggregate.interval([np.array([0.0, 1.0])], aggregate.mean, reps=20000)
    assert (point, low, high) == (0.5, 0.0, 1.0)  # 2.5th and 97.5th percentiles fall in the end atoms


def test_performance_profile_counts_runs_strictly_above_tau():
    point, low, high = aggregate.performance_profile([np.array([0.1, 0.5]), np.array([0.9, 1.2])],
                                                     np.array([0.0, 0.5, 1.0, 2.0]), reps=300)
    assert point.tolist() == pytest.approx([1.0, 0.5, 0.25, 0.0])
    assert low.tolist()[0] == high.tolist()[0] == 1.0 and low[-1] == high[-1] == 0.0
    assert np.all(low <= point) and np.all(point <= high)
    # Stratified: at tau=0.5 no resample of task A {0.1, 0.5} has a run above, every resample of task B
    # {0.9, 1.2} has both, so every replicate's fraction is exactly 2/4.
    assert low[1] == high[1] == 0.5


def curves_frame(rows):
    return pd.DataFrame(rows, columns=["task", "algorithm", "seed", "env_steps", "return", "run"])


def test_scores_are_final_returns_over_the_best_mean_final_return_of_the_task():
    frame = curves_frame([
        ("T", "DecQN_N", 0, 1, 999.0, "a"), ("T", "DecQN_N", 0, 2, 100.0, "a"),  # final is the last step's
        ("T", "DecQN_N", 1, 2, 300.0, "b"),
        ("T", "DAC-AC", 0, 2, 400.0, "c"), ("T", "DAC-AC", 1, 2, 0.0, "d"),
        ("U", "DecQN_N", 0, 2, 50.0, "e"), ("U", "DAC-AC", 0, 2, 25.0, "f"),
        ("V", "DecQN_N", 0, 2, 80.0, "g"),  # only one algorithm: left out
    ])
    scores = aggregate.final_scores(frame, "best").set_index("run")
    # On T both algorithms' mean final return is 200: the reference; on U DecQN_N's 50.
    assert scores["score"].to_dict() == pytest.approx({"a": 0.5, "b": 1.5, "c": 2.0, "d": 0.0, "e": 1.0, "f": 0.5})
    dmc = aggregate.final_scores(frame, "dmc").set_index("run")
    assert dmc.loc["c", "score"] == pytest.approx(0.4)


def test_a_task_whose_best_return_is_not_positive_cannot_be_normalised():
    frame = curves_frame([("P", "TD3", 0, 1, -120.0, "a"), ("P", "SAC", 0, 1, -150.0, "b")])
    with pytest.raises(common.FigureError, match="--normalise best.*P"):
        aggregate.final_scores(frame, "best")


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    return make_runs(tmp_path_factory.mktemp("aggregate"), {a: [f"algo={a}"] for a in ("decqn", "revalued")},
                     seeds=(0,))


def test_the_script_writes_intervals_profiles_and_scores(runs, tmp_path):
    assert aggregate.main(["--runs", str(runs), "--out", str(tmp_path), "--reps", "200", "--normalise", "dmc"]) == 0
    for name in ("aggregate.png", "aggregate.pdf", "aggregate.csv", "aggregate_profile.csv", "aggregate_scores.csv"):
        assert (tmp_path / name).stat().st_size > 0, name
    intervals = pd.read_csv(tmp_path / "aggregate.csv")
    assert set(zip(intervals.algorithm, intervals.metric)) == {(a, m) for a in ("DecQN_N", "REValueD")
                                                              for m in ("IQM", "Mean")}
    scores = pd.read_csv(tmp_path / "aggregate_scores.csv")
    assert len(scores) == 2  # 2 algorithms x 1 seed, one final score each
    final = pd.read_csv(runs / "decqn" / "s0" / "metrics.csv")["eval_return_mean"].iloc[-1]
    row = scores[(scores.algorithm == "DecQN_N") & (scores.seed == 0)]
    assert row["score"].item() == pytest.approx(final / 1000)
    decqn_mean = intervals[(intervals.algorithm == "DecQN_N") & (intervals.metric == "Mean")]["estimate"].item()
    assert decqn_mean == pytest.approx(scores[scores.algorithm == "DecQN_N"]["score"].mean())
    assert (intervals["low"] <= intervals["estimate"] + 1e-12).all()
    assert (intervals["estimate"] <= intervals["high"] + 1e-12).all()
    profile = pd.read_csv(tmp_path / "aggregate_profile.csv")
    assert len(profile) == 2 * 101 and profile.groupby("algorithm")["fraction"].apply(
        lambda f: f.is_monotonic_decreasing).all()

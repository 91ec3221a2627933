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


def test_optimality_gap_counts_only_the_shortfall_below_one():
    # shortfalls 1 - 0.2 = 0.8, 0.5, 0 and 0 (a score above the threshold counts as reaching it)
    assert aggregate.optimality_gap(np.array([0.2, 0.5, 1.0, 1.7])) == pytest.approx(1.3 / 4)


def test_optimality_gap_agrees_with_rliable():
    metrics = pytest.importorskip("rliable.metrics")
    scores = np.random.default_rng(2).uniform(0, 1.5, size=(5, 4))
    assert aggregate.optimality_gap(scores.ravel()) == pytest.approx(metrics.aggregate_optimality_gap(scores))


def test_probability_of_improvement_by_hand():
    # Task A: x = {1, 3} against y = {2, 2}: of the 4 pairs X wins the two with 3, so 0.5.
    # Task B: x = {1} against y = {1, 0}: a tie (1/2) and a win, so 0.75. Over the tasks: 0.625.
    x, y = [np.array([1.0, 3.0]), np.array([1.0])], [np.array([2.0, 2.0]), np.array([1.0, 0.0])]
    assert aggregate.probability_of_improvement(x, y) == pytest.approx(0.625)
    assert aggregate.probability_of_improvement(y, x) == pytest.approx(0.375)  # P(Y > X) = 1 - P(X > Y)


def test_probability_of_improvement_agrees_with_rliable():
    metrics = pytest.importorskip("rliable.metrics")
    rng = np.random.default_rng(3)
    x, y = rng.integers(0, 4, size=(5, 3)).astype(float), rng.integers(0, 4, size=(4, 3)).astype(float)  # ties
    ours = aggregate.probability_of_improvement(list(x.T), list(y.T))
    assert ours == pytest.approx(metrics.probability_of_improvement(x, y))


def test_improvement_interval_is_a_stratified_bootstrap_of_both_algorithms():
    # Every X run beats every Y run on both tasks: every replicate is 1.
    assert aggregate.improvement_interval([np.array([2.0, 3]), np.array([5.0])],
                                          [np.array([0.0, 1]), np.array([4.0, 4])], reps=300) == (1.0, 1.0, 1.0)
    # One task, x = {0, 1} against y = {0.5}: a replicate holds 0, 1 or 2 copies of the winning run,
    # so it is 0, 0.5 or 1 with probabilities 1/4, 1/2, 1/4: the interval spans [0, 1].
    assert aggregate.improvement_interval([np.array([0.0, 1.0])], [np.array([0.5])], reps=4000) == (0.5, 0.0, 1.0)


def curves_frame(rows):
    return pd.DataFrame(rows, columns=["task", "algorithm", "seed", "env_steps", "return", "run"]).assign(finished=True)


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


def test_no_finished_run_is_one_line_not_a_traceback():
    frame = curves_frame([("T", "DecQN_N", 0, 1, 100.0, "a")]).assign(finished=False)  # killed before its end
    with pytest.raises(common.FigureError, match="no finished runs to aggregate"):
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
                                                              for m in ("IQM", "Mean", "Optimality gap")}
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


def test_the_script_prints_the_probability_of_improvement_with_its_interval(runs, tmp_path, capsys):
    argv = ["--runs", str(runs), "--out", str(tmp_path), "--reps", "200", "--normalise", "dmc"]
    assert aggregate.main([*argv, "--improvement", "REValueD", "DecQN_N"]) == 0
    printed = capsys.readouterr().out
    assert "P(REValueD > DecQN_N)" in printed and "95% low" in printed
    table = pd.read_csv(tmp_path / "aggregate_improvement.csv")
    scores = pd.read_csv(tmp_path / "aggregate_scores.csv").set_index("algorithm")["score"]
    # one seed each on one task: P is 1, 1/2 or 0 as REValueD's final score beats, ties or trails DecQN_N's
    expected = float(np.sign(scores["REValueD"] - scores["DecQN_N"]) / 2 + 0.5)
    assert table["task"].tolist() == ["Cartpole-Swingup", "all tasks"]
    assert table["estimate"].tolist() == [expected, expected] and (table["runs_x"] == 1).all()
    assert aggregate.main(argv) == 0  # the default pair, DAC-AC over DecQN_N, has no DAC-AC runs here
    assert "no runs of DAC-AC" in capsys.readouterr().out


def test_improvement_names_two_known_algorithms(tmp_path):
    with pytest.raises(common.FigureError, match="--improvement takes two different algorithms"):
        aggregate.main(["--runs", str(tmp_path), "--improvement", "DAC-AC", "DQN"])


def test_scores_from_a_csv_give_the_probability_of_improvement_by_hand(tmp_path, capsys):
    table = tmp_path / "scores.csv"
    # task a: X's 3 beats Y's 1 and 2, X's 0 beats neither: 2 of 4 pairs; task b: X ties Y: 1/2
    table.write_text("# a comment line\ntask,algorithm,seed,final_return\n"
                     "a,DAC-AC,0,3\na,DAC-AC,1,0\na,DecQN_N,0,1\na,DecQN_N,1,2\nb,DAC-AC,0,5\nb,DecQN_N,0,5\n")
    assert aggregate.main(["--scores", str(table), "--out", str(tmp_path / "out"), "--reps", "100"]) == 0
    improvement = pd.read_csv(tmp_path / "out" / "aggregate_improvement.csv").set_index("task")["estimate"]
    assert improvement.to_dict() == {"a": 0.5, "b": 0.5, "all tasks": 0.5}
    scores = pd.read_csv(tmp_path / "out" / "aggregate_scores.csv")
    # over task a's best mean final return, 1.5 (both algorithms' mean); DAC-AC's rows first
    assert scores[scores["task"] == "a"]["score"].tolist() == pytest.approx([2.0, 0.0, 2 / 3, 4 / 3])
    assert "P(DAC-AC > DecQN_N)" in capsys.readouterr().out


def test_a_scores_file_may_hold_the_coordination_graph_preset(tmp_path, capsys):
    table = tmp_path / "scores.csv"
    # DCG's 4 beats DecQN_N's 1 and 2, its 1 ties one and loses one: 2.5 of 4 pairs
    table.write_text("task,algorithm,seed,final_return\na,DCG,0,4\na,DCG,1,1\na,DecQN_N,0,1\na,DecQN_N,1,2\n")
    assert aggregate.main(["--scores", str(table), "--out", str(tmp_path / "out"), "--reps", "100",
                           "--improvement", "DCG", "DecQN_N"]) == 0
    improvement = pd.read_csv(tmp_path / "out" / "aggregate_improvement.csv").set_index("task")["estimate"]
    assert improvement.to_dict() == {"a": 0.625, "all tasks": 0.625}
    assert "P(DCG > DecQN_N)" in capsys.readouterr().out
    assert "dcg" not in common.ALGORITHMS  # the paper's online figures run its six algorithms only


@pytest.mark.parametrize("text, message", [
    ("task,algorithm,final_return\na,DAC-AC,1\n", "needs the columns task, algorithm, seed, final_return; missing seed"),
    ("task,algorithm,seed,final_return\na,DQN,0,1\n", "unknown algorithm DQN"),
])
def test_a_scores_file_without_the_columns_or_with_an_unknown_algorithm_is_one_line(tmp_path, text, message):
    table = tmp_path / "scores.csv"
    table.write_text(text)
    with pytest.raises(common.FigureError, match=message):
        aggregate.main(["--scores", str(table), "--out", str(tmp_path / "out")])

"""The ensemble figure's final rows and table, from hand-made evaluation rows."""
import pandas as pd
import pytest

from paper_figures import fig_ensemble as ensemble


def frame():
    # two runs of DAC-AC at K=2 (seeds 0, 1) and one of DecQN_N at K=10, each evaluated at two steps,
    # given out of step order: the final row of a run is its largest step's, not its last line's
    rows = []
    for run, algorithm, k, seed, early, final in [("a", "DAC-AC", 2, 0, (1.0, -3.0, 3.0), (10.0, -1.0, 2.0)),
                                                  ("b", "DAC-AC", 2, 1, (2.0, -4.0, 4.0), (14.0, 1.0, 1.0)),
                                                  ("c", "DecQN_N", 10, 0, (0.0, 0.0, 0.0), (5.0, 0.5, 0.5))]:
        for step, (ret, bias, error) in ((2000, final), (1000, early)):
            rows.append({"task": "Coord-Pairs", "algorithm": algorithm, "critic.ensemble": k, "seed": seed,
                         "env_steps": step, "return": ret, "eval_q_bias": bias, "eval_q_abs_error": error,
                         "run": run})
    return pd.DataFrame(rows).assign(finished=True)


def test_each_run_keeps_its_last_evaluation():
    runs = ensemble.final_runs(frame())
    assert runs[["algorithm", "K", "seed", "return", "eval_q_bias"]].values.tolist() == [
        ["DAC-AC", 2, 0, 10.0, -1.0], ["DAC-AC", 2, 1, 14.0, 1.0], ["DecQN_N", 10, 0, 5.0, 0.5]]


def test_the_table_is_method_then_k_with_each_metric_over_seeds():
    table = ensemble.summary_table(ensemble.final_runs(frame()), "Coord-Pairs")
    assert table[["method", "K"]].values.tolist() == [["DecQN_N", 10], ["DAC-AC", 2]]  # DecQN_N first, as ALGORITHMS
    dac = table.iloc[1]
    # returns 10 and 14: mean 12, sample std 2.83, half-width t_{0.975,1} 12.706 * 2.83 / sqrt(2) = 25.4
    assert dac["final return"] == "12.0 +- 25.4 (95% t, n=2, under 3 seeds: 10.0, 14.0)"
    assert dac["critic bias (Q - discounted return)"] == "0.0 +- 12.7 (95% t, n=2, under 3 seeds: -1.0, 1.0)"
    assert table.iloc[0]["final return"] == "5.0 (n=1, under 3 seeds, no interval)"
    std = ensemble.summary_table(ensemble.final_runs(frame()), "Coord-Pairs", kind="std")
    assert std.iloc[1]["final return"] == "12.0 +- 2.8 (std, n=2, under 3 seeds: 10.0, 14.0)"


@pytest.mark.parametrize("missing", ["eval_q_bias", "eval_q_abs_error"])
def test_a_run_without_the_value_accuracy_columns_shows_a_dash(missing):
    old = frame().assign(**{missing: float("nan")})  # runs written before metrics.csv had the column
    table = ensemble.summary_table(ensemble.final_runs(old), "Coord-Pairs")
    assert (table[ensemble.FINAL[missing]] == "-").all()


def test_a_final_evaluation_without_a_value_is_missing_not_an_earlier_ones():
    rows = frame()
    rows.loc[(rows["run"] == "c") & (rows["env_steps"] == 2000), "eval_q_bias"] = float("nan")
    runs = ensemble.final_runs(rows)
    assert runs.loc[runs["algorithm"] == "DecQN_N", "eval_q_bias"].isna().all()  # not step 1000's 0.0

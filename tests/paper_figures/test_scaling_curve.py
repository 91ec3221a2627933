"""The scaling-curve figure's final rows and table, from hand-made evaluation rows."""
import pandas as pd

from paper_figures import scaling_curve as sc


def frame():
    # knn at k = 0 and 2 and random at k = 1, two seeds of knn k=2; rows out of step order
    rows = []
    for run, strategy, k, seed, final in [("a", "random", 1, 0, (3.0, 1.0, 0.5)), ("b", "knn", 2, 1, (8.0, 2.0, -1.0)),
                                          ("c", "knn", 2, 0, (6.0, 4.0, 1.0)), ("d", "knn", 0, 0, (1.0, 0.5, 0.0))]:
        for step, (ret, q, bias) in ((1000, final), (500, (0.0, 0.0, 9.0))):
            rows.append({"task": "Coord-Pairs", "algorithm": "DAC-AC", "strategy.name": strategy, "k": k,
                         "seed": seed, "env_steps": step, "return": ret, "q_mean": q, "eval_q_bias": bias,
                         "run": run})
    return pd.DataFrame(rows).assign(finished=True)


def test_each_run_keeps_its_last_evaluation():
    runs = sc.final_runs(frame())
    assert runs[["strategy", "k", "seed", "return", "eval_q_bias"]].values.tolist() == [
        ["knn", 0, 0, 1.0, 0.0], ["knn", 2, 0, 6.0, 1.0], ["knn", 2, 1, 8.0, -1.0], ["random", 1, 0, 3.0, 0.5]]


def test_the_table_is_knn_then_random_each_by_rising_k():
    table = sc.summary_table(sc.final_runs(frame()), "Coord-Pairs")
    assert table[["strategy", "k"]].values.tolist() == [["knn", 0], ["knn", 2], ["random", 1]]
    # knn k=2: returns 6 and 8, mean 7, sample std 1.414, half-width 12.706 * 1.414 / sqrt(2) = 12.7
    assert table.iloc[1]["final return"] == "7.0 +- 12.7 (95% t, n=2, under 3 seeds: 6.0, 8.0)"
    assert table.iloc[1]["critic value (mean Q)"] == "3.0 +- 12.7 (95% t, n=2, under 3 seeds: 4.0, 2.0)"


def test_a_task_without_finished_runs_is_an_empty_table_with_the_columns():
    table = sc.summary_table(sc.final_runs(frame()), "Coord-Chain")  # no runs of that task finished
    assert table.empty and {"strategy", "k", "final return"} <= set(table.columns)

"""The ensemble size K: what K critic members buy, and for which method (the ensemble study: DecQN_N
and DAC-AC with `torso_heads`, K = 1, 2, 4, 10).

Per task, against K: the final evaluation return, the critic's bias at the final evaluation (its value
of the greedy evaluation actions minus the discounted return that followed: eval_q_bias,
framework/value_accuracy.py; positive is over-estimation) and its absolute error (eval_q_abs_error),
the mean over seeds with its 95% t-interval as error bars (--spread std: +-1 std). The table prints
each (method, K) cell over seeds.

    python -m paper_figures.ensemble                       # smoke: the ensemble study on cheetah-run, 10k steps
    python -m paper_figures.ensemble --study-arg scale=50k # the study's 50k scale (give --scale smoke)
    python -m paper_figures.ensemble --runs <dir>          # runs made anywhere (study directories below)
"""
from __future__ import annotations

import matplotlib
import pandas as pd
import seaborn as sns

from paper_figures import common, studies

matplotlib.use("Agg")  # files only
import matplotlib.pyplot as plt  # noqa: E402  (after the backend)

NAME = "ensemble"
TASKS = {"smoke": ("cheetah_run",), "paper": ("cheetah_run", "coord_pairs")}
ALGORITHMS = {k: common.ALGORITHMS[k] for k in ("decqn", "dac_ac")}
FINAL = {"return": "final return", "eval_q_bias": "critic bias (Q - discounted return)",
         "eval_q_abs_error": "critic |Q - discounted return|"}


def final_runs(frame: pd.DataFrame) -> pd.DataFrame:
    """One row per run: task, algorithm, K, seed and the FINAL metrics at its last evaluation."""
    # tail(1), not last(): last() takes each column's last non-missing value, from an earlier evaluation
    last = frame.sort_values("env_steps", kind="stable").groupby("run").tail(1).rename(columns={"critic.ensemble": "K"})
    return last[["task", "algorithm", "K", "seed", *FINAL]].sort_values(
        ["task", "algorithm", "K", "seed"]).reset_index(drop=True)


def summary_table(runs: pd.DataFrame, task: str, kind: str = "ci") -> pd.DataFrame:
    """(method, K) rows of one task: each FINAL metric over seeds (a t-interval cell, or `kind="std"`)."""
    rows = []
    for (algorithm, k), group in runs[runs["task"] == task].groupby(["algorithm", "K"], sort=False):
        group = group.sort_values("seed")
        rows.append({"method": algorithm, "K": int(k),
                     **{label: common.spread(group[m], kind=kind) for m, label in FINAL.items()}})
    order = {a: i for i, a in enumerate(ALGORITHMS.values())}
    return pd.DataFrame(rows).sort_values(["method", "K"], key=lambda c: c.map(order) if c.name == "method" else c)


def main(argv=None) -> int:
    args = studies.parser(__doc__.split("\n\n")[0]).parse_args(argv)
    frame, order = studies.curves(args, NAME, TASKS, ALGORITHMS, ["critic.ensemble"], TASKS["paper"],
                                  metrics=["eval_q_bias", "eval_q_abs_error"])
    runs = final_runs(frame)
    sns.set_theme(style="whitegrid", context="paper", font_scale=1.0)
    fig, axes = plt.subplots(len(order), len(FINAL), figsize=(4.2 * len(FINAL), 3.0 * len(order)), squeeze=False)
    hue_order = [a for a in ALGORITHMS.values() if a in set(runs["algorithm"])]
    for row, task in zip(axes, order):
        task_runs = runs[runs["task"] == task]
        for ax, (metric, label) in zip(row, FINAL.items()):
            sns.pointplot(data=task_runs, x="K", y=metric, hue="algorithm", hue_order=hue_order,
                          palette=common.algorithm_palette(), errorbar=common.errorbar_of(args.spread),
                          dodge=0.25, markersize=4, linewidth=1.4, ax=ax)
            if metric == "eval_q_bias":
                ax.axhline(0.0, color="grey", linewidth=0.8)
            ax.set(title=task, xlabel="critic members K", ylabel=label)
            if ax.get_legend() is not None and (ax is not row[0] or task != order[0]):
                ax.get_legend().remove()
    fig.tight_layout()
    common.write_figure(fig, runs, args.out, NAME)
    plt.close(fig)
    for task in order:
        print(f"### {task}: final return and the critic's value accuracy at the final evaluation, by K\n\n"
              f"{common.markdown(summary_table(runs, task, args.spread))}\n\n{common.cell_note(args.spread)}\n")
    return 0


if __name__ == "__main__":
    common.main_guard(main)

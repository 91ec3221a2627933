"""Coordination graphs on the coordination tasks: does DecQN_N's joint loss over conditioned critics,
acted on by the joint greedy action (algo=dcg), coordinate where DecQN_N cannot?

Per task: the final return of each arm of the coordination_graph study (dcg with the true sets, with
index neighbours at the task's degree and with every dimension; DecQN_N; DAC-AC with the true sets),
one dot per seed, the task's optimum and uniform random play as lines; the table prints each arm's
final return over seeds and its share of the optimum's advantage over uniform play,
(R - random) / (optimum - random).

    python -m paper_figures.coordination_graph                   # smoke: the study on coord_pairs
    python -m paper_figures.coordination_graph --tasks coord_pairs coord_chain coord_hub coord_blocks
    python -m paper_figures.coordination_graph --runs <dir>      # runs made anywhere (study directories below)

Each task's study runs at k = the task's degree (paper_figures.coordination.DEGREE).
"""
from __future__ import annotations

import matplotlib
import pandas as pd
import seaborn as sns

from framework import api
from paper_figures import common, studies
from paper_figures.coordination import DEGREE, ENV_NAMES, SUITE

matplotlib.use("Agg")  # files only
import matplotlib.pyplot as plt  # noqa: E402  (after the backend)

NAME = "coordination_graph"
TASKS = {"smoke": ("coord_pairs",), "paper": SUITE}
ALGORITHMS = {k: common.LABELS[k] for k in ("dcg", "decqn", "dac_ac")}
ORDER = ("DCG coupling", "DCG knn", "DCG full", "DecQN_N", "DAC-AC coupling")


def arm(row) -> str:
    """An arm's label: the algorithm, and its strategy where it has a graph."""
    return row["algorithm"] if row["strategy.name"] == "empty" else f"{row['algorithm']} {row['strategy.name']}"


def final_runs(frame: pd.DataFrame) -> pd.DataFrame:
    """One row per run: task, arm, seed, final return, run directory."""
    last = common.last_evaluations(frame)
    last = last.assign(arm=last.apply(arm, axis=1), final_return=last["return"])
    return last[["task", "arm", "seed", "final_return", "run"]]


def summary_table(runs: pd.DataFrame, order: list[str], bounds: dict[str, dict], kind: str = "ci") -> pd.DataFrame:
    """Arm by task: the final return over seeds (95% t-interval, or `kind="std"`), then the mean share of the optimum's advantage over
    uniform random play, (R - random) / (optimum - random), in percent."""
    runs = runs.sort_values("seed")
    arms = [a for a in ORDER if a in set(runs["arm"])] + sorted(set(runs["arm"]) - set(ORDER))
    table = pd.DataFrame({"arm": arms})
    for task in order:
        groups = dict(tuple(runs[runs["task"] == task].groupby("arm")))
        optimum, random = bounds[task]["optimum"], bounds[task]["random"]
        table[task] = [
            f"{common.spread(groups[a]['final_return'], kind=kind)}; {100 * (groups[a]['final_return'].mean() - random) / (optimum - random):.0f}%"
            if a in groups else "-" for a in arms]
    table.loc[len(table)] = ["optimum; uniform random"] + [
        f"{bounds[t]['optimum']:.1f}; {bounds[t]['random']:.1f}" for t in order]
    return table


def main(argv=None) -> int:
    args = studies.parser(__doc__.split("\n\n")[0]).parse_args(argv)
    frame, order = studies.curves(args, NAME, TASKS, ALGORITHMS, ["strategy.name"], SUITE,
                                  {task: [f"k={k}"] for task, k in DEGREE.items()})
    runs = final_runs(frame)
    bounds = {}
    sns.set_theme(style="whitegrid", context="paper", font_scale=1.0)
    fig, axes = plt.subplots(1, len(order), figsize=(4.6 * len(order), 3.4), squeeze=False)
    for ax, task_label in zip(axes[0], order):
        task_runs = runs[runs["task"] == task_label]
        task = next(t for t in ENV_NAMES if common.task_label(t) == task_label)
        summary = api.coordination_summary(api.resume_config(task_runs["run"].iloc[0]))  # as the runs played it
        bounds[task_label] = summary
        arms = [a for a in ORDER if a in set(task_runs["arm"])]
        sns.barplot(data=task_runs, y="arm", x="final_return", order=arms, errorbar=None, color="#9ecae1", ax=ax)
        sns.stripplot(data=task_runs, y="arm", x="final_return", order=arms, color="black", size=3, ax=ax)
        ax.axvline(summary["optimum"], color="green", linestyle="--", linewidth=1, label="optimum")
        ax.axvline(summary["random"], color="grey", linestyle=":", linewidth=1, label="uniform random")
        ax.set(title=f"{task} (k={DEGREE.get(task, '?')})", xlabel="final evaluation return", ylabel="")
        ax.legend(fontsize=7, frameon=False, loc="lower right")
    fig.tight_layout()
    table = runs.drop(columns=["run"]).sort_values(["task", "arm", "seed"]).reset_index(drop=True)
    common.write_figure(fig, table, args.out, NAME)
    plt.close(fig)
    print(f"### final return; share of the optimum's advantage over uniform play\n\n"
          f"{common.markdown(summary_table(runs, order, bounds, args.spread))}\n")
    return 0


if __name__ == "__main__":
    common.main_guard(main)

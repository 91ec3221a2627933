"""Conditioning sets chosen from data (strategy=adaptive) beside the fixed rules and the kinematic tree.

Per task, left: the final return by |C_i| = k of each strategy (mean with its 95% t-interval over seeds,
--spread std: +-1 std; `others`,
the wide set adaptive selects from, as a dashed line); middle: the influence of a_j on dimension
i's critic that the selection measured (the first selection's matrix, mean over the runs of one
measure); right: the kinematic-tree distance between the actuators' bodies. A panel title gives
how many members of the adaptive sets are among the k kinematically nearest dimensions (ties at
the k-th distance included), per k, for each measure, beside what uniformly drawn sets would score.

    python -m paper_figures.adaptive_sets                  # smoke: the adaptive study on cheetah-run, 2 seeds
    python -m paper_figures.adaptive_sets --scale paper    # cheetah-run and quadruped-walk, 3 seeds
    python -m paper_figures.adaptive_sets --study-arg scale=200k --tasks cheetah_run   # the 200k setting
    python -m paper_figures.adaptive_sets --runs studies/adaptive_cheetah_run_smoke
"""
from __future__ import annotations

import json
from pathlib import Path

import matplotlib
import numpy as np
import pandas as pd
import seaborn as sns

from framework import api
from paper_figures import common, studies

matplotlib.use("Agg")  # files only
import matplotlib.pyplot as plt  # noqa: E402  (after the backend)

TASKS = {"smoke": ("cheetah_run",), "paper": ("cheetah_run", "quadruped_walk")}
ALGORITHMS = {"dac_ac": common.ALGORITHMS["dac_ac"]}
NAME = "adaptive_sets"
FIXED = ("knn", "kinematic", "random")
ENV_NAMES = sorted(p.stem for p in (api.CONF_DIR / "env").glob("*.yaml"))


def label(row) -> str:
    return f"adaptive ({row['strategy.measure']})" if row["strategy.name"] == "adaptive" else row["strategy.name"]


def final_returns(frame: pd.DataFrame) -> pd.DataFrame:
    """One row per run: task, strategy label, k, seed, the last evaluation's return, its directory."""
    last = common.last_evaluations(frame)
    last = last.assign(strategy=last.apply(label, axis=1), final_return=last["return"])
    return last[["task", "strategy", "k", "seed", "final_return", "run"]]


def first_selection(run: str) -> dict | None:
    path = Path(run) / "conditioning.jsonl"
    if not path.is_file():
        return None
    lines = path.read_text().splitlines()
    return json.loads(lines[0]) if lines else None


def kinematic_overlap(sets: list[list[int]], distances: np.ndarray, k: int) -> float:
    """The fraction of (i, j in C_i) with j among i's k nearest in the tree (ties at the k-th included)."""
    hits = total = 0
    for i, chosen in enumerate(sets):
        others = np.delete(distances[i], i)
        kth = np.sort(others)[min(k, len(others)) - 1]
        hits += sum(distances[i, j] <= kth for j in chosen)
        total += len(chosen)
    return hits / total if total else float("nan")


def chance_overlap(distances: np.ndarray, k: int) -> float:
    """kinematic_overlap's expectation for C_i drawn uniformly: per i, the share of the others within
    the k-th smallest distance."""
    shares = []
    for i in range(len(distances)):
        others = np.delete(distances[i], i)
        shares.append(np.mean(others <= np.sort(others)[min(k, len(others)) - 1]))
    return float(np.mean(shares))


def selections(runs: pd.DataFrame, distances: np.ndarray | None) -> tuple[pd.DataFrame, dict]:
    """Per adaptive run its overlap with the tree; per measure the mean first-selection influence."""
    rows, influence = [], {}
    for _, run in runs[runs["strategy"].str.startswith("adaptive")].iterrows():
        record = first_selection(run["run"])
        if record is None:
            continue
        influence.setdefault(run["strategy"], []).append(np.asarray(record["influence"]))
        overlap = kinematic_overlap(record["sets"], distances, int(run["k"])) if distances is not None else np.nan
        rows.append({"run": run["run"], "overlap": overlap})
    return pd.DataFrame(rows, columns=["run", "overlap"]), {m: np.mean(v, axis=0) for m, v in influence.items()}


def draw_task(axes, runs: pd.DataFrame, spec, influence: dict, task_label: str, spread: str = "ci") -> None:
    left, middle, right = axes
    varying = runs[runs["strategy"] != "others"]
    order = [s for s in ("adaptive (sensitivity)", "adaptive (weights)", *FIXED) if s in set(varying["strategy"])]
    sns.lineplot(data=varying, x="k", y="final_return", hue="strategy", hue_order=order, marker="o",
                 estimator="mean", errorbar=common.errorbar_of(spread), err_style="bars", ax=left)
    wide = runs[runs["strategy"] == "others"]["final_return"]
    if len(wide):
        left.axhline(wide.mean(), color="grey", linestyle="--", label="others (all N-1)")
    left.set(title=task_label, xlabel="|C_i| = k", ylabel="final evaluation return",
             xticks=sorted(varying["k"].unique()))
    left.legend(fontsize=7, frameon=False)
    names = list(spec.actuator_names)
    measure = "adaptive (sensitivity)" if "adaptive (sensitivity)" in influence else next(iter(influence), None)
    if measure is not None:
        matrix = influence[measure].copy()
        np.fill_diagonal(matrix, np.nan)
        sns.heatmap(matrix, ax=middle, cmap="viridis", xticklabels=names, yticklabels=names, square=True,
                    cbar_kws={"shrink": 0.7})
        middle.set(title=f"influence of a_j on Q_i, {measure.split('(')[1].rstrip(')')}", xlabel="j", ylabel="i")
    if spec.tree_distances is not None:
        sns.heatmap(np.asarray(spec.tree_distances), ax=right, cmap="magma_r", annot=len(names) <= 12, fmt="d",
                    xticklabels=names, yticklabels=names, square=True, cbar_kws={"shrink": 0.7})
        right.set(title="kinematic-tree distance", xlabel="j", ylabel="i")
    for ax in (middle, right):
        ax.tick_params(labelsize=6)


def main(argv=None) -> int:
    args = studies.parser(__doc__.split("\n\n")[0]).parse_args(argv)
    frame, order = studies.curves(args, "adaptive", TASKS, ALGORITHMS, ["strategy.name", "strategy.measure", "k"],
                                  TASKS["paper"])
    runs = final_returns(frame)
    if not runs["strategy"].str.startswith("adaptive").any():
        raise common.FigureError("no strategy=adaptive runs (the adaptive study's) under the runs given")
    sns.set_theme(style="whitegrid", context="paper", font_scale=1.0)
    fig, axes = plt.subplots(len(order), 3, figsize=(15, 4.4 * len(order)), squeeze=False)
    tables = []
    for row, task_label in enumerate(order):
        task_runs = runs[runs["task"] == task_label]
        task = next(t for t in ENV_NAMES if common.task_label(t) == task_label)
        spec = api.env_spec(api.compose([f"env={task}"]))
        distances = np.asarray(spec.tree_distances) if spec.tree_distances is not None else None
        overlap, influence = selections(task_runs, distances)
        task_runs = task_runs.merge(overlap, on="run", how="left")
        draw_task(axes[row], task_runs, spec, influence, task_label, args.spread)
        by_k = task_runs.dropna(subset=["overlap"]).groupby(["strategy", "k"])["overlap"].mean()
        chance = {int(k): chance_overlap(distances, int(k)) for k in task_runs["k"].unique() if k > 0} \
            if distances is not None else {}
        lines = [f"{strategy}: " + ", ".join(f"k={k} {v:.0%} ({chance.get(int(k), np.nan):.0%})"
                                            for (s, k), v in by_k.items() if s == strategy)
                 for strategy in dict.fromkeys(s for s, _ in by_k.index)]
        axes[row][0].set_title(task_label + "\nadaptive sets in the tree's k nearest (uniform sets):\n" + "\n".join(lines),
                               fontsize=8)
        task_runs = task_runs.assign(chance_overlap=task_runs["k"].map(
            lambda k: chance.get(int(k), np.nan)).where(task_runs["overlap"].notna()))
        tables.append(task_runs.drop(columns=["run"]))
    fig.tight_layout()
    table = pd.concat(tables).sort_values(["task", "strategy", "k", "seed"]).reset_index(drop=True)
    common.write_figure(fig, table, args.out, NAME)
    plt.close(fig)
    return 0


if __name__ == "__main__":
    common.main_guard(main)

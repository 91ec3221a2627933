"""Conditioning on the coordination tasks, where the right C_i is known (framework/envs/COORDINATION.md).

Per task, left: the final return of each strategy at k = the task's degree (mean with its 95%
t-interval over seeds, --spread std: +-1 std; one dot per seed; the task's optimum and uniform random play as lines); middle: the influence of a_j
on dimension i's critic at the selection (the first selection's matrix, mean over the runs of one
measure: the settled interaction runs where there are such, else the interaction runs); right: the
coupling graph G. The left panel's title gives each adaptive measure's recovery at the selection step: the share of chosen members in G_i
(precision), mean over seeds. The table holds every run's final return and its selection's
precision and recall. A second table, coordination_checks.csv (also printed), holds the recovery of
the sets each check of a settled run would have chosen, by step: what a fixed selection at that
step would have found on the same critic (up to the replay batch the measure drew). Runs that note
every check without settling (`strategy.settle_checks` above the number of checks: the record arm of
`strategy.settle_margin`) are replayed under the settled rule at each margin of --margins
(coordination_settle.csv, also printed): the step and recovery of the selection each margin would have
made, exact up to that step since a settled run trains the same until it selects.

    python -m paper_figures.coordination                  # smoke: the coordination study on coord_pairs, 3 seeds
    python -m paper_figures.coordination --tasks coord_pairs coord_chain coord_hub coord_blocks   # the suite
    python -m paper_figures.coordination --scale paper    # the suite at 100k steps
    python -m paper_figures.coordination --runs studies   # runs made anywhere (every study directory below)
    python -m paper_figures.coordination --runs settle --margins 0 0.1 0.2   # the settled rule replayed at margins

Each task's study runs at k = the task's degree (DEGREE; COORDINATION.md's structure table).
"""
from __future__ import annotations

import functools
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

SUITE = ("coord_pairs", "coord_chain", "coord_hub", "coord_blocks")
TASKS = {"smoke": ("coord_pairs",), "paper": SUITE}
DEGREE = {"coord_pairs": 1, "coord_chain": 2, "coord_hub": 1, "coord_blocks": 3}  # at the tasks' defaults (blocks of 4)
ALGORITHMS = {"dac_ac": common.ALGORITHMS["dac_ac"]}
NAME = "coordination"
ORDER = ("coupling", "adaptive (interaction)", "adaptive (interaction, settled)", "adaptive (sensitivity)", "adaptive (weights)", "others", "knn",
         "random", "empty")
KEYS = ["strategy.name", "strategy.measure", "strategy.select_when", "strategy.select_at", "strategy.settle_margin",
        "strategy.settle_checks", "k"]  # what a label reads
MARGINS = (0.0, 0.05, 0.1, 0.2, 0.3)  # the replay's default margins
REPLAY_CHECKS = 3  # the settled rule's checks in a row in the replay (strategy.settle_checks' default)
ENV_NAMES = sorted(p.stem for p in (api.CONF_DIR / "env").glob("coord_*.yaml"))


def strategy_order(labels) -> list[str]:
    """ORDER's labels present, with any other (adaptive at another fixed step) after the first, by name."""
    order = [s for s in ORDER if s in set(labels)]
    order[1:1] = sorted(set(labels) - set(ORDER))
    return order


def label(row) -> str:
    if row["strategy.name"] != "adaptive":
        return row["strategy.name"]
    when = ", settled" if row.get("strategy.select_when") == "settled" else ""
    if when and row["settle_margin"] != default_margin():
        when += f" m={row['settle_margin']:g}"
    if when and row["settle_checks"] != REPLAY_CHECKS:
        when += f" {int(row['settle_checks'])} checks"
    if not when and pd.notna(row.get("strategy.select_at")):  # a fixed step other than the default
        when = f", at {int(row['strategy.select_at'])}"
    return f"adaptive ({row['strategy.measure']}{when})"


@functools.cache
def default_margin() -> float:
    """strategy.settle_margin's default (a settled run with another margin says it in its label)."""
    return float(api.compose(["strategy=adaptive", "k=1"]).strategy.settle_margin)


def first_selection(run: str) -> dict | None:
    path = Path(run) / "conditioning.jsonl"
    lines = path.read_text().splitlines() if path.is_file() else []
    return json.loads(lines[0]) if lines else None


def final_runs(frame: pd.DataFrame) -> pd.DataFrame:
    """One row per run: task, strategy label, k, seed, final return, and its first selection's step,
    precision and recall (adaptive runs), its directory."""
    last = common.last_evaluations(frame)
    missing = pd.Series(np.nan, index=last.index)  # a run from before the settled rule's keys: its defaults then
    last["settle_checks"] = last.get("strategy.settle_checks", missing).fillna(REPLAY_CHECKS)
    last["settle_margin"] = last.get("strategy.settle_margin", missing).fillna(0.0)  # the exact-sets rule
    last = last.assign(strategy=last.apply(label, axis=1), final_return=last["return"])
    records = {run: first_selection(run) for run in last["run"]}
    for key in ("step", "precision", "recall"):
        last[f"selection_{key}"] = last["run"].map(lambda r: (records[r] or {}).get(key, np.nan))
    return last[["task", "strategy", "k", "seed", "final_return", "selection_step", "selection_precision",
                 "selection_recall", "settle_checks", "settle_margin", "run"]]


def precision(sets: list[list[int]], graph: np.ndarray) -> float:
    """The share of chosen members j of every C_i that are in G_i (api.recovery's; NaN for no members)."""
    mask = np.zeros(graph.shape, dtype=bool)
    for i, members in enumerate(sets):
        mask[i, members] = True
    value = api.recovery(mask, graph)["precision"]
    return np.nan if value is None else value


def check_recovery(runs: pd.DataFrame, graph: np.ndarray) -> pd.DataFrame:
    """One row per check of each settled run: task, seed, step, the precision of the sets it noted,
    and whether the selection was made there."""
    rows = []
    for _, run in runs[runs["strategy"].str.endswith("settled)")].iterrows():
        record = first_selection(run["run"]) or {}
        for check in record.get("checks", []):
            rows.append({"task": run["task"], "seed": run["seed"], "step": check["step"],
                         "precision": precision(check["sets"], graph), "selected": check["step"] == record["step"]})
    return pd.DataFrame(rows, columns=["task", "seed", "step", "precision", "selected"])


def settle_replay(runs: pd.DataFrame, graph: np.ndarray, margins) -> pd.DataFrame:
    """One row per margin and noting run (a settled run whose record carries every check's margin and
    that never settled before its latest step): the step where the settled rule with that margin and
    REPLAY_CHECKS checks in a row would have selected (api.Settle, the rule itself), else the run's
    own latest-step selection, and the precision of the sets chosen there."""
    rows = []
    for _, run in runs[runs["strategy"].str.contains("settled")].iterrows():
        record = first_selection(run["run"]) or {}
        checks = record.get("checks", [])
        if not checks or "margin" not in checks[0] or checks[-1]["step"] != record["step"]:
            continue
        own = api.Settle(first=checks[0]["step"], every=1, checks=int(run["settle_checks"]), margin=run["settle_margin"])
        if own.settled(checks):  # it settled by its own rule: its checks stop at that step, not at its latest
            continue
        for margin in margins:
            rule = api.Settle(first=checks[0]["step"], every=1, checks=REPLAY_CHECKS, margin=float(margin))
            at = next((t for t in range(len(checks)) if rule.settled(checks[:t + 1])), len(checks) - 1)
            rows.append({"task": run["task"], "seed": run["seed"], "margin": float(margin), "step": checks[at]["step"],
                         "settled": at < len(checks) - 1, "precision": precision(checks[at]["sets"], graph)})
    return pd.DataFrame(rows, columns=["task", "seed", "margin", "step", "settled", "precision"])


def replay_table(replay: pd.DataFrame, order: list[str]) -> pd.DataFrame:
    """Margin by task: mean precision over seeds in percent, each seed's precision and step (* where the
    rule never settled and the latest step selected)."""
    table = pd.DataFrame({"margin": sorted(replay["margin"].unique())})
    for task in order:
        cells = []
        for margin in table["margin"]:
            group = replay[(replay["task"] == task) & (replay["margin"] == margin)].sort_values("seed")
            seeds = ", ".join(f"{p:.0%} at {s}{'' if ok else '*'}"
                              for p, s, ok in zip(group["precision"], group["step"], group["settled"]))
            cells.append(f"{group['precision'].mean():.0%} ({seeds})" if len(group) else "-")
        table[task] = cells
    return table


def recovered(group: pd.DataFrame, kind: str = "ci") -> str:
    """An adaptive arm's precision at its selection over seeds, in percent, with the selection steps."""
    steps = ", ".join(str(int(v)) for v in group["selection_step"])
    return f"{common.spread(group['selection_precision'] * 100, 0, kind=kind)} % at steps {steps}"


def chance(graph: np.ndarray) -> float:
    """The precision of sets drawn uniformly from the other dimensions: mean_i |G_i| / (N - 1)."""
    return float(graph.sum(1).mean() / (len(graph) - 1))


def summary_tables(runs: pd.DataFrame, order: list[str], graphs: dict[str, np.ndarray],
                   kind: str = "ci") -> tuple[pd.DataFrame, pd.DataFrame]:
    """The returns (strategy by task) and the adaptive arms' recovery at their selection (by task;
    the last row what uniformly drawn sets score), for the results page."""
    runs = runs.sort_values("seed")
    strategies = strategy_order(runs["strategy"])
    returns = pd.DataFrame({"strategy": strategies})
    recovery = pd.DataFrame({"strategy": [s for s in strategies if s.startswith("adaptive")]})
    for task in order:
        groups = dict(tuple(runs[runs["task"] == task].groupby("strategy")))
        returns[task] = [common.spread(groups[s]["final_return"], kind=kind) if s in groups else "-"
                         for s in returns["strategy"]]
        recovery[task] = [recovered(groups[s], kind) if s in groups else "-" for s in recovery["strategy"]]
    recovery.loc[len(recovery)] = ["uniformly drawn sets"] + [f"{chance(graphs[task]):.0%}" for task in order]
    return returns, recovery


def mean_influence(runs: pd.DataFrame) -> dict[str, np.ndarray]:
    """Per adaptive measure, the mean over its runs of the first selection's influence matrix."""
    out = {}
    for strategy, group in runs[runs["strategy"].str.startswith("adaptive")].groupby("strategy"):
        matrices = [np.asarray(r["influence"]) for r in map(first_selection, group["run"]) if r is not None]
        if matrices:
            out[strategy] = np.mean(matrices, axis=0)
    return out


def draw_task(axes, runs: pd.DataFrame, graph: np.ndarray, influence: dict, summary: dict, title: str,
              spread: str = "ci") -> None:
    left, middle, right = axes
    order = strategy_order(runs["strategy"])
    sns.barplot(data=runs, y="strategy", x="final_return", order=order, errorbar=common.errorbar_of(spread),
                color="#9ecae1", ax=left)
    sns.stripplot(data=runs, y="strategy", x="final_return", order=order, color="black", size=3, ax=left)
    left.axvline(summary["optimum"], color="green", linestyle="--", linewidth=1, label="optimum")
    left.axvline(summary["random"], color="grey", linestyle=":", linewidth=1, label="uniform random")
    left.set_title(title, fontsize=9)
    left.set(xlabel="final evaluation return", ylabel="")
    left.legend(fontsize=7, frameon=False, loc="lower right")
    preferred = ("adaptive (interaction, settled)", "adaptive (interaction)")
    measure = next((m for m in preferred if m in influence), next(iter(influence), None))
    if measure is not None:
        matrix = influence[measure].copy()
        np.fill_diagonal(matrix, np.nan)
        sns.heatmap(matrix, ax=middle, cmap="viridis", square=True, cbar_kws={"shrink": 0.7})
        middle.set(title=f"influence of a_j on Q_i: {measure.split('(')[1].rstrip(')')}", xlabel="j", ylabel="i")
    sns.heatmap(graph.astype(int), ax=right, cmap="Greys", square=True, cbar=False, linewidths=0.5, linecolor="#ddd")
    right.set(title="coupling graph G (row i = G_i)", xlabel="j", ylabel="i")
    for ax in (middle, right):
        ax.tick_params(labelsize=6)


def main(argv=None) -> int:
    p = studies.parser(__doc__.split("\n\n")[0])
    p.add_argument("--margins", nargs="+", type=float, default=list(MARGINS), metavar="M",
                   help="settle margins to replay the noting runs' checks under (strategy.settle_margin)")
    args = p.parse_args(argv)
    frame, order = studies.curves(args, "coordination", TASKS, ALGORITHMS, KEYS, SUITE,
                                  {task: [f"k={k}"] for task, k in DEGREE.items()})
    runs = final_runs(frame)
    sns.set_theme(style="whitegrid", context="paper", font_scale=1.0)
    fig, axes = plt.subplots(len(order), 3, figsize=(15, 4.4 * len(order)), squeeze=False)
    checks, graphs, replays = [], {}, []
    for row, task_label in enumerate(order):
        task_runs = runs[runs["task"] == task_label]
        task = next(t for t in ENV_NAMES if common.task_label(t) == task_label)
        first_run = task_runs["run"].iloc[0]
        cfg = api.resume_config(first_run)  # the task as the runs played it (their env keys)
        spec = api.env_spec(cfg)
        if spec.coupling is None:
            raise common.FigureError(f"{task}: the runs' env declares no coupling graph")
        summary = api.coordination_summary(cfg)
        recovery = task_runs.dropna(subset=["selection_precision"]).groupby("strategy")["selection_precision"].mean()
        items = [f"{s.split('(')[1].rstrip(')')} {v:.0%}" for s, v in recovery.items()]
        lines = ",\n".join(", ".join(items[i:i + 3]) for i in range(0, len(items), 3))  # three to a line
        title = f"{task_label} (additive share {summary['additive_share']:.2f})" + (
            f"\nchosen members in G_i at the selection:\n{lines}" if lines else "")
        draw_task(axes[row], task_runs, np.array(spec.coupling), mean_influence(task_runs), summary, title,
                  args.spread)
        graphs[task_label] = np.array(spec.coupling)
        checks.append(check_recovery(task_runs, graphs[task_label]))
        replays.append(settle_replay(task_runs, graphs[task_label], args.margins))
    fig.tight_layout()
    table = runs.drop(columns=["run", "settle_checks", "settle_margin"]).sort_values(["task", "strategy", "seed"]).reset_index(drop=True)
    common.write_figure(fig, table, args.out, NAME)
    plt.close(fig)
    returns, recovery = summary_tables(runs, order, graphs, args.spread)
    print(f"### final return\n\n{common.markdown(returns)}\n\n### chosen members in G_i at the selection\n\n"
          f"{common.markdown(recovery)}\n\n{common.cell_note(args.spread)}\n")
    checks = pd.concat(checks, ignore_index=True)
    api.atomic_write_text(args.out / f"{NAME}_checks.csv", checks.to_csv(index=False))
    if len(checks):
        by_step = checks.pivot_table(index=["task", "seed"], columns="step", values="precision")
        print("chosen members in G_i at each check of the settled runs, by step (blank: selected earlier)")
        print(by_step.map(lambda v: f"{v:.2f}" if pd.notna(v) else "").to_string())
    replay = pd.concat(replays, ignore_index=True)
    if len(replay):
        api.atomic_write_text(args.out / f"{NAME}_settle.csv", replay.to_csv(index=False))
        print(f"\n### the settled rule ({REPLAY_CHECKS} checks in a row) replayed at each margin: chosen members in "
              f"G_i at its selection, per seed at its step (* never settled: the latest step)\n\n"
              f"{common.markdown(replay_table(replay, order))}\n")
    return 0


if __name__ == "__main__":
    common.main_guard(main)

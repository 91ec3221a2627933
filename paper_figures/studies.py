"""The ablation figures (3, 4 and 6) read the runs of `ablations` studies: one study directory per
task, `studies/<study>_<task>[_smoke]` (the directory `python -m ablations` uses, so the figure and
the study command share their runs), launched or resumed through `ablations.run_studies`."""
from __future__ import annotations

from pathlib import Path

import ablations
from paper_figures import common

METRICS = {"return": "evaluation return", "q_mean": "critic value (mean Q)"}
# The critic's value of the greedy evaluation actions minus the discounted return that followed
# (framework/value_accuracy.py): positive is over-estimation.
BIAS = {"eval_q_bias": "critic bias (Q - discounted return)"}


def parser(description: str):
    p = common.parser(description)
    p.add_argument("--study-arg", action="append", default=[], metavar="KEY=VALUE",
                   help="an override for the study (seeds=, workers=, storage=, or a framework key for every "
                        "trial), as `python -m ablations` takes it (repeatable)")
    return p


def study_runs(args, study: str, tasks: dict[str, tuple], task_args: dict[str, list[str]] | None = None) -> list[Path]:
    """--runs as given, or each task's study directory after running what it is missing; `task_args`:
    a task's own study overrides (before --study-arg's, which win)."""
    if args.runs is not None:
        common.check_runs_dir(args.runs)
        return [args.runs]
    if args.launcher != "local":
        raise common.FigureError(f"--launcher: this figure runs the {study} study, which submits its own worker "
                                 "jobs: pass --study-arg launcher=slurm --study-arg workers=<N> (and partition=, "
                                 "sbatch=, storage=) instead")
    jobs = []
    for task in args.tasks or tasks[args.scale]:
        overrides = [f"env={task}", f"scale={args.scale}", *(task_args or {}).get(task, []), *args.study_arg,
                     *(["dry_run=true", *([f"bench={args.bench}"] if args.bench else [])] if args.dry_run else [])]
        if args.run_root:
            overrides.append(f"out_dir={args.run_root / f'{study}_{task}_{args.scale}'}")
        jobs.append(overrides)
    paths = ablations.run_studies(study, jobs)  # every task's study checked before any of them runs
    if args.dry_run:
        raise common.PlanOnly
    return paths


def curves(args, study: str, tasks: dict[str, tuple], algorithms, keys, paper_order,
           task_args: dict[str, list[str]] | None = None, metrics=()):
    """The tidy frame of the study runs (task labels in the paper's order) and that order."""
    paths = study_runs(args, study, tasks, task_args)
    frame = common.load_curves(paths, algorithms=algorithms, tasks=args.tasks, keys=keys, metrics=metrics)
    order = [common.task_label(t) for t in common.order_tasks(frame["task"].unique(), paper_order)]
    frame["task"] = frame["task"].map(common.task_label)
    return frame, order


def long_metrics(frame, ids, metrics=METRICS):
    """One row per (run, evaluation, metric): the layout for a grid with a row or column per metric."""
    return frame.melt(id_vars=[*ids, "seed", "env_steps"], value_vars=list(metrics), var_name="metric",
                      value_name="value").assign(metric=lambda f: f["metric"].map(metrics))


def log_critic_axes(grid, metric_labels=(METRICS["q_mean"], BIAS["eval_q_bias"])) -> None:
    """Critic values (and their bias) on a log axis, as the paper plots Q; symmetric-log where some are not positive."""
    for (row, col, _), data in grid.facet_data():
        if not len(data) or not data["metric"].isin(list(metric_labels)).all():
            continue
        values = data["value"].dropna()
        ax = grid.axes[row, col]
        if (values > 0).all():
            ax.set_yscale("log")
        else:
            ax.set_yscale("symlog", linthresh=max(1e-3, float(values.abs().quantile(0.1))))


def final_runs(frame, ids: list[str], metrics):
    """One row per run, its last evaluation: `ids` (e.g. algorithm and a studied key), seed and `metrics`."""
    last = common.last_evaluations(frame)
    return last[["task", *ids, "seed", *metrics]].sort_values(["task", *ids, "seed"]).reset_index(drop=True)


def final_table(runs, task: str, ids: list[str], metrics: dict[str, str], kind: str = "ci", order=None):
    """One task's (`ids`) rows: each of `metrics` over seeds, a t-interval cell (`kind="std"`: the std).
    `order` {id: {value: rank}} sorts an id by rank (e.g. the algorithms in the paper's order)."""
    import pandas as pd

    rows = []
    for values, group in runs[runs["task"] == task].groupby(ids, sort=False):
        group = group.sort_values("seed")
        rows.append({**dict(zip(ids, values)),
                     **{label: common.spread(group[m], kind=kind) for m, label in metrics.items()}})
    ranks = order or {}
    columns = [*ids, *metrics.values()]  # a task without finished runs: no rows, the same columns
    return pd.DataFrame(rows, columns=columns).sort_values(ids, key=lambda c: c.map(ranks[c.name]) if c.name in ranks else c)


def final_figure(runs, tasks: list[str], x: str, hue: str, hue_order, palette, metrics: dict[str, str],
                 spread: str = "ci", xlabel: str | None = None):
    """A row per task, a panel per metric: each metric at the final evaluation against `x`, one line per
    `hue`, the mean over seeds with its 95% t-interval (errorbar_of) as error bars."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import seaborn as sns

    sns.set_theme(style="whitegrid", context="paper", font_scale=1.0)
    fig, axes = plt.subplots(len(tasks), len(metrics), figsize=(4.2 * len(metrics), 3.0 * len(tasks)), squeeze=False)
    for row, task in zip(axes, tasks):
        for ax, (metric, label) in zip(row, metrics.items()):
            sns.pointplot(data=runs[runs["task"] == task], x=x, y=metric, hue=hue, hue_order=hue_order,
                          palette=palette, errorbar=common.errorbar_of(spread), dodge=0.25 if len(hue_order) > 1 else False,
                          markersize=4,
                          linewidth=1.4, ax=ax)
            if metric in BIAS:
                ax.axhline(0.0, color="grey", linewidth=0.8)
            ax.set(title=task, xlabel=xlabel or x, ylabel=label)
            if ax.get_legend() is not None and ax is not axes[0][0]:
                ax.get_legend().remove()
    fig.tight_layout()
    return fig


def write_final(args, name: str, fig, runs, tasks: list[str], heading: str, table) -> None:
    """A final-metrics figure's files (the runs' final rows as its CSV), then per task `### <task>: <heading>`
    and the Markdown of `table(task)` with the note saying what its cells are."""
    import matplotlib.pyplot as plt

    common.write_figure(fig, runs, args.out, name)
    plt.close(fig)
    for task in tasks:
        print(f"### {task}: {heading}\n\n{common.markdown(table(task))}\n\n{common.cell_note(args.spread)}\n")

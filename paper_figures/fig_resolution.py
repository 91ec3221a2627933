"""Growing action resolution: evaluation return and smoothness against environment steps, per task,
for DecQN_N and DAC-AC at a fixed 3-bin grid, a fixed 9-bin grid, grown 2 -> 3 -> 5 -> 9 and 3 -> 5 -> 9
on the linear schedule, and 3 -> 5 -> 9 on the adaptive one (the `resolution` study, with an action
cost); the mean over seeds with its 95% t-interval as a band (--spread std: +-1 std). Rows: the
return, the greedy episodes' mean |a_t - a_(t-1)| (smoothness) and mean |a| (effort), in [-1, 1]
action units. Dotted lines in an arm's colour mark the first evaluation at each of its levels after
the first, labelled with its bins, for the linear arms (an adaptive arm's levels arrive at each
seed's own step). It prints the results page's table: each arm's score (the mean of a run's last four evaluations) and
its action measures over the same evaluations.

    python -m paper_figures.fig_resolution                   # smoke: the resolution study on cheetah-run, 2 seeds
    python -m paper_figures.fig_resolution --scale paper     # cheetah-run and walker-walk, 3 seeds, 1M steps
    python -m paper_figures.fig_resolution --study-arg scale=100k --tasks cheetah_run walker_walk   # RESULTS.md's
    python -m paper_figures.fig_resolution --runs studies/resolution_cheetah_run_smoke
"""
from __future__ import annotations

import pandas as pd

from framework import api
from paper_figures import common, studies

TASKS = {"smoke": ("cheetah_run",), "paper": ("cheetah_run", "walker_walk")}
ALGORITHMS = {"decqn": common.ALGORITHMS["decqn"], "dac_ac": common.ALGORITHMS["dac_ac"]}
METRICS = {"return": "evaluation return", "eval_action_change": "mean |a_t - a_(t-1)|", "eval_action_abs": "mean |a|"}
NAME = "fig_resolution"


ADAPTIVE = " (adaptive)"  # the suffix of an arm grown on the adaptive schedule


def grids_of(frame: pd.DataFrame) -> pd.DataFrame:
    """Each run's grid from its env.bins, resolution.levels and resolution.schedule: `arm` ('fixed 3 bins',
    'grown 2-3-5-9' on the linear schedule, 'grown 3-5-9 (adaptive)'), `schedule` ('fixed', 'linear' or
    'adaptive') and `first_bins` (a grown grid's first level; a fixed grid's bins)."""
    missing = pd.Series(None, index=frame.index, dtype=object)
    levels = frame["resolution.levels"] if "resolution.levels" in frame else missing
    schedules = frame["resolution.schedule"] if "resolution.schedule" in frame else missing

    def grid(bins, grown, schedule) -> tuple[str, str, int]:
        if isinstance(grown, str) and grown.startswith("["):
            grown = grown.strip("[]").split(",")
        if not isinstance(grown, (list, tuple)):
            return f"fixed {int(bins)} bins", "fixed", int(bins)
        values = [int(str(v).strip()) for v in grown]
        schedule = schedule if isinstance(schedule, str) else "linear"
        arm = "grown " + "-".join(map(str, values)) + (ADAPTIVE if schedule == "adaptive" else "")
        return arm, schedule, values[0]

    return pd.DataFrame([grid(*row) for row in zip(frame["env.bins"], levels, schedules)],
                        columns=["arm", "schedule", "first_bins"], index=frame.index)


def tidy(paths) -> pd.DataFrame:
    frame = api.load_runs(list(paths))
    frame = frame.assign(task=common.task_of(frame))
    frame = frame[frame["algo"].isin(list(ALGORITHMS))]
    if frame.empty:
        raise common.FigureError(f"no runs of {', '.join(ALGORITHMS)} under {', '.join(map(str, paths))}")
    repeat = frame["env.action_repeat"] if "env.action_repeat" in frame else 1
    frame = frame.assign(**grids_of(frame), algorithm=frame["algo"].map(ALGORITHMS), env_steps=frame["step"] * repeat,
                         **{"return": frame["eval_return_mean"]}, finished=common.finished(frame))
    columns = ["task", "algorithm", "arm", "schedule", "first_bins", "seed", "env_steps", "bins_active", *METRICS,
               "finished", "run"]
    return frame[columns].sort_values(["task", "algorithm", "arm", "seed", "env_steps"]).reset_index(drop=True)


def level_changes(table: pd.DataFrame) -> dict[str, list[tuple[str, int, int]]]:
    """Per task: (arm, env steps, bins) of the first evaluation at each level after the arm's first,
    for each grown arm on the linear schedule (whose levels come at the same steps for every seed)."""
    changes: dict[str, list[tuple[str, int, int]]] = {}
    for (task, arm), runs in table[table["schedule"] == "linear"].groupby(["task", "arm"]):
        start = int(runs["first_bins"].iloc[0])
        first = runs.groupby("bins_active")["env_steps"].min().sort_index()
        changes.setdefault(task, []).extend((arm, int(step), int(bins)) for bins, step in first.items()
                                            if int(bins) != start)
    return changes


def scores(table: pd.DataFrame, last: int = 4, kind: str = "ci") -> pd.DataFrame:
    """The results page's table: per task, algorithm and arm, each finished run's mean over its `last`
    evaluations (the pages' score) of the return and of the two action measures, over seeds."""
    tail = common.last_evaluations(table, last)
    per_run = tail.groupby(["task", "algorithm", "arm", "seed"], as_index=False)[list(METRICS)].mean()
    rows = []
    for (task, algorithm, arm), runs in per_run.groupby(["task", "algorithm", "arm"], sort=False):
        runs = runs.sort_values("seed")
        rows.append({"task": task, "algorithm": algorithm, "arm": arm, "score": common.spread(runs["return"], kind=kind),
                     **{METRICS[m]: common.spread(runs[m], 3, seeds=False, kind=kind) for m in ("eval_action_change",
                                                                                     "eval_action_abs")}})
    return pd.DataFrame(rows)


def main(argv=None) -> int:
    args = studies.parser(__doc__.split("\n\n")[0]).parse_args(argv)
    table = tidy(studies.study_runs(args, "resolution", TASKS))
    changes = level_changes(table)
    order = common.order_tasks(table["task"].unique(), TASKS["paper"])
    arms = sorted(table["arm"].unique(), key=lambda a: (a.startswith("grown"), len(a), a))
    data = studies.long_metrics(table.drop(columns=["run", "bins_active"]), ["task", "algorithm", "arm"], METRICS)
    palette = common.sequential_palette(arms)
    grid = common.curve_grid(data, y="value", hue="arm", hue_order=arms, palette=palette,
                             style="algorithm", style_order=[a for a in ALGORITHMS.values()
                                                             if a in set(table["algorithm"])],
                             col="task", col_order=order, row="metric", row_order=list(METRICS.values()),
                             spread=args.spread)
    grid.set_titles("{col_name}: {row_name}")
    for (row, col, _), _data in grid.facet_data():
        ax = grid.axes[row, col]
        for arm, step, bins in changes.get(order[col], []):
            ax.axvline(step, color=palette[arm], linestyle=":", linewidth=1)
            if row == 0:
                ax.annotate(f"{bins}", (step, 1.0), xycoords=("data", "axes fraction"), ha="left", va="top",
                            fontsize=8, color=palette[arm])
    grid.set_ylabels("")
    common.write_figure(grid.figure, table.drop(columns=["run"]), args.out, NAME)
    print(common.markdown(scores(table, kind=args.spread)) + "\n\n" + common.cell_note(args.spread))
    return 0


if __name__ == "__main__":
    common.main_guard(main)

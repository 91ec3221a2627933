"""The online learning-curve figures (2 and 5): the six algorithms' evaluation returns per task,
the mean over seeds with its 95% t-interval as a band (--spread std: +-1 std). Both read one run set, `online_<scale>`, laid out <task>/<algo>/s<seed>,
so figure 5's Walker-Run runs at paper scale are figure 2's."""
from __future__ import annotations

from pathlib import Path

from paper_figures import common

# The paper's Figure 2 tasks (REFERENCES.md) and Walker-Run (its Figure 5): 13 in all.
PAPER_TASKS = ("finger_spin", "fish_swim", "cheetah_run", "walker_walk", "walker_run", "quadruped_walk",
               "quadruped_run", "humanoid_stand", "humanoid_walk", "humanoid_run", "dog_walk", "dog_trot", "dog_run")
RUN_SET = "online"


def online_runs(args, tasks: dict[str, tuple]) -> list[Path]:
    """The directories to plot: --runs as given, or the run set after launching what it is missing."""
    if args.runs is not None:
        common.check_runs_dir(args.runs)
        return [args.runs]
    root = args.run_root or args.out / "runs" / f"{RUN_SET}_{args.scale}"
    jobs = common.online_jobs(root, args.scale, args.tasks or tasks[args.scale], common.ALGORITHMS)
    common.ensure_runs(jobs, common.Launcher.from_args(args), args.dry_run, args.bench)
    return [job.run_dir for job in jobs]


def curves(args, tasks: dict[str, tuple], any_task: bool):
    """The tidy frame of the figure's runs (tasks in the paper's order), and that order.
    `any_task`: with --runs, plot every task found there (figure 2), not only the scale's (figure 5)."""
    paths = online_runs(args, tasks)
    wanted = args.tasks or (None if args.runs is not None and any_task else tasks[args.scale])
    frame = common.load_curves(paths, tasks=wanted)
    order = common.order_tasks(frame["task"].unique(), PAPER_TASKS)
    frame["task"] = frame["task"].map(common.task_label)
    return frame, [common.task_label(t) for t in order]


def plot_returns(frame, task_order, col_wrap: int, spread: str = "ci"):
    palette = common.algorithm_palette()
    hue_order = [a for a in common.ALGORITHMS.values() if a in set(frame["algorithm"])]
    grid = common.curve_grid(frame, y="return", hue="algorithm", hue_order=hue_order, palette=palette,
                             col_order=task_order, col_wrap=min(col_wrap, len(task_order)), spread=spread)
    grid.set_titles("{col_name}")
    grid.set_ylabels("evaluation return")
    return grid.figure


def csv_frame(frame):
    """Exactly the plotted numbers: one row per (task, algorithm, seed, step)."""
    return frame[["task", "algorithm", "seed", "env_steps", "return"]].sort_values(
        ["task", "algorithm", "seed", "env_steps"]).reset_index(drop=True)

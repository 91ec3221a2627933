"""Figure 4: DAC-AC by context size |C_i| (the k dimensions nearest to i by index): evaluation
returns (top) and critic values (bottom) per task, the mean over seeds with its 95% t-interval as a band (--spread std: +-1 std).

    python -m paper_figures.fig4_context_size                # smoke: the context_size study on cheetah-run, 2 seeds
    python -m paper_figures.fig4_context_size --scale paper  # Quadruped-Walk, Quadruped-Run, Dog-Walk, 3 seeds
    python -m paper_figures.fig4_context_size --runs studies/context_size_quadruped_walk

The study also runs kinematic-tree and random neighbours at the same sizes (controls the paper
does not show); this figure plots the index-neighbour (knn) runs, as the paper's does.
"""
from __future__ import annotations

from paper_figures import common, studies

TASKS = {"smoke": ("cheetah_run",), "paper": ("quadruped_walk", "quadruped_run", "dog_walk")}
ALGORITHMS = {"dac_ac": common.ALGORITHMS["dac_ac"]}
STRATEGY = "knn"
NAME = "fig4_context_size"


def main(argv=None) -> int:
    args = studies.parser(__doc__.split("\n\n")[0]).parse_args(argv)
    frame, order = studies.curves(args, "context_size", TASKS, ALGORITHMS, ["strategy.name", "k"], TASKS["paper"])
    frame = frame[frame["strategy.name"] == STRATEGY]
    if frame.empty:
        raise common.FigureError(f"no DAC-AC runs with strategy={STRATEGY} (the context_size study's |C_i| runs)")
    table = frame.rename(columns={"k": "context_size"})[["task", "context_size", "seed", "env_steps", "return",
                                                         "q_mean"]]
    table = table.sort_values(["task", "context_size", "seed", "env_steps"]).reset_index(drop=True)
    sizes = sorted(table["context_size"].unique())
    data = studies.long_metrics(table.assign(context=table["context_size"].map(lambda k: f"|C_i| = {k}")),
                                ["task", "context"])
    labels = [f"|C_i| = {k}" for k in sizes]
    grid = common.curve_grid(data, y="value", hue="context", hue_order=labels,
                             palette=common.sequential_palette(labels),
                             col="task", col_order=order, row="metric", row_order=list(studies.METRICS.values()),
                             spread=args.spread)
    grid.set_titles("{col_name}")
    for (row, col, _), _data in grid.facet_data():
        grid.axes[row, col].set_ylabel(list(studies.METRICS.values())[row] if col == 0 else "")
        if row == 1:
            grid.axes[row, col].set_title("")
    studies.log_critic_axes(grid)
    common.write_figure(grid.figure, table, args.out, NAME)
    return 0


if __name__ == "__main__":
    common.main_guard(main)

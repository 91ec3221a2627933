"""Figure 3: DecQN_N, REValueD, DAC-AC and DAC-DDPG with and without LayerNorm in the critic:
evaluation returns (left), critic values on a log axis (middle; symmetric-log where some are not
positive) and, right, the critic's bias: its value of the greedy evaluation actions minus the
discounted return that followed (eval_q_bias, framework/value_accuracy.py; symmetric-log), the
mean over seeds with its 95% t-interval as a band (--spread std: +-1 std). Runs written before
metrics.csv had eval_q_bias are drawn without the right panel.

    python -m paper_figures.fig3_layer_norm                  # smoke: the layer_norm study on cheetah-run, 2 seeds
    python -m paper_figures.fig3_layer_norm --scale paper    # Dog-Walk, 1M steps, 5 seeds
    python -m paper_figures.fig3_layer_norm --runs studies/layer_norm_dog_walk
"""
from __future__ import annotations

from paper_figures import common, studies

TASKS = {"smoke": ("cheetah_run",), "paper": ("dog_walk",)}
ALGORITHMS = {k: common.ALGORITHMS[k] for k in ("decqn", "revalued", "dac_ac", "dac_ddpg")}
LAYER_NORM = {True: "with LayerNorm", False: "without LayerNorm"}
NAME = "fig3_layer_norm"


def main(argv=None) -> int:
    args = studies.parser(__doc__.split("\n\n")[0]).parse_args(argv)
    frame, order = studies.curves(args, "layer_norm", TASKS, ALGORITHMS, ["critic.layer_norm"], TASKS["paper"],
                                  metrics=list(studies.BIAS))
    frame = frame.rename(columns={"critic.layer_norm": "layer_norm"})
    metrics = studies.METRICS | (studies.BIAS if frame["eval_q_bias"].notna().any() else {})
    table = frame[["task", "algorithm", "layer_norm", "seed", "env_steps", *metrics]].sort_values(
        ["task", "algorithm", "layer_norm", "seed", "env_steps"]).reset_index(drop=True)
    data = studies.long_metrics(table.assign(layer_norm=table["layer_norm"].map(LAYER_NORM)),
                                ["task", "algorithm", "layer_norm"], metrics)
    hue_order = [a for a in ALGORITHMS.values() if a in set(data["algorithm"])]
    grid = common.curve_grid(data, y="value", hue="algorithm", hue_order=hue_order, palette=common.algorithm_palette(),
                             col="metric", col_order=list(metrics.values()), row="task", row_order=order,
                             style="layer_norm",
                             style_order=[s for s in LAYER_NORM.values() if s in set(data["layer_norm"])],
                             spread=args.spread)
    grid.set_titles("{row_name}")
    grid.set_ylabels("")
    for (row, col, _), _data in grid.facet_data():
        grid.axes[row, col].set_ylabel(list(metrics.values())[col])
    studies.log_critic_axes(grid)
    grid.figure.subplots_adjust(wspace=0.45)  # room for the log panels' tick labels and its y label
    common.write_figure(grid.figure, table, args.out, NAME)
    return 0


if __name__ == "__main__":
    common.main_guard(main)

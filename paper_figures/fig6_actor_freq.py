"""Figure 6: DAC-AC by actor-update frequency (critic updates per actor update), evaluation
returns per task, the mean over seeds with its 95% t-interval as a band (--spread std: +-1 std).

    python -m paper_figures.fig6_actor_freq                  # smoke: the actor_freq study on cheetah-run, 2 seeds
    python -m paper_figures.fig6_actor_freq --scale paper    # Quadruped-Walk (the study's task), 5 seeds
    python -m paper_figures.fig6_actor_freq --runs studies/actor_freq_quadruped_walk
"""
from __future__ import annotations

from paper_figures import common, studies

TASKS = {"smoke": ("cheetah_run",), "paper": ("quadruped_walk",)}
ALGORITHMS = {"dac_ac": common.ALGORITHMS["dac_ac"]}
NAME = "fig6_actor_freq"


def main(argv=None) -> int:
    args = studies.parser(__doc__.split("\n\n")[0]).parse_args(argv)
    frame, order = studies.curves(args, "actor_freq", TASKS, ALGORITHMS, ["actor_freq"], TASKS["paper"])
    table = frame[["task", "actor_freq", "seed", "env_steps", "return"]].sort_values(
        ["task", "actor_freq", "seed", "env_steps"]).reset_index(drop=True)
    freqs = sorted(table["actor_freq"].unique())
    labels = {f: f"actor every {f}" for f in freqs}
    data = table.assign(actor=table["actor_freq"].map(labels))
    grid = common.curve_grid(data, y="return", hue="actor", hue_order=list(labels.values()),
                             palette=common.sequential_palette(labels.values()),
                             col_order=order, col_wrap=min(3, len(order)), spread=args.spread)
    grid.set_titles("{col_name}")
    grid.set_ylabels("evaluation return")
    common.write_figure(grid.figure, table, args.out, NAME)
    return 0


if __name__ == "__main__":
    common.main_guard(main)

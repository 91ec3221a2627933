"""Figure 5: Walker-Run, the six algorithms, the mean over seeds with its 95% t-interval as a band (--spread std: +-1 std).

    python -m paper_figures.fig5_walker_run                  # smoke: 10k steps, 2 seeds
    python -m paper_figures.fig5_walker_run --scale paper    # 1M steps, 5 seeds (figure 2's runs)
"""
from __future__ import annotations

from paper_figures import common, online

TASKS = {"smoke": ("walker_run",), "paper": ("walker_run",)}
NAME = "fig5_walker_run"


def main(argv=None) -> int:
    args = common.parser(__doc__.split("\n\n")[0]).parse_args(argv)
    frame, order = online.curves(args, TASKS, any_task=False)
    fig = online.plot_returns(frame, order, col_wrap=3, spread=args.spread)
    common.write_figure(fig, online.csv_frame(frame), args.out, NAME)
    return 0


if __name__ == "__main__":
    common.main_guard(main)

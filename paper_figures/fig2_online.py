"""Figure 2: evaluation returns on the DMC tasks for TD3, SAC, DecQN_N, REValueD, DAC-AC and
DAC-DDPG, the mean over seeds with its 95% t-interval as a band (--spread std: +-1 std), one panel per task.

    python -m paper_figures.fig2_online                     # smoke: 3 cheap tasks, 10k steps, 2 seeds
    python -m paper_figures.fig2_online --scale paper --launcher slurm --partition gpu   # 13 tasks x 6 x 5 seeds, 1M steps
    python -m paper_figures.fig2_online --runs multirun/2026-01-01_00-00-00     # plot runs made elsewhere
"""
from __future__ import annotations

from paper_figures import common, online

TASKS = {"smoke": ("cartpole_swingup", "finger_spin", "cheetah_run"), "paper": online.PAPER_TASKS}
NAME = "fig2_online"


def main(argv=None) -> int:
    args = common.parser(__doc__.split("\n\n")[0]).parse_args(argv)
    frame, order = online.curves(args, TASKS, any_task=True)
    fig = online.plot_returns(frame, order, col_wrap=5 if len(order) > 6 else 3, spread=args.spread)
    common.write_figure(fig, online.csv_frame(frame), args.out, NAME)
    return 0


if __name__ == "__main__":
    common.main_guard(main)

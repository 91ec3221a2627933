"""The ensemble size K: what K critic members buy, and for which method (the ensemble study: DecQN_N
and DAC-AC with `torso_heads`, K = 1, 2, 4, 10).

Per task, against K: the final evaluation return, the critic's bias at the final evaluation (its value
of the greedy evaluation actions minus the discounted return that followed: eval_q_bias,
framework/value_accuracy.py; positive is over-estimation) and its absolute error (eval_q_abs_error),
the mean over seeds with its 95% t-interval as error bars (--spread std: +-1 std). The table prints
each (method, K) cell over seeds.

    python -m paper_figures.fig_ensemble                       # smoke: the ensemble study on cheetah-run, 10k steps
    python -m paper_figures.fig_ensemble --study-arg scale=50k # the study's 50k scale (give --scale smoke)
    python -m paper_figures.fig_ensemble --runs <dir>          # runs made anywhere (study directories below)
"""
from __future__ import annotations

from paper_figures import common, studies

NAME = "fig_ensemble"
STUDY = "ensemble"
TASKS = {"smoke": ("cheetah_run",), "paper": ("cheetah_run", "coord_pairs")}
ALGORITHMS = {k: common.ALGORITHMS[k] for k in ("decqn", "dac_ac")}
FINAL = {"return": "final return", "eval_q_bias": "critic bias (Q - discounted return)",
         "eval_q_abs_error": "critic |Q - discounted return|"}
IDS = ["algorithm", "K"]


def final_runs(frame):
    """One row per run: task, algorithm, K, seed and the FINAL metrics at its last evaluation."""
    return studies.final_runs(frame.rename(columns={"critic.ensemble": "K"}), IDS, FINAL)


def summary_table(runs, task: str, kind: str = "ci"):
    """(method, K) rows of one task, DecQN_N first: each FINAL metric over seeds."""
    ranks = {"algorithm": {a: i for i, a in enumerate(ALGORITHMS.values())}}
    return studies.final_table(runs, task, IDS, FINAL, kind, ranks).rename(columns={"algorithm": "method"})


def main(argv=None) -> int:
    args = studies.parser(__doc__.split("\n\n")[0]).parse_args(argv)
    frame, order = studies.curves(args, STUDY, TASKS, ALGORITHMS, ["critic.ensemble"], TASKS["paper"],
                                  metrics=["eval_q_bias", "eval_q_abs_error"])
    runs = final_runs(frame)
    hue_order = [a for a in ALGORITHMS.values() if a in set(runs["algorithm"])]
    fig = studies.final_figure(runs, order, "K", "algorithm", hue_order, common.algorithm_palette(), FINAL,
                               args.spread, xlabel="critic members K")
    studies.write_final(args, NAME, fig, runs, order,
                        "final return and the critic's value accuracy at the final evaluation, by K",
                        lambda task: summary_table(runs, task, args.spread))
    return 0


if __name__ == "__main__":
    common.main_guard(main)

"""The |C_i| curve over its whole range: DAC-AC with |C_i| = k from 0 (a decoupled critic) to N-1
(every other dimension), the k nearest by index (knn), k drawn at random, and on the coordination
suite the adaptive strategy (the scaling_curve study).

Per task, against k: the final evaluation return, the critic's mean Q and its bias at the final
evaluation (its value of the greedy evaluation actions minus the discounted return that followed:
eval_q_bias, framework/value_accuracy.py), the mean over seeds with its 95% t-interval as error bars
(--spread std: +-1 std). k = 0 is knn's point alone (every strategy's C_i is empty there). The table
prints each (strategy, k) cell over seeds.

    python -m paper_figures.scaling_curve                    # smoke: the study on coord_pairs, every k, 3 seeds
    python -m paper_figures.scaling_curve --tasks coord_pairs coord_blocks
    python -m paper_figures.scaling_curve --tasks quadruped_walk --study-arg scale=quadruped   # N=12: k in 0, 1, 2, 4, 8, 11
    python -m paper_figures.scaling_curve --runs <dir>       # runs made anywhere (study directories below)
"""
from __future__ import annotations

from paper_figures import common, studies

NAME = "scaling_curve"
TASKS = {"smoke": ("coord_pairs",), "paper": ("coord_pairs", "coord_blocks", "quadruped_walk")}
ALGORITHMS = {"dac_ac": common.ALGORITHMS["dac_ac"]}
FINAL = {"return": "final return", "q_mean": "critic value (mean Q)", "eval_q_bias": "critic bias (Q - discounted return)"}
STRATEGIES = ("knn", "random", "adaptive")
IDS = ["strategy", "k"]


def final_runs(frame):
    """One row per run: task, strategy, k, seed and the FINAL metrics at its last evaluation."""
    return studies.final_runs(frame.rename(columns={"strategy.name": "strategy"}), IDS, FINAL)


def summary_table(runs, task: str, kind: str = "ci"):
    """(strategy, k) rows of one task, knn first, k rising: each FINAL metric over seeds."""
    ranks = {"strategy": {s: i for i, s in enumerate(STRATEGIES)}}
    return studies.final_table(runs, task, IDS, FINAL, kind, ranks)


def main(argv=None) -> int:
    args = studies.parser(__doc__.split("\n\n")[0]).parse_args(argv)
    frame, order = studies.curves(args, NAME, TASKS, ALGORITHMS, ["strategy.name", "k"], TASKS["paper"],
                                  metrics=["eval_q_bias"])
    runs = final_runs(frame)
    hue_order = [s for s in STRATEGIES if s in set(runs["strategy"])] + sorted(set(runs["strategy"]) - set(STRATEGIES))
    fig = studies.final_figure(runs, order, "k", "strategy", hue_order, None, FINAL, args.spread,
                               xlabel="|C_i| = k")
    studies.write_final(args, NAME, fig, runs, order, "final return and critic values by |C_i| = k",
                        lambda task: summary_table(runs, task, args.spread))
    return 0


if __name__ == "__main__":
    common.main_guard(main)

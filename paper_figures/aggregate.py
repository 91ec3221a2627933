"""Aggregate statistics over figure 2's runs (not in the paper; after Agarwal et al. 2021, "Deep RL
at the edge of the statistical precipice"): per algorithm, the interquartile mean (IQM), the mean
and the optimality gap of normalised final returns across tasks and seeds with stratified bootstrap
95% intervals, performance profiles (the fraction of runs scoring above tau) with their intervals,
and the probability of improvement P(X > Y) of DAC-AC over DecQN_N (--improvement X Y), per task
and over all tasks, with its interval.

    python -m paper_figures.aggregate                      # smoke: figure 2's smoke runs
    python -m paper_figures.aggregate --scale paper        # the 13 tasks x 6 algorithms x 5 seeds
    python -m paper_figures.aggregate --runs DIR --normalise dmc
    python -m paper_figures.aggregate --scores paper_figures/scores/200k.csv   # from a table of scores, no runs

A run's score is its final evaluation return (the last row of metrics.csv) over a per-task
reference: `best` (default), the best mean final return of any algorithm on that task in the
data, so the best algorithm of each task scores 1; or `dmc`, 1000, the most a DeepMind Control
episode can return (1000 steps of reward at most 1). `--scores FILE` reads the final returns (or
any per-run score) from a CSV instead, one row per run with columns task, algorithm (a label:
DecQN_N, DAC-AC, ...), seed and final_return (`#` lines are comments): a results table whose runs are
gone, or another paper's per-seed numbers.

rliable 1.2 is not used: its `library` module (bootstrap intervals, profiles) imports `arch`,
which fails to import under pandas 3 (arch 7.2: "deprecate_kwarg() missing 1 required positional
argument"), so the few functions are written here with numpy and scipy. The IQM is rliable's
definition (scipy's trim_mean cutting 25% from each end of all runs pooled), the bootstrap
resamples the runs of each task with replacement (stratified by task), and intervals are percentile
intervals, as rliable's defaults are. The optimality gap is mean(1 - min(score, 1)): how far the
runs fall short of the reference, lower is better. P(X > Y) is rliable's too: on each task the
fraction of (X run, Y run) pairs in which X's final return is higher, a tie counting 1/2, averaged
over the tasks; its bootstrap resamples X's and Y's runs of each task separately. With 5 seeds a
task has 25 pairs, so one task's P(X > Y) moves in steps of 0.02 and its interval is wide.
"""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
from scipy import stats

from framework import api
from paper_figures import common, fig2_online, online

NAME = "aggregate"
DMC_MAX_RETURN = 1000.0
NORMALISATIONS = ("best", "dmc")
# The claim the paper makes of its method: DAC-AC improves on DecQN_N.
IMPROVEMENT = ("DAC-AC", "DecQN_N")


# -- the statistics (each takes runs along the last axis) ----------------------------------------
def iqm(scores: np.ndarray, axis: int = -1):
    """Interquartile mean: the mean of the middle 50% (int(n/4) cut from each end, as scipy and rliable)."""
    return stats.trim_mean(scores, proportiontocut=0.25, axis=axis)


def mean(scores: np.ndarray, axis: int = -1):
    return np.mean(scores, axis=axis)


def optimality_gap(scores: np.ndarray, axis: int = -1, threshold: float = 1.0):
    """How far the runs fall short of `threshold` on average: mean(threshold - min(score, threshold)),
    rliable's definition (a score above the threshold counts as reaching it; lower is better)."""
    return np.mean(threshold - np.minimum(scores, threshold), axis=axis)


def pair_improvement(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """P(X > Y) on one task from runs x [..., n] and y [..., m]: the fraction of the n * m run pairs in
    which X's run scores higher, a tie counting one half (the Mann-Whitney U statistic over n * m)."""
    diff = x[..., :, None] - y[..., None, :]
    return np.mean((diff > 0) + 0.5 * (diff == 0), axis=(-2, -1))


def probability_of_improvement(x_per_task: list[np.ndarray], y_per_task: list[np.ndarray]) -> float:
    """P(X > Y) as rliable defines it: the average over tasks of each task's pair_improvement."""
    return float(np.mean([pair_improvement(x, y) for x, y in zip(x_per_task, y_per_task)]))


def improvement_interval(x_per_task: list[np.ndarray], y_per_task: list[np.ndarray], reps: int = 2000,
                         confidence: float = 0.95, seed: int = 0) -> tuple[float, float, float]:
    """(P(X > Y), lower, upper): the percentile interval of a stratified bootstrap that resamples, within
    each task, X's runs and Y's runs with replacement, each keeping its number of runs."""
    rng = np.random.default_rng(seed)
    replicates = np.zeros(reps)
    for x, y in zip(x_per_task, y_per_task):
        xs = x[rng.integers(0, len(x), size=(reps, len(x)))]
        ys = y[rng.integers(0, len(y), size=(reps, len(y)))]
        replicates += pair_improvement(xs, ys) / len(x_per_task)
    tail = 100 * (1 - confidence) / 2
    low, high = np.percentile(replicates, [tail, 100 - tail])
    return probability_of_improvement(x_per_task, y_per_task), float(low), float(high)


def stratified_bootstrap(per_task: list[np.ndarray], statistic, reps: int, rng: np.random.Generator) -> np.ndarray:
    """`reps` values of `statistic` over all runs pooled, each from the runs of every task resampled
    with replacement within that task (so every replicate keeps each task's number of runs)."""
    samples = [scores[rng.integers(0, len(scores), size=(reps, len(scores)))] for scores in per_task]
    return statistic(np.concatenate(samples, axis=1), axis=1)


def interval(per_task: list[np.ndarray], statistic, reps: int = 2000, confidence: float = 0.95,
             seed: int = 0) -> tuple[float, float, float]:
    """(point estimate on all runs, lower, upper): the percentile interval of the stratified bootstrap."""
    point = float(statistic(np.concatenate(per_task)))
    replicates = stratified_bootstrap(per_task, statistic, reps, np.random.default_rng(seed))
    tail = 100 * (1 - confidence) / 2
    low, high = np.percentile(replicates, [tail, 100 - tail], axis=0)
    return point, float(low), float(high)


def profile_statistic(taus: np.ndarray):
    """A statistic giving, per tau, the fraction of runs scoring strictly above tau."""
    def fraction_above(scores, axis=-1):
        return np.mean(np.expand_dims(scores, -1) > taus, axis=axis)
    return fraction_above


def performance_profile(per_task: list[np.ndarray], taus: np.ndarray, reps: int = 2000, confidence: float = 0.95,
                        seed: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(fraction of runs above each tau, lower, upper) with stratified bootstrap percentile intervals."""
    statistic = profile_statistic(taus)
    point = statistic(np.concatenate(per_task), axis=0)
    replicates = stratified_bootstrap(per_task, statistic, reps, np.random.default_rng(seed))
    tail = 100 * (1 - confidence) / 2
    low, high = np.percentile(replicates, [tail, 100 - tail], axis=0)
    return point, low, high


# The interval table's statistics, in its order (rliable's three aggregates).
METRICS = {"IQM": iqm, "Mean": mean, "Optimality gap": optimality_gap}


# -- from runs to scores ----------------------------------------------------------------------------
def final_scores(curves, normalise: str):
    """One row per run: task, algorithm, seed, final_return (its last evaluation), reference, score, run."""
    last = common.last_evaluations(curves)
    return normalised(last.rename(columns={"return": "final_return"}), normalise)


SCORE_COLUMNS = ("task", "algorithm", "seed", "final_return")


def read_scores(path, normalise: str):
    """`final_scores` from a CSV of runs (SCORE_COLUMNS; `#` lines are comments); `run` names the file's row."""
    import pandas as pd

    try:
        table = pd.read_csv(path, comment="#")
    except (OSError, ValueError) as e:
        raise common.FigureError(f"--scores {path}: cannot read it ({type(e).__name__}: {e})") from None
    missing = [c for c in SCORE_COLUMNS if c not in table.columns]
    if missing:
        raise common.FigureError(f"--scores {path}: needs the columns {', '.join(SCORE_COLUMNS)}; missing "
                                 f"{', '.join(missing)}")
    unknown = sorted(set(table["algorithm"]) - set(common.LABELS.values()))
    if unknown:
        raise common.FigureError(f"--scores {path}: unknown algorithm {', '.join(unknown)}; the labels are "
                                 f"{', '.join(common.LABELS.values())}")
    return normalised(table.assign(run=[f"{path}:{i + 1}" for i in range(len(table))]), normalise)


def normalised(last, normalise: str):
    """Runs' final returns (task, algorithm, seed, final_return, run) with their task's reference and
    score. Only tasks every algorithm has runs on are kept (an aggregate over different tasks would not compare)."""
    if last.empty:
        raise common.FigureError("no finished runs to aggregate (a run counts once it reaches its total_steps)")
    tasks_per_algorithm = last.groupby("algorithm")["task"].agg(set)
    common_tasks = set.intersection(*tasks_per_algorithm)
    dropped = sorted(set(last["task"]) - common_tasks)
    if not common_tasks:
        raise common.FigureError("no task has runs of every algorithm; nothing to aggregate")
    if dropped:
        print(f"aggregate: left out {', '.join(dropped)} (not every algorithm has runs there)", file=sys.stderr)
    last = last[last["task"].isin(common_tasks)]
    if normalise == "dmc":
        reference = last["task"].map(lambda _: DMC_MAX_RETURN)
    else:
        best = last.groupby(["task", "algorithm"])["final_return"].mean().groupby("task").max()
        bad = sorted(best[best <= 0].index)
        if bad:
            raise common.FigureError(f"--normalise best: the best mean final return on {', '.join(bad)} is not "
                                     "positive, so it cannot scale scores; use --normalise dmc or leave the task out")
        reference = last["task"].map(best)
    out = last.assign(reference=reference.astype(float))
    out["score"] = out["final_return"] / out["reference"]
    return out[["task", "algorithm", "seed", "final_return", "reference", "score", "run"]].sort_values(
        ["task", "algorithm", "seed"]).reset_index(drop=True)


def per_task(scores, algorithm: str) -> list[np.ndarray]:
    rows = scores[scores["algorithm"] == algorithm]
    return [group["score"].to_numpy() for _, group in rows.groupby("task")]


def improvement(scores, x: str, y: str, reps: int):
    """P(x > y) with its 95% interval per task and over all tasks (the last row): columns task, x, y,
    runs_x, runs_y, estimate, low, high. Scores compare within a task only, so the normalisation
    does not change them."""
    import pandas as pd

    rows = []
    tasks = sorted(set(scores["task"]))
    xs, ys = per_task(scores, x), per_task(scores, y)
    for task, xt, yt in zip(tasks, xs, ys):
        point, low, high = improvement_interval([xt], [yt], reps)
        rows.append({"task": task, "x": x, "y": y, "runs_x": len(xt), "runs_y": len(yt), "estimate": point,
                     "low": low, "high": high})
    point, low, high = improvement_interval(xs, ys, reps)
    rows.append({"task": "all tasks", "x": x, "y": y, "runs_x": sum(map(len, xs)), "runs_y": sum(map(len, ys)),
                 "estimate": point, "low": low, "high": high})
    return pd.DataFrame(rows)


def summarise(scores, reps: int, taus: np.ndarray):
    """The interval table (algorithm, metric, estimate, low, high) and the profile table
    (algorithm, tau, fraction, low, high), algorithms in the paper's order."""
    import pandas as pd

    intervals, profiles = [], []
    for algorithm in [a for a in common.LABELS.values() if a in set(scores["algorithm"])]:
        runs = per_task(scores, algorithm)
        for metric, statistic in METRICS.items():
            point, low, high = interval(runs, statistic, reps)
            intervals.append({"algorithm": algorithm, "metric": metric, "estimate": point, "low": low, "high": high})
        point, low, high = performance_profile(runs, taus, reps)
        profiles += [{"algorithm": algorithm, "tau": t, "fraction": p, "low": lo, "high": hi}
                     for t, p, lo, hi in zip(taus, point, low, high)]
    return pd.DataFrame(intervals), pd.DataFrame(profiles)


def plot(intervals, profiles, normalise: str):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import seaborn as sns

    sns.set_theme(style="whitegrid", context="paper", font_scale=1.1)
    palette = common.algorithm_palette()
    algorithms = list(dict.fromkeys(intervals["algorithm"]))
    fig, axes = plt.subplots(1, 4, figsize=(15, 3.2), gridspec_kw={"width_ratios": [1, 1, 1, 1.4]})
    unit = "normalised score" + (" (/ best mean on the task)" if normalise == "best" else " (/ 1000)")
    for ax, metric in zip(axes[:3], METRICS):
        rows = intervals[intervals["metric"] == metric].set_index("algorithm").loc[algorithms]
        for y, (algorithm, r) in enumerate(rows.iterrows()):
            ax.barh(y, r["high"] - r["low"], left=r["low"], height=0.6, color=palette[algorithm], alpha=0.75)
            ax.plot([r["estimate"]] * 2, [y - 0.3, y + 0.3], color="black", lw=1.5)
        ax.set_yticks(range(len(algorithms)), algorithms if metric == "IQM" else [""] * len(algorithms))
        ax.invert_yaxis()
        ax.set_title(metric + (" (lower is better)" if metric == "Optimality gap" else ""))
        ax.set_xlabel(unit if metric == "IQM" else "")
    ax = axes[3]
    for algorithm in algorithms:
        rows = profiles[profiles["algorithm"] == algorithm]
        ax.plot(rows["tau"], rows["fraction"], color=palette[algorithm], label=algorithm, lw=1.6)
        ax.fill_between(rows["tau"], rows["low"], rows["high"], color=palette[algorithm], alpha=0.2, lw=0)
    ax.set(xlabel="normalised score tau", ylabel="fraction of runs with score > tau", title="Performance profile",
           ylim=(0, 1.02))
    ax.legend(loc="upper right", frameon=False, fontsize=8)
    fig.tight_layout()
    return fig


def main(argv=None) -> int:
    p = common.parser(__doc__.split("\n\n")[0])
    p.add_argument("--normalise", choices=NORMALISATIONS, default="best",
                   help="per-task reference: best = the best mean final return of any algorithm on the task, "
                        "dmc = 1000 (default %(default)s)")
    p.add_argument("--reps", type=int, default=2000, help="bootstrap replicates (default %(default)s)")
    p.add_argument("--improvement", nargs=2, default=list(IMPROVEMENT), metavar=("X", "Y"),
                   help="the probability of improvement P(X > Y) of algorithm X over Y, by their labels "
                        f"({', '.join(common.LABELS.values())}; default %(default)s)")
    p.add_argument("--scores", type=Path, metavar="FILE",
                   help="final returns from a CSV (task, algorithm, seed, final_return) instead of runs")
    args = p.parse_args(argv)
    if args.reps < 1:
        raise common.FigureError(f"--reps must be a positive integer, got {args.reps}")
    unknown = [a for a in args.improvement if a not in common.LABELS.values()]
    if unknown or args.improvement[0] == args.improvement[1]:
        raise common.FigureError(f"--improvement takes two different algorithms of {', '.join(common.LABELS.values())}, "
                                 f"got {' '.join(args.improvement)}")
    if args.scores is not None:
        scores = read_scores(args.scores, args.normalise)
    else:
        curves, _ = online.curves(args, fig2_online.TASKS, any_task=True)
        scores = final_scores(curves, args.normalise)
    taus = np.linspace(0.0, max(1.0, float(scores["score"].max())), 101)
    intervals, profiles = summarise(scores, args.reps, taus)
    common.write_figure(plot(intervals, profiles, args.normalise), intervals, args.out, NAME)
    frames = {"profile": profiles, "scores": scores}
    missing = [a for a in args.improvement if a not in set(scores["algorithm"])]
    if not missing:
        frames["improvement"] = improvement(scores, *args.improvement, args.reps)
    for suffix, frame in frames.items():
        path = args.out / f"{NAME}_{suffix}.csv"
        api.atomic_write_text(path, frame.to_csv(index=False))
        print(f"wrote {path}", file=sys.stderr)
    print(report(intervals, frames.get("improvement"), scores, args.reps, args.improvement, missing))
    return 0


def report(intervals, improvements, scores, reps: int, pair, missing) -> str:
    """The printed tables: the aggregates with their 95% intervals, then P(X > Y) per task and overall."""
    number = lambda x: f"{x:.3f}"  # noqa: E731
    runs = scores.groupby("algorithm").size()
    lines = [f"95% stratified bootstrap intervals (percentile, {reps} replicates) over "
             f"{scores['task'].nunique()} tasks; runs per algorithm: "
             + ", ".join(f"{a} {runs[a]}" for a in intervals["algorithm"].unique()),
             intervals.rename(columns={"low": "95% low", "high": "95% high"}).to_string(index=False,
                                                                                      float_format=number), ""]
    if missing:
        lines.append(f"P({pair[0]} > {pair[1]}): no runs of {', '.join(missing)}; pass --improvement X Y")
    else:
        lines += [f"probability of improvement P({pair[0]} > {pair[1]}) (rliable's: over run pairs, ties 1/2, "
                  "averaged over tasks), 95% stratified bootstrap intervals",
                  improvements.drop(columns=["x", "y"]).rename(columns={"low": "95% low", "high": "95% high"})
                  .to_string(index=False, float_format=number)]
    return "\n".join(lines)


if __name__ == "__main__":
    common.main_guard(main)

"""DecQN_N and DAC-AC at one update per env step against one per eight (this project's 200k table,
and DecQN's own code's), read three ways: at equal env steps (the paper's axis), at equal updates
(what the ratio alone changes), and the actor's lag over time (`eval_return_critic_greedy -
eval_return_mean`, where the run has an actor). One per step is the ratio the paper suggests
without stating it (its Table 4 gives none; it evaluates every 10k env steps and gives compute per
epoch of 10k gradient steps): see RESULTS.md.

    python -m paper_figures.update_ratio                    # smoke: cheetah-run, tiny budgets, 2 seeds a ratio
    python -m paper_figures.update_ratio --scale paper      # cheetah-run and walker-walk: 100k steps at 1, 200k at 1/8, 3 seeds
    python -m paper_figures.update_ratio --runs DIR         # the tables and figures of runs made anywhere

Writes update_ratio.{png,pdf,csv} (returns against env steps, a line style per ratio) and
update_ratio_lag.{png,pdf,csv} (the lag against updates), and prints the three tables in Markdown.
"""
from __future__ import annotations

import sys

import numpy as np
import pandas as pd

from paper_figures import common

NAME = "update_ratio"
ALGORITHMS = {"decqn": common.ALGORITHMS["decqn"], "dac_ac": common.ALGORITHMS["dac_ac"]}
# DAC-AC with the torso_heads critic at its `auto` head width, as in the 200k table.
ALGORITHM_KEYS = {"decqn": [], "dac_ac": ["critic.backbone=torso_heads"]}
TASKS = {"smoke": ("cheetah_run",), "paper": ("cheetah_run", "walker_walk")}
SEEDS = {"smoke": 2, "paper": 3}
# Per scale and ratio (updates per env step): the budget. At "paper" scale both ratios make about 25k
# updates by the 200k run's end, so the two can be read at equal updates as well as at equal steps.
COMMON = {"smoke": ["critic.ensemble=2", "critic.hidden=64", "actor.hidden=64", "batch_size=64",
                    "replay_capacity=20000", "warmup_steps=500", "eval_episodes=2", "threads=1"],
          "paper": ["critic.ensemble=4", "warmup_steps=5000", "eval_episodes=5", "precision=auto", "compile=true",
                    "checkpoint_every=10000"]}
RATIOS = {"smoke": {1.0: ["total_steps=3000", "eval_every=500"], 0.125: ["total_steps=21000", "eval_every=3000"]},
          "paper": {1.0: ["total_steps=100000", "eval_every=10000"],
                    0.125: ["total_steps=200000", "eval_every=20000"]}}
# Table 1's env steps (the paper's axis) and table 2's update count, per scale.
AT_STEPS = {"smoke": (1000, 2000, 3000), "paper": (20000, 50000, 100000)}
AT_UPDATES = {"smoke": 2500, "paper": 25000}


def ratio_label(ratio: float) -> str:
    """Updates per env step as the tables print it: 1, 1/8."""
    return "1" if ratio >= 1 else f"1/{round(1 / ratio)}"


def ratio_legend(label: str) -> str:
    return "1 update per step" if label == "1" else f"1 update per {label.split('/')[1]} steps"


def jobs(root, scale: str, tasks) -> list[common.Job]:
    return [common.Job(root / task / algo / f"r{ratio_label(ratio).replace('/', 'in')}_s{seed}",
                       [f"algo={algo}", f"env={task}", f"seed={seed}", f"updates_per_step={ratio}",
                        *ALGORITHM_KEYS[algo], *COMMON[scale], *budget, "progress=false"])
            for task in tasks for algo in ALGORITHMS for ratio, budget in RATIOS[scale].items()
            for seed in range(SEEDS[scale])]


def load(args) -> pd.DataFrame:
    """One row per (run, evaluation): task, algorithm, ratio, seed, env_steps, updates, return, lag."""
    if args.runs is not None:
        common.check_runs_dir(args.runs)
        paths = [args.runs]
    else:
        root = args.run_root or args.out / "runs" / f"{NAME}_{args.scale}"
        todo = jobs(root, args.scale, args.tasks or TASKS[args.scale])
        common.ensure_runs(todo, common.Launcher.from_args(args), args.dry_run, args.bench)
        paths = [job.run_dir for job in todo]
    frame = common.load_curves(paths, algorithms=ALGORITHMS, tasks=args.tasks,
                               keys=("updates_per_step", "warmup_steps", "env.action_repeat",
                                     "eval_return_critic_greedy"))
    return frame.assign(ratio=frame["updates_per_step"].map(ratio_label), updates=updates_made(frame),
                        lag=frame["eval_return_critic_greedy"] - frame["return"])


def updates_made(frame: pd.DataFrame) -> pd.Series:
    """The updates each run had made at each evaluation. The learner counts agent steps (one per
    action, `env.action_repeat` env steps each), as `warmup_steps` does: from the warm-up's last agent
    step on it updates `updates_per_step` times a step on average."""
    agent_steps = frame["env_steps"] // frame["env.action_repeat"]
    return np.floor((agent_steps - frame["warmup_steps"] + 1).clip(lower=0) * frame["updates_per_step"]).astype(int)


def at_steps(frame: pd.DataFrame, steps, kind: str = "ci") -> pd.DataFrame:
    """Table 1: the return at each of `steps`, per task, algorithm and ratio."""
    rows = []
    for (task, algo, ratio), g in frame.groupby(["task", "algorithm", "ratio"], sort=True):
        rows.append({"task": task, "algorithm": algo, "ratio": ratio,
                     **{f"{s // 1000}k" if s >= 1000 else str(s):
                        common.spread(g[g["env_steps"] == s].sort_values("seed")["return"], kind=kind) for s in steps}})
    return pd.DataFrame(rows)


def at_updates(frame: pd.DataFrame, updates: int, kind: str = "ci") -> pd.DataFrame:
    """Table 2: each run's evaluation nearest to `updates` updates (its step and count named), per
    task, algorithm and ratio: what the ratio alone changes for about the same number of gradient steps."""
    distance = (frame["updates"] - updates).abs()
    first = frame.assign(distance=distance).sort_values(["distance", "env_steps"]).groupby("run").head(1)
    rows = []
    for (task, algo, ratio), g in first.groupby(["task", "algorithm", "ratio"], sort=True):
        g = g.sort_values("seed")
        rows.append({"task": task, "algorithm": algo, "ratio": ratio,
                     "env steps": ", ".join(sorted({f"{s // 1000}k" for s in g["env_steps"]})),
                     "updates": ", ".join(sorted({str(u) for u in g["updates"]})),
                     "return": common.spread(g["return"], kind=kind),
                     "critic greedy": common.spread(g["eval_return_critic_greedy"], kind=kind)})
    return pd.DataFrame(rows)


def lag_table(frame: pd.DataFrame, kind: str = "ci") -> pd.DataFrame:
    """Table 3: the actor's lag (critic greedy - return) at each evaluation, over seeds (`kind`: interval or std),
    per task and ratio, for the algorithms with an actor; a column per update count (thousands)."""
    with_actor = frame.dropna(subset=["lag"])
    rows = []
    for (task, algo, ratio), g in with_actor.groupby(["task", "algorithm", "ratio"], sort=True):
        by_updates = g.groupby((g["updates"] / 1000).round().astype(int))["lag"]
        rows.append({"task": task, "algorithm": algo, "ratio": ratio,
                     **{f"{k}k upd": common.spread(v, seeds=False, kind=kind) for k, v in by_updates if k > 0}})
    table = pd.DataFrame(rows).fillna("-")
    by_count = sorted((c for c in table.columns if c.endswith("k upd")), key=lambda c: int(c.split("k")[0]))
    return table[["task", "algorithm", "ratio", *by_count]] if rows else table


def main(argv=None) -> int:
    args = common.parser(__doc__.split("\n\n")[0]).parse_args(argv)
    frame = load(args)
    order = [common.task_label(t) for t in common.order_tasks(frame["task"].unique(), TASKS["paper"])]
    frame["task"] = frame["task"].map(common.task_label)
    scale = args.scale
    kind = args.spread
    for title, table in (("at equal env steps", at_steps(frame, AT_STEPS[scale], kind)),
                         (f"at equal updates ({AT_UPDATES[scale]})", at_updates(frame, AT_UPDATES[scale], kind)),
                         ("the actor's lag (critic greedy - return) by updates", lag_table(frame, kind))):
        print(f"\n### {title}\n\n{common.markdown(table)}\n\n{common.cell_note(kind)}")
    ratios = list(frame.sort_values("updates_per_step", ascending=False)["ratio"].unique())  # 1 first, then 1/8
    shown = frame.assign(ratio=frame["ratio"].map(ratio_legend))
    legends = [ratio_legend(r) for r in ratios]
    palette = common.algorithm_palette()
    returns = common.curve_grid(shown, y="return", hue="algorithm", hue_order=list(ALGORITHMS.values()),
                                palette=palette, style="ratio", style_order=legends, col_order=order,
                                col_wrap=min(2, len(order)), spread=args.spread)
    returns.set_titles("{col_name}")
    returns.set_ylabels("evaluation return")
    columns = ["task", "algorithm", "ratio", "seed", "env_steps", "updates", "return", "eval_return_critic_greedy",
               "lag"]
    table = frame[columns].sort_values(["task", "algorithm", "ratio", "seed", "env_steps"]).reset_index(drop=True)
    common.write_figure(returns.figure, table, args.out, NAME)
    lagging = table.dropna(subset=["lag"])
    if not lagging.empty:
        lag = common.curve_grid(lagging.assign(ratio=lagging["ratio"].map(ratio_legend)), y="lag", x="updates",
                                hue="ratio", hue_order=legends, palette=common.sequential_palette(legends),
                                col_order=order, col_wrap=min(2, len(order)), spread=args.spread)
        lag.set_titles("{col_name}: DAC-AC")
        lag.set_xlabels("updates")
        lag.set_ylabels("critic greedy - return")
        for ax in lag.axes.flat:
            ax.axhline(0.0, color="grey", linewidth=0.8)
        common.write_figure(lag.figure, lagging, args.out, f"{NAME}_lag")
    print(file=sys.stderr)
    return 0


if __name__ == "__main__":
    common.main_guard(main)

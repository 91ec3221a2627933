"""Table 1 (offline): normalised returns of BC, DecQN-CQL, DecQN-IQL, DAC-DDPG-BC and DAC-AC-BC per
task and dataset level, our mean with its 95% t-interval over seeds beside the paper's numbers.

    python paper_figures/table1_offline.py --scale smoke --workers 2     # datasets made here, ~40 min on 2 cores
    python paper_figures/table1_offline.py --scale paper --launcher slurm --partition gpu   # the paper's grid
    python paper_figures/table1_offline.py --runs multirun/2026-01-01_00-00-00       # tabulate runs made elsewhere

What it does, in order: every offline job is composed and checked (a bad key stops it before any
work); the datasets the table needs are made where missing (`framework.datasets make`: one
DecQN_N behaviour run per task, then the levels from its snapshots); the runs are launched where
missing (finished runs skipped, unfinished ones resumed: rerunning it finishes a partial table);
then the table is written. A run's score is the normalised score of its final evaluation
(100 (R - random) / (expert - random)); a cell is the mean over seeds +- the half-width of the 95%
t-interval, with its n (framework/intervals.py; `--spread std`: the sample std), the paper's mean
+- standard error (sample std / sqrt(seeds)) in brackets; the CSV holds both our standard error and
the interval. `--reference dataset` uses the reference returns measured when each
dataset was made (the runs' own `normalised_score`; the smoke default: its datasets are small and
their experts are what a short run reaches), `--reference published` Beeson et al.'s pair for the
task (the paper default, the pair the paper's numbers use). The table says which.

Scales:
    smoke  finger_spin (N=2) and cheetah_run (N=6) at action repeat 4; a 10k-step DecQN_N behaviour
           run per task (2 critics of 128 units); 20k-transition datasets at the four levels; every
           algorithm for 5000 gradient steps with 2 critics and 64-unit networks, batch 128, the
           final evaluation over 10 episodes; 3 seeds.
    paper  cheetah_run, quadruped_walk, humanoid_stand, dog_trot; `make`'s defaults (1M-step
           behaviour runs, 1M transitions, 200k for random-medium-expert); the presets' own settings
           for 1M gradient steps, evaluation every 10k steps over 10 episodes; 5 seeds. The runs go
           through --launcher (e.g. slurm: one sbatch array); the datasets are made in this
           process first (four behaviour runs of 1M steps: start it on a machine that may run a day).
"""
from __future__ import annotations

import math
import sys
from concurrent.futures import ProcessPoolExecutor
from multiprocessing import get_context
from pathlib import Path

if __package__ in (None, ""):  # `python paper_figures/table1_offline.py`: the repository root on the path
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from framework import api  # noqa: E402
from paper_figures import common  # noqa: E402

NAME = "table1_offline"
# The paper's Table 1 columns, in its order: preset -> label.
ALGORITHMS = {"bc": "BC", "decqn_cql": "DecQN-CQL", "decqn_iql": "DecQN-IQL", "dac_ddpg_bc": "DAC-DDPG-BC",
              "dac_ac_bc": "DAC-AC-BC"}
LEVELS = ("random-medium-expert", "medium", "medium-expert", "expert")
TASKS = {"smoke": ("finger_spin", "cheetah_run"),
         "paper": ("cheetah_run", "quadruped_walk", "humanoid_stand", "dog_trot")}
SEEDS = {"smoke": 3, "paper": 5}
REFERENCE_DEFAULT = {"smoke": "dataset", "paper": "published"}

SMOKE_ENV = ["env.action_repeat=4"]
# `make` keys per scale (behaviour.* go to the DecQN_N behaviour run).
MAKE = {
    "smoke": ["transitions=20000", "behaviour_steps=10000", "behaviour.env.action_repeat=4",
              "behaviour.warmup_steps=1000", "behaviour.eval_every=1000", "behaviour.eval_episodes=2",
              "behaviour.critic.ensemble=2", "behaviour.critic.hidden=128", "behaviour.batch_size=128",
              "behaviour.replay_capacity=20000", "behaviour.explore.epsilon_decay=0.9995", "threads=1"],
    "paper": [],
}
BUDGETS = {
    "smoke": [*SMOKE_ENV, "total_steps=5000", "eval_every=2500", "eval_episodes=10", "checkpoint_every=2500",
              "log_every=500", "critic.ensemble=2", "critic.hidden=64", "actor.hidden=64", "iql.hidden=64",
              "batch_size=128", "threads=1", "progress=false"],
    "paper": ["total_steps=1000000", "eval_every=10000", "eval_episodes=10", "progress=false"],
}

# The paper's Table 1 (REFERENCES.md): (task, level) -> label -> (mean, standard error or None).
# BC, DecQN-CQL and DecQN-IQL are Beeson et al.'s numbers, reported without an error.
PAPER = {
    ("cheetah_run", "random-medium-expert"): (41.5, 79.6, 61.4, (43.2, 1.31), (79.6, 1.89)),
    ("cheetah_run", "medium"): (40.4, 48.3, 47.7, (42.2, 0.65), (53.3, 0.46)),
    ("cheetah_run", "medium-expert"): (61.6, 103.2, 102.5, (51.8, 4.0), (106.9, 1.65)),
    ("cheetah_run", "expert"): (99.9, 105.6, 104.6, (99.4, 1.58), (106.0, 0.5)),
    ("quadruped_walk", "random-medium-expert"): (28.0, 78.7, 65.8, (49.3, 6.52), (83.5, 10.86)),
    ("quadruped_walk", "medium"): (39.2, 48.6, 46.3, (43.5, 9.37), (52.5, 8.43)),
    ("quadruped_walk", "medium-expert"): (63.4, 115.4, 121.2, (70.7, 5.41), (115.7, 2.53)),
    ("quadruped_walk", "expert"): (97.7, 118.2, 122.3, (96.3, 4.71), (120.0, 2.42)),
    ("humanoid_stand", "random-medium-expert"): (34.4, 42.7, 46.0, (41.0, 1.28), (55.3, 2.2)),
    ("humanoid_stand", "medium"): (44.4, 51.4, 53.8, (45.2, 0.39), (54.2, 0.96)),
    ("humanoid_stand", "medium-expert"): (63.1, 104.7, 113.3, (58.0, 1.79), (89.5, 1.08)),
    ("humanoid_stand", "expert"): (102.2, 109.0, 116.6, (97.8, 3.23), (103.8, 0.75)),
    ("dog_trot", "random-medium-expert"): (37.2, 43.4, 44.1, (31.6, 3.64), (45.0, 0.27)),
    ("dog_trot", "medium"): (43.8, 46.5, 52.0, (44.0, 0.59), (56.4, 0.58)),
    ("dog_trot", "medium-expert"): (62.0, 84.8, 89.3, (61.0, 1.54), (63.7, 2.17)),
    ("dog_trot", "expert"): (98.0, 99.5, 98.9, (92.7, 0.52), (93.9, 1.2)),
}


def paper_cell(task: str, level: str, label: str) -> tuple[float, float] | None:
    row = PAPER.get((task, level))
    if row is None:
        return None
    value = row[list(ALGORITHMS.values()).index(label)]
    return value if isinstance(value, tuple) else (value, math.nan)


# -- the command line ---------------------------------------------------------------------------
def parse_args(argv):
    p = common.parser(__doc__.split("\n\n")[0])
    p.add_argument("--levels", nargs="+", default=list(LEVELS), choices=LEVELS, help="dataset levels (rows)")
    p.add_argument("--algorithms", nargs="+", default=list(ALGORITHMS), choices=list(ALGORITHMS),
                   help="offline presets (columns)")
    p.add_argument("--seeds", type=int, default=None, help="seeds 0..N-1 (default: 3 at smoke, 5 at paper scale)")
    p.add_argument("--reference", choices=("dataset", "published"), default=None,
                   help="reference returns of the normalised score (default: dataset at smoke, published at paper)")
    p.add_argument("--data-path", type=Path, default=None,
                   help="where the datasets are (made): default <run root>/datasets at smoke scale, "
                        "$MINARI_DATASETS_PATH (or ~/.minari/datasets) at paper scale")
    p.add_argument("--workers", type=int, default=1,
                   help="processes for the missing datasets and runs of an in-process launch (one thread each)")
    p.add_argument("--make-arg", action="append", default=[], metavar="KEY=VALUE",
                   help="an extra `framework.datasets make` key for the datasets made, e.g. behaviour_steps=5000")
    p.add_argument("--run-arg", action="append", default=[], metavar="KEY=VALUE",
                   help="an extra framework key for every offline run, e.g. total_steps=500")
    args = p.parse_args(argv)
    if args.seeds is not None and args.seeds < 1:
        raise common.FigureError(f"--seeds must be a positive integer, got {args.seeds}")
    if args.workers < 1:
        raise common.FigureError(f"--workers must be a positive integer, got {args.workers}")
    if args.workers > 1 and args.launcher != "local":
        raise common.FigureError("--workers is for an in-process launch; a --launcher runs the jobs its own way")
    args.seeds = args.seeds or SEEDS[args.scale]
    args.reference = args.reference or REFERENCE_DEFAULT[args.scale]
    args.task_filter = args.tasks  # --runs: only the tasks asked for; else every task found
    args.tasks = args.tasks or list(TASKS[args.scale])
    args.run_root = args.run_root or args.out / "runs" / f"{NAME}_{args.scale}"
    if args.data_path is None and args.scale == "smoke":
        args.data_path = args.run_root / "datasets"
    return args


def dataset_id(task: str, level: str) -> str:
    return api.dataset_id(task, level)


def offline_jobs(args) -> list[common.Job]:
    """One job per (task, level, algorithm, seed) in <run root>/<task>/<level>/<algorithm>/s<seed>."""
    data_path = [f"offline.data_path={args.data_path.resolve()}"] if args.data_path else []
    return [common.Job(args.run_root / task / level / algo / f"s{seed}",
                       [f"algo={algo}", f"env={task}", f"dataset={dataset_id(task, level)}", *data_path,
                        f"seed={seed}", *BUDGETS[args.scale], *args.run_arg])
            for task in args.tasks for level in args.levels for algo in args.algorithms for seed in range(args.seeds)]


# -- datasets -----------------------------------------------------------------------------------
def make_argv(args, task: str, level: str) -> list[str]:
    data_path = [f"data_path={args.data_path.resolve()}"] if args.data_path else []
    return [f"env={task}", f"level={level}", *data_path, *MAKE[args.scale], *args.make_arg]


def _make_dataset(argv: list[str]) -> str:
    """One `framework.datasets make` (a worker process's job)."""
    return str(api.make_dataset(*api.parse_make_args(argv)))


def ensure_datasets(args) -> None:
    """Make the missing datasets: per task the first missing level trains (or resumes) the behaviour
    run, then the task's other levels come from its snapshots. All `make` keys are checked first."""
    root = api.data_root(str(args.data_path) if args.data_path else None)
    missing = {task: [lv for lv in args.levels if not (root / dataset_id(task, lv)).exists()] for task in args.tasks}
    for task, levels in missing.items():
        for level in levels:
            api.parse_make_args(make_argv(args, task, level))  # a bad --make-arg stops here, before any work
    for task in args.tasks:
        present = [lv for lv in args.levels if lv not in missing[task]]
        print(f"datasets for {task}: {len(present)} present{', making ' + ', '.join(missing[task]) if missing[task] else ''}",
              file=sys.stderr)
    first = [make_argv(args, task, levels[0]) for task, levels in missing.items() if levels]
    rest = [make_argv(args, task, lv) for task, levels in missing.items() for lv in levels[1:]]
    for batch in (first, rest):
        _map(_make_dataset, [(argv,) for argv in batch], args.workers)


def _map(function, calls: list[tuple], workers: int) -> list:
    if workers == 1 or len(calls) <= 1:
        return [function(*call) for call in calls]
    with ProcessPoolExecutor(min(workers, len(calls)), mp_context=get_context("spawn")) as pool:
        return [f.result() for f in [pool.submit(function, *call) for call in calls]]


def _ensure_run(run_dir: Path, overrides: list[str], label: str) -> str:
    return common.ensure_run(run_dir, api.compose(overrides), label=label)


def ensure_runs(args, jobs: list[common.Job]) -> None:
    if args.launcher != "local" or args.workers == 1:
        common.ensure_runs(jobs, common.Launcher.from_args(args))
        return
    _map(_ensure_run, [(job.run_dir, job.overrides, f"[{i + 1}/{len(jobs)}] {job.describe()}: ")
                       for i, job in enumerate(jobs)], args.workers)


# -- the table ----------------------------------------------------------------------------------
def final_scores(paths, reference: str):
    """One row per run: task, level, algorithm (its label), seed, dataset, score (the final
    evaluation's normalised return under `reference`), return, ref_min, ref_max."""
    frame = api.load_runs([Path(p) for p in paths])
    frame = frame[frame["algo"].isin(list(ALGORITHMS)) & frame.get("dataset", pd.Series(None, index=frame.index)).notna()]
    if frame.empty:
        raise common.FigureError(f"no offline runs of {', '.join(ALGORITHMS)} under {', '.join(map(str, paths))}")
    last = common.last_evaluations(frame.assign(finished=common.finished(frame)), order="step")
    rows = []
    for _, r in last.iterrows():
        parsed = api.parse_dataset_id(r["dataset"])
        task = common.task_of(pd.DataFrame([r])).iloc[0]
        level = parsed[1] if parsed else Path(str(r["dataset"])).name
        if reference == "published":
            if task not in api.PUBLISHED:
                raise common.FigureError(f"--reference published: Beeson et al. publish no reference returns for "
                                         f"{task}; use --reference dataset")
            ref = api.PUBLISHED[task]
            score = api.normalised_score(float(r["eval_return_mean"]), *ref)
        else:
            ref = dataset_references(r)
            score = float(r["normalised_score"])
        rows.append({"task": task, "level": level, "algorithm": ALGORITHMS[r["algo"]], "seed": int(r["seed"]),
                     "dataset": r["dataset"], "step": int(r["step"]), "return": float(r["eval_return_mean"]),
                     "score": score, "ref_min": ref[0], "ref_max": ref[1], "data_path": data_path_of(r),
                     "run": r["run"]})
    out = pd.DataFrame(rows)
    if not np.isfinite(out["score"]).all():
        bad = out[~np.isfinite(out["score"])]["run"].iloc[0]
        raise common.FigureError(f"{bad}: no finite normalised score (its dataset has no reference returns); "
                                 "use --reference published")
    return out


def dataset_references(row) -> tuple[float, float]:
    """The (ref_min_score, ref_max_score) the run's dataset stores; NaN where it is not on this machine."""
    try:
        meta = api.read_metadata(api.resolve(str(row["dataset"]), api.data_root(data_path_of(row))))
    except api.ConfigError:
        return (math.nan, math.nan)
    return (float(meta.get("ref_min_score", math.nan)), float(meta.get("ref_max_score", math.nan)))


def data_path_of(row) -> str | None:
    """The run's offline.data_path (None: MINARI_DATASETS_PATH or Minari's default)."""
    value = row.get("offline.data_path")
    return None if value is None or (isinstance(value, float) and math.isnan(value)) else str(value)


def dataset_scores(runs) -> dict:
    """(task, level) -> the normalised mean return of the dataset's episodes (those that end in the
    data, not the one cut at `transitions`): the behaviour the dataset holds, for BC to be judged by."""
    out = {}
    for (task, level), group in runs.groupby(["task", "level"]):
        first = group.iloc[0]
        try:
            episodes = api.read(api.resolve(str(first["dataset"]), api.data_root(first["data_path"])))
        except api.ConfigError:
            continue
        ends = np.cumsum(episodes.lengths)
        returns = np.add.reduceat(episodes.reward, ends - episodes.lengths)
        whole = episodes.terminated[ends - 1] | episodes.truncated[ends - 1]
        if whole.any():
            out[(task, level)] = api.normalised_score(float(returns[whole].mean()), first["ref_min"], first["ref_max"])
    return out


def summarise(runs, levels_order, tasks_order, kind: str = "ci"):
    """One row per (task, level, algorithm): seeds, mean, standard error, the 95% t-interval's
    half-width (ci95), the cell (`kind`: interval or std), the paper's mean and error."""
    rows = []
    for (task, level, label), group in runs.groupby(["task", "level", "algorithm"]):
        scores = group["score"].to_numpy()
        paper = paper_cell(task, level, label) or (math.nan, math.nan)
        rows.append({"task": task, "level": level, "algorithm": label, "seeds": len(scores),
                     "mean": float(scores.mean()),
                     "se": float(scores.std(ddof=1) / np.sqrt(len(scores))) if len(scores) > 1 else math.nan,
                     "ci95": api.t_interval(scores)[1], "cell": api.interval_cell(scores, seeds=False, kind=kind),
                     "paper_mean": paper[0], "paper_se": paper[1],
                     "ref_min": float(group["ref_min"].iloc[0]), "ref_max": float(group["ref_max"].iloc[0])})
    table = pd.DataFrame(rows)
    table["_t"] = table["task"].map({t: i for i, t in enumerate(common.order_tasks(table["task"], tasks_order))})
    table["_l"] = table["level"].map(lambda lv: LEVELS.index(lv) if lv in LEVELS else len(LEVELS))
    table["_a"] = table["algorithm"].map(list(ALGORITHMS.values()).index)
    return table.sort_values(["_t", "_l", "_a"]).drop(columns=["_t", "_l", "_a"]).reset_index(drop=True)


def fmt(mean: float, se: float) -> str:
    if math.isnan(mean):
        return "-"
    return f"{mean:.1f}" if math.isnan(se) else f"{mean:.1f} +- {se:.1f}"


def markdown(table, behaviour: dict, reference: str, runs, kind: str = "ci") -> str:
    """The paper's layout: a row per task-level, per algorithm `ours (paper)`; the dataset's own
    normalised return and the reference pair beside them."""
    labels = [a for a in ALGORITHMS.values() if a in set(table["algorithm"])]
    pair = ("the reference returns measured when each dataset was made (ref_min_score / ref_max_score)"
            if reference == "dataset" else "Beeson et al.'s published reference returns")
    seeds = sorted(set(table["seeds"]))
    lines = [f"Normalised score of the final evaluation over {'/'.join(map(str, seeds))} seeds, "
             f"{common.cell_description(kind)} (the paper's mean +- standard error over 5 seeds in "
             f"brackets); references: {pair}.", "",
             "| task-level | " + " | ".join(labels) + " | dataset | references (random / expert) |",
             "|---" * (len(labels) + 3) + "|"]
    for (task, level), group in table.groupby(["task", "level"], sort=False):
        cells = []
        for label in labels:
            row = group[group["algorithm"] == label]
            if row.empty:
                cells.append("-")
                continue
            r = row.iloc[0]
            paper = "" if math.isnan(r["paper_mean"]) else f" ({fmt(r['paper_mean'], r['paper_se'])})"
            cells.append(r["cell"] + paper)
        data = behaviour.get((task, level), math.nan)
        refs = f"{group['ref_min'].iloc[0]:.1f} / {group['ref_max'].iloc[0]:.1f}"
        lines.append(f"| {task.replace('_', '-')} {level} | " + " | ".join(cells) +
                     f" | {fmt(data, math.nan)} | {refs} |")
    return "\n".join(lines) + "\n"


def ordering(table, behaviour: dict) -> list[str]:
    """The paper's claims, checked cell by cell on our numbers (means over seeds)."""
    mean = {(r.task, r.level, r.algorithm): r.mean for r in table.itertuples()}
    cells = sorted({(t, lv) for t, lv, _ in mean})
    out = []
    expert = [(t, lv) for t, lv in cells if lv == "expert" and (t, lv, "BC") in mean and (t, lv) in behaviour]
    if expert:
        gaps = ", ".join(f"{t} {mean[(t, lv, 'BC')] - behaviour[(t, lv)]:+.1f}" for t, lv in expert)
        out.append(f"BC minus the dataset's own score on expert data: {gaps}")
    offline = ["DecQN-CQL", "DecQN-IQL", "DAC-DDPG-BC", "DAC-AC-BC"]
    for label in offline:
        where = [(t, lv) for t, lv in cells if lv in ("medium", "random-medium-expert")
                 and (t, lv, label) in mean and (t, lv, "BC") in mean]
        if where:
            above = sum(mean[(t, lv, label)] > mean[(t, lv, "BC")] for t, lv in where)
            out.append(f"{label} above BC on medium and random-medium-expert: {above} of {len(where)} cells")
    where = [(t, lv) for t, lv in cells if all((t, lv, a) in mean for a in ("DAC-AC-BC", "DecQN-CQL", "DecQN-IQL"))]
    if where:
        atop = sum(mean[(t, lv, "DAC-AC-BC")] >= max(mean[(t, lv, "DecQN-CQL")], mean[(t, lv, "DecQN-IQL")])
                   for t, lv in where)
        out.append(f"DAC-AC-BC at or above both DecQN-CQL and DecQN-IQL: {atop} of {len(where)} cells")
    return out


def main(argv=None) -> int:
    args = parse_args(argv)
    if args.runs is not None:
        common.check_runs_dir(args.runs)
        paths = [args.runs]
    else:
        jobs = offline_jobs(args)
        cfgs = api.compose_all([job.overrides for job in jobs])  # every job checked before any dataset or run
        if args.dry_run:  # the datasets' behaviour runs are not in the estimate
            common.print_plan(jobs, cfgs, args.bench)
            raise common.PlanOnly
        ensure_datasets(args)
        ensure_runs(args, jobs)
        paths = [job.run_dir for job in jobs]
    runs = final_scores(paths, args.reference)
    if args.task_filter:
        runs = runs[runs["task"].isin(args.task_filter)]
        if runs.empty:
            raise common.FigureError(f"no offline runs on {', '.join(args.task_filter)} under {args.runs}")
    table = summarise(runs, LEVELS, TASKS["paper"], args.spread)
    behaviour = dataset_scores(runs)
    table["dataset_score"] = [behaviour.get((t, lv), math.nan) for t, lv in zip(table["task"], table["level"])]
    table["reference"] = args.reference
    text = markdown(table, behaviour, args.reference, runs, args.spread)
    checks = ordering(table, behaviour)
    text += "\n" + "\n".join(f"- {c}" for c in checks) + "\n" if checks else ""
    args.out.mkdir(parents=True, exist_ok=True)
    api.atomic_write_text(args.out / f"{NAME}.md", text)
    api.atomic_write_text(args.out / f"{NAME}.csv", table.to_csv(index=False))
    api.atomic_write_text(args.out / f"{NAME}_runs.csv", runs.drop(columns=["data_path"]).to_csv(index=False))
    print(text)
    for ext in ("md", "csv"):
        print(f"wrote {args.out / f'{NAME}.{ext}'}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    common.main_guard(main)

"""What every figure script shares: the command line, the run sets at smoke and paper scale,
launching the runs a figure is missing (skip finished, resume unfinished), tidy curve frames,
one colour per algorithm, the seaborn panel grid, and writing PNG + PDF + CSV into --out.

Only `framework.api` is used from the framework.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import shlex
import sys
import time
from dataclasses import dataclass
from pathlib import Path

from framework import api

ROOT = Path(__file__).resolve().parent
DEFAULT_OUT = ROOT / "out"

# The paper's six online algorithms, in its legend order: preset name -> label, and each one's
# colour in every figure: seaborn's colorblind palette, the baselines in muted grey and brown, the
# four discrete methods in its four most distinct hues.
ALGORITHMS = {"td3": "TD3", "sac": "SAC", "decqn": "DecQN_N", "revalued": "REValueD", "dac_ac": "DAC-AC",
              "dac_ddpg": "DAC-DDPG"}
# Every label a figure or a scores file may carry: the paper's six and the coordination-graph preset.
LABELS = {**ALGORITHMS, "dcg": "DCG"}
COLOURBLIND_INDEX = {"TD3": 7, "SAC": 5, "DecQN_N": 0, "REValueD": 2, "DAC-AC": 3, "DAC-DDPG": 4, "DCG": 1}
SCALES = ("smoke", "paper")

# Budgets per scale, shared by every online figure, so fig2, fig5 and aggregate reuse one set of runs.
# Smoke: small networks (K=2, 64 units), 10k steps, an update every second step (as the ablation
# studies' smoke scale), under a minute a run on one core. Paper: the config defaults are the paper's
# Table 4 (K=10, 3x256, batch 256, ...); 1M steps, evaluation every 10k steps over 10 episodes, 5 seeds.
BUDGETS = {
    "smoke": ["total_steps=10000", "warmup_steps=1000", "eval_every=2000", "eval_episodes=2",
              "updates_per_step=0.5", "critic.ensemble=2", "critic.hidden=64", "actor.hidden=64", "batch_size=64",
              "replay_capacity=10000", "threads=1", "progress=false"],
    "paper": ["total_steps=1000000", "eval_every=10000", "eval_episodes=10", "progress=false"],
}
SEEDS = {"smoke": 2, "paper": 5}
# What to do with a run directory made with another config than the job's.
RUN_HINT = "move it away or pass another --run-root"


class FigureError(Exception):
    """Bad input to a figure script (a --runs directory, an option): one line, exit code 2."""


class PlanOnly(Exception):
    """--dry-run: the plan is printed and nothing launched (exit code 0)."""


class JobsFailed(Exception):
    """Launched jobs that failed, each with its job id and log; their run directories stay resumable
    (rerunning the command resumes them). Exit code 1."""


def task_label(task: str) -> str:
    """cheetah_run -> Cheetah-Run (the paper's panel titles); gym ids stay as they are."""
    return "-".join(part.capitalize() for part in task.split("_")) if "_" in task else task


def algorithm_palette() -> dict[str, tuple]:
    import seaborn as sns

    colours = sns.color_palette("colorblind", 10)
    return {label: colours[COLOURBLIND_INDEX[label]] for label in LABELS.values()}


def sequential_palette(labels) -> dict:
    """Colours for the ordered levels of an ablation variable (|C_i|, actor frequency): viridis from
    purple to green, without its pale yellow end (too faint on white)."""
    import seaborn as sns

    labels = list(labels)
    return dict(zip(labels, sns.color_palette("viridis", len(labels) + 1)))


# -- the command line ---------------------------------------------------------------------------
class FigureParser(argparse.ArgumentParser):
    """A figure script's options; with --dry-run the bench file is read at once (framework.plan.check_bench),
    before the jobs are composed, which takes a while at paper scale."""

    def parse_args(self, args=None, namespace=None):
        parsed = super().parse_args(args, namespace)
        if getattr(parsed, "dry_run", False):
            api.plan.check_bench(parsed.bench)
        return parsed


def parser(description: str) -> argparse.ArgumentParser:
    p = FigureParser(description=description)
    p.add_argument("--scale", choices=SCALES, default="smoke",
                   help="smoke: a few cheap tasks at tiny budgets (minutes on a laptop); paper: the paper's tasks, "
                        "budgets and seeds")
    p.add_argument("--runs", type=Path, default=None,
                   help="plot the run directories under DIR (a multirun, study or copied folder) and launch nothing")
    p.add_argument("--run-root", type=Path, default=None,
                   help="where launched runs go (default: <out>/runs/<run set>_<scale>); finished runs there are "
                        "skipped, unfinished ones resumed")
    p.add_argument("--tasks", nargs="+", default=None, help="tasks to launch or plot instead of the scale's")
    p.add_argument("--launcher", default="local",
                   help="local (default: the missing runs here, one after another) or slurm (one sbatch array, "
                        "waited for)")
    p.add_argument("--partition", default=None, help="--launcher slurm: the partition")
    p.add_argument("--sbatch", default="", metavar="OPTIONS",
                   help="--launcher slurm: more sbatch options as one string, e.g. --sbatch=\"--time=1-00:00:00 --gres=gpu:1\"")
    p.add_argument("--out", type=Path, default=DEFAULT_OUT, help="where the figure files go (default %(default)s)")
    p.add_argument("--dry-run", action="store_true",
                   help="print the runs it would launch and their estimated compute, and launch nothing")
    p.add_argument("--spread", choices=api.INTERVAL_KINDS, default="ci",
                   help="over seeds, bands and table cells show: ci = the 95%% t-interval of the mean (default), "
                        "std = +-1 sample std")
    p.add_argument("--bench", type=Path, default=None,
                   help="the bench.json (python -m framework.bench) whose update rates --dry-run estimates from "
                        "(default: ./bench.json, this machine's, if there is one)")
    return p


def main_guard(main) -> None:
    """Run a script's main(argv); bad input is one line on stderr and exit code 2."""
    try:
        sys.exit(main(sys.argv[1:]))
    except (FigureError, api.ConfigError) as e:
        api.print_error(e)
        sys.exit(2)
    except JobsFailed as e:
        api.print_error(e)
        sys.exit(1)
    except PlanOnly:
        sys.exit(0)


def check_runs_dir(path: Path) -> None:
    """A --runs directory must exist and hold at least one run directory (config.yaml + metrics.csv)."""
    if not path.exists():
        raise FigureError(f"--runs {path}: no such directory")
    if not path.is_dir():
        raise FigureError(f"--runs {path}: not a directory")
    runs = [m.parent for m in path.rglob("metrics.csv") if (m.parent / "config.yaml").is_file()]
    if not runs:
        raise FigureError(f"--runs {path} holds no run directories (a folder with config.yaml and metrics.csv)")


# -- launching ----------------------------------------------------------------------------------
@dataclass
class Job:
    run_dir: Path
    overrides: list[str]

    def describe(self) -> str:
        return " ".join(o for o in self.overrides if o.split("=", 1)[0] in ("algo", "env", "seed", "updates_per_step"))


def online_jobs(root: Path, scale: str, tasks, algorithms) -> list[Job]:
    """One job per (task, algorithm, seed) at `scale`'s budget, in <root>/<task>/<algorithm>/s<seed>."""
    return [Job(root / task / algo / f"s{seed}",
                [f"algo={algo}", f"env={task}", f"seed={seed}", *BUDGETS[scale]])
            for task in tasks for algo in algorithms for seed in range(SEEDS[scale])]


def run_state(run_dir: Path, cfg) -> str:
    """'missing', 'finished' or 'unfinished' for the run `cfg` asks for (framework.api.run_state); a
    directory made with another config is refused: plotting it beside the others would mix two experiments."""
    return api.run_state(run_dir, cfg, hint=RUN_HINT)


def ensure_run(run_dir: Path, cfg, label: str = "") -> str:
    """Skip a finished run, resume an unfinished one, start a missing one. Returns what it found."""
    return api.ensure_run(run_dir, cfg, hint=RUN_HINT,
                          on_state=lambda state: print(f"{label}{run_dir}: {state}", file=sys.stderr))


def print_plan(jobs: list[Job], cfgs, bench: Path | None = None) -> None:
    """The --dry-run table: per (task, algorithm) the runs, how many are still to launch, their
    budget and estimated update time (framework.plan), and the totals. Launches nothing."""
    rows, source = api.plan.load_bench(bench)
    groups: dict[tuple[str, str], dict] = {}
    shapes: dict[str, object] = {}
    for job, cfg in zip(jobs, cfgs):
        task = next((o.split("=", 1)[1] for o in reversed(job.overrides) if o.startswith(("env=", "dataset="))), "?")
        group = groups.setdefault((task, cfg.algo), {"cfg": cfg, "runs": 0, "todo": 0})
        group["runs"] += 1
        group["todo"] += run_state(job.run_dir, cfg) != "finished"
        if task not in shapes:
            shapes[task] = api.env_spec(cfg)
    header = f"{'task':<22} {'algorithm':<12} {'runs':>5} {'to run':>6} {'steps':>8} {'h/run':>7}  rate"
    lines, total, todo, unestimated = [header, "-" * len(header)], 0.0, 0, 0
    for (task, algo), g in groups.items():
        spec = shapes[task]
        rate = api.plan.update_rate(g["cfg"], spec.obs_dim, spec.n_dims, rows)
        hours = api.plan.run_hours(g["cfg"], rate)
        if math.isfinite(hours):
            total += hours * g["todo"]
        else:
            unestimated += g["todo"]
        todo += g["todo"]
        lines.append(f"{task:<22} {algo:<12} {g['runs']:>5} {g['todo']:>6} {g['cfg'].total_steps:>8} "
                     f"{api.plan.format_hours(hours):>7}  {api.plan.format_rate(rate)}")
    print("\n".join(lines))
    print(f"{len(jobs)} runs, {todo} to launch (one job each), {len(jobs) - todo} finished; "
          + api.plan.format_total(total, todo > unestimated, unestimated, source, of=" of those to launch"))


def ensure_runs(jobs: list[Job], launcher: Launcher | None = None, dry_run: bool = False,
                bench: Path | None = None) -> None:
    """Every job validated first (a bad one stops before any runs), then run where missing, here or
    through `launcher`. `dry_run`: print the plan (print_plan) and raise PlanOnly instead."""
    launcher = launcher or Launcher()
    launcher.check()
    cfgs = api.compose_all([job.overrides for job in jobs])
    if dry_run:
        print_plan(jobs, cfgs, bench)
        raise PlanOnly
    if launcher.name == "slurm":
        todo = [(job, cfg) for job, cfg in zip(jobs, cfgs) if run_state(job.run_dir, cfg) != "finished"]
        if todo:
            launch_on_slurm(todo, launcher, _common_root(jobs) / "slurm")
        return
    for i, (job, cfg) in enumerate(zip(jobs, cfgs)):
        ensure_run(job.run_dir, cfg, label=f"[{i + 1}/{len(jobs)}] {job.describe()}: ")


LAUNCHERS = ("local", "slurm")


@dataclass(frozen=True)
class Launcher:
    """Where the missing runs go: `local` runs them here one after another; `slurm` submits them as
    one sbatch array (framework.api.slurm, as `python -m ablations launcher=slurm` does) and waits."""
    name: str = "local"
    partition: str | None = None
    sbatch: tuple[str, ...] = ()   # more sbatch options, e.g. ("--time=1-00:00:00", "--gres=gpu:1")

    @classmethod
    def from_args(cls, args) -> "Launcher":
        return cls(args.launcher, args.partition, tuple(shlex.split(args.sbatch)))

    def check(self) -> None:
        if self.name not in LAUNCHERS:
            raise api.ConfigError(f"--launcher must be one of {', '.join(LAUNCHERS)}, got {self.name}")
        if self.name == "local" and (self.partition or self.sbatch):
            raise api.ConfigError("--partition and --sbatch are for --launcher slurm")

    def options(self) -> list[str]:
        return api.slurm.sbatch_options(self.partition, self.sbatch)


def _common_root(jobs: list[Job]) -> Path:
    """The deepest directory holding every job's run directory."""
    if len(jobs) == 1:
        return jobs[0].run_dir.resolve().parent
    return Path(os.path.commonpath([str(j.run_dir.resolve()) for j in jobs]))


def launch_on_slurm(todo: list[tuple[Job, object]], launcher: Launcher, slurm_dir: Path) -> None:
    """Submit the (job, config) pairs `todo` as one sbatch array, each task running `python -m paper_figures.slurm_job` on
    its entry of a jobs file in `slurm_dir` (the same skip / resume / start as in-process; logs
    beside it), and wait until no task is queued or running (a requeued task runs again first).
    SLURM's refusal is one line before anything is submitted; a run left unfinished is reported
    with its job id and log (JobsFailed)."""
    api.slurm.check_partition(launcher.partition)
    api.slurm.check_request(launcher.options())
    jobs = [job for job, _ in todo]
    jobs_file = slurm_dir / f"jobs_{time.strftime('%Y%m%d-%H%M%S')}_{os.getpid()}.json"
    jobs_file.parent.mkdir(parents=True, exist_ok=True)
    api.atomic_write_text(jobs_file, json.dumps([{"run_dir": str(j.run_dir.resolve()), "overrides": j.overrides}
                                                 for j in jobs], indent=1))
    submitted = api.slurm.submit_array([sys.executable, "-m", "paper_figures.slurm_job", str(jobs_file)], len(jobs),
                                       slurm_dir, "figure", launcher.options())
    print(f"submitted {len(jobs)} runs as array {submitted.job_id} (logs {submitted.log_pattern})", file=sys.stderr)
    try:
        states = api.slurm.wait(submitted)
    except KeyboardInterrupt:
        raise SystemExit(130) from None
    failed = [f"job {task} ended {state or 'unknown'} (exit {code or '?'}), run {job.run_dir}, log {submitted.log(i)}"
              for i, ((job, cfg), (task, (state, code))) in enumerate(zip(todo, states.items()))
              if run_state(job.run_dir, cfg) != "finished"]
    if failed:
        raise JobsFailed(f"{len(failed)} of {len(jobs)} runs unfinished; the first: {failed[0]}; "
                         "rerun the command to resume them")


# -- loading and plotting -----------------------------------------------------------------------
def task_of(frame):
    """The task name of each row: <domain>_<task> for dm_control, the gym id for gym, coord_<structure>
    for a coordination task, game_<game> for a matrix game."""
    import pandas as pd

    missing = pd.Series(None, index=frame.index, dtype=object)
    dmc = frame.get("env.domain", missing).astype(str) + "_" + frame.get("env.task", missing).astype(str)
    coord = "coord_" + frame.get("env.structure", missing).astype(str)
    game = "game_" + frame.get("env.game", missing).astype(str)
    return (dmc.where(frame["env.suite"] != "gym", frame.get("env.id", missing))
            .where(frame["env.suite"] != "coord", coord).where(frame["env.suite"] != "game", game))


def load_curves(paths, algorithms=ALGORITHMS, tasks=None, keys=(), metrics=()):
    """A tidy frame of the runs under `paths`: one row per (run, evaluation) with columns task,
    algorithm (its label), seed, env_steps (logged step x action repeat), return, q_mean, the
    config `keys` asked for, the metrics.csv columns `metrics` (NaN for runs written before the
    column was) and `finished` (the run has logged its total_steps: not still running, not killed
    short). Only runs of `algorithms` and, if given, `tasks` are kept."""
    frame = api.load_runs([Path(p) for p in paths])
    frame = frame.assign(task=task_of(frame), **{m: float("nan") for m in metrics if m not in frame})
    keep = frame["algo"].isin(list(algorithms))
    if tasks is not None:
        keep &= frame["task"].isin(list(tasks))
    frame = frame[keep]
    if frame.empty:
        wanted = f" on {', '.join(tasks)}" if tasks is not None else ""
        raise FigureError(f"no runs of {', '.join(algorithms)}{wanted} under {', '.join(map(str, paths))}")
    repeat = frame["env.action_repeat"] if "env.action_repeat" in frame else 1
    tidy = frame.assign(algorithm=frame["algo"].map(dict(algorithms)), env_steps=frame["step"] * repeat,
                        **{"return": frame["eval_return_mean"]}, finished=finished(frame))
    return tidy[["task", "algorithm", *keys, "seed", "env_steps", "return", "q_mean", *metrics, "finished",
                 "run"]].reset_index(drop=True)


def finished(frame) -> pd.Series:
    """Per row of a load_runs frame: whether its run has logged its total_steps (not still running, not
    killed short)."""
    return frame.groupby("run")["step"].transform("max") >= frame["total_steps"]


def last_evaluations(frame, last: int = 1, order: str = "env_steps"):
    """Each finished run's rows of its `last` evaluations (in `order`), every column of those rows. A run
    short of its total_steps (still running, or stopped) has no final evaluation yet: it is left out,
    and said so."""
    unfinished = sorted(frame.loc[~frame["finished"], "run"].unique())
    if unfinished:
        print(f"left out of the final values: {len(unfinished)} unfinished run(s) ({', '.join(unfinished[:3])}"
              f"{', ...' if len(unfinished) > 3 else ''})", file=sys.stderr)
    # tail(1), not last(): last() takes each column's last non-missing value, from an earlier evaluation
    return frame[frame["finished"]].sort_values(order, kind="stable").groupby("run").tail(last)


def order_tasks(found, preferred) -> list[str]:
    """The tasks found, in the paper's order where it has one, the rest after in name order."""
    found = set(found)
    return [t for t in preferred if t in found] + sorted(found - set(preferred))


def curve_grid(frame, y: str, hue: str, hue_order, palette, col: str = "task", col_order=None, col_wrap=None,
               row: str | None = None, row_order=None, style: str | None = None, style_order=None,
               x: str = "env_steps", spread: str = "ci"):
    """One panel per `col` (and `row`) value: the mean over seeds as a line and a band, against `x`
    (env steps unless asked). The band (`spread`, errorbar_of) is the 95% t-interval of the mean
    over seeds, or +-1 sample std. A lone panel is drawn larger, so it reads at the width of a grid
    of several."""
    import matplotlib

    matplotlib.use("Agg")
    import seaborn as sns

    sns.set_theme(style="whitegrid", context="paper", font_scale=1.1)
    panels = frame[col].nunique() * (frame[row].nunique() if row else 1)
    height = 3.4 if panels == 1 else 2.6
    grid = sns.relplot(data=frame, kind="line", x=x, y=y, hue=hue, hue_order=hue_order, palette=palette,
                       style=style, style_order=style_order, col=col, col_order=col_order, col_wrap=col_wrap,
                       row=row, row_order=row_order, estimator="mean", errorbar=errorbar_of(spread),
                       height=height, aspect=1.25, facet_kws={"sharey": False, "sharex": False},
                       err_kws={"alpha": 0.2}, linewidth=1.6)
    grid.set_xlabels("environment steps" if x == "env_steps" else x)
    for ax in grid.axes.flat:
        ax.ticklabel_format(axis="x", style="sci", scilimits=(0, 0))
    # One legend row above the panels, without seaborn's "hue"/"style" sub-title entries.
    legend = grid.legend
    entries = [(h, t.get_text()) for h, t in zip(legend.legend_handles, legend.texts)
               if t.get_text() not in (hue, style)]
    legend.remove()
    most = min(6, 3 * (grid.axes.shape[1] if col_wrap is None else min(col_wrap, len(col_order or [0]))))
    rows = math.ceil(len(entries) / most)
    grid.figure.legend([h for h, _ in entries], [t for _, t in entries], loc="lower center",
                       bbox_to_anchor=(0.5, 1.0), ncol=math.ceil(len(entries) / rows), frameon=False)
    return grid


def errorbar_of(spread: str):
    """Seaborn's `errorbar` for --spread: the t-interval's band (framework.api.t_band, the tables' interval:
    seaborn's own ("ci", 95) is a bootstrap, narrower than the t-interval with 3 to 5 seeds), or "sd"."""
    return api.t_band if spread == "ci" else "sd"


# A results page's cell over seeds: mean +- the 95% t-interval's half-width with n (fewer than 3 seeds
# said in the cell) and each seed's value in the order given (`seeds=False`: without them); kind="std"
# (--spread std) mean +- sample std; '-' where no run reached the point (framework/intervals.py).
spread = api.interval_cell


def cell_description(kind: str) -> str:
    """What a cell over seeds shows, for a table's caption."""
    if kind == "std":
        return "mean +- sample std over the n seeds"
    return ("mean +- the half-width of the 95% t-interval over the n seeds, t_{0.975,n-1} s / sqrt(n) "
            "(2.48 s with 3 seeds, 1.24 s with 5)")


def cell_note(kind: str) -> str:
    """The line under a printed table that says what its cells are."""
    return f"Cells: {cell_description(kind)}."


def markdown(table) -> str:
    """A pandas DataFrame as a Markdown table (framework's renderer), for a results page; "(no runs)"
    where the figure found none."""
    return "(no runs)" if table.empty else api.markdown_table(table)


def write_figure(fig, frame, out: Path, name: str) -> list[Path]:
    """<out>/<name>.png, .pdf and .csv (the frame: exactly the numbers plotted), each written atomically."""
    out.mkdir(parents=True, exist_ok=True)
    paths = [out / f"{name}.{ext}" for ext in ("png", "pdf", "csv")]
    api.atomic_write(paths[0], lambda f: fig.savefig(f, format="png", dpi=110, bbox_inches="tight"))
    api.atomic_write(paths[1], lambda f: fig.savefig(f, format="pdf", bbox_inches="tight"))
    api.atomic_write_text(paths[2], frame.to_csv(index=False))
    for p in paths:
        print(f"wrote {p}", file=sys.stderr)
    return paths

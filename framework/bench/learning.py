"""Learning tables from run directories: `python -m framework.bench.learning DIR [DIR ...]`.

One row per configuration (the config keys that differ between the runs found, seed excluded),
with the number of seeds and, over seeds, the mean +- the half-width of the 95% t-interval
(framework/intervals.py; `--spread std`: the sample std) of each run's score: the mean of its
last `--last` evaluations (default 4) of the actor's greedy return and, where recorded, of the
return greedy on the critic alone (`eval_return_critic_greedy`; the gap is the actor's lag), and
the actor's diagnostics at the end of the run (`actor_entropy`, nats per dimension, and
`actor_agreement`, from the last row of its train.jsonl; see the README's "A run's outputs").
Also the wall time per run. Prints a Markdown table; `--csv PATH` writes the numbers; `--grid algo`
prints the scores as a grid instead, a row per env and a column per value of the key.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import pandas as pd

from framework import api
from framework.envs import env_label
from framework.intervals import KINDS, interval_cell
from framework.results import METRIC_COLUMNS, read_jsonl

# Keys that differ between identical runs or only name where a run lives, and the seed (a row's runs
# are its seeds); total_steps stays a column: runs of another budget are another row.
IGNORED = {*api.RUNTIME_KEYS, "seed", "run"} - {"total_steps"}


def run_scores(frame: pd.DataFrame, last: int) -> pd.DataFrame:
    """One row per run: its config and the means of its last `last` evaluations."""
    rows = []
    for run, curve in frame.sort_values("step").groupby("run", sort=False):
        tail = curve.tail(last)
        row = curve.iloc[-1].to_dict()
        row["score"] = tail["eval_return_mean"].mean()
        row["score_critic_greedy"] = tail["eval_return_critic_greedy"].mean() \
            if "eval_return_critic_greedy" in tail else np.nan
        row["final_step"] = int(curve["step"].iloc[-1])
        row |= last_diagnostics(Path(run) / "train.jsonl")
        rows.append(row)
    return pd.DataFrame(rows)


DIAGNOSTICS = ("actor_entropy", "actor_agreement")


def last_diagnostics(train_log: Path) -> dict[str, float]:
    """The actor's diagnostics in the last row of a run's train.jsonl (NaN where not logged; a killed
    run's torn last line is not a row)."""
    rows = read_jsonl(train_log)
    last = rows[-1] if rows else {}
    return {key: float(last.get(key, np.nan)) for key in DIAGNOSTICS}


# Keys a run reads only where another key has a given value; elsewhere they are no part of its
# configuration (DecQN's runs from before and after critic.head_hidden became auto are one config).
READ_ONLY_WHERE = {"critic.head_hidden": ("critic.backbone", "torso_heads")}


def blank_unread_keys(runs: pd.DataFrame) -> pd.DataFrame:
    runs = runs.copy()
    for key, (other, value) in READ_ONLY_WHERE.items():
        if key in runs and other in runs:
            runs[key] = runs[key].where(runs[other].map(str) == value)
    return runs


# The env column is the task as the command line names it (framework.envs.env_label); these keys make it.
ENV_NAME_KEYS = {"env.suite", "env.id", "env.domain", "env.task", "env.structure", "env.game"}
SCORE_COLUMNS = {"score", "score_critic_greedy", "final_step", "env", *DIAGNOSTICS}


def varying_keys(runs: pd.DataFrame, frame: pd.DataFrame) -> list[str]:
    """The config keys whose value differs between the runs (every key of their configs, the env's
    naming keys excepted: the env column holds them). `frame`: the runs' evaluations, whose columns
    that change within a run are measurements (an older run's metrics too), not config."""
    measured = set(METRIC_COLUMNS) | SCORE_COLUMNS
    changes = frame.groupby("run").nunique(dropna=False).gt(1).any()
    measured |= set(changes[changes].index)
    config = [c for c in runs.columns if c not in measured | IGNORED | ENV_NAME_KEYS]
    # A key some runs lack (load_runs fills only framework keys added since; a piece's own keys differ) is a value.
    return sorted(c for c in config if runs[c].map(str).nunique(dropna=False) > 1)


def with_env(runs: pd.DataFrame) -> pd.DataFrame:
    keys = [c for c in runs.columns if c.startswith("env.")]
    named = [env_label({k[len("env."):]: v for k, v in row.items() if not (isinstance(v, float) and np.isnan(v))})
             for row in runs[keys].to_dict("records")]
    return runs.assign(env=named)


def as_text(runs: pd.DataFrame, keys: list[str]) -> pd.DataFrame:
    """`keys` as the table shows them: str, "-" where a run has none (so that groups compare values)."""
    return runs.assign(**{k: runs[k].map(lambda v: "-" if pd.isna(v) else str(v)) for k in keys})


def table(runs: pd.DataFrame, keys: list[str], kind: str = "ci") -> pd.DataFrame:
    """A row per configuration and final step (a run stopped early is not pooled with finished seeds)."""
    cell = lambda values, digits=1: interval_cell(values, digits, seeds=False, kind=kind)  # noqa: E731
    runs = as_text(with_env(runs), keys)
    group = ["env", *keys, "final_step"]
    out = []
    for values, g in runs.groupby(group, sort=True, dropna=False):
        values = dict(zip(group, values if isinstance(values, tuple) else (values,)))
        steps = values.pop("final_step")
        out.append({**values, "seeds": len(g), "steps": int(steps),
                    "return": cell(g["score"]), "critic greedy": cell(g["score_critic_greedy"]),
                    "actor entropy (end)": cell(g["actor_entropy"], 2),
                    "agreement (end)": cell(g["actor_agreement"], 2),
                    "per seed": ", ".join(f"{v:.1f}" for v in g.sort_values("seed")["score"]),
                    "wall min/run": f"{g['wall_s'].mean() / 60:.1f}"})
    return pd.DataFrame(out)


def grid(runs: pd.DataFrame, key: str, keys: list[str], kind: str = "ci") -> pd.DataFrame:
    """Scores as a grid: a row per env, a column per value of `key`, cells `mean +- h (95% t, n=seeds)`.
    Of the other varying `keys`, those that still vary between runs of one env and one value of `key`
    (not a preset's own keys, set by `key=algo`) split the rows, as do final steps runs stopped at."""
    runs = as_text(with_env(runs), keys)
    runs = runs.assign(steps=runs["final_step"])
    within = runs.groupby(["env", key])
    rows = ["env", *[k for k in keys if k != key and (within[k].nunique() > 1).any()]]
    rows += ["steps"] if (within["steps"].nunique() > 1).any() else []
    cells = runs.groupby([*rows, key], sort=True)["score"].agg(lambda g: interval_cell(g, seeds=False, kind=kind))
    return cells.unstack(key).fillna("-").reset_index().rename_axis(columns=None)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("dirs", nargs="+", help="run directories, or directories above them")
    parser.add_argument("--last", type=int, default=4, help="evaluations averaged per run (default 4)")
    parser.add_argument("--csv", help="also write the table as CSV here")
    parser.add_argument("--grid", metavar="KEY", help="print the scores as a grid instead: a row per env, a "
                                                     "column per value of KEY (e.g. algo)")
    parser.add_argument("--spread", choices=KINDS, default="ci",
                        help="cells over seeds: ci = mean +- the 95%% t-interval's half-width (default), "
                             "std = mean +- sample std")
    args = parser.parse_args(argv)
    if args.last < 1:
        parser.error("--last must be a positive integer")
    try:
        frame = api.load_runs(args.dirs)
        runs = blank_unread_keys(run_scores(frame, args.last))
    except (FileNotFoundError, api.ConfigError) as e:
        api.print_error(e)
        sys.exit(2)
    if args.grid and args.grid not in runs:
        print(f"error: --grid {args.grid}: no such key in the runs' configs (e.g. algo, critic.backbone)",
              file=sys.stderr)
        sys.exit(2)
    keys = varying_keys(runs, frame)
    result = (grid(runs, args.grid, sorted({*keys, args.grid}), args.spread) if args.grid
              else table(runs, keys, args.spread))
    print(api.markdown_table(result))
    print(f"\n{'95% t-interval of the mean' if args.spread == 'ci' else 'sample std'} over the n seeds of a cell")
    if args.csv:
        result.to_csv(args.csv, index=False)


if __name__ == "__main__":
    main()

"""A study's tables: trials.csv (one row per trial and seed), best.yaml, study.yaml, and the summary
`show` prints (one row per point: mean +- std of the seeds' final returns).

Every worker rewrites them after each trial from the storage, so they show the study so far;
with PostgreSQL each machine's study directory lists every trial but holds only its own runs.
"""
from __future__ import annotations

import math
from pathlib import Path

import optuna
import pandas as pd
import yaml
from optuna.trial import TrialState

from ablations.spec import Study, point_overrides
from ablations.storage import GRACE
from framework.api import atomic_write_text

TRIALS_CSV = "trials.csv"
RUN_COLUMNS = ("seed", "objective", "final_return", "auc", "final_q_mean", "steps", "state", "reason",
               "retry_of", "retried_by", "worker", "run_dir")


def trials_frame(study: optuna.Study, space_keys: list[str], heartbeat: int) -> pd.DataFrame:
    trials = study.get_trials(deepcopy=False)
    # a trial's retry (a lost worker's, by Optuna's stale-trial callback) or resumption (a preempted one's)
    retry_of = {t.number: t.system_attrs.get("failed_trial", t.user_attrs.get("resumes")) for t in trials}
    retried_by = {before: number for number, before in retry_of.items() if before is not None}
    rows = []
    for t in trials:
        reason = t.user_attrs.get("reason", "")
        if t.state == TrialState.FAIL and not reason:
            reason = f"worker lost: no heartbeat for {GRACE * heartbeat} s"
        common = {"trial": t.number, "point": t.user_attrs.get("point", ""),
                  **{key: t.params.get(key, t.system_attrs.get("fixed_params", {}).get(key)) for key in space_keys},
                  "objective": t.value if t.state == TrialState.COMPLETE else math.nan,
                  "state": t.state.name, "reason": reason, "retry_of": retry_of[t.number],
                  "retried_by": retried_by.get(t.number), "worker": t.user_attrs.get("worker", "")}
        seeds = sorted((int(k.removeprefix("seed_")), v) for k, v in t.user_attrs.items() if k.startswith("seed_"))
        for seed, record in seeds or [(None, {})]:
            rows.append({**common, "seed": seed, "final_return": record.get("final_return", math.nan),
                         "auc": record.get("auc", math.nan), "final_q_mean": record.get("final_q_mean", math.nan),
                         "steps": record.get("steps"), "run_dir": record.get("run_dir", "")})
    frame = pd.DataFrame(rows, columns=["trial", "point", *space_keys, *RUN_COLUMNS])
    # integers with gaps (a waiting trial has no seed yet): nullable ints, so the csv says 3, not 3.0
    return frame.astype({key: "Int64" for key in ("seed", "steps", "retry_of", "retried_by")})


def summary(frame: pd.DataFrame, space_keys: list[str]) -> pd.DataFrame:
    """One row per point that finished (complete or pruned): its seeds' last returns, mean and sample
    std (ddof=1, as the plots' error bars; NaN for one seed), and the env steps they were reached at
    (`min_steps`, `max_steps`: a pruned seed's return is the one it was stopped at)."""
    done = frame[frame["state"].isin(["COMPLETE", "PRUNED"])]
    groups = done.groupby(["point", "state"], sort=False)
    table = groups.agg(**{key: (key, "first") for key in space_keys}, seeds=("seed", "count"),
                       min_steps=("steps", "min"), max_steps=("steps", "max"),
                       mean=("final_return", "mean"), std=("final_return", "std"),
                       objective=("objective", "first")).reset_index()
    return table[[*space_keys, "state", "seeds", "min_steps", "max_steps", "mean", "std", "objective"]]


def steps_cell(low, high) -> str:
    if pd.isna(low):
        return "-"
    return f"{low}" if low == high else f"{low}-{high}"


def format_summary(table: pd.DataFrame, space_keys: list[str]) -> str:
    lines = [" | ".join([*space_keys, "state", "seeds", "steps", "return (mean +- std)"])]
    for _, row in table.iterrows():
        cells = [str(row[k]) for k in space_keys] + [row["state"], str(row["seeds"]),
                                                     steps_cell(row["min_steps"], row["max_steps"]),
                                                     f"{row['mean']:.1f} +- {row['std']:.1f}"]
        lines.append(" | ".join(cells))
    return "\n".join(lines)


def space_keys(spec: Study) -> list[str]:
    return list(spec.choices()) if spec.sampler == "grid" else list(spec.distributions)


def write(spec: Study, study: optuna.Study) -> None:
    """trials.csv, best.yaml and study.yaml in the study directory."""
    keys = space_keys(spec)
    frame = trials_frame(study, keys, spec.heartbeat)
    out = spec.out_dir
    atomic_write_text(out / TRIALS_CSV, frame.to_csv(index=False))
    meta = {"study": spec.study, "name": spec.name, "description": spec.description, "env": spec.env,
            "scale": spec.scale, "storage": str(spec.storage) if spec.storage else "journal.log",
            "space_keys": keys, "plot": spec.plot, "signature": spec.signature()}
    atomic_write_text(out / "study.yaml", yaml.safe_dump(meta, sort_keys=False))
    if study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,)):
        best = study.best_trial
        params = {k: best.params[k] for k in keys if k in best.params}
        atomic_write_text(out / "best.yaml", yaml.safe_dump(
            {"trial": best.number, "point": best.user_attrs.get("point"), "objective": best.value,
             "direction": spec.direction, "params": params,
             "overrides": [*spec.base, *point_overrides(params)]}, sort_keys=False))


def stored_name(study_dir: Path) -> str | None:
    """The storage name of the study this directory holds, if any."""
    path = study_dir / "study.yaml"
    return yaml.safe_load(path.read_text())["name"] if path.is_file() else None


def read(study_dir: Path) -> tuple[dict, pd.DataFrame]:
    meta = yaml.safe_load((study_dir / "study.yaml").read_text())
    return meta, pd.read_csv(study_dir / TRIALS_CSV)

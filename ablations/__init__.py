"""Optuna studies over the framework (`python -m ablations study=<name> ...`; see ablations/README.md).

A study is one YAML in `ablations/conf/study/`; its trials are ordinary framework runs under the
study directory, run through the framework's public functions only. From Python:

    from ablations import run_study, study_dir
    path = run_study("context_size", ["env=cheetah_run", "scale=smoke", "workers=1"])
    frame = framework.api.load_runs([path])          # every run of the study
"""
from __future__ import annotations

from pathlib import Path
from typing import Sequence

from ablations import driver
from ablations.spec import build

__all__ = ["run_studies", "run_study", "study_dir"]


def study_dir(study: str, overrides: Sequence[str] = ()) -> Path:
    """Where the study with these overrides keeps its storage, trials.csv, runs and plots (nothing runs)."""
    return build([f"study={study}", *overrides]).out_dir


def run_study(study: str, overrides: Sequence[str] = ()) -> Path:
    """Run the study, or resume it (finished points are not run again); returns its directory.

    `overrides` are the command line's: study keys (seeds=, workers=, scale=, storage=, ...),
    space keys (k=0,2,4) and framework keys for every trial. Raises framework.api.ConfigError
    (one line) on bad input before any trial runs.
    """
    args = [f"study={study}", *overrides]
    return driver.run(build(args), args)


def run_studies(study: str, overrides_per_study: Sequence[Sequence[str]]) -> list[Path]:
    """`run_study` for each list of overrides (a figure's tasks), every study checked before any runs."""
    specs = [(build(args), args) for args in ([f"study={study}", *overrides] for overrides in overrides_per_study)]
    return [driver.run(spec, args) for spec, args in specs]

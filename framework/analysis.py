"""Reading runs: many run directories as one tidy frame, config differences, learning curves."""
from __future__ import annotations

import math
import os
from pathlib import Path
from typing import TYPE_CHECKING, Iterable

from omegaconf import OmegaConf

from framework.config import with_added_defaults
from framework.results import RunDir, atomic_write

if TYPE_CHECKING:
    from matplotlib.figure import Figure


def curve_figure(rows: list[dict], title: str) -> Figure:
    """The evaluation return (mean +- std) by step and, where the run has an actor beside its critic,
    the critic-greedy return (`eval_return_critic_greedy`: the gap is the actor's lag)."""
    from matplotlib.figure import Figure  # not pyplot: no global backend or figure list; imported here, as
    # pandas below, so that the command line (which draws at its first evaluation) starts a second sooner
    steps = [r["step"] for r in rows]
    mean = [r["eval_return_mean"] for r in rows]
    std = [r["eval_return_std"] for r in rows]
    greedy = [r.get("eval_return_critic_greedy", math.nan) for r in rows]
    fig = Figure(figsize=(6, 4))
    ax = fig.subplots()
    ax.plot(steps, mean, marker="o", label="policy")
    ax.fill_between(steps, [m - s for m, s in zip(mean, std)], [m + s for m, s in zip(mean, std)], alpha=0.25)
    if any(math.isfinite(g) for g in greedy):
        ax.plot(steps, greedy, marker=".", linestyle="--", label="greedy on the critic")
        ax.legend(loc="best")
    ax.set(xlabel="environment steps", ylabel="evaluation return", title=title)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    return fig


def plot_curve(rows: list[dict], path: Path, title: str) -> None:
    """curve.png: `curve_figure`, written atomically."""
    fig = curve_figure(rows, title)
    atomic_write(path, lambda f: fig.savefig(f, format="png", dpi=100))


def _flatten(config: dict, prefix: str = "") -> dict:
    flat = {}
    for key, value in config.items():
        if isinstance(value, dict):
            flat.update(_flatten(value, f"{prefix}{key}."))
        else:
            flat[f"{prefix}{key}"] = str(value) if isinstance(value, list) else value
    return flat


def flat_config(cfg) -> dict:
    """key.path -> value of a config, resolved; `out_dir` dropped (it names where a run lives, and
    outside Hydra its default does not resolve). Lists become their text, as in load_runs."""
    container = OmegaConf.to_container(OmegaConf.create(cfg) if isinstance(cfg, dict) else cfg, resolve=False)
    container.pop("out_dir", None)
    return _flatten(OmegaConf.to_container(OmegaConf.create(container), resolve=True))


def config_differences(saved, wanted, may_differ: Iterable[str] = ()) -> dict[str, tuple]:
    """{key: (saved value, wanted value)} for the keys both configs have whose values differ, except
    `may_differ` (keys only one side has, e.g. added to the framework since, are not compared)."""
    a, b = flat_config(saved), flat_config(wanted)
    skip = set(may_differ)
    return {k: (a[k], b[k]) for k in a if k in b and k not in skip and a[k] != b[k]}  # in the config's order


def load_runs(paths: Iterable[str | os.PathLike]):
    """One tidy pandas frame: a row per (run, evaluation), config keys as columns, `run` = its dir.

    A path may be a run directory or any directory above run directories (a run found under two of
    them is read once). `run` and `out_dir` are
    the absolute path of the directory the run was found in, whether Hydra named it or `out_dir=`
    did, and wherever it has been moved since.
    """
    import pandas as pd

    frames, seen = [], set()
    for root in paths:
        root = Path(root)
        for metrics in sorted([root / "metrics.csv"] if (root / "metrics.csv").exists() else root.rglob("metrics.csv")):
            if metrics.resolve() in seen or metrics.stat().st_size == 0:  # found twice (paths that overlap);
                continue                                                  # or written before its first row
            seen.add(metrics.resolve())
            run = RunDir(metrics.parent)
            frame = pd.read_csv(metrics)
            # A key the run predates reads as its default, the value the run had in effect.
            config = _flatten(OmegaConf.to_container(with_added_defaults(OmegaConf.load(run.config))))
            config["out_dir"] = config["run"] = str(run.path.absolute())
            added = {key: [value] * len(frame) for key, value in config.items() if key not in frame.columns}
            frames.append(pd.concat([frame, pd.DataFrame(added, index=frame.index)], axis=1))  # one block, not a column at a time
    if not frames:
        raise FileNotFoundError(f"no metrics.csv under {[str(p) for p in paths]}")
    return pd.concat(frames, ignore_index=True)

"""A plan before a spend: the jobs a paper-scale command would launch and the compute they need,
estimated from a benchmark's update rates (the bench.json `python -m framework.bench` writes).

A run's estimate is its gradient updates (total_steps x updates_per_step) over the updates/s of
the benchmark row of its preset on the benchmarked shape nearest to its env's (N, then obs size),
preferring the row of its critic backbone. Env steps, evaluations and checkpoints are not counted,
so it is a lower bound; presets the benchmark has no row for (td3, sac, ...) are left unestimated.
"""
from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

from framework.errors import ConfigError

DEFAULT_BENCH = Path("bench.json")  # where `python -m framework.bench` writes on this machine
MAKE_BENCH = "python -m framework.bench --out bench.json"  # how to measure one (minutes, on the machine that runs)


@dataclass
class Rate:
    updates_per_s: float
    row: str  # which benchmark row: "dac_ac[per_dimension] on humanoid_stand (67/21)"


def read_bench(source: Path) -> tuple[dict, list[dict]]:
    """A bench.json's document and its rows with a measured rate; a ConfigError saying how to make one
    where `source` cannot be read as one."""
    try:
        doc = json.loads(Path(source).read_text())
        return doc, [r for r in doc["rows"] if "updates_per_s" in r]
    except (OSError, ValueError, KeyError, TypeError) as e:
        raise ConfigError(f"bench: cannot read {source} as a bench.json ({type(e).__name__}); make one on the "
                          f"machine the jobs run on with {MAKE_BENCH}") from None


def load_bench(path: Path | None, option: str = "--bench") -> tuple[list[dict], str]:
    """The rows with a measured rate, and a line saying where they come from. With no path: ./bench.json
    if there is one (this machine's), else no rows. `option`: how the caller's command takes a path."""
    source = path or DEFAULT_BENCH
    if path is None and not source.is_file():
        return [], f"no bench.json here: compute not estimated (make one with {MAKE_BENCH}, or pass {option})"
    doc, rows = read_bench(source)
    settings = doc.get("settings", {})
    machine = doc.get("machine", {})
    where = machine.get("device") or machine.get("cpu") or "its machine"
    return rows, (f"rates from {source} ({len(rows)} rows, {settings.get('dtype', 'fp32')}"
                  f"{' compiled' if settings.get('compile') else ''}, measured on {where})")


def check_bench(path: Path | None) -> Path | None:
    """`path` if `load_bench` reads it (a ConfigError saying how to make one if not): checked before
    the jobs of a dry run are composed, which takes a while for a paper-scale command."""
    load_bench(path)
    return path


def update_rate(cfg, obs_dim: int, n_dims: int, rows: list[dict]) -> Rate | None:
    preset = cfg.algo
    candidates = [r for r in rows if r.get("preset", r.get("algo")) == preset]
    if not candidates:
        return None
    backbone = cfg.get("critic", {}).get("backbone", "auto")

    def distance(r):
        wrong_backbone = backbone != "auto" and r.get("backbone") != backbone
        default_row = backbone == "auto" and r.get("algo") not in (preset, f"{preset}[per_dimension]", f"{preset}[shared]")
        return (wrong_backbone, default_row, abs(math.log(r["n_dims"] / n_dims)), abs(math.log(r["obs_dim"] / obs_dim)))

    best = min(candidates, key=distance)
    return Rate(best["updates_per_s"]["median"], f"{best['algo']} on {best['shape']} ({best['obs_dim']}/{best['n_dims']})")


def run_hours(cfg, rate: Rate | None) -> float:
    """Update time of one run in hours (nan without a rate)."""
    if rate is None:
        return math.nan
    return cfg.total_steps * cfg.updates_per_step / rate.updates_per_s / 3600


def format_hours(hours: float) -> str:
    return "-" if not math.isfinite(hours) else f"{hours:.1f} h" if hours >= 1 else f"{hours * 60:.0f} min"


def format_rate(rate: Rate | None) -> str:
    """A plan table's rate cell: the updates/s and the benchmark row it comes from."""
    return f"{rate.updates_per_s:.1f} upd/s, {rate.row}" if rate else "not benchmarked"


def format_total(hours: float, estimated: bool, unestimated: int, source: str, of: str = "") -> str:
    """A plan's closing words: the update time (`of` which runs) in all (`estimated`: any run had a
    rate), the runs left unestimated, where the rates come from."""
    return (f"update time{of}: {format_hours(hours) if estimated else '-'} in all"
            f"{f' ({unestimated} runs not estimated)' if unestimated else ''}, env steps and evaluations not counted; "
            f"{source}. Dry run: nothing launched.")

"""Per-task intervals over seeds: the cell every results table shows.

The interval is Student's t-interval of the mean over seeds, mean +- t_{0.975, n-1} * s / sqrt(n),
s the sample std (ddof=1): exact where the seeds' scores are normal, and honest about how few seeds
there are. With 3 seeds t_{0.975, 2} = 4.303, so the 95% interval is mean +- 2.48 s (4.97 s wide);
with 5 seeds t_{0.975, 4} = 2.776, mean +- 1.24 s; with 2 seeds t_{0.975, 1} = 12.71, mean +- 8.98 s.
A cell with fewer than 3 seeds says so. `kind="std"` keeps mean +- sample std instead.
"""
from __future__ import annotations

import math

import numpy as np

KINDS = ("ci", "std")
CONFIDENCE = 0.95
FEW_SEEDS = 3  # fewer seeds than this: the cell says so


def t_interval(values, confidence: float = CONFIDENCE) -> tuple[float, float, int]:
    """(mean, half-width, n) of the t-interval over the finite `values`; half-width NaN below 2 values."""
    x = np.asarray(values, dtype=np.float64)
    x = x[np.isfinite(x)]
    n = len(x)
    if n == 0:
        return math.nan, math.nan, 0
    if n == 1:
        return float(x[0]), math.nan, 1
    from scipy import stats  # a second of import that only results tables need, not the command line

    half = stats.t.ppf(0.5 + confidence / 2, n - 1) * x.std(ddof=1) / math.sqrt(n)
    return float(x.mean()), float(half), n


def interval_cell(values, digits: int = 1, seeds: bool = True, kind: str = "ci") -> str:
    """A results table's cell over seeds: `mean +- h (95% t, n=3: each seed's value)`, h the
    t-interval's half-width (kind="ci") or the sample std (kind="std"); `seeds=False` leaves the
    seeds' values out. Fewer than 3 seeds are named in the cell; a lone seed has no interval;
    '-' where no run reached the point."""
    if kind not in KINDS:
        raise ValueError(f"kind must be one of {', '.join(KINDS)}, got {kind!r}")
    x = np.asarray(values, dtype=np.float64)
    x = x[np.isfinite(x)]
    n = len(x)
    if n == 0:
        return "-"
    each = ", ".join(f"{v:.{digits}f}" for v in x)
    few = f", under {FEW_SEEDS} seeds" if n < FEW_SEEDS else ""
    listed = f": {each}" if seeds and n > 1 else ""
    if n == 1:
        return f"{each} (n=1{few}, no interval)"
    mean, half, _ = t_interval(x)
    width, name = (half, f"{CONFIDENCE:.0%} t") if kind == "ci" else (float(x.std(ddof=1)), "std")
    return f"{mean:.{digits}f} +- {width:.{digits}f} ({name}, n={n}{few}{listed})"


def t_band(values) -> tuple[float, float]:
    """(low, high) of the 95% t-interval: a curve's band (seaborn's `errorbar` as a callable)."""
    mean, half, _ = t_interval(values)
    return mean - half, mean + half

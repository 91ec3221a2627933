"""Timing: device synchronisation, the peak matmul rate, and the timed repeats of one
implementation's update."""
from __future__ import annotations

import contextlib
import math
import resource
import signal
import statistics
import threading
import time

import torch


def sync(device: torch.device) -> None:
    if device.type == "cuda":
        torch.cuda.synchronize(device)


def _mm_seconds(a: torch.Tensor, b: torch.Tensor, c: torch.Tensor, device: torch.device, inner: int) -> float:
    t0 = time.perf_counter()
    for _ in range(inner):
        torch.mm(a, b, out=c)
    sync(device)
    return (time.perf_counter() - t0) / inner


def peak_matmul_gflops(n_max: int, dtype: torch.dtype, device: torch.device, repeats: int = 5,
                       budget_s: float = 5.0) -> tuple[float, int]:
    """Best-of-`repeats` rate of an n x n x n GEMM, GFLOP/s, and the n it ran at.

    n starts at 256 (or n_max if smaller) and doubles up to n_max while the timed repeats at the
    next size (8x the work) are expected to fit in `budget_s`: a dtype the device runs slowly (bf16
    on a CPU without native bf16: up to 350x slower than fp32) is measured at a smaller n in
    seconds instead of minutes at n_max."""
    g = torch.Generator(device="cpu").manual_seed(0)
    inner = 1 if device.type == "cpu" else 10
    n = min(256, n_max)
    while True:
        a = torch.randn(n, n, generator=g).to(device=device, dtype=dtype)
        b = torch.randn(n, n, generator=g).to(device=device, dtype=dtype)
        c = torch.empty(n, n, device=device, dtype=dtype)
        torch.mm(a, b, out=c)  # the first call sets up the kernel
        sync(device)
        best = _mm_seconds(a, b, c, device, inner)
        if n >= n_max or 8 * best * inner * (repeats + 1) > budget_s:
            break
        n = min(2 * n, n_max)
    for _ in range(repeats - 1):
        best = min(best, _mm_seconds(a, b, c, device, inner))
    return 2 * n**3 / best / 1e9, n


class RowTooSlow(Exception):
    """An update ran past the benchmark's per-row bound (--max-update-s)."""


@contextlib.contextmanager
def time_limit(seconds: float):
    """Raise RowTooSlow once `seconds` have passed, at the next Python-level step of the code inside
    (a torch op in progress finishes first). Signals reach only the main thread: elsewhere the
    block runs to its end and the caller compares its time with the bound."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def on_alarm(signum, frame):
        raise RowTooSlow

    previous = signal.signal(signal.SIGALRM, on_alarm)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)


class Timed:
    """One implementation's update, cycling through the fixed batches."""

    def __init__(self, update, batches, device: torch.device, cycle: int):
        self.update, self.batches, self.device, self.cycle = update, batches, device, cycle
        self.i = 0
        self.rates: list[float] = []
        self.per_repeat = cycle
        self.faults = self.timed_updates = 0

    def run(self, n: int, count: bool = False) -> float:
        sync(self.device)
        faults = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
        t0 = time.perf_counter()
        for _ in range(n):
            self.update(self.batches[self.i % len(self.batches)])
            self.i += 1
        sync(self.device)
        dt = time.perf_counter() - t0
        if count:
            self.faults += resource.getrusage(resource.RUSAGE_SELF).ru_minflt - faults
            self.timed_updates += n
        return dt

    def warm(self, min_time: float) -> float:
        """One actor cycle; sets how many updates a timed repeat takes. Returns its seconds."""
        dt = self.run(self.cycle)
        self.per_repeat = self.cycle * max(1, math.ceil(min_time / max(dt, 1e-9)))
        return dt

    def repeat(self) -> None:
        self.rates.append(self.per_repeat / self.run(self.per_repeat, count=True))

    def summary(self) -> dict:
        r = self.rates
        return {"median": statistics.median(r), "min": min(r), "max": max(r), "repeats": r,
                "updates_per_repeat": self.per_repeat,
                "page_faults_per_update": self.faults / max(1, self.timed_updates)}


def paired_ratio(numerator: Timed, denominator: Timed) -> dict:
    """Rate ratio of two implementations whose repeats alternated: the median (and range) of
    the ratios of neighbouring repeats, which the machine's slow drifts in speed cancel out of."""
    ratios = [a / b for a, b in zip(numerator.rates, denominator.rates)]
    return {"median": statistics.median(ratios), "min": min(ratios), "max": max(ratios)}

"""Timing: device synchronisation, the peak matmul rate, and the timed repeats of one
implementation's update."""
from __future__ import annotations

import math
import resource
import statistics
import time

import torch


def sync(device: torch.device) -> None:
    if device.type == "cuda":
        torch.cuda.synchronize(device)


def peak_matmul_gflops(n: int, dtype: torch.dtype, device: torch.device, repeats: int = 5) -> float:
    """Best-of-`repeats` rate of an n x n x n GEMM, GFLOP/s."""
    g = torch.Generator(device="cpu").manual_seed(0)
    a = torch.randn(n, n, generator=g).to(device=device, dtype=dtype)
    b = torch.randn(n, n, generator=g).to(device=device, dtype=dtype)
    c = torch.empty(n, n, device=device, dtype=dtype)
    torch.mm(a, b, out=c)
    sync(device)
    best = math.inf
    inner = 1 if device.type == "cpu" else 10
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(inner):
            torch.mm(a, b, out=c)
        sync(device)
        best = min(best, (time.perf_counter() - t0) / inner)
    return 2 * n**3 / best / 1e9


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

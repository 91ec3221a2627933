"""The whole benchmark: the peak matmul rate, every row, the loop-overhead runs, as the
bench.json document."""
from __future__ import annotations

import datetime as _dt
import os
import sys
import time
from dataclasses import asdict

import torch

from framework import allocator
from framework.bench.machine import machine_info, torch_threads
from framework.bench.overhead import loop_overhead, overhead_tasks
from framework.bench.report import format_peak, format_row_line
from framework.bench.rows import bench_row
from framework.bench.settings import BenchSettings, parse_algo, parse_shape
from framework.bench.timing import peak_matmul_gflops
from framework.hardware import describe, resolve_device

SCHEMA = 1


def _log(settings: BenchSettings, msg: str) -> None:
    if settings.verbose:
        print(msg, file=sys.stderr, flush=True)


def run_benchmark(settings: BenchSettings) -> dict:
    """Run every row (and the loop-overhead runs); return the bench.json document."""
    if settings.dtype not in ("fp32", "bf16"):
        raise ValueError(f"--dtype must be fp32 or bf16, got {settings.dtype!r}")
    if settings.allocator not in ("tuned", "default"):
        raise ValueError(f"--allocator must be tuned or default, got {settings.allocator!r}")
    tuned = allocator.tune_allocator() if settings.allocator == "tuned" else False
    with torch_threads(settings.threads):
        return _run(settings, tuned)


def _run(settings: BenchSettings, tuned: bool) -> dict:
    device = resolve_device(settings.device)
    specs = [parse_algo(a) for a in settings.algos]
    shapes = [parse_shape(s) for s in settings.shapes]
    doc = {"schema": SCHEMA, "created": _dt.datetime.now().isoformat(timespec="seconds"),
           "command": settings.command, "machine": machine_info(device), "settings": asdict(settings),
           "allocator": {"mode": settings.allocator, "tuned": tuned, "settings": allocator.allocator_state(),
                         "thp": os.environ.get(allocator.THP_ENV) == "1"}}
    machine = doc["machine"]
    _log(settings, f"machine: {describe(machine)}")
    if settings.dtype == "bf16" and not machine["bf16_native"]:
        _log(settings, f"bf16 is not native here: {machine['bf16_why']}; a row whose first update takes over "
             f"--max-update-s {settings.max_update_s:g} s is skipped")
    t0 = time.perf_counter()
    peak = {"gemm_n": settings.gemm_n, "fp32_n": None, "fp32_gflops": None, "bf16_n": None, "bf16_gflops": None}
    for dtype in ("fp32", "bf16") if settings.dtype == "bf16" else ("fp32",):
        peak[f"{dtype}_gflops"], peak[f"{dtype}_n"] = peak_matmul_gflops(
            settings.gemm_n, getattr(torch, {"fp32": "float32", "bf16": "bfloat16"}[dtype]), device,
            settings.gemm_repeats)
    doc["peak"] = peak
    _log(settings, f"peak matmul: {format_peak(peak)}")
    rows = []
    for shape in shapes:
        for spec in specs:
            t_row = time.perf_counter()
            try:
                row = bench_row(settings, spec, shape, device, peak)
            except Exception as e:  # noqa: BLE001  (one broken row must not lose the others)
                row = {"algo": spec.name, "preset": spec.preset, "shape": shape[0], "obs_dim": shape[1],
                       "n_dims": shape[2], "status": f"error: {type(e).__name__}: {e}"}
            row["row_s"] = time.perf_counter() - t_row
            rows.append(row)
            _log(settings, format_row_line(row))
    doc["rows"] = rows
    doc["overhead"] = []
    if settings.overhead:
        for task in overhead_tasks(shapes):
            for algo in settings.overhead_algos:
                t_task = time.perf_counter()
                try:
                    result = loop_overhead(settings, task, algo, device)
                except Exception as e:  # noqa: BLE001
                    result = {"task": task, "algo": algo, "status": f"error: {type(e).__name__}: {e}"}
                result["run_s"] = time.perf_counter() - t_task
                doc["overhead"].append(result)
                _log(settings, f"overhead {task} {algo}: " + (
                    f"update+env {result['inside_frac']:.1%}" if "inside_frac" in result else result["status"]))
    doc["total_s"] = time.perf_counter() - t0
    return doc

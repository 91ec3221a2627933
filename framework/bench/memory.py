"""Memory: the bytes of the persistent tensors and the growth over a stretch of work (the method
is in framework/bench/README.md)."""
from __future__ import annotations

import gc
import resource
import sys

import torch

from framework import allocator
from framework.bench.timing import sync

MiB = 2**20


def _proc_status(key: str) -> int | None:
    try:
        with open("/proc/self/status") as f:
            for line in f:
                if line.startswith(key + ":"):
                    return int(line.split()[1]) * 1024
    except OSError:
        return None
    return None


def _reset_hwm() -> bool:
    try:
        with open("/proc/self/clear_refs", "w") as f:
            f.write("5")
        return _proc_status("VmHWM") is not None
    except OSError:
        return False


def _maxrss() -> int:
    """The process's peak resident set in bytes (getrusage reports KiB on Linux, bytes on macOS)."""
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return rss if sys.platform == "darwin" else rss * 1024


class MemoryProbe:
    """Memory growth over a stretch of work (the method is in framework/bench/README.md)."""

    def __init__(self, device: torch.device):
        self.device = device

    def __enter__(self):
        gc.collect()
        if self.device.type == "cuda":
            sync(self.device)
            torch.cuda.reset_peak_memory_stats(self.device)
            self.base, self.method = torch.cuda.memory_allocated(self.device), "cuda.max_memory_allocated"
        else:
            allocator.trim()
            if _reset_hwm():
                self.base, self.method = _proc_status("VmRSS"), "VmHWM-VmRSS"
            else:
                self.base, self.method = _maxrss(), "ru_maxrss"
        return self

    def __exit__(self, *exc):
        if self.device.type == "cuda":
            sync(self.device)
            peak = torch.cuda.max_memory_allocated(self.device)
        elif self.method == "VmHWM-VmRSS":
            peak = _proc_status("VmHWM")
        else:
            peak = _maxrss()
        self.growth = max(0, peak - self.base)
        return False


def persistent_bytes(modules, optimizers) -> int:
    """Bytes of parameters, buffers, gradients and optimizer state, each tensor counted once."""
    seen, total = set(), 0

    def add(t):
        nonlocal total
        if torch.is_tensor(t) and t.numel() and t.data_ptr() not in seen:
            seen.add(t.data_ptr())
            total += t.numel() * t.element_size()

    for m in modules:
        if m is None:
            continue
        for p in m.parameters():
            add(p)
            add(p.grad)
        for b in m.buffers():
            add(b)
    for opt in optimizers:
        if opt is None:
            continue
        for state in opt.state.values():
            for v in state.values():
                add(v)
    return total


def memory_record(static: int, growth: int, method: str) -> dict:
    return {"peak_mib": (static + growth) / MiB, "static_mib": static / MiB, "dynamic_mib": growth / MiB,
            "method": method}

"""The machine the benchmark runs on: what it is, and torch's thread count while it runs."""
from __future__ import annotations

import contextlib
import os
import platform

import torch


def machine_info(device: torch.device) -> dict:
    name = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    name = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    info = {"device": device.type, "cpu_name": name, "threads": torch.get_num_threads(),
            "cpu_count": os.cpu_count(), "torch": torch.__version__, "platform": platform.platform()}
    if device.type == "cuda":
        info["device_name"] = torch.cuda.get_device_name(device)
    else:
        info["device_name"] = f"{name} ({torch.get_num_threads()} threads)"
    return info


@contextlib.contextmanager
def torch_threads(n: int | None):
    """Torch's intra-op thread count set to `n` (None: unchanged) for the duration, then restored."""
    before = torch.get_num_threads()
    if n:
        torch.set_num_threads(n)
    try:
        yield
    finally:
        torch.set_num_threads(before)

"""The machine the benchmark runs on (framework.hardware's report), and torch's thread count while it runs."""
from __future__ import annotations

import contextlib

import torch

from framework.hardware import machine_report


def machine_info(device: torch.device) -> dict:
    """The hardware report; a CPU's device_name also says how many threads the rows ran on."""
    info = machine_report(device)
    if device.type == "cpu":
        info["device_name"] = f"{info['cpu_model']} ({info['threads']} threads)"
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

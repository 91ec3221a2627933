"""The device a run computes on (`resolve_device`), and the machine a run or a benchmark runs on:
the CPU (its model and the instruction-set features that decide matmul speed) or the CUDA device,
and whether bf16 matmuls are native there.

bf16 is native on CUDA devices with bf16 tensor cores (compute capability 8.0 and up) and on CPUs
with AMX (amx_bf16) or AVX512_BF16, where oneDNN runs bf16 GEMMs in hardware. Elsewhere torch
converts bf16 to fp32 and back around the arithmetic, and bf16 is far slower than fp32: on an AMD
EPYC with AVX2 and FMA only (2026-12-16), a 256x256 bf16 matmul ran at 1.9 GFLOP/s against 42 in
fp32 (22x slower), a 2048^3 one about 350x slower.
"""
from __future__ import annotations

import functools
import os
import platform

import torch

from framework.errors import ConfigError

# /proc/cpuinfo flag -> the name the report prints, in the order that matters for matmuls.
ISA_FEATURES = {"avx2": "AVX2", "fma": "FMA", "avx512f": "AVX-512", "avx512_bf16": "AVX512_BF16",
                "amx_tile": "AMX", "amx_bf16": "AMX-BF16"}
BF16_PENALTY = "bf16 matmuls run 22-350x slower than fp32 (256^2 to 2048^3 on an AVX2-only AMD EPYC, 2026-12-16)"


@functools.lru_cache(maxsize=None)
def _cpuinfo(path: str = "/proc/cpuinfo") -> dict:
    """The first CPU's entries of /proc/cpuinfo ("model name", "vendor_id", "flags", ...), {} where it
    is absent (not Linux). Read once: the CPU does not change under a running process."""
    entries = {}
    try:
        with open(path) as f:
            for line in f:
                if not line.strip():
                    break  # the end of the first CPU's block
                key, _, value = line.partition(":")
                entries[key.strip()] = value.strip()
    except OSError:
        pass
    return entries


def _cpu_flags() -> frozenset | None:
    flags = _cpuinfo().get("flags")
    return frozenset(flags.split()) if flags is not None else None


def bf16_support(device: torch.device) -> tuple[bool, str]:
    """Whether bf16 matmuls are native on `device`, and why (one phrase)."""
    if device.type == "cuda":
        major, minor = torch.cuda.get_device_capability(device)
        if (major, minor) >= (8, 0):
            return True, f"bf16 tensor cores (compute capability {major}.{minor})"
        return False, f"no bf16 tensor cores (compute capability {major}.{minor}, below 8.0)"
    flags = _cpu_flags()
    if flags is None:
        return False, "its CPU flags are unknown (no /proc/cpuinfo), so native bf16 is not known"
    if "amx_bf16" in flags:
        return True, "AMX (amx_bf16)"
    if "avx512_bf16" in flags:
        return True, "AVX512_BF16"
    return False, "no AMX or AVX512_BF16: " + BF16_PENALTY


def machine_report(device: torch.device) -> dict:
    """The machine as a run sees it: device, CPU model and ISA features, torch and its threads,
    and whether bf16 matmuls are native (bf16_native, with bf16_why)."""
    info, flags = _cpuinfo(), _cpu_flags()
    model = info.get("model name") or platform.processor() or platform.machine()
    report = {"device": device.type, "device_name": model, "cpu_model": model, "cpu_vendor": info.get("vendor_id"),
              "cpu_count": os.cpu_count(),
              # Without /proc/cpuinfo, torch's own dispatch level (e.g. AVX2, AVX512, DEFAULT) stands in.
              "isa": ([name for flag, name in ISA_FEATURES.items() if flag in flags] if flags is not None
                      else [f"torch dispatch {torch.backends.cpu.get_cpu_capability()}"]),
              "torch": torch.__version__, "threads": torch.get_num_threads(), "platform": platform.platform()}
    if device.type == "cuda":
        major, minor = torch.cuda.get_device_capability(device)
        report.update(device_name=torch.cuda.get_device_name(device), capability=f"{major}.{minor}")
    report["bf16_native"], report["bf16_why"] = bf16_support(device)
    return report


def describe(report: dict) -> str:
    """One line: device, ISA features (CPU) or capability (CUDA), threads, and bf16's standing."""
    where = (f"{report['device_name']} (capability {report['capability']})" if report["device"] == "cuda"
             else f"{report['cpu_model']} ({' '.join(report['isa']) or 'no AVX2, AVX-512 or AMX'})")
    bf16 = "native" if report["bf16_native"] else "not native"
    threads = f"{report['threads']} thread{'s' if report['threads'] != 1 else ''}"
    return f"{where}, {threads}, torch {report['torch']}; bf16 matmuls {bf16}"


DEVICES = ("auto", "cpu", "cuda")


def resolve_device(name: str) -> torch.device:
    """`device=auto` is CUDA where available, else the CPU; `device=cuda` without CUDA is a ConfigError."""
    if name not in DEVICES:
        raise ConfigError(f"device must be one of {', '.join(DEVICES)}, got '{name}'")
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    if name == "cuda" and not torch.cuda.is_available():
        raise ConfigError("device=cuda but no CUDA device is available; use device=cpu or device=auto")
    return torch.device(name)

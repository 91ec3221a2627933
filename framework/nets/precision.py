"""Speed options of the update: bf16 autocast (off by default) and torch.compile (`auto` by default).

- `precision=bf16`: the network passes run under `torch.autocast(bfloat16)`, so every matmul
  (`baddbmm`, `linear`) takes bf16 inputs, while weights, gradients, Adam moments and the losses
  stay fp32 (the critic and actor cast their outputs back to fp32). On CPUs with AMX or
  AVX512-BF16 and on GPUs with bf16 tensor cores the matmuls run several times faster; anywhere
  else they run tens of times slower than fp32 (framework.hardware), so there `precision=bf16`
  is refused before any work unless `precision_force=true`.
- `precision=auto`: bf16 where bf16 matmuls are native, fp32 elsewhere (and fp32 for TD3 and SAC,
  which run fp32 only). It is resolved on the machine that runs the update, once per process
  (the CPU flags are read once; a CUDA device's capability is fixed): the learner loop prints the
  choice when a run starts or resumes and records it in the run's machine.json with the step it
  started at. config.yaml keeps `auto`, and a checkpoint holds fp32 weights and Adam moments
  whatever the choice, so a run resumed on another kind of machine continues with that machine's
  choice and machine.json says which precision each stretch of the run used.
- `compile=true`: `torch.compile` on the networks, which fuses LayerNorm, its per-member
  affine, ReLU and the casts into a few kernels in the forward and backward passes; without it
  that elementwise work costs more than the matmuls on a CPU. The first calls compile.
- `compile=auto` (the default): compile where it is repaid, for a training run of at least
  AUTO_COMPILE_MIN_UPDATES planned updates where Inductor's compiler is found (a C++ compiler on
  a CPU, Triton on CUDA); eager for shorter runs (tests, smoke runs: seconds of updates against
  tens of seconds of compiling) and for TD3 and SAC. Compiled and eager losses agree to about 1e-6
  relative, not bitwise (Inductor fuses and reorders the elementwise arithmetic), so the choice is
  recorded in machine.json beside the precision.
`python -m framework.bench --dtype bf16 --compile --drift-updates 200` measures both and checks
that the losses stay within 1% of fp32 eager on the same data.
"""
from __future__ import annotations

import shutil
import warnings

import torch
from torch import nn

from framework.errors import ConfigError
from framework.hardware import bf16_support, machine_report

PRECISIONS = ("fp32", "bf16", "auto")


def resolve_precision(precision: str, device: torch.device) -> str:
    """fp32 or bf16: `auto` becomes bf16 where bf16 matmuls are native on `device`, else fp32."""
    if precision == "auto":
        return "bf16" if bf16_support(device)[0] else "fp32"
    return precision


def run_precision(cfg, device: torch.device) -> str:
    """The precision a run's update uses on `device` (continuous agents: fp32 always)."""
    return "fp32" if cfg.action_space == "continuous" else resolve_precision(cfg.precision, device)


def check_precision(cfg, device: torch.device) -> None:
    """`precision` is one of PRECISIONS and `precision_force` a boolean; `precision=bf16` on a device
    without native bf16 matmuls is refused (one ConfigError line) unless precision_force=true."""
    if cfg.precision not in PRECISIONS:
        raise ConfigError(f"precision must be one of {', '.join(PRECISIONS)}, got {cfg.precision!r}")
    if not isinstance(cfg.precision_force, bool):
        raise ConfigError(f"precision_force must be true or false, got {cfg.precision_force!r}")
    native, why = bf16_support(device)
    if cfg.precision == "bf16" and not native and not cfg.precision_force:
        raise ConfigError(f"precision=bf16 on {machine_report(device)['device_name']} ({device.type}): {why}; "
                          "use precision=fp32 (or precision=auto, which picks fp32 here), or precision=bf16 "
                          "precision_force=true to run bf16 anyway")


def autocast(device: torch.device, precision: str):
    """The context the update's forward passes run in: bf16 autocast, or a no-op for fp32
    (`auto` as resolve_precision decides on this device)."""
    return torch.autocast(device.type, dtype=torch.bfloat16, enabled=resolve_precision(precision, device) == "bf16")


# compile=auto's threshold: compiling took 24-55 s on a 2-core AVX2 EPYC and bought 1.04-1.18x per
# update (framework/bench/README.md#against-the-published-revalued-update-avx2-epyc-2026-12-23); a
# DecQN_N update of the default networks took about 65 ms there, so 20k updates save about a minute
# at the smallest gain measured (compiling repaid) and four at the largest.
AUTO_COMPILE_MIN_UPDATES = 20_000


def planned_updates(cfg) -> int:
    """The gradient updates a run makes: every step offline; online, `updates_per_step` per step
    after warm-up."""
    if cfg.get("dataset") is not None:
        return int(cfg.total_steps)
    return int(max(0, cfg.total_steps - cfg.warmup_steps) * cfg.updates_per_step)


def compiler_found(device: torch.device) -> bool:
    """Whether Inductor can build kernels for `device`: Triton for CUDA, a C++ compiler on a CPU."""
    if device.type == "cuda":
        from torch.utils._triton import has_triton
        return has_triton()
    from torch._inductor.cpp_builder import get_cpp_compiler
    try:
        return shutil.which(get_cpp_compiler()) is not None
    except Exception:  # noqa: BLE001  (Inductor raises its own error when it finds none)
        return False


def run_compile(cfg, device: torch.device) -> bool:
    """Whether a training run's networks are compiled: `compile` as given, `auto` as above; only
    template agents compile. The run decides `auto` (framework/train.py): an agent built outside a
    run (tests, the benchmark, framework.api) compiles for compile=true only."""
    if cfg.agent != "template":
        return False
    if cfg.compile == "auto":
        return planned_updates(cfg) >= AUTO_COMPILE_MIN_UPDATES and compiler_found(device)
    return bool(cfg.compile)


def compile_modules(*modules: nn.Module | None) -> None:
    """Compile each module's forward in place (its parameters and state_dict keys unchanged)."""
    # Inductor's own lowering of diag_embed (torso_heads' block-diagonal heads) calls a torch
    # helper that torch itself deprecates; the warning is about torch's code, not ours.
    warnings.filterwarnings("ignore", message=r"`torch\._prims_common\.check` is deprecated", category=FutureWarning)
    for module in modules:
        if module is not None:
            module.compile()

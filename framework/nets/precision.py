"""Speed options of the update, both off by default: bf16 autocast and torch.compile.

- `precision=bf16`: the network passes run under `torch.autocast(bfloat16)`, so every matmul
  (`baddbmm`, `linear`) takes bf16 inputs, while weights, gradients, Adam moments and the losses
  stay fp32 (the critic and actor cast their outputs back to fp32). On CPUs with AMX or
  AVX512-BF16 and on GPUs with bf16 tensor cores the matmuls run several times faster.
- `compile=true`: `torch.compile` on the networks, which fuses LayerNorm, its per-member
  affine, ReLU and the casts into a few kernels in the forward and backward passes; without it
  that elementwise work costs more than the matmuls on a CPU. The first calls compile.
`python -m framework.bench --dtype bf16 --compile --drift-updates 200` measures both and checks
that the losses stay within 1% of fp32 eager on the same data.
"""
from __future__ import annotations

import warnings

import torch
from torch import nn

PRECISIONS = ("fp32", "bf16")


def autocast(device: torch.device, precision: str):
    """The context the update's forward passes run in: bf16 autocast, or a no-op for fp32."""
    return torch.autocast(device.type, dtype=torch.bfloat16, enabled=precision == "bf16")


def compile_modules(*modules: nn.Module | None) -> None:
    """Compile each module's forward in place (its parameters and state_dict keys unchanged)."""
    # Inductor's own lowering of diag_embed (torso_heads' block-diagonal heads) calls a torch
    # helper that torch itself deprecates; the warning is about torch's code, not ours.
    warnings.filterwarnings("ignore", message=r"`torch\._prims_common\.check` is deprecated", category=FutureWarning)
    for module in modules:
        if module is not None:
            module.compile()

"""Update-throughput benchmark: every configuration, side by side with a straightforward
implementation and the machine's peak matmul rate.

    python -m framework.bench                       # the full table (4 shapes x 5 configs), writes bench.json
    python -m framework.bench --quick               # small shapes, few repeats (about a minute)
    python -m framework.bench --algos decqn "dac_ac[torso_heads]" --shapes humanoid_stand dog_trot
    python -m framework.bench --shapes tiny=5x2 --ensemble 2 --batch 16 --hidden 8 --no-overhead
    python -m framework.bench --dtype bf16 --compile --drift-updates 200

No environment is built for the update benchmark: a shape is (obs_dim, n_dims) and the batches
are fixed random tensors (seeded) on the chosen device. Configs are composed exactly as the
command line composes them (`framework/conf`), so `--set key=value` reaches any config key.

What a row measures
-------------------
- updates/s: the median over `--repeats` timed repeats (and their min and max). A repeat is a
  whole number of actor cycles (`actor_freq` updates: critic every update, actor on every
  `actor_freq`-th), at least `--min-time` seconds long, after a few untimed updates that bring
  the allocator to its steady state. Batched and baseline repeats alternate, so load changes on
  a shared machine hit both alike; the speed-up is the ratio of the medians. Minor page faults
  per timed update (getrusage) are recorded too: they show what the allocator costs.
- GFLOP/update: matmul work counted from the layer shapes (below), nothing else (LayerNorm,
  ReLU, copies, Adam are not counted). GFLOP/s = GFLOP/update x updates/s, and its fraction of
  the peak matmul rate measured in the same run: the best of several `--gemm-n` square GEMMs
  (fp32, and bf16 too when `--dtype bf16`; a bf16 row's fraction is of the bf16 peak).
- peak MiB: the bytes of every persistent tensor (critic, target critic and actor parameters and
  buffers, gradients, Adam moments), plus the memory growth during one actor cycle run after
  the timed repeats (activations, temporaries, what the allocator keeps). That growth comes from
  `torch.cuda.max_memory_allocated` on CUDA, and on the CPU from the process's resident-set
  high-water mark (`VmHWM` in /proc/self/status, reset by writing 5 to /proc/self/clear_refs,
  after `malloc_trim`) minus its resident set before the cycle; where /proc cannot be reset,
  from `resource.getrusage().ru_maxrss` growth, which only sees new process-wide peaks.
  (`tracemalloc` does not see torch's allocations.)
- the baseline (`framework.bench_baseline`): the same update written the obvious way (a list of
  nn.Sequential critics per member, and per member and dimension for the per-dimension and
  torso_heads critics; plain Adam; Python loops). Its weights are copied from the batched agent,
  and before anything is timed both run `actor_freq` updates on the same batches with the same
  random draws; every loss must agree to 1e-4 relative, else the row fails (BaselineMismatch)
  and no speed-up is reported. The check always runs in fp32 without compilation. The baseline
  is always fp32 and eager (the obvious implementation); it shares the process's allocator
  setting (tuned by default, which makes it faster than glibc's default: the ratio is conservative).

Counting rule (matmul FLOP per update)
--------------------------------------
Every `EnsembleLinear` with weight [M, in, out] applied to B rows costs 2*M*B*in*out, every
`nn.Linear(in, out)` 2*B*in*out; C is the sum over the critic's layers (its torso and heads
for torso_heads), A over the actor's, both at the batch size B. Per update:
- critic loss: 3C (forward, gradient w.r.t. inputs, gradient w.r.t. weights);
- target critic on the next observations: C, plus (1 + best_response_rounds) C more for the
  greedy rule when the critic conditions on actions (the best-response passes), plus A for an
  actor-based rule when it does (a' ~ pi(.|s'));
- REValueD's regulariser: C (target critic on the observations);
- every `actor_freq`-th update, imitation: A (sample a ~ pi) + C (label forward, no grad) + 3A;
  gumbel: 3A + 2C (the frozen critic: forward and gradient w.r.t. its input, no weight
  gradient); so the per-update figure adds 1/actor_freq of these.
Learned-context modules (the attention strategy) are counted as if applied once per batch row:
exact for every fixed-mask strategy, approximate for attention.

Options that change the arithmetic
----------------------------------
- `--dtype bf16` / `--compile`: the rows run the training options `precision=bf16` /
  `compile=true` (framework.nets.precision: bf16 autocast for the network passes, torch.compile
  of the critic, target critic and actor), exactly what a training run with them does. Such a
  variant row also times the fp32 eager agent on the same weights (`fp32`: its updates/s and
  speed-up), so fp32 numbers are always reported; the row's own speed-up is the variant over
  the fp32 eager baseline. `compile_s` is the first actor cycle (compilation included).
- `--drift-updates N` (with bf16 or compile): the variant and an fp32 eager agent start from the
  same weights and run N updates on the same batches with the same random draws; the row records
  the largest relative difference, over the updates, of the total critic loss and of the actor
  loss (`drift.max_rel`; `ok` when under 1%), and of their means over the N updates.
- `--allocator tuned|default`: `framework.allocator.tune_allocator()` (glibc keeps freed memory
  instead of returning it to the OS after every update) before anything runs, or glibc's default.
  `--thp` also sets THP_MEM_ALLOC_ENABLE=1 (torch's huge-page allocations; the bench re-executes
  itself so that torch starts with it).
- `--profile`: one actor cycle per row under torch.profiler; self time by op category (matmul,
  elementwise incl. LayerNorm and the single-tensor Adam arithmetic, copy/layout, foreach
  multi-tensor kernels, other) and the top ops.

Loop overhead (`--overhead`, on by default, off with --quick)
--------------------------------------------------------------
For each shape that names a dm_control task (e.g. cheetah_run), a real `framework.train.Trainer`
runs `--overhead-warmup` random steps, a few warm-up updates, then `--overhead-steps` steps at one
update per step with the bench's network settings; its env.step/reset, agent.act,
buffer.sample and agent.update calls are timed (wrapped on the instances: train.py is
unchanged), as is the loop's wall time up to the final evaluation (excluded). "other" is the
rest: the loop's own bookkeeping and logging. The target is update + env >= 85% of the wall.

bench.json
----------
{"schema": 1, "created", "command", "machine": {device, device_name, cpu_name, torch, threads, cpu_count, platform},
 "settings": {...the options...}, "allocator": {"mode", "tuned", "settings", "thp"},
 "peak": {"gemm_n", "fp32_gflops", "bf16_gflops"},
 "rows": [{"algo", "preset", "backbone", "overrides", "shape", "obs_dim", "n_dims", "bins", "ensemble",
           "batch", "hidden", "layers", "dtype", "compile", "compile_s", "status",
           "updates_per_s": {"median", "min", "max", "repeats", "updates_per_repeat", "page_faults_per_update"},
           "s_per_10k_updates", "gflop_per_update", "flop_breakdown": {part: GFLOP}, "flop_uncounted": [...],
           "gflops", "peak_fraction", "peak_fraction_fp32",
           "memory": {"peak_mib", "static_mib", "dynamic_mib", "method"},
           "baseline": null | {"updates_per_s": {...}, "memory": {...}, "agreement": {"losses", "max_rel_diff"}},
           "speedup", "fp32": null | {"updates_per_s": {...}, "speedup", "variant_over_fp32"}, "drift": null | {"updates", "max_rel", "median_rel", "mean_loss_rel", "ok"},
           "profile" (with --profile): {"clock", "ms_per_update", "share": {category: fraction},
                                        "top_ops": [{"op", "ms_per_update", "calls_per_update", "share"}]},
           "row_s"}],
 "overhead": [{"task", "algo", "steps", "updates", "total_updates", "wall_s", "update_s", "env_s", "act_s",
               "sample_s", "other_s", "update_frac", "env_frac", "act_frac", "sample_frac", "other_frac",
               "inside_frac", "run_s"} | {"task", "algo", "status", "run_s"}],
 "total_s"}
A row that failed has only {"algo", "preset", "shape", "obs_dim", "n_dims", "status": "error: ...", "row_s"};
"status" is "ok" or says what went wrong ("baseline mismatch: ..." keeps the batched numbers).
"""
from __future__ import annotations

import argparse
import contextlib
import datetime as _dt
import gc
import json
import math
import os
import platform
import resource
import shlex
import statistics
import sys
import tempfile
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import torch
from torch import nn

from framework import allocator
from framework.bench_baseline import BaselineAgent, BaselineMismatch, check_agreement
from framework.nets import EnsembleInputLinear, EnsembleLinear

# The paper's Table 6 (state dim, action dim); the default four span it.
PAPER_SHAPES = {"finger_spin": (9, 2), "fish_swim": (24, 5), "cheetah_run": (17, 6), "walker_walk": (24, 6),
                "quadruped_walk": (78, 12), "humanoid_stand": (67, 21), "dog_trot": (223, 38)}
DEFAULT_SHAPES = ("cheetah_run", "quadruped_walk", "humanoid_stand", "dog_trot")
QUICK_SHAPES = ("finger_spin", "cheetah_run")
DEFAULT_ALGOS = ("decqn", "revalued", "dac_ac[per_dimension]", "dac_ac[torso_heads]", "dac_ddpg")
SCHEMA = 1
MiB = 2**20
WARMUP_UPDATES = 4  # untimed updates per implementation and row, besides the agreement check


# -- settings --------------------------------------------------------------------------------------
@dataclass
class BenchSettings:
    algos: list = field(default_factory=lambda: list(DEFAULT_ALGOS))
    shapes: list = field(default_factory=lambda: list(DEFAULT_SHAPES))  # names or NAME=OBSxN
    dtype: str = "fp32"              # fp32 | bf16 (autocast)
    compile: bool = False
    threads: int | None = None       # torch intra-op threads; None keeps torch's default
    repeats: int = 5
    min_time: float = 0.5            # seconds per timed repeat, at least
    batch: int = 256
    ensemble: int = 10
    hidden: int | None = None        # critic and actor hidden width; None keeps the config's (256)
    layers: int | None = None        # critic and actor hidden layers; None keeps the config's (3)
    bins: int = 3
    overrides: list = field(default_factory=list)  # extra config overrides for every row
    device: str = "auto"
    baseline: bool = True
    allocator: str = "tuned"         # tuned | default
    thp: bool = False                # THP_MEM_ALLOC_ENABLE=1 (torch's huge-page allocations; set before torch starts)
    overhead: bool = True
    overhead_algos: list = field(default_factory=lambda: ["decqn"])
    overhead_steps: int = 300
    overhead_warmup: int = 300
    gemm_n: int = 2048
    gemm_repeats: int = 5
    drift_updates: int = 0
    profile: bool = False            # one profiled actor cycle per row: where the time goes
    n_batches: int = 4
    seed: int = 0
    quick: bool = False
    verbose: bool = True
    command: str | None = None       # the command line that ran, for the record


def quick_settings(**changes) -> BenchSettings:
    """--quick: small shapes, few short repeats, a smaller GEMM, no loop-overhead runs."""
    base = dict(shapes=list(QUICK_SHAPES), repeats=3, min_time=0.1, gemm_n=1024, gemm_repeats=3,
                overhead=False, quick=True)
    base.update(changes)
    return BenchSettings(**base)


@dataclass(frozen=True)
class AlgoSpec:
    name: str          # as given: "dac_ac[per_dimension]"
    preset: str        # "dac_ac"
    overrides: tuple   # ("algo=dac_ac", "critic.backbone=per_dimension")


def parse_algo(text: str) -> AlgoSpec:
    """`preset` or `preset[backbone]` or `preset[key=value,...]` (a bare word is a backbone)."""
    text = text.strip()
    preset, _, rest = text.partition("[")
    overrides = [f"algo={preset}"]
    if rest:
        if not rest.endswith("]"):
            raise ValueError(f"bad algo spec {text!r}: expected preset[backbone] or preset[key=value,...]")
        for item in filter(None, (p.strip() for p in rest[:-1].split(","))):
            overrides.append(item if "=" in item else f"critic.backbone={item}")
    return AlgoSpec(text, preset, tuple(overrides))


def parse_shape(text: str) -> tuple[str, int, int]:
    """`cheetah_run` (the paper's Table 6) or `NAME=OBSxN` (e.g. tiny=5x2)."""
    if "=" in text:
        name, dims = text.split("=", 1)
        obs, n = dims.lower().split("x")
        return name, int(obs), int(n)
    if text not in PAPER_SHAPES:
        raise ValueError(f"unknown shape {text!r}; known: {', '.join(PAPER_SHAPES)}; or give NAME=OBSxN")
    return (text, *PAPER_SHAPES[text])


def compose_cfg(overrides):
    """The config `python -m framework <overrides>` would run."""
    from hydra import compose, initialize_config_dir

    from framework.cli import CONF_DIR

    with initialize_config_dir(config_dir=str(CONF_DIR), version_base=None):
        return compose("config", overrides=list(overrides))


def is_variant(settings: BenchSettings) -> bool:
    """bf16 or compilation: rows then time the fp32 eager agent too."""
    return settings.dtype != "fp32" or settings.compile


def row_overrides(settings: BenchSettings, spec: AlgoSpec, device: torch.device, fp32_eager: bool = False) -> list[str]:
    """The row's config overrides; `fp32_eager` drops the bench's precision and compile choice."""
    o = [*spec.overrides, f"batch_size={settings.batch}", f"critic.ensemble={settings.ensemble}",
         f"device={device.type}", f"seed={settings.seed}"]
    if not fp32_eager:
        o += [f"precision={settings.dtype}", f"compile={str(settings.compile).lower()}"]
    if settings.hidden is not None:
        o += [f"critic.hidden={settings.hidden}", f"actor.hidden={settings.hidden}"]
    if settings.layers is not None:
        o += [f"critic.layers={settings.layers}", f"actor.layers={settings.layers}"]
    return o + list(settings.overrides)


def resolve_bench_device(name: str) -> torch.device:
    from framework.config import resolve_device

    return resolve_device(name)


# -- building an agent without an environment ------------------------------------------------------
def build_agent(cfg, obs_dim: int, n_dims: int, bins: int, device: torch.device, seed: int):
    from framework.envs.structure import EnvStructure
    from framework.template import Agent
    from framework.train import build_conditioning

    torch.manual_seed(seed)
    shape_env = SimpleNamespace(obs_dim=obs_dim, n_dims=n_dims,
                                structure=EnvStructure(actuator_names=tuple(f"a{i}" for i in range(n_dims))))
    conditioning = build_conditioning(cfg, shape_env)
    bin_values = np.tile(np.linspace(-1.0, 1.0, bins, dtype=np.float32), (n_dims, 1))
    return Agent(cfg, obs_dim, bin_values, conditioning, device)


def make_batches(n: int, batch: int, obs_dim: int, n_dims: int, bins: int, discount: float,
                 device: torch.device, seed: int) -> list[dict]:
    """`n` fixed random batches (seeded, the same for every row of a shape), on `device`."""
    g = torch.Generator().manual_seed(seed)
    out = []
    for _ in range(n):
        b = {"obs": torch.randn(batch, obs_dim, generator=g),
             "action": torch.randint(0, bins, (batch, n_dims), generator=g),
             "reward": torch.randn(batch, generator=g),
             "discount": torch.full((batch,), discount),
             "next_obs": torch.randn(batch, obs_dim, generator=g)}
        out.append({k: v.to(device) for k, v in b.items()})
    return out


# -- FLOP counting -----------------------------------------------------------------------------------
def linear_shapes(module: nn.Module) -> list[tuple[int, int, int]]:
    """(members, in, out) of every EnsembleLinear, EnsembleInputLinear and nn.Linear inside
    `module` (an EnsembleInputLinear counts its whole input, masked action features included:
    its GEMM multiplies them too)."""
    shapes = []
    for m in module.modules():
        if isinstance(m, EnsembleInputLinear):
            shapes.append((m.members, m.in_features, m.out_features))
        elif isinstance(m, EnsembleLinear):
            shapes.append(tuple(m.weight.shape))
        elif isinstance(m, nn.Linear):
            shapes.append((1, m.in_features, m.out_features))
    return shapes


def forward_flop(module: nn.Module | None, rows: int) -> int:
    """Matmul FLOP of one forward pass of `module` on `rows` rows: sum of 2*M*rows*in*out."""
    if module is None:
        return 0
    return sum(2 * m * rows * i * o for m, i, o in linear_shapes(module))


def update_flop(agent, batch: int) -> dict:
    """Matmul FLOP of one update, averaged over an actor cycle (the module docstring's rule)."""
    cfg = agent.cfg
    C = forward_flop(agent.critic, batch)
    A = forward_flop(agent.actor, batch)
    needs_actions = agent.critic.needs_actions
    rule = cfg.actor.rule
    parts = {"critic_train": 3 * C, "target_next": C}
    if rule == "none" and needs_actions:
        parts["best_response"] = (1 + int(getattr(agent.rule, "rounds", 0))) * C
    if agent.actor is not None and needs_actions:
        parts["next_actions"] = A
    uncounted = []
    for name in cfg.extra_losses:
        if name == "revalued":
            parts["revalued_target"] = C
        else:
            uncounted.append(name)
    if agent.actor is not None:
        f = 1.0 / cfg.actor_freq
        if rule == "imitation":
            parts["actor_update"] = f * (A + C + 3 * A)
        elif rule == "gumbel":
            parts["actor_update"] = f * (3 * A + 2 * C)
        else:
            uncounted.append(f"actor rule {rule}")
    total = sum(parts.values())
    return {"critic_forward": C, "actor_forward": A, "parts": parts, "total": total, "uncounted": uncounted}


# -- peak matmul rate --------------------------------------------------------------------------------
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


# -- memory --------------------------------------------------------------------------------------------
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
    """Memory growth over a stretch of work (see the module docstring for the method)."""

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


# -- timing ----------------------------------------------------------------------------------------------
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


MATMUL_OPS = ("aten::mm", "aten::bmm", "aten::baddbmm", "aten::addmm", "aten::addbmm", "aten::matmul",
              "aten::linear", "aten::_addmm_activation")


def _op_category(name: str) -> str:
    if name in MATMUL_OPS or name.startswith("mkldnn") or "gemm" in name.lower():
        return "matmul"
    if "foreach" in name or "adam" in name.lower():
        return "foreach"  # multi-tensor kernels: the Polyak update (and Adam where it uses them)
    if any(k in name for k in ("layer_norm", "relu", "threshold", "mul", "add", "sub", "div", "exp", "sqrt",
                               "huber", "softmax", "where", "abs", "sum", "mean", "max", "gather",
                               "scatter", "lerp", "norm", "clamp", "fill", "zero", "neg", "pow")):
        return "elementwise"
    if any(k in name for k in ("copy", "cat", "stack", "expand", "view", "reshape", "transpose", "clone",
                               "empty", "contiguous", "index", "select", "slice", "to", "as_strided")):
        return "copy/layout"
    return "other"


def profile_cycle(timed: "Timed", top: int = 12) -> dict:
    """One actor cycle under torch.profiler: self time per op category and the top ops, per update."""
    from torch.profiler import ProfilerActivity, profile

    activities = [ProfilerActivity.CPU] + ([ProfilerActivity.CUDA] if timed.device.type == "cuda" else [])
    with profile(activities=activities) as prof:
        timed.run(timed.cycle)
    events = [e for e in prof.key_averages() if e.key.startswith(("aten::", "mkldnn", "Optimizer"))
              and not e.key.startswith("Optimizer")]
    use_cuda = timed.device.type == "cuda"

    def self_us(e):
        return getattr(e, "self_device_time_total", 0.0) if use_cuda else e.self_cpu_time_total

    total = sum(self_us(e) for e in events) or 1.0
    cats: dict[str, float] = {}
    for e in events:
        c = _op_category(e.key)
        cats[c] = cats.get(c, 0.0) + self_us(e)
    n = timed.cycle
    ranked = sorted(events, key=self_us, reverse=True)[:top]
    return {"clock": "device" if use_cuda else "cpu", "ms_per_update": total / 1e3 / n,
            "share": {c: v / total for c, v in sorted(cats.items(), key=lambda kv: -kv[1])},
            "top_ops": [{"op": e.key, "ms_per_update": self_us(e) / 1e3 / n, "calls_per_update": e.count / n,
                         "share": self_us(e) / total} for e in ranked]}


DRIFT_KEYS = ("critic_loss", "actor_loss")


def _losses_drift(ref: list[dict], var: list[dict]) -> dict:
    """Relative differences of the total critic and actor losses, update by update, and of their
    means over all updates."""
    rels, means = [], {}
    for key in DRIFT_KEYS:
        pairs = [(a[key], b[key]) for a, b in zip(ref, var) if key in a and key in b]
        if not pairs:
            continue
        rels += [abs(v - r) / max(abs(r), 1e-6) for r, v in pairs]
        mr, mv = np.mean([p[0] for p in pairs]), np.mean([p[1] for p in pairs])
        means[key] = float(abs(mv - mr) / max(abs(mr), 1e-6))
    worst = max(rels) if rels else 0.0
    return {"updates": len(ref), "max_rel": worst, "median_rel": float(np.median(rels)) if rels else 0.0,
            "mean_loss_rel": means, "ok": worst <= 0.01}


def loss_drift(settings: BenchSettings, spec: AlgoSpec, shape, device: torch.device, n_updates: int) -> dict:
    """fp32 eager vs this run's precision/compile variant: same weights, batches and random draws."""
    name, obs_dim, n_dims = shape
    logs = []
    for fp32_eager in (True, False):
        cfg = compose_cfg(row_overrides(settings, spec, device, fp32_eager=fp32_eager))
        batches = make_batches(settings.n_batches, settings.batch, obs_dim, n_dims, settings.bins,
                               cfg.gamma ** cfg.n_step, device, settings.seed + 1)
        agent = build_agent(cfg, obs_dim, n_dims, settings.bins, device, settings.seed)
        log = []
        for u in range(n_updates):
            torch.manual_seed(settings.seed + 1000 + u)
            log.append(agent.update(batches[u % len(batches)]))
        logs.append(log)
        del agent
    return _losses_drift(*logs)


def _log(settings: BenchSettings, msg: str) -> None:
    if settings.verbose:
        print(msg, file=sys.stderr, flush=True)


def bench_row(settings: BenchSettings, spec: AlgoSpec, shape, device: torch.device, peak: dict) -> dict:
    name, obs_dim, n_dims = shape
    from framework.config import validate

    cfg = compose_cfg(row_overrides(settings, spec, device))
    validate(cfg)
    variant = is_variant(settings)
    agent = build_agent(cfg, obs_dim, n_dims, settings.bins, device, settings.seed)
    # The fp32 eager agent (the agent itself unless the row is a bf16/compile variant): same
    # seed, so the same weights. The baseline is checked against it and copies its weights.
    fp32_agent = (build_agent(compose_cfg(row_overrides(settings, spec, device, fp32_eager=True)), obs_dim, n_dims,
                              settings.bins, device, settings.seed) if variant else agent)
    batches = make_batches(settings.n_batches, settings.batch, obs_dim, n_dims, settings.bins,
                           cfg.gamma ** cfg.n_step, device, settings.seed + 1)
    cycle = int(cfg.actor_freq) if agent.actor is not None else 1
    flop = update_flop(fp32_agent, settings.batch)
    row = {"algo": spec.name, "preset": spec.preset, "backbone": agent.critic.backbone,
           "overrides": row_overrides(settings, spec, device), "shape": name, "obs_dim": obs_dim, "n_dims": n_dims,
           "bins": settings.bins, "ensemble": int(cfg.critic.ensemble), "batch": settings.batch,
           "hidden": int(cfg.critic.hidden), "layers": int(cfg.critic.layers), "dtype": settings.dtype,
           "compile": settings.compile, "compile_s": None, "status": "ok",
           "gflop_per_update": flop["total"] / 1e9,
           "flop_breakdown": {k: v / 1e9 for k, v in flop["parts"].items()}, "flop_uncounted": flop["uncounted"],
           "baseline": None, "speedup": None, "fp32": None, "drift": None}

    # The baseline, checked against the fp32 eager agent on the same weights and batches.
    baseline = None
    if settings.baseline:
        try:
            baseline = BaselineAgent.from_agent(fp32_agent)
        except NotImplementedError as e:
            row["baseline"] = {"status": f"n/a: {e}"}
        if baseline is not None:
            try:
                agreement = check_agreement(fp32_agent, baseline, batches[:cycle] if cycle <= len(batches)
                                            else [batches[i % len(batches)] for i in range(cycle)],
                                            seed=settings.seed)
                row["baseline"] = {"status": "ok", "agreement": agreement}
            except BaselineMismatch as e:
                row["status"] = f"baseline mismatch: {e}"
                row["baseline"] = {"status": f"mismatch: {e}"}
                baseline = None

    batched = Timed(agent.update, batches, device, cycle)
    if settings.compile:  # the first cycle compiles (forward and backward graphs, every module)
        row["compile_s"] = batched.run(cycle)
    # Untimed warm-up to the allocator's steady state (it takes a few updates for the heap to
    # stop growing), then one timed cycle sets each repeat's length; repeats alternate.
    fp32 = Timed(fp32_agent.update, batches, device, cycle) if variant else None
    base = Timed(baseline.update, batches, device, cycle) if baseline is not None else None
    timings = [t for t in (batched, fp32, base) if t is not None]
    for timed in timings:
        timed.run(cycle * max(1, math.ceil(WARMUP_UPDATES / cycle)))
        timed.warm(settings.min_time)
    for _ in range(settings.repeats):
        for timed in timings:
            timed.repeat()
    # Memory last (the probe hands free heap back to the OS first, which would disturb timing).
    with MemoryProbe(device) as probe:
        batched.run(cycle)
    row["memory"] = memory_record(persistent_bytes([agent.critic, agent.critic_target, agent.actor],
                                                   [agent.critic_opt, agent.actor_opt]), probe.growth, probe.method)
    if base is not None:
        with MemoryProbe(device) as probe:
            base.run(cycle)
        row["baseline"]["memory"] = memory_record(
            persistent_bytes([baseline.critic, baseline.critic_target, baseline.actor],
                             [baseline.critic_opt, baseline.actor_opt]), probe.growth, probe.method)

    ups = batched.summary()
    row["updates_per_s"] = ups
    row["s_per_10k_updates"] = 1e4 / ups["median"]
    row["gflops"] = row["gflop_per_update"] * ups["median"]
    peak_rate = peak["bf16_gflops"] if settings.dtype == "bf16" and peak.get("bf16_gflops") else peak["fp32_gflops"]
    row["peak_fraction"] = row["gflops"] / peak_rate
    row["peak_fraction_fp32"] = row["gflops"] / peak["fp32_gflops"]
    if base is not None:
        row["baseline"]["updates_per_s"] = base.summary()
        row["speedup"] = ups["median"] / base.summary()["median"]
    if fp32 is not None:
        f = fp32.summary()
        row["fp32"] = {"updates_per_s": f, "speedup": f["median"] / base.summary()["median"] if base else None,
                       "variant_over_fp32": ups["median"] / f["median"]}
    if settings.profile:
        row["profile"] = profile_cycle(batched)
        if base is not None:
            row["baseline"]["profile"] = profile_cycle(base)
    del agent, fp32_agent, baseline, batched, fp32, base, timings
    gc.collect()
    if settings.drift_updates and variant:
        row["drift"] = loss_drift(settings, spec, shape, device, settings.drift_updates)
    return row


# -- loop overhead ------------------------------------------------------------------------------------
class _CallTimer:
    """Wraps bound methods on instances to accumulate their wall time."""

    def __init__(self):
        self.seconds: dict[str, float] = {}
        self.first: float | None = None
        self.last_eval_start: float | None = None
        self.in_eval = False
        self.between_s = 0.0  # checkpoints and evaluations before the final one

    def wrap(self, obj, attr: str, key: str) -> None:
        fn = getattr(obj, attr)
        self.seconds.setdefault(key, 0.0)

        def timed(*args, **kwargs):
            t = time.perf_counter()
            if self.first is None:
                self.first = t
            try:
                return fn(*args, **kwargs)
            finally:
                if not self.in_eval:
                    self.seconds[key] += time.perf_counter() - t

        setattr(obj, attr, timed)

    def wrap_excluded(self, obj, attr: str, final_check) -> None:
        """Evaluations and checkpoints: outside the measured loop time."""
        fn = getattr(obj, attr)

        def timed(*args, **kwargs):
            t = time.perf_counter()
            final = final_check()
            if final and self.last_eval_start is None:
                self.last_eval_start = t
            self.in_eval = True
            try:
                return fn(*args, **kwargs)
            finally:
                self.in_eval = False
                if self.last_eval_start is None:
                    self.between_s += time.perf_counter() - t

        setattr(obj, attr, timed)


def loop_overhead(settings: BenchSettings, task: str, algo: str, device: torch.device) -> dict:
    """Where a real training run's wall time goes at one update per env step (see the docstring)."""
    from framework.train import Trainer

    spec = parse_algo(algo)
    warmup_updates = 10
    warmup = max(settings.overhead_warmup, settings.batch + 8)  # the buffer must fill a batch (n-step lag)
    first_phase = warmup + warmup_updates
    overrides = row_overrides(settings, spec, device) + [
        f"env={task}", f"warmup_steps={warmup}", f"total_steps={first_phase}",
        "updates_per_step=1", f"eval_every={10**9}", "eval_episodes=1", f"checkpoint_every={10**9}",
        "progress=false"]
    cfg = compose_cfg(overrides)
    with torch_threads(settings.threads), tempfile.TemporaryDirectory(prefix="bench_overhead_") as run_dir, \
            open(os.devnull, "w") as devnull, contextlib.redirect_stdout(devnull), \
            contextlib.redirect_stderr(devnull):  # the trainer's own "run directory" lines
        trainer = Trainer(cfg, run_dir)
        trainer.train()  # random warm-up steps and a few warm-up updates, not measured
        timer = _CallTimer()
        timer.wrap(trainer.env, "reset", "env_s")
        timer.wrap(trainer.env, "step", "env_s")
        timer.wrap(trainer.agent, "act", "act_s")
        timer.wrap(trainer.buffer, "sample", "sample_s")
        timer.wrap(trainer.agent, "update", "update_s")
        total = first_phase + settings.overhead_steps
        timer.wrap_excluded(trainer, "_evaluate", lambda: trainer.state.step >= total)
        timer.wrap_excluded(trainer, "save_checkpoint", lambda: trainer.state.step >= total)
        cfg.total_steps = total
        trainer.train()
        updates = trainer.agent.updates
    wall = timer.last_eval_start - timer.first - timer.between_s
    s = timer.seconds
    out = {"task": task, "algo": spec.name, "steps": settings.overhead_steps,
           "updates": settings.overhead_steps, "total_updates": updates, "wall_s": wall, **s}
    out["other_s"] = wall - sum(s.values())
    for key in ("update", "env", "act", "sample", "other"):
        out[f"{key}_frac"] = out[f"{key}_s"] / wall
    out["inside_frac"] = out["update_frac"] + out["env_frac"]
    return out


def overhead_tasks(shapes) -> list[str]:
    from framework.cli import CONF_DIR

    return [name for name, _, _ in shapes if (CONF_DIR / "env" / f"{name}.yaml").exists()]


# -- the whole benchmark ---------------------------------------------------------------------------------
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


def run_benchmark(settings: BenchSettings) -> dict:
    """Run every row (and the loop-overhead runs); return the bench.json document."""
    if settings.dtype not in ("fp32", "bf16"):
        raise ValueError(f"--dtype must be fp32 or bf16, got {settings.dtype!r}")
    if settings.allocator not in ("tuned", "default"):
        raise ValueError(f"--allocator must be tuned or default, got {settings.allocator!r}")
    tuned = allocator.tune_allocator() if settings.allocator == "tuned" else False
    with torch_threads(settings.threads):
        return _run(settings, tuned)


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


def _run(settings: BenchSettings, tuned: bool) -> dict:
    device = resolve_bench_device(settings.device)
    specs = [parse_algo(a) for a in settings.algos]
    shapes = [parse_shape(s) for s in settings.shapes]
    doc = {"schema": SCHEMA, "created": _dt.datetime.now().isoformat(timespec="seconds"),
           "command": settings.command, "machine": machine_info(device), "settings": asdict(settings),
           "allocator": {"mode": settings.allocator, "tuned": tuned, "settings": allocator.allocator_state(),
                         "thp": os.environ.get(allocator.THP_ENV) == "1"}}
    t0 = time.perf_counter()
    peak = {"gemm_n": settings.gemm_n,
            "fp32_gflops": peak_matmul_gflops(settings.gemm_n, torch.float32, device, settings.gemm_repeats),
            "bf16_gflops": None}
    if settings.dtype == "bf16":
        peak["bf16_gflops"] = peak_matmul_gflops(settings.gemm_n, torch.bfloat16, device, settings.gemm_repeats)
    doc["peak"] = peak
    _log(settings, f"peak matmul ({settings.gemm_n}^3): fp32 {peak['fp32_gflops']:.1f} GFLOP/s"
         + (f", bf16 {peak['bf16_gflops']:.1f} GFLOP/s" if peak["bf16_gflops"] else ""))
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


# -- output ------------------------------------------------------------------------------------------------
def format_row_line(row: dict) -> str:
    if "updates_per_s" not in row:
        return f"{row['shape']:>15} {row['algo']:<24} {row['status']}"
    u = row["updates_per_s"]
    s = f"{row['shape']:>15} {row['algo']:<24} {u['median']:8.2f} upd/s"
    if row.get("speedup"):
        s += f"  x{row['speedup']:.2f} vs baseline"
    return s + f"  ({row['row_s']:.0f} s)"


def _mib(x: float) -> str:
    return f"{x:.0f}" if x >= 10 else f"{x:.1f}"


def _fp32_cells(row: dict) -> str:
    f = row.get("fp32") or {}
    if "updates_per_s" not in f:
        return f" {'-':>10} {'-':>7}"
    speedup = f"{f['speedup']:.2f}x" if f.get("speedup") else "-"
    return f" {f['updates_per_s']['median']:>10.2f} {speedup:>7}"


def format_table(doc: dict) -> str:
    m, p = doc["machine"], doc["peak"]
    w = max([22] + [len(str(r.get("algo", ""))) for r in doc["rows"] + doc.get("overhead", [])])
    lines = [f"device: {m['device_name']}; torch {m['torch']}; allocator {doc['allocator']['mode']}"
             f"{' + THP' if doc['allocator'].get('thp') else ''}; "
             f"dtype {doc['settings']['dtype']}; compile {doc['settings']['compile']}",
             f"peak matmul ({p['gemm_n']}^3 GEMM, best of {doc['settings']['gemm_repeats']}): fp32 "
             f"{p['fp32_gflops']:.1f} GFLOP/s" + (f", bf16 {p['bf16_gflops']:.1f} GFLOP/s" if p["bf16_gflops"] else "")]
    variant = any(r.get("fp32") for r in doc["rows"])
    head = (f"{'shape':<15} {'algo':<{w}} {'upd/s (min-max)':>22} {'s/10k':>8} {'GFLOP/upd':>9} {'GFLOP/s':>8} "
            f"{'%peak':>6} {'MiB':>7} {'base upd/s':>10} {'base MiB':>8} {'speed-up':>8}"
            + (f" {'fp32 upd/s':>10} {'fp32 x':>7}" if variant else ""))
    lines += [head, "-" * len(head)]
    for r in doc["rows"]:
        if "updates_per_s" not in r:
            lines.append(f"{r['shape']:<15} {r['algo']:<{w}} {r['status']}")
            continue
        u = r["updates_per_s"]
        rate = f"{u['median']:.2f} ({u['min']:.2f}-{u['max']:.2f})"
        b = r.get("baseline") or {}
        bu = f"{b['updates_per_s']['median']:.2f}" if "updates_per_s" in b else "-"
        bm = _mib(b["memory"]["peak_mib"]) if "memory" in b else "-"
        sp = f"{r['speedup']:.2f}x" if r.get("speedup") else ("mismatch" if "mismatch" in r["status"] else "-")
        lines.append(f"{r['shape']:<15} {r['algo']:<{w}} {rate:>22} {r['s_per_10k_updates']:>8.0f} "
                     f"{r['gflop_per_update']:>9.3g} {r['gflops']:>8.3g} {100 * r['peak_fraction']:>5.1f}% "
                     f"{_mib(r['memory']['peak_mib']):>7} {bu:>10} {bm:>8} {sp:>8}" + (_fp32_cells(r) if variant else ""))
        notes = []
        if r.get("compile_s"):
            notes.append(f"compile {r['compile_s']:.0f} s")
        if r.get("drift"):
            d = r["drift"]
            notes.append(f"drift over {d['updates']} updates: max {100 * d['max_rel']:.2f}% "
                         f"({'ok' if d['ok'] else 'over 1%'})")
        if r.get("profile"):
            pr = r["profile"]
            notes.append("profile: " + ", ".join(f"{k} {100 * v:.0f}%" for k, v in pr["share"].items())
                         + f"; top {pr['top_ops'][0]['op']} {100 * pr['top_ops'][0]['share']:.0f}%")
        if b.get("profile"):
            pr = b["profile"]
            notes.append("baseline profile: " + ", ".join(f"{k} {100 * v:.0f}%" for k, v in pr["share"].items()))
        if b.get("status", "ok") != "ok":
            notes.append(f"baseline {b['status']}")
        if notes:
            lines.append(f"{'':<15}   " + "; ".join(notes))
    if doc.get("overhead"):
        lines += ["", "loop overhead (real training, 1 update per env step; % of loop wall time)"]
        head = (f"{'task':<15} {'algo':<{w}} {'steps':>6} {'wall s':>7} {'update':>7} {'env':>7} {'act':>7} "
                f"{'sample':>7} {'other':>7} {'update+env':>10}")
        lines += [head, "-" * len(head)]
        for o in doc["overhead"]:
            if "inside_frac" not in o:
                lines.append(f"{o['task']:<15} {o['algo']:<{w}} {o['status']}")
                continue
            pct = " ".join(f"{100 * o[k + '_frac']:>6.1f}%" for k in ("update", "env", "act", "sample", "other"))
            lines.append(f"{o['task']:<15} {o['algo']:<{w}} {o['steps']:>6} {o['wall_s']:>7.1f} {pct} "
                         f"{100 * o['inside_frac']:>9.1f}%")
    lines.append(f"\ntotal {doc['total_s']:.0f} s")
    return "\n".join(lines)


def write_json(doc: dict, path: str | os.PathLike) -> None:
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(doc, indent=1))
    os.replace(tmp, path)


def parse_args(argv=None) -> tuple[BenchSettings, str]:
    p = argparse.ArgumentParser(prog="python -m framework.bench", description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--algos", nargs="+", help=f"presets, optionally with a backbone or overrides in brackets "
                   f"(default: {' '.join(DEFAULT_ALGOS)})")
    p.add_argument("--shapes", nargs="+", help=f"paper task names or NAME=OBSxN (default: {' '.join(DEFAULT_SHAPES)}; "
                   f"--quick: {' '.join(QUICK_SHAPES)})")
    p.add_argument("--dtype", choices=("fp32", "bf16"), help="bf16: rows run precision=bf16 (default fp32)")
    p.add_argument("--compile", action=argparse.BooleanOptionalAction,
                   help="rows run compile=true (torch.compile of the critics and actor)")
    p.add_argument("--threads", type=int, help="torch intra-op threads (default: torch's, one per core)")
    p.add_argument("--repeats", type=int, help="timed repeats per row (default 5; --quick 3)")
    p.add_argument("--min-time", type=float, help="seconds per timed repeat at least (default 0.5; --quick 0.1)")
    p.add_argument("--batch", type=int, help="batch size (default 256)")
    p.add_argument("--ensemble", type=int, help="critic ensemble size K (default 10)")
    p.add_argument("--hidden", type=int, help="critic and actor hidden width (default: the config's, 256)")
    p.add_argument("--layers", type=int, help="critic and actor hidden layers (default: the config's, 3)")
    p.add_argument("--bins", type=int, help="bins per action dimension (default 3)")
    p.add_argument("--set", dest="overrides", nargs="+", metavar="KEY=VALUE", help="config overrides for every row")
    p.add_argument("--device", choices=("auto", "cpu", "cuda"), help="default auto: cuda if available")
    p.add_argument("--baseline", action=argparse.BooleanOptionalAction, help="time the straightforward baseline")
    p.add_argument("--allocator", choices=("tuned", "default"), help="glibc malloc tuning (default: tuned)")
    p.add_argument("--thp", action=argparse.BooleanOptionalAction,
                   help="THP_MEM_ALLOC_ENABLE=1: torch allocates large tensors 2 MiB-aligned on transparent huge "
                        "pages (read once when torch starts, so the bench re-executes itself with it set)")
    p.add_argument("--overhead", action=argparse.BooleanOptionalAction,
                   help="loop-overhead training runs (default: on; off with --quick)")
    p.add_argument("--overhead-algos", nargs="+", help="configs for the overhead runs (default decqn)")
    p.add_argument("--overhead-steps", type=int, help="measured env steps per overhead run (default 300)")
    p.add_argument("--overhead-warmup", type=int, help="random steps before them (default 300, at least the batch)")
    p.add_argument("--gemm-n", type=int, help="size of the peak-rate GEMM (default 2048; --quick 1024)")
    p.add_argument("--drift-updates", type=int, help="with bf16/compile: compare losses to fp32 over N updates")
    p.add_argument("--profile", action=argparse.BooleanOptionalAction,
                   help="profile one actor cycle per row (time per op category, top ops)")
    p.add_argument("--seed", type=int, help="weights and batches (default 0)")
    p.add_argument("--quick", action="store_true", help="small shapes, few repeats, no overhead runs")
    p.add_argument("--quiet", action="store_true", help="no progress lines on stderr")
    p.add_argument("--out", default="bench.json", help="where to write the json (default bench.json)")
    a = p.parse_args(argv)
    given = {k: v for k, v in vars(a).items() if v is not None and k not in ("quick", "quiet", "out")}
    settings = quick_settings(**given) if a.quick else BenchSettings(**given)
    settings.verbose = not a.quiet
    args = sys.argv[1:] if argv is None else list(argv)
    settings.command = " ".join(["python -m framework.bench", *(shlex.quote(x) for x in args)])
    return settings, a.out


def main(argv=None) -> int:
    settings, out = parse_args(argv)
    try:
        for text in settings.algos:
            parse_algo(text)
        for text in settings.shapes:
            parse_shape(text)
    except ValueError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    if settings.thp and os.environ.get(allocator.THP_ENV) != "1":
        if argv is not None:
            raise SystemExit("--thp needs a fresh process: run python -m framework.bench --thp ...")
        os.environ[allocator.THP_ENV] = "1"
        os.execv(sys.executable, [sys.executable, "-m", "framework.bench", *sys.argv[1:]])
    doc = run_benchmark(settings)
    print(format_table(doc))
    write_json(doc, out)
    print(f"wrote {out}")
    failed = [r for r in doc["rows"] if r["status"] != "ok"] + [o for o in doc["overhead"] if "status" in o]
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())

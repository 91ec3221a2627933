"""`--profile`: a row's actor cycles under torch.profiler: the wall time of each phase of the
update, self time by op category and the top ops."""
from __future__ import annotations

from framework.bench.timing import Timed

# The template's `record_function` names, in update order (the baseline has none).
PHASES = ("targets", "critic_loss", "critic_step", "actor", "polyak")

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


def profile_cycle(timed: Timed, cycles: int = 1, top: int = 12) -> dict:
    """`cycles` actor cycles under torch.profiler, per update: each phase's wall time on the host
    clock (on CUDA that is launch time, not device time), "other" the rest of the update (batch
    transfer, action lookup, diagnostics); self time per op category and the top ops."""
    from torch.profiler import ProfilerActivity, profile

    n = timed.cycle * cycles
    activities = [ProfilerActivity.CPU] + ([ProfilerActivity.CUDA] if timed.device.type == "cuda" else [])
    with profile(activities=activities) as prof:
        wall_ms = timed.run(n) * 1e3 / n
    averages = prof.key_averages()
    phase_ms = {e.key: e.cpu_time_total / 1e3 / n for e in averages if e.key in PHASES}
    phases = {name: phase_ms[name] for name in PHASES if name in phase_ms}
    if phases:
        phases["other"] = max(wall_ms - sum(phases.values()), 0.0)
    events = [e for e in averages if e.key.startswith(("aten::", "mkldnn", "Optimizer"))
              and not e.key.startswith("Optimizer")]
    use_cuda = timed.device.type == "cuda"

    def self_us(e):
        return getattr(e, "self_device_time_total", 0.0) if use_cuda else e.self_cpu_time_total

    total = sum(self_us(e) for e in events) or 1.0
    cats: dict[str, float] = {}
    for e in events:
        c = _op_category(e.key)
        cats[c] = cats.get(c, 0.0) + self_us(e)
    ranked = sorted(events, key=self_us, reverse=True)[:top]
    return {"clock": "device" if use_cuda else "cpu", "ms_per_update": total / 1e3 / n,
            "wall_ms_per_update": wall_ms, "phases_ms": phases,
            "share": {c: v / total for c, v in sorted(cats.items(), key=lambda kv: -kv[1])},
            "top_ops": [{"op": e.key, "ms_per_update": self_us(e) / 1e3 / n, "calls_per_update": e.count / n,
                         "share": self_us(e) / total} for e in ranked]}

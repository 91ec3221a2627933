"""One row of the table: an algorithm on a shape, timed beside the baseline (and the fp32 eager
agent for a bf16/compile variant, and the `--pair` algorithm), with its FLOP, memory, and
optionally profile and drift."""
from __future__ import annotations

import gc
import math
import time

import torch

from framework.bench.baseline import BaselineAgent, BaselineMismatch, check_agreement
from framework.bench.build import build_agent, compose_cfg, make_batches, row_overrides
from framework.bench.drift import loss_drift
from framework.bench.flops import update_flop
from framework.bench.memory import MemoryProbe, memory_record, persistent_bytes
from framework.bench.offline import pair_spec as offline_pair
from framework.bench.profiling import profile_cycle
from framework.bench.reference import ReferenceAgent
from framework.bench.settings import AlgoSpec, BenchSettings, is_variant, parse_algo
from framework.bench.timing import RowTooSlow, Timed, paired_ratio, time_limit
from framework.config import validate

WARMUP_UPDATES = 4  # untimed updates per implementation and row, besides the agreement check
TOO_SLOW = "too slow"  # the status of a row skipped by --max-update-s starts so


def actor_cycle(agent) -> int:
    """Updates per actor cycle: `actor_freq` with an actor (critic every update, actor on the
    last), else 1. A timed repeat is a whole number of them."""
    return int(agent.cfg.actor_freq) if agent.actor is not None else 1


def reference_updates(settings: BenchSettings, cfg, shape, device: torch.device) -> dict:
    """--reference: the reference updates a row is timed beside, by name: "published" (the authors'
    update: no regulariser) and, for a row with REValueD's regulariser, "regularised" (the same work
    as the row). None of them for a row that is not a DecQN_N / REValueD update (a coordinated
    critic, an actor, an offline loss): the reference has no counterpart of those."""
    if not settings.reference or cfg.actor.rule != "none" or cfg.strategy.name != "empty" \
            or set(cfg.extra_losses) - {"revalued"}:
        return {}
    _, obs_dim, n_dims = shape
    c = cfg.critic
    sizes = dict(ensemble=int(c.ensemble), hidden=int(c.hidden), lr=float(c.lr), tau=float(c.tau),
                 grad_clip=float(c.grad_clip or "inf"), seed=settings.seed)
    out = {"published": ReferenceAgent(obs_dim, n_dims, settings.bins, **sizes).to(device)}
    if "revalued" in cfg.extra_losses:
        out["regularised"] = ReferenceAgent(obs_dim, n_dims, settings.bins, regulariser_beta=float(cfg.revalued.beta),
                                            **sizes).to(device)
    return out


def first_update(timed: Timed, bound_s: float) -> tuple[float, bool]:
    """Seconds of one update of `timed`, stopped once past `bound_s`; and whether it was stopped."""
    t0 = time.perf_counter()
    try:
        with time_limit(bound_s):
            return timed.run(1), False
    except RowTooSlow:
        return time.perf_counter() - t0, True


def bench_row(settings: BenchSettings, spec: AlgoSpec, shape, device: torch.device, peak: dict) -> dict:
    name, obs_dim, n_dims = shape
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
    cycle = actor_cycle(agent)
    # The --pair algorithm on the same shape, options and batches, timed alternately with this row.
    pair_agent = None
    pair_spec = offline_pair(spec, cfg) if not settings.pair else None  # an offline row's online preset
    if pair_spec is not None or (settings.pair and settings.pair != spec.name):
        pair_spec = pair_spec or parse_algo(settings.pair)
        pair_agent = build_agent(compose_cfg(row_overrides(settings, pair_spec, device)), obs_dim, n_dims,
                                 settings.bins, device, settings.seed)
    flop = update_flop(fp32_agent, settings.batch)
    critic = getattr(agent, "critic", None)  # None: BC's actor-only agent
    row = {"algo": spec.name, "preset": spec.preset, "backbone": critic.backbone if critic is not None else "-",
           "overrides": row_overrides(settings, spec, device), "shape": name, "obs_dim": obs_dim, "n_dims": n_dims,
           "bins": settings.bins, "ensemble": int(cfg.critic.ensemble), "batch": settings.batch,
           "hidden": int(cfg.critic.hidden), "layers": int(cfg.critic.layers), "dtype": settings.dtype,
           "compile": settings.compile, "compile_s": None, "status": "ok",
           "gflop_per_update": flop["total"] / 1e9,
           "flop_breakdown": {k: v / 1e9 for k, v in flop["parts"].items()}, "flop_uncounted": flop["uncounted"],
           "baseline": None, "speedup": None, "fp32": None, "pair": None, "reference": None, "drift": None}

    # The baseline, checked against the fp32 eager agent on the same weights and batches.
    baseline = None
    if settings.baseline and critic is not None:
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
    # One update under the bound before anything else is timed: a path tens of times slower than
    # fp32 eager (bf16 on a CPU without native bf16) is reported and skipped, not waited for.
    row["first_update_s"], stopped = first_update(batched, settings.max_update_s)
    if stopped or row["first_update_s"] > settings.max_update_s:
        took = f"was stopped after {row['first_update_s']:.1f} s" if stopped else f"took {row['first_update_s']:.1f} s"
        row["status"] = f"{TOO_SLOW}: its first update {took} (--max-update-s {settings.max_update_s:g}); skipped"
        return row
    # Untimed warm-up to the allocator's steady state (it takes a few updates for the heap to
    # stop growing), then one timed cycle sets each repeat's length; repeats alternate.
    fp32 = Timed(fp32_agent.update, batches, device, cycle) if variant else None
    base = Timed(baseline.update, batches, device, cycle) if baseline is not None else None
    refs = {name: Timed(r.update, batches, device, 1) for name, r in reference_updates(settings, cfg, shape,
                                                                                         device).items()}
    pair = None
    if pair_agent is not None:
        pair = Timed(pair_agent.update, batches, device, actor_cycle(pair_agent))
        if settings.compile:
            pair.run(pair.cycle)
    timings = [t for t in (batched, fp32, base, pair, *refs.values()) if t is not None]
    for timed in timings:
        timed.run(timed.cycle * max(1, math.ceil(WARMUP_UPDATES / timed.cycle)))
        timed.warm(settings.min_time)
    for _ in range(settings.repeats):
        for timed in timings:
            timed.repeat()
    # Memory last (the probe hands free heap back to the OS first, which would disturb timing).
    with MemoryProbe(device) as probe:
        batched.run(cycle)
    row["memory"] = memory_record(persistent_bytes([critic, getattr(agent, "critic_target", None), agent.actor],
                                                   [getattr(agent, "critic_opt", None), agent.actor_opt]),
                                  probe.growth, probe.method)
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
    # Every ratio is the median over neighbouring repeats (timing.paired_ratio).
    if base is not None:
        row["baseline"]["updates_per_s"] = base.summary()
        row["speedup"] = paired_ratio(batched, base)["median"]
    if fp32 is not None:
        row["fp32"] = {"updates_per_s": fp32.summary(), "speedup": paired_ratio(fp32, base)["median"] if base else None,
                       "variant_over_fp32": paired_ratio(batched, fp32)["median"]}
    if pair is not None:  # this row's update time over the pair's = the pair's rate over this row's
        ratio = paired_ratio(pair, batched)
        row["pair"] = {"algo": pair_spec.name, "updates_per_s": pair.summary(), "time_ratio": ratio["median"],
                       "time_ratio_min": ratio["min"], "time_ratio_max": ratio["max"]}
    if refs:  # this row's rate over each reference's, and the fp32 eager agent's for a variant row
        row["reference"] = {}
        for name, r in refs.items():
            ratio = paired_ratio(batched, r)
            row["reference"][name] = {"updates_per_s": r.summary(), "ratio": ratio["median"],
                                      "ratio_min": ratio["min"], "ratio_max": ratio["max"],
                                      "fp32_ratio": paired_ratio(fp32, r)["median"] if fp32 is not None else None}
    if settings.profile:
        row["profile"] = profile_cycle(batched, cycles=4)  # phases steadier than over one cycle
        if base is not None:
            row["baseline"]["profile"] = profile_cycle(base)
    del agent, fp32_agent, baseline, batched, fp32, base, pair, pair_agent, timings, refs
    gc.collect()
    if settings.drift_updates and variant:
        row["drift"] = loss_drift(settings, spec, shape, device, settings.drift_updates)
    return row

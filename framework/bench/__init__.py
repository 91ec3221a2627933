"""Update-throughput benchmark: every configuration, side by side with a straightforward
implementation and the machine's peak matmul rate.

    python -m framework.bench                       # the full table (4 shapes x 5 configs), writes bench.json
    python -m framework.bench --quick               # small shapes, few repeats (about a minute)
    python -m framework.bench --algos decqn "dac_ac[torso_heads]" --shapes humanoid_stand dog_trot
    python -m framework.bench --algos "dac_ac[torso_heads]" --pair decqn   # update time over DecQN_N's
    python -m framework.bench --shapes tiny=5x2 --ensemble 2 --batch 16 --hidden 8 --no-overhead
    python -m framework.bench --dtype bf16 --compile --drift-updates 200
    python -m framework.bench --algos bc dac_ac_bc dac_ddpg_bc decqn_cql decqn_iql   # offline rows, each beside
                                                    # its online preset on the same networks (framework.bench.offline)

No environment is built for the update benchmark: a shape is (obs_dim, n_dims) and the batches
are fixed random tensors (seeded) on the chosen device. Configs are composed exactly as the
command line composes them (`framework/conf`), so `--set key=value` reaches any config key.

What a row measures
-------------------
- updates/s: the median over `--repeats` timed repeats (and their min and max). A repeat is a
  whole number of actor cycles (`actor_freq` updates: critic every update, actor on every
  `actor_freq`-th), at least `--min-time` seconds long, after a few untimed updates that bring
  the allocator to its steady state. Batched and baseline repeats alternate (and the fp32
  eager agent's, and the `--pair` algorithm's), so load changes on a shared machine hit them
  alike; every ratio (speed-up, fp32 x, x pair) is the median of the ratios of neighbouring
  repeats. Minor page faults per timed update (getrusage) are recorded too: they show what
  the allocator costs.
- GFLOP/update: matmul work counted from the layer shapes (below), nothing else (LayerNorm,
  ReLU, copies, Adam are not counted). GFLOP/s = GFLOP/update x updates/s, and its fraction of
  the peak matmul rate measured in the same run: the best of several square GEMMs (fp32, and
  bf16 too when `--dtype bf16`; a bf16 row's fraction is of the bf16 peak). Their size starts at
  256 and doubles up to `--gemm-n` while the next size is expected to take under 5 seconds, so a
  dtype the device runs slowly (bf16 on a CPU without native bf16) is measured smaller, in
  seconds; the size each ran at is recorded.
- the bound: before anything is timed, the row's first update (after compilation with
  `--compile`) runs under `--max-update-s` (default 60 s; on the main thread it is stopped once
  past the bound). A row over it is reported as "too slow" with the time its update took (or ran
  before it was stopped) and skipped; such a row does not make the exit status 1. The compiling
  cycle itself (`compile_s`) is not bounded: stopping Inductor mid-compilation is not safe.
- peak MiB: the bytes of every persistent tensor (critic, target critic and actor parameters and
  buffers, gradients, Adam moments), plus the memory growth during one actor cycle run after
  the timed repeats (activations, temporaries, what the allocator keeps). That growth comes from
  `torch.cuda.max_memory_allocated` on CUDA, and on the CPU from the process's resident-set
  high-water mark (`VmHWM` in /proc/self/status, reset by writing 5 to /proc/self/clear_refs,
  after `malloc_trim`) minus its resident set before the cycle; where /proc cannot be reset,
  from `resource.getrusage().ru_maxrss` growth, which only sees new process-wide peaks.
  (`tracemalloc` does not see torch's allocations.)
- the baseline (`framework.bench.baseline`): the same update written the obvious way (a list of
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
`nn.Linear(in, out)` 2*B*in*out (an `EnsembleInputLinear` its whole input, masked features
included, an `EnsembleBlockHeads` its whole block-diagonal weight: what the GEMMs multiply);
C is the sum over the critic's layers (its torso, context layer and heads for torso_heads), A
over the actor's, both at the batch size B. Per update:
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
  same weights and run N updates on the same batches with the same random draws, a fresh batch
  per update as replay gives (a few batches repeated would be memorised: the critic loss then
  falls towards zero and its relative difference means nothing); the row records
  the largest relative difference, over the updates, of the total critic loss and of the actor
  loss (`drift.max_rel`; `ok` when under 1%), and of their means over the N updates.
- `--allocator tuned|default`: `framework.allocator.tune_allocator()` (glibc keeps freed memory
  instead of returning it to the OS after every update) before anything runs, or glibc's default.
  `--thp` also sets THP_MEM_ALLOC_ENABLE=1 (torch's huge-page allocations; the bench re-executes
  itself so that torch starts with it).
- `--profile`: four actor cycles per row (one of the baseline's) under torch.profiler; the wall
  time of each phase of the update (targets, critic_loss, critic_step, actor, polyak: the
  template's `record_function` names; "other" the rest), self time by op category (matmul,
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
{"schema": 1, "created", "command",
 "machine": {device, device_name, cpu_model, cpu_vendor, cpu_count, isa, torch, threads, platform, bf16_native,
             bf16_why, capability (CUDA)} (framework.hardware.machine_report),
 "settings": {...the options...}, "allocator": {"mode", "tuned", "settings", "thp"},
 "peak": {"gemm_n" (the largest size), "fp32_n", "fp32_gflops", "bf16_n", "bf16_gflops"},
 "rows": [{"algo", "preset", "backbone", "overrides", "shape", "obs_dim", "n_dims", "bins", "ensemble",
           "batch", "hidden", "layers", "dtype", "compile", "compile_s", "first_update_s", "status",
           "updates_per_s": {"median", "min", "max", "repeats", "updates_per_repeat", "page_faults_per_update"},
           "s_per_10k_updates", "gflop_per_update", "flop_breakdown": {part: GFLOP}, "flop_uncounted": [...],
           "gflops", "peak_fraction", "peak_fraction_fp32",
           "memory": {"peak_mib", "static_mib", "dynamic_mib", "method"},
           "baseline": null | {"updates_per_s": {...}, "memory": {...}, "agreement": {"losses", "max_rel_diff"}},
           "speedup", "fp32": null | {"updates_per_s": {...}, "speedup", "variant_over_fp32"},
           "pair": null | {"algo", "updates_per_s": {...}, "time_ratio", "time_ratio_min", "time_ratio_max"},
           "drift": null | {"updates", "max_rel", "median_rel", "mean_loss_rel", "ok"},
           "profile" (with --profile): {"clock", "ms_per_update", "wall_ms_per_update",
                                        "phases_ms": {phase: ms per update}, "share": {category: fraction},
                                        "top_ops": [{"op", "ms_per_update", "calls_per_update", "share"}]},
           "row_s"}],
 "overhead": [{"task", "algo", "steps", "updates", "total_updates", "wall_s", "update_s", "env_s", "act_s",
               "sample_s", "other_s", "update_frac", "env_frac", "act_frac", "sample_frac", "other_frac",
               "inside_frac", "run_s"} | {"task", "algo", "status", "run_s"}],
 "total_s"}
A row that failed has only {"algo", "preset", "shape", "obs_dim", "n_dims", "status": "error: ...", "row_s"};
a row over --max-update-s has its description, "first_update_s" and "status": "too slow: ...", no timings;
"status" is "ok" or says what went wrong ("baseline mismatch: ..." keeps the batched numbers).
"""
from framework.bench.baseline import BaselineAgent, BaselineMismatch, check_agreement
from framework.bench.build import build_agent, compose_cfg, make_batches, row_overrides
from framework.bench.cli import main, parse_args
from framework.bench.flops import update_flop
from framework.bench.overhead import loop_overhead
from framework.bench.report import format_table, write_json
from framework.bench.rows import bench_row
from framework.bench.run import run_benchmark
from framework.bench.settings import AlgoSpec, BenchSettings, parse_algo, parse_shape, quick_settings

__all__ = ["AlgoSpec", "BaselineAgent", "BaselineMismatch", "BenchSettings", "bench_row", "build_agent",
           "check_agreement", "compose_cfg", "format_table", "loop_overhead", "main", "make_batches", "parse_algo",
           "parse_args", "parse_shape", "quick_settings", "row_overrides", "run_benchmark", "update_flop",
           "write_json"]

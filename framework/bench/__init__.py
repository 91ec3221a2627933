"""Update-throughput benchmark: every configuration, side by side with a straightforward
implementation and the machine's peak matmul rate.

`python -m framework.bench --help` lists the options. How to run it, what a row measures, the
FLOP counting rule, the memory method, bench.json's fields and the current tables:
framework/bench/README.md.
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

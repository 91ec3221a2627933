"""The command line, `python -m framework.bench`: its options and `main`."""
from __future__ import annotations

import argparse
import os
import shlex
import sys

from framework import allocator
from framework.bench.build import row_overrides
from framework.bench.report import format_table, write_json
from framework.bench.rows import TOO_SLOW
from framework.bench.run import run_benchmark
from framework.bench.settings import (DEFAULT_ALGOS, DEFAULT_SHAPES, QUICK_SHAPES, BenchSettings, parse_algo,
                                      parse_shape, quick_settings)
from framework.config import compose, validate
from framework.errors import print_error
from framework.hardware import resolve_device

DESCRIPTION = ("Update-throughput benchmark: every configuration, side by side with a straightforward\n"
               "implementation and the machine's peak matmul rate (framework/bench/README.md).")


def _int_at_least(minimum: int):
    """An argparse type: an integer >= minimum (argparse turns the ValueError into one usage line, exit 2)."""
    def parse(text: str) -> int:
        value = int(text)
        if value < minimum:
            raise ValueError(text)
        return value

    parse.__name__ = f"integer >= {minimum}"  # argparse names the type in its message
    return parse


def _non_negative_float(text: str) -> float:
    value = float(text)
    if not value >= 0:  # also refuses nan
        raise ValueError(text)
    return value


_non_negative_float.__name__ = "number >= 0"


def _positive_float(text: str) -> float:
    value = float(text)
    if not value > 0:  # also refuses nan
        raise ValueError(text)
    return value


_positive_float.__name__ = "number > 0"
POSITIVE, NON_NEGATIVE = _int_at_least(1), _int_at_least(0)


class _Parser(argparse.ArgumentParser):
    def error(self, message: str):
        """A bad option: one line and exit 2, as `python -m framework` answers bad input."""
        self.exit(2, f"error: {message} (python -m framework.bench --help lists the options)\n")


def parse_args(argv=None) -> tuple[BenchSettings, str]:
    p = _Parser(prog="python -m framework.bench",
                                description=DESCRIPTION,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--algos", nargs="+", help=f"presets, optionally with a backbone or overrides in brackets "
                   f"(default: {' '.join(DEFAULT_ALGOS)})")
    p.add_argument("--shapes", nargs="+", help=f"paper task names or NAME=OBSxN (default: {' '.join(DEFAULT_SHAPES)}; "
                   f"--quick: {' '.join(QUICK_SHAPES)})")
    p.add_argument("--dtype", choices=("fp32", "bf16"), help="bf16: rows run precision=bf16 (default fp32)")
    p.add_argument("--compile", action=argparse.BooleanOptionalAction,
                   help="rows run compile=true (torch.compile of the critics and actor)")
    p.add_argument("--threads", type=POSITIVE, help="torch intra-op threads (default: torch's, one per core)")
    p.add_argument("--repeats", type=POSITIVE, help="timed repeats per row (default 5; --quick 3)")
    p.add_argument("--min-time", type=_non_negative_float, help="seconds per timed repeat at least (default 0.5; --quick 0.1)")
    p.add_argument("--batch", type=POSITIVE, help="batch size (default 256)")
    p.add_argument("--ensemble", type=POSITIVE, help="critic ensemble size K (default 10)")
    p.add_argument("--hidden", type=POSITIVE, help="critic and actor hidden width (default: the config's, 256)")
    p.add_argument("--layers", type=POSITIVE, help="critic and actor hidden layers (default: the config's, 3)")
    p.add_argument("--bins", type=_int_at_least(2), help="bins per action dimension (default 3)")
    p.add_argument("--set", dest="overrides", nargs="+", metavar="KEY=VALUE", help="config overrides for every row")
    p.add_argument("--device", choices=("auto", "cpu", "cuda"), help="default auto: cuda if available")
    p.add_argument("--baseline", action=argparse.BooleanOptionalAction, help="time the straightforward baseline")
    p.add_argument("--pair", metavar="ALGO", help="time ALGO (e.g. decqn) beside every other row, repeats "
                   "alternating, and report each row's update time over ALGO's (column 'x pair')")
    p.add_argument("--reference", action=argparse.BooleanOptionalAction,
                   help="time a reference update with the published REValueD code's structure (bench/reference.py) "
                        "beside every DecQN_N / REValueD row, repeats alternating (column 'x ref')")
    p.add_argument("--allocator", choices=("tuned", "default"), help="glibc malloc tuning (default: tuned)")
    p.add_argument("--thp", action=argparse.BooleanOptionalAction,
                   help="THP_MEM_ALLOC_ENABLE=1: torch allocates large tensors 2 MiB-aligned on transparent huge "
                        "pages (read once when torch starts, so the bench re-executes itself with it set)")
    p.add_argument("--overhead", action=argparse.BooleanOptionalAction,
                   help="loop-overhead training runs (default: on; off with --quick)")
    p.add_argument("--overhead-algos", nargs="+", help="configs for the overhead runs (default decqn)")
    p.add_argument("--overhead-steps", type=POSITIVE, help="measured env steps per overhead run (default 300)")
    p.add_argument("--overhead-warmup", type=NON_NEGATIVE, help="random steps before them (default 300, at least the batch)")
    p.add_argument("--gemm-n", type=POSITIVE, help="largest size of the peak-rate GEMM (default 2048; --quick 1024); "
                   "a dtype that runs slowly is measured at a smaller size, in seconds")
    p.add_argument("--max-update-s", type=_positive_float, metavar="SECONDS",
                   help="a row whose first update (after compilation) takes longer is reported too slow, with "
                        "the time it took, and skipped (default 60)")
    p.add_argument("--drift-updates", type=NON_NEGATIVE, help="with bf16/compile: compare losses to fp32 over N updates")
    p.add_argument("--profile", action=argparse.BooleanOptionalAction,
                   help="profile four actor cycles per row (each phase of the update, time per op category, top ops)")
    p.add_argument("--seed", type=NON_NEGATIVE, help="weights and batches (default 0)")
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
        # Every row's config is composed and checked as `python -m framework` checks it (keys,
        # values) before anything is timed; the rows have no env, so env keys are not theirs.
        device = resolve_device(settings.device)
        for text in settings.algos + ([settings.pair] if settings.pair else []):
            validate(compose(row_overrides(settings, parse_algo(text), device)))
        for text in settings.shapes:
            parse_shape(text)
    except ValueError as e:  # ConfigError is one
        print_error(e)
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
    # A row skipped as too slow is a measurement (its first update's time), not a failure.
    failed = ([r for r in doc["rows"] if r["status"] != "ok" and not r["status"].startswith(TOO_SLOW)]
              + [o for o in doc["overhead"] if "status" in o])
    return 1 if failed else 0

"""Output: the progress line per row, the table, and the json file."""
from __future__ import annotations

import json
import os
from pathlib import Path

from framework.hardware import describe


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


def _pair_cell(r: dict) -> str:
    """This row's update time over the --pair algorithm's (median of neighbouring repeats)."""
    return f"{r['pair']['time_ratio']:.2f}x" if r.get("pair") else "-"


def format_peak(peak: dict) -> str:
    """The peak GEMM rates, each with the size it ran at."""
    return ", ".join(f"{d} {peak[f'{d}_gflops']:.1f} GFLOP/s ({peak[f'{d}_n']}^3)" for d in ("fp32", "bf16")
                     if peak.get(f"{d}_gflops"))


def format_table(doc: dict) -> str:
    m, p = doc["machine"], doc["peak"]
    w = max([22] + [len(str(r.get("algo", ""))) for r in doc["rows"] + doc.get("overhead", [])])
    lines = [f"machine: {describe(m)}",
             f"allocator {doc['allocator']['mode']}{' + THP' if doc['allocator'].get('thp') else ''}; "
             f"dtype {doc['settings']['dtype']}; compile {doc['settings']['compile']}",
             f"peak matmul (best of {doc['settings']['gemm_repeats']}): {format_peak(p)}"]
    variant = any(r.get("fp32") for r in doc["rows"])
    paired = doc["settings"].get("pair") or any(r.get("pair") for r in doc["rows"])  # offline rows pair themselves
    head = (f"{'shape':<15} {'algo':<{w}} {'upd/s (min-max)':>22} {'s/10k':>8} {'GFLOP/upd':>9} {'GFLOP/s':>8} "
            f"{'%peak':>6} {'MiB':>7} {'base upd/s':>10} {'base MiB':>8} {'speed-up':>8}"
            + (f" {'fp32 upd/s':>10} {'fp32 x':>7}" if variant else "") + (f" {'x pair':>7}" if paired else ""))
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
                     f"{_mib(r['memory']['peak_mib']):>7} {bu:>10} {bm:>8} {sp:>8}" + (_fp32_cells(r) if variant else "")
                     + (f" {_pair_cell(r):>7}" if paired else ""))
        notes = []
        if r.get("compile_s"):
            notes.append(f"compile {r['compile_s']:.0f} s")
        if r.get("pair"):
            pr = r["pair"]
            notes.append(f"{pr['algo']} beside it: {pr['updates_per_s']['median']:.2f} upd/s, time ratio "
                         f"{pr['time_ratio']:.2f}x ({pr['time_ratio_min']:.2f}-{pr['time_ratio_max']:.2f})")
        for name, ref in (r.get("reference") or {}).items():
            fp32 = f", fp32 eager {ref['fp32_ratio']:.2f}x" if ref.get("fp32_ratio") else ""
            notes.append(f"reference ({name}): {ref['updates_per_s']['median']:.2f} upd/s, this row "
                         f"{ref['ratio']:.2f}x ({ref['ratio_min']:.2f}-{ref['ratio_max']:.2f}){fp32}")
        if r.get("drift"):
            d = r["drift"]
            notes.append(f"drift over {d['updates']} updates: max {100 * d['max_rel']:.2f}% "
                         f"({'ok' if d['ok'] else 'over 1%'})")
        if r.get("profile"):
            pr = r["profile"]
            notes.append("profile: " + ", ".join(f"{k} {100 * v:.0f}%" for k, v in pr["share"].items())
                         + f"; top {pr['top_ops'][0]['op']} {100 * pr['top_ops'][0]['share']:.0f}%")
            if pr["phases_ms"]:
                notes.append(f"phases (ms of a {pr['wall_ms_per_update']:.1f} ms profiled update): "
                             + ", ".join(f"{k} {v:.1f}" for k, v in pr["phases_ms"].items()))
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

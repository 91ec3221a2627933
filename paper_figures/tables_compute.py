"""The paper's Tables 2 and 3 (compute: seconds per 10k gradient steps and memory, per method,
on Cheetah-Run and Humanoid) from a `python -m framework.bench` run, beside the paper's numbers.

    python -m framework.bench --algos decqn revalued "dac_ac[per_dimension]" "dac_ac[torso_heads]" dac_ddpg \
        --shapes cheetah_run humanoid_stand --no-overhead --out bench.json
    python paper_figures/tables_compute.py bench.json            # prints markdown, writes compute_tables.md/.png

Measured seconds per 10k gradient steps are 1e4 / (the row's median updates/s): one gradient
step is one critic update, with the actor updated on every `actor_freq`-th (as in training).
Measured memory is the bench's peak MiB (persistent tensors plus the growth over one update
cycle; see framework.bench); the paper's is the GPU memory of the whole process, CUDA context
included, so only the differences between methods compare. The paper's numbers are from one
A100 (REFERENCES.md). Methods without a bench row (TD3 and SAC: the bench times the
discrete-action template's configurations) show "—" in the measured cells.
The paper's "Humanoid" is measured on the humanoid_stand shape (67, 21), the same for every
humanoid task. "DAC-AC (torso_heads)" is this framework's cheaper coordinated critic; the
paper has no such row.
"""
from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

from framework import api
from paper_figures.common import FigureError, main_guard

DASH = "—"
# (label, bench row name); a method without a row in the json (TD3, SAC for now) shows "—".
METHODS = (("TD3", "td3"), ("SAC", "sac"), ("DecQN_N", "decqn"), ("REValueD", "revalued"),
           ("DAC-AC", "dac_ac[per_dimension]"), ("DAC-AC (torso_heads)", "dac_ac[torso_heads]"),
           ("DAC-DDPG", "dac_ddpg"))
# The paper's Tables 2-3 (one A100): seconds per 10k gradient steps, GPU MiB.
PAPER = {
    "Cheetah-Run": {"TD3": (48.8, 540), "SAC": (48.8, 540), "DecQN_N": (37.9, 616), "REValueD": (45.7, 616),
                    "DAC-AC": (64.2, 800), "DAC-DDPG": (50.6, 576)},
    "Humanoid": {"TD3": (60.1, 542), "SAC": (82.5, 549), "DecQN_N": (53.0, 722), "REValueD": (65.0, 722),
                 "DAC-AC": (133.8, 1206), "DAC-DDPG": (61.0, 594)},
}
TABLES = (("Table 2", "Cheetah-Run"), ("Table 3", "Humanoid"))


def find_row(doc: dict, algo: str, shape: str) -> dict | None:
    for row in doc.get("rows", []):
        if row.get("algo") == algo and row.get("shape") == shape and "updates_per_s" in row:
            return row
    return None


def table_rows(doc: dict, task: str, shape: str) -> list[dict]:
    """One dict per method: paper and measured seconds per 10k steps and MiB, and both relative to REValueD."""
    out = []
    for label, algo in METHODS:
        paper = PAPER[task].get(label)
        row = find_row(doc, algo, shape) if algo else None
        out.append({"method": label, "paper_s": paper[0] if paper else None, "paper_mib": paper[1] if paper else None,
                    "s": 1e4 / row["updates_per_s"]["median"] if row else None,
                    "mib": row["memory"]["peak_mib"] if row else None})
    ref = next(r for r in out if r["method"] == "REValueD")
    for r in out:
        r["paper_rel"] = r["paper_s"] / ref["paper_s"] if r["paper_s"] and ref["paper_s"] else None
        r["rel"] = r["s"] / ref["s"] if r["s"] and ref["s"] else None
    return out


def device_name(doc: dict) -> str:
    m = doc.get("machine", {})
    name = m.get("device_name", m.get("device", "unknown device"))
    extras = [doc.get("settings", {}).get("dtype", "fp32")]
    if doc.get("settings", {}).get("compile"):
        extras.append("compiled")
    return f"{name}, {', '.join(extras)}"


def _fmt(x, spec: str) -> str:
    return DASH if x is None or (isinstance(x, float) and math.isnan(x)) else format(x, spec)


def render_markdown(doc: dict, shapes: dict[str, str]) -> str:
    dev = device_name(doc)
    s = doc.get("settings", {})
    lines = [f"Compute cost per method, measured with `python -m framework.bench` on **{dev}** "
             f"(torch {doc.get('machine', {}).get('torch', '?')}; K={s.get('ensemble')}, batch {s.get('batch')}, "
             f"{doc.get('created', '')}), beside the paper's numbers on one A100.", ""]
    for title, task in TABLES:
        shape = shapes[task]
        lines += [f"**{title}: {task}** (measured on the `{shape}` shape)", "",
                  f"| Method | s / 10k steps, A100 (paper) | s / 10k steps, {dev} | vs REValueD (paper) | "
                  f"vs REValueD (here) | MiB, A100 (paper) | MiB, here |",
                  "|---|---:|---:|---:|---:|---:|---:|"]
        for r in table_rows(doc, task, shape):
            lines.append(f"| {r['method']} | {_fmt(r['paper_s'], '.1f')} | {_fmt(r['s'], '.1f')} | "
                         f"{_fmt(r['paper_rel'], '.2f')}{'x' if r['paper_rel'] else ''} | "
                         f"{_fmt(r['rel'], '.2f')}{'x' if r['rel'] else ''} | "
                         f"{_fmt(r['paper_mib'], '.0f')} | {_fmt(r['mib'], '.0f')} |")
        lines.append("")
    lines.append("Memory: the paper's is the whole GPU process (CUDA context included); here it is the bench's "
                 "peak (persistent tensors plus one update cycle's growth), so compare differences, not totals. "
                 "— : no bench row for that method (TD3 and SAC are not benchmarked).")
    return "\n".join(lines) + "\n"


def plot(doc: dict, shapes: dict[str, str], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import pandas as pd
    import seaborn as sns

    dev = device_name(doc)
    records = []
    for _, task in TABLES:
        for r in table_rows(doc, task, shapes[task]):
            for source, s, rel in (("paper (A100)", r["paper_s"], r["paper_rel"]), (dev, r["s"], r["rel"])):
                if s is not None:
                    records.append({"task": task, "method": r["method"], "source": source, "s": s, "rel": rel})
    frame = pd.DataFrame(records)
    fig, axes = plt.subplots(2, 2, figsize=(13, 7), sharex=True)
    order = [m for m, _ in METHODS]
    hue_order = ["paper (A100)", dev]
    palette = dict(zip(hue_order, sns.color_palette(n_colors=2)))
    for col, (_, task) in enumerate(TABLES):
        sub = frame[frame.task == task]
        for row, (key, label, log) in enumerate((("s", "s / 10k gradient steps", True),
                                                  ("rel", "time relative to REValueD", False))):
            ax = axes[row, col]
            if sub.empty:
                ax.set_axis_off()
                continue
            sns.barplot(data=sub, x="method", y=key, hue="source", order=order, hue_order=hue_order,
                        palette=palette, ax=ax)
            if log:
                ax.set_yscale("log")
            else:
                ax.axhline(1.0, color="grey", lw=0.8, ls="--")
            ax.set_ylabel(label)
            ax.set_xlabel("")
            ax.set_title(f"{task} ({shapes[task]})" if row == 0 else "")
            ax.tick_params(axis="x", rotation=30)
            legend = ax.get_legend()
            if legend is not None:
                legend.remove()
    handles = [plt.Rectangle((0, 0), 1, 1, color=palette[h]) for h in hue_order]
    fig.legend(handles, hue_order, loc="upper center", bbox_to_anchor=(0.5, 0.955), ncol=2, frameon=False)
    fig.suptitle("Compute per method: the paper's A100 vs this machine (no bar: not benchmarked)")
    fig.tight_layout(rect=(0, 0, 1, 0.91))
    fig.savefig(path, dpi=120)
    plt.close(fig)


def read_bench(path: Path) -> dict:
    """A bench.json with measured rows: a one-line error for a missing, unreadable or empty one."""
    doc, rows = api.plan.read_bench(path)
    if not rows:
        raise FigureError(f"{path}: a bench.json with no rows; make one with python -m framework.bench")
    return doc


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("bench_json", help="a bench.json written by python -m framework.bench")
    p.add_argument("--out", default="compute_tables.md", help="markdown file to write (default compute_tables.md)")
    p.add_argument("--png", default=None, help="bar chart to write (default: the --out name with .png; 'none' for none)")
    p.add_argument("--cheetah", default="cheetah_run", help="bench shape for Cheetah-Run (default cheetah_run)")
    p.add_argument("--humanoid", default="humanoid_stand", help="bench shape for Humanoid (default humanoid_stand)")
    a = p.parse_args(argv)
    doc = read_bench(Path(a.bench_json))
    shapes = {"Cheetah-Run": a.cheetah, "Humanoid": a.humanoid}
    text = render_markdown(doc, shapes)
    print(text)
    Path(a.out).write_text(text)
    print(f"wrote {a.out}", file=sys.stderr)
    png = a.png if a.png is not None else str(Path(a.out).with_suffix(".png"))
    if png.lower() != "none":
        plot(doc, shapes, Path(png))
        print(f"wrote {png}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    main_guard(main)

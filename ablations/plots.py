"""A study's figures (seaborn), written into its directory.

    final.png     the seeds' final return per value of the first space key (x), one line per value
                  of the second (hue): the mean and the seeds' standard deviation (context_size:
                  return vs |C_i|, one line per strategy)
    curves.png    learning curves (evaluation return vs steps), one line per x value, one panel per
                  hue value, mean +- std over seeds
    q_values.png  the same for the critic's mean Q (q_mean), on a symlog axis (layer_norm: Figure 3's
                  log critic values; context_size: Figure 4's bottom row)
    importances.png, history.png   tpe studies: Optuna's parameter importances and optimisation history
A study YAML may name its axes: `plot: {x: k, hue: strategy}`; otherwise the space's first two keys.
"""
from __future__ import annotations

from pathlib import Path

import optuna

from ablations import report
from framework.api import atomic_write


def _save(fig, path: Path) -> None:
    import matplotlib.pyplot as plt

    fig.tight_layout()
    atomic_write(path, lambda f: fig.savefig(f, format="png", dpi=100))
    plt.close(fig)


def _axes(meta: dict) -> tuple[str, str | None]:
    keys = meta["space_keys"]
    plot = meta.get("plot") or {}
    x = plot.get("x", keys[0])
    hue = plot.get("hue", next((k for k in keys if k != x), None))
    return x, hue


def _curves(study_dir: Path, frame, x: str, hue: str | None, column: str, label: str, path: Path, symlog: bool):
    import matplotlib.pyplot as plt
    import pandas as pd
    import seaborn as sns

    runs = []
    for _, row in frame.iterrows():
        metrics = study_dir / str(row["run_dir"]) / "metrics.csv"
        if row["run_dir"] and metrics.is_file():
            curve = pd.read_csv(metrics)[["step", column]]
            runs.append(curve.assign(**{x: row[x], **({hue: row[hue]} if hue else {}), "seed": row["seed"]}))
    if not runs:
        return
    data = pd.concat(runs, ignore_index=True)
    data[x] = data[x].map(lambda v: f"no {x}" if v != v else str(v))  # NaN: a grid point without the key
    levels = list(dict.fromkeys(data[x]))  # one colour per x value in every panel
    palette = dict(zip(levels, sns.color_palette(n_colors=len(levels))))
    panels = list(dict.fromkeys(data[hue])) if hue else [None]
    fig, axes = plt.subplots(1, len(panels), figsize=(4.5 * len(panels), 3.6), squeeze=False, sharey=True)
    for ax, panel in zip(axes[0], panels):
        part = data if panel is None else data[data[hue] == panel]
        sns.lineplot(data=part, x="step", y=column, hue=x, palette=palette, errorbar="sd", ax=ax, marker="o")
        ax.set(title=f"{hue}={panel}" if hue else "", xlabel="environment steps", ylabel=label)
        ax.legend(title=x, fontsize=7)
        if symlog:
            ax.set_yscale("symlog")
    _save(fig, path)


def draw(study_dir: Path, study: optuna.Study | None = None) -> list[Path]:
    """Every figure this study's results allow; returns the files written."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import seaborn as sns

    meta, frame = report.read(study_dir)
    done = frame[frame["state"].isin(["COMPLETE", "PRUNED"]) & frame["seed"].notna()]
    written = []
    if done.empty:
        return written
    x, hue = _axes(meta)
    fig, ax = plt.subplots(figsize=(6, 4))
    order = list(dict.fromkeys(done[x]))
    numeric = all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in order)
    plot_x = done[x] if numeric else done[x].astype(str)
    sns.lineplot(x=plot_x, y=done["final_return"], hue=done[hue].astype(str) if hue else None, errorbar="sd",
                 marker="o", err_style="bars", ax=ax)
    # Points of a grid without the x key (the adaptive study's `others`): one dashed line each.
    no_x = done[done[x].isna()]
    for value in dict.fromkeys(no_x[hue].astype(str) if hue else ["all"] * len(no_x)):
        part = no_x[no_x[hue].astype(str) == value] if hue else no_x
        ax.axhline(part["final_return"].mean(), color="grey", linestyle="--", label=f"{value} (no {x})")
    ax.set(xlabel=x, ylabel="final evaluation return", title=f"{meta['study']} on {meta['env']} ({meta['scale']})")
    if numeric:
        ax.set_xticks(sorted(v for v in order if v == v))  # NaN is not a tick
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=7)
    _save(fig, study_dir / "final.png")
    written.append(study_dir / "final.png")
    _curves(study_dir, done, x, hue, "eval_return_mean", "evaluation return", study_dir / "curves.png", False)
    _curves(study_dir, done, x, hue, "q_mean", "mean Q (symlog)", study_dir / "q_values.png", True)
    written += [p for p in (study_dir / "curves.png", study_dir / "q_values.png") if p.exists()]
    if study is not None and meta["signature"]["sampler"] == "tpe":
        from optuna.visualization.matplotlib import plot_optimization_history, plot_param_importances

        complete = study.get_trials(deepcopy=False, states=(optuna.trial.TrialState.COMPLETE,))
        figures = [("history.png", plot_optimization_history)]
        if len(complete) > 1:
            figures.append(("importances.png", plot_param_importances))
        for name, plot in figures:
            ax = plot(study)
            _save(ax.figure, study_dir / name)
            written.append(study_dir / name)
    return written

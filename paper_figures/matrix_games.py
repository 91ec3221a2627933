"""Does DAC-AC's imitation update oscillate in a matrix game? Every preset on the three games at N = 2
(framework/envs/COORDINATION.md, "Matrix games"), 600 one-step episodes a seed (500 updates).

After each evaluation a callback records the greedy joint action and, for an actor, its probability of
every joint action (pi_0(b_0) * pi_1(b_1) for the factorised actor, pi_0(b_0) * pi_1(b_1 | b_0) for the
autoregressive one, `actor.kind=autoregressive`). Table (printed and matrix_games_table.csv): per game and
preset the seeds n, the share of seeds whose final greedy joint action is an optimum, the mean number
of changes of the greedy joint action over the run's second half (an oscillation changes it every
period) and the actor's final probability of an optimum. Figure: per game and preset, the greedy joint
action of each seed against updates (a period shows as stripes) and the actor's probability of an optimum.

    python -m paper_figures.matrix_games                      # the presets, 10 seeds, 3 games
    python -m paper_figures.matrix_games --variants           # DAC-AC under other keys (tau, labels, actor_freq)
    python -m paper_figures.matrix_games --seeds 1 --steps 300 --games game_xor   # a quick look
    python -m paper_figures.matrix_games --presets DCG "DAC-AC (joint labels)"   # some presets only
"""
from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

import matplotlib
import numpy as np
import pandas as pd

from framework import api
from paper_figures import common

matplotlib.use("Agg")  # files only
import matplotlib.pyplot as plt  # noqa: E402  (after the backend)

NAME = "matrix_games"
GAMES = ("game_climbing", "game_penalty", "game_xor")
# label -> overrides: the presets compared, one place (a new preset is one more entry).
PRESETS = {
    "DecQN_N": ["algo=decqn"],
    "DAC-AC (sample)": ["algo=dac_ac", "actor.label_others=sample"],
    "DAC-AC (greedy)": ["algo=dac_ac", "actor.label_others=greedy"],
    "DAC-DDPG": ["algo=dac_ddpg"],
    # DecQN_N's joint loss over the pair's conditioned critics, acting on the joint greedy (max-sum)
    "DCG": ["algo=dcg"],
    # DAC-AC's actor imitating that joint greedy action under the joint loss
    "DAC-AC (joint labels)": ["algo=dac_ac", "critic.loss_mode=joint", "actor.labels=joint_greedy"],
    # a centralised actor, pi(a|s) = pi_0(a_0|s) pi_1(a_1|s, a_0), trained by each rule
    "DAC-AC (autoregressive)": ["algo=dac_ac", "actor.label_others=sample", "actor.kind=autoregressive"],
    "DAC-DDPG (autoregressive)": ["algo=dac_ddpg", "actor.kind=autoregressive"],
}
# DAC-AC (sample labels) under the keys that could damp an oscillation.
VARIANTS = {
    "DAC-AC (sample)": ["algo=dac_ac", "actor.label_others=sample"],
    "DAC-AC (sample, tau=1)": ["algo=dac_ac", "actor.label_others=sample", "actor.imitation_tau=1.0"],
    "DAC-AC (sample, actor_freq=1)": ["algo=dac_ac", "actor.label_others=sample", "actor_freq=1"],
    "DAC-AC (sample, actor_freq=8)": ["algo=dac_ac", "actor.label_others=sample", "actor_freq=8"],
}
# Seconds a seed on one core: K = 2 members of 2 x 32 units, one update per step.
SMALL = ["critic.ensemble=2", "critic.hidden=32", "critic.layers=2", "critic.lr=1e-3", "actor.hidden=32",
         "actor.layers=2", "actor.lr=1e-3",
         "batch_size=32", "warmup_steps=100", "replay_capacity=5000", "eval_episodes=1", "threads=1",
         "progress=false"]
CELLS = [(r, c) for r in range(3) for c in range(3)]  # joint actions (row bin, column bin), row-major


def jobs(presets: dict, games, seeds: int, steps: int, eval_every: int) -> list[tuple[str, str, int, list[str]]]:
    """(game, preset label, seed, overrides) for every run."""
    return [(game, label, seed, [*overrides, f"env={game}", f"seed={seed}", f"total_steps={steps}",
                                 f"eval_every={eval_every}", *SMALL])
            for game in games for label, overrides in presets.items() for seed in range(seeds)]


def recorder(obs: np.ndarray, records: list[dict], optimum: float):
    """A callback that appends, after each evaluation, the greedy joint action, whether it is an
    optimum (its return is the game's optimum), and the actor's probability of every joint action."""
    def record(event: api.EvalEvent) -> None:
        greedy = event.agent.act(obs, evaluate=True)
        row = {"step": event.step, "cell": int(greedy[0]) * 3 + int(greedy[1]),
               "at_optimum": bool(np.isclose(event.row["eval_return_mean"], optimum))}
        probabilities = event.agent.joint_action_probabilities(obs)  # [bins, bins]
        for r, c in CELLS:
            row[f"p_{r}{c}"] = np.nan if probabilities is None else float(probabilities[r, c])
        records.append(row)
    return record


def measure(presets: dict, games, seeds: int, steps: int, eval_every: int) -> pd.DataFrame:
    """Every run, in a temporary directory; one row per (run, evaluation): game, preset, seed, step,
    the greedy cell, at_optimum, p_rc for each joint action and p_optimum (their sum over the optima)."""
    todo = jobs(presets, games, seeds, steps, eval_every)
    cfgs = api.compose_all([overrides for *_, overrides in todo])  # every job checked before any runs
    frames = []
    for i, ((game, label, seed, _), cfg) in enumerate(zip(todo, cfgs)):
        summary = api.coordination_summary(cfg)
        records: list[dict] = []
        with tempfile.TemporaryDirectory(prefix="matrix_game_") as run_dir:
            api.run(cfg, out_dir=run_dir, callbacks=[recorder(api.first_observation(cfg), records, summary["optimum"])])
        frame = pd.DataFrame(records).assign(game=game, preset=label, seed=seed)
        optimal = [f"p_{r}{c}" for r, c in CELLS if np.isclose(summary["table"][r][c], summary["optimum"])]
        frames.append(frame.assign(p_optimum=frame[optimal].sum(axis=1, min_count=1)))
        print(f"[{i + 1}/{len(todo)}] {game} {label} seed {seed}: final cell {frame['cell'].iloc[-1]}, "
              f"{'optimum' if frame['at_optimum'].iloc[-1] else 'not an optimum'}", file=sys.stderr)
    columns = ["game", "preset", "seed", "step", "cell", "at_optimum", *(f"p_{r}{c}" for r, c in CELLS), "p_optimum"]
    return pd.concat(frames, ignore_index=True)[columns]


def changes(cells: pd.Series) -> int:
    return int((cells.diff().fillna(0) != 0).sum())


def table(records: pd.DataFrame, presets, games) -> pd.DataFrame:
    """Per game and preset: seeds n, the share of seeds ending at an optimum, the mean changes of the
    greedy joint action over each run's second half, the actor's final probability of an optimum."""
    rows = []
    for game in games:
        for label in presets:
            runs = records[(records["game"] == game) & (records["preset"] == label)].sort_values(["seed", "step"])
            if runs.empty:
                continue
            half = runs["step"].max() / 2
            final = runs.groupby("seed").tail(1)  # each seed's last row as it is (last() skips NaN cells)
            switches = runs[runs["step"] > half].groupby("seed")["cell"].apply(changes)
            rows.append({"game": game, "preset": label, "seeds": len(final),
                         "at_optimum": float(final["at_optimum"].mean()),
                         "changes_second_half": float(switches.mean()),
                         "p_optimum_final": float(final["p_optimum"].mean())})
    return pd.DataFrame(rows, columns=["game", "preset", "seeds", "at_optimum", "changes_second_half", "p_optimum_final"])


def draw(records: pd.DataFrame, presets, games):
    """Rows: per game the greedy cell of each seed against updates (colour = joint action) and the
    actor's probability of an optimum (one line a seed); columns: presets."""
    labels = list(presets)
    fig, axes = plt.subplots(2 * len(games), len(labels), figsize=(3.2 * len(labels), 3.0 * len(games)),
                             squeeze=False, sharex=True)
    colours = plt.get_cmap("tab10", 9)
    for g, game in enumerate(games):
        for p, label in enumerate(labels):
            runs = records[(records["game"] == game) & (records["preset"] == label)]
            raster, lines = axes[2 * g, p], axes[2 * g + 1, p]
            if not runs.empty:
                grid = runs.pivot(index="seed", columns="step", values="cell")
                steps = grid.columns.to_numpy()
                raster.pcolormesh(np.append(steps, steps[-1] + (steps[-1] - steps[0]) / max(len(steps) - 1, 1)),
                                  np.arange(len(grid) + 1), grid.to_numpy(), cmap=colours, vmin=-0.5, vmax=8.5,
                                  shading="flat")
                for seed, run in runs.groupby("seed"):
                    lines.plot(run["step"], run["p_optimum"], linewidth=0.8, alpha=0.7)
            raster.set_title(f"{game}\n{label}", fontsize=8)
            raster.set_ylabel("seed" if p == 0 else "", fontsize=7)
            lines.set_ylim(-0.02, 1.02)
            lines.set_ylabel("actor: P(optimum)" if p == 0 else "", fontsize=7)
            if runs["p_optimum"].isna().all():
                lines.text(0.5, 0.5, "no actor", ha="center", va="center", transform=lines.transAxes, fontsize=8)
            for ax in (raster, lines):
                ax.tick_params(labelsize=6)
    for ax in axes[-1]:
        ax.set_xlabel("env steps (one update each after the warm-up)", fontsize=7)
    handles = [matplotlib.patches.Patch(color=colours(i), label=f"({r}, {c})") for i, (r, c) in enumerate(CELLS)]
    fig.legend(handles=handles, loc="lower center", bbox_to_anchor=(0.5, 1.0), ncol=9, frameon=False, fontsize=7,
               title="greedy joint action (row bin, column bin)", title_fontsize=7)
    fig.tight_layout()
    return fig


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--variants", action="store_true", help="DAC-AC under the keys that could damp an oscillation "
                                                            "instead of the presets")
    p.add_argument("--games", nargs="+", default=list(GAMES), choices=GAMES)
    p.add_argument("--presets", nargs="+", metavar="LABEL", help="a subset of the presets, by label "
                                                                 "(default: all of them, or all the variants)")
    p.add_argument("--seeds", type=int, default=10)
    p.add_argument("--steps", type=int, default=600, help="env steps a run (one-step episodes)")
    p.add_argument("--eval-every", type=int, default=100)
    p.add_argument("--out", type=Path, default=common.DEFAULT_OUT, help="where the files go (default %(default)s)")
    return p


def main(argv=None) -> int:
    args = parser().parse_args(argv)
    for option, value in (("--seeds", args.seeds), ("--steps", args.steps), ("--eval-every", args.eval_every)):
        if value < 1:
            raise common.FigureError(f"{option} must be an integer >= 1, got {value}")
    presets = VARIANTS if args.variants else PRESETS
    if args.presets:
        unknown = [p for p in args.presets if p not in presets]
        if unknown:
            raise common.FigureError(f"--presets: unknown {', '.join(map(repr, unknown))}; choose from "
                                     f"{', '.join(map(repr, presets))}")
        presets = {label: presets[label] for label in args.presets}
    name = f"{NAME}_variants" if args.variants else NAME
    records = measure(presets, args.games, args.seeds, args.steps, args.eval_every)
    summary = table(records, presets, args.games)
    fig = draw(records, presets, args.games)
    common.write_figure(fig, records, args.out, name)
    plt.close(fig)
    api.atomic_write_text(args.out / f"{name}_table.csv", summary.to_csv(index=False))
    print(common.markdown(summary))
    return 0


if __name__ == "__main__":
    common.main_guard(main)

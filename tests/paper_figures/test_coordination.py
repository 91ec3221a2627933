"""paper_figures/coordination.py: the figure and its table (returns, the selection's precision and
recall) from tiny runs on a coordination task."""
import json

import numpy as np
import pandas as pd
from omegaconf import OmegaConf

from framework import api
from framework.results import METRIC_COLUMNS, write_metrics
from paper_figures import common, coordination

TINY = ["algo=dac_ac", "env=coord_pairs", "env.dims=6", "env.horizon=20", "critic.backbone=torso_heads",
        "critic.ensemble=2", "critic.hidden=16", "actor.hidden=16", "batch_size=16", "total_steps=200",
        "warmup_steps=60", "eval_every=100", "eval_episodes=1", "progress=false", "threads=1"]


def test_the_figure_draws_returns_influence_and_the_graph_from_the_runs(tmp_path):
    for name, overrides in [("interaction", ["strategy=adaptive", "strategy.measure=interaction", "k=1",
                                             "strategy.select_at=100"]),
                            ("settled", ["strategy=adaptive", "strategy.measure=interaction", "k=1",
                                         "strategy.select_when=settled", "strategy.check_every=20",
                                         "strategy.select_by=140"]),
                            ("coupling", ["strategy=coupling"]), ("empty", ["strategy=empty"])]:
        api.run(api.compose([*TINY, *overrides]), out_dir=tmp_path / "runs" / name)
    assert coordination.main(["--runs", str(tmp_path / "runs"), "--out", str(tmp_path / "out")]) == 0
    table = pd.read_csv(tmp_path / "out" / "coordination.csv")
    assert set(table["strategy"]) == {"adaptive (interaction, at 100)", "adaptive (interaction, settled)", "coupling", "empty"}
    chosen = table[table["strategy"] == "adaptive (interaction, at 100)"].iloc[0]
    assert chosen["selection_step"] == 100 and 0 <= chosen["selection_precision"] <= 1
    assert chosen["selection_precision"] == chosen["selection_recall"]  # k = the degree (1): as many chosen as true
    assert table[table["strategy"] == "coupling"]["selection_precision"].isna().all()
    assert (tmp_path / "out" / "coordination.png").stat().st_size > 10_000
    checks = pd.read_csv(tmp_path / "out" / "coordination_checks.csv")
    settled = table[table["strategy"] == "adaptive (interaction, settled)"].iloc[0]
    assert list(checks["step"]) == list(range(60, int(settled["selection_step"]) + 1, 20))  # from warm-up, every 20
    assert checks["selected"].tolist() == [False] * (len(checks) - 1) + [True]
    assert checks["precision"].iloc[-1] == settled["selection_precision"]  # the selected check is the selection


def test_chance_is_the_mean_share_of_g_i_among_the_other_dimensions():
    pairs = np.zeros((6, 6), dtype=bool)
    for i, j in [(0, 3), (1, 4), (2, 5)]:
        pairs[i, j] = pairs[j, i] = True
    assert coordination.chance(pairs) == 1 / 5  # one partner among five others
    hub = np.zeros((4, 4), dtype=bool)
    hub[0, 1:] = hub[1:, 0] = True
    assert np.isclose(coordination.chance(hub), (3 / 3 + 3 * (1 / 3)) / 4)
    assert coordination.precision([[3], [4], [0], [], [], []], pairs) == 2 / 3  # 0-3 and 1-4 are in G, 2-0 is not


def hand_made_run(path, overrides, seed, returns, selection=None):
    """A run directory as the framework writes one, with the given returns (evaluations at steps 100,
    200, ...) and first selection record: what the figure reads, with answers known."""
    cfg = api.compose([*TINY, "env.dims=4", *overrides, f"seed={seed}"])
    cfg.out_dir, cfg.total_steps = str(path), 100 * len(returns)  # finished: its last evaluation is its last step
    path.mkdir(parents=True)
    (path / "config.yaml").write_text(OmegaConf.to_yaml(cfg, resolve=True))
    (path / "checkpoint.pt").write_bytes(b"")  # present, as in a finished run; never read here
    write_metrics(path / "metrics.csv", [{c: 0.0 for c in METRIC_COLUMNS} | {"step": 100 * (i + 1),
                                                                            "eval_return_mean": r}
                                         for i, r in enumerate(returns)])
    if selection is not None:
        (path / "conditioning.jsonl").write_text(json.dumps(selection) + "\n")


def test_the_printed_tables_hold_each_arm_s_returns_and_recovery_from_hand_made_runs(tmp_path, capsys):
    cfg = api.compose([*TINY, "env.dims=4"])
    graph = np.array(api.env_spec(cfg).coupling)
    partner = [int(np.flatnonzero(row)[0]) for row in graph]  # pairs: one partner each
    stranger = [next(j for j in range(4) if j not in (i, partner[i])) for i in range(4)]
    right, half = [[p] for p in partner], [[partner[0]], [partner[1]], [stranger[2]], [stranger[3]]]
    wrong = [[s] for s in stranger]
    influence = np.eye(4).tolist()
    adaptive = ["strategy=adaptive", "strategy.measure=interaction", "k=1"]
    settled = [*adaptive, "strategy.select_when=settled", "strategy.check_every=20", "strategy.select_by=140"]
    runs = tmp_path / "runs"
    hand_made_run(runs / "empty0", ["strategy=empty"], 0, [3.0, 10.0])
    hand_made_run(runs / "empty1", ["strategy=empty"], 1, [5.0, 14.0])
    hand_made_run(runs / "coupling0", ["strategy=coupling"], 0, [40.0])
    hand_made_run(runs / "adaptive0", adaptive, 0, [1.0, 20.0], {"step": 100, "measure": "interaction", "k": 1,
                  "influence": influence, "sets": right, "precision": 1.0, "recall": 1.0})
    hand_made_run(runs / "adaptive1", adaptive, 1, [2.0, 30.0], {"step": 100, "measure": "interaction", "k": 1,
                  "influence": influence, "sets": half, "precision": 0.5, "recall": 0.5})
    hand_made_run(runs / "settled0", settled, 0, [35.0], {
        "step": 100, "measure": "interaction", "k": 1, "influence": influence, "sets": half, "precision": 0.5,
        "recall": 0.5, "checks": [{"step": 60, "sets": wrong}, {"step": 80, "sets": half}, {"step": 100, "sets": half}]})
    assert coordination.main(["--runs", str(runs), "--out", str(tmp_path / "out")]) == 0
    printed = capsys.readouterr().out
    task = common.task_label("coord_pairs")
    # the final returns over seeds with the 95% t-interval: two seeds, t_{0.975,1} = 12.706, so
    # 25 +- 12.706 * 7.071 / sqrt(2) = 25 +- 63.5 and 12 +- 12.706 * 2.828 / sqrt(2) = 12 +- 25.4
    returns = (f"| strategy | {task} |\n|---|---|\n| coupling | 40.0 (n=1, under 3 seeds, no interval) |\n"
               "| adaptive (interaction) | 25.0 +- 63.5 (95% t, n=2, under 3 seeds: 20.0, 30.0) |\n"
               "| adaptive (interaction, settled) | 35.0 (n=1, under 3 seeds, no interval) |\n"
               "| empty | 12.0 +- 25.4 (95% t, n=2, under 3 seeds: 10.0, 14.0) |")
    # precision 100 and 50 %: 75 +- 12.706 * 35.36 / sqrt(2) = 75 +- 318
    recovery = (f"| strategy | {task} |\n|---|---|\n"
                "| adaptive (interaction) | 75 +- 318 (95% t, n=2, under 3 seeds: 100, 50) % at steps 100, 100 |\n"
                "| adaptive (interaction, settled) | 50 (n=1, under 3 seeds, no interval) % at steps 100 |\n"
                "| uniformly drawn sets | 33% |")  # one partner among three others
    assert f"### final return\n\n{returns}\n\n### chosen members in G_i at the selection\n\n{recovery}\n" in printed
    checks = pd.read_csv(tmp_path / "out" / "coordination_checks.csv")
    assert checks[["step", "precision", "selected"]].values.tolist() == [[60, 0.0, False], [80, 0.5, False],
                                                                         [100, 0.5, True]]
    table = pd.read_csv(tmp_path / "out" / "coordination.csv").set_index(["strategy", "seed"])
    assert table.loc[("adaptive (interaction)", 1), ["final_return", "selection_step", "selection_precision"]].tolist() \
        == [30.0, 100.0, 0.5]


def test_the_settled_rule_is_replayed_at_each_margin_on_a_noting_run_s_checks(tmp_path, capsys):
    cfg = api.compose([*TINY, "env.dims=4"])
    graph = np.array(api.env_spec(cfg).coupling)
    partner = [int(np.flatnonzero(row)[0]) for row in graph]
    stranger = [next(j for j in range(4) if j not in (i, partner[i])) for i in range(4)]
    right, wrong = [[p] for p in partner], [[s] for s in stranger]
    noting = ["strategy=adaptive", "strategy.measure=interaction", "k=1", "strategy.select_when=settled",
              "strategy.check_every=20", "strategy.select_by=180", "strategy.settle_checks=30"]
    # three tied checks on the wrong sets (margin 0), then three decided checks (0.4) on the right ones,
    # then the latest step
    margins, sets = [0.0, 0.0, 0.0, 0.4, 0.4, 0.4, 0.1], [wrong] * 3 + [right] * 3 + [right]
    checks = [{"step": 60 + 20 * t, "sets": s, "margin": m} for t, (s, m) in enumerate(zip(sets, margins))]
    runs = tmp_path / "runs"
    hand_made_run(runs / "noting0", noting, 0, [5.0], {"step": 180, "measure": "interaction", "k": 1,
                  "influence": np.eye(4).tolist(), "sets": right, "checks": checks})
    assert coordination.main(["--runs", str(runs), "--out", str(tmp_path / "out"), "--margins", "0", "0.3", "0.5"]) == 0
    replay = pd.read_csv(tmp_path / "out" / "coordination_settle.csv")
    assert replay[["margin", "step", "settled", "precision"]].values.tolist() == [
        [0.0, 100, True, 0.0],    # the exact-sets rule settles on the tie-break's wrong sets
        [0.3, 160, True, 1.0],    # the margin waits for the decided checks
        [0.5, 180, False, 1.0]]   # never decided enough: the latest step
    printed = capsys.readouterr().out
    assert "| 0.3 | 100% (100% at 160) |" in printed and "| 0.5 | 100% (100% at 180*) |" in printed

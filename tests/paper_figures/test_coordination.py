"""paper_figures/coordination.py: the figure and its table (returns, the selection's precision and
recall) from tiny runs on a coordination task."""
import numpy as np
import pandas as pd

from framework import api
from paper_figures import coordination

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

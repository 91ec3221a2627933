"""paper_figures/adaptive_sets.py: the overlap with the kinematic tree by hand, and the figure from tiny runs."""
import numpy as np
import pandas as pd
import pytest

from framework import api
from paper_figures import adaptive_sets

# a chain 0 - 1 - 2 - 3: distance |i - j|
CHAIN = np.abs(np.subtract.outer(np.arange(4), np.arange(4)))


def test_overlap_counts_members_among_the_k_nearest_in_the_tree():
    assert adaptive_sets.kinematic_overlap([[1], [0], [3], [2]], CHAIN, k=1) == 1.0
    assert adaptive_sets.kinematic_overlap([[3], [3], [0], [0]], CHAIN, k=1) == 0.0
    # k=1 for dimension 1: 0 and 2 tie at distance 1, both count; 3 does not
    assert adaptive_sets.kinematic_overlap([[1], [2], [1], [2]], CHAIN, k=1) == 1.0
    # k=2: row 0 keeps d <= 2 (1 yes, 3 no), row 1 d <= 1 (0, 2 yes), row 2 d <= 1 (0 no, 1 yes), row 3 d <= 2
    assert adaptive_sets.kinematic_overlap([[1, 3], [0, 2], [0, 1], [1, 2]], CHAIN, k=2) == pytest.approx(6 / 8)



def test_chance_overlap_is_the_share_of_others_within_the_kth_distance():
    # k=1: dimension 0 has one of three within distance 1, dimension 1 two of three (0 and 2 tie)
    assert adaptive_sets.chance_overlap(CHAIN, k=1) == pytest.approx((1 / 3 + 2 / 3 + 2 / 3 + 1 / 3) / 4)


TINY = ["algo=dac_ac", "env=cheetah_run", "env.action_repeat=8", "critic.backbone=torso_heads", "critic.ensemble=2",
        "critic.hidden=16", "actor.hidden=16", "batch_size=16", "total_steps=250", "warmup_steps=100",
        "eval_every=125", "eval_episodes=1", "progress=false", "threads=1"]


def test_the_figure_draws_returns_influence_and_tree_from_the_runs(tmp_path):
    for name, overrides in [("adaptive", ["strategy=adaptive", "k=1", "strategy.select_at=200"]),
                            ("weights", ["strategy=adaptive_weights", "k=2", "strategy.select_at=200"]),
                            ("knn", ["strategy=knn", "k=1"]), ("others", ["strategy=others"])]:
        api.run(api.compose([*TINY, *overrides]), out_dir=tmp_path / "runs" / name)
    assert adaptive_sets.main(["--runs", str(tmp_path / "runs"), "--out", str(tmp_path / "out")]) == 0
    table = pd.read_csv(tmp_path / "out" / "adaptive_sets.csv")
    assert set(table["strategy"]) == {"adaptive (sensitivity)", "adaptive (weights)", "knn", "others"}
    adaptive = table[table["strategy"].str.startswith("adaptive")]
    assert adaptive["overlap"].between(0, 1).all() and table[table["strategy"] == "knn"]["overlap"].isna().all()
    assert (tmp_path / "out" / "adaptive_sets.png").stat().st_size > 10_000

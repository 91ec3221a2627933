"""paper_figures/fig_resolution.py on hand-made runs: the arms named from env.bins, resolution.levels and
resolution.schedule, the level changes found where bins_active first takes each new value, and the figure's
table written."""
from __future__ import annotations

import pandas as pd
from omegaconf import OmegaConf

from framework.results import METRIC_COLUMNS, write_metrics
from paper_figures import fig_resolution


def fake_run(path, algo, bins, levels, seed, schedule="linear", grown=None, logged=(500, 1000, 1500, 2000)):
    """A run of 2000 steps: its config and metrics.csv at the `logged` steps; `grown`: bins_active at each
    step (default: 2, 3, 5, 9)."""
    path.mkdir(parents=True)
    config = {"algo": algo, "seed": seed, "total_steps": 2000,
              "env": {"suite": "dmc", "domain": "cheetah", "task": "run", "bins": bins, "action_repeat": 1,
                      "action_cost": 0.1},
              "resolution": {"levels": levels, "schedule": schedule}}
    OmegaConf.save(OmegaConf.create(config), path / "config.yaml")
    grown = grown or {500: 2, 1000: 3, 1500: 5, 2000: 9}
    rows = [{c: 0.0 for c in METRIC_COLUMNS} | {"step": step, "eval_return_mean": step / 100 + seed,
                                                 "bins_active": grown[step] if levels else bins,
                                                 "eval_action_abs": 0.5, "eval_action_change": 0.2}
            for step in logged]
    write_metrics(path / "metrics.csv", rows)


def test_figure_names_the_arms_and_marks_the_level_changes(tmp_path):
    runs = tmp_path / "runs"
    for algo in ("decqn", "dac_ac"):
        for bins, levels in ((3, None), (9, None), (9, [2, 3, 5, 9])):
            for seed in (0, 1):
                fake_run(runs / f"{algo}_{bins}_{bool(levels)}_{seed}", algo, bins, levels, seed)
    assert fig_resolution.main(["--runs", str(runs), "--out", str(tmp_path / "out")]) == 0
    table = pd.read_csv(tmp_path / "out" / "fig_resolution.csv")
    assert sorted(table["arm"].unique()) == ["fixed 3 bins", "fixed 9 bins", "grown 2-3-5-9"]
    assert len(table) == 2 * 3 * 2 * 4 and (tmp_path / "out" / "fig_resolution.png").stat().st_size > 0
    assert fig_resolution.level_changes(table) == {"cheetah_run": [("grown 2-3-5-9", 1000, 3), ("grown 2-3-5-9", 1500, 5),
                                                                   ("grown 2-3-5-9", 2000, 9)]}


def test_the_three_bin_starts_are_arms_of_their_own_and_only_linear_arms_mark_their_levels(tmp_path):
    runs = tmp_path / "runs"
    for seed in (0, 1):
        fake_run(runs / f"linear_{seed}", "decqn", 9, [3, 5, 9], seed, grown={500: 3, 1000: 3, 1500: 5, 2000: 9})
        # the adaptive schedule grows when each seed's returns stall: at its own steps
        fake_run(runs / f"adaptive_{seed}", "decqn", 9, [3, 5, 9], seed, schedule="adaptive",
                 grown={500: 3, 1000: 5 - 2 * seed, 1500: 9 - 4 * seed, 2000: 9})
        fake_run(runs / f"gqn_{seed}", "decqn", 9, [2, 3, 5, 9], seed)
    assert fig_resolution.main(["--runs", str(runs), "--out", str(tmp_path / "out")]) == 0
    table = pd.read_csv(tmp_path / "out" / "fig_resolution.csv")
    assert sorted(table["arm"].unique()) == ["grown 2-3-5-9", "grown 3-5-9", "grown 3-5-9 (adaptive)"]
    changes = fig_resolution.level_changes(table)["cheetah_run"]
    assert [c for c in changes if c[0] == "grown 3-5-9"] == [("grown 3-5-9", 1500, 5), ("grown 3-5-9", 2000, 9)]
    assert {arm for arm, _, _ in changes} == {"grown 2-3-5-9", "grown 3-5-9"}


def test_scores_average_each_runs_last_evaluations_then_the_seeds(tmp_path, capsys):
    runs = tmp_path / "runs"
    for seed in (0, 1):
        fake_run(runs / f"grown_{seed}", "dac_ac", 9, [2, 3, 5, 9], seed)
        fake_run(runs / f"fixed_{seed}", "decqn", 3, None, seed)
    fake_run(runs / "grown_2", "dac_ac", 9, [2, 3, 5, 9], 2, logged=(500, 1000))  # still running: no score yet
    table = fig_resolution.tidy([runs])
    last_two = fig_resolution.scores(table, last=2).set_index("arm")
    assert "left out of the final values: 1 unfinished run(s)" in capsys.readouterr().err
    # returns step / 100 + seed at 1500 and 2000: 17.5 and 18.5 over the last two, seeds in order
    # two seeds: sample std 0.71, the 95% t-interval's half-width 12.71 * 0.71 / sqrt(2) = 6.4
    assert last_two.loc["grown 2-3-5-9", "score"] == "18.0 +- 6.4 (95% t, n=2, under 3 seeds: 17.5, 18.5)"
    assert last_two.loc["fixed 3 bins", ["algorithm", "mean |a|", "mean |a_t - a_(t-1)|"]].tolist() == [
        "DecQN_N", "0.500 +- 0.000 (95% t, n=2, under 3 seeds)", "0.200 +- 0.000 (95% t, n=2, under 3 seeds)"]
    assert fig_resolution.main(["--runs", str(runs), "--out", str(tmp_path / "out")]) == 0
    out = capsys.readouterr().out
    assert "| cheetah_run | DAC-AC | grown 2-3-5-9 | 13.0 +- 6.4 (95% t, n=2, under 3 seeds: 12.5, 13.5) |" in out
    assert "Cells: mean +- the half-width of the 95% t-interval" in out

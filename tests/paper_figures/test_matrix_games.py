"""paper_figures/matrix_games.py: the records a callback takes after each evaluation, the table built
from them (hand-checked on made-up records), and the script end to end on a tiny setting."""
import numpy as np
import pandas as pd
import pytest

from paper_figures import common, matrix_games

P_COLUMNS = [f"p_{r}{c}" for r, c in matrix_games.CELLS]


def test_the_table_counts_seeds_optima_and_changes_by_hand():
    # seed 0: cells 1, 3, 1, 3 (steps 100..400), ends at an optimum; seed 1: 0, 0, 4, 0, ends elsewhere
    records = pd.DataFrame({"game": "game_xor", "preset": "DAC-AC (sample)", "seed": [0] * 4 + [1] * 4,
                            "step": [100, 200, 300, 400] * 2, "cell": [1, 3, 1, 3, 0, 0, 4, 0],
                            "at_optimum": [True] * 4 + [False] * 4,
                            "p_optimum": [0.5, 0.6, 0.7, 0.9, 0.1, 0.1, 0.2, 0.3]})
    table = matrix_games.table(records, ["DAC-AC (sample)", "DecQN_N"], ["game_xor"])
    assert table.columns.tolist() == ["game", "preset", "seeds", "at_optimum", "changes_second_half", "p_optimum_final"]
    assert len(table) == 1  # a preset without runs has no row
    row = table.iloc[0]
    assert row["seeds"] == 2 and row["at_optimum"] == 0.5
    # second half: steps 300 and 400; seed 0 changes 1 -> 3 once, seed 1 changes 4 -> 0 once
    assert row["changes_second_half"] == 1.0
    assert row["p_optimum_final"] == pytest.approx((0.9 + 0.3) / 2)


def test_tiny_runs_write_the_table_and_records_that_agree(tmp_path):
    out = tmp_path / "out"
    assert matrix_games.main(["--seeds", "1", "--steps", "160", "--eval-every", "40", "--games", "game_penalty",
                              "--out", str(out)]) == 0
    records = pd.read_csv(out / "matrix_games.csv")
    table = pd.read_csv(out / "matrix_games_table.csv")
    assert table["preset"].tolist() == list(matrix_games.PRESETS) and (table["seeds"] == 1).all()
    assert sorted(set(records["step"])) == [40, 80, 120, 160]
    penalty = np.array([[10, 0, -100], [0, 2, 0], [-100, 0, 10]])
    for preset, run in records.groupby("preset"):
        final = run.sort_values("step").iloc[-1]
        # the greedy cell's payoff is the optimum exactly where the evaluation's return said so
        assert bool(final["at_optimum"]) == (penalty.flat[int(final["cell"])] == 10)
        assert table.set_index("preset").loc[preset, "at_optimum"] == float(final["at_optimum"])
        if preset in ("DecQN_N", "DCG"):  # no actor
            assert run[P_COLUMNS + ["p_optimum"]].isna().all().all()
        else:
            assert run[P_COLUMNS].sum(axis=1).to_numpy() == pytest.approx(1.0, abs=1e-5)
            assert run["p_optimum"].to_numpy() == pytest.approx((run["p_00"] + run["p_22"]).to_numpy())
    assert (out / "matrix_games.png").stat().st_size > 10_000


def test_bad_options_are_one_line():
    with pytest.raises(common.FigureError, match="--seeds must be an integer >= 1"):
        matrix_games.main(["--seeds", "0"])


def test_a_subset_of_presets_runs_those_only_and_an_unknown_label_is_refused(tmp_path):
    out = tmp_path / "out"
    assert matrix_games.main(["--seeds", "1", "--steps", "40", "--eval-every", "40", "--games", "game_xor",
                              "--presets", "DCG", "--out", str(out)]) == 0
    assert pd.read_csv(out / "matrix_games_table.csv")["preset"].tolist() == ["DCG"]
    with pytest.raises(common.FigureError, match="--presets: unknown 'DCQ'"):
        matrix_games.main(["--presets", "DCQ", "--out", str(out)])

"""The update-ratio figure's three readings, on hand-made curves whose answers are known."""
import pandas as pd
import pytest

from paper_figures import update_ratio


def curves(rows):
    """A frame as update_ratio.load returns it, from (algorithm, ratio, seed, env_steps, return, critic_greedy)."""
    frame = pd.DataFrame(rows, columns=["algorithm", "updates_per_step", "seed", "env_steps", "return",
                                        "eval_return_critic_greedy"]).assign(warmup_steps=5000)
    frame["env.action_repeat"] = 1
    return frame.assign(task="Cheetah-Run", ratio=frame["updates_per_step"].map(update_ratio.ratio_label),
                        updates=update_ratio.updates_made(frame),
                        lag=frame["eval_return_critic_greedy"] - frame["return"],
                        run=frame["algorithm"] + frame["updates_per_step"].map(str) + frame["seed"].map(str))


FRAME = curves([
    ("DAC-AC", 1.0, 0, 20000, 10.0, 30.0), ("DAC-AC", 1.0, 0, 30000, 20.0, 25.0),
    ("DAC-AC", 1.0, 1, 20000, 30.0, 40.0), ("DAC-AC", 1.0, 1, 30000, 40.0, 40.0),
    ("DAC-AC", 0.125, 0, 180000, 5.0, 50.0), ("DAC-AC", 0.125, 0, 200000, 7.0, 60.0),
    ("DecQN_N", 1.0, 0, 20000, 50.0, float("nan")), ("DecQN_N", 1.0, 0, 30000, 60.0, float("nan")),
])


def test_ratio_labels_read_as_the_tables_print_them():
    assert [update_ratio.ratio_label(r) for r in (1.0, 0.125, 0.25)] == ["1", "1/8", "1/4"]
    assert update_ratio.ratio_legend("1/8") == "1 update per 8 steps"


def test_updates_count_agent_steps_from_the_warm_ups_last_step():
    frame = pd.DataFrame({"env_steps": [8000, 20000, 20000, 7992, 0], "env.action_repeat": [8, 8, 1, 8, 8],
                          "warmup_steps": [1000, 1000, 5000, 1000, 1000], "updates_per_step": [1.0, 0.125, 0.125, 1, 1]})
    # 8000 env steps at repeat 8 are 1000 agent steps: the warm-up's last, one update; 20000 at 8 are
    # 2500: 1501 steps with updates, at 1/8 187.625 -> 187; at repeat 1, 15001 steps -> 1875.125 -> 1875;
    # 7992 at 8 (999 agent steps) and 0 are still warming up.
    assert update_ratio.updates_made(frame).tolist() == [1, 187, 1875, 0, 0]


def test_at_equal_steps_takes_each_seed_at_that_step_and_dashes_a_step_no_run_reached():
    table = update_ratio.at_steps(FRAME, (20000, 50000)).set_index(["algorithm", "ratio"])
    # 10 and 30: sample std 14.1, the 95% t-interval's half-width 12.71 * 14.1 / sqrt(2) = 127.1
    assert table.loc[("DAC-AC", "1"), "20k"] == "20.0 +- 127.1 (95% t, n=2, under 3 seeds: 10.0, 30.0)"
    assert table.loc[("DAC-AC", "1"), "50k"] == "-"
    assert table.loc[("DecQN_N", "1"), "20k"] == "50.0 (n=1, under 3 seeds, no interval)"
    std = update_ratio.at_steps(FRAME, (20000,), kind="std").set_index(["algorithm", "ratio"])
    assert std.loc[("DAC-AC", "1"), "20k"] == "20.0 +- 14.1 (std, n=2, under 3 seeds: 10.0, 30.0)"


def test_at_equal_updates_takes_the_evaluation_nearest_the_count():
    # Ratio 1 reaches 25001 updates at 30k steps; ratio 1/8 makes 24375 by 200k, its nearest evaluation.
    table = update_ratio.at_updates(FRAME, 25000).set_index(["algorithm", "ratio"])
    assert table.loc[("DAC-AC", "1"), ["env steps", "updates", "return"]].tolist() == \
        ["30k", "25001", "30.0 +- 127.1 (95% t, n=2, under 3 seeds: 20.0, 40.0)"]
    assert table.loc[("DAC-AC", "1/8"), ["env steps", "updates", "return", "critic greedy"]].tolist() == \
        ["200k", "24375", "7.0 (n=1, under 3 seeds, no interval)", "60.0 (n=1, under 3 seeds, no interval)"]
    assert table.loc[("DecQN_N", "1"), "critic greedy"] == "-"


def test_the_lag_table_is_critic_greedy_minus_return_for_runs_with_an_actor_only():
    table = update_ratio.lag_table(FRAME).set_index(["algorithm", "ratio"])
    assert "DecQN_N" not in table.index.get_level_values(0)
    # lags 20 and 10 at 15001 updates: sample std 7.07, half-width 12.71 * 7.07 / sqrt(2) = 63.5
    assert table.loc[("DAC-AC", "1"), "15k upd"] == "15.0 +- 63.5 (95% t, n=2, under 3 seeds)"
    assert table.loc[("DAC-AC", "1"), "25k upd"] == "2.5 +- 31.8 (95% t, n=2, under 3 seeds)"
    assert table.loc[("DAC-AC", "1/8"), "24k upd"] == "53.0 (n=1, under 3 seeds, no interval)"  # 60 - 7, one seed
    assert table.loc[("DAC-AC", "1"), "24k upd"] == "-"
    assert list(table.columns) == ["task", "15k upd", "22k upd", "24k upd", "25k upd"]  # in update order, whichever ratio has them


@pytest.mark.parametrize("scale", ["smoke", "paper"])
def test_both_ratios_reach_about_the_update_count_their_table_reads(scale):
    """Each ratio's budget ends at or beyond the equal-updates point (within one evaluation's updates)."""
    for ratio, budget in update_ratio.RATIOS[scale].items():
        keys = dict(o.split("=") for o in budget + update_ratio.COMMON[scale])
        end = pd.DataFrame({"env_steps": [int(keys["total_steps"])], "env.action_repeat": [1],
                            "warmup_steps": [int(keys["warmup_steps"])], "updates_per_step": [ratio]})
        final = update_ratio.updates_made(end).item()
        step_updates = int(keys["eval_every"]) * ratio
        assert final >= update_ratio.AT_UPDATES[scale] - step_updates / 2, (scale, ratio, final)

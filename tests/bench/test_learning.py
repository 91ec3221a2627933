"""framework.bench.learning: the learning table from hand-made run directories with known scores."""
import json

import pandas as pd
import pytest
from omegaconf import OmegaConf

from framework.bench import learning
from framework.results import METRIC_COLUMNS, write_metrics
from tests.helpers import make_cfg


def fake_run(path, algo, seed, returns, critic_greedy=None, train_rows=(), env="cartpole_swingup", **keys):
    cfg = make_cfg(f"algo={algo}", f"env={env}", f"seed={seed}", *[f"{k}={v}" for k, v in keys.items()])
    cfg.out_dir = str(path)
    path.mkdir(parents=True)
    (path / "config.yaml").write_text(OmegaConf.to_yaml(cfg, resolve=True))
    rows = [{c: 0.0 for c in METRIC_COLUMNS} | {"step": 1000 * (i + 1), "eval_return_mean": r,
                                               "eval_return_critic_greedy": (critic_greedy or returns)[i],
                                               "wall_s": 60.0 * (i + 1)} for i, r in enumerate(returns)]
    write_metrics(path / "metrics.csv", rows)
    (path / "train.jsonl").write_text("".join(json.dumps(r) + "\n" for r in train_rows))


def rows_of(out):
    """The Markdown table's lines (the note under it left out)."""
    return [line for line in out.splitlines() if line.startswith("|")]


def test_scores_are_the_mean_of_the_last_evaluations_then_their_interval_over_seeds(tmp_path, capsys):
    fake_run(tmp_path / "a0", "decqn", 0, [0, 10, 20, 30, 40])         # last four: 25
    fake_run(tmp_path / "a1", "decqn", 1, [0, 20, 30, 40, 50])         # 35
    fake_run(tmp_path / "b0", "dac_ac", 0, [0, 1, 2, 3, 4], critic_greedy=[9, 9, 9, 9, 9],
             train_rows=[{"step": 1, "actor_entropy": 1.0, "actor_agreement": 0.1},
                         {"step": 2, "actor_entropy": 0.25, "actor_agreement": 0.75}])  # the last row counts
    fake_run(tmp_path / "c0", "dac_ac", 0, [5, 5, 5, 5, 5], **{"actor.behaviour": "greedy"})
    learning.main([str(tmp_path)])
    lines = rows_of(capsys.readouterr().out)
    header = [c.strip() for c in lines[0].strip("|").split("|")]
    rows = [dict(zip(header, (c.strip() for c in line.strip("|").split("|")))) for line in lines[2:]]
    by_config = {(r["algo"], r["actor.behaviour"]): r for r in rows}
    assert set(header) >= {"env", "algo", "actor.behaviour", "seeds", "return", "critic greedy", "per seed"}
    # 25 and 35: mean 30, sample std 7.07, so the 95% t-interval is 30 +- 12.71 * 7.07 / sqrt(2) = 30 +- 63.5
    assert by_config[("decqn", "sample")]["return"] == "30.0 +- 63.5 (95% t, n=2, under 3 seeds)"
    assert by_config[("decqn", "sample")]["seeds"] == "2"
    assert by_config[("decqn", "sample")]["per seed"] == "25.0, 35.0"
    assert by_config[("dac_ac", "sample")]["return"] == "2.5 (n=1, under 3 seeds, no interval)"
    assert by_config[("dac_ac", "sample")]["critic greedy"] == "9.0 (n=1, under 3 seeds, no interval)"
    assert by_config[("dac_ac", "sample")]["actor entropy (end)"] == "0.25 (n=1, under 3 seeds, no interval)"
    assert by_config[("dac_ac", "sample")]["agreement (end)"] == "0.75 (n=1, under 3 seeds, no interval)"
    assert by_config[("decqn", "sample")]["actor entropy (end)"] == "-"  # no actor: nothing logged
    assert by_config[("dac_ac", "greedy")]["return"] == "5.0 (n=1, under 3 seeds, no interval)"
    assert by_config[("decqn", "sample")]["wall min/run"] == "5.0" and rows[0]["env"] == "cartpole_swingup"


def test_no_runs_is_one_line_and_exit_2(tmp_path, capsys):
    with pytest.raises(SystemExit) as info:
        learning.main([str(tmp_path)])
    assert info.value.code == 2 and "no metrics.csv" in capsys.readouterr().err


def test_a_run_that_predates_a_key_reads_as_its_default(tmp_path, capsys):
    fake_run(tmp_path / "old", "dac_ac", 0, [1, 1, 1, 1])
    fake_run(tmp_path / "new", "dac_ac", 0, [3, 3, 3, 3], **{"actor.behaviour": "greedy"})
    config = OmegaConf.load(tmp_path / "old" / "config.yaml")
    del config.actor["behaviour"]  # written before the key existed: it ran with the default, sample
    (tmp_path / "old" / "config.yaml").write_text(OmegaConf.to_yaml(config))
    learning.main([str(tmp_path)])
    rows = rows_of(capsys.readouterr().out)[2:]
    assert len(rows) == 2 and any("| sample |" in r and "1.0 (n=1" in r for r in rows)
    assert any("| greedy |" in r and "3.0 (n=1" in r for r in rows)


def test_head_width_splits_only_torso_heads_runs(tmp_path, capsys):
    fake_run(tmp_path / "d0", "decqn", 0, [10, 10, 10, 10], **{"critic.head_hidden": 16})  # DecQN never reads it
    fake_run(tmp_path / "d1", "decqn", 1, [20, 20, 20, 20])
    fake_run(tmp_path / "t0", "dac_ac", 0, [1, 1, 1, 1], **{"critic.backbone": "torso_heads", "critic.head_hidden": 16})
    fake_run(tmp_path / "t1", "dac_ac", 0, [3, 3, 3, 3], **{"critic.backbone": "torso_heads"})
    learning.main([str(tmp_path)])
    lines = rows_of(capsys.readouterr().out)
    header = [c.strip() for c in lines[0].strip("|").split("|")]
    rows = [dict(zip(header, (c.strip() for c in line.strip("|").split("|")))) for line in lines[2:]]
    by_config = {(r["algo"], r["critic.head_hidden"]): (r["seeds"], r["return"]) for r in rows}
    assert by_config == {("decqn", "-"): ("2", "15.0 +- 63.5 (95% t, n=2, under 3 seeds)"),
                         ("dac_ac", "16"): ("1", "1.0 (n=1, under 3 seeds, no interval)"),
                         ("dac_ac", "auto"): ("1", "3.0 (n=1, under 3 seeds, no interval)")}


def test_grid_puts_envs_in_rows_and_a_keys_values_in_columns(tmp_path, capsys):
    fake_run(tmp_path / "a0", "decqn", 0, [10, 10, 10, 10])
    fake_run(tmp_path / "a1", "decqn", 1, [20, 20, 20, 20])
    fake_run(tmp_path / "b0", "dac_ac", 0, [4, 4, 4, 4])
    learning.main([str(tmp_path), "--grid", "algo"])
    lines = rows_of(capsys.readouterr().out)
    assert lines[0] == "| env | dac_ac | decqn |"
    assert lines[2] == ("| cartpole_swingup | 4.0 (n=1, under 3 seeds, no interval) | "
                        "15.0 +- 63.5 (95% t, n=2, under 3 seeds) |")
    with pytest.raises(SystemExit) as info:
        learning.main([str(tmp_path), "--grid", "nope"])
    assert info.value.code == 2 and "--grid nope" in capsys.readouterr().err


def test_a_pipe_in_a_value_is_escaped_so_the_table_keeps_its_columns(tmp_path, capsys):
    fake_run(tmp_path / "a0", "decqn", 0, [10, 10, 10, 10], **{"wandb.group": "a|b"})
    fake_run(tmp_path / "b0", "decqn", 0, [20, 20, 20, 20], **{"wandb.group": "c"})
    learning.main([str(tmp_path), "--grid", "wandb.group"])
    lines = capsys.readouterr().out.splitlines()
    assert lines[0] == "| env | a\\|b | c |"
    assert lines[2].startswith("| cartpole_swingup | 10.0 (n=1") and lines[2].replace("\\|", "").count("|") == 4


def test_three_seeds_give_the_t_interval_and_spread_std_the_sample_std(tmp_path, capsys):
    for seed, score in enumerate((10, 20, 30)):
        fake_run(tmp_path / f"a{seed}", "decqn", seed, [score] * 4)
    learning.main([str(tmp_path), "--grid", "algo"])
    out = capsys.readouterr().out
    # mean 20, sample std 10: t_{0.975,2} = 4.303, so 20 +- 4.303 * 10 / sqrt(3) = 20 +- 24.8
    assert rows_of(out)[2] == "| cartpole_swingup | 20.0 +- 24.8 (95% t, n=3) |" and "95% t-interval" in out
    learning.main([str(tmp_path), "--grid", "algo", "--spread", "std"])
    assert rows_of(capsys.readouterr().out)[2] == "| cartpole_swingup | 20.0 +- 10.0 (std, n=3) |"


def table_rows(out):
    lines = rows_of(out)
    header = [c.strip() for c in lines[0].strip("|").split("|")]
    return [dict(zip(header, (c.strip() for c in line.strip("|").split("|")))) for line in lines[2:]]


def test_runs_that_differ_in_an_env_key_or_a_root_key_or_their_final_step_are_not_pooled(tmp_path, capsys):
    fake_run(tmp_path / "climbing", "decqn", 0, [11] * 4, env="game_climbing")
    fake_run(tmp_path / "penalty", "decqn", 0, [0] * 4, env="game_penalty")
    fake_run(tmp_path / "bins3", "decqn", 0, [1] * 4)
    fake_run(tmp_path / "bins11", "decqn", 0, [2] * 4, **{"env.bins": 11})
    fake_run(tmp_path / "gamma", "decqn", 0, [3] * 4, gamma=0.5)
    fake_run(tmp_path / "short", "decqn", 1, [4] * 2)  # stopped at its second evaluation
    learning.main([str(tmp_path)])
    rows = {(r["env"], r["env.bins"], r["gamma"], r["steps"]): r["return"] for r in table_rows(capsys.readouterr().out)}
    assert rows == {("game_climbing", "3", "0.99", "4000"): "11.0 (n=1, under 3 seeds, no interval)",
                    ("game_penalty", "3", "0.99", "4000"): "0.0 (n=1, under 3 seeds, no interval)",
                    ("cartpole_swingup", "3", "0.99", "4000"): "1.0 (n=1, under 3 seeds, no interval)",
                    ("cartpole_swingup", "11", "0.99", "4000"): "2.0 (n=1, under 3 seeds, no interval)",
                    ("cartpole_swingup", "3", "0.5", "4000"): "3.0 (n=1, under 3 seeds, no interval)",
                    ("cartpole_swingup", "3", "0.99", "2000"): "4.0 (n=1, under 3 seeds, no interval)"}


def test_a_grid_splits_its_rows_by_a_key_that_varies_within_a_column(tmp_path, capsys):
    fake_run(tmp_path / "a3", "decqn", 0, [10] * 4)
    fake_run(tmp_path / "a11", "decqn", 0, [20] * 4, **{"env.bins": 11})
    fake_run(tmp_path / "b3", "dac_ac", 0, [4] * 4)
    learning.main([str(tmp_path), "--grid", "algo"])
    lines = rows_of(capsys.readouterr().out)
    assert lines[0] == "| env | env.bins | dac_ac | decqn |"  # not the presets' own keys (actor.rule, ...)
    assert lines[2:] == ["| cartpole_swingup | 11 | - | 20.0 (n=1, under 3 seeds, no interval) |",
                         "| cartpole_swingup | 3 | 4.0 (n=1, under 3 seeds, no interval) | "
                         "10.0 (n=1, under 3 seeds, no interval) |"]


def test_a_run_found_twice_counts_once_and_a_torn_log_line_is_not_its_last_row(tmp_path, capsys):
    fake_run(tmp_path / "a0", "dac_ac", 0, [100, 200], train_rows=[{"step": 1, "actor_entropy": 0.5}])
    with open(tmp_path / "a0" / "train.jsonl", "a") as log:
        log.write('{"step": 2, "actor_ent')  # killed mid-line
    learning.main([str(tmp_path), str(tmp_path / "a0"), "--last", "2"])
    (row,) = table_rows(capsys.readouterr().out)
    assert row["seeds"] == "1" and row["return"] == "150.0 (n=1, under 3 seeds, no interval)"
    assert row["actor entropy (end)"] == "0.50 (n=1, under 3 seeds, no interval)"

"""The shared launching and checking of the figure scripts: skip finished runs, resume unfinished
ones, start missing ones, refuse bad jobs and bad --runs directories before any work."""
from pathlib import Path

import pandas as pd
import pytest

from framework import api
from framework.errors import ConfigError
from paper_figures import common
from tests.paper_figures.runs import tiny_job
from tests.helpers import ROOT, assert_one_line_error, run_module


def steps(run_dir):
    return pd.read_csv(run_dir / "metrics.csv")["step"].tolist()


def test_missing_runs_start_finished_ones_are_skipped_unfinished_ones_resume(tmp_path, capsys):
    short = tiny_job(tmp_path, "a", "algo=decqn", "total_steps=125")
    common.ensure_runs([short])
    assert steps(short.run_dir) == [125]
    full = tiny_job(tmp_path, "a", "algo=decqn")  # the same run asked for to 250 steps: resumed, not restarted
    other = tiny_job(tmp_path, "b", "algo=decqn", "seed=1")
    capsys.readouterr()
    common.ensure_runs([full, other])
    log = capsys.readouterr().err
    assert f"{full.run_dir}: unfinished" in log and f"{other.run_dir}: missing" in log
    assert steps(full.run_dir) == [125, 250] and steps(other.run_dir) == [125, 250]
    before = (full.run_dir / "metrics.csv").read_text()
    common.ensure_runs([full, other])
    log = capsys.readouterr().err
    assert log.count(": finished") == 2 and "run directory" not in log
    assert (full.run_dir / "metrics.csv").read_text() == before


def test_a_run_killed_before_its_first_checkpoint_is_started_again(tmp_path):
    job = tiny_job(tmp_path, "a", "algo=decqn")
    job.run_dir.mkdir()
    (job.run_dir / "config.yaml").write_text("algo: decqn\n")  # what a run writes first
    common.ensure_runs([job])
    assert steps(job.run_dir) == [125, 250]


def test_final_values_leave_out_a_run_short_of_its_total_steps(tmp_path, capsys):
    done, killed = tiny_job(tmp_path, "done", "algo=decqn"), tiny_job(tmp_path, "killed", "algo=decqn", "seed=1")
    common.ensure_runs([done, killed])
    config = killed.run_dir / "config.yaml"  # a run killed at step 250 of 500 leaves this behind
    config.write_text(config.read_text().replace("total_steps: 250", "total_steps: 500"))
    frame = common.load_curves([tmp_path])
    assert frame.groupby("run")["finished"].all().to_dict() == {str(done.run_dir.absolute()): True,
                                                                 str(killed.run_dir.absolute()): False}
    capsys.readouterr()
    last = common.last_evaluations(frame)
    assert last[["run", "env_steps"]].values.tolist() == [[str(done.run_dir.absolute()), 2000]]
    assert f"1 unfinished run(s) ({killed.run_dir.absolute()})" in capsys.readouterr().err


def test_a_run_made_with_another_config_is_refused(tmp_path):
    common.ensure_runs([tiny_job(tmp_path, "a", "algo=decqn", "total_steps=125")])
    with pytest.raises(ConfigError, match="critic.hidden=32.*asks for 64"):
        common.ensure_runs([tiny_job(tmp_path, "a", "algo=decqn", "critic.hidden=64")])


def test_every_job_is_checked_before_any_runs(tmp_path):
    jobs = [tiny_job(tmp_path, "a", "algo=decqn"), tiny_job(tmp_path, "b", "algo=nope")]
    with pytest.raises(ConfigError, match="nope"):
        common.ensure_runs(jobs)
    assert not (tmp_path / "a").exists()


def test_launcher_input_is_one_line_before_any_run(tmp_path):
    job = [tiny_job(tmp_path, "a", "algo=decqn")]
    with pytest.raises(ConfigError, match="--launcher must be one of local, slurm, got submitit_slurm"):
        common.ensure_runs(job, common.Launcher("submitit_slurm"))
    with pytest.raises(ConfigError, match="--partition and --sbatch are for --launcher slurm"):
        common.ensure_runs(job, common.Launcher("local", partition="gpu"))
    assert not (tmp_path / "a").exists()


def test_sbatch_options_come_from_one_string():
    args = common.parser("test").parse_args(["--launcher", "slurm", "--partition", "gpu",
                                             "--sbatch=--time=1-00:00:00 --gres=gpu:1"])
    launcher = common.Launcher.from_args(args)
    assert launcher.options() == ["--partition=gpu", "--time=1-00:00:00", "--gres=gpu:1"]


def test_runs_dir_must_exist_and_hold_runs(tmp_path):
    with pytest.raises(common.FigureError, match="no such directory"):
        common.check_runs_dir(tmp_path / "nowhere")
    (tmp_path / "foreign").mkdir()
    (tmp_path / "foreign" / "metrics.csv").write_text("step\n1\n")  # no config.yaml: not a run directory
    with pytest.raises(common.FigureError, match="holds no run directories"):
        common.check_runs_dir(tmp_path / "foreign")


def test_runs_errors_are_one_line_with_exit_code_2(tmp_path):
    result = run_module("paper_figures.fig2_online", "--runs", str(tmp_path / "nowhere"))
    assert_one_line_error(result, "--runs", "no such directory")
    (tmp_path / "notes.txt").write_text("not a run")
    result = run_module("paper_figures.fig2_online", "--runs", str(tmp_path))
    assert_one_line_error(result, "holds no run directories")


@pytest.mark.parametrize("script", ["fig2_online", "fig3_layer_norm", "fig4_context_size", "fig5_walker_run",
                                    "fig6_actor_freq", "aggregate"])
def test_every_script_checks_its_runs_dir(tmp_path, script):
    import importlib

    main = importlib.import_module(f"paper_figures.{script}").main
    with pytest.raises(common.FigureError, match="no such directory"):
        main(["--runs", str(tmp_path / "nowhere"), "--out", str(tmp_path)])
    with pytest.raises(common.FigureError, match="holds no run directories"):
        main(["--runs", str(tmp_path), "--out", str(tmp_path)])


def test_task_labels_match_the_papers_panel_titles():
    assert common.task_label("cheetah_run") == "Cheetah-Run"
    assert common.task_label("ball_in_cup_catch") == "Ball-In-Cup-Catch"
    assert common.task_label("Pendulum-v1") == "Pendulum-v1"


def test_markdown_is_the_framework_s_renderer_and_says_so_where_no_run_was_found():
    table = pd.DataFrame({"mean |a|": ["0.1 +- 0.0"], "arm": ["fixed 3 bins"]})
    assert common.markdown(table) == api.markdown_table(table) == \
        "| mean \\|a\\| | arm |\n|---|---|\n| 0.1 +- 0.0 | fixed 3 bins |"
    assert common.markdown(table.iloc[:0]) == "(no runs)"


@pytest.mark.parametrize("spread, low, high", [("ci", 4 - 4.302653 * 2 / 3 ** 0.5, 4 + 4.302653 * 2 / 3 ** 0.5),
                                               ("std", 2.0, 6.0)])
def test_curve_bands_are_the_t_interval_by_default_and_std_on_request(spread, low, high):
    # three seeds at one step: 2, 4, 6, mean 4 and sample std 2; the band is 4 +- t_{0.975,2} * 2 / sqrt(3)
    # (the tables' interval) by default, 4 +- 2 with --spread std
    frame = pd.DataFrame({"task": "T", "algorithm": "DecQN_N", "seed": [0, 1, 2] * 2, "env_steps": [1] * 3 + [2] * 3,
                          "return": [2.0, 4.0, 6.0] * 2})
    grid = common.curve_grid(frame, y="return", hue="algorithm", hue_order=["DecQN_N"],
                             palette=common.algorithm_palette(), col_order=["T"], spread=spread)
    band = grid.axes.flat[0].collections[0].get_paths()[0].vertices[:, 1]
    assert band.min() == pytest.approx(low, rel=1e-6) and band.max() == pytest.approx(high, rel=1e-6)


def test_the_figure_scripts_take_spread():
    assert common.parser("x").parse_args([]).spread == "ci"
    assert common.parser("x").parse_args(["--spread", "std"]).spread == "std"


def test_paper_scales_use_the_papers_seeds():
    # REFERENCES.md: figures 2 (and 5, its Walker-Run panel), 3 and 6 over 5 seeds, figure 4 over 3
    from omegaconf import OmegaConf

    assert common.SEEDS["paper"] == 5
    studies = {name: OmegaConf.load(Path(ROOT) / "ablations" / "conf" / "study" / f"{name}.yaml")
               for name in ("layer_norm", "actor_freq", "context_size")}
    assert {name: study.seeds for name, study in studies.items()} == {"layer_norm": 5, "actor_freq": 5,
                                                                    "context_size": 3}
    assert all("seeds" not in study.scales.paper for study in studies.values())  # the paper scale keeps them

"""Every bad input stops before training with one line naming the key, a non-zero exit, no traceback."""
import os
import subprocess
import sys

import pytest

from framework import cli
from framework.cli import check_command_line, main
from framework.errors import ConfigError
from tests.helpers import ROOT, assert_one_line_error, run_cli

@pytest.mark.parametrize("args, key", [
    (["algo=nope"], "algo"),
    (["env=nope_task"], "env"),
    (["strategy=nope"], "strategy"),
    (["critc.lr=0.1"], "critc.lr"),
    (["total_steps=-5"], "total_steps"),
    (["batch_size=0"], "batch_size"),
    (["critic.ensemble=0"], "critic.ensemble"),
    (["critic.loss_mode=sum"], "critic.loss_mode"),
    (["gamma=1.5"], "gamma"),
    (["device=tpu"], "device"),
    (["extra_losses=[nope]"], "extra loss"),
    (["strategy=knn", "k=-1"], "k must be"),
    (["threads=0"], "threads"),
    (["actor.hidden=0"], "actor.hidden"),
    (["precision=fp16"], "precision"),
    (["compile=maybe"], "compile"),
    (["algo=td3", "precision=bf16", "precision_force=true"], "precision=bf16"),
    (["-m", "seed=0,-1"], "seed"),  # every point of a sweep is checked before the first runs
    (["critic.backbone=nope"], "critic.backbone must be one of auto"),  # was found only when the agent was built
    (["critic.head_hidden=0"], "critic.head_hidden must be a positive integer or auto, got 0"),
    (["critic.head_hidden=wide"], "critic.head_hidden must be a positive integer or auto, got 'wide'"),
    (["actor.gumbel_temperature=0"], "actor.gumbel_temperature"),
    (["actor.imitation_tau=-1"], "actor.imitation_tau"),
    (["actor.gumbel_q_scale=max"], "actor.gumbel_q_scale must be one of raw, mean_abs"),
    (["actor.best_response_rounds=-1"], "actor.best_response_rounds"),
    (["revalued.beta=-1"], "revalued.beta"),
    (["out_dir="], "out_dir must be a directory path or null"),
    (["hydra.run.dir="], "hydra.run.dir must be a directory path"),
    (["algo=decqn,dac_ac", "show_mask=true"], "algo=decqn,dac_ac is a sweep: add -m"),  # not two jobs without -m
])
def test_config_errors_name_the_key(args, key):
    with pytest.raises(ConfigError) as info:
        check_command_line(args)
    message = str(info.value)
    assert key in message and "\n" not in message


def test_hydras_flags_and_their_values_are_not_overrides():
    argv = ["strategy=knn", "--cfg", "job", "-m", "k=1,2", "--info", "plugins", "-p", "critic", "--info", "seed=3"]
    assert cli.override_args(argv) == ["strategy=knn", "k=1,2", "seed=3"]
    assert cli.expand_sweeps(argv) == [["strategy=knn", "k=1", "seed=3"], ["strategy=knn", "k=2", "seed=3"]]


def test_k_with_a_strategy_that_reads_no_k_is_a_warning_once_a_strategy(capsys):
    check_command_line(["algo=decqn", "k=5", "show_mask=true"])
    assert capsys.readouterr().err.splitlines() == ["warning: k=5 has no effect: strategy=empty reads no k "
                                                    "(the strategies that do: adaptive, kinematic, knn, random)"]
    check_command_line(["-m", "strategy=knn,empty,others", "k=2", "seed=0,1", "show_mask=true"])
    warnings = [line for line in capsys.readouterr().err.splitlines() if line.startswith("warning")]
    assert [w.split(":")[1] for w in warnings] == [" k=2 has no effect", " k=2 has no effect"]
    assert ["strategy=empty" in warnings[0], "strategy=others" in warnings[1]] == [True, True]
    check_command_line(["strategy=knn", "k=1", "show_mask=true"])  # knn reads k: nothing to say
    assert capsys.readouterr().err == ""


def test_misspelt_key_suggests_the_right_one():
    with pytest.raises(ConfigError, match="did you mean 'critic.lr'"):
        check_command_line(["critc.lr=0.1"])


def test_every_independent_problem_is_reported_at_once():
    with pytest.raises(ConfigError) as info:
        check_command_line(["strategy=adaptive", "strategy.measure=interactions"])
    assert info.value.problems == (
        "strategy=adaptive selects the k most influential dimensions: k=0 leaves nothing to select "
        "(give k >= 1, or strategy=empty)",
        "strategy.measure must be one of sensitivity, interaction, weights, got 'interactions'")
    with pytest.raises(ConfigError) as info:
        check_command_line(["total_steps=-1", "gamma=3", "critic.backbone=nope"])
    assert [p.split(" must")[0] for p in info.value.problems] == ["total_steps", "gamma", "critic.backbone"]
    with pytest.raises(ConfigError) as info:
        check_command_line(["critc.lr=0.1", "actr.lr=0.1"])
    assert info.value.problems == ("unknown key 'critc.lr'; did you mean 'critic.lr'?",
                                   "unknown key 'actr.lr'; did you mean 'actor.lr'?")
    with pytest.raises(ConfigError) as info:  # two jobs of a sweep with the same problem: said once
        check_command_line(["-m", "gamma=2,3", "total_steps=0"])
    assert info.value.problems == ("total_steps must be a positive integer, got 0",
                                   "gamma must be a number in (0.0, 1.0], got 2", "gamma must be a number in (0.0, 1.0], got 3")


def test_a_key_of_another_option_of_its_group_names_that_option():
    with pytest.raises(ConfigError) as info:
        check_command_line(["algo=decqn", "strategy.measure=interaction"])
    assert str(info.value) == ("strategy.measure is a key of strategy=adaptive or adaptive_weights, not of "
                               "strategy=empty (the one this command line composes): add strategy=adaptive")
    with pytest.raises(ConfigError, match="env.id is a key of env=gym, not of env=finger_spin"):
        check_command_line(["env.id=Hopper-v5"])


@pytest.mark.slow
def test_several_problems_are_a_line_each_and_exit_2(tmp_path):
    result = run_cli("strategy=adaptive", "strategy.measure=interactions", cwd=tmp_path)
    assert result.returncode == 2 and "Traceback" not in result.stderr
    assert [line.split(":")[0] for line in result.stderr.splitlines()] == ["error", "error"]
    assert list(tmp_path.iterdir()) == []


def test_unknown_group_option_lists_allowed():
    with pytest.raises(ConfigError, match="allowed: .*decqn.*revalued"):
        check_command_line(["algo=dqn"])


@pytest.mark.slow
def test_process_level_errors(tmp_path):
    # Checked by the command line itself, before Hydra starts.
    assert_one_line_error(run_cli("env.bins=1", f"hydra.run.dir={tmp_path}/a"), "env.bins")
    assert_one_line_error(run_cli(f"resume={tmp_path}/missing"), "resume", "config.yaml")
    # Checked when the pieces are built, still before training.
    assert_one_line_error(run_cli("env=gym", "env.id=NoSuchEnv-v9", f"hydra.run.dir={tmp_path}/b"), "env.id")
    assert_one_line_error(run_cli("env=gym", "env.id=CartPole-v1", f"hydra.run.dir={tmp_path}/c"), "env.id", "Box")
    bad = tmp_path / "bad_run"
    bad.mkdir()
    (bad / "config.yaml").write_text("seed: 0\n")
    (bad / "checkpoint.pt").write_bytes(b"not a checkpoint")
    assert_one_line_error(run_cli(f"resume={bad}"), "resume", "not a run config")


# -- run directories, as a user meets them --------------------------------------------------------
TINY_CLI = ["env=cartpole_swingup", "env.action_repeat=8", "critic.ensemble=2", "critic.hidden=32", "batch_size=32",
            "warmup_steps=100", "eval_every=125", "eval_episodes=1", "checkpoint_every=125", "progress=false",
            "threads=1", "algo=decqn"]


@pytest.mark.slow
@pytest.mark.parametrize("args, fragments", [
    (["out_dir=/proc/foo"], ("out_dir: cannot write to /proc/foo",)),
    (["hydra.run.dir=/proc/foo"], ("hydra.run.dir: cannot write to /proc/foo",)),
    (["-m", "seed=0,1", "hydra.sweep.dir=/proc/foo"], ("hydra.sweep.dir: cannot write to /proc/foo",)),
    (["-m", "seed=0,1", "out_dir=shared"], ("jobs 0 and 1", "out_dir=shared")),
])
def test_an_unwritable_or_shared_directory_is_refused_before_hydra_writes_anything(args, fragments, tmp_path):
    assert_one_line_error(run_cli(*TINY_CLI, *args, cwd=tmp_path), *fragments)
    assert list(tmp_path.iterdir()) == []  # no runs/ or multirun/ folder left behind


@pytest.mark.slow
def test_a_directory_with_results_is_refused_before_hydra_writes_into_it(tmp_path):
    finished = tmp_path / "finished"
    finished.mkdir()
    (finished / "metrics.csv").write_text("step\n125\n")
    for arg in (f"out_dir={finished}", f"hydra.run.dir={finished}"):
        assert_one_line_error(run_cli(*TINY_CLI, "total_steps=125", arg, cwd=tmp_path), "holds an earlier run's results",
                              f"resume={finished}", "overwrite=true")
    assert sorted(p.name for p in finished.iterdir()) == ["metrics.csv"]  # no .hydra/ over the old run's


@pytest.mark.slow
def test_every_job_of_a_sweep_is_checked_before_the_first_runs(tmp_path):
    result = run_cli(*TINY_CLI, "total_steps=125", f"hydra.sweep.dir={tmp_path}/sweep", "-m", "env.bins=3,1")
    assert_one_line_error(result, "env.bins must be an integer >= 2, got 1")
    assert not (tmp_path / "sweep").exists()  # job 0 never started


@pytest.mark.slow
def test_show_mask_prints_each_conditioning_set_and_trains_nothing(tmp_path):
    result = run_cli("strategy=knn", "k=1", "env=cheetah_run", "show_mask=true", cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    lines = result.stdout.splitlines()
    assert lines[0] == "strategy=knn k=1 on cheetah_run: C_i per row, N=6"
    assert lines[1].split() == ["i", "actuator", "0", "1", "2", "3", "4", "5", "|C_i|"]
    assert lines[2].split() == ["0", "bthigh", ".", "x", ".", ".", ".", ".", "1"]  # nearest to 0: 1
    assert lines[4].split() == ["2", "bfoot", ".", "x", ".", ".", ".", ".", "1"]   # a tie of 1 and 3: lower index
    assert list(tmp_path.iterdir()) == []  # no run directory: nothing ran


@pytest.mark.slow
@pytest.mark.parametrize("args", [
    ["algo=dac_ac_bc", "dataset=nope"],                     # found when the dataset source is built
    ["algo=dac_ac_bc", "dataset=nope", "out_dir=mine"],
    ["-m", "strategy=knn", "k=1,2", "env=cheetah_run", "show_mask=true"],
])
def test_a_command_that_stops_before_training_leaves_no_directory(args, tmp_path):
    result = run_cli(*args, cwd=tmp_path)
    assert result.returncode in (0, 2) and "Traceback" not in result.stderr, result.stderr
    assert list(tmp_path.iterdir()) == []


@pytest.mark.slow
def test_a_stopped_run_removes_only_what_it_wrote_into_a_directory_it_was_given(tmp_path):
    (tmp_path / "runs").mkdir()
    (tmp_path / "mine").mkdir()
    (tmp_path / "mine" / "notes.txt").write_text("mine\n")
    assert_one_line_error(run_cli("algo=dac_ac_bc", "dataset=nope", "out_dir=mine", cwd=tmp_path), "dataset=nope")
    assert_one_line_error(run_cli("algo=dac_ac_bc", "dataset=nope", cwd=tmp_path), "dataset=nope")
    assert [p.name for p in (tmp_path / "mine").iterdir()] == ["notes.txt"]
    assert list((tmp_path / "runs").iterdir()) == []  # runs/ was there before: kept


@pytest.mark.slow
def test_a_second_run_or_a_resume_of_a_live_run_is_refused_with_the_holders_pid(tmp_path):
    import signal
    import time

    run_dir = tmp_path / "live"
    first = subprocess.Popen([sys.executable, "-m", "framework", *TINY_CLI, "total_steps=100000", "compile=false",
                              f"out_dir={run_dir}"],
                             cwd=ROOT, env={**os.environ, "PYTHONPATH": ROOT}, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.time() + 120
        while not (run_dir / "checkpoint.pt").exists() and first.poll() is None and time.time() < deadline:
            time.sleep(0.05)
        assert first.poll() is None, first.stderr.read()
        second = run_cli(*TINY_CLI, "total_steps=250", f"out_dir={run_dir}", "overwrite=true")
        assert_one_line_error(second, "in use by a live run", f"pid {first.pid}")
        assert_one_line_error(run_cli(f"resume={run_dir}"), "in use by a live run", f"pid {first.pid}")
    finally:
        first.send_signal(signal.SIGKILL)
        first.wait()
    # kill -9 leaves no stale lock: the run resumes at once.
    import torch

    step = torch.load(run_dir / "checkpoint.pt", weights_only=True)["loop"]["step"]
    resumed = run_cli(f"resume={run_dir}", f"total_steps={step + 125}")
    assert resumed.returncode == 0, resumed.stderr


FSIZE_LIMITED = """
import resource, runpy, signal, sys
limit = int(sys.argv[1])
signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # past the limit a write fails (EFBIG), as it does on a full disk
resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))
sys.argv = ["framework", *sys.argv[2:]]
runpy.run_module("framework", run_name="__main__")
"""


@pytest.mark.slow
def test_a_full_disk_during_a_checkpoint_ends_in_one_line_and_keeps_the_previous_checkpoint(tmp_path):
    import torch

    run_dir = tmp_path / "run"
    assert run_cli(*TINY_CLI, "total_steps=125", f"out_dir={run_dir}").returncode == 0
    checkpoint = run_dir / "checkpoint.pt"
    before = checkpoint.read_bytes()
    # Each 125-step episode adds about 7 kB of replay to the checkpoint: the next one cannot be written.
    limit = len(before) + 3000
    result = subprocess.run([sys.executable, "-c", FSIZE_LIMITED, str(limit), f"resume={run_dir}",
                             "total_steps=375"], capture_output=True, text=True, cwd=ROOT,
                            env={**os.environ, "PYTHONPATH": ROOT}, timeout=300)
    assert result.returncode == 1 and "Traceback" not in result.stderr, result.stderr
    errors = [line for line in result.stderr.splitlines() if line.startswith("error:")]
    assert errors == [f"error: cannot write {checkpoint}: File too large"], result.stderr
    assert checkpoint.read_bytes() == before  # the previous checkpoint is intact
    assert torch.load(checkpoint, weights_only=True)["loop"]["step"] == 125
    assert not list(run_dir.glob(".*.tmp"))


def test_a_sweeps_show_mask_names_the_job_of_each_block(capsys):
    main(["-m", "strategy=knn,empty", "k=1", "env=cheetah_run", "show_mask=true"])
    blocks = capsys.readouterr().out.split("\n\n")
    assert [b.splitlines()[:2] for b in blocks] == [
        ["#0 strategy=knn k=1 env=cheetah_run show_mask=true", "strategy=knn k=1 on cheetah_run: C_i per row, N=6"],
        ["#1 strategy=empty k=1 env=cheetah_run show_mask=true", "strategy=empty on cheetah_run: C_i per row, N=6"]]

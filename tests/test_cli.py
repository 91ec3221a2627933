"""Every bad input stops before training with one line naming the key, a non-zero exit, no traceback."""
import os
import subprocess
import sys

import pytest

from framework.cli import check_command_line
from framework.errors import ConfigError

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def run_cli(*args, cwd=None, timeout=300):
    env = {**os.environ, "PYTHONPATH": ROOT}
    return subprocess.run([sys.executable, "-m", "framework", *args], capture_output=True, text=True,
                          cwd=cwd or ROOT, env=env, timeout=timeout)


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
    (["algo=td3", "precision=bf16"], "precision=bf16"),
    (["-m", "seed=0,-1"], "seed"),  # every point of a sweep is checked before the first runs
])
def test_config_errors_name_the_key(args, key):
    with pytest.raises(ConfigError) as info:
        check_command_line(args)
    message = str(info.value)
    assert key in message and "\n" not in message


def test_misspelt_key_suggests_the_right_one():
    with pytest.raises(ConfigError, match="did you mean 'critic.lr'"):
        check_command_line(["critc.lr=0.1"])


def test_unknown_group_option_lists_allowed():
    with pytest.raises(ConfigError, match="allowed: .*decqn.*revalued"):
        check_command_line(["algo=dqn"])


def assert_one_line_error(result, *fragments):
    assert result.returncode == 2, result.stderr
    assert "Traceback" not in result.stderr
    errors = [line for line in result.stderr.splitlines() if line.startswith("error:")]
    assert len(errors) == 1, result.stderr
    for fragment in fragments:
        assert fragment in errors[0]


def test_process_level_errors(tmp_path):
    # Checked by the command line itself, before Hydra starts.
    assert_one_line_error(run_cli("env.bins=1", f"hydra.run.dir={tmp_path}/a"), "env.bins")
    assert_one_line_error(run_cli(f"resume={tmp_path}/missing"), "resume", "config.yaml")
    # Checked when the pieces are built, still before training.
    assert_one_line_error(run_cli("env=gym", "env.id=NoSuchEnv-v9", f"hydra.run.dir={tmp_path}/b"), "env.id")
    assert_one_line_error(run_cli("env=gym", "env.id=CartPole-v1", f"hydra.run.dir={tmp_path}/c"), "env.id", "Box")
    bad = tmp_path / "bad_run"
    bad.mkdir()
    (bad / "config.yaml").write_text((tmp_path / "a" / "config.yaml").read_text()
                                     if (tmp_path / "a" / "config.yaml").exists() else "seed: 0\n")
    (bad / "checkpoint.pt").write_bytes(b"not a checkpoint")
    assert_one_line_error(run_cli(f"resume={bad}"), "resume")

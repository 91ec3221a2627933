"""python -m framework.render: a run's checkpoint played into a video, its returns those an evaluation sees."""

import imageio.v3 as iio
import numpy as np
import pandas as pd
import pytest
import torch

from framework import checkpoint
from framework.render import main, render
from framework.train import Trainer
from tests.helpers import TINY_RUN, make_cfg, run_module

SMALL = {"width": 64, "height": 48, "fps": 2.5}  # TINY_RUN: 12.5 steps a second, every 5th filmed


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    """DAC-AC (an actor and a critic) evaluated once, at its last step, with one episode."""
    run_dir = tmp_path_factory.mktemp("run")
    Trainer(make_cfg(*TINY_RUN, "algo=dac_ac", "total_steps=250", "eval_every=250"), run_dir).train()
    return run_dir


def test_the_greedy_policy_replays_the_runs_first_evaluation(run_dir, capsys):
    # The checkpoint is the last step's, and the first evaluation's seeds start episode 0: the same return.
    path, returns = render(run_dir, episodes=2, video=SMALL)
    evaluated = pd.read_csv(run_dir / "metrics.csv")
    assert len(evaluated) == 1 and returns[0] == pytest.approx(evaluated["eval_return_mean"].iloc[0], abs=1e-9)
    assert path == run_dir / "videos" / "render_step_250_greedy.mp4"
    frames = np.stack(list(iio.imiter(path, plugin="FFMPEG")))
    assert frames.shape == (2 * 26, 48, 64, 3)  # two 125-step episodes, every 5th step and each start


def test_a_render_at_a_checkpoint_reproduces_that_steps_evaluation(tmp_path):
    # Evaluated at 125 and 250 with two episodes each: the checkpoint (step 250) plays the second
    # evaluation's episodes (seeds 2 and 3 of the stream), not the first's.
    Trainer(make_cfg(*TINY_RUN, "algo=decqn", "total_steps=250", "eval_episodes=2"), tmp_path).train()
    _, returns = render(tmp_path, episodes=2, video=SMALL)
    evaluated = pd.read_csv(tmp_path / "metrics.csv")
    assert list(evaluated["step"]) == [125, 250]
    assert np.mean(returns) == pytest.approx(evaluated["eval_return_mean"].iloc[1], abs=1e-9)
    assert np.std(returns) == pytest.approx(evaluated["eval_return_std"].iloc[1], abs=1e-9)


def test_policy_critic_plays_the_critics_own_greedy_actions(run_dir):
    _, returns = render(run_dir, episodes=1, policy="critic", video=SMALL)
    critic = pd.read_csv(run_dir / "metrics.csv")["eval_return_critic_greedy"].iloc[0]
    assert returns[0] == pytest.approx(critic, abs=1e-9)


def test_the_command_prints_the_file_and_the_returns(run_dir, tmp_path):
    out = tmp_path / "watch.gif"
    result = run_module("framework.render", run_dir, "format=gif", f"out={out}", "video.width=32", "video.height=24",
                        "video.fps=5")
    assert result.returncode == 0, result.stderr
    lines = result.stdout.splitlines()
    assert lines[0] == str(out) and lines[1].startswith("returns: ")
    gif = iio.imread(out, index=None)
    assert gif.shape[1:3] == (24, 32) and gif.shape[0] == 1 + 125 // 2 + 1  # 12.5 steps/s at 5 fps: every round(2.5) = 2nd step, and the last


def one_line(capsys, argv):
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: ")
    return err[0]


def test_bad_input_is_one_line(run_dir, tmp_path, capsys):
    assert "has no checkpoint.pt" in one_line(capsys, [str(tmp_path)])
    assert "the first argument is the run directory" in one_line(capsys, ["episodes=2"])
    assert "did you mean 'episodes'" in one_line(capsys, [str(run_dir), "episode=2"])
    assert "format must be one of mp4, gif" in one_line(capsys, [str(run_dir), "format=avi"])
    assert "ends in .gif" in one_line(capsys, [str(run_dir), "format=mp4", f"out={tmp_path / 'a.gif'}"])
    # A run of another version: a checkpoint of another format.
    other = tmp_path / "other"
    other.mkdir()
    (other / "config.yaml").write_text((run_dir / "config.yaml").read_text())
    payload = torch.load(run_dir / "checkpoint.pt", weights_only=True)
    torch.save({**payload, "format": checkpoint.FORMAT + 1}, other / "checkpoint.pt")
    assert f"(it is of format {checkpoint.FORMAT + 1})" in one_line(capsys, [str(other)])


def test_an_agent_without_an_actor_has_no_critic_policy_of_its_own(tmp_path, capsys):
    Trainer(make_cfg(*TINY_RUN, "algo=decqn", "total_steps=125"), tmp_path).train()
    capsys.readouterr()  # the run's own lines
    assert "policy=critic: algo=decqn has no actor" in one_line(capsys, [str(tmp_path), "policy=critic"])


def test_an_env_that_cannot_render_is_one_line(tmp_path, capsys):
    # Pendulum-v1 draws with pygame, which the framework does not install.
    try:
        import pygame  # noqa: F401
        pytest.skip("pygame is installed here: Pendulum-v1 can render")
    except ImportError:
        pass
    Trainer(make_cfg("env=gym", "env.id=Pendulum-v1", "algo=decqn", "critic.ensemble=2", "critic.hidden=16",
                     "batch_size=16", "warmup_steps=50", "total_steps=200", "eval_every=200", "eval_episodes=1",
                     "progress=false", "threads=1"), tmp_path).train()
    capsys.readouterr()  # the run's own lines
    assert "Pendulum-v1 cannot render" in one_line(capsys, [str(tmp_path)])

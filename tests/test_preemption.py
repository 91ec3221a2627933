"""Stopping signals from a scheduler (SIGTERM, SIGUSR1, SIGUSR2): the run checkpoints after the
current step and exits with EXIT_PREEMPTED; resumed from a checkpoint at an episode boundary it
reproduces the uninterrupted run, from one mid-episode it goes on with a fresh episode."""
import os
import signal
import subprocess
import sys
import time

import pandas as pd
import pytest
import torch

from framework.train import EXIT_PREEMPTED, Stop, Trainer
from tests.helpers import ROOT, learning_columns, make_cfg, run_cli
from tests.helpers import TINY_RUN as TINY


def signal_self_at(step: int, sig=signal.SIGTERM):
    """A callback that sends this process `sig` after the evaluation at `step`, as a scheduler would."""
    def callback(event):
        if event.step == step:
            os.kill(os.getpid(), sig)
    return callback


def train(run_dir, *overrides, callbacks=(), resume=False):
    return Trainer(make_cfg(*TINY, *overrides), run_dir, callbacks).train(resume=resume)


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGUSR1])
def test_a_signal_outside_slurm_checkpoints_and_exits_with_the_preempted_code(tmp_path, sig):
    run_dir = tmp_path / "run"
    proc = subprocess.Popen([sys.executable, "-m", "framework", *TINY, "total_steps=100000", "compile=false",
                             f"hydra.run.dir={run_dir}"], cwd=ROOT, env={**os.environ, "PYTHONPATH": ROOT},
                            stderr=subprocess.PIPE, text=True)
    deadline = time.time() + 120
    while not (run_dir / "train.jsonl").exists() and proc.poll() is None and time.time() < deadline:
        time.sleep(0.05)
    proc.send_signal(sig)
    _, stderr = proc.communicate(timeout=60)
    assert proc.returncode == EXIT_PREEMPTED, stderr
    assert f"stopped by {sig.name}" in stderr and "resume=" in stderr and "Traceback" not in stderr
    step = torch.load(run_dir / "checkpoint.pt", weights_only=True)["loop"]["step"]
    assert 50 <= step < 100000
    result = run_cli(f"resume={run_dir}", f"total_steps={step + 50}", "progress=false")
    assert result.returncode == 0, result.stderr
    assert pd.read_csv(run_dir / "metrics.csv")["step"].iloc[-1] == step + 50


def test_sigterm_at_an_episode_boundary_resumes_to_the_uninterrupted_metrics(tmp_path):
    whole, cut = tmp_path / "whole", tmp_path / "cut"
    train(whole, "total_steps=375")
    with pytest.raises(Stop) as stopped:  # evaluations every 125 steps fall on cartpole's episode ends
        train(cut, "total_steps=375", callbacks=[signal_self_at(125)])
    assert (stopped.value.code, stopped.value.signal) == (EXIT_PREEMPTED, "SIGTERM")
    checkpoint = torch.load(cut / "checkpoint.pt", weights_only=True)
    assert checkpoint["loop"]["step"] == 125 and not checkpoint["source"]["mid_episode"]
    train(cut, "total_steps=375", resume=True)
    pd.testing.assert_frame_equal(learning_columns(cut), learning_columns(whole))


def test_sigterm_mid_episode_resumes_with_a_fresh_episode(tmp_path):
    whole, cut = tmp_path / "whole", tmp_path / "cut"
    every = ["total_steps=300", "eval_every=100"]  # step 200 is mid-episode (episodes end every 125)
    train(whole, *every)
    with pytest.raises(Stop):
        train(cut, *every, callbacks=[signal_self_at(200)])
    assert torch.load(cut / "checkpoint.pt", weights_only=True)["source"]["mid_episode"]
    train(cut, *every, resume=True)
    ours, theirs = learning_columns(cut), learning_columns(whole)
    pd.testing.assert_frame_equal(ours.iloc[:2], theirs.iloc[:2])  # identical up to the cut
    assert ours["step"].tolist() == theirs["step"].tolist() == [100, 200, 300]
    # After it the data differ: the cut episode ended as a truncation, the next one took the next seed.
    assert not ours.iloc[2:].equals(theirs.iloc[2:])

"""End to end: a tiny run writes every output; resuming reproduces the uninterrupted run."""
import os
import signal
import subprocess
import sys
import time

import pandas as pd
import pytest
import torch

from framework import api
from framework.analysis import load_runs
from framework.results import METRIC_COLUMNS
from framework.train import Trainer
from tests.helpers import assert_one_line_error, learning_columns, make_cfg, ROOT, run_cli
from tests.helpers import TINY_RUN as TINY

# cartpole with action_repeat 8: 125-step episodes, so checkpoints (taken at episode ends) come often.


def train(run_dir, *overrides, resume=False):
    cfg = make_cfg(*TINY, *overrides)
    return Trainer(cfg, run_dir).train(resume=resume)


@pytest.fixture(scope="module")
def full_run(tmp_path_factory):
    run_dir = tmp_path_factory.mktemp("full")
    train(run_dir, "total_steps=500", "algo=revalued")
    return run_dir


def test_run_writes_every_output(full_run):
    for name in ("config.yaml", "metrics.csv", "train.jsonl", "checkpoint.pt", "curve.png"):
        assert (full_run / name).stat().st_size > 0, name
    assert any(p.name.startswith("events.out.tfevents") for p in (full_run / "tb").iterdir())
    frame = pd.read_csv(full_run / "metrics.csv")
    assert tuple(frame.columns) == METRIC_COLUMNS
    assert frame["step"].tolist() == [125, 250, 375, 500]
    assert frame["episodes"].tolist() == [1, 2, 3, 4]
    assert frame["critic_loss"].notna().all() and frame["q_mean"].notna().all()
    runs = load_runs([full_run])
    assert runs["algo"].unique().tolist() == ["revalued"] and runs["critic.ensemble"].iloc[0] == 2


def test_metrics_carry_the_critics_value_against_the_return_that_followed(full_run):
    frame = pd.read_csv(full_run / "metrics.csv")
    columns = ["eval_q_mean", "eval_return_discounted", "eval_q_bias", "eval_q_abs_error"]
    assert frame[columns].notna().all().all()
    assert frame["eval_q_bias"].to_numpy() == pytest.approx(
        (frame["eval_q_mean"] - frame["eval_return_discounted"]).to_numpy())
    assert (frame["eval_q_abs_error"] >= frame["eval_q_bias"].abs() - 1e-9).all()
    # the joint loss: one estimate, so its range is the bias itself
    assert frame["eval_q_bias_dim_min"].to_numpy() == pytest.approx(frame["eval_q_bias"].to_numpy())


def test_per_dimension_critics_report_their_dimensions_bias_range(tmp_path):
    train(tmp_path / "run", "total_steps=125", "algo=dac_ac", "actor.hidden=32", "env=coord_pairs", "env.dims=4",
          "env.horizon=25", "eval_every=125", "env.action_repeat=1")
    row = pd.read_csv(tmp_path / "run" / "metrics.csv").iloc[-1]
    assert row["eval_q_bias_dim_min"] < row["eval_q_bias"] < row["eval_q_bias_dim_max"]


def test_resume_from_episode_boundary_equals_uninterrupted_run(tmp_path, full_run):
    part = tmp_path / "part"
    train(part, "total_steps=250", "algo=revalued")
    train(part, "total_steps=500", "algo=revalued", resume=True)
    pd.testing.assert_frame_equal(learning_columns(part), learning_columns(full_run))


@pytest.mark.slow
def test_killed_run_resumes_from_its_checkpoint(tmp_path):
    killed = tmp_path / "killed"
    args = [*TINY, "total_steps=250", "updates_per_step=2", f"hydra.run.dir={killed}"]  # killed at step 125
    proc = subprocess.Popen([sys.executable, "-m", "framework", *args], cwd=ROOT,
                            env={**os.environ, "PYTHONPATH": ROOT}, stderr=subprocess.PIPE)
    deadline = time.time() + 120
    while not (killed / "checkpoint.pt").exists() and proc.poll() is None and time.time() < deadline:
        time.sleep(0.02)
    alive = proc.poll() is None
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert alive, "the run finished before it could be killed"
    result = run_cli(f"resume={killed}", "progress=false")
    assert result.returncode == 0, result.stderr
    twin = tmp_path / "twin"
    train(twin, "total_steps=250", "updates_per_step=2")
    pd.testing.assert_frame_equal(learning_columns(killed), learning_columns(twin))


@pytest.mark.slow
def test_ctrl_c_ends_cleanly_with_a_checkpoint(tmp_path):
    run_dir = tmp_path / "interrupted"
    args = [*TINY, "total_steps=100000", "compile=false", f"hydra.run.dir={run_dir}"]  # killed early: eager
    proc = subprocess.Popen([sys.executable, "-m", "framework", *args], cwd=ROOT,
                            env={**os.environ, "PYTHONPATH": ROOT}, stderr=subprocess.PIPE, text=True)
    deadline = time.time() + 120
    while not (run_dir / "train.jsonl").exists() and time.time() < deadline:
        time.sleep(0.05)
    proc.send_signal(signal.SIGINT)
    _, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 130, stderr
    assert "Traceback" not in stderr and "resume=" in stderr
    assert (run_dir / "checkpoint.pt").exists()
    result = run_cli(f"resume={run_dir}", "total_steps=300", "progress=false")
    assert result.returncode == 0, result.stderr
    assert pd.read_csv(run_dir / "metrics.csv")["step"].iloc[-1] == 300


@pytest.mark.slow
def test_bad_checkpoints_and_resume_overrides(tmp_path, full_run):
    import shutil

    bad = tmp_path / "bad"
    shutil.copytree(full_run, bad)
    assert_one_line_error(run_cli(f"resume={bad}", "critic.lr=0.5"), "resume", "critic.lr")
    config = (bad / "config.yaml").read_text()
    (bad / "config.yaml").write_text(config.replace("hidden: 32", "hidden: 16"))
    assert_one_line_error(run_cli(f"resume={bad}"), "resume", "does not fit")
    (bad / "checkpoint.pt").write_bytes(b"not a checkpoint")
    assert_one_line_error(run_cli(f"resume={bad}"), "resume", "checkpoint")
    (bad / "config.yaml").write_text("seed: 0\n")
    assert_one_line_error(run_cli(f"resume={bad}"), "resume", "config")


@pytest.mark.slow
def test_multirun_sweep_as_typed_gives_one_dir_per_run(tmp_path):
    unseeded = [a for a in TINY if not a.startswith("seed=")]
    result = run_cli(*unseeded, "algo=decqn", "total_steps=125", f"hydra.sweep.dir={tmp_path}", "-m", "seed=0,1")
    assert result.returncode == 0, result.stderr
    runs = sorted(p.parent.name for p in tmp_path.rglob("metrics.csv"))
    assert runs == ["0_decqn_empty_cartpole_swingup_s0", "1_decqn_empty_cartpole_swingup_s1"]
    # The same sweep into the same directory again: refused before Hydra rewrites job 0's .hydra/.
    hydra_record = (tmp_path / runs[0] / ".hydra" / "overrides.yaml").stat().st_mtime_ns
    again = run_cli(*unseeded, "algo=decqn", "total_steps=125", f"hydra.sweep.dir={tmp_path}", "-m", "seed=0,1")
    assert_one_line_error(again, f"{tmp_path / runs[0]} holds an earlier run's results")
    assert (tmp_path / runs[0] / ".hydra" / "overrides.yaml").stat().st_mtime_ns == hydra_record


def bad_reward_env(bad_from: int, bad_reward: float):
    """20-step episodes; every reward from the `bad_from`-th step on is `bad_reward`."""
    import gymnasium
    import numpy as np

    class Env(gymnasium.Env):
        observation_space = gymnasium.spaces.Box(-1, 1, (2,), np.float32)
        action_space = gymnasium.spaces.Box(-1, 1, (1,), np.float32)

        def __init__(self):
            self.steps = 0

        def reset(self, seed=None, options=None):
            super().reset(seed=seed)
            return np.zeros(2, np.float32), {}

        def step(self, action):
            self.steps += 1
            reward = bad_reward if self.steps >= bad_from else float(action[0])
            return np.full(2, self.steps / 1000, np.float32), reward, False, False, {}

    return gymnasium.wrappers.TimeLimit(Env(), max_episode_steps=20)


def run_until_stopped(tmp_path, bad_from, bad_reward, checkpoint_every=20):
    import gymnasium

    from framework.train import Stop

    env_id = f"BadReward{bad_from}{'NaN' if bad_reward != bad_reward else 'Huge'}-v0"
    if env_id not in gymnasium.registry:
        gymnasium.register(id=env_id, entry_point=bad_reward_env, kwargs={"bad_from": bad_from, "bad_reward": bad_reward})
    cfg = make_cfg("env=gym", f"env.id={env_id}", "critic.ensemble=2", "critic.hidden=16", "batch_size=32",
                   "warmup_steps=40", "eval_every=1000", f"checkpoint_every={checkpoint_every}", "progress=false",
                   "total_steps=400")
    with pytest.raises(Stop) as info:
        Trainer(cfg, tmp_path).train()
    assert info.value.code == 3
    message = str(info.value)
    return int(message.split("stopped at step ")[1].split(":")[0]), message


def assert_names_the_checkpoint_from_before(run_dir, step, message):
    saved = torch.load(run_dir / "checkpoint.pt", weights_only=True)
    assert saved["loop"]["step"] < step and saved["loop"]["step"] % 20 == 0
    assert f"the last good checkpoint is {run_dir / 'checkpoint.pt'} (step {saved['loop']['step']})" in message
    weights = [v for v in saved["agent"]["critic"].values() if v.is_floating_point()]
    assert all(torch.isfinite(v).all() and v.abs().max() < 100 for v in weights)


def test_non_finite_loss_stops_with_the_step_and_keeps_the_last_good_checkpoint(tmp_path):
    step, message = run_until_stopped(tmp_path, 150, float("nan"))
    assert 150 <= step < 400 and "non-finite critic_loss" in message
    assert_names_the_checkpoint_from_before(tmp_path, step, message)


def test_an_exploding_finite_loss_stops_like_a_non_finite_one(tmp_path):
    # Rewards of 1e20 give Huber losses of ~1e20: finite in fp32, judged exploding above 1e10.
    step, message = run_until_stopped(tmp_path, 150, 1e20)
    assert 150 <= step < 400 and "exploding critic_loss" in message
    assert_names_the_checkpoint_from_before(tmp_path, step, message)


def test_a_non_finite_loss_before_the_first_checkpoint_names_no_file(tmp_path):
    # The first checkpoint is due at step 1000; learning starts at step 40, on NaN rewards from step 30.
    step, message = run_until_stopped(tmp_path, 30, float("nan"), checkpoint_every=1000)
    assert step == 40 and "no checkpoint was written before it" in message
    assert not (tmp_path / "checkpoint.pt").exists()


def test_exploded_weights_are_never_checkpointed(tmp_path):
    from framework.train import Stop

    def blow_up(event):  # after the evaluation at step 125, before that step's checkpoint
        with torch.no_grad():
            next(event.agent.critic.parameters()).mul_(1e30)

    with pytest.raises(Stop, match=r"stopped at step 125: the agent's weights exploded \(largest \|w\| .*e\+(29|30)"):
        api.run(make_cfg(*TINY, "algo=decqn", "total_steps=250"), out_dir=tmp_path, callbacks=[blow_up])
    assert not (tmp_path / "checkpoint.pt").exists()


@pytest.mark.slow
def test_a_checkpoint_of_another_algorithm_says_what_was_expected_and_found(tmp_path, full_run):
    import shutil

    other = tmp_path / "dac_ac"
    train(other, "total_steps=125", "algo=dac_ac")
    shutil.copy(full_run / "checkpoint.pt", other / "checkpoint.pt")  # revalued's checkpoint under dac_ac's config
    assert_one_line_error(run_cli(f"resume={other}"), "does not fit this config: it was written with algo=revalued",
                          "this config has algo=dac_ac")


def test_dac_ac_with_empty_sets_joint_loss_and_critic_behaviour_trains_decqns_critic_on_decqns_data(tmp_path):
    """The actor then only watches: every critic weight and every critic-greedy return equal DecQN_N's."""
    tiny = [o for o in TINY if not o.startswith("env=")] + ["env=cheetah_run", "total_steps=250", "seed=3"]
    decqn = Trainer(make_cfg(*tiny, "algo=decqn"), tmp_path / "decqn")
    decqn_metrics = decqn.train()
    dac = Trainer(make_cfg(*tiny, "algo=dac_ac", "strategy=empty", "critic.loss_mode=joint",
                           "actor.behaviour=critic"), tmp_path / "dac")
    dac_metrics = dac.train()
    for name, weight in decqn.agent.critic.state_dict().items():
        assert torch.equal(weight, dac.agent.critic.state_dict()[name]), name
    assert [m["eval_return_critic_greedy"] for m in dac_metrics] == [m["eval_return_mean"] for m in decqn_metrics]
    # the control: exploring around the actor's sample collects other data, so another critic
    sampled = Trainer(make_cfg(*tiny, "algo=dac_ac", "strategy=empty", "critic.loss_mode=joint"), tmp_path / "sampled")
    sampled.train()
    assert not all(torch.equal(w, sampled.agent.critic.state_dict()[n]) for n, w in decqn.agent.critic.state_dict().items())


AUTOREGRESSIVE = ["actor.kind=autoregressive", "actor.hidden=32", "env=coord_pairs", "env.dims=4", "env.horizon=25",
                  "env.action_repeat=1"]


@pytest.mark.parametrize("algo", ["dac_ac", "dac_ddpg"])
def test_an_autoregressive_actor_trains_and_resumes_equal(tmp_path, algo):
    full, part = tmp_path / "full", tmp_path / "part"
    train(full, "total_steps=250", f"algo={algo}", *AUTOREGRESSIVE)
    train(part, "total_steps=125", f"algo={algo}", *AUTOREGRESSIVE)
    train(part, "total_steps=250", f"algo={algo}", *AUTOREGRESSIVE, resume=True)
    frame = learning_columns(full)
    assert frame["actor_loss"].notna().all() and frame["step"].tolist() == [125, 250]
    pd.testing.assert_frame_equal(learning_columns(part), frame)
    actor = torch.load(full / "checkpoint.pt", weights_only=True)["agent"]["actor"]
    assert actor["context"].shape == (4, 3, 4 * 16) and actor["context_mask"][3].sum() == 0  # the last reads none

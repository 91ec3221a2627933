"""Loggers: W&B (offline, no network) gets the config, every row and the videos; a resume continues its run."""
import os
from pathlib import Path

import pandas as pd
import pytest
from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

from ablations import spec as study_spec
from framework import loggers
from framework.errors import ConfigError
from framework.results import read_jsonl
from framework.train import Trainer
from tests.helpers import TINY_RUN, learning_columns, make_cfg


def need_wandb():
    """wandb is a dev dependency: CI must have it; elsewhere its tests skip where it is missing."""
    if os.environ.get("CI") == "true":
        import wandb  # noqa: F401  (fails the test, not skips it)
        return
    pytest.importorskip("wandb")


@pytest.fixture
def sent_to_wandb(monkeypatch):
    """What a run hands W&B through its public API, in order: (W&B run id, its config, the row) of
    every `wandb.Run.log` call (an offline run keeps its history only in W&B's own binary log)."""
    need_wandb()
    import wandb

    sent, log = [], wandb.Run.log

    def recorded(self, data, *args, **kwargs):
        sent.append((self.id, dict(self.config), dict(data)))
        return log(self, data, *args, **kwargs)

    monkeypatch.setattr(wandb.Run, "log", recorded)
    return sent


WANDB = ["logger=wandb", "wandb.mode=offline", "wandb.project=tests"]


def test_a_wandb_run_logs_config_rows_and_videos_and_a_resume_continues_it(tmp_path, sent_to_wandb):
    import wandb

    keys = [*TINY_RUN, "algo=decqn", "video_every=2", "video.width=32", "video.height=24"]
    Trainer(make_cfg(*keys, "total_steps=250", *WANDB), tmp_path / "run").train()
    run_dir = tmp_path / "run"
    run_id = (run_dir / "wandb_run_id").read_text().strip()
    first = list(sent_to_wandb)
    assert {sent_id for sent_id, _, _ in first} == {run_id}
    config, rows = first[0][1], [row for _, _, row in first]
    assert config["run_dir"] == str(run_dir.absolute()) and config["seed"] == 7 and config["critic"]["ensemble"] == 2
    train_rows = [r for r in rows if any(k.startswith("train/") for k in r)]
    eval_rows = [r for r in rows if "eval/return_mean" in r]
    assert [r["step"] for r in train_rows] == [r["step"] for r in read_jsonl(run_dir / "train.jsonl")]
    metrics = pd.read_csv(run_dir / "metrics.csv")
    assert [r["eval/return_mean"] for r in eval_rows] == metrics["eval_return_mean"].tolist()
    assert set(eval_rows[0]) >= {f"eval/{c.removeprefix('eval_')}" for c in metrics.columns if c != "step"}
    videos = [r for r in rows if "eval/video" in r]
    assert [r["step"] for r in videos] == [250] and isinstance(videos[0]["eval/video"], wandb.Video)
    assert len(list(run_dir.glob("wandb/offline-run-*/files/media/videos/eval/video_*.mp4"))) == 1  # the mp4 itself
    # The resume: the same W&B run id, so W&B continues that run (a directory of its files per start).
    del sent_to_wandb[:]
    Trainer(make_cfg(*keys, "total_steps=375", *WANDB), run_dir).train(resume=True)
    assert (run_dir / "wandb_run_id").read_text().strip() == run_id
    assert {sent_id for sent_id, _, _ in sent_to_wandb} == {run_id}
    assert [p.name.rsplit("-", 1)[1] for p in (run_dir / "wandb").glob("offline-run-*")] == [run_id, run_id]
    assert [row["step"] for _, _, row in sent_to_wandb if "eval/return_mean" in row] == [375]
    # Logging changes no number.
    Trainer(make_cfg(*keys, "total_steps=375", "video_every=0"), tmp_path / "plain").train()
    pd.testing.assert_frame_equal(learning_columns(run_dir), learning_columns(tmp_path / "plain"))


def test_without_wandb_installed_logger_wandb_says_what_to_install(monkeypatch):
    real = loggers.importlib.util.find_spec
    monkeypatch.setattr(loggers.importlib.util, "find_spec", lambda name: None if name == "wandb" else real(name))
    with pytest.raises(ConfigError, match=r'logger=wandb needs the wandb package: pip install -e "\.\[wandb\]"'):
        loggers.check_logger("logger", "wandb")
    loggers.check_logger("logger", "tensorboard")


def test_a_studys_trials_share_a_wandb_group_named_after_the_study():
    spec = study_spec.build(["study=layer_norm", "scale=smoke", "logger=wandb", "wandb.mode=offline"], check=False)
    for point in spec.points:
        overrides = spec.run_overrides(point, 0, 1)
        assert f"wandb.group={spec.name}" in overrides and "logger=wandb" in overrides
    # Logging is not part of what the study is: the same study, joined with or without it.
    assert spec.signature() == study_spec.build(["study=layer_norm", "scale=smoke"], check=False).signature()


class Recording:
    """A logger that keeps what it is sent."""

    def __init__(self):
        self.scalars, self.videos, self.closed = [], [], False

    def log_scalars(self, values, step):
        self.scalars.append((step, dict(values)))

    def log_video(self, name, path, frames, fps, step):
        self.videos.append((name, step))

    def close(self):
        self.closed = True


def test_the_fan_out_sends_every_logger_every_column_a_new_one_included():
    a, b = Recording(), Recording()
    fan_out = loggers.Loggers([a, b])
    fan_out.train({"step": 50, "critic_loss": 0.5, "replay_size": 100}, 50)
    fan_out.evaluation({"step": 125, "eval_return_mean": 3.0, "q_mean": 1.5, "eval_q_bias": -0.25}, 125)
    fan_out.video(Path("v.mp4"), None, 12.5, 125)
    fan_out.close()
    for logger in (a, b):
        assert logger.scalars == [(50, {"train/critic_loss": 0.5, "train/replay_size": 100}),
                                  (125, {"eval/return_mean": 3.0, "eval/q_mean": 1.5, "eval/q_bias": -0.25})]
        assert logger.videos == [("eval/video", 125)] and logger.closed


def test_tensorboard_and_wandb_receive_the_same_columns_every_one_of_the_runs_files(tmp_path, sent_to_wandb):
    run_dir = tmp_path / "run"
    Trainer(make_cfg(*TINY_RUN, "algo=dac_ac", "total_steps=250", *WANDB), run_dir).train()
    to_wandb = {k for _, _, row in sent_to_wandb for k in row} - {"step"}
    to_tensorboard = set(EventAccumulator(str(run_dir / "tb")).Reload().Tags()["scalars"])
    assert to_tensorboard == to_wandb
    columns = {f"eval/{c.removeprefix('eval_')}" for c in pd.read_csv(run_dir / "metrics.csv").columns if c != "step"}
    columns |= {f"train/{c}" for row in read_jsonl(run_dir / "train.jsonl") for c in row if c != "step"}
    assert to_tensorboard == columns and {"eval/bins_active", "eval/action_abs", "eval/action_change"} <= columns

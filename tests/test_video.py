"""Evaluation videos: filmed episodes change no number; the files, TensorBoard, the frames and the keys."""
import importlib

import gymnasium
import imageio.v3 as iio
import numpy as np
import pandas as pd
import pytest
import torch
from omegaconf import OmegaConf
from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

from framework import api
from framework.envs import make_env, offscreen
from framework.errors import ConfigError
from framework.train import Trainer
from framework.render import render
from framework.video import FilmedEnv, gif_bytes, playback, write_video
from tests.helpers import TINY_RUN, assert_one_line_error, learning_columns, make_cfg, run_cli

SMALL = ["video.width=64", "video.height=48", "video.fps=2.5"]  # TINY_RUN: 12.5 steps a second, every 5th filmed
# InvertedPendulum falls within a few dozen steps of a poor policy: short filmed episodes, through
# gymnasium's own renderer (render_mode="rgb_array").
GYM_RUN = ["env=gym", "env.id=InvertedPendulum-v5", "critic.ensemble=2", "critic.hidden=32", "batch_size=32",
           "warmup_steps=100", "eval_every=100", "eval_episodes=2", "checkpoint_every=100", "log_every=50",
           "progress=false", "seed=7", "threads=1"]


def train(run_dir, *overrides):
    return Trainer(make_cfg(*overrides), run_dir).train()


@pytest.mark.parametrize("keys", [TINY_RUN, GYM_RUN], ids=["dmc", "gym"])
def test_a_filmed_run_computes_what_an_unfilmed_one_does(tmp_path, keys):
    common = [*keys, "algo=dac_ac", "total_steps=250" if keys is TINY_RUN else "total_steps=200"]
    train(tmp_path / "plain", *common)
    train(tmp_path / "filmed", *common, "video_every=1", *SMALL)
    pd.testing.assert_frame_equal(learning_columns(tmp_path / "filmed"), learning_columns(tmp_path / "plain"))
    steps = pd.read_csv(tmp_path / "plain" / "metrics.csv")["step"].tolist()
    videos = sorted((tmp_path / "filmed" / "videos").iterdir())
    assert [v.name for v in videos] == sorted(f"step_{s}.mp4" for s in steps)
    assert not (tmp_path / "plain" / "videos").exists()
    frames = np.stack(list(iio.imiter(videos[0], plugin="FFMPEG")))
    if keys is TINY_RUN:  # 125-step episodes at 12.5 steps a second, every 5th step filmed, and the start
        assert frames.shape == (26, 48, 64, 3)
    else:
        assert frames.shape[1:] == (48, 64, 3) and frames.shape[0] >= 2
    assert frames.std() > 5  # a picture, not a blank buffer
    events = EventAccumulator(str(tmp_path / "filmed" / "tb"), size_guidance={"images": 0}).Reload()
    assert [e.step for e in events.Images("eval/video")] == steps
    assert events.Images("eval/video")[0].encoded_image_string[:6] == b"GIF89a"


def test_every_nth_evaluation_is_filmed_and_a_resume_may_start_filming(tmp_path):
    train(tmp_path, *TINY_RUN, "algo=decqn", "total_steps=500", "video_every=2", *SMALL)
    assert sorted(p.name for p in (tmp_path / "videos").iterdir()) == ["step_250.mp4", "step_500.mp4"]
    part = tmp_path / "part"
    train(part, *TINY_RUN, "algo=decqn", "total_steps=125")
    api.resume(part, ["total_steps=250", "video_every=1", *SMALL])  # filming changes nothing a checkpoint holds
    assert sorted(p.name for p in (part / "videos").iterdir()) == ["step_250.mp4"]


class CountingEnv(gymnasium.Env):
    """Episodes of `length` steps; the observation is the step."""
    observation_space, action_space = gymnasium.spaces.Discrete(1000), gymnasium.spaces.Discrete(2)

    def __init__(self, length):
        self.length, self.t, self.closed = length, 0, False

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.t = 0
        return self.t, {}

    def step(self, action):
        self.t += 1
        return self.t, 0.0, False, self.t == self.length, {}

    def close(self):
        self.closed = True


def test_a_filmed_env_takes_the_first_episodes_start_every_strides_step_and_its_end():
    env = CountingEnv(10)
    filmed = FilmedEnv(env, lambda: np.full((2, 2, 3), env.t, np.uint8), stride=3)
    for _ in range(2):
        filmed.reset(seed=0)
        done = False
        while not done:
            done = filmed.step(0)[3]
    assert [int(f[0, 0, 0]) for f in filmed.frames] == [0, 3, 6, 9, 10]  # and nothing of the second episode
    # a gymnasium wrapper: the env beneath it, its spaces, and close closes it
    assert isinstance(filmed, gymnasium.Wrapper) and filmed.env is env and filmed.unwrapped is env
    assert filmed.action_space == env.action_space and filmed.spec is None
    filmed.close()
    assert env.closed


def test_the_stride_keeps_the_video_in_real_time():
    assert playback(100.0, 30.0) == (3, pytest.approx(100 / 3))  # cheetah: every 3rd step, at 33.3 fps
    assert playback(40.0, 30.0) == (1, 40.0)     # walker: every step, at its own 40 steps a second
    assert playback(12.5, 2.5) == (5, 2.5)       # action repeat 8 at 2.5 fps: every 5th step
    assert playback(None, 30.0) == (1, 30.0)     # an env that does not say: every step, at fps


@pytest.fixture
def live_gl_contexts(monkeypatch):
    """A function listing the GL contexts (of the backend frames are drawn with) made and not yet freed.
    They are held here, so only an explicit free releases one, never garbage collection."""
    context = importlib.import_module(f"mujoco.{offscreen.gl_backend()}").GLContext
    made, freed = [], set()
    init, free = context.__init__, context.free

    def counted_init(self, *args, **kwargs):
        init(self, *args, **kwargs)
        made.append(self)

    def counted_free(self):
        free(self)
        freed.add(id(self))
    monkeypatch.setattr(context, "__init__", counted_init)
    monkeypatch.setattr(context, "free", counted_free)
    return lambda: [c for c in made if id(c) not in freed]


def test_filmed_runs_and_renders_in_one_process_release_their_gl_contexts(tmp_path, live_gl_contexts):
    trainers = []  # kept alive, as a study worker's may be: their contexts must be closed, not collected
    for i, keys in enumerate([TINY_RUN, TINY_RUN, GYM_RUN, TINY_RUN]):
        trainer = Trainer(make_cfg(*keys, "algo=decqn", "total_steps=125" if keys is TINY_RUN else "total_steps=100",
                                   f"seed={i}", "video_every=1", *SMALL), tmp_path / f"run{i}")
        trainer.train()
        trainers.append(trainer)
        assert (tmp_path / f"run{i}" / "videos").is_dir() and live_gl_contexts() == []
    for i in (0, 2):  # a dm_control run and a gymnasium one, watched
        render(tmp_path / f"run{i}", episodes=1, video={"width": 64, "height": 48, "fps": 2.5})
        assert live_gl_contexts() == []


def dmc(domain, task):
    return make_env(OmegaConf.create({"suite": "dmc", "domain": domain, "task": task}), 0)


def test_dm_control_tasks_are_filmed_from_their_tracking_camera():
    cheetah = dmc("cheetah", "run")
    model = cheetah.physics.model.ptr
    assert offscreen.camera_id(model, None) == 0      # "side", which follows the torso
    assert offscreen.camera_id(model, "back") == 1
    assert offscreen.camera_id(model, -1) == -1       # the free camera
    with pytest.raises(ConfigError, match="video.camera 'top' is not a camera of this model; .*side, back"):
        offscreen.camera_id(model, "top")
    assert offscreen.camera_id(dmc("reacher", "easy").physics.model.ptr, None) == 0  # no tracking camera: its first
    cheetah.reset(seed=1)
    frames = cheetah.frames(64, 48)
    rng_before, np_before = torch.get_rng_state(), np.random.get_state()[1].copy()
    qpos = cheetah.physics.data.qpos.copy()
    first = frames.frame()
    assert first.shape == (48, 64, 3) and first.dtype == np.uint8 and first.std() > 5
    assert np.array_equal(cheetah.physics.data.qpos, qpos)  # drawing moves nothing
    assert torch.equal(torch.get_rng_state(), rng_before) and np.array_equal(np.random.get_state()[1], np_before)
    for _ in range(20):
        cheetah.step(np.array([2, 0, 2, 0, 2, 0]))
    assert not np.array_equal(frames.frame(), first)  # the cheetah moved
    frames.close()


def test_without_a_headless_opengl_library_the_error_says_what_to_install(monkeypatch):
    monkeypatch.delenv("MUJOCO_GL", raising=False)
    monkeypatch.setattr(offscreen.ctypes.util, "find_library", lambda name: None)
    with pytest.raises(ConfigError, match="no headless OpenGL library .*apt-get install libegl1"):
        offscreen.gl_backend()
    monkeypatch.setattr(offscreen.ctypes.util, "find_library", lambda name: "libOSMesa.so.8" if name == "OSMesa" else None)
    assert offscreen.gl_backend() == "osmesa"  # EGL missing: OSMesa
    monkeypatch.setenv("MUJOCO_GL", "egl")
    assert offscreen.gl_backend() == "egl"     # the user's choice first


def test_videos_write_mp4_and_looping_gif(tmp_path):
    frames = np.random.default_rng(0).integers(0, 255, (5, 48, 64, 3), dtype=np.uint8)
    mp4 = write_video(tmp_path / "a.mp4", frames, 25.0)
    assert np.stack(list(iio.imiter(mp4, plugin="FFMPEG"))).shape == (5, 48, 64, 3)
    gif = write_video(tmp_path / "a.gif", frames, 25.0)
    assert gif.read_bytes() == gif_bytes(frames, 25.0) and iio.imread(gif, index=None).shape[:3] == (5, 48, 64)
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []  # no temporaries left


@pytest.mark.parametrize("arg, fragment", [
    ("video.width=321", "video.width must be a positive even integer"),
    ("video_every=-1", "video_every must be a non-negative integer"),
    ("video.fps=0", "video.fps must be a number in (0.0, inf]"),
    ("logger=mlflow", "unknown logger 'mlflow'; allowed: tensorboard, wandb"),
])
def test_bad_video_and_logger_keys_are_one_line(tmp_path, arg, fragment):
    assert_one_line_error(run_cli(arg, f"out_dir={tmp_path / 'run'}"), fragment)

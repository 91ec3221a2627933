"""Videos of evaluation episodes: `video_every=N` films the first episode of every N-th evaluation.

    python -m framework env=cheetah_run video_every=5           # videos/step_<step>.mp4, and TensorBoard
    python -m framework env=walker_walk video_every=1 video.width=640 video.height=480 video.camera=back

The keys (`video.*`, declared here): the frame size, the camera (null: a dm_control task's tracking
camera where it has one, see framework/envs/offscreen.py) and the playback rate. An env steps faster
than a video needs (cheetah: 100 steps a second), so every round(steps per second / fps)-th step is
filmed and the video plays at the env's own speed (`playback`, which framework.render uses too).
Filming reads the env, never steps it or draws a random number: a run computes the same with and
without videos (tests/test_video.py).

Cost (2026-12-21, commit 26bdb42; AMD EPYC Zen 4, 2 shared cores, load 2.2-2.7; EGL on Mesa's llvmpipe,
no GPU): a cheetah_run episode at the default 320x240 films 335 frames (every 3rd of 1000 steps) in
22.5 s, 67 ms a frame, against 0.1 s for the episode itself. Most of a frame is MuJoCo's floor
reflection and shadows (the same frame 31 ms with them, 11 ms without, in one loop); a GPU's EGL
draws them in well under a millisecond. Measured by timing one random-action episode with and
without filming (FilmedEnv, the same as an evaluation's).

Files: MP4 (H.264) through imageio-ffmpeg, whose wheel carries its own ffmpeg (nothing downloads at
run time); GIF through Pillow. TensorBoard shows a video as an animated GIF in an image summary,
written here with Pillow: what `SummaryWriter.add_video` writes, without its moviepy dependency.
"""
from __future__ import annotations

import io
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import gymnasium
import numpy as np

from framework.errors import ConfigError
from framework.keys import INF, key, number_in, piece_keys

FORMATS = ("mp4", "gif")


def even_positive_int(key_path: str, value) -> None:
    """A frame side: H.264's 4:2:0 colour planes need an even number of pixels."""
    if not isinstance(value, int) or isinstance(value, bool) or value <= 0 or value % 2:
        raise ConfigError(f"{key_path} must be a positive even integer (pixels), got {value!r}")


def camera_name_or_index(key_path: str, value) -> None:
    if value is not None and (isinstance(value, bool) or not isinstance(value, (str, int)) or value == ""
                              or (isinstance(value, int) and value < -1)):
        raise ConfigError(f"{key_path} must be null (the task's tracking camera), a camera name, "
                          f"an index or -1 (the free camera), got {value!r}")


@piece_keys("video")
@dataclass
class VideoKeys:
    width: int = key(320, even_positive_int)     # frame size in pixels
    height: int = key(240, even_positive_int)
    camera: object = key(None, camera_name_or_index)  # null: the task's tracking camera, else a name or index
    fps: float = key(30.0, number_in(0.0, INF))  # playback rate the filmed steps are thinned to (real time)


def playback(steps_per_second: float | None, fps: float) -> tuple[int, float]:
    """(stride, rate): a frame every `stride` steps, so that about `fps` frames show a second of the env's
    time, played at `rate` frames a second, which is the env's own speed. An env that does not say its
    speed: every step, at `fps`."""
    if not steps_per_second:
        return 1, float(fps)
    stride = max(1, round(steps_per_second / fps))
    return stride, steps_per_second / stride


class FilmedEnv(gymnasium.Wrapper):
    """The env, seen by `evaluate`, filming its first episode: a frame after reset and after every
    `stride`-th step, until the episode ends. A gymnasium Wrapper, so `unwrapped`, `spec`, the spaces
    and `close` (closing the env) mean what they mean for any wrapper.

    Not gymnasium's RecordVideo, though it is the model: RecordVideo takes its frames from env.render(),
    while a dm_control task is drawn from its physics at the video keys' size and camera
    (framework/envs/offscreen.py); it keeps every step's frame where a video here is thinned to real
    time (`playback`); it picks the episodes to film by counting its own, where an evaluation's seeds
    and its index decide here; and it writes each file itself through moviepy, where the frames here
    go to an atomic write (imageio-ffmpeg) and to the loggers."""

    def __init__(self, env: gymnasium.Env, frame: Callable[[], np.ndarray], stride: int):
        super().__init__(env)
        self._frame, self._stride = frame, stride
        self.frames: list[np.ndarray] = []
        self._steps = 0
        self._filming = None  # None before the first reset, True during the first episode, False after

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        out = self.env.reset(seed=seed, options=options)
        self._filming = self._filming is None
        if self._filming:
            self.frames.append(self._frame())
        return out

    def step(self, action):
        out = self.env.step(action)
        if self._filming:
            self._steps += 1
            terminated, truncated = out[2], out[3]
            if self._steps % self._stride == 0 or terminated or truncated:
                self.frames.append(self._frame())
            if terminated or truncated:
                self._filming = False
        return out


class EvaluationVideos:
    """Films the first episode of every `video_every`-th evaluation (none with video_every=0) into
    `<run dir>/videos/step_<step>.mp4` and hands each video to the run's loggers. Its frames (a GL
    context and MuJoCo's render context) are held from `open()` to `close()`: the trainer opens them
    as a run starts and closes them as it ends, however it ends."""

    def __init__(self, cfg, env, run_dir: Path):
        self.every = int(cfg.video_every)
        self.directory = Path(run_dir) / "videos"
        self._env, self._video = env, cfg.video
        self._frames = None
        if self.every:
            self.stride, self.fps = playback(env.steps_per_second, cfg.video.fps)
        self._filmed: FilmedEnv | None = None

    def open(self) -> None:
        """Start the renderer (before any training: a machine that cannot render says so then)."""
        if self.every and self._frames is None:
            self._frames = self._env.frames(self._video.width, self._video.height, self._video.camera)

    def env_for(self, env, eval_index: int):
        """The env evaluation `eval_index` (0, 1, ...) plays in: filmed at every `every`-th."""
        if not self.every or (eval_index + 1) % self.every:
            return env
        self._filmed = FilmedEnv(env, self._frames.frame, self.stride)
        return self._filmed

    def finish(self, step: int, loggers) -> Path | None:
        """Write the video the last evaluation filmed, if it filmed one; returns its path."""
        filmed, self._filmed = self._filmed, None
        if filmed is None or not filmed.frames:
            return None
        frames = np.stack(filmed.frames)
        path = write_video(self.directory / f"step_{step}.mp4", frames, self.fps)
        loggers.video(path, frames, self.fps, step)
        return path

    def close(self) -> None:
        """Release the renderer; `open()` starts another."""
        self._filmed = None
        if self._frames is not None:
            self._frames, frames = None, self._frames
            frames.close()


def write_video(path: Path, frames: np.ndarray, fps: float) -> Path:
    """frames [T, H, W, 3] uint8 -> `path` (.mp4 or .gif by its suffix), written beside and renamed."""
    path = Path(path)
    kind = path.suffix.lstrip(".").lower()
    if kind not in FORMATS:
        raise ConfigError(f"video: cannot write {path.name}: the formats are {', '.join(FORMATS)}")
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.stem}.{os.getpid()}.tmp{path.suffix}")  # ffmpeg reads the format off the suffix
    try:
        if kind == "gif":
            tmp.write_bytes(gif_bytes(frames, fps))
        else:
            _write_mp4(tmp, frames, fps)
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
    return path


def _write_mp4(path: Path, frames: np.ndarray, fps: float) -> None:
    import imageio.v2 as imageio

    # yuv420p: the pixel format every player reads; macro_block_size=2: even sides kept as they are
    with imageio.get_writer(path, format="FFMPEG", fps=fps, codec="libx264", quality=7, pixelformat="yuv420p",
                            macro_block_size=2, ffmpeg_log_level="error") as writer:
        for frame in frames:
            writer.append_data(frame)


GIF_COLOURS = 64


def gif_bytes(frames: np.ndarray, fps: float) -> bytes:
    """An animated GIF that loops: one palette of GIF_COLOURS for every frame, taken from a sample of
    them, without dithering (dithered noise defeats GIF's compression: a third larger here). GIF counts
    delays in hundredths of a second."""
    from PIL import Image

    sample = Image.fromarray(np.concatenate(list(frames[::max(1, len(frames) // 8)]), axis=0))
    palette = sample.quantize(colors=GIF_COLOURS, method=Image.Quantize.MAXCOVERAGE)  # keeps the small bodies' colours
    images = [Image.fromarray(f).quantize(palette=palette, dither=Image.Dither.NONE) for f in frames]
    buffer = io.BytesIO()
    delay_ms = 10 * max(2, round(100 / fps))  # browsers slow delays under 20 ms down to 100 ms
    images[0].save(buffer, format="GIF", save_all=True, append_images=images[1:], duration=delay_ms, loop=0)
    return buffer.getvalue()


def tensorboard_video(tag: str, frames: np.ndarray, fps: float, step: int):
    """The summary `SummaryWriter.add_video` writes (an animated GIF in an image), made with Pillow."""
    from tensorboard.compat.proto.summary_pb2 import Summary

    t, h, w, c = frames.shape
    image = Summary.Image(height=h, width=w, colorspace=c, encoded_image_string=gif_bytes(frames, fps))
    return Summary(value=[Summary.Value(tag=tag, image=image)])


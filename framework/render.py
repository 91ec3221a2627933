"""Watch a run's policy: its latest checkpoint played for a few episodes into a video.

    python -m framework.render runs/2026-12-21_cheetah                     # 1 episode -> <run>/videos/render_...mp4
    python -m framework.render runs/mine episodes=3 format=gif policy=critic video.width=160 video.height=120

A finished or unfinished run (a live one too: its checkpoint is replaced atomically). Keys:
`episodes` (1), `format` mp4 | gif, `policy` greedy (what the run evaluates: the actor's greedy
actions, or the critic's for agents without an actor) | critic (the critic's own greedy actions, of an
agent with an actor: the actor's lag seen, not only read in eval_return_critic_greedy), `out` (the file;
default `<run dir>/videos/render_step_<step>_<policy>.<format>`), `device` (auto), and the run's
`video.*` keys (framework/video.py; the run's own values by default). The episodes are those of the
evaluation at the checkpoint's step (its seeds: episode e starts where that evaluation's episode e
started), so `episodes=<eval_episodes>` reproduces that row of metrics.csv, eval_return_mean and (with
policy=critic) eval_return_critic_greedy; episodes beyond eval_episodes go on with the next
evaluation's seeds. A checkpoint between evaluations (checkpoint_every) plays the next evaluation's
episodes. Prints the file and the returns. Bad input (no checkpoint, a run of another version, an
env that cannot render) is one line, exit code 2.
"""
from __future__ import annotations

import dataclasses
import sys
from pathlib import Path

import numpy as np
from omegaconf import OmegaConf

from framework import api
from framework.arguments import parse
from framework.envs import make_env
from framework.errors import ConfigError, asks_for_help
from framework.keys import one_of, positive_int, text
from framework.sources import EVAL_EPISODES, episode_seed
from framework.train import Trainer, evaluate, greedy_policy
from framework.video import FORMATS, FilmedEnv, VideoKeys, playback, write_video

KEYS = {"episodes": positive_int, "format": one_of(*FORMATS), "policy": one_of("greedy", "critic"), "out": text,
        "device": one_of("auto", "cpu", "cuda"),
        **{f"video.{f.name}": f.metadata["check"] for f in dataclasses.fields(VideoKeys)}}
USAGE = "usage: python -m framework.render <run dir> [episodes=1] [format=mp4|gif] [policy=greedy|critic] [out=FILE]"


def load(run_dir: Path, device: str) -> Trainer:
    """The run's config and its latest checkpoint, in a Trainer that never trains (its source is loaded
    too: an offline agent sees observations normalised as it learnt them)."""
    try:
        cfg = api.resume_config(run_dir, [f"device={device}"])
        trainer = Trainer(cfg, run_dir)
        trainer.load_checkpoint()
    except ConfigError as e:  # the run's own checks, said for this command
        raise ConfigError(str(e).removeprefix("resume: ")) from None
    return trainer


def evaluation_index(state) -> int:
    """The index of the evaluation at the checkpoint's step (the last metrics row, where it is that
    step's), else of the next one (framework.train.evaluate's `eval_index`)."""
    evaluated_here = bool(state.metrics) and state.metrics[-1]["step"] == state.step
    return len(state.metrics) - 1 if evaluated_here else len(state.metrics)


def render(run_dir: str | Path, episodes: int = 1, format: str | None = None, policy: str = "greedy",
           out: str | Path | None = None, device: str = "auto", video: dict | None = None) -> tuple[Path, list[float]]:
    """Play the run's latest checkpoint for `episodes` episodes into one video; (its path, the returns).
    The format is `format`, else `out`'s suffix, else mp4."""
    run_dir = Path(run_dir)
    if out is not None and Path(out).suffix.lstrip(".").lower() not in FORMATS:
        raise ConfigError(f"out={out}: the file must end in {' or '.join('.' + f for f in FORMATS)}")
    suffix = Path(out).suffix.lstrip(".").lower() if out is not None else None
    if format is not None and suffix is not None and format != suffix:
        raise ConfigError(f"format={format} but out={out} ends in .{suffix}: give one of them")
    format = format or suffix or "mp4"
    with load(run_dir, device) as trainer:  # its envs are not the filmed one: closed at once
        cfg, agent = trainer.cfg, trainer.agent
    size = {**OmegaConf.to_container(cfg.video), **(video or {})}
    if policy == "critic" and not (hasattr(agent, "act_critic_greedy") and getattr(agent, "actor", None) is not None):
        raise ConfigError(f"policy=critic: algo={cfg.algo} has no actor (its greedy policy is its critic's); "
                          "use policy=greedy")
    act = agent.act_critic_greedy if policy == "critic" else greedy_policy(agent)
    env = make_env(cfg.env, episode_seed(cfg.seed, EVAL_EPISODES, 0), cfg.action_space, render=True,
                   width=size["width"], height=size["height"])
    stride, fps = playback(env.steps_per_second, size["fps"])
    one = OmegaConf.merge(cfg, {"eval_episodes": 1})  # episode e: the seed of that evaluation's episode e
    first = evaluation_index(trainer.state) * cfg.eval_episodes
    films, returns = [], []
    try:
        frames = env.frames(size["width"], size["height"], size["camera"])
        try:
            for e in range(episodes):
                filmed = FilmedEnv(env, frames.frame, stride)
                returns.append(float(evaluate(act, filmed, one, first + e, trainer.source.eval_obs)[0]))
                films.append(np.stack(filmed.frames))
        finally:
            frames.close()
    finally:
        env.close()
    step = trainer.state.step
    path = Path(out) if out else run_dir / "videos" / f"render_step_{step}_{policy}.{format}"
    return write_video(path, np.concatenate(films), fps), returns


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if asks_for_help(argv):
        print(f"{USAGE}\n\n{__doc__.strip()}")
        return 0
    try:
        if not argv or "=" in argv[0]:
            raise ConfigError(f"the first argument is the run directory; {USAGE}")
        run_dir = Path(argv[0])
        if not (run_dir / "checkpoint.pt").is_file():
            raise ConfigError(f"{run_dir} has no checkpoint.pt: pass the directory of a run that has written one")
        values, _ = parse(argv[1:], KEYS)
        video = {k.removeprefix("video."): v for k, v in values.items() if k.startswith("video.")}
        options = {k: v for k, v in values.items() if not k.startswith("video.")}
        path, returns = render(run_dir, video=video, **options)
    except ConfigError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    print(path)
    print("returns: " + ", ".join(f"{r:.1f}" for r in returns) + f" (mean {np.mean(returns):.1f})")
    return 0


if __name__ == "__main__":
    sys.exit(main())

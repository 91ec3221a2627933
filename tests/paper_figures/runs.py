"""Tiny real runs for the figure scripts' tests: a few seconds each on one core."""
from pathlib import Path

from paper_figures import common

TINY = ["env.action_repeat=8", "critic.ensemble=2", "critic.hidden=32", "actor.hidden=32", "batch_size=32",
        "warmup_steps=100", "total_steps=250", "eval_every=125", "eval_episodes=1", "threads=1", "progress=false"]
# The evaluations of a TINY run, in environment steps: agent steps 125 and 250 at action repeat 8.
TINY_ENV_STEPS = [1000, 2000]


def tiny_job(root: Path, name: str, *overrides: str, env: str = "cartpole_swingup") -> common.Job:
    return common.Job(root / name, [f"env={env}", *TINY, *overrides])


def make_runs(root: Path, variants: dict[str, list[str]], seeds=(0, 1), env: str = "cartpole_swingup") -> Path:
    """One run per (variant, seed) under root/<variant>/s<seed>; returns root."""
    jobs = [tiny_job(root, f"{name}/s{seed}", *overrides, f"seed={seed}", env=env)
            for name, overrides in variants.items() for seed in seeds]
    common.ensure_runs(jobs)
    return root

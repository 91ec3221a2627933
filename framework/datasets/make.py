"""`python -m framework.datasets make`: datasets from this framework's own DecQN_N behaviour policies.

The way Beeson et al. 2024 made theirs: a DecQN_N agent is trained online (framework.api.run) and a
callback snapshots its policy at every evaluation (`<behaviour run>/snapshots/`, with each
snapshot's evaluation return in `snapshots/index.json`), or `behaviour=<run dir>` reuses such a run.
    expert   the snapshot with the highest evaluation return (at the paper's scale, the final policy
             to within evaluation noise; on a short run, the best policy it reaches)
    medium   the earliest snapshot whose evaluation return is within [1/3, 1/2] of the expert's
             (none in that band: the one closest to 0.4 of it); the rule and the chosen steps are
             recorded in the metadata
    random   uniformly random bins
    medium-expert         medium and expert, half of the transitions each
    random-medium-expert  random, medium and expert in `proportions` (default equal thirds)
Collection: the snapshot acts greedily and each dimension independently takes a uniformly random
bin with probability `noise` (default 0.05, the behaviour agent's own final exploration rate,
explore.epsilon_min). Whole episodes are collected; the last one is cut at `transitions` (stored
without an end flag, so it bootstraps like a time limit). Reference returns: the mean over
`ref_episodes` (>= 10) episodes of uniformly random play (ref_min_score) and of the expert
snapshot acting greedily (ref_max_score), measured at generation.
"""
from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import torch
from omegaconf import OmegaConf

from framework import arguments, keys, runner
from framework.build import build_agent
from framework.datasets import store
from framework.datasets.naming import LEVELS, dataset_id, env_name
from framework.datasets.references import PUBLISHED
from framework.envs import make_env
from framework.errors import ConfigError
from framework.results import atomic_write, atomic_write_text

MAKE_LEVELS = LEVELS
DEFAULT_TRANSITIONS = {"random-medium-expert": 200_000}  # Beeson's erratum; 1M for the others
DEFAULTS = {"env": None, "level": None, "transitions": None, "seed": 0, "noise": 0.05,
            "proportions": "1/3,1/3,1/3", "behaviour": None, "behaviour_steps": 1_000_000, "ref_episodes": 10,
            "data_path": None, "overwrite": False, "version": 0, "threads": None, "allow_weak_expert": False}
SNAPSHOTS = "snapshots"


def check_proportions(key: str, value) -> None:
    try:
        parts = [eval_fraction(str(p)) for p in (value if isinstance(value, list) else str(value).split(","))]
        assert len(parts) == 3 and all(p >= 0 for p in parts) and sum(parts) > 0
    except (ValueError, AssertionError, ZeroDivisionError):
        raise ConfigError(f"{key} must be three non-negative numbers random,medium,expert "
                          f"(e.g. 0.2,0.4,0.4), got {value!r}") from None


MAKE_KEYS = {"env": keys.text, "level": keys.one_of(*MAKE_LEVELS), "transitions": keys.optional(keys.int_at_least(1)),
             "seed": keys.int_at_least(0), "noise": keys.number_in(0.0, 1.0, low_open=False),
             "proportions": check_proportions, "behaviour": keys.optional(keys.text),
             "behaviour_steps": keys.int_at_least(1), "ref_episodes": keys.int_at_least(10),
             "data_path": keys.optional(keys.text), "overwrite": keys.boolean, "version": keys.int_at_least(0),
             "threads": keys.optional(keys.positive_int), "allow_weak_expert": keys.boolean}


def parse_args(argv: list[str]) -> tuple[dict, list[str]]:
    """key=value arguments -> (make's settings, overrides for the behaviour run: `behaviour.<key>=...`)."""
    try:
        given, forwarded = arguments.parse(argv, MAKE_KEYS, forward=lambda key: key.startswith("behaviour."),
                                           otherwise=f"keys: {', '.join(DEFAULTS)}, behaviour.<key>")
    except ConfigError as e:
        raise ConfigError(f"make: {e}") from None
    s = {**DEFAULTS, **given}
    if s["env"] is None:
        raise ConfigError("make: env=<task> is required, e.g. env=cheetah_run")
    if s["level"] is None:
        raise ConfigError(f"make: level must be one of {', '.join(MAKE_LEVELS)}, got None")
    s["transitions"] = s["transitions"] or DEFAULT_TRANSITIONS.get(s["level"], 1_000_000)
    parts = [eval_fraction(str(p)) for p in (s["proportions"] if isinstance(s["proportions"], list)
                                             else s["proportions"].split(","))]
    s["proportions"] = [p / sum(parts) for p in parts]
    return s, [arg.removeprefix("behaviour.") for arg in forwarded]


def eval_fraction(text: str) -> float:
    num, _, den = text.strip().partition("/")
    return float(num) / float(den) if den else float(num)


def level_parts(level: str, transitions: int, proportions: list[float]) -> dict[str, int]:
    """Transitions per component policy for a level (they sum to `transitions`)."""
    if level in ("random", "medium", "expert"):
        return {level: transitions}
    names = ["medium", "expert"] if level == "medium-expert" else ["random", "medium", "expert"]
    weights = [0.5, 0.5] if level == "medium-expert" else proportions
    counts = [int(transitions * w) for w in weights]
    counts[-1] += transitions - sum(counts)
    return {n: c for n, c in zip(names, counts) if c > 0}


# -- the behaviour run ---------------------------------------------------------------------------------
class Snapshotter:
    """An api callback: after each evaluation, save the policy's networks and its evaluation return."""

    def __init__(self, run_dir: Path):
        self.dir = Path(run_dir) / SNAPSHOTS
        index_file = self.dir / "index.json"  # a resumed run keeps the snapshots it already took
        self.index: list[dict] = json.loads(index_file.read_text()) if index_file.is_file() else []

    def __call__(self, event) -> None:
        self.dir.mkdir(parents=True, exist_ok=True)
        agent = event.agent
        nets = {"critic": agent.critic.state_dict()}
        if getattr(agent, "actor", None) is not None:
            nets["actor"] = agent.actor.state_dict()
        name = f"step_{event.step}.pt"
        atomic_write(self.dir / name, lambda f: torch.save(nets, f))
        self.index = [r for r in self.index if r["step"] < event.step]
        self.index.append({"step": event.step, "eval_return": float(event.row["eval_return_mean"]), "file": name})
        atomic_write_text(self.dir / "index.json", json.dumps(self.index, indent=1))


def behaviour_config(s: dict, overrides: list[str]):
    return runner.compose(["algo=decqn", f"env={s['env']}", f"seed={s['seed']}",
                           f"total_steps={s['behaviour_steps']}", "progress=false",
                           *([f"threads={s['threads']}"] if s["threads"] else []), *overrides])


def ensure_behaviour(s: dict, overrides: list[str], run_dir: Path) -> None:
    """The default behaviour run at `run_dir`: kept when it has finished, resumed from its checkpoint
    when it has not (a killed `make`), started when there is none (framework.api.ensure_run). A run
    there made with other keys (beyond the budget and machine keys) is refused rather than silently used."""
    cfg = behaviour_config(s, overrides)
    hint = f"pass behaviour={run_dir} to use it, or move it away"
    messages = {"finished": f"make: reusing the behaviour run {run_dir}",
                "unfinished": f"make: resuming the behaviour run {run_dir} ({s['behaviour_steps']} env steps)",
                "missing": f"make: training the DecQN_N behaviour agent into {run_dir} ({s['behaviour_steps']} env steps)"}
    try:
        runner.ensure_run(run_dir, cfg, callbacks=[Snapshotter(run_dir)], hint=hint,
                          on_state=lambda state: print(messages[state], file=sys.stderr))
    except ConfigError as e:
        raise ConfigError(f"make: the behaviour run {e}") from None


def behaviour_snapshots(run_dir: Path, s: dict) -> tuple[object, list[dict]]:
    """(the run's config, its snapshot index), refusing a run of another task or one without snapshots."""
    config_file, index_file = run_dir / "config.yaml", run_dir / SNAPSHOTS / "index.json"
    if not config_file.is_file() or not index_file.is_file():
        raise ConfigError(f"make: behaviour={run_dir} is not a behaviour run made by make "
                          f"(needs config.yaml and {SNAPSHOTS}/index.json)")
    cfg = OmegaConf.load(config_file)
    if env_name(cfg.env) != s["env"]:
        raise ConfigError(f"make: behaviour={run_dir} was trained on env={env_name(cfg.env)}, not env={s['env']}")
    return cfg, json.loads(index_file.read_text())


def choose_policies(index: list[dict]) -> dict[str, dict]:
    """expert: the best evaluation; medium: the earliest in [1/3, 1/2] of it, else the closest to 0.4 of it."""
    expert = max(index, key=lambda r: (r["eval_return"], r["step"]))
    top = expert["eval_return"]
    band = [r for r in index if top / 3 <= r["eval_return"] <= top / 2]
    medium = min(band, key=lambda r: r["step"]) if band else min(index, key=lambda r: abs(r["eval_return"] - 0.4 * top))
    return {"expert": expert, "medium": medium}


def restore_policy(cfg, run_dir: Path, snapshot: dict, env):
    agent = build_agent(cfg, env, torch.device("cpu"))
    nets = torch.load(run_dir / SNAPSHOTS / snapshot["file"], map_location="cpu", weights_only=True)
    agent.critic.load_state_dict(nets["critic"])
    if "actor" in nets:
        agent.actor.load_state_dict(nets["actor"])
    return agent


def check_references(ref_min: float, ref_max: float, expert: dict, behaviour_dir: Path) -> None:
    """Normalised scores need an expert above random play: a behaviour run that learnt nothing
    (a short run on a hard task) would make every score meaningless, or flip its sign."""
    if not ref_max > ref_min:
        raise ConfigError(f"make: the expert snapshot (step {expert['step']} of {behaviour_dir}) returns "
                          f"{ref_max:.2f} acting greedily, not above uniform random play's {ref_min:.2f}: no "
                          "normalised score can come from it; train longer (behaviour_steps) or pass another "
                          "behaviour=<run dir>. Nothing was written")


# -- collection ----------------------------------------------------------------------------------------
def play(env, act, transitions: int | None, episodes: int | None, seed_base: int):
    """Whole episodes of `act(obs) -> bins` until `transitions` (the last one cut there) or `episodes`.
    -> (per-episode observations, bins, rewards, terminations, truncations, returns)"""
    out = {"obs": [], "bins": [], "reward": [], "terminated": [], "truncated": [], "returns": []}
    total = 0
    while (transitions is None or total < transitions) and (episodes is None or len(out["returns"]) < episodes):
        obs, _ = env.reset(seed=seed_base + len(out["returns"]))
        seq, bins, rewards, terms, truncs, done = [obs], [], [], [], [], False
        while not done and (transitions is None or total < transitions):
            action = act(obs)
            obs, reward, terminated, truncated, _ = env.step(action)
            seq.append(obs), bins.append(action), rewards.append(reward), terms.append(terminated)
            truncs.append(truncated)
            total += 1
            done = terminated or truncated
        for key, value in zip(("obs", "bins", "reward", "terminated", "truncated"), (seq, bins, rewards, terms, truncs)):
            out[key].append(np.asarray(value))
        out["returns"].append(float(np.sum(rewards)))
    return out


def make(s: dict, behaviour_overrides: list[str]) -> Path:
    """Collect and store the dataset `s` describes (`parse_args`'s settings; the behaviour run trained first where
    missing, with `behaviour_overrides`); returns its Minari data directory."""
    root = store.data_root(s["data_path"])
    name = dataset_id(s["env"], s["level"], s["version"])
    if s["threads"]:  # collection too: one action at a time, where extra threads only wait on each other
        torch.set_num_threads(s["threads"])
    if (root / name).exists() and not s["overwrite"]:
        raise ConfigError(f"make: dataset {name} already exists in {root}; pass overwrite=true to replace it")
    env_cfg = runner.compose(["algo=decqn", f"env={s['env']}", *behaviour_overrides]).env
    parts = level_parts(s["level"], s["transitions"], s["proportions"])
    rng = np.random.default_rng(np.random.SeedSequence([s["seed"], 7]))
    env = make_env(env_cfg, 0)

    policies, chosen, behaviour_dir, cfg = {}, {}, None, None
    if set(parts) - {"random"}:
        if s["behaviour"]:
            behaviour_dir = Path(s["behaviour"])
            cfg, index = behaviour_snapshots(behaviour_dir, s)
        else:
            behaviour_dir = root / "behaviour" / f"{s['env']}-decqn-s{s['seed']}"
            ensure_behaviour(s, behaviour_overrides, behaviour_dir)
            cfg, index = behaviour_snapshots(behaviour_dir, s)
        chosen = choose_policies(index)
        policies = {k: restore_policy(cfg, behaviour_dir, chosen[k], env) for k in ("medium", "expert")}

    def noisy(agent):
        return lambda obs: agent.act(obs, s["noise"], rng)

    def random_play(obs):
        return env.random_action(rng)

    acts = {"random": random_play, **{k: noisy(a) for k, a in policies.items()}}
    collected = [play(env, acts[k], n, None, seed_base=1_000_000 * (i + 1) + s["seed"] * 10_000)
                 for i, (k, n) in enumerate(parts.items())]
    episode_obs = [o for c in collected for o in c["obs"]]
    bins = np.concatenate([b for c in collected for b in c["bins"]])
    flat = {k: np.concatenate([x for c in collected for x in c[k]]) for k in ("reward", "terminated", "truncated")}
    episodes = store.Episodes(obs=np.empty((0, env.obs_dim)), next_obs=np.empty((0, env.obs_dim)),
                              action=env.bin_values[np.arange(env.n_dims), bins].astype(np.float32),
                              reward=flat["reward"].astype(np.float64), terminated=flat["terminated"].astype(bool),
                              truncated=flat["truncated"].astype(bool),
                              lengths=np.array([len(o) - 1 for o in episode_obs], np.int64))

    # Reference returns, measured now on evaluation seeds of their own.
    ref_min = float(np.mean(play(env, random_play, None, s["ref_episodes"], 2_000_000_000)["returns"]))
    if "expert" in policies:
        greedy = policies["expert"]
        ref_max = float(np.mean(play(env, lambda o: greedy.act(o, evaluate=True), None, s["ref_episodes"],
                                     2_000_000_000)["returns"]))
        if not s["allow_weak_expert"]:
            check_references(ref_min, ref_max, chosen["expert"], behaviour_dir)
    else:  # a random-only dataset has no expert of its own: the published one where there is one
        ref_max = PUBLISHED.get(s["env"], (None, float("nan")))[1]
    published = PUBLISHED.get(s["env"])
    meta = {"env": s["env"], "env_config": OmegaConf.to_container(env_cfg, resolve=True), "bins": int(env.bins),
            "level": s["level"], "size": int(len(bins)), "parts": parts, "seed": s["seed"], "noise": s["noise"],
            "proportions": s["proportions"] if s["level"] == "random-medium-expert" else None,
            "behaviour_run": str(behaviour_dir) if behaviour_dir else None, "behaviour_algo": "decqn",
            "policies": {k: {"step": v["step"], "eval_return": v["eval_return"]} for k, v in chosen.items()},
            "medium_rule": "earliest snapshot with eval return in [1/3, 1/2] of the best, else closest to 0.4 of it",
            "ref_episodes": s["ref_episodes"],
            "published_ref_min_score": published[0] if published else None,
            "published_ref_max_score": published[1] if published else None}
    data_dir = store.write(name, root, episode_obs, episodes, obs_dim=env.obs_dim, action_low=env.action_low,
                           action_high=env.action_high, ref_min_score=ref_min, ref_max_score=ref_max,
                           framework_meta=meta, overwrite=s["overwrite"],
                           description=f"{s['level']} data on {s['env']} from DecQN_N behaviour policies "
                                       "(dac-framework make)")
    print(f"make: wrote {name} ({len(bins)} transitions, {len(episode_obs)} episodes, references "
          f"{ref_min:.1f} / {ref_max:.1f}) to {data_dir.parent}", file=sys.stderr)
    return data_dir

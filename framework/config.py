"""Composing a run's config and checking it before any work starts: one ConfigError line per problem.

`compose(overrides)` is the config `python -m framework <overrides>` runs; `validate(cfg)` checks its
values (framework.build.check_buildable then builds the env and the strategy's conditioning for it).
"""
from __future__ import annotations

import copy
import difflib
import pickle
import threading
from contextlib import contextmanager
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Sequence

from hydra import compose as hydra_compose
from hydra import initialize_config_dir
from hydra.core.config_store import ConfigStore
from hydra.core.global_hydra import GlobalHydra
from hydra.core.override_parser.overrides_parser import OverridesParser
from hydra.errors import HydraException
from omegaconf import DictConfig, OmegaConf, open_dict
from omegaconf.errors import OmegaConfBaseException

# Importing the pieces registers them and declares their keys, for the checks and the `pieces` config.
import framework.agents  # noqa: F401  (the agents, their rules, loss terms and critic backbones)
import framework.datasets.source  # noqa: F401  (the dataset source)
import framework.loggers  # noqa: F401  (the loggers, and the video and wandb keys)
import strategies  # noqa: F401  (the strategies)
from framework import keys, naming
from framework.agents import needed_action_space
from framework.datasets.load import recorded_env
from framework.envs import ACTION_SPACES, env_bins
from framework.errors import ConfigError, Problems
from framework.hardware import resolve_device
from framework.loggers import check_logger
from framework.nets import check_precision
from framework.registry import ACTOR_RULES, AGENTS, EXTRA_LOSSES, STRATEGIES
from framework.resolution import check_run as check_resolution

OFFLINE_PRESETS = "bc, dac_ac_bc, dac_ddpg_bc, decqn_cql, decqn_iql"

CONF_DIR = Path(__file__).parent / "conf"
GROUPS = ("algo", "env", "strategy")
_HYDRA_LOCK = threading.Lock()  # Hydra's compose API keeps global state


def store_piece_keys() -> None:
    """The pieces' own keys (framework/keys.py) as the config `pieces` that conf/config.yaml's defaults
    list names: stored on import, for Hydra's command line, and again before each compose, so a piece
    declared since (a researcher's own module) is composed too."""
    ConfigStore.instance().store(name="pieces", node=keys.declared_defaults())


store_piece_keys()
# conf/config.yaml names a run's directory with it: <algo>_<strategy>[_k<k>]_<env>_s<seed> (framework.naming).
OmegaConf.register_new_resolver(
    "run_label", lambda algo, strategy, *, _root_: naming.run_label(_root_, algo, strategy), replace=True)


def group_options(group: str) -> list[str]:
    return sorted(p.stem for p in (CONF_DIR / group).glob("*.yaml"))


def leaf_keys(cfg) -> list[str]:
    """Every key path of a config ("critic", "critic.lr", ...), without resolving interpolations."""
    def walk(node: dict, prefix: str) -> list[str]:
        keys = []
        for key, value in node.items():
            keys.append(f"{prefix}{key}")
            if isinstance(value, dict):
                keys += walk(value, f"{prefix}{key}.")
        return keys

    return walk(OmegaConf.to_container(cfg, resolve=False), "")


def unknown_key_error(key: str, known: list[str], otherwise: str = "see framework/conf/config.yaml") -> ConfigError:
    """The one error of every command for a key it does not read: the closest known key, else `otherwise`."""
    close = difflib.get_close_matches(key, known, n=1)
    hint = f"did you mean '{close[0]}'?" if close else otherwise
    return ConfigError(f"unknown key '{key}'; {hint}")


_PARSER = OverridesParser.create()


@lru_cache(maxsize=4096)
def _parsed(override: str):
    """One override parsed (Hydra parses each on its own): a few ms each, and a sweep's jobs repeat them."""
    return _PARSER.parse_overrides([override])[0]


def parse_overrides(overrides: Sequence[str]) -> list:
    """Hydra's parsed overrides, or a one-line ConfigError."""
    try:
        return [_parsed(o) for o in overrides]
    except HydraException as e:
        raise ConfigError(f"cannot parse the command line: {str(e).splitlines()[0]}") from None


def check_group_choice(group: str, value: str) -> None:
    allowed = group_options(group)
    if value not in allowed:
        raise ConfigError(f"unknown {group} '{value}'; allowed: {', '.join(allowed)}")


def owners_of(key: str) -> list[str]:
    """The options of the group a key `<group>.<rest>` names whose files hold <rest> (strategy.measure:
    adaptive, adaptive_weights); [] for any other key."""
    group, _, rest = key.partition(".")
    if group not in GROUPS or not rest:
        return []
    return [name for name in group_options(group)
            if rest in leaf_keys(OmegaConf.load(CONF_DIR / group / f"{name}.yaml"))]


def _check_keys(pieces: DictConfig, parsed) -> None:
    """Every key the overrides set, add (+) or delete (~) is one the chosen pieces read: one problem
    per key. A key of another option of its group (strategy.measure without strategy=adaptive) is
    said to be that option's, not matched to a key of the chosen one."""
    choices = pieces.hydra.runtime.choices
    with open_dict(pieces):
        del pieces["hydra"]
    known = leaf_keys(pieces)
    problems = Problems()
    for o in parsed:
        key = o.key_or_group
        if key in GROUPS or key.startswith("hydra"):
            continue
        with problems.check():
            owners = owners_of(key) if key not in known else []
            if owners:
                group = key.split(".")[0]
                raise ConfigError(f"{key} is a key of {group}={' or '.join(owners)}, not of {group}={choices[group]} "
                                  f"(the one this command line composes): add {group}={owners[0]}")
            if key not in known:
                raise unknown_key_error(key, known)
            if o.input_line.startswith("~"):
                raise ConfigError(f"cannot delete '{key}' (~{key}): every key is read by the framework; set it instead")
    problems.raise_any()


@contextmanager
def _hydra_on_our_configs():
    """Hydra's compose API on framework/conf, also from inside a running Hydra app (whose global
    state is put back afterwards)."""
    with _HYDRA_LOCK:
        store_piece_keys()
        outer = GlobalHydra.instance().hydra if GlobalHydra.instance().is_initialized() else None
        GlobalHydra.instance().clear()
        try:
            with initialize_config_dir(config_dir=str(CONF_DIR), version_base=None):
                yield
        finally:
            if outer is not None:
                GlobalHydra.instance().initialize(outer)


def dataset_env_overrides(parsed) -> list[str]:
    """With `dataset=` and no env key on the command line, the env a dataset made here was collected on
    (`env=<task>` where framework/conf/env has it, with its recorded bins and action repeat); []
    otherwise, and for a dataset from elsewhere or one not found (the dataset source says why, later)."""
    keys = {o.key_or_group: o for o in parsed}
    if "dataset" not in keys or keys["dataset"].is_sweep_override() or not keys["dataset"].value():
        return []
    if any(k == "env" or k.startswith("env.") for k in keys):
        return []
    data_path = keys["offline.data_path"].value() if "offline.data_path" in keys else None
    made_on = recorded_env(str(keys["dataset"].value()), data_path)
    if made_on is None or made_on["env"] not in group_options("env"):
        return []
    recorded = made_on.get("env_config") or {}
    return [f"env={made_on['env']}", *(f"env.{k}={v}" for k, v in sorted(recorded.items()) if k in ("bins", "action_repeat"))]


_default_config: DictConfig | None = None


def with_added_defaults(saved: DictConfig) -> DictConfig:
    """A run's saved config, in place, with every key added to the framework since the run was made
    set to its default, which by the project's rule keeps the earlier arithmetic. A piece's own keys
    (env.*, strategy.*) come with the piece, so they are left as saved."""
    global _default_config
    if _default_config is None:
        _default_config = compose([])
    for key in sorted(set(leaf_keys(_default_config)) - set(leaf_keys(saved))):
        if key.split(".")[0] not in ("env", "strategy", "resume", "out_dir"):
            OmegaConf.update(saved, key, OmegaConf.select(_default_config, key), force_add=True)
    return saved


@dataclass
class _Job:
    """One job's overrides, parsed and checked for what needs no composition (sweeps, group choices)."""
    parsed: list
    overrides: list[str]        # what Hydra composes: the job's own, the dataset's env, out_dir=null
    group_overrides: list[str]  # algo=, env=, strategy=
    adds_or_deletes: bool       # a +key or ~key: Hydra's own composition, every key checked first


def _job(overrides: Sequence[str]) -> _Job:
    parsed = parse_overrides(overrides)
    parsed += parse_overrides(dataset_env_overrides(parsed))
    problems = Problems()
    for o in parsed:
        with problems.check():
            if o.is_sweep_override():
                raise ConfigError(f"'{o.input_line}' is a sweep; pass one value per job")
            if o.key_or_group in GROUPS:
                check_group_choice(o.key_or_group, str(o.value()))
    problems.raise_any()
    lines = [o.input_line for o in parsed]
    if not any(o.key_or_group == "out_dir" for o in parsed):
        lines.append("out_dir=null")
    return _Job(parsed, lines, [o.input_line for o in parsed if o.key_or_group in GROUPS],
                any(o.input_line.startswith(("+", "~")) for o in parsed))


def _compose_job(job: _Job) -> DictConfig:
    """Hydra's composition of one job (inside _hydra_on_our_configs), a key it lacks a ConfigError."""
    def compose_checking_keys() -> DictConfig:
        # Keys are checked against the config the chosen pieces compose, so a misspelt key gets a
        # suggestion instead of Hydra's "Could not override", and an added key must be one they read.
        _check_keys(hydra_compose("config", overrides=job.group_overrides, return_hydra_config=True),
                    job.parsed)
        return hydra_compose("config", overrides=job.overrides)

    try:
        if job.adds_or_deletes:
            return compose_checking_keys()
        try:  # Hydra itself refuses a key the config lacks: one compose suffices when all is well
            return hydra_compose("config", overrides=job.overrides)
        except HydraException:
            return compose_checking_keys()  # the did-you-mean, or Hydra's own error again
    except HydraException as e:
        raise ConfigError(str(e).strip().splitlines()[0]) from None


def compose(overrides: Sequence[str]) -> DictConfig:
    """The config `python -m framework <overrides>` would run (one job, no sweeps), its keys checked.

    `out_dir` stays unset (None) unless an override names it: outside Hydra nothing provides it."""
    return compose_all([overrides])[0]


def _conf_fingerprint() -> tuple:
    """What a composition reads besides its job: every config file (its path, size and modification
    time) and the pieces' declared keys (the `pieces` config)."""
    files = tuple((str(path.relative_to(CONF_DIR)), stat.st_size, stat.st_mtime_ns)
                  for path in sorted(CONF_DIR.rglob("*.yaml")) for stat in [path.stat()])
    return str(CONF_DIR), files, repr(keys.declared_defaults())


_KEPT: dict = {}


def _kept_compositions() -> dict:
    """The compositions this process has made, while nothing they read has changed since: a config file
    edited or added, or a piece declared since (a researcher's own module), starts them afresh. A
    study's trials and a figure's jobs, composed call after call, then pay for Hydra once per choice
    of pieces. Called under _HYDRA_LOCK."""
    fingerprint = _conf_fingerprint()
    if _KEPT.get("fingerprint") != fingerprint:
        _KEPT.clear()
        _KEPT.update(fingerprint=fingerprint, bases={}, env_nodes={}, templates={},
                     env_node_is_the_env_files=_env_node_is_the_env_files())
    return _KEPT


def _env_node_is_the_env_files() -> bool:
    """True where only the env group writes the `env` node: no preset or strategy file sets env keys
    or chooses an env, and no piece declares env keys. Then a job's `env` node is the one its env
    choice composes to whatever the other groups are (config.yaml and `pieces` are in every job)."""
    if "env" in keys.declared_defaults():
        return False
    for group in ("algo", "strategy"):
        for path in (CONF_DIR / group).glob("*.yaml"):
            loaded = OmegaConf.load(path)
            if "env" in loaded or any("env" in str(entry) for entry in loaded.get("defaults", [])):
                return False
    return True


def compose_all(jobs: Sequence[Sequence[str]]) -> list[DictConfig]:
    """`compose` of every job, at the cost of one Hydra composition per distinct choice of the other
    groups (algo=, strategy=) and one per distinct env= (a paper-scale figure's 390 jobs: 19), where
    the env node is the env file's alone (_env_node_is_the_env_files). Each job's values are then set
    as Hydra sets them (OmegaConf.update, in order); a job whose values do not apply that way (a key
    the config lacks, +key, ~key, hydra.*) is composed on its own, which also words its error. The
    compositions are kept for later calls (_kept_compositions)."""
    prepared = [_job(job) for job in jobs]
    cfgs = []
    with _hydra_on_our_configs():
        kept = _kept_compositions()
        if not kept["env_node_is_the_env_files"]:
            return [_compose_job(job) for job in prepared]
        bases: dict[tuple[str, ...], DictConfig] = kept["bases"]
        env_nodes: dict[str, DictConfig] = kept["env_nodes"]
        # a group combination's config, pickled in this process and never read from a file: loads copies it fastest
        templates: dict[tuple, bytes] = kept["templates"]
        for job in prepared:
            groups = [o.key_or_group for o in job.parsed if o.key_or_group in GROUPS]
            values = [o for o in job.parsed if o.key_or_group not in GROUPS]
            if job.adds_or_deletes or len(set(groups)) < len(groups) or any(
                    o.key_or_group.startswith("hydra") or o.package is not None for o in values):
                cfgs.append(_compose_job(job))
                continue
            others = tuple(line for line in job.group_overrides if not line.startswith("env="))
            env = next((line for line in job.group_overrides if line.startswith("env=")), "")
            try:
                if others not in bases:
                    bases[others] = hydra_compose("config", overrides=list(others))
                if env not in env_nodes:
                    env_nodes[env] = hydra_compose("config", overrides=[env] if env else []).env
                if (others, env) not in templates:
                    template = copy.deepcopy(bases[others])
                    with open_dict(template):
                        template.env = env_nodes[env]
                    templates[others, env] = pickle.dumps(template)
                cfg = pickle.loads(templates[others, env])
                for o in values:
                    OmegaConf.update(cfg, o.key_or_group, o.value(), merge=True)
                if not any(o.key_or_group == "out_dir" for o in values):
                    cfg.out_dir = None
            except (HydraException, OmegaConfBaseException):
                cfg = _compose_job(job)  # Hydra's own composition says what is wrong
            cfgs.append(cfg)
    return cfgs


def get(cfg: DictConfig, key: str):
    node = cfg
    for part in key.split("."):
        node = node[part]
    return node


# The core keys, those of the loop, the replay and the networks every agent builds, and their checks;
# each piece's own keys are declared beside it (framework/keys.py) and checked by keys.check_declared.
CORE_KEYS = {
    **{k: keys.positive_int for k in ("total_steps", "eval_every", "eval_episodes", "batch_size", "n_step",
                                      "replay_capacity", "checkpoint_every", "log_every", "critic.ensemble",
                                      "critic.hidden", "critic.layers", "actor.hidden", "actor.layers", "actor_freq")},
    **{k: keys.non_negative_int for k in ("warmup_steps", "seed", "k", "video_every")},
    "logger": check_logger,
    "gamma": keys.number_in(0.0, 1.0), "critic.tau": keys.number_in(0.0, 1.0),
    "critic.lr": keys.number_in(0.0, keys.INF), "actor.lr": keys.number_in(0.0, keys.INF),
    "updates_per_step": keys.number_in(0.0, keys.INF),
    "explore.epsilon_start": keys.number_in(0.0, 1.0, low_open=False),
    "explore.epsilon_min": keys.number_in(0.0, 1.0, low_open=False),
    "explore.epsilon_decay": keys.number_in(0.0, 1.0),
    **{k: keys.boolean for k in ("overwrite", "progress", "show_mask", "critic.layer_norm")},
    "compile": keys.boolean_or_auto,
    "critic.grad_clip": keys.optional(keys.number_in(0.0, keys.INF)),
}


def _check_action_space(cfg: DictConfig) -> None:
    """The agent kind (`agent`) acts in the declared `action_space`; a continuous agent takes no
    discrete-only piece (strategy, actor.rule, extra_losses)."""
    if cfg.action_space not in ACTION_SPACES:
        raise ConfigError(f"action_space must be one of {', '.join(ACTION_SPACES)}, got '{cfg.action_space}'")
    needed = needed_action_space(AGENTS.get(cfg.agent))
    which = f"agent={cfg.agent} (algo={cfg.algo})"
    if cfg.action_space != needed:
        raise ConfigError(f"action_space={cfg.action_space} does not fit {which}, which acts in action_space={needed}")
    if needed != "continuous":
        return
    if cfg.precision == "bf16" or cfg.compile is True:  # precision=auto and compile=auto mean fp32 eager for them
        raise ConfigError(f"precision={cfg.precision} compile={str(cfg.compile).lower()}: {which} runs fp32 "
                          "eager; precision=bf16 and compile=true apply to the template presets")
    if cfg.strategy.name != "empty":
        raise ConfigError(f"strategy={cfg.strategy.name} conditions discrete per-dimension critics; "
                          f"{which} takes strategy=empty")
    if cfg.actor.rule != "none":
        raise ConfigError(f"actor.rule={cfg.actor.rule} is a discrete-action rule; {which} takes actor.rule=none")
    if len(cfg.extra_losses):
        raise ConfigError(f"extra_losses={list(cfg.extra_losses)} are discrete-critic terms; "
                          f"{which} takes extra_losses=[]")


def _check_offline(cfg: DictConfig) -> None:
    """Offline pieces (a loss term or agent with `offline = True`) need `dataset=`, and `dataset=` needs
    one; actor-side terms need an actor; the actor-only agent takes actor-side terms alone."""
    agent_class = AGENTS.get(cfg.agent)
    terms = [EXTRA_LOSSES.get(name) for name in cfg.extra_losses]
    offline = getattr(agent_class, "offline", False) or any(getattr(t, "offline", False) for t in terms)
    which = f"algo={cfg.algo}"
    if cfg.dataset is not None and (not isinstance(cfg.dataset, str) or not cfg.dataset):
        raise ConfigError(f"dataset must be a dataset id or a path, got {cfg.dataset!r}")
    if cfg.dataset is not None and needed_action_space(agent_class) == "continuous":
        raise ConfigError(f"dataset= with {which}: TD3 and SAC learn online only; offline presets: {OFFLINE_PRESETS}")
    if offline and cfg.dataset is None:
        raise ConfigError(f"{which} learns from a fixed dataset: give dataset=<id or path> "
                          "(python -m framework.datasets list)")
    if cfg.dataset is not None and not offline:
        raise ConfigError(f"dataset= with {which}, an online-only preset; offline presets: {OFFLINE_PRESETS}")
    actor_only = cfg.agent == "actor_only"
    has_actor = actor_only or ACTOR_RULES.get(cfg.actor.rule).has_actor
    for name, term in zip(cfg.extra_losses, terms):
        if term.adds_to == "actor" and not has_actor:
            raise ConfigError(f"extra_losses has {name}, which adds to the actor loss; actor.rule={cfg.actor.rule} "
                              "has no actor (use imitation, gumbel or iql, or agent=actor_only)")
        if actor_only and term.adds_to != "actor":
            raise ConfigError(f"agent=actor_only has no critic: extra_losses takes actor-side terms only (e.g. bc), "
                              f"got {name}")
    if actor_only and (cfg.actor.rule != "none" or not terms):
        raise ConfigError("agent=actor_only trains its actor by its loss terms alone: actor.rule=none and "
                          "extra_losses with at least one actor-side term (e.g. [bc])")
    if cfg.actor.rule == "iql" and not {"iql", "bc"} <= set(cfg.extra_losses):
        raise ConfigError(f"actor.rule=iql needs extra_losses with iql (its V(s)) and bc (its policy), "
                          f"got {list(cfg.extra_losses)}")
    if cfg.actor.rule == "iql" and cfg.strategy.name != "empty":
        raise ConfigError(f"actor.rule=iql is DecQN-IQL's per-dimension extraction: strategy=empty, "
                          f"got strategy={cfg.strategy.name}")


def _check_target_greedy(cfg: DictConfig) -> None:
    """`actor.target_greedy` chooses the `none` rule's next action; a rule with an actor takes its actor's."""
    if cfg.actor.target_greedy != "target" and ACTOR_RULES.get(cfg.actor.rule).has_actor:
        raise ConfigError(f"actor.target_greedy={cfg.actor.target_greedy} picks the critic's next action a* for "
                          f"actor.rule=none; actor.rule={cfg.actor.rule} takes its actor's (actor.next_actions)")


def _check_actor_kind(cfg: DictConfig) -> None:
    """`actor.kind=autoregressive` needs an agent with an actor trained by a rule that draws its own
    conditioning actions (imitation, gumbel), and no actor-side loss term: a term reads logits given
    the batch's actions, which an autoregressive actor's are not."""
    if cfg.actor.kind != "autoregressive":
        return
    rules = ", ".join(name for name in ACTOR_RULES.names() if getattr(ACTOR_RULES.get(name), "trains_autoregressive", False))
    if cfg.agent != "template" or not getattr(ACTOR_RULES.get(cfg.actor.rule), "trains_autoregressive", False):
        raise ConfigError(f"actor.kind=autoregressive needs agent=template with actor.rule one of {rules}; "
                          f"got agent={cfg.agent} actor.rule={cfg.actor.rule}")
    actor_terms = [name for name in cfg.extra_losses if EXTRA_LOSSES.get(name).adds_to == "actor"]
    if actor_terms:
        raise ConfigError(f"actor.kind=autoregressive takes no actor-side extra_losses (they read factorised "
                          f"logits); got {actor_terms}")


def validate(cfg: DictConfig) -> None:
    """Value checks that Hydra's schema-free composition cannot make: each key's, then across pieces.
    Every problem found in a stage is reported together (one line each); the checks across pieces
    read the keys' values, so they run once every key's own check has passed."""
    for group in sorted({path.split(".")[0] for path in CORE_KEYS if "." in path}):
        if not isinstance(cfg.get(group), DictConfig):  # `critic=3`: the group replaced by a value
            raise ConfigError(f"{group} is a group of keys ({group}.<key>=<value>), got {group}={cfg.get(group)!r}")
    keys_ok = Problems()
    for key_path, check in CORE_KEYS.items():
        with keys_ok.check():
            check(key_path, get(cfg, key_path))
    with keys_ok.check():
        keys.check_declared(cfg)
    with keys_ok.check():
        if cfg.threads is not None and (not isinstance(cfg.threads, int) or isinstance(cfg.threads, bool)
                                        or cfg.threads <= 0):
            raise ConfigError(f"threads must be a positive integer or null, got {cfg.threads!r}")
    with keys_ok.check():
        if (not OmegaConf.is_interpolation(cfg, "out_dir") and cfg.out_dir is not None  # Hydra's own dir is fine
                and (not isinstance(cfg.out_dir, str) or not cfg.out_dir)):
            raise ConfigError(f"out_dir must be a directory path or null, got {cfg.out_dir!r}")
    with keys_ok.check():
        STRATEGIES.get(cfg.strategy.name)
    with keys_ok.check():
        ACTOR_RULES.get(cfg.actor.rule)
    if not OmegaConf.is_list(cfg.extra_losses):  # `extra_losses=revalued` would be read letter by letter
        raise ConfigError(f"extra_losses must be a list, e.g. extra_losses=[{cfg.extra_losses}]; "
                          f"allowed terms: {', '.join(EXTRA_LOSSES.names())}")
    for name in cfg.extra_losses:
        with keys_ok.check():
            EXTRA_LOSSES.get(name)
    with keys_ok.check():
        resolve_device(cfg.device)
    keys_ok.raise_any()
    together = Problems()
    with together.check():
        check_precision(cfg, resolve_device(cfg.device))  # bf16 only where native, unless precision_force
    with together.check():
        if cfg.batch_size > cfg.replay_capacity:
            raise ConfigError(f"batch_size ({cfg.batch_size}) must not exceed replay_capacity ({cfg.replay_capacity})")
    for check in (_check_offline, _check_action_space, _check_target_greedy, _check_actor_kind,
                  lambda cfg: check_resolution(cfg, env_bins(cfg.env))):
        with together.check():
            check(cfg)
    together.raise_any()

"""Composing a run's config and checking it before any work starts: one ConfigError line per problem.

`compose(overrides)` is the config `python -m framework <overrides>` runs; `validate(cfg)` checks its
values; `check_buildable(cfg)` builds the env and the strategy's conditioning for it, so env keys
(`env.bins`, gym ids) and a strategy that does not fit the env fail here, not when a job's turn comes.
"""
from __future__ import annotations

import difflib
import threading
from contextlib import contextmanager
from pathlib import Path
from typing import Sequence

import torch
from omegaconf import DictConfig, OmegaConf

from framework.errors import ConfigError
from framework.nets import check_precision

POSITIVE_INTS = ("total_steps", "eval_every", "eval_episodes", "batch_size", "n_step", "replay_capacity",
                 "checkpoint_every", "log_every", "critic.ensemble", "critic.hidden", "critic.layers",
                 "actor.hidden", "actor.layers", "actor_freq")
NON_NEGATIVE_INTS = ("warmup_steps", "seed", "k", "actor.best_response_rounds")
OFFLINE_PRESETS = "bc, dac_ac_bc, dac_ddpg_bc, decqn_cql, decqn_iql"
BOOLEANS = ("compile", "overwrite", "progress", "show_mask", "actor.gumbel_hard")

CONF_DIR = Path(__file__).parent / "conf"
GROUPS = ("algo", "env", "strategy")
_HYDRA_LOCK = threading.Lock()  # Hydra's compose API keeps global state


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


def unknown_key_error(key: str, known: list[str]) -> ConfigError:
    close = difflib.get_close_matches(key, known, n=1)
    hint = f"; did you mean '{close[0]}'?" if close else "; see framework/conf/config.yaml"
    return ConfigError(f"unknown key '{key}'{hint}")


def parse_overrides(overrides: Sequence[str]) -> list:
    """Hydra's parsed overrides, or a one-line ConfigError."""
    from hydra.core.override_parser.overrides_parser import OverridesParser
    from hydra.errors import HydraException

    try:
        return OverridesParser.create().parse_overrides(list(overrides))
    except HydraException as e:
        raise ConfigError(f"cannot parse the command line: {str(e).splitlines()[0]}") from None


def check_group_choice(group: str, value: str) -> None:
    allowed = group_options(group)
    if value not in allowed:
        raise ConfigError(f"unknown {group} '{value}'; allowed: {', '.join(allowed)}")


def _check_keys(pieces: DictConfig, parsed) -> None:
    """Every key the overrides set, add (+) or delete (~) is one the chosen pieces read."""
    known = leaf_keys(pieces)
    for o in parsed:
        key = o.key_or_group
        if key in GROUPS or key.startswith("hydra"):
            continue
        if key not in known:
            raise unknown_key_error(key, known)
        if o.input_line.startswith("~"):
            raise ConfigError(f"cannot delete '{key}' (~{key}): every key is read by the framework; set it instead")


@contextmanager
def _hydra_on_our_configs():
    """Hydra's compose API on framework/conf, also from inside a running Hydra app (whose global
    state is put back afterwards)."""
    from hydra import initialize_config_dir
    from hydra.core.global_hydra import GlobalHydra

    with _HYDRA_LOCK:
        outer = GlobalHydra.instance().hydra if GlobalHydra.instance().is_initialized() else None
        GlobalHydra.instance().clear()
        try:
            with initialize_config_dir(config_dir=str(CONF_DIR), version_base=None):
                yield
        finally:
            if outer is not None:
                GlobalHydra.instance().initialize(outer)


def dataset_env_overrides(parsed) -> list[str]:
    """With `dataset=` and no env key on the command line, the env the dataset was made on
    (framework.datasets.load.env_overrides); [] otherwise."""
    keys = {o.key_or_group: o for o in parsed}
    if "dataset" not in keys or keys["dataset"].is_sweep_override() or not keys["dataset"].value():
        return []
    if any(k == "env" or k.startswith("env.") for k in keys):
        return []
    from framework.datasets.load import env_overrides

    data_path = keys["offline.data_path"].value() if "offline.data_path" in keys else None
    return env_overrides(str(keys["dataset"].value()), data_path)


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


def compose(overrides: Sequence[str]) -> DictConfig:
    """The config `python -m framework <overrides>` would run (one job, no sweeps), its keys checked.

    `out_dir` stays unset (None) unless an override names it: outside Hydra nothing provides it."""
    from hydra import compose as hydra_compose
    from hydra.errors import HydraException

    parsed = parse_overrides(overrides)
    parsed += parse_overrides(dataset_env_overrides(parsed))
    for o in parsed:
        if o.is_sweep_override():
            raise ConfigError(f"'{o.input_line}' is a sweep; pass one value per job")
        if o.key_or_group in GROUPS:
            check_group_choice(o.key_or_group, str(o.value()))
    overrides = [o.input_line for o in parsed]
    if not any(o.key_or_group == "out_dir" for o in parsed):
        overrides.append("out_dir=null")
    adds_or_deletes = any(o.input_line.startswith(("+", "~")) for o in parsed)
    group_overrides = [o.input_line for o in parsed if o.key_or_group in GROUPS]

    def compose_checking_keys() -> DictConfig:
        # Keys are checked against the config the chosen pieces compose, so a misspelt key gets a
        # suggestion instead of Hydra's "Could not override", and an added key must be one they read.
        _check_keys(hydra_compose("config", overrides=group_overrides), parsed)
        return hydra_compose("config", overrides=overrides)

    with _hydra_on_our_configs():
        try:
            if adds_or_deletes:
                return compose_checking_keys()
            try:  # Hydra itself refuses a key the config lacks: one compose suffices when all is well
                return hydra_compose("config", overrides=overrides)
            except HydraException:
                return compose_checking_keys()  # the did-you-mean, or Hydra's own error again
        except HydraException as e:
            raise ConfigError(str(e).strip().splitlines()[0]) from None


def get(cfg: DictConfig, key: str):
    node = cfg
    for part in key.split("."):
        node = node[part]
    return node


def _is_int(value) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def _check_range(cfg, key: str, low: float, high: float, low_open: bool = True) -> None:
    value = get(cfg, key)
    ok = isinstance(value, (int, float)) and not isinstance(value, bool) and value <= high and (
        value > low if low_open else value >= low)
    if not ok:
        bracket = "(" if low_open else "["
        raise ConfigError(f"{key} must be a number in {bracket}{low}, {high}], got {value!r}")


def resolve_device(name: str) -> torch.device:
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    if name == "cuda" and not torch.cuda.is_available():
        raise ConfigError("device=cuda but no CUDA device is available; use device=cpu or device=auto")
    if name not in ("cpu", "cuda"):
        raise ConfigError(f"device must be one of auto, cpu, cuda, got '{name}'")
    return torch.device(name)


def _check_action_space(cfg: DictConfig) -> None:
    """The agent kind (`agent`) acts in the declared `action_space`; a continuous agent takes no
    discrete-only piece (strategy, actor.rule, extra_losses) and valid td3/sac keys."""
    from framework.continuous import needed_action_space
    from framework.envs import ACTION_SPACES
    from framework.registry import AGENTS

    if cfg.action_space not in ACTION_SPACES:
        raise ConfigError(f"action_space must be one of {', '.join(ACTION_SPACES)}, got '{cfg.action_space}'")
    needed = needed_action_space(AGENTS.get(cfg.agent))
    which = f"agent={cfg.agent} (algo={cfg.algo})"
    if cfg.action_space != needed:
        raise ConfigError(f"action_space={cfg.action_space} does not fit {which}, which acts in action_space={needed}")
    if needed != "continuous":
        return
    if cfg.precision == "bf16" or cfg.compile:  # precision=auto means fp32 for them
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
    if cfg.agent == "td3":
        for key in ("td3.explore_noise", "td3.policy_noise", "td3.noise_clip"):
            _check_range(cfg, key, 0.0, float("inf"), low_open=False)
    if cfg.agent == "sac":
        _check_range(cfg, "sac.init_alpha", 0.0, float("inf"))
        _check_range(cfg, "sac.alpha_lr", 0.0, float("inf"))
        _check_range(cfg, "sac.log_std_min", -float("inf"), float("inf"))
        _check_range(cfg, "sac.log_std_max", cfg.sac.log_std_min, float("inf"))
        if cfg.sac.target_entropy is not None:
            _check_range(cfg, "sac.target_entropy", -float("inf"), float("inf"))


def _check_offline(cfg: DictConfig) -> None:
    """Offline pieces (a loss term or agent with `offline = True`) need `dataset=`, and `dataset=` needs
    one; actor-side terms need an actor; the actor-only agent takes actor-side terms alone; the keys
    of bc, cql and iql are in range."""
    from framework.continuous import needed_action_space
    from framework.registry import ACTOR_RULES, AGENTS, EXTRA_LOSSES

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
    if cfg.bc.weight is not None:
        _check_range(cfg, "bc.weight", 0.0, float("inf"), low_open=False)
    _check_range(cfg, "cql.alpha", 0.0, float("inf"), low_open=False)
    _check_range(cfg, "iql.expectile", 0.0, 1.0)
    _check_range(cfg, "iql.temperature", 0.0, float("inf"))
    for key in ("iql.hidden", "iql.layers"):
        if not _is_int(get(cfg, key)) or get(cfg, key) <= 0:
            raise ConfigError(f"{key} must be a positive integer, got {get(cfg, key)!r}")
    if not isinstance(cfg.offline.normalise_states, bool):
        raise ConfigError(f"offline.normalise_states must be true or false, got {cfg.offline.normalise_states!r}")


def validate(cfg: DictConfig) -> None:
    """Value checks that Hydra's schema-free composition cannot make."""
    import strategies  # noqa: F401  (registers the strategies)
    from framework.registry import ACTOR_RULES, EXTRA_LOSSES, STRATEGIES
    from framework.critic import BACKBONES
    from framework.template import LOSS_MODES  # importing the template registers rules and losses

    for key in POSITIVE_INTS:
        value = get(cfg, key)
        if not _is_int(value) or value <= 0:
            raise ConfigError(f"{key} must be a positive integer, got {value!r}")
    for key in NON_NEGATIVE_INTS:
        value = get(cfg, key)
        if not _is_int(value) or value < 0:
            raise ConfigError(f"{key} must be a non-negative integer, got {value!r}")
    _check_range(cfg, "gamma", 0.0, 1.0)
    _check_range(cfg, "critic.tau", 0.0, 1.0)
    _check_range(cfg, "critic.lr", 0.0, float("inf"))
    _check_range(cfg, "actor.lr", 0.0, float("inf"))
    _check_range(cfg, "updates_per_step", 0.0, float("inf"))
    _check_range(cfg, "explore.epsilon_start", 0.0, 1.0, low_open=False)
    _check_range(cfg, "explore.epsilon_min", 0.0, 1.0, low_open=False)
    _check_range(cfg, "explore.epsilon_decay", 0.0, 1.0)
    if cfg.threads is not None and (not _is_int(cfg.threads) or cfg.threads <= 0):
        raise ConfigError(f"threads must be a positive integer or null, got {cfg.threads!r}")
    check_precision(cfg, resolve_device(cfg.device))  # bf16 only where native, unless precision_force
    for key in BOOLEANS:
        if not isinstance(get(cfg, key), bool):
            raise ConfigError(f"{key} must be true or false, got {get(cfg, key)!r}")
    if cfg.critic.grad_clip is not None:
        _check_range(cfg, "critic.grad_clip", 0.0, float("inf"))
    if cfg.batch_size > cfg.replay_capacity:
        raise ConfigError(f"batch_size ({cfg.batch_size}) must not exceed replay_capacity ({cfg.replay_capacity})")
    if cfg.critic.loss_mode not in LOSS_MODES:
        raise ConfigError(f"critic.loss_mode must be one of {', '.join(LOSS_MODES)}, got '{cfg.critic.loss_mode}'")
    head_hidden = cfg.critic.head_hidden
    if head_hidden != "auto" and (not _is_int(head_hidden) or head_hidden <= 0):
        raise ConfigError(f"critic.head_hidden must be a positive integer or auto, got {head_hidden!r}")
    if cfg.critic.backbone not in BACKBONES:  # else only the agent's build would say so, a sweep's job late
        raise ConfigError(f"critic.backbone must be one of {', '.join(BACKBONES)}, got {cfg.critic.backbone!r}")
    _check_range(cfg, "actor.imitation_tau", 0.0, float("inf"), low_open=False)  # 0: hard labels
    _check_range(cfg, "actor.gumbel_temperature", 0.0, float("inf"))
    _check_range(cfg, "actor.behaviour_temperature", 0.0, float("inf"))
    _check_range(cfg, "revalued.beta", 0.0, float("inf"), low_open=False)
    if (not OmegaConf.is_interpolation(cfg, "out_dir") and cfg.out_dir is not None  # Hydra's own dir is fine
            and (not isinstance(cfg.out_dir, str) or not cfg.out_dir)):
        raise ConfigError(f"out_dir must be a directory path or null, got {cfg.out_dir!r}")
    STRATEGIES.get(cfg.strategy.name)
    ACTOR_RULES.get(cfg.actor.rule)
    from framework.rules.actor_rule import ACTOR_CHOICES, BEHAVIOURS, OWN_NEXT_VALUES
    from framework.rules.gumbel import OWN_OUTPUTS, Q_SCALES

    for key, allowed in (("actor.behaviour", BEHAVIOURS), ("actor.next_actions", ACTOR_CHOICES),
                         ("actor.label_others", ACTOR_CHOICES),
                         ("actor.own_next_value", OWN_NEXT_VALUES), ("actor.gumbel_own_output", OWN_OUTPUTS),
                         ("actor.gumbel_q_scale", Q_SCALES)):
        if get(cfg, key) not in allowed:
            raise ConfigError(f"{key} must be one of {', '.join(allowed)}, got {get(cfg, key)!r}")
    for name in cfg.extra_losses:
        EXTRA_LOSSES.get(name)
    _check_offline(cfg)
    _check_action_space(cfg)
    resolve_device(cfg.device)


_built_envs: dict[str, object] = {}  # validation only: one env per distinct env config in this process


def built_env(cfg: DictConfig):
    """The env the config names, built once per distinct env config in this process."""
    from framework.envs import make_env

    key = OmegaConf.to_yaml(cfg.env) + cfg.action_space
    if key not in _built_envs:
        _built_envs[key] = make_env(cfg.env, 0, cfg.action_space)
    return _built_envs[key]


def check_buildable(cfg: DictConfig) -> None:
    """Build the env the config names and, for discrete agents, the strategy's conditioning on it."""
    env = built_env(cfg)
    if cfg.action_space == "discrete":
        from framework.train import build_conditioning

        build_conditioning(cfg, env)

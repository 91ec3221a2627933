"""A validated config -> the run's pieces: its env, the strategy's conditioning, the agent, the source.

`check_buildable(cfg)` builds the env and the conditioning once per distinct env config in this
process, so env keys (`env.bins`, gym ids) and a strategy that does not fit the env fail when a
config is composed, not when a sweep's job comes up.
"""
from __future__ import annotations

import torch
from omegaconf import DictConfig, OmegaConf

import framework.agents  # noqa: F401  (registers the agent kinds)
import strategies  # noqa: F401  (registers the strategies)
from framework.actor import dimension_order
from framework.critic import resolved_backbone
from framework.datasets.load import find as find_dataset
from framework.datasets.source import DatasetSource
from framework.envs import env_label, make_env
from framework.errors import ConfigError
from framework.interfaces import AdaptiveConditioning
from framework.naming import strategy_label
from framework.registry import AGENTS, STRATEGIES
from framework.results import RunDir, read_jsonl
from framework.sources import OnlineSource
from framework.rules.greedy import check_greedy
from strategies.show import format_mask


def build_conditioning(cfg, env):
    """The strategy's boolean mask [N, N], its adaptive conditioning, or its learned context module
    built for this env."""
    built = STRATEGIES.get(cfg.strategy.name)(cfg, env.n_dims, env.structure)
    return built if isinstance(built, (torch.Tensor, AdaptiveConditioning)) else built(obs_dim=env.obs_dim)


def build_agent(cfg, env, device: torch.device):
    """The agent kind the preset names (registry AGENTS): discrete agents take the bin table and the
    strategy's conditioning (and the env's structure, for an actor's order), continuous ones ([-1, 1]^N
    actions) the number of dimensions."""
    agent_class = AGENTS.get(cfg.agent)
    if cfg.action_space == "continuous":
        return agent_class(cfg, env.obs_dim, env.n_dims, device)
    return agent_class(cfg, env.obs_dim, env.bin_values, build_conditioning(cfg, env), device, structure=env.structure)


def build_source(cfg, env, agent):
    """The source the config asks for: online unless a dataset is named."""
    if cfg.get("dataset"):
        return DatasetSource(cfg, env, agent)
    return OnlineSource(cfg, env, agent)


def describe_conditioning(cfg, run_dir=None) -> str:
    """The text `show_mask=true` prints: each dimension's C_i on this env (and, where the env declares a
    coupling graph G, each C_i's precision and recall against G_i). With `run_dir` (`resume=<run
    dir> show_mask=true`): the sets the run's critics ended with, an adaptive strategy's last selection
    in conditioning.jsonl (else the strategy's sets, which do not change). A config's dataset must be
    found: without it the env would be the default one, not the dataset's (a run's config has its env)."""
    if run_dir is None and cfg.get("dataset"):
        find_dataset(cfg.dataset, cfg.offline.data_path)
    env = make_env(cfg.env, 0)
    selections = read_jsonl(RunDir(run_dir).conditioning_log) if run_dir is not None else []
    if selections:
        last = selections[-1]
        mask = torch.zeros(env.n_dims, env.n_dims, dtype=torch.bool)
        for i, chosen in enumerate(last["sets"]):
            mask[i, chosen] = True
        strategy = f"strategy={cfg.strategy.name} ({last['measure']}) k={last['k']}"
        when, note = f" as selected at step {last['step']} ({len(selections)} selection(s))", ""
    else:
        built = build_conditioning(cfg, env)
        mask = built if isinstance(built, torch.Tensor) else built.mask
        strategy, when, note = strategy_label(cfg), "", ""
        if isinstance(built, AdaptiveConditioning):
            when_kept = (f"once their ranking settles, at the latest at step {built.select_at}"
                         if getattr(built, "settle", None) is not None else f"at step {built.select_at}")
            note = (f" (adaptive: the sets training starts from; the k most influential are kept {when_kept}; "
                    "resume=<run dir> show_mask=true prints a run's final sets)")
        elif not isinstance(built, torch.Tensor):
            note = " (learned: attention weights over these)"
    run = "" if run_dir is None else f"{RunDir(run_dir).path}: "
    header = f"{run}{strategy} on {env_label(cfg.env)}: C_i per row{when}, N={env.n_dims}{note}"
    graph = env.structure.coupling_graph() if env.structure.has_graph else None
    return header + "\n" + format_mask(mask, env.structure.actuator_names, graph)


def run_config(run_dir) -> DictConfig:
    """A run directory's saved config, for reading (show_mask); ConfigError if there is none."""
    run = RunDir(run_dir)
    run.check_no_links("resume")
    if not run.config.is_file():
        raise ConfigError(f"resume: {run.path} has no config.yaml; pass a run directory")
    return OmegaConf.load(run.config)


_built_envs: dict[str, object] = {}  # checking only: one env per distinct env config in this process


def built_env(cfg):
    """The env the config names (its shapes, structure and task: for checks, never stepped), built
    once per distinct env config in this process. Built with bin-index actions whatever the
    action_space: the continuous variant is the same env with actions rescaled (make_env), which
    cannot fail, so one build checks both."""
    key = str(OmegaConf.to_container(cfg.env))
    if key not in _built_envs:
        _built_envs[key] = make_env(cfg.env, 0)
    return _built_envs[key]


def check_buildable(cfg) -> None:
    """Build the env the config names and, for discrete agents, the strategy's conditioning on it
    (quietly: a clamped k is announced by the build that runs or shows the config, not by its check)."""
    env = built_env(cfg)
    if cfg.action_space == "discrete":
        with strategies.checking_only():
            built = build_conditioning(cfg, env)
        if cfg.agent == "template":  # the critic's backbone holds the mask; its greedy can afford the shapes
            mask = built if isinstance(built, torch.Tensor) else built.mask
            resolved_backbone(cfg.critic.backbone, isinstance(built, (torch.Tensor, AdaptiveConditioning)), mask)
            check_greedy(cfg, mask, env.bin_values.shape[1])
            if cfg.actor.kind == "autoregressive":  # actor.order=kinematic needs the env's body tree
                dimension_order(cfg.actor.order, env.n_dims, env.structure)

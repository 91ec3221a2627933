"""Every registered piece satisfies its contract in framework.interfaces."""
import numpy as np
import pytest
import torch

from framework.build import build_conditioning
from framework.datasets.source import DatasetSource
from framework.envs import make_env
from framework.interfaces import ActorRule, Agent, Logger, LossTerm, Source, Strategy
from framework.registry import ACTOR_RULES, AGENTS, EXTRA_LOSSES, LOGGERS, STRATEGIES
from framework.sources import OnlineSource
from tests.helpers import make_cfg

SMALL = ["critic.ensemble=2", "critic.hidden=8", "critic.layers=1", "actor.hidden=8", "actor.layers=1",
         "iql.hidden=8", "bc.weight=1", "k=1"]
CPU = torch.device("cpu")


def agent_of(*overrides):
    cfg = make_cfg(*SMALL, *overrides)
    env = make_env(cfg.env, 0, cfg.action_space)
    if cfg.action_space == "continuous":
        return AGENTS.get(cfg.agent)(cfg, env.obs_dim, env.n_dims, CPU), env
    return AGENTS.get(cfg.agent)(cfg, env.obs_dim, env.bin_values, build_conditioning(cfg, env), CPU), env


@pytest.mark.parametrize("algo", ["decqn", "dac_ac", "bc", "td3", "sac"])  # template, actor_only, td3, sac
def test_every_agent_kind_is_an_agent(algo):
    agent, _ = agent_of(f"algo={algo}")
    assert isinstance(agent, Agent)
    assert agent.action_space == type(agent).action_space in ("discrete", "continuous")


def test_the_presets_cover_every_agent_kind():
    assert {make_cfg(f"algo={a}").agent for a in ("decqn", "bc", "td3", "sac")} == set(AGENTS.names())


@pytest.mark.parametrize("rule", ACTOR_RULES.names())
def test_every_actor_rule_is_an_actor_rule(rule):
    # iql reads its V(s) from the iql term and extracts through bc's actor: both are given to every rule
    agent, _ = agent_of("algo=decqn", f"actor.rule={rule}", "extra_losses=[iql,bc]")
    assert isinstance(agent.rule, ActorRule)
    trains_an_actor = callable(getattr(agent.rule, "actor_logits_and_loss", None))  # what each actor update calls
    assert type(agent.rule).has_actor == (agent.actor is not None) == trains_an_actor


@pytest.mark.parametrize("term", EXTRA_LOSSES.names())
def test_every_loss_term_is_a_loss_term(term):
    agent, _ = agent_of("algo=dac_ac", "strategy=empty", f"extra_losses=[{term}]")
    (built,) = agent.extra_losses
    assert isinstance(built, LossTerm) and built.name == term and built.adds_to in ("critic", "actor")


def test_both_sources_are_sources():
    agent, env = agent_of("algo=decqn")
    assert isinstance(OnlineSource(make_cfg(*SMALL, "algo=decqn"), env, agent), Source)
    assert isinstance(DatasetSource.__new__(DatasetSource), Source)  # its methods and class attributes


@pytest.mark.parametrize("name", STRATEGIES.names())
def test_every_strategy_builds_a_mask_or_a_module_with_one(name):
    strategy = STRATEGIES.get(name)
    assert isinstance(strategy, Strategy)
    task = "env=coord_pairs" if name == "coupling" else "env=cheetah_run"  # coupling needs a declared graph
    cfg = make_cfg(*SMALL, "algo=dac_ac", f"strategy={name}", task)
    env = make_env(cfg.env, 0)
    built = build_conditioning(cfg, env)
    mask = built if isinstance(built, torch.Tensor) else built.mask
    assert mask.dtype == torch.bool and tuple(mask.shape) == (env.n_dims, env.n_dims)
    assert np.asarray(mask).any() or name == "empty"


@pytest.mark.parametrize("name", LOGGERS.names())
def test_every_logger_is_a_logger(name):
    cls = LOGGERS.get(name)
    assert isinstance(cls.__new__(cls), Logger)  # its methods, without starting a tracker

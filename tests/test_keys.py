"""framework.keys: a piece's keys declared beside its code; and a new piece added in one file (this one)."""
from contextlib import contextmanager
from dataclasses import dataclass

import numpy as np
import pytest
import torch

from framework import api, keys
from framework.build import build_agent, built_env
from framework.config import store_piece_keys
from framework.interfaces import LossTerm, UpdateContext
from framework.keys import INF, key, number_in, piece_keys
from framework.registry import EXTRA_LOSSES

TINY = ["algo=decqn", "env=cartpole_swingup", "critic.ensemble=2", "critic.hidden=8", "critic.layers=1",
        "batch_size=4", "seed=0"]


@pytest.mark.parametrize("check, value, message", [
    (number_in(0.0, 1.0), 0.0, r"x must be a number in \(0.0, 1.0\], got 0.0"),
    (number_in(0.0, INF, low_open=False), -1, r"x must be a number in \[0.0, inf\], got -1"),
    (number_in(0.0, 1.0), True, "got True"),  # a boolean is no number
    (keys.positive_int, 0, "x must be a positive integer, got 0"),
    (keys.positive_int, 2.0, "x must be a positive integer, got 2.0"),
    (keys.non_negative_int, -1, "x must be a non-negative integer, got -1"),
    (keys.boolean, "yes", "x must be true or false, got 'yes'"),
    (keys.one_of("a", "b"), "c", "x must be one of a, b, got 'c'"),
    (keys.text, "", "x must be a non-empty string"),
])
def test_each_check_refuses_with_one_line_naming_the_key(check, value, message):
    with pytest.raises(api.ConfigError, match=message):
        check("x", value)


def test_each_check_accepts_what_it_allows():
    number_in(0.0, 1.0)("x", 1.0)
    number_in(0.0, INF, low_open=False)("x", 0)
    keys.optional(keys.positive_int)("x", None)
    keys.one_of("a", "b")("x", "b")


def test_a_key_is_declared_once_and_with_a_check():
    with pytest.raises(KeyError, match="revalued.beta is declared twice"):
        @piece_keys("revalued")
        @dataclass
        class Again:
            beta: float = key(1.0, number_in(0.0, INF))
    with pytest.raises(TypeError, match="has no check"):
        @piece_keys("unchecked_node")
        @dataclass
        class Unchecked:
            size: int = 3


def test_every_declared_key_is_in_the_composed_config_with_its_default():
    cfg = api.compose(["algo=dac_ac"])
    for node, defaults in keys.declared_defaults().items():
        for name, default in defaults.items():
            assert cfg[node][name] == default or node in ("critic", "actor"), f"{node}.{name}"
    assert cfg.revalued.beta == 0.5 and cfg.actor.imitation_tau == 0.0 and cfg.sac.log_std_max == 2.0
    assert cfg.critic.loss_mode == "per_dimension"  # a preset still sets a piece's key


# -- a new loss term, written here and nowhere else -------------------------------------------------
@dataclass
class L2UtilitiesKeys:
    weight: float = key(0.1, number_in(0.0, INF, low_open=False))  # the penalty's weight


class L2Utilities:
    """weight * mean over members, batch, dimensions and bins of Q^2: keeps utilities small."""
    name = "l2_utilities"
    adds_to = "critic"

    def __init__(self, cfg, agent):
        self.weight = float(cfg.l2_utilities.weight)

    def __call__(self, ctx: UpdateContext) -> torch.Tensor:
        return self.weight * ctx.q.square().mean()


@contextmanager
def registered_new_term():
    """The term and its keys registered as its module would at import, removed afterwards (so no
    other test composes it)."""
    piece_keys("l2_utilities")(L2UtilitiesKeys)
    EXTRA_LOSSES.register("l2_utilities")(L2Utilities)
    try:
        yield
    finally:
        del EXTRA_LOSSES._items["l2_utilities"], keys._NODES["l2_utilities"]
        store_piece_keys()


def test_a_new_loss_term_is_one_module_and_its_keys():
    with registered_new_term():
        assert isinstance(L2Utilities(api.compose([*TINY, "extra_losses=[l2_utilities]"]), None), LossTerm)
        cfg = api.compose([*TINY, "extra_losses=[l2_utilities]", "l2_utilities.weight=2.0"])
        assert cfg.l2_utilities.weight == 2.0
        with pytest.raises(api.ConfigError, match=r"l2_utilities.weight must be a number in \[0.0, inf\], got -1"):
            api.compose([*TINY, "extra_losses=[l2_utilities]", "l2_utilities.weight=-1"])
        with pytest.raises(api.ConfigError, match="unknown key 'l2_utilities.wieght'; did you mean 'l2_utilities.weight'"):
            api.compose([*TINY, "l2_utilities.wieght=1"])

        torch.manual_seed(0)
        agent = build_agent(cfg, built_env(cfg), torch.device("cpu"))
        rng = np.random.default_rng(0)
        batch = {"obs": torch.tensor(rng.normal(size=(4, 5)), dtype=torch.float32),
                 "action": torch.tensor(rng.integers(0, 3, size=(4, 1))), "reward": torch.ones(4),
                 "discount": torch.full((4,), 0.9), "next_obs": torch.zeros(4, 5)}
        with torch.no_grad():
            q = agent.critic(batch["obs"])  # before the update's step: what the term sees
        diagnostics = agent.update(batch)
        assert diagnostics["l2_utilities_loss"] == pytest.approx(2.0 * q.square().mean().item(), rel=1e-5)
        assert diagnostics["critic_loss"] == pytest.approx(diagnostics["td_loss"] + diagnostics["l2_utilities_loss"],
                                                           rel=1e-5)
    with pytest.raises(api.ConfigError, match="unknown key 'l2_utilities.weight'"):
        api.compose([*TINY, "l2_utilities.weight=1"])  # gone with its module

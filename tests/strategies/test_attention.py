"""strategy=attention: its own keys are checked before any run (one line naming the key)."""
import pytest

from framework import api
from framework.errors import ConfigError


@pytest.mark.parametrize("overrides, fragment", [
    (["strategy.heads=0"], "strategy.heads must be a positive integer, got 0"),
    (["strategy.heads=abc"], "strategy.heads must be a positive integer, got 'abc'"),
    (["strategy.embed=0", "strategy.heads=1"], "strategy.embed must be a positive integer, got 0"),
    (["strategy.embed=30", "strategy.heads=4"], "strategy.embed (30) must be a multiple of strategy.heads (4)"),
    (["strategy.temperature=0"], "strategy.temperature must be a positive finite number, got 0"),
    (["strategy.temperature=-1.0"], "strategy.temperature must be a positive finite number"),
    (["strategy.temperature=inf"], "strategy.temperature must be a positive finite number"),
    (["strategy.temperature=true"], "strategy.temperature must be a positive finite number"),
])
def test_bad_attention_keys_are_refused_in_one_line(overrides, fragment):
    with pytest.raises(ConfigError) as info:
        api.compose(["strategy=attention", "env=cartpole_swingup", *overrides])
    assert fragment in str(info.value) and "\n" not in str(info.value)


def test_good_attention_keys_compose():
    cfg = api.compose(["strategy=attention", "env=cartpole_swingup", "strategy.embed=8", "strategy.heads=2",
                       "strategy.temperature=0.5"])
    assert (cfg.strategy.embed, cfg.strategy.heads, cfg.strategy.temperature) == (8, 2, 0.5)

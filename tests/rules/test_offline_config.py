"""The config checks of the offline pieces: one ConfigError line naming the key, before any work."""
import pytest

from framework.config import validate
from framework.errors import ConfigError
from tests.helpers import make_cfg


@pytest.mark.parametrize("algo", ["bc", "dac_ac_bc", "dac_ddpg_bc", "decqn_cql", "decqn_iql"])
def test_offline_presets_validate_with_a_dataset_and_refuse_without(algo):
    validate(make_cfg(f"algo={algo}", "dataset=cheetah_run-medium-v0", "env=cheetah_run"))
    with pytest.raises(ConfigError, match=f"algo={algo} learns from a fixed dataset: give dataset="):
        validate(make_cfg(f"algo={algo}"))


@pytest.mark.parametrize("overrides, message", [
    (["algo=decqn", "dataset=d"], "algo=decqn, an online-only preset; offline presets: bc,"),
    (["algo=td3", "dataset=d"], "TD3 and SAC learn online only"),
    (["algo=sac", "dataset=d"], "TD3 and SAC learn online only"),
    (["algo=decqn", "extra_losses=[bc]", "dataset=d"], "bc, which adds to the actor loss; actor.rule=none has no actor"),
    (["algo=bc", "extra_losses=[bc,cql]", "dataset=d"], "agent=actor_only has no critic: .* got cql"),
    (["algo=bc", "actor.rule=imitation", "dataset=d"], "agent=actor_only .* actor.rule=none"),
    (["algo=decqn_iql", "extra_losses=[bc]", "dataset=d"], "actor.rule=iql needs extra_losses with iql"),
    (["algo=decqn_iql", "strategy=others", "dataset=d"], "actor.rule=iql .* strategy=empty"),
    (["algo=dac_ac_bc", "bc.weight=-1", "dataset=d"], "bc.weight must be a number in \\[0.0, inf\\]"),
    (["algo=decqn_cql", "cql.alpha=-0.1", "dataset=d"], "cql.alpha must be a number"),
    (["algo=decqn_iql", "iql.expectile=1.5", "dataset=d"], "iql.expectile must be a number in \\(0.0, 1.0\\]"),
    (["algo=decqn_iql", "iql.temperature=0", "dataset=d"], "iql.temperature must be a number"),
    (["algo=decqn_iql", "iql.hidden=0", "dataset=d"], "iql.hidden must be a positive integer"),
    (["algo=bc", "dataset=d", "offline.normalise_states=maybe"], "offline.normalise_states must be true or false"),
])
def test_bad_offline_configs_are_refused_in_one_line(overrides, message):
    with pytest.raises(ConfigError, match=message) as e:
        validate(make_cfg(*overrides))
    assert "\n" not in str(e.value)


def test_dac_ddpg_bc_normalises_the_critics_term_and_online_dac_ddpg_keeps_it_raw():
    """Offline, lambda meets the critics' term at a scale-free size; online DAC-DDPG's arithmetic is kept."""
    assert make_cfg("algo=dac_ddpg_bc", "dataset=d").actor.gumbel_q_scale == "mean_abs"
    assert make_cfg("algo=dac_ddpg").actor.gumbel_q_scale == "raw"

"""Offline rows: `--algos bc dac_ac_bc dac_ddpg_bc decqn_cql decqn_iql`.

An offline preset's row is timed beside its online preset (the pair, unless `--pair` names
another) on the same shape, batches and networks: the pair takes the offline preset's critic and
actor sizes, so the ratio (column 'x pair') is what the offline terms (BC's cross-entropy, CQL's
penalty, IQL's value network and extraction) add to the online update. BC has no online preset:
its pair is DAC-AC with BC's actor, the actor BC trains alone (BC's ratio is well under 1: no critic).
The batches are the bench's fixed random tensors, so no dataset is read (`dataset=bench` only
satisfies the config check that an offline preset names one).
"""
from __future__ import annotations

from framework.bench.settings import AlgoSpec, parse_algo

ONLINE_PRESET = {"bc": "dac_ac", "dac_ac_bc": "dac_ac", "dac_ddpg_bc": "dac_ddpg", "decqn_cql": "decqn",
                 "decqn_iql": "decqn"}
NETWORK_KEYS = ("critic.ensemble", "critic.hidden", "critic.layers", "critic.layer_norm", "actor.hidden",
                "actor.layers")


def config_overrides(preset: str) -> list[str]:
    """What an offline preset's row config needs besides the bench's keys."""
    return ["dataset=bench"] if preset in ONLINE_PRESET else []


def pair_spec(spec: AlgoSpec, cfg) -> AlgoSpec | None:
    """The online preset an offline row is timed beside, with the row's networks; None for online rows."""
    online = ONLINE_PRESET.get(spec.preset)
    if online is None:
        return None
    from omegaconf import OmegaConf

    same = [f"{key}={OmegaConf.select(cfg, key)}" for key in NETWORK_KEYS]
    base = parse_algo(online)
    return AlgoSpec(online, base.preset, (*base.overrides, *same))

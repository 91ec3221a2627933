"""`bc`: behaviour cloning, an actor-side loss term (Beeson et al. 2024; the paper's eq. in 4.4):

    L_bc = lambda * mean_{batch, i} CE(pi_i(.|s), a_D,i) = -lambda * mean_{batch, i} log pi_i(a_D,i | s)

with a_D the batch's (the dataset's) bins. Alone (algo=bc, agent=actor_only) it is BC; added to
DAC-AC's / DAC-DDPG's actor loss it is DAC-AC-BC / DAC-DDPG-BC. `bc.weight` is lambda; null takes
the paper's Table 5 for the preset, task and level (the level read from the dataset id).
"""
from __future__ import annotations

from dataclasses import dataclass

import torch
import torch.nn.functional as F

from framework.datasets.naming import env_name, parse_dataset_id
from framework.errors import ConfigError
from framework.interfaces import UpdateContext
from framework.keys import INF, key, number_in, optional, piece_keys
from framework.registry import EXTRA_LOSSES

@piece_keys("bc")
@dataclass
class BCKeys:
    # lambda of lambda * CE(pi(.|s), a_D); null: the paper's Table 5 for dac_ac_bc / dac_ddpg_bc by task
    # and dataset level (0.5 / 0.07 where it lists none)
    weight: float | None = key(None, optional(number_in(0.0, INF, low_open=False)))


# The paper's Table 5: lambda per preset, with the (task, level) cells that differ from its default.
TABLE5_LAMBDA = {
    "dac_ddpg_bc": (0.07, {}),
    "dac_ac_bc": (0.5, {("humanoid_stand", "random-medium-expert"): 0.2,
                        ("dog_trot", "random-medium-expert"): 0.1,
                        ("dog_trot", "medium-expert"): 0.1}),
}


def table5_lambda(algo: str, task: str | None, level: str | None) -> float:
    if algo not in TABLE5_LAMBDA:
        raise ConfigError(f"bc.weight=null takes the paper's Table 5 lambda, which exists for "
                          f"{', '.join(TABLE5_LAMBDA)} only (algo={algo}); give bc.weight=<number>")
    default, cells = TABLE5_LAMBDA[algo]
    return cells.get((task, level), default)


def bc_weight(cfg) -> float:
    """lambda: `bc.weight`, or Table 5's value for the preset, the env and the dataset's level."""
    if cfg.bc.weight is not None:
        return float(cfg.bc.weight)
    parsed = parse_dataset_id(cfg.dataset) if cfg.dataset else None
    return table5_lambda(cfg.algo, env_name(cfg.env), parsed[1] if parsed else None)


def cross_entropy_to_actions(logits: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
    """mean over batch and dimensions of -log pi_i(a_i | s): logits [B, N, bins], action [B, N] bins."""
    return F.cross_entropy(logits.flatten(0, 1), action.flatten())


@EXTRA_LOSSES.register("bc")
class BehaviourCloning:
    name = "bc"
    adds_to = "actor"
    offline = True

    def __init__(self, cfg, agent):
        self.weight = bc_weight(cfg)

    def __call__(self, ctx: UpdateContext) -> torch.Tensor:
        return self.weight * cross_entropy_to_actions(ctx.logits, ctx.action)

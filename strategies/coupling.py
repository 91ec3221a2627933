"""C_i = G_i: the env's declared coupling graph (the coordination tasks, env=coord_* and game_*), the reference
any selection is judged against. An env without a graph is refused."""
import torch
from omegaconf import OmegaConf

from framework.envs import env_label
from framework.errors import ConfigError
from framework.registry import STRATEGIES


@STRATEGIES.register("coupling")
def coupling(cfg, n_dims: int, structure) -> torch.Tensor:
    if structure is None or not structure.has_graph:
        raise ConfigError(f"strategy=coupling needs an env that declares its coupling graph (env=coord_pairs, "
                          f"coord_chain, coord_hub, coord_blocks, game_climbing, game_penalty, game_xor); "
                          f"{env_label(OmegaConf.select(cfg, 'env', default={}))} declares none")
    graph = torch.as_tensor(structure.coupling_graph())
    if graph.shape != (n_dims, n_dims):
        raise ValueError(f"env structure's graph is {tuple(graph.shape)} but the action space has {n_dims} dimensions")
    return graph

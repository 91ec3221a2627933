from framework.nets.ensemble import EnsembleInputLinear, EnsembleLayerNorm, EnsembleLinear, EnsembleMLP, frozen
from framework.nets.optim import adam
from framework.nets.precision import PRECISIONS, autocast, compile_modules

__all__ = ["EnsembleInputLinear", "EnsembleLayerNorm", "EnsembleLinear", "EnsembleMLP", "frozen",
           "adam", "PRECISIONS", "autocast", "compile_modules"]

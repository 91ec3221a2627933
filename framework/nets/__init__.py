from framework.nets.ensemble import EnsembleLayerNorm, EnsembleLinear, EnsembleMLP, frozen
from framework.nets.precision import PRECISIONS, autocast, compile_modules

__all__ = ["EnsembleLinear", "EnsembleLayerNorm", "EnsembleMLP", "frozen", "PRECISIONS", "autocast",
           "compile_modules"]

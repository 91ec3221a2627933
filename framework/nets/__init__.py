from framework.nets.ensemble import (EnsembleBlockHeads, EnsembleInputLinear, EnsembleLayerNorm, EnsembleLinear,
                                    EnsembleMLP, frozen)
from framework.nets.optim import adam
from framework.nets.precision import (PRECISIONS, autocast, check_precision, compile_modules, run_compile,
                                      run_precision)

__all__ = ["EnsembleBlockHeads", "EnsembleInputLinear", "EnsembleLayerNorm", "EnsembleLinear", "EnsembleMLP", "frozen",
           "adam", "PRECISIONS", "autocast", "check_precision", "compile_modules",
           "run_compile", "run_precision"]

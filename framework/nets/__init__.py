from framework.nets.ensemble import EnsembleLayerNorm, EnsembleLinear, EnsembleMLP, frozen

__all__ = ["EnsembleLinear", "EnsembleLayerNorm", "EnsembleMLP", "frozen"]

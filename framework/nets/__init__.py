from framework.nets.ensemble import EnsembleLayerNorm, EnsembleLinear, EnsembleMLP

__all__ = ["EnsembleLinear", "EnsembleLayerNorm", "EnsembleMLP"]

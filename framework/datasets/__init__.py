"""Offline datasets: made from this framework's own behaviour policies, stored and loaded as Minari
datasets, with reference returns for normalised scores. See framework/datasets/README.md."""

"""Optuna studies over conditioning strategies (|C_i|, kinematic vs index neighbours) and
hyper-parameters. They use only framework's public functions: compose a config, run it, load
its results (`framework.results.load_runs`). Nothing here yet; the first study is future work."""

"""The framework's public API: what `ablations/`, `paper_figures/` and a researcher's script use.

    cfg = compose(["algo=dac_ac", "env=cheetah_run", "total_steps=20000"])
    result = run(cfg, out_dir="runs/mine", callbacks=[stop_when_good])
    result = resume("runs/mine", ["total_steps=40000"])
    state = ensure_run("runs/mine", cfg)   # skip it if finished, resume it if not, start it if missing
    frame = load_runs(["runs/", "studies/context_size_cheetah_run/"])
    path = make_dataset(*parse_make_args(["env=cartpole_swingup", "level=expert"]))

`compose` checks a config the way the command line does (the same one-line ConfigErrors: keys,
values, the env and the strategy's fit to it); `compose_all` checks every job before any runs.
A callback is called after every evaluation with an `EvalEvent` (step, the metrics row, the run
directory, the agent: its `act(obs, evaluate=True)` and, with an actor, `action_probabilities(obs)`
(each dimension's) or `joint_action_probabilities(obs)` (every joint action's, for small N)
at e.g. `first_observation(cfg)`) and stops the run by returning True: Optuna's `trial.report` and
`should_prune` go through one. `run` works in-process, several times in one process and off the
main thread. A non-finite loss or an interruption raises `Stop` (its `code` is the exit status
the command line uses; EXIT_PREEMPTED after SIGTERM, SIGUSR1 or SIGUSR2, with a checkpoint).
Result files are written with `atomic_write` / `atomic_write_text`; a results table's cell over seeds
is `interval_cell` (mean +- the 95% t-interval's half-width, with n; framework/intervals.py). `slurm` and `plan` are what
the launchers of figures and studies share: requeueing a job after a time-limit warning, submitting
and watching sbatch arrays; a dry run's compute estimate. `arguments` is the one key=value front end
(the grammar, did-you-mean over a command's own keys and the framework's) that `python -m ablations` uses.

Attributes:
    Callback: `Callable[[EvalEvent], bool | None]`, called after every evaluation with an
        [EvalEvent][framework.api.EvalEvent]; True stops the run (a checkpoint is saved first).
    EXIT_PREEMPTED: 75, the exit status ([Stop][framework.api.Stop]'s `code`) of a run stopped by
        SIGTERM, SIGUSR1 or SIGUSR2 after writing its checkpoint: resume it to continue.
    RUNTIME_KEYS: the config keys that change neither what a run computes nor what its checkpoint
        holds: a run's saved config and the job that continues or reuses it may differ in these only.
    OUTPUT_KEYS: of RUNTIME_KEYS, what is filmed and where it is logged.
    RESUME_OVERRIDABLE: of RUNTIME_KEYS, those [resume][framework.api.resume] may set: a longer
        budget, another machine, videos and loggers.
    CONF_DIR: framework/conf, the Hydra config tree (config.yaml and the groups algo/, env/, strategy/).
    PUBLISHED: {task: (random, expert)} returns of Beeson et al. 2024, the published references
        [normalised_score][framework.api.normalised_score] can take.
    INTERVAL_KINDS: the spreads a results cell can show over seeds: "ci" (the 95% t-interval of the
        mean, the default) and "std" (the sample standard deviation).
"""
from framework import arguments, keys, plan, slurm
from framework.analysis import config_differences, load_runs
from framework.arguments import parse_value
from framework.config import CONF_DIR
from framework.datasets.make import make as make_dataset
from framework.datasets.make import parse_args as parse_make_args
from framework.datasets.naming import dataset_id, parse_dataset_id
from framework.datasets.references import PUBLISHED, normalised_score
from framework.datasets.store import data_root, list_datasets, read, read_metadata, resolve
from framework.errors import ConfigError, asks_for_help, print_error
from framework.intervals import KINDS as INTERVAL_KINDS
from framework.intervals import interval_cell, t_band, t_interval
from framework.markdown_table import markdown_table
from framework.results import OUTPUT_KEYS, RESUME_OVERRIDABLE, RUNTIME_KEYS, WriteFailed, atomic_write, atomic_write_text
from framework.runner import (EnvSpec, RunResult, compose, compose_all, coordination_summary, ensure_run, env_spec,
                              first_observation, resume, resume_config, run, run_state)
from framework.train import EXIT_PREEMPTED, Callback, EvalEvent, Stop
from strategies.adaptive import Settle
from strategies.show import recovery

__all__ = [
    # composing and running
    "compose", "compose_all", "env_spec", "EnvSpec", "coordination_summary", "first_observation", "recovery", "Settle", "run", "resume", "resume_config",
    "run_state", "ensure_run", "RunResult", "EvalEvent", "Callback", "Stop", "EXIT_PREEMPTED", "RESUME_OVERRIDABLE",
    "RUNTIME_KEYS", "OUTPUT_KEYS", "CONF_DIR",
    # clusters
    "slurm", "plan",
    # reading and writing results
    "load_runs", "config_differences", "markdown_table", "atomic_write", "atomic_write_text", "WriteFailed",
    # intervals over seeds: the results tables' cell
    "interval_cell", "t_interval", "t_band", "INTERVAL_KINDS",
    # offline datasets
    "make_dataset", "parse_make_args", "list_datasets", "data_root", "resolve", "read", "read_metadata",
    "dataset_id", "parse_dataset_id", "PUBLISHED", "normalised_score",
    # the command lines' one grammar and checks, and errors
    "parse_value", "arguments", "keys", "ConfigError", "print_error", "asks_for_help",
]

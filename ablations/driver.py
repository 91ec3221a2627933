"""Running a study: create or join it in its storage, then work through its trials.

One trial is one point of the space, run for seeds 0..seeds-1 one after another; each run is an
ordinary run directory `<study dir>/runs/<point>/s<seed>/`. Grid studies queue every point once
when the study is created (and, on a rerun, the points that have no live or finished trial), and
workers only pop queued trials, under the study's lock: a point never runs twice, whatever the
number of workers or machines (Optuna's GridSampler draws points itself and may hand one point to
two workers). TPE studies ask the sampler for new trials until `trials` have been used.

Pruning: after every evaluation the trial reports at step `seed index * total_steps + env step`
(so two trials compare the same seed at the same point of its run) the seed's return
(`final`) or its area under the curve so far (`auc`), and a callback stops the run if the pruner
says so; the trial is then pruned, its partial runs kept.
"""
from __future__ import annotations

import math
import os
import socket
import subprocess
import sys
import time
from pathlib import Path
from typing import Callable

import optuna
import pandas as pd
from optuna.trial import TrialState

from ablations import _framework, plots, report
from ablations.spec import Study, point_label, point_name
from ablations.storage import Heartbeat, open_storage, worker_command_line
from framework import api
from framework.api import ConfigError

# runner(overrides, run_dir, on_eval) -> RunOutcome; tests pass a hand-made one
Runner = Callable[[list[str], Path, _framework.OnEval], _framework.RunOutcome]


class Interrupted(Exception):
    """Ctrl-C during a trial: the trial is failed as interrupted (a rerun queues it again), the worker ends."""


class WorkersFailed(Exception):
    """Workers ended with points of the study left unfinished: which, and where their logs are."""


def one_line(error: BaseException) -> str:
    text = str(error).strip().splitlines()
    return f"{type(error).__name__}: {text[0]}" if text else type(error).__name__


def auc(steps: list[float], returns: list[float]) -> float:
    """Mean evaluation return under the curve: the trapezoid area over the steps, divided by their span."""
    if len(steps) == 1:
        return float(returns[0])
    area = sum((s1 - s0) * (r0 + r1) / 2 for s0, s1, r0, r1 in zip(steps, steps[1:], returns, returns[1:]))
    return area / (steps[-1] - steps[0])


def framework_runner(overrides: list[str], run_dir: Path, on_eval: _framework.OnEval) -> _framework.RunOutcome:
    """Run one seed with the framework. A run directory left by an earlier try of this point (a
    preempted or lost worker) is reused where it holds this config's run: its evaluations so far
    are replayed to on_eval, then a finished run is taken as it is and an unfinished one resumed
    from its checkpoint. One without a checkpoint or made with another config is replaced."""
    cfg = _framework.compose(overrides)
    try:
        state = api.run_state(run_dir, cfg)
    except ConfigError:
        state = "another config"
    if state in ("finished", "unfinished"):
        metrics = run_dir / "metrics.csv"
        rows = pd.read_csv(metrics).to_dict("records") if metrics.is_file() and metrics.stat().st_size else []
        for row in rows:
            if on_eval(int(row["step"]), row):
                return _framework.RunOutcome(rows, True)
        if state == "finished":
            return _framework.RunOutcome(rows, False)
        return _framework.resume(cfg, run_dir, on_eval)
    if run_dir.exists():
        cfg.overwrite = True
    return _framework.run(cfg, run_dir, on_eval)


def _pruner(spec: Study):
    if spec.pruner == "median":
        return optuna.pruners.MedianPruner(n_startup_trials=spec.pruner_startup, n_warmup_steps=0)
    return optuna.pruners.NopPruner()


def create_or_join(spec: Study, storage, lock) -> optuna.Study:
    """The study in its storage, created with its grid queued, or joined after checking that it is this study."""
    sampler = optuna.samplers.TPESampler(constant_liar=True) if spec.sampler == "tpe" else None
    signature = spec.signature()
    with lock.held():
        study = optuna.create_study(study_name=spec.name, storage=storage, direction=spec.direction,
                                    sampler=sampler, pruner=_pruner(spec), load_if_exists=True)
        stored = study.user_attrs.get("signature")
        if stored is None:
            study.set_user_attr("signature", signature)
            study.set_user_attr("study", spec.study)
        elif stored != signature:
            which = next(k for k in signature if stored.get(k) != signature[k])
            raise ConfigError(f"study '{spec.name}' exists in the storage with a different {which} "
                              f"(stored: {stored.get(which)}, asked: {signature[which]}); "
                              "pass out_dir= (journal) or name= for a new study")
        if spec.sampler == "grid":
            _queue_missing_points(spec, study)
    return study


def _queue_missing_points(spec: Study, study: optuna.Study) -> None:
    live = (TrialState.WAITING, TrialState.RUNNING, TrialState.COMPLETE, TrialState.PRUNED)
    taken = set()
    for trial in study.get_trials(deepcopy=False):
        point = trial.user_attrs.get("point")
        if trial.state in live or (trial.user_attrs.get("raised") and not spec.retry_failed):
            taken.add(point)
    for point in spec.points:
        if point_name(point) not in taken:
            study.enqueue_trial(point, user_attrs={"point": point_name(point)})


def _budget_used(trials) -> int:
    """TPE: trials that count against `trials`; a retry or a resumption replaces the trial before it."""
    return len(trials) - sum(1 for t in trials if "failed_trial" in t.system_attrs or "resumes" in t.user_attrs)


WAIT = object()


def _next_trial(spec: Study, study: optuna.Study):
    """A trial to run, WAIT (others are still running trials that may be retried), or None (done)."""
    optuna.storages.fail_stale_trials(study)
    trials = study.get_trials(deepcopy=False)
    if any(t.state == TrialState.WAITING for t in trials):
        return study.ask()
    if spec.sampler == "tpe" and _budget_used(trials) < spec.trials:
        return study.ask()
    if any(t.state == TrialState.RUNNING for t in trials):
        return WAIT
    return None


def _suggest(spec: Study, study: optuna.Study, trial: optuna.Trial) -> dict:
    from optuna.distributions import CategoricalDistribution, IntDistribution

    if spec.sampler == "grid":
        # A queued point's keys (fixed_params), or a retried trial's (its params).
        frozen = study.get_trials(deepcopy=False)[trial.number]  # a trial's number is its index in the study
        keys = frozen.system_attrs.get("fixed_params") or frozen.params
        return {key: trial.suggest_categorical(key, choices) for key, choices in spec.choices().items() if key in keys}
    params = {}
    for key, dist in spec.distributions.items():
        if isinstance(dist, CategoricalDistribution):
            params[key] = trial.suggest_categorical(key, dist.choices)
        elif isinstance(dist, IntDistribution):
            params[key] = trial.suggest_int(key, dist.low, dist.high, log=dist.log)
        else:
            params[key] = trial.suggest_float(key, dist.low, dist.high, log=dist.log)
    return params


def _finish(study: optuna.Study, trial: optuna.Trial, state: TrialState, value: float | None = None,
            reason: str | None = None, raised: bool = True) -> None:
    """Record the trial's end; a trial another worker already failed as stale (its retry runs) stays as it is.
    `raised`: the trial failed by an error of its own (a rerun queues it again only with retry_failed)."""
    try:
        if reason is not None:
            trial.set_user_attr("reason", reason)
            trial.set_user_attr("raised", raised)
        study.tell(trial, value, state=state, skip_if_finished=True)
    except optuna.exceptions.UpdateFinishedTrialError:
        pass


def _run_trial(spec: Study, study: optuna.Study, trial: optuna.Trial, runner: Runner, threads: int, lock) -> None:
    heartbeat = Heartbeat(study._storage, trial._trial_id, spec.heartbeat)
    params, point = {}, trial.user_attrs.get("point") or f"trial{trial.number:04d}"
    try:
        params = _suggest(spec, study, trial)
        trial.set_user_attr("point", point)
        trial.set_user_attr("worker", f"{socket.gethostname()}:{os.getpid()}")
        if _framework.slurm.job_id():
            trial.set_user_attr("slurm_job", _framework.slurm.job_id())
        value = _objective(spec, trial, params, point, runner, threads)
    except optuna.TrialPruned:
        _finish(study, trial, TrialState.PRUNED)
    except (KeyboardInterrupt, Interrupted):
        _finish(study, trial, TrialState.FAIL, reason="interrupted", raised=False)
        raise Interrupted from None
    except _framework.Preempted as e:
        # The run is checkpointed: the trial ends as preempted and its point is queued at once, so the
        # next worker to look (this job requeued, or another) resumes the run. Preemption is routine on
        # a cluster, so it is not a failure and does not use up the one retry a lost worker's trial gets.
        with lock.held():  # unless another worker failed it as stale meanwhile: then its retry is queued
            if study.get_trials(deepcopy=False)[trial.number].state == TrialState.RUNNING:
                _finish(study, trial, TrialState.FAIL, reason=f"preempted: {e}", raised=False)
                study.enqueue_trial(params, user_attrs={"point": point, "resumes": trial.number})
        raise
    except Exception as e:  # noqa: BLE001  (any error of one trial is that trial's failure; the study goes on)
        _finish(study, trial, TrialState.FAIL, reason=one_line(e))
        print(f"trial {trial.number} failed: {one_line(e)}", file=sys.stderr)
    else:
        _finish(study, trial, TrialState.COMPLETE, value)
    finally:
        heartbeat.stop()


def _objective(spec: Study, trial: optuna.Trial, params: dict, point: str, runner: Runner, threads: int) -> float:
    values = []
    per_run = None
    for index, seed in enumerate(range(spec.seeds)):
        overrides = spec.run_overrides(params, seed, threads)
        per_run = per_run or int(_framework.compose(overrides).total_steps)
        run_dir = spec.out_dir / "runs" / point / f"s{seed}"
        record = {"run_dir": str(run_dir.relative_to(spec.out_dir)), "state": "RUNNING"}
        trial.set_user_attr(f"seed_{seed}", record)
        steps, returns = [], []

        def on_eval(step: int, row: dict) -> bool:
            steps.append(step)
            returns.append(float(row["eval_return_mean"]))
            value = returns[-1] if spec.objective == "final" else auc(steps, returns)
            trial.report(value, index * per_run + step)
            return trial.should_prune()

        outcome = runner(overrides, run_dir, on_eval)
        if outcome.stopped is False and not outcome.rows:
            raise RuntimeError(f"seed {seed}: the run wrote no evaluation")
        last = outcome.rows[-1] if outcome.rows else {}
        value = float(last.get("eval_return_mean", math.nan)) if spec.objective == "final" else auc(steps, returns)
        record.update(state="PRUNED" if outcome.stopped else "COMPLETE", steps=int(last.get("step", 0)),
                      final_return=float(last.get("eval_return_mean", math.nan)),
                      auc=auc(steps, returns) if steps else math.nan,
                      final_q_mean=float(last.get("q_mean", math.nan)))
        trial.set_user_attr(f"seed_{seed}", record)
        if outcome.stopped:
            raise optuna.TrialPruned(f"pruned at seed {seed}, step {record['steps']}")
        if spec.objective == "final" and not math.isfinite(value):
            raise RuntimeError(f"seed {seed}: non-finite final return {value}")
        values.append(value)
    return sum(values) / len(values)


def work(spec: Study, study: optuna.Study, lock, runner: Runner, threads: int) -> None:
    """Run trials until the study has none left to run (waiting while other workers' trials may still fail)."""
    while True:
        with lock.held():
            trial = _next_trial(spec, study)
        if trial is None:
            return
        if trial is WAIT:
            time.sleep(spec.heartbeat)
            continue
        _run_trial(spec, study, trial, runner, threads, lock)
        report.write(spec, study)


def cores() -> int:
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1


def print_plan(spec: Study, bench: Path | None = None) -> None:
    """dry_run=true: every grid point's runs, their budget and estimated update time (framework.plan)."""
    plan = _framework.plan
    rows, source = plan.load_bench(bench, option="bench=<path>")
    points = spec.points if spec.sampler == "grid" else [{}] * spec.trials
    shape = None
    names = [point_label(point) if point else f"a {spec.sampler} trial" for point in points]
    width = max([36, *map(len, names)])  # a long point keeps its columns under the header's
    header = f"{'point':<{width}} {'seeds':>5} {'steps':>8} {'h/run':>7}  rate"
    lines, total, unestimated = [header, "-" * len(header)], 0.0, 0
    cfgs = spec.point_configs or _framework.compose_all([spec.run_overrides(point, 0, 1) for point in points])
    for point, name, cfg in zip(points, names, cfgs):
        shape = shape or _framework.env_spec(cfg)
        rate = plan.update_rate(cfg, shape.obs_dim, shape.n_dims, rows)
        hours = plan.run_hours(cfg, rate)
        if math.isfinite(hours):
            total += hours * spec.seeds
        else:
            unestimated += spec.seeds
        lines.append(f"{name:<{width}} {spec.seeds:>5} {cfg.total_steps:>8} {plan.format_hours(hours):>7}  "
                     f"{plan.format_rate(rate)}")
    runs = len(points) * spec.seeds
    where = (f"{spec.workers} SLURM worker jobs (one array)" if spec.launcher == "slurm"
             else f"{spec.workers} local worker processes")
    print(f"study {spec.name} on {spec.env} ({spec.scale}), {spec.sampler}: {len(points)} trials x {spec.seeds} seeds "
          f"= {runs} runs by {where}, storage {spec.storage or spec.out_dir / 'journal.log'}")
    print("\n".join(lines))
    print(plan.format_total(total, runs > unestimated, unestimated, source))


def run(spec: Study, args: list[str], runner: Runner = framework_runner, worker: bool = False) -> Path:
    """Run (or resume, or join) the study: `workers` local processes, or this one for workers=1."""
    if spec.dry_run:
        print_plan(spec, spec.bench)
        return spec.out_dir
    held = report.stored_name(spec.out_dir)
    if held not in (None, spec.name):  # its runs would share run directories with this study's
        raise ConfigError(f"{spec.out_dir} holds study '{held}'; a study directory holds one study: "
                          "pass another out_dir=")
    if spec.launcher == "slurm" and not worker:
        _check_slurm(spec)
    storage, lock = open_storage(spec.storage, spec.out_dir, spec.name, spec.heartbeat)
    study = create_or_join(spec, storage, lock)
    # A SLURM job's CPUs are its own; local workers share this machine's.
    threads = max(1, cores() // (1 if _framework.slurm.job_id() else spec.workers))
    if spec.launcher == "slurm" and not worker:
        _launch_slurm(spec, args, study)
    elif worker or spec.workers == 1:
        try:
            work(spec, study, lock, runner, threads)
        except (Interrupted, KeyboardInterrupt):  # Ctrl-C inside a trial, or between trials
            report.write(spec, study)
            raise Interrupted from None
    else:
        _run_local_workers(spec, args, study)
    if not worker:
        report.write(spec, study)
        plots.draw(spec.out_dir, study)
    return spec.out_dir


def _worker_env(spec: Study) -> dict:
    """A worker's environment: this one, plus the password a storage= URL held (Storage.worker_env)."""
    return {**os.environ, **(spec.storage.worker_env if spec.storage else {})}


def _run_local_workers(spec: Study, args: list[str], study: optuna.Study) -> None:
    """`workers` processes here (no more than the trials left), each the same command line: it joins
    the study this process created."""
    needed = workers_needed(spec, study)
    print(f"{f'starting {needed}' if needed else 'started no'} local worker processes {_for_what(spec, study)}",
          file=sys.stderr)
    if not needed:
        return
    command = [sys.executable, "-m", "ablations", *worker_command_line(args, spec.storage), "--worker"]
    procs = [subprocess.Popen(command, env=_worker_env(spec)) for _ in range(needed)]
    try:
        codes = [p.wait() for p in procs]
    except KeyboardInterrupt:
        codes = [p.wait() for p in procs]  # they got the same Ctrl-C and fail their trials as interrupted
    if any(codes):
        report.write(spec, study)
        if set(codes) <= {0, 130}:
            raise Interrupted
        raise RuntimeError(f"workers exited with codes {codes}")


def _remaining(spec: Study, study: optuna.Study) -> int:
    """Trials a worker could still run: queued ones, running ones (they may go stale and be queued
    again) and, for TPE, the budget not yet asked for."""
    trials = study.get_trials(deepcopy=False, states=(TrialState.WAITING, TrialState.RUNNING))
    unasked = max(spec.trials - _budget_used(study.get_trials(deepcopy=False)), 0) if spec.sampler == "tpe" else 0
    return len(trials) + unasked


def workers_needed(spec: Study, study: optuna.Study) -> int:
    """How many of the `workers` asked for have work: at most one per remaining trial, none when none remain."""
    return min(spec.workers, _remaining(spec, study))


def _for_what(spec: Study, study: optuna.Study) -> str:
    """The reason in the line that says how many workers start: '(of workers=4): 2 trials remain'."""
    remaining = _remaining(spec, study)
    if not remaining:
        done = len(study.get_trials(deepcopy=False, states=(TrialState.COMPLETE, TrialState.PRUNED)))
        return f"(of workers={spec.workers}): no trial remains, {done} complete or pruned"
    return f"(of workers={spec.workers}): " + ("1 trial remains" if remaining == 1 else f"{remaining} trials remain")


def _check_slurm(spec: Study) -> None:
    """Before any job: sbatch on PATH, the partition known, a PostgreSQL host the job nodes can reach."""
    _framework.slurm.check_partition(spec.partition)
    _framework.slurm.check_request(_sbatch_options(spec))
    if spec.storage is None:
        return
    from sqlalchemy.engine import make_url

    host = make_url("postgresql://" + spec.storage.url.split("://", 1)[1]).host or ""
    nodes = _framework.slurm.partition_nodes(spec.partition)
    if host in ("localhost", "127.0.0.1", "::1") and nodes != [socket.gethostname().split(".")[0]]:
        raise ConfigError(f"storage: {host} is this machine; the worker jobs run on {', '.join(nodes)}, where "
                          f"{host} is another: name a host they can reach")


def _sbatch_options(spec: Study) -> list[str]:
    return _framework.slurm.sbatch_options(spec.partition, spec.sbatch)


def _launch_slurm(spec: Study, args: list[str], study: optuna.Study) -> None:
    """`workers` worker jobs as one sbatch array, each the same command as a local worker; waits for
    them. Points left unfinished (a job failed twice on one) raise WorkersFailed with the jobs' logs."""
    needed = workers_needed(spec, study)
    if not needed:
        print(f"submitted no worker jobs {_for_what(spec, study)}", file=sys.stderr)
        return
    command = [sys.executable, "-m", "ablations", *worker_command_line(args, spec.storage), "--worker"]
    submitted = _framework.slurm.submit_array(command, needed, spec.out_dir / "slurm", spec.name,
                                              _sbatch_options(spec), env=_worker_env(spec))
    print(f"submitted {needed} worker jobs {_for_what(spec, study)} as array {submitted.job_id} "
          f"(logs {submitted.log_pattern}); progress: python -m ablations show {spec.out_dir}", file=sys.stderr)
    try:
        states = _framework.slurm.wait(submitted)
    except KeyboardInterrupt:
        raise Interrupted from None
    ended = {task: state for task, state in states.items() if state[0] != "COMPLETED"}
    for task, (state, code) in ended.items():
        print(f"worker job {task} ended {state or 'unknown'} (exit {code or '?'}): log "
              f"{submitted.log(int(task.rsplit('_', 1)[1]))}", file=sys.stderr)
    report.write(spec, study)
    finished = (TrialState.COMPLETE, TrialState.PRUNED)
    done = {t.user_attrs.get("point") for t in study.get_trials(deepcopy=False) if t.state in finished}
    missing = [point_name(p) for p in spec.points if point_name(p) not in done] if spec.sampler == "grid" else []
    if missing:
        logs = ", ".join(f"{task}: {submitted.log(int(task.rsplit('_', 1)[1]))}" for task in ended) or "none failed"
        raise WorkersFailed(f"{len(missing)} points unfinished ({', '.join(missing[:3])}); worker logs {logs}; "
                            "rerun the command to run them")

"""framework.runner, through framework.api: compose with the command line's checks, run with callbacks,
resume, ensure_run (skip / resume / refuse / start), run-directory ownership."""
import os
import subprocess
import sys
import threading

import numpy as np
import pandas as pd
import pytest

import framework.train as train_module
from framework import api
from framework.errors import ConfigError
from framework.results import RunDir
from tests.helpers import learning_columns, make_cfg
from tests.helpers import ROOT
from tests.helpers import TINY_RUN as TINY

TINY_RUN = [*TINY, "algo=decqn", "total_steps=500"]  # 125-step episodes, evaluated at each episode end


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """The uninterrupted run every other run here is compared with."""
    result = api.run(api.compose(TINY_RUN), out_dir=tmp_path_factory.mktemp("reference"))
    return result.run_dir


def test_compose_is_the_command_lines_config():
    cfg = api.compose(["algo=dac_ddpg", "env=cheetah_run", "critic.lr=0.5"])
    expected = make_cfg("algo=dac_ddpg", "env=cheetah_run", "critic.lr=0.5", "out_dir=null")
    assert cfg == expected and cfg.out_dir is None and cfg.strategy.name == "full"


@pytest.mark.parametrize("overrides, fragment", [
    (["critc.lr=0.1"], "did you mean 'critic.lr'"),
    (["+totl_steps=5"], "did you mean 'total_steps'"),      # Hydra's add syntax is checked too
    (["~critic.lr"], "cannot delete 'critic.lr'"),          # and its delete syntax
    (["env.bins=1"], "env.bins"),                           # env keys: the env is built
    (["env=gym", "env.id=NoSuchEnv-v9"], "env.id"),
    (["strategy=kinematic", "k=1", "env=gym", "env.id=Pendulum-v1"], "kinematic tree"),  # strategy-env fit
    (["seed=0,1"], "sweep"),
    (["overwrite=maybe"], "overwrite"),
])
def test_compose_refuses_bad_input_in_one_line(overrides, fragment):
    with pytest.raises(ConfigError) as info:
        api.compose(overrides)
    assert fragment in str(info.value) and "\n" not in str(info.value)


def test_compose_all_checks_every_job_before_returning():
    with pytest.raises(ConfigError, match="env.bins"):
        api.compose_all([["env.bins=3"], ["env.bins=1"]])


def test_callbacks_see_every_evaluation_and_can_stop_the_run(tmp_path, reference):
    events = []

    def stop_at_250(event):
        events.append((event.step, event.row["eval_return_mean"], event.run_dir, event.agent is not None))
        return event.step >= 250

    result = api.run(api.compose(TINY_RUN), out_dir=tmp_path / "stopped", callbacks=[stop_at_250])
    assert result.stopped and [r["step"] for r in result.metrics] == [125, 250]
    assert [e[0] for e in events] == [125, 250] and all(e[2] == tmp_path / "stopped" and e[3] for e in events)
    expected = learning_columns(reference)
    assert [e[1] for e in events] == expected["eval_return_mean"].tolist()[:2]
    # The stop came at an episode end: resuming it reproduces the uninterrupted run exactly.
    resumed = api.resume(result.run_dir)
    assert not resumed.stopped
    pd.testing.assert_frame_equal(learning_columns(result.run_dir), expected)


@pytest.mark.slow
def test_runs_repeat_in_one_process_and_off_the_main_thread(tmp_path, reference):
    api.run(api.compose(TINY_RUN), out_dir=tmp_path / "again")
    failures = []
    thread = threading.Thread(target=lambda: failures.extend(
        _run_or_error(api.compose(TINY_RUN), tmp_path / "thread")))
    thread.start()
    thread.join()
    assert not failures, failures
    for run_dir in ("again", "thread"):
        pd.testing.assert_frame_equal(learning_columns(tmp_path / run_dir), learning_columns(reference))


def _run_or_error(cfg, out_dir):
    try:
        api.run(cfg, out_dir=out_dir)
        return []
    except Exception as e:  # noqa: BLE001  (reported to the main thread's assertion)
        return [repr(e)]


def test_a_directory_with_results_is_refused_or_replaced_on_request(tmp_path, reference):
    import shutil

    run_dir = tmp_path / "taken"
    shutil.copytree(reference, run_dir)
    before = (run_dir / "metrics.csv").read_text()
    with pytest.raises(ConfigError, match="resume=.*overwrite=true"):
        api.run(api.compose([*TINY_RUN, "seed=8"]), out_dir=run_dir)
    assert (run_dir / "metrics.csv").read_text() == before  # nothing touched
    api.run(api.compose([*TINY_RUN, "seed=8", "overwrite=true"]), out_dir=run_dir)
    twin = api.run(api.compose([*TINY_RUN, "seed=8"]), out_dir=tmp_path / "twin").run_dir
    pd.testing.assert_frame_equal(learning_columns(run_dir), learning_columns(twin))
    # train.jsonl was replaced, not appended to
    assert (run_dir / "train.jsonl").read_text().count("\n") == (twin / "train.jsonl").read_text().count("\n")


def test_a_live_run_holds_its_directory(tmp_path):
    held = RunDir(tmp_path / "held")
    held.claim()
    try:
        with pytest.raises(ConfigError, match=f"in use by a live run \\(pid {os.getpid()}\\)"):
            api.run(api.compose(TINY_RUN), out_dir=held.path)
    finally:
        held.release()


@pytest.mark.slow
def test_a_killed_holder_leaves_no_stale_lock_and_stale_temporaries_are_removed(tmp_path):
    run_dir = tmp_path / "killed"
    code = (f"from framework.results import RunDir; import time; RunDir({str(run_dir)!r}).claim(); "
            "print('held', flush=True); time.sleep(60)")
    proc = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True,
                            env={**os.environ, "PYTHONPATH": ROOT})
    assert proc.stdout.readline().strip() == "held"
    with pytest.raises(ConfigError, match=f"pid {proc.pid}"):
        RunDir(run_dir).claim()
    proc.kill()
    proc.wait()
    stale = run_dir / ".checkpoint.pt.x1y2.tmp"
    stale.write_bytes(b"half a checkpoint")
    foreign = run_dir / ".notes.txt.tmp"  # not one of the run's own files: left alone
    foreign.write_text("mine")
    claimed = RunDir(run_dir)
    claimed.claim()
    claimed.release()
    assert not stale.exists() and foreign.exists()


def test_resume_accepts_saved_values_and_refuses_changes(reference):
    cfg = api.resume_config(reference, ["threads=1", "seed=7", "critic.hidden=32", "total_steps=1000"])
    assert cfg.total_steps == 1000 and cfg.threads == 1
    assert api.resume_config(reference, ["threads=2"]).threads == 2  # threads do not change the arithmetic
    assert api.resume_config(reference, ["precision_force=true"]).precision_force is True  # bf16 on another CPU
    with pytest.raises(ConfigError, match="only total_steps, progress, device, threads, precision_force can be "
                                          "changed.*'seed'"):
        api.resume_config(reference, ["seed=8"])


def test_resume_past_the_saved_step_is_refused(tmp_path, reference):
    import shutil

    run_dir = tmp_path / "finished"
    shutil.copytree(reference, run_dir)
    with pytest.raises(ConfigError, match="already at step 500, past total_steps=250"):
        api.resume(run_dir, ["total_steps=250"])


def test_a_resume_that_extends_a_run_rewrites_its_record(tmp_path, reference, capsys):
    import shutil

    from omegaconf import OmegaConf

    run_dir = tmp_path / "extended"
    shutil.copytree(reference, run_dir)
    capsys.readouterr()
    api.resume(run_dir, ["total_steps=625", "precision_force=true"])
    printed = capsys.readouterr().err.splitlines()
    # progress=false: a line per evaluation (one, at step 625), and the summary line last.
    assert [line for line in printed if line.startswith("step ")] == [
        next(line for line in printed if line.startswith("step 625/625: return "))]
    assert printed[-1].startswith("finished at step 625: final return ") and printed[-1].endswith(
        f"625 steps in {api.load_runs([run_dir])['wall_s'].iloc[-1]:.0f} s; run directory {run_dir}")
    saved = OmegaConf.load(run_dir / "config.yaml")
    # Every key a resume may change says what the run now is.
    assert saved.total_steps == 625 and saved.precision_force is True
    assert not list(run_dir.glob(".config.yaml.*.tmp"))  # written beside and renamed
    frame = api.load_runs([run_dir])
    assert frame["step"].max() == 625 and set(frame["total_steps"]) == {625}
    capsys.readouterr()
    result = api.resume(run_dir)  # a plain resume: nothing to do, said in one line
    lines = capsys.readouterr().err.splitlines()
    assert lines == [f"{run_dir} is finished at step 625 (total_steps=625); pass a larger total_steps to extend it"]
    assert result.metrics[-1]["step"] == 625


def test_the_lines_a_run_prints_change_none_of_its_numbers(tmp_path, reference, capsys):
    cfg = api.compose([*TINY_RUN, "progress=true"])  # the bar instead of a line per evaluation
    result = api.run(cfg, out_dir=tmp_path / "bar")
    pd.testing.assert_frame_equal(learning_columns(result.run_dir), learning_columns(reference))
    printed = capsys.readouterr().err.splitlines()
    assert not [line for line in printed if line.startswith("step ")]
    assert printed[-1].startswith("finished at step 500: final return ")


def test_resume_gives_keys_added_since_the_run_their_defaults(tmp_path, reference):
    import shutil

    from omegaconf import OmegaConf

    run_dir = tmp_path / "older"
    shutil.copytree(reference, run_dir)
    saved = OmegaConf.load(run_dir / "config.yaml")
    del saved.actor["behaviour"]  # as a run made before actor.behaviour existed
    (run_dir / "config.yaml").write_text(OmegaConf.to_yaml(saved))
    assert api.resume_config(run_dir).actor.behaviour == "sample"
    (run_dir / "config.yaml").write_text("seed: 0\n")
    with pytest.raises(ConfigError, match="not a run config"):
        api.resume_config(run_dir)


def test_env_spec_names_the_envs_shape():
    spec = api.env_spec(api.compose(["env=cheetah_run"]))
    assert (spec.obs_dim, spec.n_dims, len(spec.actuator_names)) == (17, 6, 6)


def test_ensure_run_starts_skips_resumes_and_refuses_and_says_which_first(tmp_path, reference):
    cfg, said = api.compose(TINY_RUN), []
    run_dir = tmp_path / "run"
    assert api.ensure_run(run_dir, cfg, on_state=said.append) == "missing"
    assert learning_columns(run_dir).equals(learning_columns(reference))
    written = (run_dir / "metrics.csv").read_text()
    assert api.ensure_run(run_dir, cfg, on_state=said.append) == "finished"
    assert (run_dir / "metrics.csv").read_text() == written  # nothing ran
    cut = tmp_path / "cut"
    api.run(cfg, out_dir=cut, callbacks=[lambda event: event.step >= 250])  # stopped, checkpointed at step 250
    assert api.ensure_run(cut, cfg, on_state=said.append) == "unfinished"
    assert pd.read_csv(cut / "metrics.csv")["step"].tolist() == [125, 250, 375, 500]
    assert said == ["missing", "finished", "unfinished"]
    with pytest.raises(ConfigError, match=r"was made with critic.lr=.*this job asks for 0.5; move it elsewhere"):
        api.ensure_run(run_dir, api.compose([*TINY_RUN, "critic.lr=0.5"]), hint="move it elsewhere",
                       on_state=said.append)
    assert len(said) == 3  # refused before it was told anything


def test_ensure_run_replaces_results_left_without_a_checkpoint(tmp_path, reference):
    run_dir = tmp_path / "run"
    run_dir.mkdir()
    (run_dir / "metrics.csv").write_text("step,eval_return_mean\n125,0.0\n")  # a run killed before its first checkpoint
    assert api.ensure_run(run_dir, api.compose(TINY_RUN)) == "missing"
    assert learning_columns(run_dir).equals(learning_columns(reference))


def test_a_saved_config_with_an_interpolation_is_refused_unresolved(tmp_path, monkeypatch):
    monkeypatch.setenv("A_SECRET", "do-not-copy-me")
    (tmp_path / "checkpoint.pt").write_bytes(b"")
    (tmp_path / "config.yaml").write_text("algo: decqn\nagent: template\nenv:\n  note: ${oc.env:A_SECRET}\n")
    with pytest.raises(ConfigError, match=r"holds an interpolation at env\.note") as e:
        api.resume_config(tmp_path)
    assert "do-not-copy-me" not in str(e.value)


def test_a_saved_env_id_that_imports_a_module_is_not_imported_unless_named_again(tmp_path, monkeypatch):
    marker = tmp_path / "imported"
    (tmp_path / "crafted_envs.py").write_text(f"open({str(marker)!r}, 'w').close()\n")
    monkeypatch.syspath_prepend(str(tmp_path))  # as a module in the directory one resumes from would be
    (tmp_path / "checkpoint.pt").write_bytes(b"")
    (tmp_path / "config.yaml").write_text("algo: decqn\nagent: template\nstrategy: {name: empty}\n"
                                          "env: {suite: gym, id: 'crafted_envs:Env-v0'}\n")
    with pytest.raises(ConfigError, match=r"whose module 'crafted_envs' would be imported .* repeat "
                                          r"env.id=crafted_envs:Env-v0 on the command line"):
        api.resume_config(tmp_path)
    assert not marker.exists()


def test_coordination_summary_reads_a_game_and_refuses_other_envs_in_one_line():
    assert api.coordination_summary(api.compose(["env=game_climbing"]))["optimum"] == 11.0
    with pytest.raises(ConfigError, match="^cartpole_swingup is not a coordination task"):
        api.coordination_summary(api.compose(["env=cartpole_swingup"]))


def test_first_observation_is_the_envs_first_state():
    assert api.first_observation(api.compose(["env=game_xor"])).tolist() == [1.0]
    cfg = api.compose(["env=coord_pairs", "env.dims=4", "seed=2"])
    assert set(np.abs(api.first_observation(cfg)).tolist()) == {1.0}  # the signs, seeded by cfg.seed


def test_run_and_resume_close_every_env_their_trainer_opened(tmp_path, monkeypatch):
    opened, make_env = [], train_module.make_env

    def tracking_make_env(*args, **kwargs):
        env = make_env(*args, **kwargs)
        env.closed, close = False, env.close
        env.close = lambda: (close(), setattr(env, "closed", True))[0]
        opened.append(env)
        return env
    monkeypatch.setattr(train_module, "make_env", tracking_make_env)
    api.run(api.compose([*TINY, "algo=decqn", "total_steps=250"]), out_dir=tmp_path / "run")
    assert len(opened) == 2 and all(env.closed for env in opened)  # the training and the evaluation env
    api.resume(tmp_path / "run", ["total_steps=375"])
    assert len(opened) == 4 and all(env.closed for env in opened)

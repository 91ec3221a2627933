"""Where a PostgreSQL password may travel: the URL is redacted in everything printed or written,
workers are told of the storage without the password, and a rerun of a finished study starts no
worker. The password test runs a real study with a password-protected role (conftest.py)."""
import os
import uuid

import optuna
import pandas as pd
import pytest

from ablation_helpers import cli, files_holding, start, workers_while_running, write_study
from ablations import driver
from ablations.spec import build
from ablations.storage import redact, resolve_storage, worker_command_line
from framework.errors import ConfigError

TYPED = "postgresql://alice:s3cret@db.example/studies"


def _one_line(result):
    assert result.returncode == 2 and "Traceback" not in result.stderr, result.stderr
    assert len(result.stderr.strip().splitlines()) == 1, result.stderr
    return result.stderr


def test_redact_hides_the_password_after_the_user_and_in_the_query():
    assert redact(TYPED) == "postgresql://alice:***@db.example/studies"
    assert redact("postgresql://a:p%40ss@h:5432/d?sslmode=require") == "postgresql://a:***@h:5432/d?sslmode=require"
    assert redact("postgresql://a@h/d?password=x%26y&sslmode=require") == "postgresql://a@h/d?password=***&sslmode=require"
    assert redact("postgresql://a@h/d") == "postgresql://a@h/d"


def test_a_typed_password_warns_once_and_a_worker_gets_the_url_without_it(capsys):
    storage = resolve_storage({"storage": "postgresql://a:p%40ss@h:1/d?password=no"})
    warning = capsys.readouterr().err
    assert warning.startswith("warning: storage= holds a password") and warning.count("\n") == 1
    assert "p@ss" not in warning and "p%40ss" not in warning
    assert storage.url == "postgresql://a:p%40ss@h:1/d?password=no"  # what this process connects with
    assert storage.worker_args == ("storage=postgresql://a@h:1/d",)
    assert storage.worker_env == {"PGPASSWORD": "p@ss"}
    assert "p@ss" not in repr(storage) and str(storage) == "postgresql://a:***@h:1/d?password=***"
    args = ["study=x", "storage=postgresql://a:p%40ss@h:1/d?password=no", "workers=2"]
    assert worker_command_line(args, storage) == ["study=x", "workers=2", "storage=postgresql://a@h:1/d"]


def test_storage_env_and_storage_file_are_handed_on_by_name(monkeypatch, tmp_path, capsys):
    monkeypatch.setenv("STUDY_DB", TYPED)
    storage = resolve_storage({"storage_env": "STUDY_DB"})
    assert storage.url == TYPED and storage.worker_args == ("storage_env=STUDY_DB",) and not storage.worker_env
    url_file = tmp_path / "db.url"
    url_file.write_text(TYPED + "\n")
    url_file.chmod(0o600)
    storage = resolve_storage({"storage_file": str(url_file)})
    assert storage.url == TYPED and storage.worker_args == (f"storage_file={url_file}",)
    assert capsys.readouterr().err == ""  # neither warns: the password is on no command line
    url_file.chmod(0o644)
    with pytest.raises(ConfigError, match=r"storage_file=.* holds a password and is readable by others \(mode 644\)"):
        resolve_storage({"storage_file": str(url_file)})
    with pytest.raises(ConfigError, match="storage_env=NOPE: the environment has no NOPE"):
        resolve_storage({"storage_env": "NOPE"})
    with pytest.raises(ConfigError, match="name the storage once: storage or storage_env, not both"):
        resolve_storage({"storage": TYPED, "storage_env": "STUDY_DB"})


def test_the_dry_run_plan_shows_the_url_redacted():
    result = cli("study=context_size", "env=cheetah_run", "scale=smoke", "dry_run=true", f"storage={TYPED}")
    assert result.returncode == 0, result.stderr
    assert "s3cret" not in result.stdout + result.stderr
    assert "storage postgresql://alice:***@db.example/studies" in result.stdout.splitlines()[0]
    assert [line for line in result.stderr.splitlines() if line.startswith("warning:")] == [
        line for line in result.stderr.splitlines() if line.strip()]
    assert _one_line(cli("study=context_size", "storage_env=NOPE")).startswith("error: storage_env=NOPE")


def test_workers_needed_is_at_most_one_per_remaining_trial_and_none_when_none_remain(tmp_path):
    spec = build([f"study={write_study(tmp_path / 's.yaml', {'actor_freq': [1, 2, 4]})}", "workers=4"])
    study = optuna.create_study()
    assert driver.workers_needed(spec, study) == 0
    for point in spec.points:
        study.enqueue_trial(point)
    assert driver.workers_needed(spec, study) == 3  # 3 points queued: 3 of the 4 workers
    for _ in range(2):
        trial = study.ask()
        study.tell(trial, 1.0)
    assert driver.workers_needed(spec, study) == 1
    study.tell(study.ask(), 1.0)
    assert driver.workers_needed(spec, study) == 0
    assert driver._for_what(spec, study) == "(of workers=4): no trial remains, 3 complete or pruned"


@pytest.mark.slow
def test_local_workers_of_a_password_protected_study_never_hold_the_password_and_a_rerun_starts_none(
        tmp_path, postgres_password_user):
    user = postgres_password_user
    study_file = write_study(tmp_path / "w.yaml", {"actor_freq": [1, 2]}, seeds=1)
    out_dir = tmp_path / "study"
    args = [f"study={study_file}", f"out_dir={out_dir}", f"name=pw_{uuid.uuid4().hex[:8]}", "heartbeat=1",
            "threads=1", "workers=2"]
    parent = start(*args, f"storage={user.url_with_password}", log=tmp_path / "parent.log")
    workers = workers_while_running(parent, str(out_dir))  # every worker's command line and environment
    log = (tmp_path / "parent.log").read_text()
    assert parent.returncode == 0, log[-3000:]
    assert len(workers) == 2, workers
    for cmdline, environ in workers.values():
        assert not any(s.encode() in cmdline for s in user.spellings()), cmdline
        assert f"storage={user.url}".encode() in cmdline  # the URL without the password
        assert f"PGPASSWORD={user.password}".encode() in environ.split(b"\0")  # the password: in its environment
    trials = pd.read_csv(out_dir / "trials.csv")
    assert sorted(trials["state"]) == ["COMPLETE", "COMPLETE"]
    assert files_holding(out_dir, user.spellings()) == []
    assert not any(s in log for s in user.spellings())
    assert "starting 2 local worker processes (of workers=2): 2 trials remain" in log
    warnings = [line for line in log.splitlines() if line.startswith("warning:")]
    assert len(warnings) == 1 and "storage= holds a password" in warnings[0]
    print(f"\nchecked: {len(workers)} workers' /proc/<pid>/cmdline, {sum(1 for p in out_dir.rglob('*') if p.is_file())}"
          f" files under the study directory, the parent's output: no password")

    # Rerun, the URL now in a file only this user reads: every point is complete, so no worker starts.
    url_file = tmp_path / "db.url"
    url_file.write_text(user.url_with_password)
    url_file.chmod(0o600)
    again = cli(*args, f"storage_file={url_file}")
    assert again.returncode == 0, again.stderr
    assert "started no local worker processes (of workers=2): no trial remains, 2 complete or pruned" in again.stderr
    assert not any(s in again.stdout + again.stderr for s in user.spellings())
    assert len(pd.read_csv(out_dir / "trials.csv")) == 2


@pytest.mark.slow
def test_without_the_password_the_role_is_refused_in_one_line(tmp_path, postgres_password_user, monkeypatch):
    """The role really needs its password (so the test above shows where it travelled)."""
    monkeypatch.delenv("PGPASSWORD", raising=False)
    monkeypatch.setenv("PGPASSFILE", str(tmp_path / "none"))
    study_file = write_study(tmp_path / "w.yaml", {"actor_freq": [1]}, seeds=1)
    result = cli(f"study={study_file}", f"out_dir={tmp_path / 'study'}", f"storage={postgres_password_user.url}")
    assert "cannot connect to" in _one_line(result) and os.path.basename(postgres_password_user.url) in result.stderr

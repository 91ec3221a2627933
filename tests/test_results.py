"""framework.results: atomic writes that fail cleanly, a run directory's links refused, a torn log line."""
import errno
import json
import shutil

import pytest

from framework import api
from framework.errors import ConfigError
from framework.results import RunDir, WriteFailed, atomic_write, read_jsonl
from tests.helpers import TINY_RUN, assert_one_line_error, copy_run, run_cli, tiny_run


def test_a_failed_write_keeps_the_old_file_and_raises_one_line(tmp_path):
    path = tmp_path / "checkpoint.pt"
    path.write_bytes(b"previous")

    def write_then_fail_like_torch_save(f):
        f.write(b"half")
        try:
            raise OSError(errno.ENOSPC, "No space left on device")
        except OSError:  # torch's zip writer reports the failed write as a second, chained error
            raise RuntimeError("[enforce fail at inline_container.cc:664] . unexpected pos")

    with pytest.raises(WriteFailed) as info:
        atomic_write(path, write_then_fail_like_torch_save)
    assert str(info.value) == f"cannot write {path}: No space left on device"
    assert info.value.errno == errno.ENOSPC and info.value.__cause__ is None
    assert path.read_bytes() == b"previous" and [p.name for p in tmp_path.iterdir()] == ["checkpoint.pt"]


# -- a run directory from elsewhere: no entry read or written through a symbolic link ---------------

@pytest.fixture(scope="module")
def finished_run(tmp_path_factory):
    """A tiny run at step 250, checkpointed there; train.jsonl has rows at steps 50 ... 250."""
    return tiny_run(tmp_path_factory.mktemp("results") / "run", total_steps=250)


def snapshot(path):
    """What is at `path`: a file's bytes, a folder's files and their bytes."""
    if path.is_file():
        return path.read_bytes()
    return {str(p.relative_to(path)): p.read_bytes() for p in sorted(path.rglob("*")) if p.is_file()}


ENTRIES = [p.name for p in RunDir("run").entries]


def test_every_entry_a_run_reads_or_writes_is_checked():
    assert {"train.jsonl", "metrics.csv", "conditioning.jsonl", "checkpoint.pt", "config.yaml", "tb", "videos",
            "wandb"} <= set(ENTRIES)


@pytest.mark.parametrize("entry", ENTRIES)
def test_a_resume_refuses_an_entry_that_is_a_symbolic_link_and_touches_nothing(finished_run, tmp_path, entry):
    run_dir = copy_run(finished_run, tmp_path / "run")
    elsewhere = tmp_path / "elsewhere" / entry
    elsewhere.parent.mkdir()
    original = run_dir / entry
    if original.exists():  # the link points at a copy of what was there (the attack: another run's file)
        shutil.move(original, elsewhere)
    elif "." in entry.lstrip("."):
        elsewhere.write_text('{"step": 100, "planted": 1}\n')
    else:
        elsewhere.mkdir()
    original.symlink_to(elsewhere, target_is_directory=elsewhere.is_dir())
    before, metrics = snapshot(elsewhere), (run_dir / "metrics.csv").read_bytes() if entry != "metrics.csv" else None
    with pytest.raises(ConfigError) as info:
        api.resume(run_dir, ["total_steps=375"])
    assert str(info.value) == (f"resume: {original} is a symbolic link (to {elsewhere}); a run reads and writes only "
                               "its own directory's files, never through a link: replace the link with a copy of "
                               "what it points to, or remove it")
    assert snapshot(elsewhere) == before and original.is_symlink()
    if metrics is not None:
        assert (run_dir / "metrics.csv").read_bytes() == metrics


@pytest.mark.parametrize("folder", ["tb", "videos"])
def test_a_link_inside_the_folders_the_run_fills_is_refused_too(tmp_path, folder):
    run = RunDir(tmp_path / "run")
    (run.path / folder / "sub").mkdir(parents=True)
    (tmp_path / "outside").write_text("someone else's")
    link = run.path / folder / "sub" / "step_250.mp4"
    link.symlink_to(tmp_path / "outside")
    with pytest.raises(ConfigError, match=f"^out_dir: {link} is a symbolic link"):
        run.claim()
    assert not run.lock.exists()  # refused before the lock (itself an entry) is opened


def test_the_command_line_refuses_a_linked_entry_in_one_line_before_any_run(finished_run, tmp_path):
    run_dir = copy_run(finished_run, tmp_path / "run")
    shutil.rmtree(run_dir / "tb")
    (tmp_path / "elsewhere").mkdir()
    (run_dir / "tb").symlink_to(tmp_path / "elsewhere", target_is_directory=True)
    assert_one_line_error(run_cli(f"resume={run_dir}", "total_steps=375"),
                          f"resume: {run_dir / 'tb'} is a symbolic link")
    fresh = tmp_path / "fresh"
    fresh.mkdir()
    (fresh / "tb").symlink_to(tmp_path / "elsewhere", target_is_directory=True)  # no results: a fresh run's place
    assert_one_line_error(run_cli("algo=decqn", *TINY_RUN, "total_steps=125", f"out_dir={fresh}"),
                          f"out_dir: {fresh / 'tb'} is a symbolic link")
    assert list((tmp_path / "elsewhere").iterdir()) == []


# -- the torn end of an append ----------------------------------------------------------------------

def rows_at(*steps):
    return "".join(json.dumps({"step": s, "critic_loss": s / 100}) + "\n" for s in steps)


def test_a_torn_line_past_the_rows_kept_is_dropped_with_them(tmp_path):
    log = tmp_path / "train.jsonl"
    log.write_text(rows_at(50, 100, 150) + '{"step": 200, "critic_lo')  # a kill during the append at 200
    assert [r["step"] for r in read_jsonl(log, through_step=150)] == [50, 100, 150]
    assert [r["step"] for r in read_jsonl(log)] == [50, 100, 150]
    # Past the checkpoint, an unreadable row is dropped like the rows after it, wherever it is among them.
    log.write_text(rows_at(50, 100) + "garbage\n" + rows_at(150, 200))
    assert [r["step"] for r in read_jsonl(log, through_step=100)] == [50, 100]


def test_an_unreadable_row_before_rows_kept_is_one_line_naming_the_file_and_line(tmp_path):
    log = tmp_path / "conditioning.jsonl"
    log.write_text(rows_at(50) + '{"step": 100, "critic_lo\n' + rows_at(150))
    with pytest.raises(ConfigError) as info:
        read_jsonl(log, through_step=150)
    assert str(info.value) == (f"{log}:2: not a JSON row with a step, before the row of step 150 (line 3); repair "
                               "or remove that line")
    log.write_text(rows_at(50) + '[1, 2]\n' + rows_at(150))  # JSON, but no row with a step
    with pytest.raises(ConfigError, match=f"^{log}:2: not a JSON row"):
        read_jsonl(log)


def test_a_resume_reads_past_a_torn_last_line_of_train_jsonl(finished_run, tmp_path):
    run_dir = copy_run(finished_run, tmp_path / "run")
    log = run_dir / "train.jsonl"
    complete = log.read_text()
    log.write_text(complete + complete.splitlines()[-1][:17])  # the append after the checkpoint, cut short
    result = run_cli(f"resume={run_dir}", "total_steps=375")
    assert result.returncode == 0, result.stderr
    steps = [json.loads(line)["step"] for line in log.read_text().splitlines()]
    assert steps == [50, 100, 150, 200, 250, 300, 350]


def test_a_resume_refuses_a_damaged_row_before_its_checkpoint_in_one_line(finished_run, tmp_path):
    run_dir = copy_run(finished_run, tmp_path / "run")
    log = run_dir / "train.jsonl"
    lines = log.read_text().splitlines()
    log.write_text("\n".join([lines[0], lines[1][:10], *lines[2:]]) + "\n")
    before = {name: (run_dir / name).read_bytes() for name in ("config.yaml", "metrics.csv", "train.jsonl")}
    assert_one_line_error(run_cli(f"resume={run_dir}", "total_steps=375"), f"{log}:2: not a JSON row with a step")
    assert {name: (run_dir / name).read_bytes() for name in before} == before  # refused before anything is written

"""checkpoint.pt is read by the restricted unpickler: a crafted file cannot run code, old files
load or name the command that converts them."""
import pickle
import re
from pathlib import Path

import numpy as np
import pytest
import torch

from framework import checkpoint
from tests.helpers import ROOT, assert_one_line_error, copy_run, learning_columns, run_cli, run_module, tiny_run



class CreatesFile:
    """Unpickled by the unrestricted unpickler, this object is a call of open(path, "w")."""

    def __init__(self, path):
        self.path = str(path)

    def __reduce__(self):
        return open, (self.path, "w")


@pytest.fixture(scope="module")
def mid_episode_run(tmp_path_factory):
    """A tiny run stopped 25 steps into its second episode: its checkpoint holds pending n-step transitions."""
    return tiny_run(tmp_path_factory.mktemp("checkpoint") / "run", total_steps=150)


def as_format_2(path):
    """Rewrite a checkpoint as the previous format wrote it: the pending transitions as numpy arrays."""
    payload = torch.load(path, weights_only=True)
    replay = payload["source"]["replay"]
    replay["pending"] = [(o.numpy(), a.numpy(), r, n.numpy(), t) for o, a, r, n, t in replay["pending"]]
    torch.save({**payload, "format": 2}, path)


def test_the_checkpoint_holds_only_what_the_restricted_unpickler_builds(mid_episode_run):
    path = mid_episode_run / "checkpoint.pt"
    assert torch.serialization.get_unsafe_globals_in_checkpoint(path) == []
    payload = torch.load(path, weights_only=True)
    assert payload["format"] == checkpoint.FORMAT
    assert len(payload["source"]["replay"]["pending"]) == 2  # n_step 3, cut mid-episode: not an empty list


def test_resume_refuses_a_checkpoint_that_would_create_a_file_and_nothing_of_it_runs(mid_episode_run, tmp_path):
    run_dir = copy_run(mid_episode_run, tmp_path / "crafted")
    marker, proof = tmp_path / "created_by_unpickling", tmp_path / "created_by_the_unrestricted_unpickler"
    crafted = run_dir / "checkpoint.pt"
    torch.save({"format": checkpoint.FORMAT, "agent": CreatesFile(marker)}, crafted)
    # The object does what it says when unpickled without restrictions (so the test can fail) ...
    pickle.loads(pickle.dumps(CreatesFile(proof)))
    assert proof.exists()
    # ... and resume refuses it in one line naming the file, without running it.
    result = run_cli(f"resume={run_dir}", "total_steps=250")
    assert_one_line_error(result, f"refused {crafted}", "could run code", "nothing of this file ran")
    assert not marker.exists()


def test_save_refuses_a_value_the_restricted_unpickler_would_not_build(tmp_path):
    with pytest.raises(TypeError, match=r"checkpoint\['source'\]\['pending'\]\[0\] is a numpy.ndarray"):
        checkpoint.save(tmp_path / "checkpoint.pt", {"source": {"pending": [np.zeros(2)]}})
    assert not (tmp_path / "checkpoint.pt").exists()
    # numpy scalars (np.float64 subclasses float, yet pickles as a numpy global) are stored as numbers
    checkpoint.save(tmp_path / "checkpoint.pt", {"loop": {"metrics": [{"q_mean": np.float64(0.5), "n": np.int64(3)}]}})
    assert torch.serialization.get_unsafe_globals_in_checkpoint(tmp_path / "checkpoint.pt") == []
    saved = checkpoint.load(tmp_path / "checkpoint.pt")["loop"]["metrics"][0]
    assert saved == {"q_mean": 0.5, "n": 3} and type(saved["q_mean"]) is float


def test_a_format_2_checkpoint_with_nothing_pending_still_resumes(tmp_path):
    run_dir = tmp_path / "run"
    tiny_run(run_dir, total_steps=125)
    as_format_2(run_dir / "checkpoint.pt")  # an episode end: no numpy array in it
    assert torch.serialization.get_unsafe_globals_in_checkpoint(run_dir / "checkpoint.pt") == []
    result = run_cli(f"resume={run_dir}", "total_steps=250")
    assert result.returncode == 0, result.stderr


def test_a_format_2_checkpoint_with_numpy_arrays_names_the_convert_command_and_converts(mid_episode_run, tmp_path):
    old = copy_run(mid_episode_run, tmp_path / "old")
    as_format_2(old / "checkpoint.pt")
    result = run_cli(f"resume={old}", "total_steps=250")
    assert_one_line_error(result, "format 2", f"python -m framework.checkpoint convert {old}")
    converted = run_module("framework.checkpoint", "convert", old)
    assert converted.returncode == 0, converted.stderr
    assert "converted from format 2 to 3" in converted.stdout and not converted.stderr
    again = run_module("framework.checkpoint", "convert", old)
    assert "already of format 3" in again.stdout
    # The converted checkpoint resumes to the same metrics as the one written in this format.
    new = copy_run(mid_episode_run, tmp_path / "new")
    for run_dir in (old, new):
        result = run_cli(f"resume={run_dir}", "total_steps=250")
        assert result.returncode == 0, result.stderr
    assert learning_columns(old).equals(learning_columns(new))


def test_convert_refuses_a_format_2_file_that_would_call_a_function_and_nothing_of_it_runs(tmp_path):
    run_dir, marker = tmp_path / "crafted", tmp_path / "created_by_unpickling"
    run_dir.mkdir()
    crafted = run_dir / "checkpoint.pt"
    # Numpy arrays beside the call, as a real format-2 file holds them: only the call is foreign.
    torch.save({"format": 2, "source": {"pending": [np.zeros(3, np.float32)]}, "agent": CreatesFile(marker)}, crafted)
    before = crafted.read_bytes()
    result = run_module("framework.checkpoint", "convert", run_dir)
    assert result.returncode == 2 and result.stdout == ""
    assert result.stderr.count("\n") == 1 and "Traceback" not in result.stderr
    assert result.stderr.startswith(f"error: convert: refused {crafted}: it names io.open, which no checkpoint "
                                    "of format 2 names") and "nothing of this file ran" in result.stderr
    assert not marker.exists() and crafted.read_bytes() == before


def renamed_global(path, old: bytes, new: bytes):
    """Rewrite the pickle in checkpoint `path` with every GLOBAL naming module `old` naming `new` (torch.save's
    protocol 2 writes a GLOBAL as "c<module>\\n<name>\\n": no length to keep)."""
    import zipfile

    with zipfile.ZipFile(path) as z:
        records = {info.filename: z.read(info) for info in z.infolist()}
    pkl = next(name for name in records if name.endswith("/data.pkl"))
    assert b"c" + old + b"\n" in records[pkl]
    records[pkl] = records[pkl].replace(b"c" + old + b"\n", b"c" + new + b"\n")
    with zipfile.ZipFile(path, "w", zipfile.ZIP_STORED) as z:
        for name, data in records.items():
            z.writestr(name, data)


def test_convert_reads_numpy_arrays_as_numpy_1_named_them(tmp_path):
    """numpy 1 pickled an array's constructor as numpy.core.multiarray._reconstruct, numpy 2 as
    numpy._core.multiarray's: a format-2 file names either, and both convert."""
    run_dir = tmp_path / "old"
    run_dir.mkdir()
    pending = [(np.arange(3, dtype=np.float32), np.array([2, 0], np.int64), 0.5, np.ones(3, np.float32), False)]
    torch.save({"format": 2, "source": {"replay": {"pending": pending}}, "loop": {"q": np.float64(1.5)}},
               run_dir / "checkpoint.pt")
    renamed_global(run_dir / "checkpoint.pt", b"numpy._core.multiarray", b"numpy.core.multiarray")
    names = torch.serialization.get_unsafe_globals_in_checkpoint(run_dir / "checkpoint.pt")
    assert "numpy.core.multiarray._reconstruct" in names and not any(n.startswith("numpy._core") for n in names)
    assert checkpoint.main(["convert", str(run_dir)]) == 0
    payload = checkpoint.load(run_dir / "checkpoint.pt")
    (obs, action, reward, next_obs, terminated), = payload["source"]["replay"]["pending"]
    assert obs.tolist() == [0.0, 1.0, 2.0] and obs.dtype == torch.float32 and action.tolist() == [2, 0]
    assert (reward, next_obs.tolist(), terminated) == (0.5, [1.0, 1.0, 1.0], False)
    assert payload["loop"]["q"] == 1.5 and type(payload["loop"]["q"]) is float


def test_nothing_in_the_project_loads_with_the_unrestricted_unpickler():
    unrestricted = re.compile(r"weights_only\s*=\s*False")
    found = [f"{path.relative_to(ROOT)}:{n}" for folder in ("framework", "strategies", "ablations", "paper_figures",
                                                             "tests", "docs")
             for path in sorted((Path(ROOT) / folder).rglob("*")) if path.suffix in (".py", ".md", ".yaml", ".txt")
             for n, line in enumerate(path.read_text().splitlines(), 1) if unrestricted.search(line)]
    assert found == []


def test_convert_refuses_what_is_not_a_run_directory(tmp_path):
    result = run_module("framework.checkpoint", "convert", tmp_path)
    assert result.returncode == 2 and result.stderr.strip() == f"error: convert: {tmp_path} has no checkpoint.pt; " \
                                                               f"pass a run directory"


def test_rng_states_restore_the_draws_that_follow(device):
    states = checkpoint.rng_states(device)
    assert states["cuda"] is None if device.type == "cpu" else states["cuda"].dtype == torch.uint8
    first = (torch.rand(3), torch.rand(3, device=device))
    checkpoint.restore_rng(states, device)
    again = (torch.rand(3), torch.rand(3, device=device))
    assert all(torch.equal(a, b) for a, b in zip(first, again))

"""framework.results: atomic writes that fail cleanly."""
import errno

import pytest

from framework.results import WriteFailed, atomic_write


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

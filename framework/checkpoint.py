"""checkpoint.pt: written and read so that reading one can never run code.

A run directory travels (a shared filesystem, a collaborator's tarball, a paper's artefacts), so
its checkpoint is untrusted input. It is read with torch.load(weights_only=True): PyTorch's
restricted unpickler, which builds tensors, dicts, lists, tuples, str, int, float, bool and None
and refuses every other global a pickle names (a class to build, a function to call). Nothing
else is allowed: the payload holds only those types (`check_plain` makes a save fail at once,
naming the key, if a piece ever returns something else, rather than a resume failing later):
numpy arrays are stored as tensors, numpy's bit-generator states are dicts of ints and strings,
torch's CPU and CUDA RNG states are uint8 tensors.

A file that names any other global is refused unread, in one line that names the file and the
globals (found by scanning the pickle's opcodes, torch.serialization.get_unsafe_globals_in_checkpoint,
which executes nothing).

Format 2 differs from 3 only in the replay's pending n-step transitions, which it held as numpy
arrays. Its checkpoints written at an episode end (the periodic ones) have none pending and still
load. One written mid-episode (Ctrl-C, a scheduler's signal, the end of the run) is refused with
the command that converts it:

    python -m framework.checkpoint convert <run dir>

which reads it with the same restricted unpickler, allowing numpy's array globals and nothing else
(FORMAT_2_GLOBALS, through torch.serialization.safe_globals), turns every numpy value into a tensor
or a Python number and writes it back as format 3, atomically. A file naming any other global is
refused unread there too: no file is ever read by the unrestricted unpickler.
"""
from __future__ import annotations

import pickle
import sys
from pathlib import Path

import numpy as np
import torch
from numpy._core.multiarray import _reconstruct, scalar  # numpy >= 1.26 (which has numpy._core's stubs)

from framework.errors import ConfigError, asks_for_help
from framework.results import atomic_write

FORMAT = 3
READABLE = (2, 3)  # format 2 files that the restricted unpickler reads hold what format 3 holds
# Exact types: numpy's float64 and str_ subclass float and str, but pickle them as numpy scalars.
PLAIN = (str, int, float, bool, type(None))
# The globals a format-2 checkpoint names, by the name in the file: numpy arrays (an ndarray pickles
# as _reconstruct, ndarray and dtype) and numpy scalars, under numpy 2's module name and numpy 1's
# (a file names the one of the numpy that wrote it). A file naming these and nothing else is an old
# checkpoint that `convert` reads and turns into this format; anything else is refused outright.
FORMAT_2_GLOBALS = {"numpy.ndarray": np.ndarray, "numpy.dtype": np.dtype,
                    **{f"{module}.{f.__name__}": f for module in ("numpy._core.multiarray", "numpy.core.multiarray")
                       for f in (_reconstruct, scalar)}}
# What reading those needs beside them: a dtype's state is set on its class (Float32DType ...), which
# the file never names. Numbers and booleans only: an object dtype would hold arbitrary objects.
NUMPY_DTYPE_CLASSES = [type(np.dtype(code)) for code in "?bBhHiIlLqQefdgFDG"]
CONVERT = "python -m framework.checkpoint convert"


def check_plain(value, where: str = "checkpoint") -> None:
    """Raises TypeError naming the first value (by its key path) that the restricted unpickler
    would refuse to build."""
    if isinstance(value, dict):
        for key, item in value.items():
            if not isinstance(key, (str, int)):
                raise TypeError(f"{where} has a key of type {type(key).__name__}")
            check_plain(item, f"{where}[{key!r}]")
    elif isinstance(value, (list, tuple)):
        for i, item in enumerate(value):
            check_plain(item, f"{where}[{i}]")
    elif type(value) not in PLAIN and not isinstance(value, torch.Tensor):
        raise TypeError(f"{where} is a {type(value).__module__}.{type(value).__name__}: a checkpoint holds only "
                        f"tensors and plain values")


def save(path: Path, payload: dict) -> None:
    """Write `payload` (format FORMAT) atomically; numpy scalars in it (a metric computed with numpy)
    are stored as Python numbers."""
    payload = plain(payload, arrays=False)
    check_plain(payload)
    atomic_write(path, lambda f: torch.save({"format": FORMAT, **payload}, f))


def load(path: Path) -> dict:
    """The payload of checkpoint `path`, read by the restricted unpickler (on the CPU: the replay
    arrays and RNG states must stay there; modules and optimisers copy their tensors onto their own
    device as they load). ConfigError, one line, for a file that names anything beyond tensors and
    plain values (nothing of it runs), an unreadable one, or one of another format."""
    try:
        payload = torch.load(path, map_location="cpu", weights_only=True)
    except pickle.UnpicklingError:
        raise ConfigError(refusal(path)) from None
    except Exception as e:  # noqa: BLE001  (any unreadable file is the same user error)
        raise ConfigError(f"resume: cannot read checkpoint {path}: {type(e).__name__}") from None
    if not isinstance(payload, dict) or payload.get("format") not in READABLE:
        found = payload.get("format") if isinstance(payload, dict) else None
        raise ConfigError(f"resume: {path} is not a checkpoint of format {' or '.join(map(str, READABLE))}"
                          + (f" (it is of format {found})" if found is not None else ""))
    return payload


def rng_states(device: torch.device) -> dict:
    """torch's generators as uint8 tensors: the CPU's and, on CUDA, the run's device's (the actor's
    samples and Gumbel noise are drawn there). One device's, not every GPU's: a run resumed on a
    machine with fewer GPUs restores it all the same."""
    return {"torch": torch.get_rng_state(),
            "cuda": torch.cuda.get_rng_state(device) if device.type == "cuda" else None}


def restore_rng(rng: dict, device: torch.device) -> None:
    """Set torch's generators from `rng_states`. A CUDA state is restored on CUDA only: a run moved
    between the CPU and a GPU continues from its seed's stream there. Format 2 held every GPU's
    state (a list): the run's device's is taken."""
    torch.set_rng_state(rng["torch"])
    cuda = rng.get("cuda")
    if cuda is None or device.type != "cuda":
        return
    if isinstance(cuda, (list, tuple)):
        index = device.index if device.index is not None else torch.cuda.current_device()
        if index >= len(cuda):
            return
        cuda = cuda[index]
    torch.cuda.set_rng_state(cuda, device)


def unsafe_globals(path: Path) -> list[str] | None:
    """The globals the pickle in `path` names beyond what weights_only allows (opcodes read, nothing
    run); None if it is no checkpoint file torch can scan."""
    try:
        return torch.serialization.get_unsafe_globals_in_checkpoint(path)
    except Exception:  # noqa: BLE001  (not a zip file, a damaged one: any is "not a checkpoint")
        return None


def listed(names: list[str]) -> str:
    return ", ".join(names[:3]) + (f" and {len(names) - 3} more" if len(names) > 3 else "")


def refusal(path: Path) -> str:
    names = unsafe_globals(path)
    if not names:  # nothing unsafe named: the file is damaged, or no checkpoint at all
        return f"resume: cannot read checkpoint {path}: not a checkpoint file (damaged, or of another kind)"
    if set(names) <= FORMAT_2_GLOBALS.keys():
        return (f"resume: {path} is a checkpoint of format 2 (it holds numpy arrays, which this version does not "
                f"unpickle); convert it (nothing of it runs): {CONVERT} {path.parent}")
    return (f"resume: refused {path}: it names {listed(names)} that unpickling would build or call (it could "
            f"run code); only tensors and plain values are loaded, and nothing of this file ran")


def plain(value, arrays: bool = True):
    """`value` with every numpy scalar as a Python number and (`arrays`) every numpy array as a tensor."""
    if isinstance(value, dict):
        return {k: plain(v, arrays) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return type(value)(plain(v, arrays) for v in value)
    if arrays and isinstance(value, np.ndarray):
        return torch.from_numpy(np.ascontiguousarray(value))
    if isinstance(value, np.generic):
        return value.item()
    return value


def convert(run_dir: Path) -> str:
    """Rewrite the format-2 checkpoint of `run_dir` as format FORMAT; returns what was done."""
    path = Path(run_dir) / "checkpoint.pt"
    if not path.is_file():
        raise ConfigError(f"convert: {run_dir} has no checkpoint.pt; pass a run directory")
    names = unsafe_globals(path)
    if names is None:
        raise ConfigError(f"convert: {path} is not a checkpoint file (damaged, or of another kind)")
    foreign = [name for name in names if name not in FORMAT_2_GLOBALS]
    if foreign:
        raise ConfigError(f"convert: refused {path}: it names {listed(foreign)}, which no checkpoint of format 2 "
                          f"names and unpickling would build or call (it could run code); nothing of this file ran")
    # The restricted unpickler still: numpy's array globals are allowed for this one read, nothing else.
    allowed = [(f, name) for name, f in FORMAT_2_GLOBALS.items()] + NUMPY_DTYPE_CLASSES
    try:
        with torch.serialization.safe_globals(allowed):
            payload = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as e:  # noqa: BLE001  (any unreadable file is the same user error)
        raise ConfigError(f"convert: cannot read {path}: {type(e).__name__}") from None
    if isinstance(payload, dict) and payload.get("format") == FORMAT:
        return f"{path} is already of format {FORMAT}: nothing to convert"
    if not isinstance(payload, dict) or payload.get("format") != 2:
        raise ConfigError(f"convert: {path} is not a checkpoint of format 2")
    payload = plain({k: v for k, v in payload.items() if k != "format"})
    save(path, payload)
    return f"{path}: converted from format 2 to {FORMAT}"


USAGE = f"usage: {CONVERT} <run dir>"


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if asks_for_help(argv):
        print(f"{USAGE}\n\n{__doc__.strip()}")
        return 0
    try:
        if len(argv) != 2 or argv[0] != "convert":
            raise ConfigError(USAGE)
        print(convert(Path(argv[1])))
    except ConfigError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())

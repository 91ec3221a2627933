"""Process-level tuning of glibc's malloc for the large, short-lived buffers of batched updates.

By default glibc serves every allocation above its mmap threshold (128 KiB, rising
dynamically to at most 32 MiB) with a fresh `mmap` and hands it back with `munmap` on free,
and it trims the top of the heap back to the OS once more than the trim threshold is free.
A batched update allocates and frees the same few large activation buffers every time (the
per-dimension critic's are K*N*B*hidden floats: 100 MB on dog), so without tuning each update
faults every page of them in again and the kernel zeroes them: page faults instead of
arithmetic.

`tune_allocator()` tells malloc to keep freed memory for reuse: no mmap for large blocks
(M_MMAP_MAX = 0: they come from the heap) and no trimming of the heap top (M_TRIM_THRESHOLD
very large). The cost is that the process keeps its high-water mark of heap memory instead of
returning it between updates, which is what a training process wants anyway.

The same can be set from outside the process, before it starts:
    GLIBC_TUNABLES=glibc.malloc.mmap_max=0:glibc.malloc.trim_threshold=2147483647 python ...
(or the older MALLOC_MMAP_MAX_=0 MALLOC_TRIM_THRESHOLD_=2147483647). On anything but glibc
(macOS, musl, Windows) this is a no-op that returns False. It is process-wide and cannot be
undone exactly (glibc stops adapting its thresholds once one is set explicitly), so call it
once, early, from an entry point, never from library code.

Torch itself can ask for transparent huge pages for its large CPU tensors:
`THP_MEM_ALLOC_ENABLE=1` in the environment before torch starts (`THP_ENV` below); with the
kernel's THP mode `madvise` (the common default) that cuts first-touch page faults 512-fold.
"""
from __future__ import annotations

import ctypes
import ctypes.util
import sys

# mallopt parameters (glibc malloc.h)
M_TRIM_THRESHOLD = -1
M_TOP_PAD = -2
M_MMAP_MAX = -4

_TUNED: dict | None = None

# torch's own switch for transparent huge pages: large CPU tensors are 2 MiB-aligned and
# madvise(MADV_HUGEPAGE)d, 512x fewer page faults on first touch. c10 reads it once, at torch's
# first allocation, so it must be in the environment before `import torch` (or the process starts).
THP_ENV = "THP_MEM_ALLOC_ENABLE"


def _libc():
    if not sys.platform.startswith("linux"):
        return None
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6")
        libc.mallopt  # noqa: B018  (raises AttributeError off glibc)
        libc.gnu_get_libc_version.restype = ctypes.c_char_p
        libc.gnu_get_libc_version()
    except (OSError, AttributeError):
        return None
    return libc


def tune_allocator(trim_threshold: int = 2**31 - 1, top_pad: int = 64 << 20, use_mmap: bool = False) -> bool:
    """Keep freed memory in the process for reuse (see the module docstring).

    `trim_threshold`: free bytes at the heap top before malloc gives them back (default 2 GiB,
    the largest mallopt takes: never, in practice). `top_pad`: extra bytes requested from the OS each time the heap grows.
    `use_mmap=False` serves large blocks from the heap instead of fresh mmaps. Returns True if
    glibc accepted every setting; False off glibc (nothing changed).
    """
    global _TUNED
    libc = _libc()
    if libc is None:
        return False
    # mallopt takes a C int: clamp to what fits.
    trim = min(int(trim_threshold), 2**31 - 1)
    ok = bool(libc.mallopt(M_TRIM_THRESHOLD, ctypes.c_int(trim)))
    ok &= bool(libc.mallopt(M_TOP_PAD, ctypes.c_int(min(int(top_pad), 2**31 - 1))))
    if not use_mmap:
        ok &= bool(libc.mallopt(M_MMAP_MAX, ctypes.c_int(0)))
    _TUNED = {"trim_threshold": trim, "top_pad": top_pad, "mmap_max": None if use_mmap else 0}
    return ok


def allocator_state() -> dict:
    """What `tune_allocator` set in this process ({} if nothing), for benchmark records."""
    return dict(_TUNED or {})


def trim() -> bool:
    """Give free heap memory back to the OS now (`malloc_trim(0)`); False off glibc."""
    libc = _libc()
    if libc is None:
        return False
    libc.malloc_trim(ctypes.c_size_t(0))
    return True

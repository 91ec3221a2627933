"""Text rendering of a conditioning mask, for inspecting what a strategy built (`show_mask`)."""
from __future__ import annotations

from typing import Sequence

import torch


def format_mask(mask: torch.Tensor, names: Sequence[str]) -> str:
    """A table: one row per dimension i (index, actuator name), one column per j, `x` where
    j is in C_i and `.` otherwise, and |C_i| at the end of the row. No trailing newline.

    >>> print(format_mask(torch.tensor([[False, True], [True, True]]), ["a", "b"]))
    i  actuator  0 1  |C_i|
    0  a         . x      1
    1  b         x x      2
    """
    m = torch.as_tensor(mask).detach().to("cpu", torch.bool)
    if m.ndim != 2 or m.shape[0] != m.shape[1]:
        raise ValueError(f"mask must be a square [N, N] matrix, got shape {tuple(m.shape)}")
    n = m.shape[0]
    if len(names) != n:
        raise ValueError(f"{len(names)} names for a mask over {n} dimensions")
    iw = max(1, len(str(n - 1)))                                # width of an index
    nw = max([len("actuator")] + [len(str(s)) for s in names])  # width of a name
    cw = len("|C_i|")

    def line(i: str, name: str, cells: Sequence[str], size: str) -> str:
        return f"{i:<{iw}}  {name:<{nw}}  {' '.join(c.rjust(iw) for c in cells)}  {size:>{cw}}"

    out = [line("i", "actuator", [str(j) for j in range(n)], "|C_i|")]
    for i in range(n):
        row = m[i].tolist()
        out.append(line(str(i), str(names[i]), ["x" if v else "." for v in row], str(sum(row))))
    return "\n".join(out)

"""A pandas DataFrame as a Markdown table, for a results page: the one renderer the learning tables
(framework.bench.learning) and the figures' tables (paper_figures, through framework.api) print with."""
from __future__ import annotations


def markdown_table(frame) -> str:
    """A header row, the separator and a row per row of `frame`. A `|` inside a cell (mean |a|) is
    escaped, or it would split the cell."""

    def row(cells) -> str:
        return "| " + " | ".join(str(cell).replace("|", "\\|") for cell in cells) + " |"

    lines = [row(frame.columns), "|" + "---|" * len(frame.columns)]
    return "\n".join(lines + [row(cells) for cells in frame.itertuples(index=False)])

"""framework.markdown_table: the one Markdown renderer of the results tables."""
import pandas as pd

from framework.markdown_table import markdown_table


def test_a_frame_is_a_header_a_separator_and_its_rows_with_pipes_escaped():
    frame = pd.DataFrame({"mean |a|": ["0.1 +- 0.0", "2"], "arm": ["fixed 3 bins", "a|b"]})
    assert markdown_table(frame) == ("| mean \\|a\\| | arm |\n|---|---|\n| 0.1 +- 0.0 | fixed 3 bins |\n"
                                     "| 2 | a\\|b |")

"""paper_figures.tables_compute: a bench.json that is missing, not JSON or without rows is one line."""
import pytest

from framework.errors import ConfigError
from paper_figures.common import FigureError
from paper_figures.tables_compute import main


@pytest.mark.parametrize("content, message", [
    (None, "cannot read .*bench.json as a bench.json \\(FileNotFoundError\\)"),  # plan.read_bench's line
    ("{not json", "cannot read .*bench.json as a bench.json \\(JSONDecodeError\\)"),
    ("{}", "cannot read .*bench.json as a bench.json \\(KeyError\\)"),
    ('{"rows": []}', "a bench.json with no rows"),
])
def test_a_bench_json_it_cannot_use_is_one_line_and_writes_nothing(content, message, tmp_path):
    bench = tmp_path / "bench.json"
    if content is not None:
        bench.write_text(content)
    with pytest.raises((ConfigError, FigureError), match=message):  # main_guard: one line, exit 2
        main([str(bench), "--out", str(tmp_path / "tables.md")])
    assert not (tmp_path / "tables.md").exists()

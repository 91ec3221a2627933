"""paper_figures.tables_compute: a bench.json that is missing, not JSON or without rows is one line."""
import pytest

from paper_figures.common import FigureError
from paper_figures.tables_compute import main


@pytest.mark.parametrize("content, message", [
    (None, "not a bench.json \\(FileNotFoundError\\)"),
    ("{not json", "not a bench.json \\(JSONDecodeError\\)"),
    ("{}", "not a bench.json \\(KeyError\\)"),
    ('{"rows": []}', "a bench.json with no rows"),
])
def test_a_bench_json_it_cannot_use_is_one_line_and_writes_nothing(content, message, tmp_path):
    bench = tmp_path / "bench.json"
    if content is not None:
        bench.write_text(content)
    with pytest.raises(FigureError, match=message):
        main([str(bench), "--out", str(tmp_path / "tables.md")])
    assert not (tmp_path / "tables.md").exists()

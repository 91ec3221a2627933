"""framework.analysis: many runs as one tidy frame; the one config diff."""
import pytest

from framework.analysis import config_differences, load_runs
from framework.results import write_metrics
from tests.helpers import make_cfg


def fake_run(path, config: str, steps, returns):
    path.mkdir(parents=True)
    (path / "config.yaml").write_text(config)
    write_metrics(path / "metrics.csv", [{"step": s, "episodes": i + 1, "eval_return_mean": r}
                                         for i, (s, r) in enumerate(zip(steps, returns))])


def test_load_runs_gives_one_row_per_run_and_evaluation_with_config_keys_as_columns(tmp_path):
    fake_run(tmp_path / "study" / "a", "algo: decqn\nseed: 0\ncritic:\n  layer_norm: true\nextra_losses: []\n",
             [100, 200], [1.0, 2.0])
    fake_run(tmp_path / "study" / "b", "algo: revalued\nseed: 1\ncritic:\n  layer_norm: false\n"
             "extra_losses: [revalued]\n", [100, 200, 300], [3.0, 4.0, 5.0])
    fake_run(tmp_path / "c", "algo: dac_ac\nseed: 2\ncritic:\n  layer_norm: true\nextra_losses: []\n", [50], [9.0])
    # A directory above run directories, and a run directory itself.
    frame = load_runs([tmp_path / "study", tmp_path / "c"])
    assert len(frame) == 2 + 3 + 1
    assert frame["run"].tolist() == [str(tmp_path / "study" / "a")] * 2 + [str(tmp_path / "study" / "b")] * 3 + [
        str(tmp_path / "c")]
    assert frame["algo"].tolist() == ["decqn"] * 2 + ["revalued"] * 3 + ["dac_ac"]
    assert frame["seed"].tolist() == [0, 0, 1, 1, 1, 2]
    assert frame["critic.layer_norm"].tolist() == [True, True, False, False, False, True]
    assert frame["extra_losses"].tolist() == ["[]"] * 2 + ["['revalued']"] * 3 + ["[]"]  # lists as text
    assert frame["step"].tolist() == [100, 200, 100, 200, 300, 50]
    assert frame["eval_return_mean"].tolist() == [1.0, 2.0, 3.0, 4.0, 5.0, 9.0]
    by_run = frame.groupby("algo")["eval_return_mean"].max().to_dict()
    assert by_run == {"decqn": 2.0, "revalued": 5.0, "dac_ac": 9.0}


def test_load_runs_without_any_run_says_where_it_looked(tmp_path):
    with pytest.raises(FileNotFoundError, match="no metrics.csv under"):
        load_runs([tmp_path])


def test_config_differences_name_changed_keys_except_those_that_may_differ():
    saved = make_cfg("algo=decqn", "seed=1", "threads=1", "out_dir=/a")
    wanted = make_cfg("algo=decqn", "seed=2", "threads=2", "out_dir=/b")
    assert config_differences(saved, wanted, may_differ=["threads"]) == {"seed": (1, 2)}  # out_dir never compared
    assert config_differences(saved, saved) == {}

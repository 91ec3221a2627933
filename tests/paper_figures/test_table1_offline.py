"""Table 1 on tiny datasets and tiny runs: datasets made and runs launched where missing, skipped when
finished, resumed when unfinished; the table's numbers are the runs' final normalised scores."""
import math

import numpy as np
import pandas as pd
import pytest

from framework.datasets.references import normalised_score
from framework.errors import ConfigError
from paper_figures import table1_offline as t1

MAKE = ["behaviour_steps=300", "transitions=600", "allow_weak_expert=true", "behaviour.env.action_repeat=8",
        "behaviour.eval_every=100", "behaviour.eval_episodes=1", "behaviour.critic.ensemble=2",
        "behaviour.critic.hidden=16", "behaviour.warmup_steps=50", "behaviour.batch_size=16", "threads=1"]
RUN = ["env.action_repeat=8", "total_steps=40", "eval_every=20", "eval_episodes=1", "batch_size=16",
       "critic.hidden=16", "actor.hidden=16", "checkpoint_every=20", "log_every=20"]


def argv(out, *extra, run=RUN):
    return ["--tasks", "cartpole_swingup", "--levels", "medium", "expert", "--algorithms", "bc", "dac_ac_bc",
            "--seeds", "2", "--out", str(out), *[f"--make-arg={a}" for a in MAKE], *[f"--run-arg={a}" for a in run],
            *extra]


@pytest.fixture(scope="module")
def made(tmp_path_factory):
    out = tmp_path_factory.mktemp("table1")
    assert t1.main(argv(out)) == 0
    return out


def run_dirs(out):
    return sorted((out / "runs" / "table1_offline_smoke" / "cartpole_swingup").glob("*/*/s*"))


def test_the_table_is_the_mean_and_standard_error_of_the_final_scores(made):
    table = pd.read_csv(made / "table1_offline.csv")
    assert list(zip(table.level, table.algorithm)) == [("medium", "BC"), ("medium", "DAC-AC-BC"),
                                                      ("expert", "BC"), ("expert", "DAC-AC-BC")]
    assert (table.seeds == 2).all() and (table.reference == "dataset").all()
    assert table.paper_mean.isna().all()  # the paper has no cartpole row
    for row in table.itertuples():
        algo = {"BC": "bc", "DAC-AC-BC": "dac_ac_bc"}[row.algorithm]
        finals = [pd.read_csv(made / "runs" / "table1_offline_smoke" / "cartpole_swingup" / row.level / algo /
                              f"s{s}" / "metrics.csv").iloc[-1] for s in (0, 1)]
        assert all(f["step"] == 40 for f in finals)
        scores = np.array([f["normalised_score"] for f in finals])
        assert row.mean == pytest.approx(scores.mean())
        assert row.se == pytest.approx(abs(scores[0] - scores[1]) / 2)  # std(ddof=1) / sqrt(2) of two
        ret = finals[0]["eval_return_mean"]
        assert normalised_score(ret, row.ref_min, row.ref_max) == pytest.approx(scores[0])
    text = (made / "table1_offline.md").read_text()
    assert "| cartpole-swingup expert |" in text and "measured when each dataset was made" in text


def test_the_dataset_column_is_the_normalised_return_of_its_whole_episodes(made):
    from framework.datasets.store import read

    table = pd.read_csv(made / "table1_offline.csv")
    row = table[(table.level == "expert")].iloc[0]
    episodes = read(made / "runs" / "table1_offline_smoke" / "datasets" / "cartpole_swingup-expert-v0" / "data")
    ends = np.cumsum(episodes.lengths)
    returns = [episodes.reward[e - n:e].sum() for e, n in zip(ends, episodes.lengths)
               if episodes.truncated[e - 1] or episodes.terminated[e - 1]]
    assert row.dataset_score == pytest.approx(normalised_score(np.mean(returns), row.ref_min, row.ref_max))


def test_rerunning_skips_finished_runs_and_resumes_unfinished_ones(made, capsys):
    before = {d: (d / "metrics.csv").stat().st_mtime_ns for d in run_dirs(made)}
    assert len(before) == 8
    capsys.readouterr()
    assert t1.main(argv(made)) == 0
    assert {d: (d / "metrics.csv").stat().st_mtime_ns for d in run_dirs(made)} == before
    assert capsys.readouterr().err.count(": finished") == 8
    longer = [*RUN, "total_steps=60"]  # every run is now unfinished: resumed from its checkpoint
    assert t1.main(argv(made, run=longer)) == 0
    for d in run_dirs(made):
        assert pd.read_csv(d / "metrics.csv")["step"].tolist() == [20, 40, 60]


def test_runs_made_elsewhere_and_bad_input(made, tmp_path, capsys):
    assert t1.main(["--runs", str(made / "runs"), "--out", str(tmp_path)]) == 0
    assert len(pd.read_csv(tmp_path / "table1_offline.csv")) == 4
    with pytest.raises(t1.common.FigureError, match="publish no reference returns for cartpole_swingup"):
        t1.main(["--runs", str(made / "runs"), "--out", str(tmp_path), "--reference", "published"])
    with pytest.raises(t1.common.FigureError, match="no offline runs on cheetah_run"):
        t1.main(["--runs", str(made / "runs"), "--out", str(tmp_path), "--tasks", "cheetah_run"])
    with pytest.raises(t1.common.FigureError, match="--seeds must be a positive integer"):
        t1.main(["--seeds", "0"])
    with pytest.raises(ConfigError, match="unknown key 'colour'"):
        t1.main(argv(tmp_path / "bad", "--make-arg=colour=red"))
    assert not (tmp_path / "bad" / "runs").exists()  # refused before any work


def test_a_run_short_of_its_total_steps_has_no_final_score(made, tmp_path, capsys):
    import shutil

    runs = shutil.copytree(made / "runs", tmp_path / "runs")
    short = run_dirs(tmp_path)[0]
    metrics = pd.read_csv(short / "metrics.csv")
    metrics.iloc[:-1].to_csv(short / "metrics.csv", index=False)  # its last evaluation not logged yet
    scores = t1.final_scores([runs], "dataset")
    assert len(scores) == len(run_dirs(tmp_path)) - 1
    assert "left out of the final values: 1 unfinished run(s)" in capsys.readouterr().err


def test_the_paper_scale_grid_and_numbers():
    args = t1.parse_args(["--scale", "paper", "--out", "/tmp/unused"])
    jobs = t1.offline_jobs(args)
    assert len(jobs) == 4 * 4 * 5 * 5 and args.reference == "published"
    assert {j.overrides[1] for j in jobs} == {f"env={t}" for t in ("cheetah_run", "quadruped_walk",
                                                                   "humanoid_stand", "dog_trot")}
    assert "total_steps=1000000" in jobs[0].overrides and "eval_episodes=10" in jobs[0].overrides
    assert t1.paper_cell("cheetah_run", "medium", "DAC-AC-BC") == (53.3, 0.46)
    bc = t1.paper_cell("dog_trot", "expert", "BC")
    assert bc[0] == 98.0 and math.isnan(bc[1])


def test_the_orderings_are_counted_cell_by_cell():
    rows = [("c", "medium", "BC", 40), ("c", "medium", "DecQN-CQL", 50), ("c", "medium", "DecQN-IQL", 45),
            ("c", "medium", "DAC-AC-BC", 48), ("c", "expert", "BC", 90), ("c", "expert", "DecQN-CQL", 95),
            ("c", "expert", "DecQN-IQL", 80), ("c", "expert", "DAC-AC-BC", 96)]
    table = pd.DataFrame(rows, columns=["task", "level", "algorithm", "mean"])
    lines = t1.ordering(table, {("c", "expert"): 92.5})
    assert "BC minus the dataset's own score on expert data: c -2.5" in lines
    assert "DecQN-CQL above BC on medium and random-medium-expert: 1 of 1 cells" in lines
    assert "DAC-AC-BC at or above both DecQN-CQL and DecQN-IQL: 1 of 2 cells" in lines

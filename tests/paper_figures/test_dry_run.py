"""--dry-run at paper scale: the runs a figure would launch, one line per (task, algorithm), and
their update time estimated from a bench.json; nothing is launched or written."""
import json

import pytest

from framework import api
from paper_figures import common, coordination, fig2_online, fig4_context_size


def bench_file(path, rows):
    path.write_text(json.dumps({"settings": {"dtype": "fp32"}, "machine": {"device": "a test machine"},
                                "rows": [{"algo": algo, "preset": algo.split("[")[0], "backbone": backbone,
                                          "shape": shape, "obs_dim": obs, "n_dims": n, "updates_per_s": {"median": ups}}
                                         for algo, backbone, shape, obs, n, ups in rows]}))
    return path


def dry_run(main, argv, capsys):
    with pytest.raises(common.PlanOnly):
        main(argv)
    return capsys.readouterr().out


def test_figure2_at_paper_scale_lists_its_runs_and_estimates_from_the_bench(tmp_path, capsys):
    bench = bench_file(tmp_path / "bench.json", [("decqn", "shared", "cheetah_run", 17, 6, 100.0),
                                                 ("decqn", "shared", "dog_trot", 223, 38, 50.0)])
    out = dry_run(fig2_online.main, ["--scale", "paper", "--dry-run", "--bench", str(bench), "--tasks", "cheetah_run",
                                     "dog_run", "--run-root", str(tmp_path / "runs")], capsys)
    lines = out.splitlines()
    assert "60 runs, 60 to launch" in out and f"rates from {bench}" in out and "a test machine" in out
    cheetah = next(line for line in lines if line.startswith("cheetah_run") and " decqn " in line)
    assert "2.8" in cheetah.split()[5] and "decqn on cheetah_run (17/6)" in cheetah  # 1M updates / 100 per s
    dog = next(line for line in lines if line.startswith("dog_run") and " decqn " in line)
    assert dog.split()[5] == "5.6" and "dog_trot (223/38)" in dog  # the nearest benchmarked shape
    assert "not benchmarked" in next(line for line in lines if line.startswith("dog_run") and " td3 " in line)
    assert "(50 runs not estimated)" in out  # 5 algorithms x 2 tasks x 5 seeds have no row
    assert not (tmp_path / "runs").exists()


def test_figure4_at_paper_scale_prints_each_tasks_study_plan(tmp_path, capsys):
    out = dry_run(fig4_context_size.main, ["--scale", "paper", "--dry-run", "--run-root", str(tmp_path / "s")], capsys)
    assert out.count("Dry run: nothing launched.") == 3  # quadruped_walk, quadruped_run, dog_walk
    assert "16 trials x 3 seeds = 48 runs" in out and "no bench.json here" in out
    assert not (tmp_path / "s").exists()


def test_the_coordination_figure_runs_each_tasks_study_at_the_tasks_degree(tmp_path, capsys):
    out = dry_run(coordination.main, ["--scale", "paper", "--dry-run", "--run-root", str(tmp_path / "s")], capsys)
    plans = out.split("Dry run: nothing launched.")[:-1]
    assert [plan.split()[1] for plan in plans] == [f"coordination_{task}_paper" for task in coordination.SUITE]
    for plan, task in zip(plans, coordination.SUITE):
        k = coordination.DEGREE[task]
        assert f"strategy=knn k={k} " in plan and f"strategy=adaptive strategy.measure=interaction k={k} " in plan
    assert not (tmp_path / "s").exists()


def test_an_unreadable_bench_is_one_line(tmp_path, capsys):
    (tmp_path / "bench.json").write_text("not json")
    with pytest.raises(api.ConfigError, match="bench: cannot read .*bench.json as a bench.json"):
        fig2_online.main(["--scale", "paper", "--dry-run", "--bench", str(tmp_path / "bench.json")])


def test_a_missing_bench_is_refused_before_any_job_is_composed(tmp_path, monkeypatch):
    composed = []
    monkeypatch.setattr(api, "compose_all", lambda jobs: composed.append(jobs) or [])
    with pytest.raises(api.ConfigError, match="bench: cannot read .*nosuch.json.*make one .*with "
                                              "python -m framework.bench --out bench.json"):
        fig2_online.main(["--scale", "paper", "--dry-run", "--bench", str(tmp_path / "nosuch.json")])
    assert not composed

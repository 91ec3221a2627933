"""framework/EXTENDING.md's recipes work as written: its files, written into a copy of the project
(nothing else edited), give a strategy, a loss term, an actor rule and an env that compose, get
did-you-mean for their keys, show their sets and train a tiny run together."""
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest

from tests.helpers import ROOT

PAGE = Path(ROOT) / "framework" / "EXTENDING.md"
FILE_BLOCK = re.compile(r"^`([^`\s]+)`:\n```(?:python|yaml)\n(.*?)^```", re.S | re.M)
TINY = ["critic.ensemble=2", "critic.hidden=16", "actor.hidden=16", "batch_size=16", "warmup_steps=100",
        "total_steps=150", "eval_every=150", "eval_episodes=1", "log_every=150", "checkpoint_every=150",
        "threads=1", "progress=false"]


def page_files() -> dict[str, str]:
    return dict(FILE_BLOCK.findall(PAGE.read_text()))


def test_the_page_gives_one_file_for_each_kind_of_piece_and_a_yaml_where_it_is_chosen_by_name():
    assert set(page_files()) == {"strategies/previous.py", "framework/conf/strategy/previous.yaml",
                                 "framework/losses/utility_decay.py", "framework/rules/greedy_labels.py",
                                 "point2d.py", "framework/conf/env/point2d.yaml"}


@pytest.fixture(scope="module")
def project(tmp_path_factory):
    """A copy of the project's packages with the page's files added, as a researcher would add them."""
    root = tmp_path_factory.mktemp("project")
    for package in ("framework", "strategies"):
        shutil.copytree(Path(ROOT) / package, root / package, ignore=shutil.ignore_patterns("__pycache__"))
    for path, text in page_files().items():
        (root / path).write_text(text)
    return root


def framework(project, *args):
    return subprocess.run([sys.executable, "-m", "framework", *args], capture_output=True, text=True, cwd=project,
                          env={**os.environ, "PYTHONPATH": str(project)}, timeout=300)


@pytest.mark.slow
def test_the_new_strategy_shows_its_sets(project):
    result = framework(project, "strategy=previous", "env=cheetah_run", "show_mask=true")
    assert result.returncode == 0, result.stderr
    lines = result.stdout.splitlines()
    assert lines[0] == "strategy=previous strategy.lag=1 on cheetah_run: C_i per row, N=6"
    assert [line.split()[2:-1] for line in lines[2:4]] == [["."] * 6, ["x"] + ["."] * 5]  # C_0 = {}, C_1 = {0}


@pytest.mark.slow
def test_a_bad_value_of_the_new_strategys_own_key_is_one_line(project):
    result = framework(project, "strategy=previous", "strategy.lag=0", "env=cheetah_run", "show_mask=true")
    assert result.returncode == 2 and "Traceback" not in result.stderr, result.stderr
    assert result.stderr.splitlines() == ["error: strategy.lag must be a positive integer, got 0"]
    lag_2 = framework(project, "strategy=previous", "strategy.lag=2", "env=cheetah_run", "show_mask=true")
    assert [line.split()[2:-1] for line in lag_2.stdout.splitlines()[3:5]] == [["."] * 6, ["x"] + ["."] * 5]


@pytest.mark.slow
def test_the_new_keys_get_did_you_mean(project):
    result = framework(project, "extra_losses=[utility_decay]", "utility_decay.wieght=1", "show_mask=true")
    assert result.returncode == 2 and "did you mean 'utility_decay.weight'" in result.stderr, result.stderr


@pytest.mark.slow
def test_the_four_pieces_train_a_tiny_run_together(project):
    run_dir = project / "runs" / "all_four"
    result = framework(project, "env=point2d", "strategy=previous", "actor.rule=greedy_labels",
                       "extra_losses=[utility_decay]", "utility_decay.weight=0.01", *TINY, f"out_dir={run_dir}")
    assert result.returncode == 0, result.stderr
    metrics = pd.read_csv(run_dir / "metrics.csv")
    assert metrics["step"].tolist() == [150] and metrics["critic_loss"].notna().all()
    log = pd.read_json(run_dir / "train.jsonl", lines=True)
    assert log["utility_decay_loss"].gt(0).all() and log["actor_agreement"].between(0, 1).all()


@pytest.mark.slow
def test_the_four_pieces_train_under_a_growing_grid_and_the_loss_term_reads_only_active_bins(project):
    """Two of the 5 bins stay masked all run (level [3] of [3, 5]): a mean over every bin of the masked Q
    would log 0.01 * 2/5 * (1e9)^2 = 4e15; the term's mean over the active bins stays near Q's scale."""
    run_dir = project / "runs" / "growing"
    result = framework(project, "env=point2d", "strategy=previous", "actor.rule=greedy_labels",
                       "extra_losses=[utility_decay]", "utility_decay.weight=0.01", "env.bins=5",
                       "resolution.levels=[3,5]", "resolution.grow_at=[1000]", *TINY, f"out_dir={run_dir}")
    assert result.returncode == 0, result.stderr
    log = pd.read_json(run_dir / "train.jsonl", lines=True)
    assert log["bins_active"].eq(3).all() and log["utility_decay_loss"].between(0, 1.0).all()

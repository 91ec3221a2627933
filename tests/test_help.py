"""Every command answers -h and --help with its usage on stdout and exit code 0, whatever else is given."""
import subprocess
import sys

import pytest

from tests.helpers import ROOT, run_module

COMMANDS = [
    ("framework", "Configuration groups"),
    ("framework.render", "usage: python -m framework.render <run dir>"),
    ("framework.checkpoint", "usage: python -m framework.checkpoint convert <run dir>"),
    ("framework.datasets", "python -m framework.datasets list"),
    ("framework.bench", "usage: python -m framework.bench"),
    ("framework.bench.learning", "usage:"),
    ("framework.bench.loading", "python -m framework.bench.loading"),
    ("ablations", "usage: python -m ablations study=<name>"),
    ("paper_figures.fig2_online", "--scale {smoke,paper}"),
    ("paper_figures.table1_offline", "--scale {smoke,paper}"),
    ("paper_figures.tables_compute", "usage:"),
    ("paper_figures.slurm_job", "usage: python -m paper_figures.slurm_job <jobs file>"),
]


# Each command in a process of its own, forked from one that imported the command line already
# (tests/helpers.py run_module); the front door's from a fresh interpreter too, below.
@pytest.mark.parametrize("flag", ["-h", "--help"])
@pytest.mark.parametrize("module, usage", COMMANDS)
def test_every_command_prints_its_usage(module, usage, flag):
    result = run_module(module, flag)
    assert result.returncode == 0, result.stderr
    assert usage in result.stdout and "error" not in result.stderr.lower()


@pytest.mark.slow
def test_the_front_door_prints_its_usage_from_a_fresh_interpreter():
    result = subprocess.run([sys.executable, "-m", "framework", "--help"], capture_output=True, text=True,
                            cwd=ROOT, timeout=300)
    assert result.returncode == 0, result.stderr
    assert "Configuration groups" in result.stdout and "error" not in result.stderr.lower()
    assert result.stdout.startswith("python -m framework [key=value ...]: one training run")
    assert "docs/reference/config.md" in result.stdout  # where every key is

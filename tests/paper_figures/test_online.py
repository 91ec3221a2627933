"""Figures 2 and 5 on tiny real runs: the figure files, and a CSV row per (task, algorithm, seed, step)."""
import pandas as pd
import pytest

from paper_figures import common, fig2_online, fig5_walker_run, online
from tests.paper_figures.runs import TINY_ENV_STEPS, make_runs

ALGOS = ("decqn", "dac_ac", "td3")


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    return make_runs(tmp_path_factory.mktemp("online"), {a: [f"algo={a}"] for a in ALGOS})


def expected_rows(algos, seeds=(0, 1)):
    return {("Cartpole-Swingup", common.ALGORITHMS[a], s, e) for a in algos for s in seeds for e in TINY_ENV_STEPS}


def test_fig2_writes_png_pdf_and_a_row_per_task_algorithm_seed_step(runs, tmp_path):
    assert fig2_online.main(["--runs", str(runs), "--out", str(tmp_path)]) == 0
    for ext in ("png", "pdf", "csv"):
        assert (tmp_path / f"fig2_online.{ext}").stat().st_size > 0
    frame = pd.read_csv(tmp_path / "fig2_online.csv")
    keys = list(frame[["task", "algorithm", "seed", "env_steps"]].itertuples(index=False, name=None))
    assert len(keys) == len(set(keys)) and set(keys) == expected_rows(ALGOS)
    metrics = pd.read_csv(runs / "td3" / "s1" / "metrics.csv")
    plotted = frame[(frame.algorithm == "TD3") & (frame.seed == 1)]["return"].tolist()
    assert plotted == pytest.approx(metrics["eval_return_mean"].tolist())


def test_every_algorithm_keeps_its_colour(runs):
    frame, order = online.curves(common.parser("").parse_args(["--runs", str(runs)]), fig2_online.TASKS, True)
    fig = online.plot_returns(frame[frame.algorithm != "DecQN_N"], order, col_wrap=3)
    palette = common.algorithm_palette()
    handles = {t.get_text(): h.get_color() for h, t in zip(fig.legends[0].legend_handles, fig.legends[0].texts)}
    assert set(handles) == {"TD3", "DAC-AC"}
    for label, colour in handles.items():
        assert tuple(colour[:3]) == pytest.approx(palette[label][:3])


def test_fig5_plots_walker_run_only_unless_told(runs, tmp_path):
    with pytest.raises(common.FigureError, match="on walker_run"):
        fig5_walker_run.main(["--runs", str(runs), "--out", str(tmp_path)])
    assert fig5_walker_run.main(["--runs", str(runs), "--out", str(tmp_path), "--tasks", "cartpole_swingup"]) == 0
    frame = pd.read_csv(tmp_path / "fig5_walker_run.csv")
    assert len(frame) == len(expected_rows(ALGOS)) and (tmp_path / "fig5_walker_run.png").exists()

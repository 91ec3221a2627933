"""Figures 3, 4 and 6 on tiny real runs carrying the study keys (critic.layer_norm, strategy and
k, actor_freq): the figure files, and a CSV row per (task, variant, seed, step)."""

import pandas as pd
import pytest

from paper_figures import common, fig3_layer_norm, fig4_context_size, fig6_actor_freq
from tests.paper_figures.runs import TINY, TINY_ENV_STEPS, make_runs


@pytest.fixture(scope="module")
def layer_norm_runs(tmp_path_factory):
    return make_runs(tmp_path_factory.mktemp("layer_norm"),
                     {f"{a}_{ln}": [f"algo={a}", f"critic.layer_norm={ln}"] for a in ("decqn", "dac_ac")
                      for ln in ("true", "false")}, seeds=(0,))


@pytest.fixture(scope="module")
def context_runs(tmp_path_factory):
    # cheetah-run: N=6, so |C_i| can be 0 or 2; the random-neighbour control is not plotted
    return make_runs(tmp_path_factory.mktemp("context"),
                     {"knn0": ["algo=dac_ac", "strategy=knn", "k=0"], "knn2": ["algo=dac_ac", "strategy=knn", "k=2"],
                      "random2": ["algo=dac_ac", "strategy=random", "k=2"]}, seeds=(0,), env="cheetah_run")


@pytest.fixture(scope="module")
def actor_freq_runs(tmp_path_factory):
    return make_runs(tmp_path_factory.mktemp("actor_freq"),
                     {f"f{f}": ["algo=dac_ac", f"actor_freq={f}"] for f in (1, 4)}, seeds=(0,))


def written(out, name):
    for ext in ("png", "pdf", "csv"):
        assert (out / f"{name}.{ext}").stat().st_size > 0, ext
    return pd.read_csv(out / f"{name}.csv")


def keys_of(frame, columns):
    keys = list(frame[columns].itertuples(index=False, name=None))
    assert len(keys) == len(set(keys)), "a (task, variant, seed, step) row twice"
    return set(keys)


def test_fig3_rows_per_algorithm_layer_norm_seed_step(layer_norm_runs, tmp_path):
    assert fig3_layer_norm.main(["--runs", str(layer_norm_runs), "--out", str(tmp_path)]) == 0
    frame = written(tmp_path, "fig3_layer_norm")
    assert keys_of(frame, ["task", "algorithm", "layer_norm", "seed", "env_steps"]) == {
        ("Cartpole-Swingup", label, ln, 0, e) for label in ("DecQN_N", "DAC-AC") for ln in (True, False)
        for e in TINY_ENV_STEPS}
    metrics = pd.read_csv(layer_norm_runs / "dac_ac_false" / "s0" / "metrics.csv")
    row = frame[(frame.algorithm == "DAC-AC") & ~frame.layer_norm]
    assert row["q_mean"].tolist() == pytest.approx(metrics["q_mean"].tolist())
    # the right-hand panel: the critic's bias against the discounted return that followed
    assert row["eval_q_bias"].tolist() == pytest.approx(metrics["eval_q_bias"].tolist())
    assert frame["eval_q_bias"].notna().all()


def test_fig4_plots_the_knn_sizes_only(context_runs, tmp_path):
    assert fig4_context_size.main(["--runs", str(context_runs), "--out", str(tmp_path)]) == 0
    frame = written(tmp_path, "fig4_context_size")
    assert keys_of(frame, ["task", "context_size", "seed", "env_steps"]) == {
        ("Cheetah-Run", k, 0, e) for k in (0, 2) for e in TINY_ENV_STEPS}
    assert frame["q_mean"].notna().all()


def test_fig4_without_knn_runs_is_one_line(layer_norm_runs, tmp_path):
    with pytest.raises(common.FigureError, match="strategy=knn"):
        fig4_context_size.main(["--runs", str(layer_norm_runs), "--out", str(tmp_path)])


def test_fig6_rows_per_actor_freq_seed_step(actor_freq_runs, tmp_path):
    assert fig6_actor_freq.main(["--runs", str(actor_freq_runs), "--out", str(tmp_path)]) == 0
    frame = written(tmp_path, "fig6_actor_freq")
    assert keys_of(frame, ["task", "actor_freq", "seed", "env_steps"]) == {
        ("Cartpole-Swingup", f, 0, e) for f in (1, 4) for e in TINY_ENV_STEPS}


def test_study_figures_refuse_a_launcher_and_name_the_study_keys(tmp_path):
    with pytest.raises(common.FigureError, match="--launcher.*--study-arg launcher=slurm"):
        fig6_actor_freq.main(["--launcher", "slurm", "--out", str(tmp_path)])


def test_without_runs_the_figure_runs_its_study(tmp_path):
    args = ["--out", str(tmp_path), "--run-root", str(tmp_path / "studies"), "--tasks", "cartpole_swingup",
            "--study-arg", "seeds=1", "--study-arg", "actor_freq=1,4", *[a for t in TINY for a in ("--study-arg", t)]]
    assert fig6_actor_freq.main(args) == 0
    frame = pd.read_csv(tmp_path / "fig6_actor_freq.csv")
    assert keys_of(frame, ["task", "actor_freq", "seed", "env_steps"]) == {
        ("Cartpole-Swingup", f, 0, e) for f in (1, 4) for e in TINY_ENV_STEPS}
    assert (tmp_path / "studies" / "actor_freq_cartpole_swingup_smoke").is_dir()
    before = (tmp_path / "fig6_actor_freq.csv").read_text()
    assert fig6_actor_freq.main(args) == 0  # a finished study runs nothing again: the same numbers
    assert (tmp_path / "fig6_actor_freq.csv").read_text() == before

"""framework.build: the pieces a config builds, and the sets `show_mask=true` prints (for a config,
and for a finished run's directory: an adaptive strategy's last selection)."""
import json

import pytest
import torch
from omegaconf import OmegaConf

from framework import build
from framework.cli import main
from framework.envs import make_env
from framework.errors import ConfigError
from framework.interfaces import AdaptiveConditioning
from tests.helpers import make_cfg


def _rows(text: str) -> list[str]:
    """The mask table's rows as their x/. columns (index, name and |C_i| cut)."""
    return ["".join(line.split()[2:-1]) for line in text.splitlines()[2:]]


def test_build_conditioning_gives_a_mask_or_a_module_as_the_strategy_is_fixed_or_not():
    env = make_env(make_cfg("env=cheetah_run").env, 0)
    knn = build.build_conditioning(make_cfg("env=cheetah_run", "strategy=knn", "k=1"), env)
    assert isinstance(knn, torch.Tensor) and knn.sum(dim=1).tolist() == [1] * 6 and not knn.diagonal().any()
    adaptive = build.build_conditioning(make_cfg("env=cheetah_run", "algo=dac_ac", "strategy=adaptive", "k=2",
                                                 "critic.backbone=torso_heads"), env)
    assert isinstance(adaptive, AdaptiveConditioning) and adaptive.mask.sum(dim=1).tolist() == [5] * 6


def test_describe_conditioning_prints_the_strategys_sets_on_the_env():
    text = build.describe_conditioning(make_cfg("env=cheetah_run", "strategy=knn", "k=1"))
    assert text.splitlines()[0] == "strategy=knn k=1 on cheetah_run: C_i per row, N=6"
    assert _rows(text)[0] == ".x...." and _rows(text)[5] == "....x."  # index neighbours; the last has one side


def test_the_header_gives_the_keys_the_strategy_has_not_a_k_it_ignores():
    text = build.describe_conditioning(make_cfg("env=cheetah_run", "strategy=attention", "k=3"))
    assert text.splitlines()[0].startswith("strategy=attention strategy.embed=32 strategy.heads=4 "
                                           "strategy.temperature=10.0 on cheetah_run: C_i per row, N=6 (learned")
    assert build.describe_conditioning(make_cfg("env=cheetah_run", "strategy=others")).startswith(
        "strategy=others on cheetah_run:")


def test_a_clamped_k_is_announced_by_the_build_that_shows_it_not_by_the_check(caplog):
    import logging

    cfg = make_cfg("env=cheetah_run", "strategy=knn", "k=15")
    with caplog.at_level(logging.WARNING, logger="strategies._neighbours"):
        build.check_buildable(cfg)  # what compose does before a run
        assert not caplog.records
        build.describe_conditioning(cfg)  # show_mask (or the run's own build)
    assert [r.getMessage() for r in caplog.records] == [
        "k=15 is more than the N-1=5 other action dimensions of this env (N=6); using k=5"]


def test_a_runs_sets_are_its_last_selection_else_its_strategys(tmp_path, capsys):
    cfg = make_cfg("env=cheetah_run", "algo=dac_ac", "strategy=adaptive", "k=1", "critic.backbone=torso_heads")
    (tmp_path / "config.yaml").write_text(OmegaConf.to_yaml(cfg))
    before = build.describe_conditioning(cfg, run_dir=tmp_path)  # no selection yet: the sets it starts from
    assert before.startswith(f"{tmp_path}: strategy=adaptive k=1 strategy.measure=sensitivity strategy.start=others "
                             "strategy.select_when=fixed strategy.select_at=null strategy.check_every=null "
                             "strategy.settle_checks=3 strategy.settle_margin=0.05 strategy.select_by=null "
                             "strategy.reselect_every=null "
                             "on cheetah_run: C_i per row, N=6 (adaptive")
    assert _rows(before)[0] == ".xxxxx"
    first = {"step": 10, "measure": "sensitivity", "k": 1, "sets": [[5], [0], [1], [2], [3], [4]]}
    last = {**first, "step": 20, "sets": [[1], [2], [3], [4], [5], [0]]}
    (tmp_path / "conditioning.jsonl").write_text("".join(json.dumps(r) + "\n" for r in (first, last)))
    main([f"resume={tmp_path}", "show_mask=true"])
    printed = capsys.readouterr().out
    assert printed.splitlines()[0] == (f"{tmp_path}: strategy=adaptive (sensitivity) k=1 on cheetah_run: C_i per row "
                                       "as selected at step 20 (2 selection(s)), N=6")
    assert _rows(printed) == [".x....", "..x...", "...x..", "....x.", ".....x", "x....."]


def test_show_mask_on_a_directory_without_a_config_is_one_line(tmp_path):
    with pytest.raises(ConfigError, match=f"resume: {tmp_path} has no config.yaml; pass a run directory"):
        build.run_config(tmp_path)


def test_check_buildable_builds_the_env_once_per_env_config():
    build.check_buildable(make_cfg("env=cheetah_run", "strategy=knn", "k=2"))
    env = build.built_env(make_cfg("env=cheetah_run", "strategy=knn", "k=2"))
    assert build.built_env(make_cfg("env=cheetah_run", "algo=dac_ac")) is env and env.n_dims == 6
    with pytest.raises(ConfigError, match="env.task 'walk' is not a task of dm_control domain 'cheetah'"):
        build.check_buildable(make_cfg("env=cheetah_run", "env.task=walk"))


def test_show_mask_of_a_dataset_not_found_is_the_datasets_error_not_the_default_envs_sets(tmp_path):
    cfg = make_cfg("algo=dac_ac_bc", "dataset=nope", f"offline.data_path={tmp_path}")
    with pytest.raises(ConfigError, match=f"dataset=nope: no such dataset under {tmp_path}"):
        build.describe_conditioning(cfg)


def test_a_backbone_that_cannot_hold_the_strategys_sets_is_refused_by_the_check_before_any_run():
    with pytest.raises(ConfigError, match="critic.backbone=shared needs a fixed strategy whose C_i is the same"):
        build.check_buildable(make_cfg("strategy=others", "critic.backbone=shared"))
    build.check_buildable(make_cfg("strategy=full", "critic.backbone=shared"))  # every row alike

"""Study files and the command line: every study parses, k is clipped to N-1, bad input is one line
and exit code 2 before any trial runs."""
from pathlib import Path

import pytest
import yaml

from ablation_helpers import ROOT, write_study
from ablations.__main__ import main
from ablations.driver import auc
from ablations.spec import STUDY_DIR, YAML_KEYS, build, load_yaml, study_names
from framework import api

STUDIES = ("context_size", "layer_norm", "actor_freq", "strategies", "search")


def test_every_issue_study_has_a_file_with_known_keys_and_both_scales():
    assert set(STUDIES) <= set(study_names())
    for name in study_names():
        _, data = load_yaml(name)
        assert set(data) <= set(YAML_KEYS)
        assert {"smoke", "paper"} <= set(data["scales"]), name


def test_strategies_study_covers_every_registered_strategy():
    registered = {p.stem for p in (ROOT / "framework" / "conf" / "strategy").glob("*.yaml")}
    space = yaml.safe_load((STUDY_DIR / "strategies.yaml").read_text())["space"]
    needs_a_graph = {"coupling"}  # C_i = G_i: only the coordination tasks declare G (the coordination study)
    assert set(space["strategy"]) == registered - needs_a_graph


def test_context_size_clips_k_to_n_minus_1_and_drops_duplicates():
    spec = build(["study=context_size", "scale=smoke"])  # cheetah-run: N=6
    knn = [p["k"] for p in spec.points if p["strategy"] == "knn"]
    assert knn == [0, 1, 2, 4, 5]
    for control in ("kinematic", "random"):
        assert [p["k"] for p in spec.points if p["strategy"] == control] == [1, 2, 4, 5]
    assert spec.out_dir == Path("studies/context_size_cheetah_run_smoke") and spec.seeds == 2
    # a framework key given on the command line reaches every trial; a space key replaces its values
    spec = build(["study=context_size", "scale=smoke", "k=30,2", "critic.ensemble=3", "seeds=1"])
    assert [p["k"] for p in spec.points if p["strategy"] == "knn"] == [5, 2]
    assert "critic.ensemble=3" in spec.run_overrides(spec.points[0], 0, 1)
    assert spec.seeds == 1


def test_the_ensemble_study_is_k_1_2_4_10_for_decqn_and_dac_ac_with_torso_heads():
    for env in ("cheetah_run", "coord_pairs"):
        for scale in ("smoke", "suite", "50k", "paper"):
            spec = build(["study=ensemble", f"scale={scale}", f"env={env}"])
            assert spec.seeds == 3, (env, scale)
            points = {(p["algo"], p.get("critic.backbone"), p["critic.ensemble"]) for p in spec.points}
            assert points == {(a, b, k) for a, b in (("decqn", None), ("dac_ac", "torso_heads")) for k in (1, 2, 4, 10)}
            assert spec.out_dir == Path(f"studies/ensemble_{env}" + ("" if scale == "paper" else f"_{scale}"))


def test_the_separation_study_is_the_2x2_of_rule_and_critic_each_cell_a_buildable_config():
    for env in ("cheetah_run", "coord_pairs"):
        spec = build(["study=separation", "scale=smoke", f"env={env}"])
        cells = set()
        for point in spec.points:
            cfg = api.compose(spec.run_overrides(point, 0, 1))  # checked: keys, strategy fit, the greedy's shapes
            value_based = cfg.actor.rule == "none"
            assert cfg.critic.loss_mode == ("joint" if value_based else "per_dimension")  # each method's own loss
            cells.add((value_based, cfg.strategy.name))
        assert cells == {(True, "empty"), (True, "others"), (False, "empty"), (False, "others")}, env


def test_auc_is_the_mean_return_under_the_trapezoid_curve():
    # area 0.5*(0+10)*100 + 0.5*(10+20)*100 = 2000 over a span of 200 steps
    assert auc([100, 200, 300], [0.0, 10.0, 20.0]) == pytest.approx(10.0)
    # uneven steps: 1*(0+2)/2 + 2*(2+2)/2 = 5 over 3 steps
    assert auc([1, 2, 4], [0.0, 2.0, 2.0]) == pytest.approx(5 / 3)
    assert auc([500], [7.0]) == 7.0


def _error(capsys, args) -> str:
    assert main(args) == 2
    err = capsys.readouterr().err
    lines = [line for line in err.splitlines() if line.startswith("error:")]
    assert len(lines) == 1 and "Traceback" not in err, err
    return lines[0]


@pytest.mark.parametrize("args, fragments", [
    (["study=nosuch"], ["unknown study 'nosuch'", "context_size"]),
    (["study=actor_freq", "workers=0"], ["workers must be a positive integer, got 0"]),
    (["study=actor_freq", "seeds=-1"], ["seeds must be a positive integer"]),
    (["study=actor_freq", "storage=mysql://u@h/db"], ["storage must be a postgresql:// URL"]),
    (["study=actor_freq", "seed=3"], ["seed is set by the study"]),
    (["study=actor_freq", "trials=4"], ["trials applies to sampler=tpe"]),
    (["study=actor_freq", "scale=huge"], ["scale must be one of smoke, paper"]),
    (["study=context_size", "scale=smoke", "k=-1"], ["point strategy=knn k=-1", "k must be a non-negative integer"]),
    (["study=context_size", "scale=smoke", "strategy=nosuch"], ["unknown strategy 'nosuch'"]),
    (["study=actor_freq", "scale=smoke", "critic.nosuch=1"], ["unknown key 'critic.nosuch'"]),
    # Misspelt keys of either kind: the closest study or framework key, else where each kind is listed.
    (["study=context_size", "dryrun=true"], ["unknown key 'dryrun'; did you mean 'dry_run'?"]),
    (["study=context_size", "trails=4"], ["did you mean 'trials'?"]),
    (["study=context_size", "total_step=10"], ["did you mean 'total_steps'?"]),
    (["study=context_size", "scale=smoke", "critic.ensmble=2"], ["did you mean 'critic.ensemble'?"]),
    (["study=context_size", "zzzz=1"], ["unknown key 'zzzz'; study keys: seeds, trials", "dry_run, bench",
                                        "ablations/README.md", "framework keys: framework/conf/config.yaml"]),
    (["study=context_size", "dry_run=true", "bench=nosuch.json"], [
        "bench: cannot read nosuch.json", "python -m framework.bench --out bench.json"]),
])
def test_bad_command_lines_are_one_line_errors(capsys, tmp_path, args, fragments):
    line = _error(capsys, [*args, f"out_dir={tmp_path / 'study'}"])
    for fragment in fragments:
        assert fragment in line, line
    assert not (tmp_path / "study").exists()  # nothing ran, not even the storage was made


def test_a_space_key_no_config_has_is_refused(capsys, tmp_path):
    study = write_study(tmp_path / "bad.yaml", {"critic.nosuch": [1, 2]})
    line = _error(capsys, [f"study={study}", f"out_dir={tmp_path / 'study'}"])
    assert "point critic.nosuch=1" in line and "unknown key 'critic.nosuch'" in line
    assert not (tmp_path / "study").exists()


def test_a_misspelt_key_inside_a_scale_is_refused_naming_the_scale(capsys, tmp_path):
    # `override` (for `overrides`) would otherwise be ignored and the scale run at the study's full budget
    study = write_study(tmp_path / "bad.yaml", {"actor_freq": [1]}, scales={"smoke": {"override": ["total_steps=10"]}})
    line = _error(capsys, [f"study={study}", "scale=smoke", f"out_dir={tmp_path / 'study'}"])
    assert "unknown key 'override' in scale 'smoke'; allowed: overrides, env, seeds, trials, space" in line, line
    assert not (tmp_path / "study").exists()


@pytest.mark.parametrize("url, fragment", [
    ("postgresql://u@127.0.0.1:notaport/db", "malformed URL"),
    ("postgresql://u:secret@127.0.0.1:1/db", "cannot connect to postgresql://u:***@127.0.0.1:1/db"),
])
def test_bad_storage_urls_are_one_line_errors(capsys, tmp_path, url, fragment):
    study = write_study(tmp_path / "s.yaml", {"actor_freq": [1]})
    line = _error(capsys, [f"study={study}", f"storage={url}", f"out_dir={tmp_path / 'study'}"])
    assert fragment in line and "secret" not in line, line
    assert not (tmp_path / "study").exists()


def test_a_dry_run_labels_each_point_by_its_overrides(capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # no ./bench.json: the plan says how this command takes one
    argv = ["study=context_size", "scale=smoke", "strategy=knn", "k=0,2", "dry_run=true", f"out_dir={tmp_path / 'study'}"]
    assert main(argv) == 0
    out = capsys.readouterr().out
    points = [line.split("  ")[0].strip() for line in out.splitlines() if line.startswith("strategy=")]
    assert points == ["strategy=knn k=0", "strategy=knn k=2"]
    assert "compute not estimated" in out and "or pass bench=<path>" in out and "--bench" not in out
    assert not (tmp_path / "study").exists()


def test_a_dry_run_keeps_long_points_in_their_columns(capsys, tmp_path):
    assert main(["study=resolution", "scale=smoke", "dry_run=true", f"out_dir={tmp_path / 'study'}"]) == 0
    lines = capsys.readouterr().out.splitlines()
    header = next(line for line in lines if line.startswith("point"))
    rows = [line for line in lines if line.startswith("algo=")]
    assert max(map(len, (row.split("  ")[0] for row in rows))) > 36  # the long labels this guards
    assert {row.index("  not benchmarked") for row in rows} == {header.index("  rate")}


def test_the_scaling_curve_runs_every_k_on_the_suite_and_its_own_points_on_quadruped():
    spec = build(["study=scaling_curve", "scale=smoke", "env=coord_blocks"])  # N=8
    ks = {s: [p["k"] for p in spec.points if p["strategy"] == s] for s in ("knn", "random", "adaptive")}
    assert ks == {"knn": list(range(8)), "random": list(range(1, 8)), "adaptive": list(range(1, 8))}
    spec = build(["study=scaling_curve", "scale=quadruped"])  # the scale's own space replaces the study's
    assert spec.env == "quadruped_walk"
    assert sorted((p["strategy"], p["k"]) for p in spec.points) == sorted(
        [("knn", k) for k in (0, 1, 2, 4, 8, 11)] + [("random", k) for k in (1, 2, 4, 8, 11)])


def test_help_lists_every_study_with_its_description_and_the_study_keys(capsys):
    assert main(["--help"]) == 0
    out = capsys.readouterr().out
    for name in study_names():
        description = yaml.safe_load((STUDY_DIR / f"{name}.yaml").read_text())["description"]
        assert f"  {name:<20} {description}" in out.splitlines()
    assert "study keys: seeds, trials" in out

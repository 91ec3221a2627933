"""framework.config's composition: every job as Hydra composes it, and the compositions a process
keeps only while the config files and the pieces' keys they were made from are unchanged."""
import shutil

import pytest

from framework import config, keys
from framework.errors import ConfigError
from tests.helpers import make_cfg

JOBS = [
    [],
    ["algo=dac_ac", "strategy=knn", "k=3", "env=walker_walk", "critic.lr=0.5"],
    ["algo=dcg", "strategy=kinematic", "k=1", "env=cheetah_run", "critic.backbone=torso_heads"],
    ["env=coord_pairs", "algo=decqn", "extra_losses=[revalued]", "seed=4"],
    ["algo=dac_ac", "env=coord_blocks", "strategy=adaptive", "resolution.levels=[3,5,9]", "env.bins=9"],
    ["algo=decqn", "env=cheetah_run", "out_dir=/tmp/somewhere"],
]


def test_every_job_is_hydras_own_composition_whichever_jobs_came_before():
    first = config.compose_all(JOBS)
    again = config.compose_all(list(reversed(JOBS)))[::-1]  # now from the kept compositions
    for job, cfg, cfg_again in zip(JOBS, first, again):
        expected = make_cfg(*job, *([] if any(o.startswith("out_dir=") for o in job) else ["out_dir=null"]))
        assert cfg == expected and cfg_again == expected, job
        assert config.compose(job) == expected, job


def test_a_kept_composition_is_a_copy_the_caller_may_change():
    cfg = config.compose(["algo=decqn"])
    cfg.critic.lr = 123.0
    cfg.env.bins = 99
    assert config.compose(["algo=decqn"]).critic.lr != 123.0
    assert config.compose(["algo=decqn"]).env.bins != 99


def test_an_edited_or_added_config_file_is_read_by_the_next_composition(tmp_path, monkeypatch):
    conf = tmp_path / "conf"
    shutil.copytree(config.CONF_DIR, conf)
    monkeypatch.setattr(config, "CONF_DIR", conf)
    assert config.compose([]).gamma == 0.99
    main = conf / "config.yaml"
    main.write_text(main.read_text().replace("gamma: 0.99", "gamma: 0.975"))
    assert config.compose([]).gamma == 0.975
    (conf / "algo" / "decqn_wide.yaml").write_text(
        (conf / "algo" / "decqn.yaml").read_text().replace("ensemble: 10", "ensemble: 10\n  hidden: 1024"))
    assert config.compose(["algo=decqn_wide"]).critic.hidden == 1024


def test_a_piece_declared_since_is_in_the_next_composition(monkeypatch):
    before = config.compose([])
    declared = keys.declared_defaults()
    node = next(iter(declared))
    monkeypatch.setattr(keys, "declared_defaults",
                        lambda: {**declared, node: {**declared[node], "added_since": 7}})
    assert "added_since" not in before[node]
    assert config.compose([])[node].added_since == 7


def test_a_misspelt_key_is_still_hydras_refusal_with_a_suggestion():
    config.compose(["algo=decqn"])  # kept
    with pytest.raises(config.ConfigError, match="did you mean 'critic.lr'"):
        config.compose(["algo=decqn", "critic.lrr=0.1"])


@pytest.mark.parametrize("override, message", [
    ("critic=3", "critic is a group of keys \\(critic.<key>=<value>\\), got critic=3"),
    ("actor=1", "actor is a group of keys"),
    ("extra_losses=revalued", "extra_losses must be a list, e.g. extra_losses=\\[revalued\\]; allowed terms: bc, cql"),
])
def test_a_value_where_a_group_or_a_list_belongs_is_one_line_naming_the_key(override, message):
    with pytest.raises(ConfigError, match=message) as e:
        config.validate(make_cfg(override))
    assert "\n" not in str(e.value)

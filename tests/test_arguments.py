"""framework.arguments: one grammar, one misspelt-key error and one check per key for every command."""
import pytest

import ablations.__main__ as ablations_main
from framework import arguments, keys
from framework.api import ConfigError
from framework.bench import loading
from framework.cli import check_command_line
from framework.datasets.__main__ import main as datasets_main


@pytest.mark.parametrize("text, value", [("3", 3), ("0.5", 0.5), ("1e-4", 1e-4), ("true", True), ("null", None),
                                         ("cheetah_run", "cheetah_run"), ("0,2,4", [0, 2, 4]), ("[1,2]", [1, 2]),
                                         ("1/3,1/3,1/3", ["1/3", "1/3", "1/3"])])
def test_values_read_as_hydra_reads_them(text, value):
    assert arguments.parse_value("key", text) == value


def test_parse_checks_declared_keys_and_forwards_the_others():
    declared = {"size": keys.positive_int, "name": keys.text}
    values, forwarded = arguments.parse(["size=3", "name=x", "behaviour.seed=2"], declared,
                                        forward=lambda key: key.startswith("behaviour."))
    assert values == {"size": 3, "name": "x"} and forwarded == ["behaviour.seed=2"]
    with pytest.raises(ConfigError, match="size must be a positive integer, got 0"):
        arguments.parse(["size=0"], declared)
    with pytest.raises(ConfigError, match="unknown key 'sise'; did you mean 'size'"):
        arguments.parse(["sise=3"], declared)
    with pytest.raises(ConfigError, match="unknown key 'colour'; keys: size, name"):
        arguments.parse(["colour=red"], declared)
    with pytest.raises(ConfigError, match="expected key=value, got 'size'"):
        arguments.parse(["size"], declared)


def test_every_command_answers_a_misspelt_key_the_same_way(capsys):
    with pytest.raises(ConfigError, match="unknown key 'totl_steps'; did you mean 'total_steps'"):
        check_command_line(["totl_steps=5"])
    for main, argv in [(datasets_main, ["make", "env=cheetah_run", "level=medium", "transitons=5"]),
                       (loading.main, ["transitons=5"])]:
        assert main(argv) == 2
        assert "unknown key 'transitons'; did you mean 'transitions'?" in capsys.readouterr().err
    assert ablations_main.main(["study=actor_freq", "seeds=0"]) == 2  # its study keys: the same checks
    assert "error: seeds must be a positive integer, got 0" in capsys.readouterr().err
    assert datasets_main(["make", "env=cheetah_run", "level=medium", "seed=-1"]) == 2
    assert "error: make: seed must be an integer >= 0, got -1" in capsys.readouterr().err

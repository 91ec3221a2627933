"""One key=value front end for the project's commands.

`python -m framework` reads its keys through Hydra (framework/config.py); `python -m framework.datasets
make`, `python -m ablations` and `python -m framework.bench.loading` read their own keys with `parse`
here and hand the framework's keys on to `compose`. Every command so has one grammar for values
(Hydra's: 42, 0.5, 1e-4, true, null, [a,b], and a,b,c as a list), one error for a misspelt key (with
Hydra's did-you-mean) and one check per key (framework.keys): one line, exit code 2.
"""
from __future__ import annotations

from typing import Any, Callable, Iterable, Mapping

from hydra.errors import HydraException

from framework.config import parse_overrides, unknown_key_error
from framework.errors import ConfigError
from framework.keys import Check


def split(arg: str) -> tuple[str, str]:
    """`key=value` -> (key, value text)."""
    key, sep, text = arg.partition("=")
    if not sep or not key:
        raise ConfigError(f"expected key=value, got '{arg}'")
    return key, text


def parse_value(key: str, text: str) -> Any:
    """A value as Hydra reads one on the command line; `a,b,c` is the list [a, b, c]."""
    try:
        (override,) = parse_overrides([f"{key}={text}"])
        return list(override.sweep_iterator()) if override.is_sweep_override() else override.value()
    except (ConfigError, HydraException):
        return text  # not Hydra's grammar (e.g. a bare URL with a character it reserves): the text itself


def parse(argv: Iterable[str], declared: Mapping[str, Check], forward: Callable[[str], bool] = lambda key: False,
          otherwise: str = "") -> tuple[dict[str, Any], list[str]]:
    """key=value arguments -> ({declared key: parsed and checked value}, [the arguments `forward` claims]).

    A key neither declared nor forwarded is a ConfigError naming the closest declared key, else
    `otherwise` (by default the keys it reads)."""
    values, forwarded = {}, []
    for arg in argv:
        key, text = split(arg)
        if key in declared:
            values[key] = parse_value(key, text)
            declared[key](key, values[key])
        elif forward(key):
            forwarded.append(arg)
        else:
            raise unknown_key_error(key, list(declared), otherwise or f"keys: {', '.join(declared)}")
    return values, forwarded

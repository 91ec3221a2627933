"""A piece's own config keys, declared beside its code: a dataclass of defaults, each with its check.

    @piece_keys("revalued")
    @dataclass
    class REValueDKeys:
        beta: float = key(0.5, number_in(0.0, INF, low_open=False))  # the regulariser's weight

declares `revalued.beta` (default 0.5): the composed config holds it (framework.config stores every
declared node in Hydra's ConfigStore as the config `pieces`, which conf/config.yaml lists in its
defaults), and `check_declared(cfg)` checks it with every other declared key, one ConfigError line
per problem (all of them at once). Several pieces may declare keys of one node (the actor-update rules all add to
`actor`); a key is declared once. The same checks serve the core keys in framework/config.py.
"""
from __future__ import annotations

import dataclasses
import math
from typing import Any, Callable

from framework.errors import ConfigError, Problems

INF = math.inf
Check = Callable[[str, Any], None]  # (key path, value) -> None, or a one-line ConfigError

_NODES: dict[str, list[type]] = {}  # node -> the dataclasses declaring its keys, in declaration order


def _is_int(value) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def number_in(low: float, high: float, low_open: bool = True) -> Check:
    """A number in (low, high] (or [low, high] with low_open=False)."""
    def check(key: str, value) -> None:
        ok = isinstance(value, (int, float)) and not isinstance(value, bool) and value <= high and (
            value > low if low_open else value >= low)
        if not ok:
            raise ConfigError(f"{key} must be a number in {'(' if low_open else '['}{low}, {high}], got {value!r}")
    return check


def positive_int(key: str, value) -> None:
    if not _is_int(value) or value <= 0:
        raise ConfigError(f"{key} must be a positive integer, got {value!r}")


def positive_int_or_auto(key: str, value) -> None:
    if value != "auto" and (not _is_int(value) or value <= 0):
        raise ConfigError(f"{key} must be a positive integer or auto, got {value!r}")


def int_at_least(minimum: int) -> Check:
    def check(key: str, value) -> None:
        if not _is_int(value) or value < minimum:
            raise ConfigError(f"{key} must be an integer >= {minimum}, got {value!r}")
    return check


def non_negative_int(key: str, value) -> None:
    if not _is_int(value) or value < 0:
        raise ConfigError(f"{key} must be a non-negative integer, got {value!r}")


def boolean(key: str, value) -> None:
    if not isinstance(value, bool):
        raise ConfigError(f"{key} must be true or false, got {value!r}")


def boolean_or_auto(key: str, value) -> None:
    if not isinstance(value, bool) and value != "auto":
        raise ConfigError(f"{key} must be true, false or auto, got {value!r}")


def text(key: str, value) -> None:
    if not isinstance(value, str) or not value:
        raise ConfigError(f"{key} must be a non-empty string, got {value!r}")


def one_of(*choices: str) -> Check:
    def check(key: str, value) -> None:
        if value not in choices:
            raise ConfigError(f"{key} must be one of {', '.join(choices)}, got {value!r}")
    return check


def optional(inner: Check) -> Check:
    """null, or what `inner` accepts."""
    def check(key: str, value) -> None:
        if value is not None:
            inner(key, value)
    return check


def key(default, check: Check):
    """A declared key: its default and its check."""
    return dataclasses.field(default=default, metadata={"check": check})


def piece_keys(node: str):
    """Class decorator: the dataclass's fields are keys `<node>.<field>` of the run config."""
    def register(cls: type) -> type:
        declared = {f.name for c in _NODES.get(node, []) for f in dataclasses.fields(c)}
        for f in dataclasses.fields(cls):
            if f.name in declared:
                raise KeyError(f"config key {node}.{f.name} is declared twice")
            if "check" not in f.metadata:
                raise TypeError(f"config key {node}.{f.name} has no check: declare it with key(default, check)")
        _NODES.setdefault(node, []).append(cls)
        return cls
    return register


def declared_defaults() -> dict[str, dict]:
    """{node: {key: default}} of every declared key, for the composed config."""
    return {node: {f.name: f.default for c in classes for f in dataclasses.fields(c)} for node, classes in _NODES.items()}


def check_declared(cfg) -> None:
    """Every declared key's check on its value in `cfg`, then each dataclass's `check_together(node)`
    (a check across its keys), where it has one."""
    problems = Problems()
    for node, classes in _NODES.items():
        for c in classes:
            node_ok = Problems()
            for f in dataclasses.fields(c):
                with node_ok.check():
                    f.metadata["check"](f"{node}.{f.name}", cfg[node][f.name])
            with problems.check():
                node_ok.raise_any()
                if hasattr(c, "check_together"):  # across the keys it has just checked
                    c.check_together(cfg[node])
    problems.raise_any()

"""The configuration reference holds every key the framework declares, as its code declares it."""
from __future__ import annotations

import dataclasses
import html
from dataclasses import dataclass

from omegaconf import OmegaConf

from docs import config_reference
from docs.config_reference import describe_check, field_comments
from framework import keys
from framework.config import CONF_DIR, group_options
from framework.keys import INF, key, number_in, one_of, optional, piece_keys, positive_int
from framework.registry import ACTOR_RULES, AGENTS, ENV_SUITES, EXTRA_LOSSES, LOGGERS, STRATEGIES


def key_row(page: str, path: str) -> str:
    """The table row of key `path` on the page (its cells, HTML-unescaped)."""
    start = page.index(f"<tr><td><code>{path}</code></td>")
    return html.unescape(page[start:page.index("</tr>", start)])


def test_every_declared_key_piece_and_preset_is_on_the_page():
    page = config_reference.generate()
    for node, classes in keys._NODES.items():
        for cls in classes:
            for f in dataclasses.fields(cls):
                assert f"<code>{node}.{f.name}</code>" in page, f"{node}.{f.name}"
    for registry in (STRATEGIES, ACTOR_RULES, EXTRA_LOSSES, AGENTS, ENV_SUITES, LOGGERS):
        for name in registry.names():
            assert f"`{name}`" in page, (registry.kind, name)
    for group in ("algo", "env", "strategy"):
        for option in group_options(group):
            assert f"{group}={option}" in page, (group, option)
    root = OmegaConf.to_container(OmegaConf.load(CONF_DIR / "config.yaml"), resolve=False)
    for name, value in root.items():
        for path in ([f"{name}.{k}" for k in value] if isinstance(value, dict) else [name]):
            if name not in ("defaults", "hydra"):
                assert f"<code>{path}</code>" in page, path


def test_a_row_is_the_code_s_default_check_and_comment():
    page = config_reference.generate()
    assert key_row(page, "actor.gumbel_q_scale") == (
        "<tr><td><code>actor.gumbel_q_scale</code></td><td><code>raw</code></td><td>one of raw, mean_abs</td>"
        "<td>the critics' term as it is | mean_abs: over its detached batch mean |value| (TD3+BC's normalisation)</td>")
    assert "a positive integer or auto" in key_row(page, "critic.head_hidden")  # its comment is the line above
    assert "units of each (member, dimension) head" in key_row(page, "critic.head_hidden")
    assert "null, or a number in (0.0, inf]" in key_row(page, "critic.grad_clip")  # a root key: config.yaml


def test_a_key_declared_at_run_time_appears_with_no_edit():
    @dataclass
    class ProbeKeys:
        probe_width: int = key(7, positive_int)  # a key no piece has: it shows on the page anyway

    piece_keys("critic")(ProbeKeys)
    try:
        row = key_row(config_reference.generate(), "critic.probe_width")
    finally:
        keys._NODES["critic"].remove(ProbeKeys)
    assert "<code>7</code>" in row and "a positive integer" in row and "it shows on the page anyway" in row


def test_a_check_is_described_by_its_error():
    assert describe_check(number_in(0.0, 1.0, low_open=False), "x") == "a number in [0.0, 1.0]"
    assert describe_check(one_of("a", "b"), "x.y") == "one of a, b"
    assert describe_check(optional(number_in(0.0, INF)), "x") == "null, or a number in (0.0, inf]"


def test_a_field_s_comment_is_on_its_line_or_just_above():
    @dataclass
    class Commented:
        # above, first line
        # above, second line
        a: int = key(1, positive_int)
        b: int = key(2, positive_int)  # trailing
        c: int = key(3, positive_int)

    assert field_comments(Commented) == {"a": "above, first line above, second line", "b": "trailing", "c": ""}


def test_the_page_on_disk_is_the_generated_page():
    """docs/reference/config.md, what the README links to on disk and on a code host, is the page the
    code generates: after changing a key, `python -m docs.config_reference` (or `make docs`) refreshes it."""
    assert config_reference.PAGE.read_text() == config_reference.generate(), (
        "docs/reference/config.md is out of date: run python -m docs.config_reference")

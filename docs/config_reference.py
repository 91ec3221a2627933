"""The configuration reference, generated from the code: docs/reference/config.md holds the page as
generated (`python -m docs.config_reference` writes it, `make docs` too; a test checks it is current),
and the site builds it afresh.

Every key comes from where the framework itself takes it: a piece's keys from its dataclass
(framework/keys.py: the default, the check, the `#` comment on or just above the field line), the
root keys from framework/conf/config.yaml (their checks from framework.config.CORE_KEYS), the
strategies' and envs' keys from their YAML in framework/conf/, the pieces from the registries
(framework/registry.py). A check is described by the one-line error it gives a value no check
accepts, which by the project's rule names what is allowed.
"""
from __future__ import annotations

import ast
import dataclasses
import html
import inspect
import io
import re
import textwrap
import tokenize
from pathlib import Path

from omegaconf import OmegaConf

from framework import keys
from framework.config import CONF_DIR, CORE_KEYS
from framework.errors import ConfigError
from framework.registry import ACTOR_RULES, AGENTS, ENV_SUITES, EXTRA_LOSSES, LOGGERS, STRATEGIES, Registry


@dataclasses.dataclass
class Key:
    path: str  # as the command line sets it: critic.backbone
    default: object
    allowed: str
    comment: str


@dataclasses.dataclass(frozen=True, eq=False)  # eq=False: hashed by identity, a dict key
class Section:
    title: str
    intro: str
    registry: Registry | None = None
    nodes: tuple[str, ...] = ()  # the config nodes whose keys this section holds (beside its pieces' own)


# The kinds of piece, in the page's order. A dataclass belongs to the registered piece of its module
# where the piece's section holds its node or no section does; else to the section holding its node;
# else to "Other keys", so that a key declared anywhere is on the page.
SECTIONS = (
    Section("Strategies", "The conditioning set C_i of each dimension: `strategy=<option>`, one YAML in "
            "framework/conf/strategy/ naming a registered strategy; its keys are `strategy.<key>`.", STRATEGIES),
    Section("Actor rules", "How the template's actor learns and what the targets bootstrap from: `actor.rule`. "
            "Keys of every rule first, then each rule's own.", ACTOR_RULES, ("actor",)),
    Section("Loss terms", "Extra terms added to the critic or the actor loss: `extra_losses=[<name>, ...]`.",
            EXTRA_LOSSES),
    Section("Critic and backbones", "The decomposed critic Q[K, B, N, bins] (framework/critic.py) and its "
            "backbone, `critic.backbone`.", None, ("critic",)),
    Section("Agents", "The agent kind a preset sets (`agent`): the template (Algorithm 1) or a continuous "
            "baseline.", AGENTS),
    Section("Envs and suites", "`env=<option>`, one YAML in framework/conf/env/ naming its suite (a registered "
            "builder); its keys are `env.<key>`.", ENV_SUITES),
    Section("Loggers and videos", "`logger=<name>` and the evaluation videos (`video_every`, `video.*`).",
            LOGGERS, ("video",)),
    Section("Resolution", "A bin grid that grows during training (framework/resolution.py).", None, ("resolution",)),
    Section("Offline datasets", "`dataset=<id or path>`: batches from a fixed dataset (framework/datasets/).",
            None, ("offline",)),
)
ROOT_TITLE, PRESETS_TITLE, OTHER_TITLE = "Root keys", "Presets", "Other keys"


class _Probe:
    """A value no check accepts: the error it gets says what is allowed."""

    def __repr__(self) -> str:
        return "<probe>"


def describe_check(check, path: str) -> str:
    """What `check` allows, in its own error's words: `a number in (0.0, inf]`, `null, or ...`."""
    try:
        check(path, _Probe())
        allowed = "any value"
    except ConfigError as e:
        allowed = re.sub(r",? got <probe>.*$", "", str(e)).removeprefix(path).strip().removeprefix("must be ")
    except Exception:
        allowed = one_paragraph(inspect.getdoc(check)) or getattr(check, "__name__", "")
    try:
        check(path, None)
        takes_null = True
    except Exception:
        takes_null = False
    return f"null, or {allowed}" if takes_null and "null" not in allowed else allowed


def one_paragraph(doc: str | None) -> str:
    return " ".join((doc or "").strip().split("\n\n")[0].split())


def field_comments(cls: type) -> dict[str, str]:
    """{field: its comment}: the `#` comment on the field's lines, else the comment lines just above it."""
    source = textwrap.dedent("".join(inspect.getsourcelines(cls)[0]))
    comments = {}  # line -> (text, whether the line is only a comment)
    for token in tokenize.generate_tokens(io.StringIO(source).readline):
        if token.type == tokenize.COMMENT:
            comments[token.start[0]] = (token.string.lstrip("#").strip(), token.line.strip().startswith("#"))
    found = {}
    for node in ast.parse(source).body[0].body:
        if not (isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name)):
            continue
        text = [comments[n][0] for n in range(node.lineno, node.end_lineno + 1) if n in comments and not comments[n][1]]
        line = node.lineno - 1
        while not any(n in comments for n in range(node.lineno, node.end_lineno + 1)) and line in comments \
                and comments[line][1]:
            text, line = [comments[line][0], *text], line - 1
        found[node.target.id] = " ".join(text)
    return found


def dataclass_keys(node: str, cls: type) -> list[Key]:
    comments = field_comments(cls)
    return [Key(f"{node}.{f.name}", f.default, describe_check(f.metadata["check"], f"{node}.{f.name}"),
                comments.get(f.name, "")) for f in dataclasses.fields(cls)]


def yaml_entries(path: Path) -> tuple[str, dict[str, str]]:
    """(the file's header comment, {key path: its comment}) of a config YAML: a key's comment is the one
    on its line and the comment-only lines indented below it; keys nest by two-space indentation."""
    header, comments, parents, last = [], {}, [], None
    for line in path.read_text().splitlines():
        stripped = line.strip()
        if stripped.startswith("#"):
            text = stripped.lstrip("#").strip()
            if last is None and not line.startswith(" "):
                header += [] if text.startswith("@package") else [text]
            elif last is not None and line.startswith(" "):
                comments[last] = f"{comments[last]} {text}".strip()
            continue
        match = re.match(r"^( *)([A-Za-z_]\w*):(.*)$", line)
        if not match:
            continue
        depth = len(match.group(1)) // 2
        parents = parents[:depth] + [match.group(2)]
        last = ".".join(parents)
        comments[last] = match.group(3).split("#", 1)[1].strip() if "#" in match.group(3) else ""
    return " ".join(header), comments


def leaves(node, prefix: str = "") -> dict[str, object]:
    out = {}
    for name, value in node.items():
        if isinstance(value, dict):
            out.update(leaves(value, f"{prefix}{name}."))
        else:
            out[f"{prefix}{name}"] = value
    return out


def yaml_keys(path: Path, skip: tuple[str, ...] = ()) -> tuple[str, list[Key]]:
    header, comments = yaml_entries(path)
    values = leaves(OmegaConf.to_container(OmegaConf.load(path), resolve=False))
    found = []
    for key_path, value in values.items():
        if key_path.split(".")[0] in skip:
            continue
        check = CORE_KEYS.get(key_path)
        found.append(Key(key_path, value, describe_check(check, key_path) if check else "", comments.get(key_path, "")))
    return header, found


def value_text(value) -> str:
    if value is None:
        return "null"
    if isinstance(value, bool):
        return str(value).lower()
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(value_text(v) for v in value) + "]"
    return str(value)


def inline(text: str) -> str:
    """Plain text for an HTML cell, its `code spans` kept as code."""
    return re.sub(r"`([^`]+)`", r"<code>\1</code>", html.escape(text, quote=False))


def key_table(rows: list[Key], prefix: str = "") -> str:
    """The keys as one HTML table (a cell's text is not Markdown: `|` and `<` stay as written)."""
    if not rows:
        return "No keys of its own.\n"
    body = "".join(
        f'<tr><td><code>{html.escape(prefix + k.path)}</code></td><td><code>{html.escape(value_text(k.default))}'
        f"</code></td><td>{inline(k.allowed or '-')}</td><td>{inline(k.comment)}</td></tr>\n" for k in rows)
    return ('<div class="config-keys"><table>\n<thead><tr><th>key</th><th>default</th><th>allowed</th><th>what</th>'
            f"</tr></thead>\n<tbody>\n{body}</tbody>\n</table></div>\n")


def piece_summary(item, module_first: bool = False) -> str:
    """The first paragraph of the piece's own docstring (not one it inherits), else of its module's."""
    docs = [item.__doc__, inspect.getmodule(item).__doc__]
    text = next((one_paragraph(inspect.cleandoc(d)) for d in (docs[::-1] if module_first else docs) if d), "")
    return text[:-1] + "." if text.endswith(":") else text


def owners(sections) -> tuple[dict[tuple[Section, str], list[Key]], dict[Section, list[Key]], list[Key]]:
    """Every declared dataclass's keys: (piece's, section's shared, other) per the rule above SECTIONS."""
    by_node = {node: s for s in sections for node in s.nodes}
    modules: dict[str, list[tuple[Section, str]]] = {}
    for s in sections:
        for name in (s.registry.names() if s.registry else []):
            modules.setdefault(s.registry.get(name).__module__, []).append((s, name))
    piece_keys, shared, other = {}, {s: [] for s in sections}, []
    for node, classes in keys._NODES.items():  # every declared dataclass, in declaration order
        for cls in classes:
            rows = dataclass_keys(node, cls)
            candidates = [(s, n) for s, n in modules.get(cls.__module__, []) if by_node.get(node) in (None, s)]
            named = [c for c in candidates if c[1] == node] or candidates
            if named:
                piece_keys.setdefault(named[0], []).extend(rows)
            elif node in by_node:
                shared[by_node[node]].extend(rows)
            else:
                other.extend(rows)
    return piece_keys, shared, other


def root_section(core: dict[str, list[Key]], claimed: set[str]) -> str:
    rows = [k for node, ks in core.items() if node not in claimed for k in ks]
    return (f"## {ROOT_TITLE}\n\nframework/conf/config.yaml: `<key>=<value>` on the command line. `algo=`, "
            "`env=` and `strategy=` choose a preset and pieces (below).\n\n" + key_table(rows))


def strategy_options() -> str:
    out = []
    for path in sorted((CONF_DIR / "strategy").glob("*.yaml")):
        header, rows = yaml_keys(path, skip=("name",))
        name = OmegaConf.load(path).name
        reads = ", ".join(f"`{k}`" for k in STRATEGIES.root_keys(name))
        uses = f"Registered strategy `{name}`" + (f"; reads the root key {reads}." if reads else ".")
        out.append(f"### `strategy={path.stem}`\n\n{header}\n\n{uses}\n\n" + key_table(rows, "strategy."))
    return "\n".join(out)


def env_options() -> str:
    by_suite: dict[str, list[tuple[str, str, list[Key]]]] = {}
    for path in sorted((CONF_DIR / "env").glob("*.yaml")):
        header, rows = yaml_keys(path)
        by_suite.setdefault(str(OmegaConf.load(path).suite), []).append((path.stem, header, rows))
    out = []
    for suite in ENV_SUITES.names():
        options = by_suite.get(suite, [])
        merged: dict[str, Key] = {}
        for _, _, rows in options:
            for k in rows:
                seen = merged.setdefault(k.path, k)
                if seen.default != k.default:
                    seen.default = "(per option)"
                if k.comment and not seen.comment:
                    seen.comment = k.comment
        listed = "".join(f"<tr><td><code>env={html.escape(n)}</code></td><td>{inline(h)}</td></tr>\n" for n, h, _ in options)
        out.append(f"### suite `{suite}`\n\n{inline(piece_summary(ENV_SUITES.get(suite), module_first=True))}\n\n"
                   "Its keys:\n\n"
                   + key_table(list(merged.values()), "env.")
                   + f"\n<table><thead><tr><th>option</th><th>what</th></tr></thead>\n<tbody>\n{listed}</tbody></table>\n")
    return "\n".join(out)


def presets() -> str:
    out = [f"## {PRESETS_TITLE}\n\n`algo=<preset>`: framework/conf/algo/. Each sets these pieces and keys "
           "over the root defaults (a preset that starts from another lists its own settings).\n"]
    for path in sorted((CONF_DIR / "algo").glob("*.yaml")):
        header, _ = yaml_entries(path)
        raw = OmegaConf.to_container(OmegaConf.load(path), resolve=False)
        settings = []
        for entry in raw.pop("defaults", []):
            if isinstance(entry, dict):
                settings += [f"{k.removeprefix('override /')}={v}" for k, v in entry.items()]
            elif entry != "_self_":
                settings.append(f"starts from algo={entry}")
        settings += [f"{k}={value_text(v)}" for k, v in leaves(raw).items()]
        out.append(f"### `algo={path.stem}`\n\n{inline(header)}\n\n" + "".join(f"- `{s}`\n" for s in settings))
    return "\n".join(out)


def generate() -> str:
    """The reference page, Markdown with HTML tables."""
    pieces, shared, other = owners(SECTIONS)
    _, core_rows = yaml_keys(CONF_DIR / "config.yaml", skip=("defaults", "hydra"))
    core: dict[str, list[Key]] = {}
    for k in core_rows:
        core.setdefault(k.path.split(".")[0] if "." in k.path else "", []).append(k)
    claimed = {node for s in SECTIONS for node in s.nodes}
    parts = ["# Configuration reference\n\nGenerated from the code (`python -m docs.config_reference`): each key "
             "with its default, what its check allows and its comment, from the piece's dataclass "
             "(framework/keys.py), framework/conf/ and the registries (framework/registry.py). "
             "Set any of them as `key=value` on the command line.\n",
             root_section(core, claimed)]
    for s in SECTIONS:
        text = [f"## {s.title}\n\n{s.intro}\n"]
        node_rows = [k for node in s.nodes for k in core.get(node, [])] + shared[s]
        if s.nodes:
            text.append(key_table(node_rows))
        if s is SECTIONS[0]:
            text.append(strategy_options())
        elif s.registry is ENV_SUITES:
            text.append(env_options())
        else:
            for name in (s.registry.names() if s.registry else []):
                text.append(f"### `{name}`\n\n{inline(piece_summary(s.registry.get(name)))}\n\n"
                            + key_table(pieces.get((s, name), [])))
        parts.append("\n".join(text))
    if other:
        parts.append(f"## {OTHER_TITLE}\n\n" + key_table(other))
    parts.append(presets())
    return "\n\n".join(parts) + "\n"


PAGE = Path(__file__).resolve().parent / "reference" / "config.md"


if __name__ == "__main__":  # `make docs` (and by hand after changing a key): the page on disk, refreshed
    PAGE.write_text(generate())
    print(f"wrote {PAGE}")

"""The documentation cannot rot: the commands of every page the site includes compose, every relative Markdown link resolves,
every config key the README names exists, and its Layout names every module of the package.

What counts (the rules these tests apply):
- A *command* is a `python -m <module> ...` line, for a module of this project (not `venv`), in
  one of a page's fenced code blocks, or an inline code span that starts with `python -m `
  (the pages: README.md and every page the site includes, docs/hooks.py's `site_pages`);
  `# comments` are dropped. A command that only works beside something the page sets up (the
  example module EXTENDING.md writes, a bench.json made before) is listed in ILLUSTRATIVE with why. A command with an
  angle-bracket placeholder (`<run dir>`, `<user>`) stands for many and is not checked; every
  other one is, each by its own module's check step, nothing run:
  `framework`: every job of its sweeps through `framework.api.compose_all`;
  `framework.bench`: its option parser, then every row's config composed and validated as its main
  does before timing; `framework.datasets`: make's argument check, list on an empty directory;
  `ablations`: the study built (`ablations.spec.build`: every grid point composed), and `show DIR`
  must name the directory that study's command uses; `paper_figures.<script>`: its parser with
  `--help` appended, and every `--option` of the line must be in that help; any other module: it has a
  `main`, and its key=value arguments parse against its `KEYS`; `--help`: the parser exits 0.
- A *key* is an inline code span (outside fenced blocks) that is a dotted lowercase name
  (`critic.backbone`) or `name=value` (`k=15`, `strategy=knn`), unless its first part names a Python
  namespace (`framework.api`, `torch.compile`) or it ends in a file suffix (`config.yaml`). A key
  must be in the default composed config or in a piece's own YAML (`strategy.temperature` in
  `conf/strategy/attention.yaml`); a group's value (`strategy=knn`) must be one of its options.
- A *link* is `[text](target)` outside code; targets with a scheme (`https:`) are not checked. The
  file must exist, relative to the Markdown file, and an `#anchor` into a Markdown file must be one
  of its headings (GitHub's slugs).
"""
from __future__ import annotations

import copy
import importlib
import importlib.util
import re
import shlex
from pathlib import Path

import pytest
from omegaconf import OmegaConf

import ablations
from ablations import spec as study_spec
from framework import api, runner
from framework.bench import build as bench_build
from framework.bench import cli as bench_cli
from framework.bench import settings as bench_settings
from framework.cli import expand_sweeps
from framework.config import CONF_DIR, GROUPS, compose, group_options, validate
from framework.hardware import resolve_device
from framework.datasets import __main__ as datasets_cli
from framework.datasets import make as datasets_make
from framework.arguments import parse as parse_arguments
from docs.hooks import site_pages

ROOT = Path(__file__).resolve().parent.parent
README = ROOT / "README.md"
DOC_DIRS = ("framework", "strategies", "ablations", "paper_figures", "tests")
PROJECT_PACKAGES = ("framework", "strategies", "ablations", "paper_figures")
PYTHON_NAMESPACES = {"framework", "torch", "minari", "api", "optuna", "np", "hydra"}
FILE_SUFFIXES = {"yaml", "csv", "png", "pdf", "jsonl", "json", "pt", "py", "md", "log", "txt"}
FENCE = re.compile(r"^```.*?^```", re.S | re.M)
INLINE = re.compile(r"`([^`\n]+)`")
LINK = re.compile(r"!?\[[^\]]*\]\(([^)\s]+)\)")
DOTTED = re.compile(r"^[a-z_][a-z0-9_]*(\.[a-z_][a-z0-9_]*)+$")
ASSIGNMENT = re.compile(r"^([a-z_][a-z0-9_]*(?:\.[a-z_][a-z0-9_]*)*)=(\S*)$")


def markdown_files() -> list[Path]:
    files = [ROOT / "README.md"]
    for folder in DOC_DIRS:
        files += sorted(p for p in (ROOT / folder).rglob("*.md") if "out" not in p.relative_to(ROOT).parts)
    return files


def fenced_blocks(text: str) -> list[str]:
    return [block for block in FENCE.findall(text) if not block.startswith("```python")]


def readme_commands(text: str) -> list[str]:
    """Every `python -m <project module>` command: code-block lines (continuations joined), inline spans."""
    lines = []
    for block in fenced_blocks(text):
        lines += block.replace("\\\n", " ").splitlines()
    lines += INLINE.findall(FENCE.sub("", text))
    commands = [shlex.split(line, comments=True) for line in lines if line.strip().startswith("python -m ")]
    return [shlex.join(words) for words in commands if words[2].split(".")[0] in PROJECT_PACKAGES]


def has_placeholder(command: str) -> bool:
    return re.search(r"<[^<>]+>", command) is not None


def check_module(module: str, argv: list[str]) -> None:
    """A command of a module with no check of its own: it has a main; its key=value words parse."""
    imported = importlib.import_module(module)
    assert callable(getattr(imported, "main", None)), f"python -m {module} has no main"
    if hasattr(imported, "KEYS"):
        parse_arguments([a for a in argv if "=" in a], imported.KEYS)


def check_framework(argv: list[str]) -> None:
    api.compose_all(expand_sweeps(argv))


def check_bench(argv: list[str]) -> None:
    settings, _ = bench_cli.parse_args(argv)
    device = resolve_device(settings.device)
    for text in settings.algos + ([settings.pair] if settings.pair else []):
        validate(compose(bench_build.row_overrides(settings, bench_settings.parse_algo(text), device)))
    for text in settings.shapes:
        bench_settings.parse_shape(text)


def check_datasets(argv: list[str], tmp_path: Path) -> None:
    assert argv[0] in ("make", "list"), argv
    if argv[0] == "make":
        datasets_make.parse_args(argv[1:])
    else:
        datasets_cli.list_command([*argv[1:], f"data_path={tmp_path}"])


def check_ablations(argv: list[str]) -> None:
    if argv[0] == "show":
        name = Path(argv[1]).name
        study = next(s for s in sorted(study_spec.study_names(), key=len, reverse=True) if name.startswith(f"{s}_"))
        env = name.removeprefix(f"{study}_")
        assert ablations.study_dir(study, [f"env={env}"]) == Path(argv[1]), argv
    else:
        study_spec.build(argv)


def check_script(module: str, argv: list[str], capsys) -> None:
    script = importlib.import_module(module)
    with pytest.raises(SystemExit) as stop:
        script.main([*argv, "--help"])
    assert stop.value.code == 0, f"{module} {argv}"
    usage = capsys.readouterr().out
    for option in (a.split("=", 1)[0] for a in argv if a.startswith("--")):
        assert option in usage, f"{module} has no option {option}"


def check_command(command: str, tmp_path: Path, capsys) -> None:
    words = shlex.split(command)
    module, argv = words[2], words[3:]
    if "--help" in argv:
        with pytest.raises(SystemExit) as stop:
            importlib.import_module(f"{module}.__main__" if module == "framework.bench" else module).main(argv)
        assert stop.value.code == 0, command
    elif module == "framework":
        check_framework(argv)
    elif not argv:  # the command's own usage: the module runs as a script
        assert importlib.util.find_spec(module) is not None, command
    elif module == "framework.bench":
        check_bench(argv)
    elif module == "framework.datasets":
        check_datasets(argv, tmp_path)
    elif module == "ablations":
        check_ablations(argv)
    elif module.startswith("paper_figures."):
        check_script(module, argv, capsys)
    else:
        check_module(module, argv)


_COMPOSED: dict[tuple[str, ...], object] = {}


@pytest.fixture
def composed_once(monkeypatch):
    """The pages' commands share jobs (a study's grid points, a sweep's presets): each job is composed
    and checked once, and every caller gets its own copy."""
    compose = runner.compose

    def once(overrides=()):
        job = tuple(overrides)
        if job not in _COMPOSED:
            _COMPOSED[job] = compose(overrides)
        return copy.deepcopy(_COMPOSED[job])

    monkeypatch.setattr(runner, "compose", once)
    monkeypatch.setattr(api, "compose", once)


def test_readme_commands_compose(tmp_path, capsys, composed_once):
    commands = readme_commands(README.read_text())
    checked = [c for c in commands if not has_placeholder(c)]
    for command in checked:
        check_command(command, tmp_path, capsys)
    modules = {shlex.split(c)[2].split(".")[0] for c in checked}
    assert {"framework", "ablations", "paper_figures"} <= modules
    assert len(checked) >= 25 and len(commands) - len(checked) <= 3, (len(checked), len(commands))


# Commands that stand for what a reader does after something the page sets up: (page, command start): why.
ILLUSTRATIVE = {
    ("framework/EXTENDING.md", "python -m framework strategy=previous"): "the example strategy (tests/test_extending.py runs it)",
    ("framework/EXTENDING.md", "python -m framework extra_losses=[utility_decay]"): "the example loss term (test_extending)",
    ("framework/EXTENDING.md", "python -m framework actor.rule=greedy_labels"): "the example rule (test_extending)",
    ("framework/EXTENDING.md", "python -m framework env=point2d"): "the example env (test_extending)",
    ("framework/bench/README.md", "python -m framework.bench --quick --threads 1 --ensemble 4"): "--bins B: per bin count",
    ("ablations/README.md", "python -m ablations study=my_studies/lr.yaml"): "a study file of the reader's own",
    ("paper_figures/README.md", "python -m ablations study=context_size scale=paper dry_run=true bench=bench.json"):
        "reads the bench.json the command before it makes",
}


def test_every_page_command_composes(tmp_path, capsys, composed_once):
    """Every page of the site besides the README (whose own test counts its commands), each command once."""
    checked, skipped, seen = 0, set(), {" ".join(shlex.split(c)) for c in readme_commands(README.read_text())}
    for page in site_pages()[1:]:
        for command in readme_commands((ROOT / page).read_text()):
            words = " ".join(shlex.split(command))
            if words in seen:
                continue
            seen.add(words)
            why = [key for key in ILLUSTRATIVE if key[0] == page and words.startswith(key[1])]
            if why or has_placeholder(command):
                skipped |= set(why)
                continue
            check_command(command, tmp_path, capsys)
            checked += 1
    assert skipped == set(ILLUSTRATIVE), f"no longer on their pages: {set(ILLUSTRATIVE) - skipped}"
    assert checked >= 40, checked


def test_a_broken_readme_command_is_caught(tmp_path, capsys):
    with pytest.raises(api.ConfigError, match="critic.backbon"):
        check_command("python -m framework algo=dac_ac critic.backbon=torso_heads", tmp_path, capsys)
    with pytest.raises(AssertionError, match="--scael"):
        check_command("python -m paper_figures.fig2_online --scael smoke", tmp_path, capsys)


def heading_slugs(path: Path) -> set[str]:
    """GitHub's anchors for a Markdown file's headings: lower case, punctuation dropped, spaces to '-'."""
    headings = re.findall(r"^#+\s+(.*)$", FENCE.sub("", path.read_text()), re.M)
    return {re.sub(r"[^\w\- ]", "", h.strip().lower()).replace(" ", "-") for h in headings}


def relative_links(path: Path) -> list[str]:
    text = INLINE.sub("", FENCE.sub("", path.read_text()))
    return [t for t in LINK.findall(text) if not re.match(r"^[a-z][a-z0-9+.-]*:", t)]


def test_every_relative_link_resolves():
    broken, checked = [], 0
    for md in markdown_files():
        for target in relative_links(md):
            checked += 1
            file, _, anchor = target.partition("#")
            dest = (md.parent / file).resolve() if file else md
            if not dest.exists():
                broken.append(f"{md.relative_to(ROOT)}: {target} (no such file)")
            elif anchor and dest.suffix == ".md" and anchor not in heading_slugs(dest):
                broken.append(f"{md.relative_to(ROOT)}: {target} (no such heading)")
    assert not broken, "\n".join(broken)
    assert checked >= 30, checked


def test_markdown_links_named_in_code_resolve():
    """Comments and docstrings point at results pages by repository path (`paper_figures/RESULTS.md#...`):
    those resolve too. (A bare file name, such as an output's, is not a repository path.)"""
    pattern = re.compile(r"((?:[\w.-]+/)+[\w.-]+\.md)\b(?:#([\w-]+))?")
    broken = []
    for folder in ("framework", "strategies", "ablations", "paper_figures"):
        for source in [*(ROOT / folder).rglob("*.py"), *(ROOT / folder).rglob("*.yaml")]:
            for file, anchor in pattern.findall(source.read_text()):
                dest = ROOT / file
                if not dest.exists() or (anchor and anchor not in heading_slugs(dest)):
                    broken.append(f"{source.relative_to(ROOT)}: {file}#{anchor}")
    assert not broken, "\n".join(broken)


def config_keys() -> set[str]:
    """Every key of the default config, and every key of a piece's own YAML under its group's name."""
    def flatten(node, prefix=""):
        for key, value in node.items():
            yield f"{prefix}{key}"
            if isinstance(value, dict):
                yield from flatten(value, f"{prefix}{key}.")

    keys = set(flatten(OmegaConf.to_container(api.compose([]), resolve=False)))
    for group in ("env", "strategy"):
        for option in (CONF_DIR / group).glob("*.yaml"):
            keys |= {f"{group}.{key}" for key in (OmegaConf.load(option) or {})}
    return keys


def named_keys(text: str) -> list[tuple[str, str | None]]:
    """(key, value or None) for every inline code span of a Markdown text that names a config key."""
    found = []
    for span in INLINE.findall(FENCE.sub("", text)):
        assignment = ASSIGNMENT.match(span)
        key, value = (assignment.group(1), assignment.group(2)) if assignment else (span, None)
        if not (assignment or DOTTED.match(span)):
            continue
        if key.split(".")[0] in PYTHON_NAMESPACES or key.rsplit(".", 1)[-1] in FILE_SUFFIXES:
            continue
        found.append((key, value))
    return found


def missing_keys(named: list[tuple[str, str | None]]) -> list[str]:
    keys, missing = config_keys(), []
    for key, value in named:
        if key in GROUPS and value and not has_placeholder(value):
            if value not in group_options(key):
                missing.append(f"{key}={value}")
        elif key not in keys:
            missing.append(key)
    return missing


def test_readme_keys_exist():
    named = named_keys(README.read_text())
    assert not missing_keys(named), f"README names keys the config lacks: {missing_keys(named)}"
    assert len(named) >= 40, len(named)


def test_a_misspelt_readme_key_is_caught():
    named = named_keys("`critic.backbone` and `critic.backbon`, `strategy=knn` and `strategy=knnn`, `config.yaml`")
    assert missing_keys(named) == ["critic.backbon", "strategy=knnn"]


def layout_block() -> str:
    text = README.read_text()
    section = text.split("## Layout", 1)[1].split("\n## ", 1)[0]
    return FENCE.findall(section)[0]


def test_layout_names_every_module_and_nothing_else():
    block = layout_block()
    entries = {p.name + ("/" if p.is_dir() else "") for p in (ROOT / "framework").iterdir()
               if p.name not in ("__init__.py", "__pycache__") and (p.is_dir() or p.suffix == ".py")}
    missing = sorted(e for e in entries if not re.search(rf"(^|\s|\(){re.escape(e)}", block, re.M))
    assert not missing, f"README's Layout omits {missing}"
    listed = re.findall(r"^  (\S+)", block, re.M)
    stale = [name for name in listed if not (ROOT / "framework" / name.rstrip("/")).exists()]
    assert not stale, f"README's Layout names modules that are gone: {stale}"
    for top in DOC_DIRS:
        assert re.search(rf"^{top}/", block, re.M), top


def test_no_two_test_files_share_a_name():
    # tests/ has no packages, so pytest imports each test file by its basename: two files of one name break a
    # whole-suite run at collection, which `make test`'s two processes can each miss (the pair split between them)
    names = [p.name for p in (ROOT / "tests").rglob("test_*.py")]
    assert not {n for n in names if names.count(n) > 1}

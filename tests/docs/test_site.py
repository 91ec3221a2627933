"""The documentation site builds with warnings as errors, offline, with search and every public name documented.

One strict build (MkDocs in this process) serves the checks; copies of the site's sources with one
reference broken show that the strict build fails on it.
"""
from __future__ import annotations

import re
import shutil
from pathlib import Path

import griffe
import pytest
from mkdocs.commands.build import build
from mkdocs.config import load_config
from mkdocs.exceptions import Abort

from docs.hooks import ROOT, linked_files, site_pages

CONFIG = ROOT / "docs" / "mkdocs.yml"
REMOTE_LOAD = re.compile(r"""<(?:script|img|iframe)[^>]*\ssrc=["']https?:|<link[^>]*\shref=["']https?:""", re.I)


def build_site(config_file: Path, site_dir: Path) -> None:
    build(load_config(config_file=str(config_file), site_dir=str(site_dir), strict=True))


@pytest.fixture(scope="module")
def site(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("site")
    build_site(CONFIG, out)
    return out


def html_name(page: str) -> str:
    path = Path(page)
    return (path.with_name("index.html") if path.stem == "README" else path.with_suffix(".html")).as_posix()


def test_every_page_is_built_with_what_it_links(site):
    for page in site_pages():
        assert (site / html_name(page)).is_file(), page
    for image in linked_files(ROOT / "paper_figures" / "RESULTS.md"):
        assert (site / image.relative_to(ROOT)).is_file(), image
    home = (site / "index.html").read_text()
    assert 'href="framework/EXTENDING.html"' in home and "Coordinating action dimensions" in home


def test_nothing_is_fetched_from_elsewhere(site):
    """No script, style sheet, font or image from the network, at build or view time."""
    for page in site.rglob("*.html"):
        text = page.read_text()
        assert not REMOTE_LOAD.search(text), (page, REMOTE_LOAD.search(text).group(0))
        assert 'class="mermaid"' not in text, page  # Material would load mermaid from a CDN
    for sheet in site.rglob("*.css"):
        assert not re.search(r"@import|url\(\s*['\"]?https?:", sheet.read_text()), sheet


def test_search_works_from_the_files(site):
    """The offline plugin's index is a script the pages load from file://; it knows the reference's keys."""
    index = (site / "search" / "search_index.js").read_text()
    assert index.startswith("var __index = ") and "gumbel_q_scale" in index and "torso_heads" in index
    home = (site / "index.html").read_text()
    assert 'src="docs/assets/iframe-worker-shim.js"' in home


def test_the_api_pages_cross_link(site):
    interfaces = (site / "docs" / "reference" / "interfaces.html").read_text()
    assert 'href="#framework.interfaces.UpdateContext"' in interfaces  # LossTerm.__call__'s annotation
    api = (site / "docs" / "reference" / "api.html").read_text()
    assert 'id="framework.api.ensure_run"' in api and 'href="#framework.api.EvalEvent"' in api


def copy_sources(to: Path) -> Path:
    """The site's sources (docs/ without the built site, the pages and what they link) under `to`."""
    shutil.copytree(ROOT / "docs", to / "docs", ignore=shutil.ignore_patterns("site", "__pycache__"))
    for page in site_pages():
        for file in [ROOT / page, *linked_files(ROOT / page)]:
            (to / file.relative_to(ROOT)).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy(file, to / file.relative_to(ROOT))
    return to / "docs" / "mkdocs.yml"


# (page, text, its broken version, what the build's warning names): a link, a heading anchor, a cross-reference.
BREAKAGES = [
    ("README.md", "(framework/EXTENDING.md)", "(framework/EXTENDING_.md)", "EXTENDING_.md"),
    ("README.md", "(paper_figures/RESULTS.md#which-head-width-for-torso_heads)",
     "(paper_figures/RESULTS.md#which-head-width)", "which-head-width"),
    ("docs/reference/api.md", "::: framework.api", "[run][framework.api.runn]\n\n::: framework.api", "framework.api.runn"),
]


def test_a_broken_reference_fails_the_strict_build(tmp_path, caplog):
    """One build of a copy with each kind of breakage, and a page left out of the navigation: each is a warning."""
    config = copy_sources(tmp_path / "src")
    for page, old, new, _ in BREAKAGES:
        text = (tmp_path / "src" / page).read_text()
        assert old in text
        (tmp_path / "src" / page).write_text(text.replace(old, new, 1))
    (tmp_path / "src" / "framework" / "NOTES.md").write_text("# Notes\n")
    with pytest.raises(Abort, match="strict mode"):
        build_site(config, tmp_path / "site")
    warnings = [r.getMessage() for r in caplog.records if r.levelname == "WARNING"]
    for name in [*(b[3] for b in BREAKAGES), "NOTES.md"]:
        assert any(name in w for w in warnings), (name, warnings)


def attribute_names(module) -> set[str]:
    """The names a module's docstring describes in its Attributes section (constants, type aliases)."""
    return {item.name for section in module.docstring.parsed if section.kind.value == "attributes"
            for item in section.value}


def undocumented() -> list[str]:
    """framework.api's public names and framework.interfaces' public classes and their members with no docstring."""
    loader = griffe.GriffeLoader(search_paths=[str(ROOT)], docstring_parser="google")
    framework = loader.load("framework")
    loader.load("strategies")
    loader.resolve_aliases(external=False)
    api, interfaces = framework["api"], framework["interfaces"]
    missing = [f"framework.api.{name}" for name in api.exports
               if not api[name].final_target.docstring and name not in attribute_names(api)]
    for cls in interfaces.classes.values():
        missing += [m.path for m in [cls, *cls.members.values()] if not m.name.startswith("_") and not m.docstring]
    return missing


def test_every_public_name_is_documented():
    assert not undocumented(), f"public names without a docstring: {undocumented()}"

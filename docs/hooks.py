"""MkDocs hooks: the site's pages are the repository's own Markdown files, served from where they live.

Every page keeps its repository path in the site (README.md is the home page, framework/EXTENDING.md
is framework/EXTENDING.html), so a relative link means the same on disk and in the site. The files
a page links to that are not pages (the gallery's images, a measured CSV, a module) come along as
they are. docs/reference/config.md is generated from the code (docs/config_reference.py).
"""
from __future__ import annotations

import re
import sys
from pathlib import Path

from mkdocs.structure.files import File, Files

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))  # the pieces the reference reads are this checkout's

from docs import config_reference  # noqa: E402  (after the path above)

PAGE_DIRS = ("framework", "strategies", "ablations", "paper_figures", "docs")
ASSETS = ("docs/assets",)  # served as they are: the search's shim (mkdocs.yml, extra.polyfills)
SKIPPED_DIRS = {"out", "site", "__pycache__"}  # figure outputs and the built site hold no pages
GENERATED = {"docs/reference/config.md": config_reference.generate}
FENCE = re.compile(r"^```.*?^```", re.S | re.M)
INLINE = re.compile(r"`([^`\n]+)`")
LINK = re.compile(r"!?\[[^\]]*\]\(([^)\s]+)\)")
SCHEME = re.compile(r"^[a-z][a-z0-9+.-]*:")


def site_pages(root: Path = ROOT) -> list[str]:
    """Every Markdown page of the project, as a path relative to `root`: README.md first."""
    pages = [Path("README.md")]
    for folder in PAGE_DIRS:
        pages += sorted(p.relative_to(root) for p in (root / folder).rglob("*.md")
                        if not SKIPPED_DIRS & set(p.relative_to(root).parts))
    return [p.as_posix() for p in pages]


def linked_files(page: Path) -> list[Path]:
    """The files other than pages that a page links to (outside code), where they exist."""
    text = INLINE.sub("", FENCE.sub("", page.read_text()))
    targets = [t.partition("#")[0] for t in LINK.findall(text) if not SCHEME.match(t)]
    found = [(page.parent / t).resolve() for t in targets if t and not t.endswith(".md")]
    return [f for f in found if f.is_file()]


def on_files(files: Files, config) -> Files:
    docs_dir = Path(config.docs_dir).resolve()
    for f in list(files):  # docs_dir's own pages come back below under their repository paths
        if Path(f.abs_src_path).resolve().is_relative_to(docs_dir):
            files.remove(f)
    root = Path(config.config_file_path).resolve().parent.parent
    site = dict(dest_dir=config.site_dir, use_directory_urls=config.use_directory_urls)
    assets = set()
    for page in site_pages(root):
        if page in GENERATED:
            files.append(File.generated(config, page, content=GENERATED[page]()))
        else:
            files.append(File(page, src_dir=str(root), **site))
        assets |= {f.relative_to(root).as_posix() for f in linked_files(root / page)}
    assets |= {p.relative_to(root).as_posix() for folder in ASSETS for p in (root / folder).iterdir()}
    for asset in sorted(assets):
        files.append(File(asset, src_dir=str(root), **site))
    return files

"""The repository is self-contained: no file points at a path outside it (a clone or a wheel
has nothing beside it), and the design notes it cites are its own (docs/design.md)."""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
# the notes and the paper that lived beside the repository, by any spelling of their path
OUTSIDE = re.compile(r"\.\./shared|\bshared/(?:paper|DESIGN)|\bDESIGN\.md|\bREFERENCES\.md")


def _tracked() -> list[Path]:
    try:
        out = subprocess.run(
            ["git", "-C", str(ROOT), "ls-files"], capture_output=True, text=True, check=True
        ).stdout.split()
    except (OSError, subprocess.CalledProcessError):
        pytest.skip("not a git checkout (an sdist or a copy): nothing to list")
    return [ROOT / f for f in out]


def test_no_tracked_text_file_names_a_path_outside_the_repository():
    found = []
    for path in _tracked():
        try:
            text = path.read_text(encoding="utf-8")
        except (UnicodeDecodeError, FileNotFoundError, IsADirectoryError):
            continue  # binary (npz, png) or removed in the working tree
        for i, line in enumerate(text.splitlines(), 1):
            if OUTSIDE.search(line) and path.name != "test_self_contained.py":
                found.append(f"{path.relative_to(ROOT)}:{i}: {line.strip()}")
    assert found == []


def test_every_design_note_section_cited_exists():
    """A citation 'docs/design.md "Title"' names a heading of docs/design.md."""
    headings = {
        ln[3:].strip()
        for ln in (ROOT / "docs" / "design.md").read_text().splitlines()
        if ln.startswith("## ")
    }
    cited = set()
    for path in _tracked():
        if path.suffix not in (".py", ".md", ".xml", ".toml") or path.name == Path(__file__).name:
            continue  # (this file's docstring shows the citation's form)
        text = path.read_text(encoding="utf-8")
        cited |= {
            " ".join(c.split())  # a citation may wrap across lines
            for c in re.findall(r'docs/design\.md,?\s+"([^"]+)"', text)
        }
    assert cited, "no citation found: the pattern is stale"
    assert cited - headings == set()


def test_the_readme_is_a_newcomers_page():
    """The README gets a newcomer started; the reference is in docs/ (docs/index.md)."""
    n = len((ROOT / "README.md").read_text(encoding="utf-8").splitlines())
    assert n <= 250, f"README.md has {n} lines: move the reference into docs/"


_FENCE = re.compile(r"^```.*?^```", re.M | re.S)
_INLINE_CODE = re.compile(r"`[^`\n]*`")
_LINK = re.compile(r"\]\(([^)\s]+)(?:\s+\"[^\"]*\")?\)")


def _relative_links(text: str) -> list[str]:
    """The targets of a Markdown page's links and images, code left out, that are paths in
    the repository (not URLs or in-page anchors), without their #anchor."""
    text = _INLINE_CODE.sub("", _FENCE.sub("", text))
    return [
        t.split("#", 1)[0]
        for t in _LINK.findall(text)
        if not re.match(r"[a-z][a-z0-9+.-]*:", t) and not t.startswith("#")
    ]


def test_link_finder_sees_links_and_images_and_skips_code_and_urls():
    page = '[a](docs/a.md) ![f](../f.png "t") [u](https://x.org) [s](#top) `[c](no.md)`\n'
    page += "```\n[d](fenced.md)\n```\n[b](b.md#sec)\n"
    assert _relative_links(page) == ["docs/a.md", "../f.png", "b.md"]


@pytest.mark.parametrize(
    "page", ["README.md"] + sorted(f"docs/{p.name}" for p in (ROOT / "docs").glob("*.md"))
)
def test_every_relative_link_points_to_an_existing_file(page):
    path = ROOT / page
    links = _relative_links(path.read_text(encoding="utf-8"))
    # the gallery's pages exist only in a built site (sphinx-gallery writes docs/auto_examples/
    # from examples/, docs/conf.py): its index stands for examples/GALLERY_HEADER.rst
    generated = {"auto_examples/index.rst": ROOT / "examples" / "GALLERY_HEADER.rst"}
    missing = [
        t
        for t in links
        if not (path.parent / t).exists()
        and not (page.startswith("docs/") and t in generated and generated[t].exists())
    ]
    assert missing == [], f"{page}: links to missing files"


def test_every_docs_page_is_listed_in_the_index_and_the_readme():
    pages = {p.name for p in (ROOT / "docs").glob("*.md")} - {"index.md"}
    index = set(_relative_links((ROOT / "docs" / "index.md").read_text(encoding="utf-8")))
    readme = set(_relative_links((ROOT / "README.md").read_text(encoding="utf-8")))
    assert pages - index == set()
    assert {f"docs/{p}" for p in pages | {"index.md"}} - readme == set()

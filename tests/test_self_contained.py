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

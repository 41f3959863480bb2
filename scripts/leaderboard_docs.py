#!/usr/bin/env python
"""Publish a ``wmr evaluate`` run of the built-in controllers as the reference leaderboard.

    wmr evaluate --out results/evaluate          # the full suite, every built-in controller
    python scripts/leaderboard_docs.py results/evaluate

Copies the run's leaderboard.md, leaderboard.csv, leaderboard.json, overview.csv, tasks.md and
its overview and best/worst path figures into docs/leaderboard/, and splices leaderboard.md
and tasks.md into docs/evaluate.md between their markers. tests/test_evaluate.py checks that
the page shows exactly the committed files, and that they are of the suite's version.
"""

from __future__ import annotations

import shutil
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
FILES = ("leaderboard.md", "leaderboard.csv", "leaderboard.json", "overview.csv", "tasks.md")
FIGURES = ("overview.png", "path-best.png", "path-worst.png")
#: marker name -> the file spliced between ``<!-- NAME: begin -->`` and ``<!-- NAME: end -->``
BLOCKS = {"leaderboard": "leaderboard.md", "tasks": "tasks.md"}


def splice(page: str, name: str, text: str) -> str:
    begin, end = f"<!-- {name}: begin -->\n", f"<!-- {name}: end -->"
    i, j = page.index(begin) + len(begin), page.index(end)
    return page[:i] + text + page[j:]


def main(argv: list[str]) -> int:
    if len(argv) != 1:
        print(__doc__, file=sys.stderr)
        return 2
    run = Path(argv[0])
    dest = DOCS / "leaderboard"
    dest.mkdir(exist_ok=True)
    for name in FILES:
        shutil.copyfile(run / name, dest / name)
    for name in FIGURES:
        if (run / "figures" / name).exists():
            shutil.copyfile(run / "figures" / name, dest / name)
    page = (DOCS / "evaluate.md").read_text(encoding="utf-8")
    for marker, name in BLOCKS.items():
        page = splice(page, marker, (dest / name).read_text(encoding="utf-8"))
    (DOCS / "evaluate.md").write_text(page, encoding="utf-8")
    print(f"docs/leaderboard/ and docs/evaluate.md updated from {run}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))

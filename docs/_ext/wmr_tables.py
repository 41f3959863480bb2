"""Tables of measured numbers, rendered from their committed sources (no Sphinx here, so the
tests import it too): :func:`bench_markdown` renders a ``wmr bench --json`` file."""

from __future__ import annotations

import json
from pathlib import Path

DATA = Path(__file__).resolve().parents[1] / "data"


def number(value) -> str:
    """A measured value as the tables print it: 4 significant digits, thousands separated."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return str(value)
    if isinstance(value, int):
        return f"{value:,}"
    if value != 0 and (abs(value) >= 1e7 or abs(value) < 1e-3):
        return f"{value:.4g}"
    return f"{value:,.4g}" if abs(value) < 1e4 else f"{value:,.0f}"


def _flat(results: dict, prefix: str = ""):
    for key, value in results.items():
        if isinstance(value, dict):
            yield from _flat(value, f"{prefix}{key}.")
        else:
            yield f"{prefix}{key}", value


def bench_markdown(results: dict) -> str:
    """``wmr bench --json`` output as Markdown: the machine and date, then every result."""
    machine = results.get("machine", {})
    lines = [
        "| machine | |",
        "|---|---|",
        *(f"| {k} | {v} |" for k, v in machine.items()),
        "",
        "| result (`wmr bench --json` key) | measured |",
        "|---|---|",
    ]
    for key, value in _flat({k: v for k, v in results.items() if k != "machine"}):
        shown = number(value) if not isinstance(value, list) else ", ".join(map(str, value))
        lines.append(f"| `{key}` | {shown.replace('|', '/')} |")
    return "\n".join(lines) + "\n"


def load(name: str) -> dict:
    return json.loads((DATA / name).read_text(encoding="utf-8"))

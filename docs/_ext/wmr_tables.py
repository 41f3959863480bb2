"""Tables of measured numbers, rendered from their committed sources (no Sphinx here, so the
tests import it too): :func:`bench_markdown` renders a ``wmr bench --json`` file."""

from __future__ import annotations

import json
import re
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


#: the keys of a file's header (what produced it), not results
HEADER = ("machine", "command")


def bench_markdown(results: dict) -> str:
    """``wmr bench --json`` output as Markdown: the machine and date, then every result."""
    machine = results.get("machine", {})
    lines = [
        "| machine | |",
        "|---|---|",
        *(f"| {k} | {v} |" for k, v in machine.items()),
        *([f"| command | `{results['command']}` |"] if "command" in results else []),
        "",
        "| result (`wmr bench --json` key) | measured |",
        "|---|---|",
    ]
    for key, value in _flat({k: v for k, v in results.items() if k not in HEADER}):
        shown = number(value) if not isinstance(value, list) else ", ".join(map(str, value))
        lines.append(f"| `{key}` | {shown.replace('|', '/')} |")
    return "\n".join(lines) + "\n"


def load(name: str) -> dict:
    return json.loads((DATA / name).read_text(encoding="utf-8"))


# -- one number in the text: ``{wmr-num}`SOURCE:key.path|SPEC``` ------------------------------
# SOURCE is a file docs/data/SOURCE.json, key.path its keys joined by dots, SPEC (optional) a
# format spec for Python's format(), after an optional ``*FACTOR `` that scales the value
# (``*1000 .2g`` prints metres as millimetres). Without SPEC the value prints as the tables do.


def lookup(ref: str):
    """The value ``SOURCE:key.path`` names (KeyError, one line, if it names none)."""
    source, sep, path = ref.partition(":")
    if not sep or not path:
        raise KeyError(f"{ref!r}: not SOURCE:key.path")
    try:
        value = load(f"{source}.json")
    except FileNotFoundError:
        raise KeyError(f"{ref!r}: no docs/data/{source}.json") from None
    for part in path.split("."):
        if not isinstance(value, dict) or part not in value:
            raise KeyError(f"{ref!r}: docs/data/{source}.json has no {part!r} there")
        value = value[part]
    return value


def number_text(text: str) -> str:
    """The role's text ``SOURCE:key.path|SPEC`` as the page shows it."""
    ref, _, spec = text.partition("|")
    value = lookup(ref.strip())
    spec = spec.strip()
    if spec.startswith("*"):
        factor, _, spec = spec[1:].partition(" ")
        value = value * float(factor)
    if not spec:
        return number(value)
    # an exponent as the pages write it: 7.8e4, 8.84e-5 (not Python's 7.8e+04, 8.84e-05)
    return re.sub(r"e([+-])0*(\d)", lambda m: "e" + m[1].strip("+") + m[2], format(value, spec))


def numbers_in(text: str) -> list[str]:
    """The ``{wmr-num}`...``` references of a page's Markdown."""
    return re.findall(r"\{wmr-num\}`([^`]+)`", text)


# -- the reproduction's tables: ``{wmr-reproduce} metrics`` and ``{wmr-reproduce} plants`` ---

#: (column header, metrics.json key) of the paper page's table
REPRODUCE_COLUMNS = (
    ("rms e'_v [m/s]", "rms_de_v"),
    ("rms e'_w [rad/s]", "rms_de_w"),
    ("final abs e'_v [m/s]", "final_abs_de_v"),
    ("final abs e'_w [rad/s]", "final_abs_de_w"),
    ("max abs tau_r [N m]", "max_abs_tau_r"),
    ("rms DOB error v [N]", "rms_dob_error_v"),
    ("final pos error [m]", "final_pos_error"),
)
#: (column header, plant_difference key)
PLANTS_COLUMNS = (
    ("max abs dv [m/s]", "max_abs_dv"),
    ("max abs domega [rad/s]", "max_abs_domega"),
    ("max pos diff [m]", "max_pos_diff"),
)


def _status(run: dict) -> str:
    return f"diverged at t = {number(run['diverged_at'])} s: {run['cause']}"


def reproduce_markdown(data: dict, table: str) -> str:
    """A table of docs/data/reproduce.json: ``metrics`` (every run's metrics, as
    ``wmr reproduce``'s metrics.json has them) or ``plants`` (each preset's largest difference
    between the plants, :func:`wmr.analysis.compare.plant_difference` of its two traces)."""
    runs = data["runs"]
    if table == "metrics":
        head = ["run", "plant", *(h for h, _ in REPRODUCE_COLUMNS)]
        rows = []
        for preset, plants in runs.items():
            for plant, run in plants.items():
                cells = [number(run[k]) if k in run else "" for _, k in REPRODUCE_COLUMNS]
                if run["status"] != "completed":
                    cells[0] = f"{_status(run)} (up to then: {cells[0]})"
                rows.append([preset, plant, *cells])
    elif table == "plants":
        head = ["preset", *(h for h, _ in PLANTS_COLUMNS), "rms e'_v ideal / MuJoCo [m/s]"]
        rows = []
        for preset, plants in runs.items():
            diff = data["plants"].get(preset)
            rms = " / ".join(number(plants[p]["rms_de_v"]) for p in ("ideal", "mujoco"))
            if diff is None:
                bad = next(r for r in plants.values() if r["status"] != "completed")
                rows.append([preset, f"{bad['plant']}: {_status(bad)}", "", "", ""])
            else:
                rows.append([preset, *(number(diff[k]) for _, k in PLANTS_COLUMNS), rms])
    else:
        raise KeyError(f"{table!r}: not metrics or plants")
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(lines) + "\n"

"""The measured tables of the documentation are rendered from their committed sources
(docs/_ext/wmr_tables.py, docs/data/*.json) and no page pastes a measured rate by hand."""

from __future__ import annotations

import importlib.util
import json
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
_spec = importlib.util.spec_from_file_location(
    "wmr_tables", ROOT / "docs" / "_ext" / "wmr_tables.py"
)
tables = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(tables)

BENCH = json.loads((ROOT / "docs" / "data" / "bench.json").read_text(encoding="utf-8"))


def test_the_bench_json_names_its_machine_and_date():
    machine = BENCH["machine"]
    assert re.fullmatch(r"\d{4}-\d{2}-\d{2}", machine["date"])
    assert {"cpu", "cores", "python", "numpy", "mujoco"} <= set(machine)


def test_the_bench_table_shows_every_result_of_the_json_and_nothing_else():
    text = tables.bench_markdown(BENCH)
    rows = re.findall(r"^\| `([^`]+)` \| (.*) \|$", text, re.M)
    flat = dict(tables._flat({k: v for k, v in BENCH.items() if k not in tables.HEADER}))
    assert [k for k, _ in rows] == list(flat)
    for key, shown in rows:
        value = flat[key]
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            assert shown == tables.number(value)
            # the shown figure is the value to its 4 significant digits
            assert abs(float(shown.replace(",", "")) - value) <= 5e-4 * abs(value) + 1e-12


def test_numbers_print_to_four_significant_digits():
    assert tables.number(301234.4) == "301,234"
    assert tables.number(0.54412) == "0.5441"
    assert tables.number(1.3246e7) == "1.325e+07"
    assert tables.number(2048) == "2,048"


# a number followed by a unit of speed or time: what a pasted measurement looks like
_MEASURED = re.compile(
    r"\d[\d,.]*\s*(?:steps/s|runs/s|frames/s|fps|us\b|ms\b|s wall|run-steps/s|x raw)"
)


def test_the_performance_page_pastes_no_measured_number():
    text = (ROOT / "docs" / "performance.md").read_text(encoding="utf-8")
    assert _MEASURED.findall(text) == []

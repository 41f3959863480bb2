"""The generated scenario file reference (wmr.scenario.reference, docs/scenario-reference.md)
against the parser: every key the parser accepts is in the reference and every key in the
reference is accepted; each documented default is what the parser fills in; each documented
range is what the parser enforces. The parser is asked (its "unknown key; valid keys: ..."
error), not its key tables read."""

from __future__ import annotations

import copy
import re
import tomllib

import pytest

from wmr.errors import ConfigError
from wmr.scenario import reference as R
from wmr.scenario import toml as T

TABLES = R.tables()
PROBE = "no_such_key"
BASE = {"controller": {"kp": 1.0, "kd": 1.0}}
CSV = {}  # the path file of the csv reference's tables (_base), written once per session


@pytest.fixture(autouse=True)
def _csv_path(tmp_path_factory):
    if "file" not in CSV:
        path = tmp_path_factory.mktemp("csv") / "path.csv"
        path.write_text("x,y\n" + "".join(f"{x},{0.1 * x * x}\n" for x in range(8)))
        CSV["file"] = str(path)


def _base(table: R.Table) -> dict:
    data = copy.deepcopy(BASE)
    if table.mode:
        data["mode"] = table.mode
    if table.path == "reference" and table.kind:
        data["reference"] = {"kind": table.kind}
        if table.kind == "csv":  # a csv reference needs its file (its empty default: none)
            data["reference"]["file"] = CSV["file"]
    return data


def _at(data: dict, table: R.Table, entry: dict) -> dict:
    """``data`` with ``entry``'s keys in ``table`` (one entry of an array of tables)."""
    if table.path == "":
        data.update(entry)
        return data
    *parents, last = table.path.split(".")
    node = data
    for p in parents:
        node = node.setdefault(p, {})
    if table.path in R.ARRAYS:
        item = {"kind": table.kind} if table.kind else {}
        node[last] = [{**item, **entry}]
    else:
        node[last] = {**node.get(last, {}), **entry}
    return data


def _data(table: R.Table, entry: dict) -> dict:
    """A scenario file with ``entry`` in ``table``, beside the keys the table requires (the
    reference's "required") and, for a table of its own, the table itself."""
    required = {  # (the csv reference's file is set by _base)
        k.name: R._REQUIRED_PROBE[k.name]
        for k in table.keys
        if k.default == "required" and k.name != "file"
    }
    return _at(_base(table), table, {**required, **entry})


def _accepted(table: R.Table) -> set[str]:
    """The keys the parser accepts in ``table``, from its own error for an unknown one."""
    with pytest.raises(ConfigError) as exc:
        T.from_dict(_data(table, {PROBE: 1}))
    msg = str(exc.value)
    assert PROBE in msg and "valid keys: " in msg, msg
    listed = msg.split("valid keys: ", 1)[1].split(" (of kind", 1)[0]
    return {k.strip() for k in listed.split(",")}


@pytest.mark.parametrize("table", TABLES, ids=[t.title for t in TABLES])
def test_every_key_the_parser_accepts_is_in_the_reference_and_no_other(table):
    documented = {k.name for k in table.keys}
    # a table's sub-tables are sections of their own; a kind is the section's own title
    subtables = {
        t.path.split(".")[-1]
        for t in TABLES
        if t.path.count(".") == table.path.count(".") + (1 if table.path else 0)
        and t.path.startswith(table.path)
        and t.path != table.path
    }
    if table.path == "reference" and table.kind:
        documented.add("kind")
    assert _accepted(table) == documented | subtables


def test_every_table_of_the_parser_has_a_section():
    tops = {t.path.split(".")[0] for t in TABLES if t.path}
    scalars = {k.name for k in TABLES[0].keys}
    assert set(T._TOP_KEYS) == tops | scalars
    assert _accepted(TABLES[0]) == tops | scalars


def _value(text: str):
    return tomllib.loads(f"x = {text.strip('`')}")["x"]


DEFAULTS = [
    (t, k) for t in TABLES for k in t.keys if t.path not in R.ARRAYS and k.default.startswith("`")
]


@pytest.mark.parametrize("table,key", DEFAULTS, ids=[f"{t.title}:{k.name}" for t, k in DEFAULTS])
def test_each_documented_default_is_what_the_parser_fills_in(table, key):
    without = T.from_dict(_data(table, {}))
    with_default = T.from_dict(_data(table, {key.name: _value(key.default)}))
    assert with_default == without


_OUTSIDE = {"> 0": 0.0, ">= 0": -1.0, "finite": float("inf")}
RANGES = [(t, k) for t in TABLES for k in t.keys if k.valid]


@pytest.mark.parametrize("table,key", RANGES, ids=[f"{t.title}:{k.name}" for t, k in RANGES])
def test_each_documented_range_is_enforced_naming_the_field(table, key):
    if key.valid.startswith("one of"):
        bad = "no-such-choice"
    else:
        bound = re.search(r"(> 0|>= 0|finite)", key.valid).group(1)
        bad = _OUTSIDE[bound]
        default = _value(key.default) if key.default.startswith("`") else None
        if isinstance(default, list):  # a point or a per-channel pair: its first entry
            bad = [bad, *default[1:]]
    data = _data(table, {key.name: bad})
    with pytest.raises(ConfigError) as exc:
        T.from_dict(data)
    # an array's entry: disturbance[0].amplitude; [[event]] and [[arena.obstacle]] entries are
    # named without their index today (event.time)
    index = r"(\[0\])?" if table.path in R.ARRAYS else ""
    field = rf"{re.escape(table.path)}{index}\.{key.name}" if table.path else key.name
    assert re.match(rf"{field}(\[0\])?:", str(exc.value)), str(exc.value)


def test_the_reference_page_includes_every_table():
    text = R.markdown()
    assert [ln[3:] for ln in text.splitlines() if ln.startswith("## ")] == [t.title for t in TABLES]

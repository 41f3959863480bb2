"""The scenario file reference, generated: every key of every table with its type, unit,
default and valid range, from the one place each is defined.

* the keys: the parser's key tables (:mod:`wmr.scenario.toml`,
  :func:`wmr.scenario.references.make_trajectory`, :func:`wmr.scenario.disturbances.from_dict`),
  which are themselves the dataclasses' fields;
* the type and default: the dataclass field (top-level keys: what :func:`wmr.scenario.from_dict`
  fills in for a key left out);
* the valid range: recorded from the validators (:mod:`wmr._validate`) that the dataclass calls
  on its defaults, so it is the check itself, not a description of it;
* the description and unit: the class docstring's ``Attributes:`` entry (units in brackets).

:func:`markdown` renders it (docs/scenario-reference.md includes it when the documentation is
built); tests/test_scenario_reference.py checks it against what the parser accepts.
"""

from __future__ import annotations

import dataclasses
import inspect
import re
from contextlib import contextmanager
from dataclasses import dataclass, fields

from wmr import _validate as V
from wmr.actuators import ActuatorSpec
from wmr.model import ArenaSpec, FrictionPatch, Incline, Obstacle, RobotSpec
from wmr.scenario import disturbances as D
from wmr.scenario import params as P
from wmr.scenario import toml as T
from wmr.scenario import types as S
from wmr.scenario.references import TRAJECTORY_KINDS, VelocityReference
from wmr.scenario.sensors import SensorSpec

#: Values given to a field with no default so that its class can be built and its checks seen.
_REQUIRED_PROBE = {
    "time": 1.0,
    "mass": 1.0,
    "x": 0.0,
    "y": 0.0,
    "x0": 0.0,
    "x1": 1.0,
    "y0": 0.0,
    "y1": 1.0,
    "kp": 1.0,
    "kd": 1.0,
    "channel": "v",
    "amplitude": 0.1,
    "slope": 0.1,
    "rms": 0.1,
    "frequency_hz": 1.0,
}


@dataclass(frozen=True)
class Key:
    """One key of a scenario table: ``name``, its ``type`` and ``default`` as written in
    TOML, its ``valid`` range (the check), and its ``description`` (with the unit)."""

    name: str
    type: str
    default: str
    valid: str
    description: str


@dataclass(frozen=True)
class Table:
    """A TOML table (``[robot]``, ``[[disturbance]]`` of one kind, ...) and its keys."""

    title: str
    note: str
    keys: tuple[Key, ...]
    path: str = ""  # its TOML path: "" (the top level), "reference", "arena.incline", ...
    mode: str = ""  # the scenario mode it belongs to ("": both)
    kind: str = ""  # the kind = ... it is for ("": none)


# --- what the validators check, recorded -------------------------------------------------


@contextmanager
def _recording(calls: dict):
    """Wrap the validators so that each records ``{field: check}`` by the field's last name."""
    originals = {n: getattr(V, n) for n in ("finite", "positive", "nonnegative", "choice", "pair")}
    kind = P._kind

    def leaf(name: str) -> str:
        return re.sub(r"\[\d+\]$", "", name).rsplit(".", 1)[-1]

    def wrap(n, fn):
        def check(name, *args):
            calls.setdefault(leaf(name), []).append((n, args[1:]))
            return fn(name, *args)

        return check

    def kind_check(field, value, builtins):
        calls.setdefault(leaf(field), []).append(("kind", (builtins,)))
        return kind(field, value, builtins)

    try:
        for n, fn in originals.items():
            setattr(V, n, wrap(n, fn))
        P._kind = kind_check
        yield
    finally:
        for n, fn in originals.items():
            setattr(V, n, fn)
        P._kind = kind


def _valid(checks: list) -> str:
    """The range of the strongest check recorded for a field."""
    names = [c for c, _ in checks]
    pair = "pair" in names
    for c, args in checks:
        if c == "choice":
            return "one of " + ", ".join(f'`"{x}"`' for x in args[0])
        if c == "kind":
            return (
                "one of "
                + ", ".join(f'`"{x}"`' for x in args[0])
                + ', or a plug-in `"package.module:ClassName"`'
            )
    for c, text in (("positive", "> 0"), ("nonnegative", ">= 0"), ("finite", "finite")):
        if c in names:
            return f"[v, omega], each {text}; one number for both" if pair else text
    return ""


# --- descriptions from the docstrings ----------------------------------------------------


def _attributes(cls) -> dict[str, str]:
    """``{name: description}`` of a Google-style ``Attributes:`` section (``a, b: text``
    documents both); the class summary for a dataclass whose fields it describes inline."""
    doc = inspect.getdoc(cls) or ""
    out: dict[str, str] = {}
    lines = doc.splitlines()
    try:
        start = next(i for i, ln in enumerate(lines) if ln.strip() == "Attributes:")
    except StopIteration:
        return out
    current: list[str] = []
    for ln in lines[start + 1 :]:
        if ln.strip() and not ln.startswith(" "):
            break
        m = re.match(r"^ {4}(\w[\w, ]*):\s+(.*)$", ln)
        if m:
            current = [n.strip() for n in m.group(1).split(",")]
            for n in current:
                out[n] = m.group(2)
        elif ln.strip():
            for n in current:
                out[n] += " " + ln.strip()
    return out


def _qualified(text: str, cls) -> str:
    """The docstring's roles with their targets as seen from ``cls``'s module (``delay_steps``
    -> ``~wmr.actuators.delay_steps``): the reference page is read from no module."""
    module = inspect.getmodule(cls)

    def full(m: re.Match) -> str:
        role, target = m.group(1), m.group(3)
        if target.startswith("wmr."):
            return m.group(0)
        head = target.split(".", 1)[0]
        if hasattr(module, head):
            obj = getattr(module, head)
            owner = getattr(obj, "__module__", module.__name__)
            return f":{role}:`~{owner}.{target}`"
        if hasattr(cls, head):
            return f":{role}:`~{cls.__module__}.{cls.__qualname__}.{target}`"
        return m.group(0)

    return re.sub(r":(\w+):`(~?)([\w.]+)`", full, text)


def _source_comments(cls) -> dict[str, str]:
    """``{field: comment}`` of a field's trailing ``# ...`` comment in the class body."""
    try:
        src = inspect.getsource(cls)
    except (OSError, TypeError):
        return {}
    return {
        m.group(1): m.group(2).strip()
        for m in re.finditer(r"^ {4}(\w+): [^=\n]+= [^#\n]+#\s*(.+)$", src, re.M)
    }


# --- the tables ----------------------------------------------------------------------------


def _toml(value, name: str = "") -> str:
    if name == "params":  # a plug-in's table, frozen as (key, value) pairs
        return "`{}`"
    if value is None:
        return "(unset)"
    if isinstance(value, float) and value == float("inf"):
        return "`inf`"
    if isinstance(value, tuple):
        return "`" + T._toml_value(list(value)) + "`" if value else "`[]`"
    try:
        return "`" + T._toml_value(value) + "`"
    except (TypeError, V.ConfigError):
        return f"`{value!r}`"


def _type(hint) -> str:
    text = hint if isinstance(hint, str) else getattr(hint, "__name__", str(hint))
    text = text.replace("typing.", "")
    return text.replace(" | None", " (optional)")


def _keys(cls, names, defaults: dict | None = None, build=None) -> tuple[Key, ...]:
    """The keys ``names`` of ``cls``'s fields, with their checks recorded on construction."""
    fmap = {f.name: f for f in fields(cls)}
    docs = {**_source_comments(cls), **_attributes(cls)}
    kw = {
        n: _REQUIRED_PROBE[n]
        for n, f in fmap.items()
        if f.default is dataclasses.MISSING
        and f.default_factory is dataclasses.MISSING
        and f.init
        and n in _REQUIRED_PROBE
    }
    calls: dict = {}
    refused = None  # a field whose default the class refuses: it must be given
    with _recording(calls):
        try:
            build() if build else cls(**kw)
        except V.ConfigError as exc:
            refused = re.sub(r"\[\d+\]$", "", str(exc).split(":", 1)[0]).rsplit(".", 1)[-1]
        except TypeError:
            pass  # a class that needs more than defaults: its checks are then not listed
    out = []
    for n in names:
        f = fmap.get(n)
        if n == refused:
            default = "required"
        elif defaults is not None and n in defaults:
            default = _toml(defaults[n])
        elif f is None or (
            f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING
        ):
            default = "required"
        else:
            default = _toml(
                f.default if f.default is not dataclasses.MISSING else f.default_factory(), n
            )
        out.append(
            Key(
                name=n,
                type=_type(f.type) if f else "",
                default=default,
                valid=_valid(calls.get(n, [])),
                description=_qualified(docs.get(n, ""), cls),
            )
        )
    return tuple(out)


def _minimal() -> S.Scenario:
    """The smallest scenario file's scenario: the paper controller's gains, nothing else."""
    return T.from_dict({"controller": {"kp": 1.0, "kd": 1.0}})


def _top_defaults() -> dict:
    """What the parser fills in for each top-level key (not a table) left out."""
    data = T.to_dict(_minimal())
    data.setdefault("description", "")
    data.setdefault("plugin_path", ())
    return {
        k: v
        for k, v in data.items()
        if k in T._TOP_KEYS
        and not isinstance(v, dict)
        and not (isinstance(v, list) and k in ("disturbance", "event"))
    }


def _summary(cls) -> str:
    """The first paragraph of ``cls``'s docstring: what the table is, with its units."""
    return (inspect.getdoc(cls) or "").split("\n\n", 1)[0]


def _table(path: str, cls, names, note: str = "", mode: str = "", kind: str = "") -> Table:
    """The table at TOML ``path`` (``[[path]]`` if an array of tables) from ``cls``."""
    array = path in ARRAYS
    title = f"[[{path}]]" if array else f"[{path}]"
    title += f", {mode} mode" if mode else ""
    title += f", {kind}" if kind else ""
    note = ", ".join(
        n for n in (f'`kind = "{kind}"`' if kind else "", "a list" if array else "", note) if n
    )
    text = ". ".join(p.rstrip(".") for p in (note[:1].upper() + note[1:], _summary(cls)) if p)
    return Table(title, text, _keys(cls, names), path=path, mode=mode, kind=kind)


#: The arrays of tables of a scenario file (``[[disturbance]]``: a list of entries).
ARRAYS = ("disturbance", "event", "arena.obstacle")
MODES = S.MODES


def tables() -> tuple[Table, ...]:
    """Every table of a scenario file, in the order of docs/scenarios.md's example."""
    defaults = _top_defaults()
    top = [k for k in T._TOP_KEYS if k in defaults]
    top_docs = _attributes(S.Scenario)
    top_keys = tuple(
        dataclasses.replace(k, description=top_docs.get(k.name, ""))
        for k in _keys(S.Scenario, top, defaults=defaults, build=_minimal)
    )
    out = [Table("Top level", "", top_keys, path="")]
    out.append(_table("reference", VelocityReference, T._REF_KEYS["velocity"], mode="velocity"))
    for kind, cls in TRAJECTORY_KINDS.items():
        names = [f.name for f in fields(cls) if f.init]
        note = "the default" if kind == "circle" else ""
        out.append(_table("reference", cls, names, note, mode="trajectory", kind=kind))
    for mode in MODES:
        out.append(_table("initial", S.InitialState, T._INIT_KEYS[mode], mode=mode))
    for mode in MODES:
        rows = []
        for n in T._CTRL_KEYS[mode]:
            cls = next(
                c
                for c in (P.Gains, P.ControllerParams, P.TrackingParams)
                if n in {f.name for f in fields(c)}
            )
            rows.append(_keys(cls, [n])[0])
        out.append(Table(f"[controller], {mode} mode", "", tuple(rows), "controller", mode))
    out.append(_table("observer", P.ObserverParams, T._OBS_KEYS))
    out.append(_table("actuator", ActuatorSpec, T._ACTUATOR_KEYS, "both plants alike"))
    for kind, cls in D.SPECS.items():
        names = [f for f in cls.__dataclass_fields__ if f != "kind"]
        out.append(_table("disturbance", cls, names, "entries on one channel add", kind=kind))
    out.append(_table("noise", S.MeasurementNoise, T._NOISE_KEYS))
    out.append(_table("event", S.PayloadEvent, T._EVENT_KEYS))
    out.append(_table("robot", RobotSpec, T._ROBOT_KEYS, "the MJCF is built from these"))
    out.append(_table("nominal", S.NominalModel, T._NOMINAL_KEYS))
    out.append(_table("sensors", SensorSpec, T._SENSOR_KEYS))
    out.append(_table("mujoco", S.MujocoOptions, T._MUJOCO_KEYS, "MuJoCo only"))
    subtables = (
        _table("arena.incline", Incline, T._INCLINE_KEYS),
        _table("arena.low_friction_patch", FrictionPatch, T._PATCH_KEYS),
        _table("arena.obstacle", Obstacle, T._OBSTACLE_KEYS),
    )
    own = [k for k in T._ARENA_KEYS if f"arena.{k}" not in {t.path for t in subtables}]
    out.append(_table("arena", ArenaSpec, own, "MuJoCo only; its sub-tables follow"))
    return (*out, *subtables)


def _cell(text: str) -> str:
    """One table cell: one line, ``|`` escaped, Sphinx roles in MyST's spelling."""
    text = re.sub(r":(\w+):`", r"{\1}`", " ".join(text.split()))
    return text.replace("|", "\\|")


def markdown() -> str:
    """The reference as Markdown: one section and table per scenario table."""
    lines = []
    for t in tables():
        lines += [f"## {t.title}", ""]
        if t.note:
            lines += [_cell(t.note).rstrip(".") + ".", ""]
        lines += ["| key | type | default | valid | description |", "|---|---|---|---|---|"]
        for k in t.keys:
            lines.append(
                f"| `{k.name}` | {_cell(k.type)} | {_cell(k.default)} | {_cell(k.valid)} "
                f"| {_cell(k.description)} |"
            )
        lines.append("")
    return "\n".join(lines)

"""Scenario fields by their dotted TOML path: ``controller.kp``, ``disturbance.0.frequency_hz``.

A sweep changes a scenario through its TOML dict (:func:`wmr.scenario.to_dict` /
:func:`wmr.scenario.from_dict`), so every field can be swept and every changed scenario is
validated exactly as a scenario file is. A KEY is the path of a value in that dict: table
names and field names joined by dots, an array of tables (``[[disturbance]]``, ``[[event]]``,
``[[arena.obstacle]]``) or a list indexed by position from 0 (``controller.kp.1``: the
omega channel). A number given for a whole list of numbers sets every element
(``controller.kp = 5``: both channels).

:func:`full_dict` is ``to_dict`` with every field present that the scenario may hold
(``to_dict`` leaves out the robot, MuJoCo and noise fields that keep their defaults, and
fields that are None), so ``robot.wheel_friction`` can be swept on a scenario that never
mentions it; which fields a table may hold is decided by the scenario's own validation, so a
plug-in observer's keys are ``observer.kind`` and its ``observer.params.*``.
"""

from __future__ import annotations

import copy
import difflib
import math
from dataclasses import fields

from wmr import _validate as V
from wmr import scenario as S
from wmr.errors import ConfigError
from wmr.scenario.overrides import get_key, plain, set_key

Path = tuple  # of str (table keys) and int (list positions)

#: The scenario's TOML tables whose fields may be keys although ``to_dict`` leaves them out
#: (at their defaults, or None): table -> the Scenario attributes whose dataclass fields the
#: table holds. Which of those fields the table takes is up to the scenario format
#: (:func:`full_dict`): a plug-in observer's table takes ``kind`` and ``params`` only.
_TABLE_SOURCES = {
    "robot": ("robot",),
    "mujoco": ("mujoco",),
    "noise": ("noise",),
    "observer": ("observer",),
    "actuator": ("actuator",),
    "nominal": ("nominal",),
    "sensors": ("sensors",),
    "controller": ("controller", "tracking"),
}


def full_dict(sc: S.Scenario) -> dict:
    """``to_dict(sc)`` with every field added that the scenario format takes there at its
    present value: each field of :data:`_TABLE_SOURCES`' dataclasses and of each disturbance
    that ``to_dict`` left out is added, and kept only if :func:`to_scenario` accepts it, so a
    key exists exactly where a scenario file may hold it (a plug-in observer refuses
    ``observer.gamma``, a velocity-mode controller ``controller.rho``). A field whose value is
    None (a default that means "not set") cannot be tried that way: it is present, as None,
    in a table that took every other field tried (:func:`to_scenario` drops it again)."""
    data = _plain(S.to_dict(sc))
    slots = [(data[t], getattr(sc, a)) for t, attrs in _TABLE_SOURCES.items() for a in attrs]
    slots += list(zip(data["disturbance"], sc.disturbances, strict=True))
    for table, obj in slots:
        unset, took_all = [], True
        for f in fields(obj):
            # params: the plug-in's own table, which to_dict writes whenever there is one
            if f.name == "params" or f.name in table:
                continue
            value = getattr(obj, f.name)
            if value is None:
                unset.append(f.name)
                continue
            table[f.name] = _plain(value)
            try:
                to_scenario(data)
            except ConfigError:  # not a key here: the scenario file may not hold it
                del table[f.name]
                took_all = False
        if took_all:
            table.update(dict.fromkeys(unset))
    return data


#: Tuples -> lists (TOML arrays), recursively, so that values can be assigned in place.
_plain = plain


def _drop_none(value):
    if isinstance(value, dict):
        return {k: _drop_none(v) for k, v in value.items() if v is not None}
    if isinstance(value, list):
        return [_drop_none(v) for v in value]
    return value


def to_scenario(data: dict) -> S.Scenario:
    """The scenario of a (modified) :func:`full_dict`, validated by
    :func:`wmr.scenario.from_dict` (ConfigError naming the field)."""
    return S.from_dict(_drop_none(data))


def _is_number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def leaves(data: dict) -> dict[str, Path]:
    """Every sweepable KEY of ``data`` -> its path: scalars (None included), lists of numbers
    and their elements; tables and arrays of tables are descended into."""
    out: dict[str, Path] = {}

    def walk(value, path: Path) -> None:
        key = ".".join(str(p) for p in path)
        if isinstance(value, dict):
            for k, v in value.items():
                walk(v, (*path, k))
        elif isinstance(value, list) and value and all(isinstance(v, dict) for v in value):
            for i, v in enumerate(value):
                walk(v, (*path, i))
        elif isinstance(value, list) and all(_is_number(v) for v in value):
            if path:
                out[key] = path
            for i in range(len(value)):
                out[f"{key}.{i}"] = (*path, i)
        elif path and not isinstance(value, list):
            out[key] = path

    walk(data, ())
    return out


def resolve(key: str, known: dict[str, Path], where: str) -> Path:
    """The path of ``key`` in :func:`leaves`' ``known``; ConfigError naming ``where`` (e.g.
    ``grid``) with the closest keys otherwise."""
    if not isinstance(key, str) or not key.strip():
        raise ConfigError(
            f"{where}: expected KEY=..., a scenario field by its dotted TOML path "
            f"such as controller.kp"
        )
    key = key.strip()
    if key in known:
        return known[key]
    close = difflib.get_close_matches(key, list(known), n=3, cutoff=0.6)
    if not close:  # a wrong table name: suggest by the field name alone
        tail = key.rsplit(".", 1)[-1]
        close = [k for k in known if k.rsplit(".", 1)[-1] == tail][:3]
    hint = (
        f"did you mean {' or '.join(close)}?"
        if close
        else f"its top-level keys and tables: {', '.join(sorted({k.split('.')[0] for k in known}))}"
    )
    raise ConfigError(
        f"{where}.{key}: not a field of this scenario; {hint} (a field of a "
        f"table the scenario lacks, such as arena.incline, must first be set in "
        f"the scenario file)"
    )


#: The value at a path of the dict (:func:`wmr.scenario.overrides.get_key`).
get = get_key


def kind_of(data: dict, path: Path) -> str:
    """What the field at ``path`` holds: ``"real"``, ``"integer"``, ``"bool"``, ``"string"``,
    ``"list"`` (of numbers; a number sets every element) or ``"unset"`` (None: any value
    the scenario accepts). An integer is an integer field only if the scenario refuses the
    same number as a float: ``duration = 1`` in a file is a real field all the same."""
    value = get(data, path)
    if value is None:
        return "unset"
    if isinstance(value, bool):
        return "bool"
    if isinstance(value, int):
        trial = copy.deepcopy(data)
        try:
            assign(trial, path, _real(".".join(map(str, path)), value))
            to_scenario(trial)
        except ConfigError:
            return "integer"
        return "real"
    if isinstance(value, float):
        return "real"
    if isinstance(value, str):
        return "string"
    return "list"


def _real(field: str, value) -> float:
    """A number as a float. ``inf`` and ``-inf`` pass: whether the field takes them is the
    scenario's own validation, which :func:`wmr.sweep.expand.check` applies to every value
    (``actuator.torque_limit = inf`` is unlimited; ``controller.kp = inf`` is refused by the
    gains' message). An integer beyond the float range is refused here, as
    :func:`wmr._validate.finite` refuses it."""
    try:
        return float(value)
    except OverflowError:
        raise ConfigError(
            f"{field}: {V.show(value)} is beyond the range of a float (|x| < 1.8e308)"
        ) from None


def _has_nan(value) -> bool:
    if isinstance(value, float):
        return math.isnan(value)
    return isinstance(value, list) and any(_has_nan(v) for v in value)


def refuse_nan(value, field: str) -> None:
    """ConfigError naming ``field`` for nan anywhere in ``value`` (no field takes it, and a
    sweep's value must equal itself to be found in the results)."""
    if _has_nan(value):
        raise ConfigError(f"{field}: nan is not a value (no scenario field takes it)")


def coerce(value, kind: str, field: str):
    """``value`` as the field of ``kind`` takes it (an integer for a real field becomes a
    float; a number for a list of numbers is left for :func:`assign` to spread); ConfigError
    naming ``field`` when the type does not fit, and for nan anywhere (:func:`refuse_nan`).
    Infinities are left to the field's validation (:func:`_real`)."""
    refuse_nan(value, field)
    if kind == "real":
        if not _is_number(value):
            raise ConfigError(f"{field}: expects a real number, got {V.show(value)}")
        return _real(field, value)
    if kind == "integer":
        if isinstance(value, float) and value.is_integer():
            value = int(value)
        if not isinstance(value, int) or isinstance(value, bool):
            raise ConfigError(f"{field}: expects an integer, got {V.show(value)}")
        return value
    if kind == "bool" and not isinstance(value, bool):
        raise ConfigError(f"{field}: expects true or false, got {V.show(value)}")
    if kind == "string" and not isinstance(value, str):
        raise ConfigError(f"{field}: expects a string, got {V.show(value)}")
    if kind == "list":
        if _is_number(value):
            return _real(field, value)
        if not isinstance(value, list) or not all(_is_number(v) for v in value):
            raise ConfigError(
                f"{field}: expects a number (for every element) or a list of "
                f"numbers, got {V.show(value)}"
            )
    return value


#: Set the field at a path in place, a number for a list of numbers setting every element: the
#: assignment of :func:`wmr.scenario.override` (:func:`wmr.scenario.overrides.set_key`).
assign = set_key

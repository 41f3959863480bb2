"""Scenario fields changed by their dotted TOML key: :func:`override`, the one way to do it.

``override(sc, {"controller.kp": [2, 2], "duration": 5})`` is ``sc`` with those keys of its
TOML form (:func:`wmr.scenario.to_dict`) changed and read back by
:func:`wmr.scenario.from_dict`, so every change is validated as a scenario file is, with the
same one-line errors (an unknown key is named with the valid ones). A key is the path of a value
in that dict: table and field names joined by dots, an array of tables (``[[disturbance]]``,
``[[event]]``, ``[[arena.obstacle]]``) or a list indexed by position from 0
(``disturbance.0.amplitude``, ``controller.kp.1``: the omega channel). A value may also be a
nested table (``{"noise": {"v": 1e-3}}``), merged into the scenario's table of that name; a
table that does not exist yet is created (``arena.incline``). A number given for a whole list of
numbers sets every element (``controller.kp = 5``: both channels).

Switching ``controller.kind`` to a baseline or plug-in leaves out the keys of the paper's
controller that the base scenario had (``kp``, ``kd``, ``rho``, ``law``, ``anti_windup``,
``allocation`` and a law's ``params``): they were the old controller's; given in the same
changes, they are refused as a scenario file refuses them. Switching ``observer.kind`` to a
plug-in leaves out the built-in observer's keys the same way.

The environments' ``overrides`` (:mod:`wmr.envs`) and the sweep's axes (:mod:`wmr.sweep.keys`,
through :func:`set_key`) use this module.
"""

from __future__ import annotations

import copy
from collections.abc import Mapping

from wmr.errors import ConfigError

#: The ``[controller]`` keys of the paper's controller (a baseline or plug-in takes none).
PAPER_CONTROLLER_KEYS = ("kp", "kd", "rho", "law", "anti_windup", "allocation")
#: The ``[observer]`` keys of the built-in observers (a plug-in takes ``kind`` and ``params``).
BUILTIN_OBSERVER_KEYS = ("gamma", "mu", "nu", "eso_bandwidth")


def _is_number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def get_key(data: dict, path: tuple):
    """The value at ``path`` (table keys and list positions) of ``data``."""
    node = data
    for p in path:
        node = node[p]
    return node


def set_key(data: dict, path: tuple, value) -> None:
    """Set the value at ``path`` of ``data`` in place: a number for a list of numbers sets
    every element; a list or table is copied (``data`` never shares the caller's)."""
    parent = get_key(data, path[:-1])
    old = parent[path[-1]]
    if isinstance(old, list) and _is_number(value):
        value = [value] * len(old)
    parent[path[-1]] = copy.deepcopy(value) if isinstance(value, (list, dict)) else value


def plain(value):
    """Tuples -> lists, recursively (TOML arrays, assignable in place)."""
    if isinstance(value, Mapping):
        return {k: plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [plain(v) for v in value]
    return value


def _step(node, part: str, key: str, done: str):
    """The child ``part`` of ``node`` (a table or a list) on the way to ``key``."""
    if isinstance(node, list):
        if not part.isdigit() or int(part) >= len(node):
            raise ConfigError(
                f"{key}: {done} has {len(node)} entries; expected an index 0 to {len(node) - 1}"
                if node
                else f"{key}: {done} is empty; add the entry in the scenario first"
            )
        return int(part)
    if not isinstance(node, dict):
        raise ConfigError(f"{key}: {done} is a value, not a table")
    return part


def _merge(node, changes: Mapping, where: str) -> None:
    """Apply ``changes`` (dotted keys or nested tables) to the table or list ``node``."""
    for raw, value in changes.items():
        key = str(raw).strip()
        if not key or any(not p for p in key.split(".")):
            raise ConfigError(
                f"{where or 'scenario'}: {raw!r} is not a dotted scenario key such as controller.kp"
            )
        full = f"{where}.{key}" if where else key
        parts = key.split(".")
        here, done = node, where or "the scenario"
        for part in parts[:-1]:
            p = _step(here, part, full, done)
            if isinstance(here, dict) and p not in here:
                here[p] = {}  # a table the scenario lacks (arena.incline): created
            here = here[p]
            done = f"{done}.{part}" if done != "the scenario" else part
        last = _step(here, parts[-1], full, done)
        old = here.get(last) if isinstance(here, dict) else here[last]
        if isinstance(value, Mapping) and isinstance(old, (dict, list)):
            _merge(old, value, full)
        elif isinstance(here, dict) and last not in here:
            here[last] = plain(value)  # a key the table lacks: the loader judges it
        else:
            set_key(here, (last,), plain(value))


def _drop_old_settings(data: dict, changes: dict) -> None:
    """Leave out the paper controller's (built-in observer's) keys of the base scenario
    when ``changes`` switch ``controller.kind`` (``observer.kind``) to a baseline or plug-in
    (module docstring); keys given in ``changes`` stay, for the loader to judge."""
    from wmr.control.plugins import is_plugin
    from wmr.scenario.params import BASELINE_KINDS

    for table, keys, takes in (
        ("controller", PAPER_CONTROLLER_KEYS + ("params",), BASELINE_KINDS),
        ("observer", BUILTIN_OBSERVER_KEYS + ("params",), ()),
    ):
        given = changes.get(table)
        nested = given if isinstance(given, Mapping) else {}
        kind = changes.get(f"{table}.kind", nested.get("kind"))
        old = data.get(table)
        if kind is None or not isinstance(old, dict) or kind == old.get("kind"):
            continue
        if is_plugin(kind) or kind in takes:
            for k in keys:
                if f"{table}.{k}" not in changes and k not in nested:
                    old.pop(k, None)


def override(scenario, changes: Mapping | None):
    """``scenario`` with ``changes`` (dotted keys or nested tables of its TOML form: module
    docstring) applied, validated as a scenario file is; ``scenario`` itself for no changes.

    Raises:
        ConfigError: naming the key, as :func:`wmr.scenario.load` names a field of a file.
    """
    from wmr.scenario import toml as T

    if not changes:
        return scenario
    if not isinstance(changes, Mapping):
        raise ConfigError(
            f"scenario: the changes must be a table of scenario keys, got {type(changes).__name__}"
        )
    data = plain(T.to_dict(scenario))
    _drop_old_settings(data, dict(changes))
    _merge(data, changes, "")
    return T.from_dict(data)


__all__ = ["get_key", "override", "plain", "set_key"]

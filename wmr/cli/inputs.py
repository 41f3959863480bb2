"""Input resolution of the commands, without side effects: plants (available, built before
any output exists), scenarios with their overrides, output directories, ``--plants`` lists."""

from __future__ import annotations

import importlib
from pathlib import Path

from wmr import _validate as V
from wmr.errors import ConfigError, one_line


def _plant_available(kind: str, strict: bool = True) -> None:
    """Raise ConfigError if plant ``kind`` is unknown or cannot be imported here.

    ``strict``: only an ImportError means "not available" (any other failure while importing
    is a bug and propagates); otherwise any exception does (default plant detection).
    """
    from wmr.plants import PLANTS

    V.choice("plant", kind, PLANTS)
    if kind == "mujoco":
        try:
            importlib.import_module("wmr.plants.mujoco")
        except ImportError as exc:
            raise ConfigError(f"plant: 'mujoco' is not available: {one_line(exc)}") from None
        except Exception as exc:
            if strict:
                raise
            raise ConfigError(
                f"plant: 'mujoco' is not available: {type(exc).__name__}: {one_line(exc)}"
            ) from None


def _make_plant(kind: str, scenario):
    """Build the plant before any output exists, so its failures are input errors."""
    from wmr.plants import make_plant

    _plant_available(kind)
    try:
        return make_plant(kind, scenario)
    except ImportError as exc:
        raise ConfigError(f"plant: {kind!r} is not available: {exc}") from None


def output_dir(out: str | None, default: str | Path, force: bool) -> Path:
    """``--out`` (``default`` when not given; an empty ``--out ""`` is an error), checked by
    :func:`wmr.outputs.report.check_output`: an absolute path. No side effects."""
    from wmr.outputs import report as R

    return R.check_output(default if out is None else out, force)


def scenario_and_out(args, suffix: str):
    """``SCENARIO`` with ``--duration`` applied, and the checked output directory (default
    ``results/<scenario>-<suffix>``). No side effects."""
    from wmr.outputs import report as R

    sc = R.resolve_scenario(args.scenario)
    duration = R.parse_positive(args.duration, "duration")
    if duration is not None:
        sc = sc.with_duration(duration)
    return sc, output_dir(args.out, R.default_out(sc.name, suffix), args.force)


def _parse_plants(text: str | None) -> tuple[list[str], list[str]]:
    """``--plants`` -> (plants, notes). Default: ideal, plus mujoco if it imports."""
    notes = []
    if text is None:
        plants = ["ideal"]
        try:
            _plant_available("mujoco", strict=False)
            plants.append("mujoco")
        except ConfigError as exc:
            why = str(exc).removeprefix("plant: 'mujoco' is not available: ")
            notes.append(f"MuJoCo plant skipped ({why}); running the ideal plant only.")
        return plants, notes
    plants = [p.strip() for p in text.split(",") if p.strip()]
    if not plants:
        raise ConfigError("plants: expected a comma-separated list such as 'ideal,mujoco'")
    if len(set(plants)) != len(plants):
        raise ConfigError(f"plants: {text!r} names a plant twice")
    for p in plants:
        _plant_available(p)
    return plants, notes

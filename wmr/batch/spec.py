"""Which scenarios can share one batch: their *structure*, and grouping by it.

A batch steps N runs on one time axis with one code path, so the runs must agree on what
selects code, not on numbers (:func:`structure`):

* the time axis: ``mode``, the number of control steps (``duration``), ``control_dt``,
  ``record_every``;
* the controller's code: ``controller.kind``, ``controller.anti_windup``, ``observer.kind``
  and, in trajectory mode, ``controller.law``;
* the signal set: the disturbance terms per channel (how many sinusoid terms, which switched
  steps and ramps: :func:`wmr.batch.layout.layout`), the number of payload events, whether
  measurement noise is on, ``actuator.kind``, whether ``[sensors]`` or an actuator delay is
  on (the compiled loop has neither: such batches run each run alone);
* on MuJoCo (``plant`` ``"mujoco"`` or None, the default, which means "on either plant") also
  the scene: the physics of ``arena`` and ``[mujoco]`` (velocity source, timestep) and whether
  the robot carries a payload body (``robot.payload_mass`` > 0 adds one).

Any number may differ: gains, observer bandwidths, references, initial errors, disturbance
amplitudes, frequencies, phases and switching times, noise levels and seeds, payload event
times and masses, every ``[robot]`` number and the torque limit.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from wmr.errors import ConfigError
from wmr.scenario import Scenario

#: Plants a batch runs on (None in :func:`structure`: compatible on both).
PLANTS = ("ideal", "mujoco")


def _check_plant(plant) -> None:
    if plant is not None and plant not in PLANTS:
        raise ConfigError(f"plant: {plant!r} is not one of {', '.join(map(repr, PLANTS))}")


def structure(sc: Scenario, plant: str | None = None) -> tuple[tuple[str, object], ...]:
    """The ``(field, value)`` pairs two scenarios must share to run in one batch on ``plant``
    (None: on either plant). Hashable; fields named as in the TOML file."""
    from wmr.batch.layout import layout
    from wmr.plants.base import physics_key

    _check_plant(plant)
    if not isinstance(sc, Scenario):
        raise ConfigError(f"scenarios: expected Scenario objects, got {type(sc).__name__}")
    traj = sc.mode == "trajectory"
    out = [
        ("mode", sc.mode),
        ("duration", sc.steps),
        ("control_dt", sc.control_dt),
        ("record_every", sc.record_every),
        ("controller.kind", sc.controller.kind),
        ("controller.anti_windup", sc.controller.anti_windup),
        ("observer.kind", sc.observer.kind),
        ("controller.law", sc.tracking.law if traj else None),
        # (the reference's kind is not: the compiled loop steps the circle in closed form and
        # reads any other trajectory from its table, run by run: wmr.kernel.step.reference)
        ("disturbance", layout(sc.disturbances)),
        ("event", len(sc.events)),
        ("noise", sc.noise.active),
        ("actuator.kind", sc.actuator.kind),
        # the compiled loop has none: such a batch runs per run (wmr.batch.driver)
        ("sensors", sc.sensors.active),
    ]
    if plant in (None, "mujoco"):
        key = physics_key(sc, "mujoco")
        out += [
            ("arena", key["arena"]),
            ("mujoco", key["mujoco"]),
            ("robot.payload_mass", sc.robot.payload_mass > 0.0),
            # the model's actuator history buffers (MuJoCo's own delay), shared by the runs
            ("actuator.delay", sc.actuator.delay),
        ]
    return tuple(out)


def _shown(field: str, value) -> str:
    if field == "duration":
        return f"{value} control steps"
    if field == "disturbance":
        from wmr.batch.layout import describe

        return describe(value)
    if field == "event":
        return f"{value} payload event{'s' if value != 1 else ''}"
    if field == "noise":
        return "noise on" if value else "noise off"
    if field == "sensors":
        return "sensors on" if value else "sensors off"
    if field == "actuator.delay":
        return "an actuator delay" if value else "no actuator delay"
    if field == "robot.payload_mass":
        return "a payload body" if value else "no payload body"
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def _resolvable(plant: str):
    """The check that ``plant``'s integration holds a scenario's actuator, as its construction
    makes it (without building it): MuJoCo's physics step must resolve a DC motor's back-EMF
    time constant; the ideal plant's exact step only needs it in floats."""
    if plant == "mujoco":
        from wmr.plants.mujoco import check_scenario
    else:
        from wmr.plants.ideal import check_scenario
    return check_scenario


def compatible(scenarios: Sequence[Scenario], plant: str | None = None) -> None:
    """None if ``scenarios`` can share one batch on ``plant`` (None: on either plant); else a
    one-line ConfigError naming the first field that differs and the two runs. On a named
    ``plant`` every run must also be one its integration resolves (a stiff DC motor on
    MuJoCo's physics step: refused as the plant's construction refuses it), so that a sweep
    refuses it before anything is written, not run by run as failed."""
    scenarios = list(scenarios)
    if not scenarios:
        return
    if plant is not None:
        _check_plant(plant)
        check = _resolvable(plant)
        for sc in scenarios:
            if isinstance(sc, Scenario):  # structure() below names a non-scenario
                check(sc)
    first = structure(scenarios[0], plant)
    for i, sc in enumerate(scenarios[1:], start=1):
        other = structure(sc, plant)
        if other == first:
            continue
        for (field, a), (_, b) in zip(first, other, strict=True):
            if a != b:
                raise ConfigError(
                    f"{field}: runs 0 ({scenarios[0].name!r}) and {i} ({sc.name!r}) of the batch "
                    f"differ ({_shown(field, a)} vs {_shown(field, b)}); a batch needs one "
                    f"structure (wmr.batch.group splits scenarios into compatible batches)"
                )


def group(
    scenarios: Sequence[Scenario], plant: str | None = None, *, max_size: int | None = None
) -> list[list[int]]:
    """Indices of ``scenarios`` grouped into compatible batches (each :func:`compatible` on
    ``plant``; None: on either plant), in order of first appearance, indices ascending;
    ``max_size`` splits a group into consecutive batches of at most that many runs."""
    if max_size is not None and (
        isinstance(max_size, bool) or not isinstance(max_size, int) or max_size < 1
    ):
        raise ConfigError(f"max_size: expected an integer >= 1 or None, got {max_size!r}")
    groups: dict = {}
    for i, sc in enumerate(scenarios):
        groups.setdefault(structure(sc, plant), []).append(i)
    out = []
    for idx in groups.values():
        step = len(idx) if max_size is None else max_size
        out += [idx[j : j + step] for j in range(0, len(idx), step)]
    return out


def kept(keep_traces, n: int) -> tuple[int, ...]:
    """The run indices whose traces a batch of ``n`` runs keeps: ``"none"``, ``"all"``, an
    int k (the first k runs) or a sequence of indices; ConfigError naming ``keep_traces``."""
    if isinstance(keep_traces, str):
        if keep_traces == "none":
            return ()
        if keep_traces == "all":
            return tuple(range(n))
        raise ConfigError(
            f"keep_traces: {keep_traces!r} is not one of 'none', 'all', an "
            f"integer >= 0 or a sequence of run indices"
        )
    if isinstance(keep_traces, bool):
        raise ConfigError(
            f"keep_traces: expected 'none', 'all', an integer or indices, got {keep_traces!r}"
        )
    if isinstance(keep_traces, int):
        if keep_traces < 0:
            raise ConfigError(f"keep_traces: expected an integer >= 0, got {keep_traces}")
        return tuple(range(min(n, keep_traces)))
    try:
        items = list(keep_traces)
    except TypeError:
        raise ConfigError(
            f"keep_traces: expected 'none', 'all', an integer or a sequence of run "
            f"indices, got {keep_traces!r}"
        ) from None
    for i in items:
        if isinstance(i, bool) or not isinstance(i, (int, np.integer)):
            raise ConfigError(f"keep_traces: run indices are integers, got {i!r}")
        if not 0 <= i < n:
            raise ConfigError(f"keep_traces: run index {i} is outside the batch (0..{n - 1})")
    if len(set(items)) != len(items):
        raise ConfigError(f"keep_traces: run indices must be distinct, got {items!r}")
    return tuple(sorted(int(i) for i in items))

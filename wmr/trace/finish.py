"""From the loop's arrays to a :class:`~wmr.trace.Trace`: the derived signals (the clip
actuator's applied torques, delta, the reference and velocity errors of a controller that
records none), the metadata, and the finite partial trace of a diverged run."""

from __future__ import annotations

import json

import numpy as np

from wmr.control.checks import metadata_error, name_of
from wmr.control.plugin_values import FAULTS
from wmr.plants.base import Plant
from wmr.scenario import Scenario
from wmr.trace import Trace

#: What a run with a velocity reference is scored on; derived after the run for a controller
#: that does not record them (velocity mode): the reference, the velocity error the
#: controller saw and its integral (trapezoidal, over the record grid).
REFERENCE_SIGNALS = ("v_ref", "omega_ref", "de_v", "de_w", "e_v", "e_w")


def derived_clip(actuator) -> tuple[float, float] | None:
    """The ``(lo, hi)`` [N m] a run's applied torques are derived from after the run (the
    ``clip`` of :func:`finalize`): a torque source's, undelayed; None where the loop records
    them (another actuator, or a delay: the wheels then get an earlier command's clip)."""
    if actuator.kind == "torque" and not actuator.spec.delay:
        return actuator.torque_range(0.0)
    return None


def finalize(plant: Plant, arrays: dict, n: int, robot, clip=None, sc=None) -> None:
    """Derived signals: the plant's, the clip actuator's applied torques (``clip`` = its
    ``(lo, hi)`` [N m]: exactly the loop's per-step clip, vectorized), delta, and in velocity
    mode the :data:`REFERENCE_SIGNALS` a controller did not record."""
    plant.finalize(arrays, n)
    if clip is not None:
        np.clip(arrays["tau_r"][:n], *clip, out=arrays["tau_r_applied"][:n])
        np.clip(arrays["tau_l"][:n], *clip, out=arrays["tau_l_applied"][:n])
    if sc is not None and sc.mode == "velocity" and "de_v" not in arrays:
        ref, t = sc.reference, arrays["t"][:n]
        dt = sc.control_dt * sc.record_every
        for ch, sig, v0, rate in (
            ("v", "v", ref.v, ref.v_rate),
            ("w", "omega", ref.omega, ref.omega_rate),
        ):
            seen = arrays[f"{sig}_meas"][:n] if f"{sig}_meas" in arrays else arrays[sig][:n]
            r = arrays[f"{sig}_ref"] = v0 + rate * t
            de = arrays[f"de_{ch}"] = seen - r
            e = arrays[f"e_{ch}"] = np.zeros(n)
            np.cumsum(0.5 * dt * (de[1:] + de[:-1]), out=e[1:])
    if "v_ref_rate" in arrays and "omega_ref_rate" in arrays:
        # the lumped disturbance of the controller's velocity loop, delta = d + m v_d'
        arrays["delta_v"] = arrays["d_v"][:n] + robot.m_v * arrays["v_ref_rate"][:n]
        arrays["delta_w"] = arrays["d_w"][:n] + robot.m_w * arrays["omega_ref_rate"][:n]


def metadata(sc: Scenario, plant: Plant, controller, n: int) -> dict:
    robot = plant.robot
    # an external run without a recording controller is driven by an agent (as the loop
    # names it in errors)
    ctrl = {"name": name_of(controller) if controller is not None else "agent"}
    if hasattr(controller, "metadata"):
        try:
            ctrl = controller.metadata()
            json.dumps(ctrl, allow_nan=False)  # it goes into trace.npz as JSON
        except FAULTS as exc:  # sys.exit() in metadata() too
            raise metadata_error(controller, exc) from None
    return run_metadata(sc, robot, plant.actuator, n, ctrl, plant.metadata())


def run_metadata(sc: Scenario, robot, actuator, n: int, ctrl: dict, plant_meta: dict) -> dict:
    """The metadata of a run of ``n`` steps (single or batched): the scenario's, the (true,
    unloaded) ``robot``'s, the controller's model of it where ``[nominal]`` makes that differ
    (``nominal``), the controller's ``ctrl``, the ``actuator``'s and the plant's own; for the
    paper controller (``ctrl`` its metadata) with a built-in observer, the stability of its
    sampled loop predicted from its gains, its nominal model and the true robot
    (``predicted``, :mod:`wmr.analysis.stability`)."""
    believed = sc.nominal.of(robot)
    nominal = {}
    if sc.nominal.active:
        nominal = {"nominal": {k: getattr(believed, k) for k in ("m_v", "m_w", "r", "R")}}
    meta = {
        "scenario": sc.name,
        "mode": sc.mode,
        "control_dt": sc.control_dt,
        "steps": n,
        "record_every": sc.record_every,
        "m_v": robot.m_v,
        "m_w": robot.m_w,
        "r": robot.r,
        "R": robot.R,
        "d": robot.d,
        **nominal,
        "controller": ctrl,
        "actuator": actuator.metadata(),
        **_limits(actuator),
        **plant_meta,
    }
    # the built-in's metadata (wmr.control.paper_controller); predict() also wants the scenario's
    # controller.kind to be the built-in: a plug-in scenario is never analysed
    if isinstance(ctrl, dict) and ctrl.get("name") == "paper":
        from wmr.analysis.stability import predict

        prediction = predict(sc, believed, robot, actuator.spec)
        if prediction is not None:
            meta["predicted"] = prediction.record()
    return meta


def _limits(actuator) -> dict:
    """``torque_limit``: [[lo, hi] right, [lo, hi] left] [N m] at rest (plots draw it)."""
    lo, hi = actuator.torque_range(0.0)
    return {"torque_limit": [[lo, hi], [lo, hi]]} if hi < float("inf") else {}


def partial(sc: Scenario, plant: Plant, controller, arrays: dict, j: int) -> Trace | None:
    """The trace up to the last good sample: every record written before the failure (the
    state of the last one was good: the step *from* it went wrong), less trailing records
    with a non-finite value."""
    keep = j + 1
    while keep > 0 and not all(np.isfinite(a[keep - 1]) for a in arrays.values()):
        keep -= 1
    if keep <= 0:
        return None
    cut = {name: a[:keep].copy() for name, a in arrays.items()}
    # from finite raw samples; delta as the controller's model sees it, as in the full run
    finalize(plant, cut, keep, sc.nominal.of(plant.robot), derived_clip(plant.actuator), sc)
    dropped = sorted(name for name, a in cut.items() if not np.all(np.isfinite(a)))
    meta = metadata(sc, plant, controller, (keep - 1) * sc.record_every)
    meta["status"] = "diverged"
    if dropped:  # derived signals that are not finite even there: named, not kept
        meta["dropped_signals"] = dropped
    return Trace({k: a for k, a in cut.items() if k not in dropped}, meta)

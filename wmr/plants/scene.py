"""The MuJoCo scene of a scenario: robot spec, arena and reference-path markers, compiled."""

from __future__ import annotations

import math

import mujoco

from wmr import model as M
from wmr.errors import ConfigError


def reference_path(scenario, max_points: int = 200):
    """xy points [m] of the reference path to draw (trajectory mode), or None.

    One lap of the circle is drawn (it repeats); straight lines over the whole run.
    """
    if scenario.mode != "trajectory":
        return None
    ref = scenario.reference
    span = ref.span(scenario.duration)
    n = max(2, min(max_points, int(span / 0.05) + 2))
    return tuple(tuple(p) for p in ref.path(span, n))


def arena_for(scenario) -> M.ArenaSpec:
    """The arena of ``scenario``: its environment section, with the reference path drawn and
    the top camera framing the path (or the velocity-mode circle of radius v/omega)."""
    base = scenario.arena
    path = reference_path(scenario)
    if path is not None:
        xs = [p[0] for p in path]
        ys = [p[1] for p in path]
        cx, cy = 0.5 * (min(xs) + max(xs)), 0.5 * (min(ys) + max(ys))
        extent = max(max(xs) - min(xs), max(ys) - min(ys), 1.0)
    else:  # velocity mode: frame the circle the constant references would drive
        ref = scenario.reference
        x0, y0, th0 = scenario.initial.pose
        if ref.omega and not ref.v_rate and not ref.omega_rate:
            rad = max(abs(ref.v / ref.omega), 0.5)  # 0.5 m: turning on the spot
            side = math.copysign(1.0, ref.omega * (ref.v if ref.v else 1.0))  # centre to the left?
            cx, cy = x0 - side * rad * math.sin(th0), y0 + side * rad * math.cos(th0)
        else:
            rad = 2.0
            cx, cy = x0, y0
        extent = max(2.0 * rad, 1.0)
    # fovy 60 deg sees ~1.15 x height: frame the path with a 40 % margin.
    height = 1.4 * extent / (2.0 * math.tan(math.radians(30.0)))
    from dataclasses import replace

    return replace(
        base,
        path=path if base.path is None else base.path,
        top_camera=(cx, cy, height)
        if base.top_camera == M.ArenaSpec().top_camera
        else base.top_camera,
    )


def scene_for(scenario, arena: M.ArenaSpec | None = None) -> mujoco.MjModel:
    """Compile the scene of ``scenario`` (its ``robot`` spec and arena); with an ``[actuator]
    delay`` the wheel actuators get MuJoCo's delay buffers (:func:`with_input_delay`)."""
    arena = arena if arena is not None else arena_for(scenario)
    mj_model = M.compile_scene(scenario.robot, arena)
    if scenario.mujoco.timestep is not None:
        mj_model.opt.timestep = scenario.mujoco.timestep
    steps = scenario.actuator.delay_steps(scenario.control_dt)
    if steps:
        root = M.build_scene(scenario.robot, arena)
        mj_model = with_input_delay(
            mujoco.MjSpec.from_string(root.to_xml_string(), assets=root.get_assets()),
            steps,
            scenario.control_dt,
            float(mj_model.opt.timestep),
        )
    return mj_model


def with_input_delay(spec: mujoco.MjSpec, steps: int, control_dt: float, h: float):
    """``spec`` compiled at physics timestep ``h`` [s] with its two wheel actuators delayed by
    ``steps`` control steps of ``control_dt`` [s], D = steps x substeps physics steps, in
    MuJoCo's native buffers (MuJoCo >= 3.5; the samples live in ``mjData.history``, part of
    the state): ``nsample = D + 1`` samples of ``ctrl``, read ``delay`` before now with a
    zero-order hold. The delay is ``(D - 1/2) h``, not ``D h``: the buffer's sample times
    are sums of ``h`` in floats, and at exactly ``D h`` the read lands on a sample's time up to
    rounding and takes the next one in a third to most of the steps (measured over 1e5
    steps, h = 1 ms, 0.7 ms, 1/3 ms, D = 1 to 9); half a step before it the hold gives sample
    ``n - D`` every time (measured: no mismatch)."""
    names = M.NAMES
    d = steps * int(round(control_dt / h))
    spec.option.timestep = h
    for name in (names.actuator_right, names.actuator_left):
        act = spec.actuator(name)
        act.nsample = d + 1
        act.delay = (d - 0.5) * h
        act.interp = 0  # zero-order hold
    return spec.compile()


def native_delay(m: mujoco.MjModel, ids, spec, control_dt: float, substeps: int, h: float) -> int:
    """The delay in control steps [of ``control_dt`` s] that the actuators ``ids`` of the
    compiled model ``m`` (physics timestep ``h`` [s], ``substeps`` per control step) apply
    themselves, in the history buffers :func:`with_input_delay` writes: the loop then gives the
    plant today's input. 0 when the model has none (the loop delays the input, as on the ideal
    plant); a ConfigError for a buffer that is not the delay of the actuator ``spec``."""
    want = spec.delay_steps(control_dt)
    if not any(m.actuator_history[a][0] for a in ids):
        return 0
    d = want * substeps
    ok = all(
        int(m.actuator_history[a][0]) >= d + 1
        and int(m.actuator_history[a][1]) == 0
        and abs(float(m.actuator_delay[a]) - (d - 0.5) * h) <= 1e-9 * h
        for a in ids
    )
    if not ok or want == 0:
        raise ConfigError(
            f"actuator.delay: the model's wheel actuators carry a delay buffer "
            f"(nsample, delay) that is not the actuator's {spec.delay!r} s; "
            f"build the scene with wmr.plants.scene.scene_for"
        )
    return want

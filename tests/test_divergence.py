"""A diverging run says so (issue 11): it stops at the first bad step with DivergedError, whose
partial trace is finite and ends at the last good sample, on both plants; no plant ever resets
itself mid-run (the robot never jumps back to the origin); a plant refuses a scenario with
other physics than it was built for."""

from __future__ import annotations

import math
import re
from dataclasses import replace

import numpy as np
import pytest

from wmr import loop
from wmr.actuators import ActuatorSpec
from wmr.api import MEASUREMENT_FIELDS, Controller
from wmr.errors import ConfigError, DivergedError
from wmr.plants import ideal as ideal_mod
from wmr.plants import make_plant, nominal_robot
from wmr.scenario import InitialState, Scenario, presets
from wmr.scenario import disturbances as D
from wmr.scenario.params import Gains, ObserverParams
from wmr.scenario.references import VelocityReference

UNLIMITED = ActuatorSpec(torque_limit=math.inf)


def _pd(kp: float, kd: float, duration: float = 1.0, **kw) -> Scenario:
    return Scenario(
        name="pd",
        mode="velocity",
        duration=duration,
        reference=VelocityReference(v=2.0, omega=1.0),
        initial=InitialState(v=0.1, omega=0.0),
        gains=Gains(kp=kp, kd=kd),
        observer=ObserverParams(kind="none"),
        actuator=UNLIMITED,
        **kw,
    )


def _first_step_outside(sc: Scenario) -> int:
    """The control step at which the ideal plant's v or omega first leaves its envelope, by
    iterating the sampled PD loop's own recursion (no disturbance, no observer, the torque
    held over each step): e'_{k+1} = e'_k - dt (kp e_k + kd e'_k) / m per channel, e by the
    trapezoidal rule. Independent of the loop and the plant code."""
    robot = nominal_robot(sc.robot)
    dt = sc.control_dt
    ref = (sc.reference.v, sc.reference.omega)
    de = [sc.initial.v - ref[0], sc.initial.omega - ref[1]]
    e = [0.0, 0.0]
    prev = list(de)
    for k in range(1, sc.steps + 1):
        for i, m in enumerate(robot.inertia):
            if k > 1:
                e[i] += 0.5 * dt * (prev[i] + de[i])
            prev[i] = de[i]
            tau = -(sc.gains.kp[i] * e[i] + sc.gains.kd[i] * de[i])
            de[i] = de[i] + dt * tau / m
        v, w = de[0] + ref[0], de[1] + ref[1]
        if not (abs(v) <= ideal_mod.SPEED_ENVELOPE and abs(w) <= ideal_mod.YAW_RATE_ENVELOPE):
            return k
    return -1


@pytest.mark.parametrize("gain", [1e8, 3e9, 1e12])
def test_ideal_loop_with_absurd_gains_stops_at_the_first_step_outside_the_envelope(gain):
    # kd dt / m >> 2: the sampled loop multiplies e' by ~(1 - kd dt / m) every step.
    sc = _pd(kp=gain, kd=gain)
    expected = _first_step_outside(sc)
    assert expected > 0
    with pytest.raises(DivergedError) as info:
        loop.run(sc)
    err = info.value
    # the plant raises for the state after the step: that of step `expected` (the recursion
    # above and the plant agree to rounding, which cannot move a growth of >= 1e3 per step by
    # more than one step)
    assert abs(err.step - expected) <= 1, (err.step, expected)
    assert err.time == pytest.approx(err.step * sc.control_dt)
    assert "envelope" in err.cause or "non-finite" in err.cause
    tr = err.trace
    assert tr is not None and tr.meta["status"] == "diverged"
    assert all(np.all(np.isfinite(tr[k])) for k in tr.names)
    # it ends at the last good sample: the state of the step the bad one was reached from
    assert tr["t"][-1] == pytest.approx((err.step - 1) * sc.control_dt)
    assert np.all(np.abs(tr["v"]) <= ideal_mod.SPEED_ENVELOPE)


class _Huge(Controller):
    """A plug-in whose torque is finite but absurd: the plant's state overflows at once."""

    name = "huge"

    def compute(self, m):
        return 1e300, -1e300


def test_a_finite_but_absurd_torque_diverges_on_the_ideal_plant_at_the_first_step():
    sc = _pd(1.0, 1.0)
    with pytest.raises(DivergedError) as info:
        loop.run(sc, "ideal", controller=_Huge())
    assert info.value.step == 1
    assert len(info.value.trace) == 1 and info.value.trace["t"][0] == 0.0


def _jumps(trace) -> float:
    """The largest distance P moved between two samples [m]."""
    return float(np.max(np.hypot(np.diff(trace["x"]), np.diff(trace["y"])), initial=0.0))


@pytest.mark.parametrize("force", [1e5, 1e12])
def test_mujoco_huge_disturbance_diverges_without_a_reset(force):
    """A huge push makes the physics meaningless. MuJoCo would reset the simulation on its
    bad-qacc warning (the robot back at the origin mid-run); with autoreset disabled the run
    stops at the first step outside the envelope (1e5 N on ~9 kg: 100 m/s within ~10 ms;
    1e12 N: the first step), and the partial trace never jumps."""
    sc = presets.get("tuned-velocity").with_duration(1.0)
    sc = replace(sc, disturbances=(D.Step(channel="v", amplitude=-force, time=0.2),))
    with pytest.raises(DivergedError) as info:
        loop.run(sc, "mujoco")
    err = info.value
    # a 1e5 N push gives ~1.1e4 m/s^2: 100 m/s after ~9 ms; 1e12 N: after the first step
    assert 0.2 < err.time <= 0.2 + 0.02
    tr = err.trace
    assert all(np.all(np.isfinite(tr[k])) for k in tr.names)
    assert tr["t"][-1] < err.time
    # up to the push it is the undisturbed run, sample for sample (the step is 0 before it):
    # nothing was reset, nothing jumped
    clean = loop.run(replace(sc, disturbances=()), "mujoco")
    n = int(np.searchsorted(tr["t"], 0.2, side="right"))  # samples up to the push
    for k in ("x", "y", "theta", "v", "omega"):
        assert np.array_equal(tr[k][:n], clean[k][:n]), k
    # after it the robot is pushed forward (the force is -d_v > 0 along the heading): x only
    # grows; a reset would put P back at the origin (x = 0 < x(0.2 s) = 0.06 m)
    assert np.all(np.diff(tr["x"][n - 1 :]) > 0.0)
    assert _jumps(tr) < 0.11  # at most 100 m/s x 1 ms


def test_mujoco_runs_never_jump(tmp_path):
    """Every returned MuJoCo trace is continuous: P moves at most v dt per sample (the tuned
    circle at ~2 m/s: 2 mm per 1 ms sample; 5 mm allows the transient)."""
    tr = loop.run(presets.get("tuned-circle").with_duration(5.0), "mujoco")
    assert _jumps(tr) < 5e-3


def test_a_plant_refuses_a_scenario_with_other_physics():
    a = presets.get("tuned-velocity").with_duration(0.5)
    same_physics = replace(a, name="b", gains=Gains(kp=1.0, kd=1.0))  # controller only
    assert len(loop.run(same_physics, make_plant("ideal", a))) == 501
    for change, field in (
        (dict(disturbances=()), "disturbance"),
        (dict(actuator=UNLIMITED), "actuator"),
        (dict(robot=replace(a.robot, wheel_friction=0.5)), "robot"),
    ):
        b = replace(a, name="other", **change)
        for kind in ("ideal", "mujoco"):
            with pytest.raises(
                ConfigError, match=f"plant: built for scenario 'tuned-velocity', whose {field}"
            ):
                loop.run(b, make_plant(kind, a))


def test_the_measurement_never_carries_the_disturbance():
    """What a controller sees: no field of the true disturbance or of the plant's truth."""
    assert not any(f.startswith(("d_", "delta")) for f in MEASUREMENT_FIELDS)
    seen = []

    class Spy(Controller):
        def compute(self, m):
            seen.append(m.as_dict())
            return 0.0, 0.0

    sc = replace(
        presets.get("tuned-velocity").with_duration(0.01),
        disturbances=(D.Constant(channel="v", amplitude=5.0),),
    )
    clean = replace(sc, disturbances=())
    loop.run(sc, "ideal", controller=Spy())
    with_d = list(seen)
    seen.clear()
    loop.run(clean, "ideal", controller=Spy())
    # at t = 0 the two runs' measurements are identical: the disturbance is not in them
    numbers = [f for f in MEASUREMENT_FIELDS if f not in ("robot", "actuator", "mode")]
    a = np.array([with_d[0][f] for f in numbers], dtype=float)
    b = np.array([seen[0][f] for f in numbers], dtype=float)
    assert np.array_equal(a, b, equal_nan=True)
    # and after one step they differ only through the plant's response (v), as they must
    assert with_d[1]["v"] != seen[1]["v"]


def test_the_partial_trace_with_record_every_ends_at_the_last_recorded_good_sample():
    """record_every = 7: the samples are every 7th step; the trace ends at the last one
    before the failing step, finite, with the metadata of what was kept."""
    sc = replace(_pd(kp=1e8, kd=1e8), record_every=7, duration=0.1)
    with pytest.raises(DivergedError) as info:
        loop.run(sc)
    err, tr = info.value, info.value.trace
    k_last = ((err.step - 1) // 7) * 7  # the last recorded step whose state was good
    assert tr["t"][-1] == pytest.approx(k_last * sc.control_dt)
    assert np.array_equal(tr["t"], np.arange(len(tr)) * 7 * sc.control_dt)
    assert tr.meta["steps"] == k_last and tr.meta["status"] == "diverged"
    assert all(np.all(np.isfinite(tr[k])) for k in tr.names)


@pytest.mark.parametrize("plant,v", [("ideal", 2e6), ("mujoco", 150.0)])
def test_an_initial_state_outside_the_envelope_is_bad_input_not_divergence(plant, v):
    sc = replace(_pd(1.0, 1.0), initial=InitialState(v=v, omega=0.0))
    with pytest.raises(
        ConfigError,
        match=re.escape(
            f"initial: the {plant} plant cannot start there: speed {v:.4g} m/s outside"
        ),
    ):
        loop.run(sc, plant)


def test_mujoco_refuses_an_actuator_input_beyond_its_limit_at_that_step():
    """MuJoCo zeroes a control beyond mjMAXVAL (1e10) with a warning and carries on; the plant
    stops the run at that very step instead (an unlimited actuator, a 2e10 N m command at
    step 5)."""

    class Spike(Controller):
        name = "spike"

        def compute(self, m):
            return (2e10, 0.0) if m.step == 5 else (0.0, 0.0)

    sc = replace(_pd(1.0, 1.0), duration=0.1)
    with pytest.raises(DivergedError, match="beyond MuJoCo's 1e\\+10") as info:
        loop.run(sc, "mujoco", controller=Spike())
    assert info.value.step == 5 and len(info.value.trace) == 6  # steps 0..5 recorded

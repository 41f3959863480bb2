"""wmr.batch.measure: what the controllers of N runs see, on arrays of N.

:class:`BatchMeasurement` has the fields of :class:`wmr.api.Measurement`; the vectorized
geometry (sinc, angle wrapping, the arc step, eq. 32's pose error, the references) equals the
scalar functions a single run calls (:mod:`wmr.dynamics`, :mod:`wmr.scenario.references`) per run,
bit for bit (the same operations in the same order; NumPy's sin, cos and fmod are the C
library's here), for runs with different numbers in one batch.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from wmr.api import MEASUREMENT_FIELDS, Measurement
from wmr.batch.measure import (
    BatchMeasurement,
    CircleReferences,
    Scratch,
    VelocityReferences,
    arc_into,
    atan2_into,
    atan_into,
    pose_error_into,
    sinc_into,
    wrap_into,
)
from wmr.dynamics import arc_step, pose_error, sinc, wrap_angle
from wmr.scenario import presets
from wmr.scenario.references import CircleReference, VelocityReference

PI = math.pi
STATE = (
    "v",
    "omega",
    "x",
    "y",
    "theta",
    "wheel_speed_r",
    "wheel_speed_l",
    "tau_r_applied",
    "tau_l_applied",
)
VELOCITY = ("v_ref", "omega_ref", "v_ref_rate", "omega_ref_rate")
TRAJECTORY = ("x_r", "y_r", "theta_r", "v_r", "omega_r", "x_e", "y_e", "theta_e")


def _same(got: np.ndarray, want: list[float]) -> None:
    """Bit for bit (NaN where NaN)."""
    assert np.array_equal(got, np.array(want), equal_nan=True), (got.tolist(), want)


# --- BatchMeasurement ----------------------------------------------------------------------


@pytest.mark.parametrize("mode", ["velocity", "trajectory"])
def test_a_batch_measurement_has_the_measurement_s_fields_as_arrays_of_n(mode):
    robots = ("r0", "r1", "r2")
    m = BatchMeasurement(3, dt=0.002, robots=iter(robots), mode=mode, actuators=["a", "b", "c"])
    single = Measurement(dt=0.002, robot="r0", mode=mode)
    assert set(single.as_dict()) == set(MEASUREMENT_FIELDS)
    for name in MEASUREMENT_FIELDS:
        assert hasattr(m, name), name
    ours = STATE + (VELOCITY if mode == "velocity" else TRAJECTORY)
    other = TRAJECTORY if mode == "velocity" else VELOCITY
    arrays = [getattr(m, name) for name in ours]
    for arr in arrays:
        assert isinstance(arr, np.ndarray) and arr.dtype == float and arr.tolist() == [0.0] * 3
    for k, arr in enumerate(arrays):  # each its own array: writing one leaves the rest
        arr[1] = k + 1.0
    assert [getattr(m, name)[1] for name in ours] == [k + 1.0 for k in range(len(ours))]
    for name in other:
        assert getattr(m, name) is None, name
    assert (m.n, m.t, m.step, m.dt, m.mode) == (3, 0.0, 0, 0.002, mode)
    assert type(m.t) is float and type(m.step) is int
    assert m.robot == robots and m.actuator == ("a", "b", "c")
    assert BatchMeasurement(2, dt=0.001, robots=["r"] * 2, mode=mode).actuator is None
    with pytest.raises(AttributeError):
        m.extra = 1.0  # slots: the measurement's fields and n only


# --- atan, atan2 ---------------------------------------------------------------------------

# inputs at which NumPy's SIMD arctan / arctan2 and the C library's differ in the last bit on
# the machines measured (where they agree, exact and NumPy's give the same and both hold)
ATAN_X = [1.6974535404842794, -0.5052296182607583, -1.923646481416316, 0.0, 3.0]
ATAN2_Y = [-0.741675878409806, -1.1998900386196374, 0.3, 0.0]
ATAN2_X = [-1.607008119483333, -3.6249558968465143, 1.743497437238417, -1.0]


def test_atan_into_is_the_c_library_s_when_exact_else_numpy_s():
    x = np.array(ATAN_X)
    out = np.full(len(x), np.nan)
    atan_into(x, out, exact=True)
    _same(out, [math.atan(v) for v in ATAN_X])
    atan_into(x, out, exact=False)
    _same(out, np.arctan(x).tolist())


def test_atan2_into_is_the_c_library_s_when_exact_else_numpy_s():
    y, x = np.array(ATAN2_Y), np.array(ATAN2_X)
    out = np.full(len(x), np.nan)
    atan2_into(y, x, out, exact=True)
    _same(out, [math.atan2(a, b) for a, b in zip(ATAN2_Y, ATAN2_X, strict=True)])
    atan2_into(y, x, out, exact=False)
    _same(out, np.arctan2(y, x).tolist())


# --- sinc, wrap, arc ----------------------------------------------------------------------

SINC_X = [0.0, 1e-5, -5e-5, 9.99e-5, 1e-4, -1e-4, 1.5e-4, 0.3, -2.0, 10.0, PI]


@pytest.mark.parametrize(
    "xs",
    [SINC_X, [0.0, 2e-5, -3e-5], [0.5, -1.25, 1e-4], [0.0]],
    ids=["mixed", "all-small", "none-small", "zero"],
)
def test_sinc_into_is_dynamics_sinc_per_element(xs):
    out = np.full(len(xs), np.nan)
    s = Scratch(len(xs))
    sinc_into(np.array(xs), out, s)
    _same(out, [sinc(x) for x in xs])


WRAP_A = [
    0.0,
    1.0,
    -1.0,
    PI,
    -PI,
    3.0,
    -3.0,
    PI - 1e-12,
    -PI + 1e-12,
]
WRAP_FAR = [7.0, -7.0, 3 * PI, -3 * PI, 100.0, -250.5, 2 * PI, -2 * PI]


@pytest.mark.parametrize(
    "angles",
    [WRAP_A, WRAP_A + WRAP_FAR, [-3 * PI], [-3 * PI, 0.5], [PI, 3 * PI - 1e-9], [0.25, math.nan]],
    ids=["near", "far", "minus-3pi", "minus-3pi-mixed", "three-pi", "nan"],
)
def test_wrap_into_is_dynamics_wrap_angle_per_element(angles):
    # (|a + pi| = 2 pi exactly at a = -3 pi: the fmod branch gives pi, as the scalar does)
    out = np.full(len(angles), 0.5)
    s = Scratch(len(angles))
    wrap_into(np.array(angles), out, s)
    _same(out, [wrap_angle(a) for a in angles])
    assert all(-PI < w <= PI for w in out.tolist() if not math.isnan(w))


ARCS = [  # x, y, th, ds, dpsi: straight, tiny and large turns, backwards, spinning in place
    (0.0, 0.0, 0.0, 1.0, 0.0),
    (1.5, -2.0, 0.7, 0.3, 1e-5),
    (-1.0, 0.5, -2.5, 2.0, 1.2),
    (0.2, 0.1, 3.0, -0.5, -0.8),
    (0.0, 1.0, 1.0, 0.0, 2.0),
]


@pytest.mark.parametrize("in_place", [False, True])
def test_arc_into_is_dynamics_arc_step_per_run(in_place):
    x, y, th, ds, dpsi = (np.array(col) for col in zip(*ARCS, strict=True))
    want = [arc_step(*a) for a in ARCS]
    s = Scratch(len(ARCS))
    if in_place:
        ox, oy, oth = x, y, th
    else:
        ox, oy, oth = (np.full(len(ARCS), np.nan) for _ in range(3))
    arc_into(x, y, th, ds, dpsi, ox, oy, oth, s)
    _same(ox, [w[0] for w in want])
    _same(oy, [w[1] for w in want])
    _same(oth, [w[2] for w in want])


POSES = [  # robot pose, reference pose: errors small and large, angles that wrap
    ((0.0, 0.0, 0.0), (1.0, 0.5, 0.3)),
    ((1.2, -0.4, 2.9), (0.3, 1.1, -2.9)),
    ((-2.0, 3.0, -1.0), (-2.5, 2.0, 5.0)),
    ((0.5, 0.5, 12.0), (0.5, 0.5, -0.1)),
]


def test_pose_error_into_is_dynamics_pose_error_per_run():
    m = BatchMeasurement(len(POSES), dt=0.001, robots=[None] * len(POSES), mode="trajectory")
    for i, (pose, ref) in enumerate(POSES):
        m.x[i], m.y[i], m.theta[i] = pose
        m.x_r[i], m.y_r[i], m.theta_r[i] = ref
    before = [getattr(m, k).copy() for k in ("x", "y", "theta", "x_r", "y_r", "theta_r")]
    pose_error_into(m, Scratch(len(POSES)))
    want = [pose_error(*pose, *ref) for pose, ref in POSES]
    _same(m.x_e, [w[0] for w in want])
    _same(m.y_e, [w[1] for w in want])
    _same(m.theta_e, [w[2] for w in want])
    after = [getattr(m, k) for k in ("x", "y", "theta", "x_r", "y_r", "theta_r")]
    assert all(np.array_equal(a, b) for a, b in zip(before, after, strict=True))  # inputs kept


# --- references ----------------------------------------------------------------------------


def test_velocity_references_are_each_run_s_reference():
    base = presets.get("paper-velocity")
    refs = [
        VelocityReference(v=1.0, omega=0.5),
        VelocityReference(v=-0.5, omega=0.25, v_rate=0.1, omega_rate=-0.2),
        VelocityReference(v=2.0, omega=0.0, v_rate=-0.3, omega_rate=0.05),
    ]
    scenarios = [replace(base, reference=r) for r in refs]
    m = BatchMeasurement(3, dt=0.001, robots=[None] * 3, mode="velocity")
    at = VelocityReferences(scenarios, m)
    for t in (0.0, 0.001, 0.37, 2.5):
        at.at(t, m)
        want = [r.at(t) for r in refs]
        for k, name in enumerate(VELOCITY):
            _same(getattr(m, name), [w[k] for w in want])


def test_circle_references_are_each_run_s_reference_pose():
    base = presets.get("paper-circle")
    refs = [
        CircleReference(v=2.0, omega=1.0),
        CircleReference(v=1.5, omega=-0.4, pose0=(0.5, -1.0, 0.3)),
        CircleReference(v=0.8, omega=0.0, pose0=(-2.0, 1.0, -2.0)),  # a straight line
        CircleReference(v=1.0, omega=3e-5, pose0=(0.0, 0.0, 1.0)),  # sinc's Taylor branch
    ]
    scenarios = [replace(base, reference=r) for r in refs]
    m = BatchMeasurement(4, dt=0.001, robots=[None] * 4, mode="trajectory")
    at = CircleReferences(scenarios, m)
    assert at.shared is None
    _same(m.v_r, [r.v for r in refs])
    _same(m.omega_r, [r.omega for r in refs])
    for t in (0.0, 0.001, 0.9, 3.3):
        at.at(t, m)
        want = [r.pose(t) for r in refs]
        for k, name in enumerate(("x_r", "y_r", "theta_r")):
            _same(getattr(m, name), [w[k] for w in want])


def test_one_circle_shared_by_every_run_is_evaluated_as_the_single_run_does():
    base = presets.get("paper-circle")
    ref = CircleReference(v=1.5, omega=-0.4, pose0=(0.5, -1.0, 0.3))
    scenarios = [replace(base, reference=ref, name=f"s{i}") for i in range(3)]
    m = BatchMeasurement(3, dt=0.001, robots=[None] * 3, mode="trajectory")
    at = CircleReferences(scenarios, m)
    assert at.shared == ref
    _same(m.v_r, [1.5] * 3)
    _same(m.omega_r, [-0.4] * 3)
    for t in (0.0, 0.7, 2.0):
        at.at(t, m)
        x, y, th = ref.pose(t)
        _same(m.x_r, [x] * 3)
        _same(m.y_r, [y] * 3)
        _same(m.theta_r, [th] * 3)
    # one reference differing in a single number: not shared, and each run's own
    other = replace(ref, pose0=(0.5, -1.0, 0.31))
    mixed = [*scenarios, replace(base, reference=other)]
    m = BatchMeasurement(4, dt=0.001, robots=[None] * 4, mode="trajectory")
    at = CircleReferences(mixed, m)
    assert at.shared is None
    at.at(1.1, m)
    _same(m.theta_r, [r.pose(1.1)[2] for r in (ref, ref, ref, other)])
    _same(m.x_r, [r.pose(1.1)[0] for r in (ref, ref, ref, other)])


def test_a_batch_of_one_run_is_that_run_s_reference():
    ref = CircleReference(v=1.5, omega=-0.4, pose0=(0.5, -1.0, 0.3))
    m = BatchMeasurement(1, dt=0.001, robots=[None], mode="trajectory")
    at = CircleReferences([replace(presets.get("paper-circle"), reference=ref)], m)
    assert at.shared == ref
    at.at(0.8, m)
    assert (m.x_r[0], m.y_r[0], m.theta_r[0]) == ref.pose(0.8)
    vel = VelocityReference(v=2, omega=1, v_rate=1, omega_rate=0.5)  # integers, as TOML has them
    m = BatchMeasurement(1, dt=0.001, robots=[None], mode="velocity")
    at = VelocityReferences([replace(presets.get("paper-velocity"), reference=vel)], m)
    at.at(0.3, m)
    assert (m.v_ref[0], m.omega_ref[0], m.v_ref_rate[0], m.omega_ref_rate[0]) == vel.at(0.3)

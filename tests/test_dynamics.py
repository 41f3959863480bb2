"""The ideal model's pure functions and the ideal plant against closed-form solutions.

Tolerances: every number below is either float round-off (a few eps of the magnitudes
involved, accumulated over N steps) or a derived truncation bound; each is justified inline.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from scipy.integrate import quad

from wmr.dynamics import (
    arc_step,
    channel_to_wheel,
    pose_error,
    pose_from_error,
    sinc,
    wheel_to_channel,
    wrap_angle,
)
from wmr.plants import nominal_robot
from wmr.plants.ideal import IdealPlant
from wmr.scenario.params import PAPER_ROBOT

EPS = np.finfo(float).eps
R_WHEEL, R_HALF = PAPER_ROBOT.r, PAPER_ROBOT.R

torque = st.floats(-1e3, 1e3, allow_nan=False)
angle = st.floats(-1e6, 1e6, allow_nan=False)
coord = st.floats(-1e3, 1e3, allow_nan=False)
small_angle = st.floats(-4 * math.pi, 4 * math.pi, allow_nan=False)


# --- torque maps (eqs. 12-13) -----------------------------------------------------------------


@given(tau_r=torque, tau_l=torque)
def test_wheel_to_channel_inverts(tau_r, tau_l):
    tv, tw = wheel_to_channel(tau_r, tau_l, R_WHEEL, R_HALF)
    back_r, back_l = channel_to_wheel(tv, tw, R_WHEEL, R_HALF)
    # ~6 roundings, each <= eps of the largest wheel torque involved: 16 eps * scale is safe.
    scale = abs(tau_r) + abs(tau_l) + 1e-300
    assert back_r == pytest.approx(tau_r, abs=16 * EPS * scale)
    assert back_l == pytest.approx(tau_l, abs=16 * EPS * scale)


@given(tau_v=torque, tau_w=torque)
def test_channel_to_wheel_inverts(tau_v, tau_w):
    tr, tl = channel_to_wheel(tau_v, tau_w, R_WHEEL, R_HALF)
    back_v, back_w = wheel_to_channel(tr, tl, R_WHEEL, R_HALF)
    # Same round-off argument; tau_w / R is the largest intermediate of the omega channel.
    scale_v = abs(tau_v) + abs(tau_w) / R_HALF + 1e-300
    assert back_v == pytest.approx(tau_v, abs=16 * EPS * scale_v)
    assert back_w == pytest.approx(tau_w, abs=16 * EPS * scale_v * R_HALF)


def test_torque_maps_broadcast_over_arrays():
    rng = np.random.default_rng(1)
    tau_r, tau_l = rng.normal(0, 5, (2, 7, 3))
    tv, tw = wheel_to_channel(tau_r, tau_l, R_WHEEL, R_HALF)
    assert tv.shape == tw.shape == (7, 3)
    back_r, back_l = channel_to_wheel(tv, tw, R_WHEEL, R_HALF)
    # Element-wise round-off only (values O(10) N m): 1e-12 is ~500 eps of them.
    np.testing.assert_allclose(back_r, tau_r, rtol=0, atol=1e-12)
    np.testing.assert_allclose(back_l, tau_l, rtol=0, atol=1e-12)
    # Element-wise equal to the scalar map (the loop uses the scalar path).
    for i in range(7):
        for j in range(3):
            assert (tv[i, j], tw[i, j]) == wheel_to_channel(
                float(tau_r[i, j]), float(tau_l[i, j]), R_WHEEL, R_HALF
            )


def test_torque_maps_physics():
    # Equal wheel torques push straight ahead: tau_v = 2 tau / r, no yaw torque.
    tv, tw = wheel_to_channel(1.0, 1.0, R_WHEEL, R_HALF)
    assert tv == pytest.approx(2.0 / R_WHEEL, rel=1e-15) and tw == 0.0
    # Opposite wheel torques spin in place: tau_w = 2 tau R / r (right wheel forward: +yaw).
    tv, tw = wheel_to_channel(1.0, -1.0, R_WHEEL, R_HALF)
    assert tv == 0.0 and tw == pytest.approx(2.0 * R_HALF / R_WHEEL, rel=1e-15)
    assert tw > 0


# --- angles and pose error (eq. 32) -----------------------------------------------------------


@given(a=angle)
def test_wrap_angle_range_and_equivalence(a):
    w = wrap_angle(a)
    assert -math.pi < w <= math.pi
    # a - w must be a multiple of 2 pi. a + pi is rounded to ulp(|a|) <= 1.2e-10 for |a| <= 1e6
    # and n * TWO_PI carries n * 2.4e-16 * 2 pi <= 2.6e-10 from TWO_PI's own rounding: 1e-9.
    n = (a - w) / (2 * math.pi)
    assert abs(n - round(n)) * 2 * math.pi <= 1e-9
    # The array path agrees (both exact up to the same roundings; the boundary case aside).
    wa = float(wrap_angle(np.array([a]))[0])
    assert -math.pi < wa <= math.pi
    assert abs(math.remainder(wa - w, 2 * math.pi)) <= 1e-9


def test_wrap_angle_boundaries():
    assert wrap_angle(math.pi) == math.pi
    assert wrap_angle(-math.pi) == math.pi  # -pi is excluded from (-pi, pi]
    assert wrap_angle(0.0) == 0.0
    arr = wrap_angle(np.array([-math.pi, math.pi, 0.0, 2 * math.pi, -3 * math.pi]))
    assert np.all(arr > -math.pi) and np.all(arr <= math.pi)
    assert arr[0] == math.pi and arr[1] == math.pi
    # A point just inside the interval is left alone (to the rounding of a + pi - pi).
    assert wrap_angle(3.0) == pytest.approx(3.0, abs=4 * EPS * math.pi)
    assert wrap_angle(-3.0) == pytest.approx(-3.0, abs=4 * EPS * math.pi)


@given(x=coord, y=coord, th=small_angle, xr=coord, yr=coord, thr=small_angle)
def test_pose_error_and_pose_from_error_invert(x, y, th, xr, yr, thr):
    xe, ye, the = pose_error(x, y, th, xr, yr, thr)
    assert -math.pi < the <= math.pi
    # The rotation preserves distance (eq. 32 is a rigid change of frame).
    dist = math.hypot(xr - x, yr - y)
    # Round-off of a 2x2 rotation of vectors of size <= 2e3: ~8 eps * 2e3 = 4e-12.
    assert math.hypot(xe, ye) == pytest.approx(dist, abs=1e-11)
    px, py, pth = pose_from_error(xr, yr, thr, xe, ye, the)
    assert px == pytest.approx(x, abs=1e-11) and py == pytest.approx(y, abs=1e-11)
    # pth is th modulo 2 pi; |thr| <= 4 pi so the wrap rounding is ~1e-15.
    assert abs(math.remainder(pth - th, 2 * math.pi)) <= 1e-12


def test_pose_error_robot_frame_example():
    # Robot at the origin facing +y; the reference 1 m straight ahead of it, turned +0.3 rad.
    xe, ye, the = pose_error(0.0, 0.0, math.pi / 2, 0.0, 1.0, math.pi / 2 + 0.3)
    assert xe == pytest.approx(1.0, abs=1e-15)  # ahead = +x_e
    assert ye == pytest.approx(0.0, abs=1e-15)
    assert the == pytest.approx(0.3, abs=1e-15)
    # Reference to the robot's left = +y_e.
    xe, ye, _ = pose_error(0.0, 0.0, 0.0, 0.0, 2.0, 0.0)
    assert (xe, ye) == (0.0, 2.0)


def test_sinc():
    assert sinc(0.0) == 1.0
    for x in (1e-5, -3e-5, 1e-4, 0.1, 1.0, -2.5, math.pi):
        # Both branches: Taylor (|x| < 1e-4) truncates at x^4/120 < 1e-18; otherwise direct.
        assert sinc(x) == pytest.approx(math.sin(x) / x, rel=1e-15, abs=1e-16)


@given(
    x=coord, y=coord, th=small_angle, v=st.floats(-5, 5), w=st.floats(-5, 5), h=st.floats(1e-4, 2.0)
)
def test_arc_step_exact_for_constant_twist(x, y, th, v, w, h):
    px, py, pth = arc_step(x, y, th, v * h, w * h)
    # Closed-form unicycle under constant (v, w) for time h.
    if abs(w * h) > 1e-6:
        ex = x + v / w * (math.sin(th + w * h) - math.sin(th))
        ey = y - v / w * (math.cos(th + w * h) - math.cos(th))
    else:
        # |w h| <= 1e-6: the chord along the mid-heading; its length v h sinc(w h / 2) differs
        # from v h by v h (w h)^2 / 24 <= 10 * 1e-12 / 24 < 1e-12.
        ex, ey = x + v * h * math.cos(th + w * h / 2), y + v * h * math.sin(th + w * h / 2)
    # Round-off: the closed form divides by w (cancellation in sin differences scales as
    # eps * |v / w|); with |v / w| <= 5 / (1e-6 / 2) that is <= 2e-9, and |x| <= 1e3 adds 1e-13.
    tol = 1e-12 + 8 * EPS * (abs(x) + abs(y) + (abs(v / w) if w else 0.0) + abs(v * h))
    assert px == pytest.approx(ex, abs=max(tol, 1e-11))
    assert py == pytest.approx(ey, abs=max(tol, 1e-11))
    assert pth == th + w * h


# --- the ideal plant: closed forms under constant wheel torques -------------------------------


def _run_plant(tau_r, tau_l, pose, v0, w0, steps, dt=1e-3, disturbances=()):
    plant = IdealPlant(nominal_robot(), dt, disturbances)
    plant.reset(pose, v0, w0)
    out = np.empty((steps + 1, 6))
    out[0] = (plant.t, plant.x, plant.y, plant.theta, plant.v, plant.omega)
    for k in range(steps):
        plant.step(tau_r, tau_l)
        out[k + 1] = (plant.t, plant.x, plant.y, plant.theta, plant.v, plant.omega)
    return out


def test_ideal_plant_constant_torques_velocity_and_heading():
    robot = nominal_robot()
    tau_r, tau_l = 0.3, -0.1  # [N m]
    tau_v, tau_w = wheel_to_channel(tau_r, tau_l, robot.r, robot.R)
    v0, w0, th0 = 0.4, -0.7, 0.25
    out = _run_plant(tau_r, tau_l, (1.0, -2.0, th0), v0, w0, steps=5000)
    t, v, w, th = out[:, 0], out[:, 4], out[:, 5], out[:, 3]
    # The time grid is k * dt exactly (no accumulated rounding in t).
    np.testing.assert_array_equal(t, np.arange(5001) * 1e-3)
    # v, omega are sums of 5000 identical increments: round-off <= 5000 * eps * |v| ~ 1e-12.
    np.testing.assert_allclose(v, v0 + tau_v * t / robot.m_v, rtol=0, atol=1e-11)
    np.testing.assert_allclose(w, w0 + tau_w * t / robot.m_w, rtol=0, atol=1e-11)
    # theta: exact ds/dpsi per step (quadratic in h), sum of 5000 terms: same round-off bound.
    np.testing.assert_allclose(
        th, th0 + w0 * t + tau_w * t**2 / (2 * robot.m_w), rtol=0, atol=1e-11
    )


def test_ideal_plant_circle_is_exact():
    # tau_w = 0 and zero net force: v, omega constant, path a circle of radius v / w.
    v0, w0, th0 = 1.5, 0.8, -0.4
    x0, y0 = 0.5, 1.0
    out = _run_plant(0.0, 0.0, (x0, y0, th0), v0, w0, steps=20000)  # 20 s = 2.5 laps
    t, x, y, th = out[:, 0], out[:, 1], out[:, 2], out[:, 3]
    rad = v0 / w0
    cx, cy = x0 - rad * math.sin(th0), y0 + rad * math.cos(th0)
    # arc_step is exact for constant twist: only round-off accumulated over 2e4 steps on
    # coordinates of size ~3 m: 2e4 * 4 eps * 3 ~ 5e-11.
    np.testing.assert_allclose(np.hypot(x - cx, y - cy), abs(rad), rtol=0, atol=1e-10)
    np.testing.assert_allclose(x, x0 + rad * (np.sin(th0 + w0 * t) - math.sin(th0)), atol=1e-10)
    np.testing.assert_allclose(y, y0 - rad * (np.cos(th0 + w0 * t) - math.cos(th0)), atol=1e-10)
    np.testing.assert_allclose(out[:, 4], v0, rtol=0, atol=0)
    np.testing.assert_allclose(th, th0 + w0 * t, rtol=0, atol=1e-11)


def _quad_position(v0, a, th0, w0, alpha, t):
    """x, y by adaptive quadrature of x' = v cos th, y' = v sin th (error ~1e-12)."""

    def vx(s):
        return (v0 + a * s) * math.cos(th0 + w0 * s + 0.5 * alpha * s * s)

    def vy(s):
        return (v0 + a * s) * math.sin(th0 + w0 * s + 0.5 * alpha * s * s)

    return (
        quad(vx, 0, t, epsabs=1e-12, epsrel=1e-12, limit=200)[0],
        quad(vy, 0, t, epsabs=1e-12, epsrel=1e-12, limit=200)[0],
    )


@pytest.mark.parametrize("tau_r, tau_l", [(0.2, 0.2), (0.25, 0.1)])
def test_ideal_plant_accelerating_pose_matches_quadrature(tau_r, tau_l):
    robot = nominal_robot()
    tau_v, tau_w = wheel_to_channel(tau_r, tau_l, robot.r, robot.R)
    a, alpha = tau_v / robot.m_v, tau_w / robot.m_w
    v0, w0, th0, T = 0.5, 1.0, 0.3, 8.0
    errs = []
    for dt in (2e-3, 1e-3):
        n = int(round(T / dt))
        out = _run_plant(tau_r, tau_l, (0.0, 0.0, th0), v0, w0, steps=n, dt=dt)
        idx = np.linspace(0, n, 9).astype(int)
        err = 0.0
        for i in idx:
            qx, qy = _quad_position(v0, a, th0, w0, alpha, out[i, 0])
            err = max(err, math.hypot(out[i, 1] - qx, out[i, 2] - qy))
        # arc_step with the step's exact ds, dpsi has local error i h^3 (a w - alpha v) / 12
        # (Taylor expansion of the arc vs the true path); a w - alpha v = a w0 - alpha v0 is
        # constant here, so the global error is at most T h^2 |a w0 - alpha v0| / 12 (the
        # local errors rotate with the heading and partly cancel, never add beyond this).
        bound = T * dt**2 * abs(a * w0 - alpha * v0) / 12 + 1e-11
        assert err <= bound
        errs.append(err)
    # Second order in h: halving dt quarters the error (ratio 4 up to O(h) corrections).
    assert 3.5 < errs[0] / errs[1] < 4.5

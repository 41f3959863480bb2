"""The paper's ideal model as pure functions (paper Sections 2 and 5; docs/design.md "Notation and
the reduced model").

All functions work on Python floats and, where noted, broadcast over NumPy arrays, so studies
can vectorize over runs. The closed loop itself calls the scalar versions on its hot path.
"""

from __future__ import annotations

import math

import numpy as np

TWO_PI = 2.0 * math.pi


def wheel_to_channel(tau_r, tau_l, r: float, R: float):
    """Wheel torques [N m] -> channel forces ``(tau_v [N], tau_w [N m])`` (eqs. 12-13).

    ``tau_v = (tau_r + tau_l) / r``, ``tau_w = (tau_r - tau_l) R / r``. Broadcasts.
    """
    return (tau_r + tau_l) / r, (tau_r - tau_l) * R / r


def channel_to_wheel(tau_v, tau_w, r: float, R: float):
    """Channel forces ``(tau_v [N], tau_w [N m])`` -> wheel torques ``(tau_r, tau_l)`` [N m].

    The inverse of :func:`wheel_to_channel` (eqs. 12-13 solved for the wheels)::

        tau_r = (r / 2) (tau_v + tau_w / R)
        tau_l = (r / 2) (tau_v - tau_w / R)

    with ``r`` the wheel radius [m] and ``R`` half the track width [m]: a force ``tau_v`` is
    shared equally by the wheels, a yaw torque ``tau_w`` is a pair of opposite wheel forces
    ``tau_w / (2 R)`` at the contact points. Broadcasts. Public as
    :func:`wmr.channel_to_wheel` and :func:`wmr.api.channel_to_wheel`; the loop applies it to
    the output of a controller with ``outputs = "channels"`` (:class:`wmr.api.Controller`).
    """
    half_r = 0.5 * r
    return half_r * (tau_v + tau_w / R), half_r * (tau_v - tau_w / R)


def wrap_angle(a):
    """Wrap an angle [rad] to (-pi, pi]. Broadcasts."""
    if isinstance(a, np.ndarray):
        w = np.remainder(a + math.pi, TWO_PI) - math.pi
        return np.where(w == -math.pi, math.pi, w)
    w = math.fmod(a + math.pi, TWO_PI)
    if w <= 0.0:
        w += TWO_PI
    return w - math.pi


def sinc(x: float) -> float:
    """``sin(x) / x`` with ``sinc(0) = 1`` (unnormalized; eq. 35)."""
    if abs(x) < 1e-4:
        return 1.0 - x * x / 6.0  # Taylor: next term x^4/120 < 1e-18, below float precision
    return math.sin(x) / x


def pose_error(x: float, y: float, th: float, x_r: float, y_r: float, th_r: float):
    """Tracking error in the robot frame (eq. 32), with ``th_e`` wrapped to (-pi, pi]."""
    c = math.cos(th)
    s = math.sin(th)
    dx = x_r - x
    dy = y_r - y
    return c * dx + s * dy, -s * dx + c * dy, wrap_angle(th_r - th)


def pose_from_error(x_r: float, y_r: float, th_r: float, x_e: float, y_e: float, th_e: float):
    """The robot pose whose error (eq. 32) against the reference pose is ``(x_e, y_e, th_e)``."""
    th = th_r - th_e
    c = math.cos(th)
    s = math.sin(th)
    return x_r - (c * x_e - s * y_e), y_r - (s * x_e + c * y_e), th


def arc_step(x: float, y: float, th: float, ds: float, dpsi: float):
    """Advance a unicycle pose along an arc of length ``ds`` [m] turning by ``dpsi`` [rad].

    Exact for constant (v, omega) over the step; with varying velocities and the step's exact
    ``ds = integral(v)``, ``dpsi = integral(omega)`` the local error is O(dt^3).
    """
    half = 0.5 * dpsi
    chord = ds * sinc(half)
    mid = th + half
    return x + chord * math.cos(mid), y + chord * math.sin(mid), th + dpsi

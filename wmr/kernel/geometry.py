"""The unicycle's geometry, compiled: the scalar formulas of :mod:`wmr.dynamics` with the same
operations in the same order (so the same bits)."""

from __future__ import annotations

import math

import numpy as np

from wmr.kernel.jit import njit

PI = math.pi
TWO_PI = 2.0 * math.pi


@njit(inline="always")
def sinc(x: float) -> float:
    """:func:`wmr.dynamics.sinc`: ``sin(x) / x``, ``1 - x^2 / 6`` below ``|x| = 1e-4``."""
    if abs(x) < 1e-4:
        return 1.0 - x * x / 6.0
    return math.sin(x) / x


@njit(inline="always")
def wrap(a: float) -> float:
    """:func:`wmr.dynamics.wrap_angle` of a float: to (-pi, pi] [rad]."""
    w = np.fmod(a + PI, TWO_PI)
    if w <= 0.0:
        w += TWO_PI
    return w - PI


@njit(inline="always")
def arc_step(x: float, y: float, th: float, ds: float, dpsi: float):
    """:func:`wmr.dynamics.arc_step`: the pose after an arc of length ``ds`` [m] turning by
    ``dpsi`` [rad]."""
    half = 0.5 * dpsi
    chord = ds * sinc(half)
    mid = th + half
    return x + chord * math.cos(mid), y + chord * math.sin(mid), th + dpsi


@njit(inline="always")
def pose_error(x: float, y: float, th: float, x_r: float, y_r: float, th_r: float):
    """:func:`wmr.dynamics.pose_error`: eq. 32 in the robot frame, ``th_e`` wrapped."""
    c = math.cos(th)
    s = math.sin(th)
    dx = x_r - x
    dy = y_r - y
    return c * dx + s * dy, -s * dx + c * dy, wrap(th_r - th)

"""Controllers: the velocity loop of eq. 22 and the kinematic tracking laws of Section 5.

The velocity loop sees only ``e = integral(v - v_d)`` and ``e' = v - v_d`` (and the observer's
estimate); the tracking laws see only the pose error of eq. 32 and the reference velocities.
"""

from __future__ import annotations

import math

import numpy as np

from wmr.control.plugins import Registry, thaw
from wmr.dynamics import sinc
from wmr.scenario.params import TRACKING_LAWS, TrackingParams

TWO_OVER_PI = 2.0 / math.pi


def velocity_loop(kp: float, kd: float, e: float, de: float, delta_hat: float) -> float:
    """Eq. 22 (the sign convention of docs/design.md): ``tau = -(kp e + kd e') + delta_hat``.

    With ``m e'' = tau - delta`` the closed loop is ``m e'' + kd e' + kp e = delta_hat - delta``.
    """
    return delta_hat - (kp * e + kd * de)


def make_paper_law(rho1: float, rho2: float, rho3: float):
    """Eqs. 34-35 with gains ``rho`` as a law ``(x_e, y_e, th_e, v_r, w_r) -> (v_c, w_c)``
    ([m, m, rad, m/s, rad/s] -> [m/s, rad/s]), from the wrapped pose error."""

    def paper(x_e: float, y_e: float, th_e: float, v_r: float, w_r: float):
        v_c = v_r * math.cos(th_e) + rho1 * TWO_OVER_PI * math.atan(x_e)
        w_c = (
            w_r
            + rho2 * v_r * y_e / (1.0 + x_e * x_e + y_e * y_e) * sinc(th_e)
            + rho3 * TWO_OVER_PI * math.atan(th_e)
        )
        return v_c, w_c

    paper.kernel = ("paper", rho1, rho2, rho3)  # what the compiled loop would run instead
    return paper


def make_kanayama_law(kx: float, ky: float, kth: float):
    """Kanayama et al. (1990), the paper's ref. [2], as a law like :func:`make_paper_law`:
    ``v = v_r cos th_e + Kx x_e``, ``w = w_r + v_r (Ky y_e + Kth sin th_e)``."""

    def kanayama(x_e: float, y_e: float, th_e: float, v_r: float, w_r: float):
        return (v_r * math.cos(th_e) + kx * x_e, w_r + v_r * (ky * y_e + kth * math.sin(th_e)))

    kanayama.kernel = ("kanayama", kx, ky, kth)  # what the compiled loop would run instead
    return kanayama


def paper_law(
    x_e: float,
    y_e: float,
    th_e: float,
    v_r: float,
    w_r: float,
    rho1: float,
    rho2: float,
    rho3: float,
):
    """Eqs. 34-35: ``(v_c [m/s], w_c [rad/s])`` from the wrapped pose error."""
    return make_paper_law(rho1, rho2, rho3)(x_e, y_e, th_e, v_r, w_r)


def kanayama_law(
    x_e: float, y_e: float, th_e: float, v_r: float, w_r: float, kx: float, ky: float, kth: float
):
    """Kanayama's law (see :func:`make_kanayama_law`) with gains ``(Kx, Ky, Kth)``."""
    return make_kanayama_law(kx, ky, kth)(x_e, y_e, th_e, v_r, w_r)


#: Tracking laws by ``controller.law``: the built-ins are built from the scenario's ``rho``,
#: plug-ins (:class:`wmr.api.TrackingLaw`) from ``[controller.params]``.
LAWS = Registry("controller.law", {"__call__": 5})
LAWS.register("paper", lambda rho: make_paper_law(*rho))
LAWS.register("kanayama", lambda rho: make_kanayama_law(*rho))
assert LAWS.names == TRACKING_LAWS


def make_law(tracking: TrackingParams, path=()):
    """The tracking law of ``tracking`` as a callable ``(x_e, y_e, th_e, v_r, w_r) -> (v_c,
    w_c)``: a built-in with ``tracking.rho``, or the plug-in built with its params."""
    kwargs = {"rho": tracking.rho} if tracking.law in LAWS.names else thaw(tracking.params)
    return LAWS.build(tracking.law, kwargs, path)


def lyapunov_v3(x_e, y_e, th_e, rho2: float):
    """``V3 = rho2 log(1 + x_e^2 + y_e^2) + th_e^2`` (eq. 36). Broadcasts over arrays."""
    return rho2 * np.log1p(x_e * x_e + y_e * y_e) + th_e * th_e


def lyapunov_v3_rate(x_e, y_e, th_e, rho1: float, rho2: float, rho3: float):
    """``V3'`` along the kinematic closed loop (33)-(35) with perfect velocity tracking,
    including the ``rho1`` the paper's eq. 37 drops (docs/design.md "Trajectory tracking"). Always
    <= 0."""
    return -4.0 * rho1 * rho2 / math.pi * x_e * np.arctan(x_e) / (
        1.0 + x_e * x_e + y_e * y_e
    ) - 4.0 * rho3 / math.pi * th_e * np.arctan(th_e)

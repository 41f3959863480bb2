"""A look-ahead tracking law
=========================

A feedback-linearising tracking law (a look-ahead point), written only against :mod:`wmr.api`.

The paper's law (eqs. 34-35) is Lyapunov-designed. This one linearises the unicycle exactly: the
point p = P + b (cos theta, sin theta) a distance b [m] ahead of the axle midpoint P moves as
p' = Rot(theta) (v, b omega), which is invertible for b != 0. Asking it to follow the same point of
the reference robot (eq. 31) with the error decaying at rate k [1/s]::

    Rot(theta) (v_c, b omega_c) = p_r' + k (p_r - p)   =>   (p_r - p)' = -k (p_r - p)

gives, in the robot frame of the pose error (eq. 32: x_e, y_e [m], theta_e [rad]) with the
reference speeds v_r [m/s], omega_r [rad/s] and the point error (ex, ey) = Rot(theta)^T (p_r - p)::

    ex = x_e + b (cos theta_e - 1),          ey = y_e + b sin theta_e
    v_c = v_r cos theta_e - b omega_r sin theta_e + k ex                      [m/s]
    omega_c = (v_r sin theta_e + b omega_r cos theta_e + k ey) / b            [rad/s]

With perfect velocity tracking ``|p_r - p| = |p_r - p|(0) exp(-k t)`` exactly; the heading is the
zero dynamics, theta_e' = omega_r (1 - cos theta_e) - (v_r / b) sin theta_e, stable at
theta_e = 0 for v_r / b > 0 (driving forward, b > 0), so the pose error goes to zero too.

    [controller]               # in a scenario TOML beside this file (trajectory mode)
    law = "lookahead_law:LookAheadLaw"
    [controller.params]
    b = 1.0                    # look-ahead distance [m]
    k = 0.3                    # decay rate of the point error [1/s]
"""

import math

from wmr.api import TrackingLaw


class LookAheadLaw(TrackingLaw):
    """``(v_c, omega_c)`` that make the look-ahead point's error decay as ``exp(-k t)``."""

    def __init__(self, b: float, k: float):
        for name, value in (("b", b), ("k", k)):
            if (
                isinstance(value, bool)
                or not isinstance(value, (int, float))
                or not 0.0 < value < math.inf
            ):
                raise ValueError(f"{name}: expected a number > 0, got {value!r}")
        self.b, self.k = float(b), float(k)

    def __call__(self, x_e, y_e, theta_e, v_r, omega_r):
        b, k = self.b, self.k
        c, s = math.cos(theta_e), math.sin(theta_e)
        ex = x_e + b * (c - 1.0)
        ey = y_e + b * s
        return (v_r * c - b * omega_r * s + k * ex, (v_r * s + b * omega_r * c + k * ey) / b)

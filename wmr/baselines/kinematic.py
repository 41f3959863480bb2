"""The trajectory-mode outer loop of the baselines: an LQR on the unicycle's tracking-error
dynamics linearized about the reference (the paper's cascade: a kinematic layer feeding
velocity commands to the velocity loop, which here is the baseline's own).

With the pose error of eq. 32 and the corrections ``u1 = v_r cos(theta_e) - v``,
``u2 = omega_r - omega`` of the robot's speeds, the error dynamics (Kanayama et al. 1990)

    x_e' = omega y_e + u1,   y_e' = -omega x_e + v_r sin(theta_e),   theta_e' = u2

linearized about zero error and the reference speeds ``(v_r, omega_r)`` are

    d/dt [x_e, y_e, theta_e] = A [x_e, y_e, theta_e] + B [u1, u2],
    A = [[0, omega_r, 0], [-omega_r, 0, v_r], [0, 0, 0]],   B = [[1, 0], [0, 0], [0, 1]],

controllable unless ``v_r = omega_r = 0``. Discretized exactly (ZOH at control_dt), the
discrete Riccati equation (scipy.linalg.solve_discrete_are) with ``Q = diag(q_pose)``,
``R = diag(r_twist)`` gives ``u = -K [x_e, y_e, theta_e]`` and the commands

    v_c = v_r cos(theta_e) - u1   [m/s],     omega_c = omega_r - u2   [rad/s].

The gain is scheduled on ``(v_r, omega_r)``: designed at reset for the run's reference (the
circle's speeds are constant, so one gain serves the whole run).
"""

from __future__ import annotations

import math

import numpy as np
from scipy.linalg import expm, solve_discrete_are


def linearized(v_r: float, omega_r: float, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """The exact ZOH discretization ``(A_d, B_d)`` of the linearized error dynamics [dt: s]."""
    a = np.array([[0.0, omega_r, 0.0], [-omega_r, 0.0, v_r], [0.0, 0.0, 0.0]])
    b = np.array([[1.0, 0.0], [0.0, 0.0], [0.0, 1.0]])
    big = np.zeros((5, 5))
    big[:3, :3] = a
    big[:3, 3:] = b
    phi = expm(big * dt)
    return phi[:3, :3], phi[:3, 3:]


def dlqr(a: np.ndarray, b: np.ndarray, q: np.ndarray, r: np.ndarray):
    """``(K, P)``: the discrete LQR gain ``K = (R + B'PB)^-1 B'PA`` and the DARE's ``P``."""
    p = solve_discrete_are(a, b, q, r)
    k = np.linalg.solve(r + b.T @ p @ b, b.T @ p @ a)
    return k, p


class KinematicLQR:
    """``law(x_e, y_e, theta_e) -> (v_c, omega_c)`` for the reference speeds given to
    :meth:`design` (weights: :class:`wmr.baselines._params.KinematicWeights`)."""

    def __init__(self, q_pose, r_twist, dt: float):
        self.q = np.diag(np.asarray(q_pose, dtype=float))
        self.r = np.diag(np.asarray(r_twist, dtype=float))
        self.dt = dt
        self.gain = None

    def design(self, v_r: float, omega_r: float):
        """The closure of the commands for ``(v_r [m/s], omega_r [rad/s])``."""
        from wmr.errors import ConfigError

        if v_r == 0.0 and omega_r == 0.0:
            raise ConfigError(
                "reference: the baselines' kinematic LQR needs v_r or omega_r != 0 "
                "(the linearized error dynamics are uncontrollable at rest)"
            )
        k, _ = dlqr(*linearized(v_r, omega_r, self.dt), self.q, self.r)
        self.gain = k
        (k11, k12, k13), (k21, k22, k23) = k.tolist()
        cos = math.cos

        def law(x_e: float, y_e: float, th_e: float):
            u1 = -(k11 * x_e + k12 * y_e + k13 * th_e)
            u2 = -(k21 * x_e + k22 * y_e + k23 * th_e)
            return v_r * cos(th_e) - u1, omega_r - u2

        return law

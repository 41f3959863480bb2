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

The commands use the reference's speeds of the step, and the gain is scheduled on them: designed
at reset for the reference's ``(v_r, omega_r)``, and designed again, at the step's speeds, each
time they have moved more than ``schedule = (dv [m/s], dw [rad/s])`` from those of the gain in
use (a circle's speeds are constant, so one gain serves its whole run; a figure-eight's or a
spline's change along the path). At rest (``v_r = omega_r = 0``) the error dynamics are not
controllable and no gain is; the design there is that of ``(dv, 0)``, the nearest scheduled
point that is (driving at ``dv`` straight), so that a path may start or end at rest.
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

    def __init__(self, q_pose, r_twist, dt: float, schedule=(0.05, 0.05)):
        self.q = np.diag(np.asarray(q_pose, dtype=float))
        self.r = np.diag(np.asarray(r_twist, dtype=float))
        self.dt = dt
        self.schedule = (float(schedule[0]), float(schedule[1]))
        self.gain = None  # the gain in use [1/s, 1/s, m/s/rad; 1/(m s), 1/(m s), 1/s]
        self.designs = 0  # how many gains the run has designed (the schedule's points)

    def gain_at(self, v_r: float, omega_r: float) -> np.ndarray:
        """The LQR gain ``K`` (2 x 3) of the linearization about ``(v_r [m/s], omega_r
        [rad/s])``; at rest, that of ``(dv, 0)`` (module docstring)."""
        if v_r == 0.0 and omega_r == 0.0:
            v_r = self.schedule[0]
        k, _ = dlqr(*linearized(v_r, omega_r, self.dt), self.q, self.r)
        return k

    def design(self, v_r: float, omega_r: float):
        """``law(x_e, y_e, theta_e, v_r, omega_r) -> (v_c [m/s], omega_c [rad/s])``, the commands
        of a run whose reference starts at ``(v_r [m/s], omega_r [rad/s])``, its gain scheduled
        on the step's reference speeds (module docstring)."""
        self.gain = self.gain_at(v_r, omega_r)
        self.designs = 1
        (k11, k12, k13), (k21, k22, k23) = self.gain.tolist()
        v_s, w_s = v_r, omega_r  # the speeds of the gain in use
        dv, dw = self.schedule
        cos = math.cos

        def law(x_e: float, y_e: float, th_e: float, v_r: float, omega_r: float):
            nonlocal k11, k12, k13, k21, k22, k23, v_s, w_s
            if abs(v_r - v_s) > dv or abs(omega_r - w_s) > dw:  # two compares per step
                v_s, w_s = v_r, omega_r
                self.gain = self.gain_at(v_r, omega_r)
                self.designs += 1
                (k11, k12, k13), (k21, k22, k23) = self.gain.tolist()
            u1 = -(k11 * x_e + k12 * y_e + k13 * th_e)
            u2 = -(k21 * x_e + k22 * y_e + k23 * th_e)
            return v_r * cos(th_e) - u1, omega_r - u2

        return law

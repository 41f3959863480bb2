"""A wheel-speed PD controller, and its batch form
===============================================

A whole controller written only against :mod:`wmr.api`: a PD on each wheel's speed toward the
wheel speeds of the velocity reference, ``w_d = (v_ref +- R omega_ref) / r``, ``tau = kp (w_d -
w) - kd (w - w_prev) / dt`` [N m]. :class:`WheelPDBatch` is the same controller for the N runs
of a batch at once (a :class:`wmr.api.BatchController`): the same lines on arrays of N, each
run's gains a column. ``WheelPD.batch`` hands it to :func:`wmr.batch.run` and ``wmr sweep``,
which then call it once per control step for all runs, the plants' physics compiled. The
conversion: per-run numbers (gains, ``m.robot``'s ``r`` and ``R``) and the state become arrays
of N, ``compute`` returns two arrays; each batched run is its single run bit for bit (the same
IEEE operations in the same order: tests/test_batch_form.py). Scenario: wheel_pd.toml.
"""

import numpy as np

from wmr.api import BatchController, Controller


class WheelPD(Controller):
    """``tau = kp (w_d - w) - kd w'`` per wheel [N m], ``w_d`` from ``(v_ref, omega_ref)``."""

    name, modes = "wheel-pd", ("velocity",)

    def __init__(self, kp: float = 0.05, kd: float = 0.0005):
        self.kp, self.kd = float(kp), float(kd)

    def reset(self, m) -> None:
        self.inv_r, self.R = 1.0 / m.robot.r, m.robot.R
        self.prev_r, self.prev_l = m.wheel_speed_r, m.wheel_speed_l

    def compute(self, m):
        wd_r = (m.v_ref + self.R * m.omega_ref) * self.inv_r
        wd_l = (m.v_ref - self.R * m.omega_ref) * self.inv_r
        w_r, w_l, k = m.wheel_speed_r, m.wheel_speed_l, self.kd / m.dt
        tau_r = self.kp * (wd_r - w_r) - k * (w_r - self.prev_r)
        tau_l = self.kp * (wd_l - w_l) - k * (w_l - self.prev_l)
        self.prev_r, self.prev_l = w_r, w_l
        return tau_r, tau_l

    @classmethod
    def batch(cls, params: list[dict]):
        return WheelPDBatch([cls(**p) for p in params])  # each run's gains, as it builds them


class WheelPDBatch(BatchController):
    """:class:`WheelPD` for N runs (``runs[i]``: run i's single controller, for its gains)."""

    name, modes = "wheel-pd", ("velocity",)

    def __init__(self, runs: list[WheelPD]):
        self.kp, self.kd = np.array([c.kp for c in runs]), np.array([c.kd for c in runs])

    def reset(self, m) -> None:
        self.inv_r, self.R = 1.0 / m.robot.r, m.robot.R
        self.prev_r, self.prev_l = m.wheel_speed_r.copy(), m.wheel_speed_l.copy()  # m changes

    def compute(self, m):
        wd_r = (m.v_ref + self.R * m.omega_ref) * self.inv_r
        wd_l = (m.v_ref - self.R * m.omega_ref) * self.inv_r
        w_r, w_l, k = m.wheel_speed_r, m.wheel_speed_l, self.kd / m.dt
        tau_r = self.kp * (wd_r - w_r) - k * (w_r - self.prev_r)
        tau_l = self.kp * (wd_l - w_l) - k * (w_l - self.prev_l)
        self.prev_r[:], self.prev_l[:] = w_r, w_l
        return tau_r, tau_l

"""The paper's ideal model: unicycle kinematics (eq. 8, d = 0) and reduced dynamics (12)-(13).

Between control steps the wheel torques are held (zero-order hold). The velocity dynamics are
linear in the held torque and the disturbance, so they are integrated exactly using the
disturbance's closed-form antiderivatives:

    v(t_k + h) = v_k + (tau_v h - [F1(t_k + h) - F1(t_k)]) / m_v
    s_k(h) = integral_0^h v = v_k h + tau_v h^2 / (2 m_v) - [F2(t_k+h) - F2(t_k) - F1(t_k) h] / m_v

and the same for omega and the heading increment psi. The pose then follows the arc with the
step's exact arc length and turn (:func:`wmr.dynamics.arc_step`): exact when v and omega are
constant over the step, O(h^3) locally otherwise.
"""

from __future__ import annotations

from wmr.disturbances import split_channels
from wmr.dynamics import arc_step
from wmr.params import RobotParams
from wmr.plants.base import Plant


class IdealPlant(Plant):
    """Ideal-model plant. ``disturbances``: disturbance specs; ``events``: payload events."""

    name = "ideal"

    def __init__(self, robot: RobotParams, dt: float, disturbances=(), events=()):
        super().__init__(robot, dt, events)
        self._sig_v, self._sig_w = split_channels(disturbances)
        self._k = 0
        self._inv_mv = 1.0 / robot.m_v
        self._inv_mw = 1.0 / robot.m_w
        self._inv_r = 1.0 / robot.r
        self._R_over_r = robot.R / robot.r
        self._f1v = self._f2v = self._f1w = self._f2w = 0.0

    def reset(self, pose, v, omega) -> None:
        self._k = 0
        self._reset_events()
        self._inv_mv = 1.0 / self.robot.m_v
        self.t = 0.0
        self.x, self.y, self.theta = (float(p) for p in pose)
        self.v = float(v)
        self.omega = float(omega)
        self.d_v, self._f1v, self._f2v = self._sig_v.eval(0.0)
        self.d_w, self._f1w, self._f2w = self._sig_w.eval(0.0)

    def _add_mass(self, mass: float) -> None:
        # A point mass at P: m_v grows by the mass, m_w is unchanged (zero lever arm).
        self._inv_mv = 1.0 / (self.robot.m_v + self.payload)

    def step(self, tau_r: float, tau_l: float) -> None:
        if self._next_event != -1:
            self._due_events(self._k)
        h = self.dt
        self._k += 1
        t1 = self._k * h  # exact multiples: no accumulated rounding in t over long runs
        tau_v = (tau_r + tau_l) * self._inv_r
        tau_w = (tau_r - tau_l) * self._R_over_r
        v0 = self.v
        w0 = self.omega
        ds = v0 * h + 0.5 * tau_v * h * h * self._inv_mv
        dpsi = w0 * h + 0.5 * tau_w * h * h * self._inv_mw
        dv = tau_v * h * self._inv_mv
        dw = tau_w * h * self._inv_mw
        if not self._sig_v.zero:
            d, f1, f2 = self._sig_v.eval(t1)
            dv -= (f1 - self._f1v) * self._inv_mv
            ds -= (f2 - self._f2v - self._f1v * h) * self._inv_mv
            self.d_v, self._f1v, self._f2v = d, f1, f2
        if not self._sig_w.zero:
            d, f1, f2 = self._sig_w.eval(t1)
            dw -= (f1 - self._f1w) * self._inv_mw
            dpsi -= (f2 - self._f2w - self._f1w * h) * self._inv_mw
            self.d_w, self._f1w, self._f2w = d, f1, f2
        self.x, self.y, self.theta = arc_step(self.x, self.y, self.theta, ds, dpsi)
        self.v = v0 + dv
        self.omega = w0 + dw
        self.t = t1

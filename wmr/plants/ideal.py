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
from wmr.errors import ConfigError
from wmr.dynamics import arc_step
from wmr.params import RobotParams
from wmr.plants.base import Plant, envelope_cause

#: The ideal plant's envelope [m/s], [rad/s]: the model is mathematics, valid at any speed
#: (a test drives a ramp to 400 m/s), but past ~1e6 the pose's float arithmetic (the arc
#: step's trigonometry of ~1e3 rad per step) loses its meaning, and a loop that has got there
#: is overflowing.
SPEED_ENVELOPE = 1e6
YAW_RATE_ENVELOPE = 1e6


class IdealPlant(Plant):
    """Ideal-model plant. ``disturbances``: disturbance specs; ``events``: payload events;
    ``actuator``: the wheel actuators (default: an unlimited torque source, the paper's)."""

    name = "ideal"

    def __init__(self, robot: RobotParams, dt: float, disturbances=(), events=(),
                 actuator=None):
        super().__init__(robot, dt, events, actuator)
        if self.actuator.kind != "torque":
            raise ConfigError(f"actuator.kind: the ideal plant has no {self.actuator.kind!r} "
                              f"model")
        self._sig_v, self._sig_w = split_channels(disturbances)
        self._k = 0
        self._inv_mv = 1.0 / robot.m_v
        self._inv_mw = 1.0 / robot.m_w
        self._inv_r = 1.0 / robot.r
        self._R_over_r = robot.R / robot.r
        self._R = robot.R
        self._f1v = self._f2v = self._f1w = self._f2w = 0.0

    def reset(self, pose, v, omega) -> None:
        self._k = 0
        self._reset_events()
        self._inv_mv = 1.0 / self.robot.m_v
        self.t = 0.0
        self.x, self.y, self.theta = (float(p) for p in pose)
        self.v = float(v)
        self.omega = float(omega)
        self._wheel_speeds()
        self.d_v, self._f1v, self._f2v = self._sig_v.eval(0.0)
        self.d_w, self._f1w, self._f2w = self._sig_w.eval(0.0)

    def _add_mass(self, mass: float) -> None:
        # A point mass at P: m_v grows by the mass, m_w is unchanged (zero lever arm).
        self._inv_mv = 1.0 / (self.robot.m_v + self.payload)

    def _wheel_speeds(self) -> None:
        # rolling without slipping: the encoders see (v +- R omega) / r
        v, w = self.v, self.omega * self._R
        self.wheel_speed_r = (v + w) * self._inv_r
        self.wheel_speed_l = (v - w) * self._inv_r

    def step(self, tau_r: float, tau_l: float) -> None:
        """``tau_r, tau_l``: the torques the (torque) actuator applies [N m], held."""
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
        v1 = v0 + dv
        w1 = w0 + dw
        self.t = t1
        if not (-SPEED_ENVELOPE <= v1 <= SPEED_ENVELOPE
                and -YAW_RATE_ENVELOPE <= w1 <= YAW_RATE_ENVELOPE):  # NaN fails too
            raise self.diverged(envelope_cause(v1, w1, SPEED_ENVELOPE, YAW_RATE_ENVELOPE))
        self.x, self.y, self.theta = arc_step(self.x, self.y, self.theta, ds, dpsi)
        self.v = v1
        self.omega = w1
        wR = w1 * self._R  # inline _wheel_speeds: this is the hot path
        self.wheel_speed_r = (v1 + wR) * self._inv_r
        self.wheel_speed_l = (v1 - wR) * self._inv_r

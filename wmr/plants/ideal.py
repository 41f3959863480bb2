"""The paper's ideal model: unicycle kinematics (eq. 8, d = 0) and reduced dynamics (12)-(13).

Between control steps the wheel torques are held (zero-order hold). The velocity dynamics are
linear in the held torque and the disturbance, so they are integrated exactly using the
disturbance's closed-form antiderivatives:

    v(t_k + h) = v_k + (tau_v h - [F1(t_k + h) - F1(t_k)]) / m_v
    s_k(h) = integral_0^h v = v_k h + tau_v h^2 / (2 m_v) - [F2(t_k+h) - F2(t_k) - F1(t_k) h] / m_v

and the same for omega and the heading increment psi. The pose then follows the arc with the
step's exact arc length and turn (:func:`wmr.dynamics.arc_step`): exact when v and omega are
constant over the step, O(h^3) locally otherwise.

With a DC motor (``[actuator] kind = "dc"``, :mod:`wmr.actuators`) the plant holds the
driver's voltages ``u_r, u_l`` [V] instead. The wheel torque ``c (u - k_e G w)`` then follows
the wheel speed within the step, and with rolling ``w_{r,l} = (v +- R omega) / r`` each channel
becomes ``m x' = F - b x - d(t)``:

    F_v = c (u_r + u_l) / r,  b_v = 2 c k_e G / r^2;   F_w = c R (u_r - u_l) / r,
    b_w = 2 c k_e G R^2 / r^2

which :class:`wmr.plants.damped.DampedChannel` integrates exactly over the step (exponentials
and the disturbance's convolutions in closed form); the pose follows the same arc step. The
torque source's step is untouched by this (a separate method).

Exact for any back-EMF time constant ``m / b`` however short against the step (a stiff motor
on the MuJoCo plant is refused instead: :func:`wmr.plants.resolution.check_resolved`), as long as
its arithmetic is floats: the plant refuses a time constant below :data:`MIN_TIME_CONSTANT`
(``b / m`` squared overflows in a sinusoid's response) or one beyond the float range.
"""

from __future__ import annotations

import math

from wmr.actuators import STIFFNESS_FIELDS
from wmr.dynamics import arc_step
from wmr.errors import ConfigError
from wmr.plants.base import Plant, envelope_cause
from wmr.scenario.disturbances import split_channels
from wmr.scenario.params import RobotParams

#: The ideal plant's envelope [m/s], [rad/s]: the model is mathematics, valid at any speed
#: (a test drives a ramp to 400 m/s), but past ~1e6 the pose's float arithmetic (the arc
#: step's trigonometry of ~1e3 rad per step) loses its meaning, and a loop that has got there
#: is overflowing.
SPEED_ENVELOPE = 1e6
YAW_RATE_ENVELOPE = 1e6

#: The shortest back-EMF time constant the exact DC step computes in floats [s]: its decay
#: rate ``a = b / m`` enters a sinusoid's response as ``a^2 + w^2`` (overflow past ~1e154).
MIN_TIME_CONSTANT = 1e-150


def payload_totals(events, dt: float) -> list[float]:
    """The payload [kg] after each control step of ``dt`` [s] that has ``events``: what
    :meth:`Plant.payload_after_steps` of a plant with these events returns (same grouping)."""
    steps = sorted(
        ((int(math.ceil(e.time / dt - 1e-9)), float(e.mass)) for e in events), key=lambda ev: ev[0]
    )
    totals: dict[int, float] = {}
    total = 0.0
    for step, mass in steps:
        total += mass
        totals[step] = total
    return list(totals.values())


def check_exact(spec, robot, payloads) -> None:
    """ConfigError (one line) if the exact DC step cannot hold the motor ``spec`` on ``robot``
    (lightened by the lightest of ``payloads`` [kg]) in floats: a back-EMF time constant
    below :data:`MIN_TIME_CONSTANT` or infinite (module docstring). Nothing for the torque
    source."""
    if spec.kind != "dc":
        return
    m_v = robot.m_v + min(0.0, *payloads) if payloads else robot.m_v
    taus = spec.time_constants(m_v, robot.m_w, robot.r, robot.R)
    for name, tau in zip(("tau_v", "tau_w"), taus, strict=True):
        if not MIN_TIME_CONSTANT <= tau < math.inf:
            fields = (
                spec.stiff_fields()
                if tau < MIN_TIME_CONSTANT
                else tuple(f"actuator.{f}" for f in STIFFNESS_FIELDS)
            )
            raise ConfigError(
                f"{', '.join(fields)}: the DC motor's back-EMF time constant {name} = "
                f"{tau:.3g} s is beyond what the ideal plant's exact step computes in floats "
                f"({MIN_TIME_CONSTANT:g} s to finite)"
            )


def check_scenario(scenario) -> None:
    """:func:`check_exact` for ``scenario`` as :func:`wmr.plants.make_plant` builds the plant
    (its nominal robot): the check a batch or a sweep makes of every run before any runs."""
    if scenario.actuator.kind != "dc":
        return
    from wmr.plants import nominal_robot

    check_exact(
        scenario.actuator,
        nominal_robot(scenario.robot),
        payload_totals(scenario.events, scenario.control_dt),
    )


class IdealPlant(Plant):
    """Ideal-model plant. ``disturbances``: disturbance specs; ``events``: payload events;
    ``actuator``: the wheel actuators (default: an unlimited torque source, the paper's)."""

    name = "ideal"

    def __init__(self, robot: RobotParams, dt: float, disturbances=(), events=(), actuator=None):
        super().__init__(robot, dt, events, actuator)
        self._sig_v, self._sig_w = split_channels(disturbances)
        self._dc = None
        if self.actuator.kind == "dc":
            self._build_dc(disturbances)
        self._k = 0
        self._inv_mv = 1.0 / robot.m_v
        self._inv_mw = 1.0 / robot.m_w
        self._inv_r = 1.0 / robot.r
        self._R_over_r = robot.R / robot.r
        self._R = robot.R
        # A fresh plant is one reset at rest at the origin: the disturbance's integrals start at
        # their values at t = 0 (not zero: -A cos(phase)/w for a sinusoid), d at d(0).
        self.d_v, self._f1v, self._f2v = self._sig_v.eval(0.0)
        self.d_w, self._f1w, self._f2w = self._sig_w.eval(0.0)

    def reset(self, pose, v, omega) -> None:
        self._k = 0
        self._reset_events()
        self._inv_mv = 1.0 / self.robot.m_v
        self.t = 0.0
        self.x, self.y, self.theta = (float(p) for p in pose)
        self.v = float(v)
        self.omega = float(omega)
        if not (abs(self.v) <= SPEED_ENVELOPE and abs(self.omega) <= YAW_RATE_ENVELOPE):
            raise self.diverged(
                envelope_cause(self.v, self.omega, SPEED_ENVELOPE, YAW_RATE_ENVELOPE)
            )
        self._wheel_speeds()
        self.d_v, self._f1v, self._f2v = self._sig_v.eval(0.0)
        self.d_w, self._f1w, self._f2w = self._sig_w.eval(0.0)
        if self._dc is not None:
            ch_v, ch_w = self._dc
            ch_v.set_mass(self.robot.m_v)
            self._dc_coeffs()
            self.d_v = ch_v.reset(0.0)
            self.d_w = ch_w.reset(0.0)

    def _add_mass(self, mass: float) -> None:
        # A point mass at P: m_v grows by the mass, m_w is unchanged (zero lever arm).
        self._inv_mv = 1.0 / (self.robot.m_v + self.payload)
        if self._dc is not None:
            self._dc[0].set_mass(self.robot.m_v + self.payload)
            self._dc_coeffs()

    def _build_dc(self, disturbances) -> None:
        """The DC motor's channels (module docstring); :meth:`step` becomes :meth:`_step_dc`."""
        from wmr.plants.damped import DampedChannel

        spec, robot = self.actuator.spec, self.robot
        check_exact(spec, robot, self.payload_after_steps())
        b_v, b_w = spec.channel_damping(robot.r, robot.R)
        terms = {
            ch: [t for d in disturbances if d.channel == ch for t in d.terms()]
            for ch in ("v", "omega")
        }
        self._dc = (
            DampedChannel(terms["v"], b_v, robot.m_v, self.dt),
            DampedChannel(terms["omega"], b_w, robot.m_w, self.dt),
        )
        self._c_over_r = spec.motor_gain / robot.r
        self._cR_over_r = spec.motor_gain * robot.R / robot.r
        self._dc_coeffs()
        self.step = self._step_dc  # the instance attribute: the loop's plant.step

    def _dc_coeffs(self) -> None:
        """The DC step's constants as one tuple (refreshed when a payload changes m_v): both
        channels' ``(E, phi_1, phi_2, 1 / m)``, the voltage-to-force gains over m, and their
        forced responses (None without a disturbance)."""
        ch_v, ch_w = self._dc
        e_v, p1_v, p2_v, im_v = ch_v.coeffs
        e_w, p1_w, p2_w, im_w = ch_w.coeffs
        self._dc_k = (
            e_v,
            p1_v,
            p2_v,
            im_v,
            e_w,
            p1_w,
            p2_w,
            im_w,
            self._c_over_r * im_v,
            self._cR_over_r * im_w,
            None if ch_v.zero else ch_v.forced,
            None if ch_w.zero else ch_w.forced,
        )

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
        if not (
            -SPEED_ENVELOPE <= v1 <= SPEED_ENVELOPE
            and -YAW_RATE_ENVELOPE <= w1 <= YAW_RATE_ENVELOPE
        ):  # NaN fails too
            raise self.diverged(envelope_cause(v1, w1, SPEED_ENVELOPE, YAW_RATE_ENVELOPE))
        self.x, self.y, self.theta = arc_step(self.x, self.y, self.theta, ds, dpsi)
        self.v = v1
        self.omega = w1
        wR = w1 * self._R  # inline _wheel_speeds: this is the hot path
        self.wheel_speed_r = (v1 + wR) * self._inv_r
        self.wheel_speed_l = (v1 - wR) * self._inv_r

    def _step_dc(self, u_r: float, u_l: float) -> None:
        """``u_r, u_l``: the DC motors' terminal voltages [V], held (module docstring)."""
        if self._next_event != -1:
            self._due_events(self._k)
        h = self.dt
        t0 = self._k * h
        self._k += 1
        t1 = self._k * h
        e_v, p1_v, p2_v, im_v, e_w, p1_w, p2_w, im_w, g_v, g_w, forced_v, forced_w = self._dc_k
        v0 = self.v
        w0 = self.omega
        f_v = (u_r + u_l) * g_v  # F / m
        f_w = (u_r - u_l) * g_w
        v1 = e_v * v0 + p1_v * f_v
        ds = p1_v * v0 + p2_v * f_v
        w1 = e_w * w0 + p1_w * f_w
        dpsi = p1_w * w0 + p2_w * f_w
        if forced_v is not None:
            d, i1, i2 = forced_v(t0, t1)
            v1 -= i1 * im_v
            ds -= i2 * im_v
            self.d_v = d
        if forced_w is not None:
            d, i1, i2 = forced_w(t0, t1)
            w1 -= i1 * im_w
            dpsi -= i2 * im_w
            self.d_w = d
        self.t = t1
        if not (
            -SPEED_ENVELOPE <= v1 <= SPEED_ENVELOPE
            and -YAW_RATE_ENVELOPE <= w1 <= YAW_RATE_ENVELOPE
        ):  # NaN fails too
            raise self.diverged(envelope_cause(v1, w1, SPEED_ENVELOPE, YAW_RATE_ENVELOPE))
        self.x, self.y, self.theta = arc_step(self.x, self.y, self.theta, ds, dpsi)
        self.v = v1
        self.omega = w1
        wR = w1 * self._R
        self.wheel_speed_r = (v1 + wR) * self._inv_r
        self.wheel_speed_l = (v1 - wR) * self._inv_r

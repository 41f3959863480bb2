"""The wheel actuators: one model, applied identically by both plants (scenario ``[actuator]``).

Every control step the controller commands wheel torques ``tau_r, tau_l`` [N m]; the
actuator turns a command into its *input* (what the plant holds over the step) and the torque
it *applies* at the start of the step, given the wheel speed [rad/s]::

    u_r, u_l, applied_r, applied_l = actuator.drive(tau_r, tau_l, w_r, w_l)

* ``kind = "torque"``: an ideal torque source limited to ``+-torque_limit`` per wheel (``inf``
  allowed): ``u = applied = clip(tau, -limit, limit)``. On MuJoCo it is the ``motor``
  actuators' ``ctrlrange``; on the ideal plant the clipped torque is held over the step.
* ``kind = "dc"``: a geared DC motor (gear ratio ``G``, torque constant ``k_t``, back-EMF
  constant ``k_e``, winding resistance ``R_w``, supply ``V``, optional current limit
  ``I_max``; inductance neglected, as MuJoCo's quasi-static ``dcmotor``) behind a
  torque-commanded driver. The wheel torque at wheel speed ``w`` and terminal voltage ``u`` is

      tau = c (u - k_e G w),      c = G k_t / R_w      [N m / V]

  The driver turns a command into the voltage that gives it at the measured speed (back-EMF
  feed-forward), ``u = tau / c + k_e G w``, after clipping the command to what the motor can
  apply there (:meth:`Actuator.torque_range`): ``c (+-V - k_e G w)`` by the supply, and
  ``+-min(torque_limit, G k_t I_max)`` by the current limit (``torque_limit`` is the driver's
  torque clamp; the motor must reach it at stall). So ``u = clip(R_w i_cmd + k_e G w, +-V)``
  with ``i_cmd = tau / (G k_t)`` clipped to the current limit: the applied torque falls with
  speed, to zero at the no-load wheel speed ``V / (k_e G)``. The voltage is held over the
  step, so within it the torque follows the speed (back-EMF damping): both plants integrate
  that (MuJoCo: the native ``dcmotor`` actuator, ``ctrl`` = voltage; the ideal plant: exactly,
  :mod:`wmr.plants.ideal`; MuJoCo only where its physics step resolves the wheel's
  back-EMF time constant ``J_w R_w / (k_t k_e G^2)``, else the plant refuses the motor:
  :func:`wmr.plants.resolution.check_resolved`). Past the no-load speed (a wheel driven by the
  ground) even ``u = +-V`` cannot honour the current limit: the range is then the single
  torque at full voltage nearest zero.

The controller learns what was applied through :meth:`wmr.api.Controller.applied` and the
measurement (``tau_r_applied``), and may ask ``actuator.torque_range(wheel_speed)`` for the
achievable torques at a wheel speed (the saturation-aware paper controller does, every step).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

from wmr import _validate as V
from wmr.errors import ConfigError

KINDS = ("torque", "dc")
INF = math.inf

# The DC motor fields and their defaults: a generic geared 24 V motor sized for the robot
# (docs/actuators.md): stall torque G k_t V / R_w = 7.2 N m at the wheel,
# clamped to 1.5 N m by the driver (robot.xml's motors, 2/3 of the traction limit); no-load
# wheel speed V / (k_e G) = 80 rad/s (4.2 m/s at r = 0.052 m, twice the presets' speeds).
DC_FIELDS = (
    "gear_ratio",
    "torque_constant",
    "back_emf_constant",
    "resistance",
    "supply_voltage",
    "current_limit",
)

#: The DC fields in the back-EMF time constant (``R_w / (k_t k_e G^2)``,
#: :meth:`ActuatorSpec.time_constants`), in the order an error names them.
STIFFNESS_FIELDS = ("resistance", "gear_ratio", "torque_constant", "back_emf_constant")


def _limit(name: str, value: object) -> float:
    """A number > 0 or ``inf`` (unlimited), named in the error; NaN and booleans refused."""
    if (
        isinstance(value, bool)
        or not isinstance(value, (int, float))
        or (isinstance(value, float) and math.isnan(value))
    ):
        raise ConfigError(f"{name}: expected a number > 0 (or inf), got {V.show(value)}")
    try:
        value = float(value)
    except OverflowError:
        raise ConfigError(f"{name}: {V.show(value)} is beyond the range of a float") from None
    if not value > 0.0:
        raise ConfigError(f"{name}: must be > 0 (inf: unlimited), got {value!r}")
    return value


def delay_steps(name: str, delay: float, dt: float) -> int:
    """A dead time ``delay`` [s] as a whole number of steps of ``dt`` [s], or a ConfigError
    naming ``name``. A delay between two steps is refused, not rounded: rounding would study
    a different delay than the one asked for without saying so, and a sampled loop can only
    hold a command (or a sample) for whole steps; the ring buffer of the ideal plant and
    MuJoCo's history buffers then hold the same samples. Tolerance: a relative 1e-9 of the
    ratio (``0.003 / 0.001`` is ``2.9999999999999996`` in floats)."""
    ratio = delay / dt
    k = V.count(name, delay, dt)
    if abs(ratio - k) > 1e-9 * max(1.0, ratio):
        raise ConfigError(
            f"{name}: {delay!r} s is not a whole number of control steps "
            f"(control_dt = {dt!r} s); use a multiple of it"
        )
    return k


@dataclass(frozen=True)
class ActuatorSpec:
    """The wheel motors (both wheels alike).

    Attributes:
        kind: ``"torque"`` (ideal torque source with a limit) or ``"dc"`` (geared DC motor
            behind a torque-commanded driver, module docstring).
        torque_limit: Largest torque magnitude per wheel [N m] (> 0; ``inf``: unlimited). For
            ``"dc"`` the driver's torque clamp, which the motor must reach at stall.
        gear_ratio: G, motor turns per wheel turn [-] (``"dc"`` only, as all below).
        torque_constant: k_t [N m / A] at the motor shaft.
        back_emf_constant: k_e [V s / rad] at the motor shaft (= k_t in SI for an ideal motor).
        resistance: Winding resistance R_w [Ohm].
        supply_voltage: V [V]: the driver's voltage range is ``+-V``.
        current_limit: I_max [A] (> 0; ``inf``: none): the driver clamps the current command.
        delay: The actuator's dead time [s] (>= 0, finite): the input held over control step
            n is the one commanded at step ``n - k``, ``k = delay / control_dt``, which must
            be a whole number (:func:`delay_steps`); zero before the first command. The
            controller does not see it (its ``applied`` is the command's clip, as without
            delay); the trace's ``tau_*_applied`` is what the wheels got.
    """

    kind: str = "torque"
    torque_limit: float = 1.5
    gear_ratio: float = 12.0
    torque_constant: float = 0.025
    back_emf_constant: float = 0.025
    resistance: float = 1.0
    supply_voltage: float = 24.0
    current_limit: float = INF
    delay: float = 0.0

    def __post_init__(self) -> None:
        V.choice("actuator.kind", self.kind, KINDS)
        object.__setattr__(self, "delay", V.nonnegative("actuator.delay", self.delay))
        object.__setattr__(self, "torque_limit", _limit("actuator.torque_limit", self.torque_limit))
        object.__setattr__(
            self, "current_limit", _limit("actuator.current_limit", self.current_limit)
        )
        for name in DC_FIELDS[:-1]:
            object.__setattr__(self, name, V.positive(f"actuator.{name}", getattr(self, name)))
        if self.kind == "torque":
            defaults = ActuatorSpec.__dataclass_fields__
            for name in DC_FIELDS:
                if getattr(self, name) != defaults[name].default:
                    raise ConfigError(
                        f"actuator.{name}: only for kind = 'dc' (kind is "
                        f"'torque': an ideal torque source)"
                    )
            return
        if math.isinf(self.torque_limit):
            return  # no clamp demanded: the motor's own stall torque is the limit
        stall_v = self.motor_gain * self.supply_voltage  # at full voltage, w = 0
        if stall_v < self.torque_limit:
            raise ConfigError(
                f"actuator.supply_voltage: the motor's stall torque G k_t V / R_w = "
                f"{stall_v:.6g} N m cannot produce torque_limit = {self.torque_limit:g} N m "
                f"(raise the voltage, gear ratio or k_t, or lower torque_limit)"
            )
        stall_i = self.gear_ratio * self.torque_constant * self.current_limit
        if stall_i < self.torque_limit:
            raise ConfigError(
                f"actuator.current_limit: G k_t I_max = {stall_i:.6g} N m cannot produce "
                f"torque_limit = {self.torque_limit:g} N m (raise current_limit or lower "
                f"torque_limit)"
            )

    @property
    def limited(self) -> bool:
        """True when some wheel torque cannot be applied (a DC motor always has a limit)."""
        return self.kind == "dc" or math.isfinite(self.torque_limit)

    @property
    def motor_gain(self) -> float:
        """``c = G k_t / R_w`` [N m / V]: wheel torque per volt above the back-EMF (dc)."""
        return self.gear_ratio * self.torque_constant / self.resistance

    @property
    def emf_gain(self) -> float:
        """``k_e G`` [V s / rad]: back-EMF per wheel rad/s (dc)."""
        return self.back_emf_constant * self.gear_ratio

    @property
    def stall_torque(self) -> float:
        """The largest wheel torque at rest [N m]: ``min(torque_limit, c V, G k_t I_max)``
        (dc); ``torque_limit`` (torque)."""
        if self.kind == "torque":
            return self.torque_limit
        return min(
            self.torque_limit,
            self.motor_gain * self.supply_voltage,
            self.gear_ratio * self.torque_constant * self.current_limit,
        )

    @property
    def no_load_speed(self) -> float:
        """``V / (k_e G)`` [rad/s] at the wheel (dc; ``inf`` for the torque source)."""
        return INF if self.kind == "torque" else self.supply_voltage / self.emf_gain

    def channel_damping(self, r: float, R: float) -> tuple[float, float]:
        """The back-EMF damping of the reduced channels with the voltage held (dc):
        ``b_v = 2 c k_e G / r^2`` [N s/m], ``b_w = 2 c k_e G R^2 / r^2`` [N m s/rad]
        (``m_v v' = F_v - b_v v - d_v``; zero for the torque source)."""
        if self.kind == "torque":
            return 0.0, 0.0
        b = 2.0 * self.motor_gain * self.emf_gain / (r * r)
        return b, b * R * R

    def time_constants(self, m_v: float, m_w: float, r: float, R: float) -> tuple[float, float]:
        """The back-EMF time constants of the reduced channels with the voltage held (dc):
        ``tau_v = m_v / b_v = m_v r^2 R_w / (2 k_t k_e G^2)`` and ``tau_w = m_w / b_w`` (the
        same with ``m_w / R^2`` for ``m_v``) [s]: per wheel, the reflected inertia ``J_eff =
        m_v r^2 / 2`` against ``c k_e G = k_t k_e G^2 / R_w``. ``(inf, inf)`` for the torque
        source (no velocity feedback in the actuator); ``m_v, m_w`` [kg, kg m^2], ``r, R``
        [m] as in :meth:`channel_damping`."""
        if self.kind == "torque":
            return INF, INF
        # from the damping per wheel, not b_v: the same formula, and no overflow of 2 c k_e G
        # / r^2 where the quotient itself is still a float
        k = self.motor_gain * self.emf_gain  # c k_e G [N m s / rad] per wheel
        return m_v * r * r / (2.0 * k), m_w * r * r / (2.0 * k * R * R)

    def wheel_time_constant(self, wheel_inertia: float) -> float:
        """The back-EMF time constant of a wheel alone, ``J_w / (c k_e G) = J_w R_w / (k_t k_e
        G^2)`` [s], for its spin inertia ``wheel_inertia`` [kg m^2] (dc; ``inf`` for the torque
        source): how fast the held voltage's damping settles the wheel's own speed, the
        shortest time constant of the actuated dynamics (the chassis' channels,
        :meth:`time_constants`, reflect the far larger robot inertia)."""
        if self.kind == "torque":
            return INF
        return wheel_inertia / (self.motor_gain * self.emf_gain)

    def stiff_fields(self) -> tuple[str, ...]:
        """The DC fields set to a stiffer motor than the defaults (a shorter back-EMF time
        constant: ``resistance`` lower, ``gear_ratio``, ``torque_constant`` or
        ``back_emf_constant`` higher), as ``actuator.<field>``, for an error to name; all four
        where none is (the robot's inertia made the motor stiff)."""
        d = ActuatorSpec.__dataclass_fields__
        out = []
        for name in STIFFNESS_FIELDS:
            value, default = getattr(self, name), d[name].default
            if (value < default) if name == "resistance" else (value > default):
                out.append(f"actuator.{name}")
        return tuple(out) or tuple(f"actuator.{name}" for name in STIFFNESS_FIELDS)

    def delay_steps(self, dt: float) -> int:
        """:attr:`delay` in control steps of ``dt`` [s] (:func:`delay_steps`)."""
        return delay_steps("actuator.delay", self.delay, dt)

    def as_dict(self) -> dict:
        """The fields that matter for this kind (``[actuator]`` as a user would write it; the
        delay only when there is one)."""
        names = ("kind", "torque_limit") + (DC_FIELDS if self.kind == "dc" else ())
        names += ("delay",) if self.delay else ()
        return {f.name: getattr(self, f.name) for f in fields(self) if f.name in names}

    def build(self) -> Actuator:
        return Actuator(self)


#: The robot's DC motor with the defaults above: the 1.5 N m clamp of robot.xml's motors, and a
#: torque that falls with speed to zero at 80 rad/s (study-low-friction uses it).
DC_MOTOR = ActuatorSpec(kind="dc")


class Actuator:
    """The runtime model of :class:`ActuatorSpec` (what the plants and controllers call).

    Attributes:
        drive: ``(tau_r, tau_l, w_r, w_l) -> (u_r, u_l, applied_r, applied_l)`` (hot path):
            the inputs the plant holds (torque [N m] or voltage [V]) and the torques applied at
            the step's start [N m]. An unclipped command is applied exactly as commanded.
        range_at: ``w -> (lo, hi)`` [N m] at wheel speed ``w`` [rad/s] (hot path; the same
            arithmetic ``drive`` clips with, so a command inside it is never clipped).
    """

    def __init__(self, spec: ActuatorSpec):
        self.spec = spec
        self.kind = spec.kind
        if spec.kind == "torque":
            self._build_torque(spec)
        else:
            self._build_dc(spec)

    def _build_torque(self, spec: ActuatorSpec) -> None:
        hi = spec.torque_limit
        lo = -hi

        def drive(tau_r: float, tau_l: float, w_r: float, w_l: float):
            a_r = hi if tau_r > hi else (lo if tau_r < lo else tau_r)
            a_l = hi if tau_l > hi else (lo if tau_l < lo else tau_l)
            return a_r, a_l, a_r, a_l

        rng = (lo, hi)

        def range_at(w: float):
            return rng

        self.drive = drive
        self.range_at = range_at

    def _build_dc(self, spec: ActuatorSpec) -> None:
        c = spec.motor_gain
        inv_c = 1.0 / c
        kg = spec.emf_gain
        volt = spec.supply_voltage
        # the driver's clamp: torque_limit and the current limit, as a wheel torque [N m]
        tmax = min(spec.torque_limit, spec.gear_ratio * spec.torque_constant * spec.current_limit)

        def range_at(w: float):
            emf = kg * w
            hi = c * (volt - emf)
            lo = c * (-volt - emf)
            if hi > tmax:
                hi = tmax
            if lo < -tmax:
                lo = -tmax
            if lo > hi:  # past the no-load speed: full voltage is all there is
                lo = hi = hi if hi < 0.0 else lo
            return lo, hi

        def drive(tau_r: float, tau_l: float, w_r: float, w_l: float):
            emf_r = kg * w_r
            emf_l = kg * w_l
            # range_at(w_r), range_at(w_l), inlined (this runs every step)
            hi = c * (volt - emf_r)
            lo = c * (-volt - emf_r)
            if hi > tmax:
                hi = tmax
            if lo < -tmax:
                lo = -tmax
            if lo > hi:
                lo = hi = hi if hi < 0.0 else lo
            a_r = hi if tau_r > hi else (lo if tau_r < lo else tau_r)
            hi = c * (volt - emf_l)
            lo = c * (-volt - emf_l)
            if hi > tmax:
                hi = tmax
            if lo < -tmax:
                lo = -tmax
            if lo > hi:
                lo = hi = hi if hi < 0.0 else lo
            a_l = hi if tau_l > hi else (lo if tau_l < lo else tau_l)
            u_r = a_r * inv_c + emf_r
            u_l = a_l * inv_c + emf_l
            # rounding may put a clipped voltage an ulp past the supply
            u_r = volt if u_r > volt else (-volt if u_r < -volt else u_r)
            u_l = volt if u_l > volt else (-volt if u_l < -volt else u_l)
            return u_r, u_l, a_r, a_l

        self.drive = drive
        self.range_at = range_at

    def torque_range(self, wheel_speed: float = 0.0) -> tuple[float, float]:
        """``(lo, hi)`` [N m]: the torques one wheel can apply at ``wheel_speed`` [rad/s]."""
        return self.range_at(wheel_speed)

    def applied_torque(self, u: float, wheel_speed: float) -> float:
        """The wheel torque [N m] of input ``u`` at ``wheel_speed`` [rad/s]: the torque source's
        ``u`` itself; the DC motor's ``c (u - k_e G w)`` (its torque-speed line)."""
        if self.kind == "torque":
            return u
        return self.spec.motor_gain * (u - self.spec.emf_gain * wheel_speed)

    def metadata(self) -> dict:
        s = self.spec
        out = {
            k: (v if not (isinstance(v, float) and math.isinf(v)) else "inf")
            for k, v in s.as_dict().items()
        }
        if s.kind == "dc":
            out["stall_torque"] = s.stall_torque
            out["no_load_speed"] = s.no_load_speed
        return out

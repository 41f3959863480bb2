"""Frozen, validated parameter dataclasses: robot, controller gains, observer, tracking law.

Notation follows docs/design.md "Notation and the reduced model" (paper Sections 2-4). Channels are
always ordered
``(v, omega)``: index 0 is the forward channel (eq. 12), index 1 the yaw channel (eq. 13).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from wmr import _validate as V
from wmr.control.plugins import freeze, is_plugin

CHANNELS = ("v", "omega")
#: Built-in names (registered in wmr.control.observers.OBSERVERS, wmr.control.laws.LAWS and
#: wmr.control.paper_controller.CONTROLLERS); each field also takes "package.module:ClassName".
OBSERVER_KINDS = ("dob", "none", "tde", "eso")
TRACKING_LAWS = ("paper", "kanayama")
CONTROLLER_KINDS = ("paper", "lqr", "smc", "adrc", "mpc", "policy")
#: The built-in baselines (wmr.baselines): each takes its settings from [controller.params].
BASELINE_KINDS = CONTROLLER_KINDS[1:]
#: controller.anti_windup: what the paper's controller does when an actuator saturates
#: (wmr.control.paper_controller; docs/actuators.md).
ANTI_WINDUP = ("none", "conditional", "back-calculation")
#: controller.allocation: how the saturation-aware controller fits its wheel torques into the
#: actuator limits: one factor for both wheels (the (tau_v, tau_w) direction is kept) or each
#: wheel clipped on its own.
ALLOCATIONS = ("scale", "per-wheel")


def _kind(field: str, value: object, builtins: tuple[str, ...]) -> str:
    if isinstance(value, str) and (value in builtins or is_plugin(value)):
        return value
    raise V.ConfigError(
        f"{field}: {value!r} is not one of "
        f"{', '.join(repr(b) for b in builtins)} or 'package.module:ClassName'"
    )


def _param_value(field: str, v: object) -> None:
    """A plug-in parameter: a number (not NaN), a string, a bool, or a list of those (no
    nested table: a plug-in's params are one flat table, written back by the scenario dump)."""
    if isinstance(v, dict):
        raise V.ConfigError(f"{field}: a nested table; plug-in params are one flat table")
    if isinstance(v, (list, tuple)):
        for i, x in enumerate(v):
            if isinstance(x, (dict, list, tuple)):
                raise V.ConfigError(f"{field}[{i}]: expected a number, string or bool")
            _param_value(f"{field}[{i}]", x)
        return
    if isinstance(v, float) and math.isnan(v):  # (inf is a number TOML writes back)
        raise V.ConfigError(f"{field}: must be a number, got nan")
    if not isinstance(v, (bool, int, float, str)):
        raise V.ConfigError(
            f"{field}: expected a number, string, bool or list, got {type(v).__name__}"
        )


def _params(field: str, value: object, kind: str, builtins: tuple[str, ...]) -> tuple:
    """A plug-in's parameter table, frozen (hashable); built-ins take none."""
    if isinstance(value, dict):
        for key, v in value.items():  # a flat table of numbers, strings, bools and lists
            _param_value(f"{field}.{key}", v)
        value = freeze(value)
    if not isinstance(value, tuple) or not all(
        isinstance(p, tuple) and len(p) == 2 and isinstance(p[0], str) for p in value
    ):
        raise V.ConfigError(f"{field}: expected a table of parameters, got {value!r}")
    if value and kind in builtins:
        raise V.ConfigError(
            f"{field}: the built-in {kind!r} takes no params table (its "
            f"settings are fields of its own; params are for plug-ins)"
        )
    return value


@dataclass(frozen=True)
class RobotParams:
    """What the controller and the ideal plant know of the robot (reduced dynamics, eqs. 12-13).

    Attributes:
        m_v: Generalized inertia of the forward channel [kg] (``m + 2 J_w / r^2``).
        m_w: Generalized inertia of the yaw channel about P [kg m^2] (``I_P + 2 J_w R^2 / r^2``).
        r: Wheel radius [m].
        R: Half the track width, wheel-to-midpoint distance [m].
        d: Distance from P (axle midpoint) forward to the centre of mass [m]. The decoupled
            model (12)-(13) neglects the Coriolis coupling ``m d v omega`` that ``d != 0``
            brings; the paper preset therefore uses ``d = 0``.
    """

    m_v: float
    m_w: float
    r: float
    R: float
    d: float = 0.0

    def __post_init__(self) -> None:
        for name in ("m_v", "m_w", "r", "R"):
            V.positive(f"robot.{name}", getattr(self, name))
        V.finite("robot.d", self.d)

    @property
    def inertia(self) -> tuple[float, float]:
        """``(m_v, m_w)``: per-channel nominal inertia [kg, kg m^2]."""
        return (self.m_v, self.m_w)


# The paper's robot (Section 4.2): m = 9 kg, I = 5 kg m^2, 2R = 0.306 m, r = 0.052 m.
PAPER_ROBOT = RobotParams(m_v=9.0, m_w=5.0, r=0.052, R=0.153, d=0.0)


@dataclass(frozen=True)
class Gains:
    """PD gains of the velocity loop (eq. 22), per channel ``(v, omega)``.

    ``tau_i = -(kp_i e_i + kd_i e_i') + delta_hat_i`` with ``e_i = integral(v_i - v_id)``.
    Units: kp [N/m] and kd [N s/m] on the v channel, [N m/rad] and [N m s/rad] on omega.
    """

    kp: tuple[float, float]
    kd: tuple[float, float]

    def __post_init__(self) -> None:
        object.__setattr__(self, "kp", V.pair("controller.kp", self.kp, V.nonnegative))
        object.__setattr__(self, "kd", V.pair("controller.kd", self.kd, V.nonnegative))

    @classmethod
    def from_bandwidth(
        cls,
        inertia: tuple[float, float],
        wn: tuple[float, float] | float,
        zeta: tuple[float, float] | float = 1.0,
    ) -> Gains:
        """Gains placing the nominal loop ``m e'' + kd e' + kp e = 0`` at natural frequency ``wn``
        [rad/s] and damping ratio ``zeta``: ``kp = m wn^2``, ``kd = 2 zeta wn m``."""
        wn = V.pair("wn", wn, V.positive)
        zeta = V.pair("zeta", zeta, V.positive)
        return cls(
            kp=tuple(m * w * w for m, w in zip(inertia, wn, strict=False)),
            kd=tuple(2.0 * z * w * m for m, w, z in zip(inertia, wn, zeta, strict=False)),
        )

    def damping_ratio(self, inertia: tuple[float, float]) -> tuple[float, float]:
        """``zeta = kd / (2 sqrt(kp m))`` of the nominal loop, per channel (inf if kp = 0)."""
        return tuple(
            kd / (2.0 * math.sqrt(kp * m)) if kp > 0 else math.inf
            for kp, kd, m in zip(self.kp, self.kd, inertia, strict=False)
        )


@dataclass(frozen=True)
class ObserverParams:
    """Disturbance observer settings, per channel ``(v, omega)``.

    Attributes:
        kind: ``"dob"`` the paper's first-order observer in xi-form (docs/design.md "The
            velocity loop and its observer"),
            ``"none"`` (delta_hat = 0), ``"tde"`` time-delay estimation, ``"eso"`` a linear
            extended-state observer; or a plug-in ``"package.module:ClassName"``
            (:class:`wmr.api.Observer`).
        params: The plug-in's parameters (``[observer.params]``), frozen as sorted
            ``(key, value)`` pairs; a two-element list is split per channel ``[v, omega]``.
        gamma: DOB bandwidth [rad/s]: ``delta_hat = gamma / (s + gamma) * delta``.
        mu, nu: The paper's integral-filter constants (eqs. 25-28). Recorded for the paper
            presets only: in the realizable observer gamma alone shapes the estimate, so they do
            not change any result.
        eso_bandwidth: Observer bandwidth of the ESO [rad/s] (both poles at ``-eso_bandwidth``).
    """

    kind: str = "dob"
    gamma: tuple[float, float] = (8.0, 8.0)
    mu: tuple[float, float] | None = None
    nu: tuple[float, float] | None = None
    eso_bandwidth: tuple[float, float] = (40.0, 40.0)
    params: tuple = ()

    def __post_init__(self) -> None:
        _kind("observer.kind", self.kind, OBSERVER_KINDS)
        object.__setattr__(
            self, "params", _params("observer.params", self.params, self.kind, OBSERVER_KINDS)
        )
        object.__setattr__(self, "gamma", V.pair("observer.gamma", self.gamma, V.positive))
        object.__setattr__(
            self, "eso_bandwidth", V.pair("observer.eso_bandwidth", self.eso_bandwidth, V.positive)
        )
        for name in ("mu", "nu"):
            if getattr(self, name) is not None:
                object.__setattr__(
                    self, name, V.pair(f"observer.{name}", getattr(self, name), V.positive)
                )


@dataclass(frozen=True)
class TrackingParams:
    """Kinematic tracking law (Section 5).

    Attributes:
        rho: ``(rho1, rho2, rho3)`` of eqs. 34-35 (law ``"paper"``): rho1 [m/s] bounds the
            x_e correction, rho2 [rad/m^2] is the gain on ``v_r y_e`` (the paper's
            ``1 + x_e^2 + y_e^2`` takes lengths in metres), rho3 [rad/s] bounds the heading
            correction. For ``"kanayama"`` they are ``(Kx, Ky, Kth)``
            [1/s, 1/m^2, 1/m] of Kanayama et al. (1990), the paper's ref. [2].
        law: ``"paper"`` (eqs. 34-35), ``"kanayama"``, or a plug-in
            ``"package.module:ClassName"`` (:class:`wmr.api.TrackingLaw`).
        params: The plug-in law's parameters (``[controller.params]``), frozen.
    """

    rho: tuple[float, float, float] = (1.0, 1.0, 1.0)
    law: str = "paper"
    params: tuple = ()

    def __post_init__(self) -> None:
        _kind("controller.law", self.law, TRACKING_LAWS)
        object.__setattr__(
            self, "params", _params("controller.params", self.params, self.law, TRACKING_LAWS)
        )
        rho = self.rho
        if not isinstance(rho, (list, tuple)) or len(rho) != 3:
            raise V.ConfigError(
                f"controller.rho: expected three numbers [rho1, rho2, rho3], got {rho!r}"
            )
        object.__setattr__(
            self, "rho", tuple(V.positive(f"controller.rho[{i}]", x) for i, x in enumerate(rho))
        )


@dataclass(frozen=True)
class ControllerParams:
    """Which controller computes the wheel torques, and how it meets the actuator limits.

    Attributes:
        kind: ``"paper"`` (:class:`wmr.control.paper_controller.PaperController`: eq. 22 with its
            observer and, in trajectory mode, the tracking law), a baseline of
            :mod:`wmr.baselines` (``"lqr"``, ``"smc"``, ...) or a plug-in
            ``"package.module:ClassName"`` (:class:`wmr.api.Controller`).
        params: The baseline's or plug-in controller's parameters (``[controller.params]``),
            frozen.
        anti_windup: What the paper's controller does while an actuator saturates:
            ``"none"`` is eq. 22 exactly (the observer is fed the commanded torque, the
            actuator clips each wheel); ``"conditional"`` and ``"back-calculation"`` limit the
            wheel torques to what the actuator can apply at the measured wheel speeds, feed the
            observer the applied torque and freeze (conditional) or bleed back
            (back-calculation, tracking time ``T_t = kd / kp``, at least ``dt``) the integral
            state ``e`` while saturated (docs/design.md "Saturation and the observer",
            :mod:`wmr.control.anti_windup`).
        allocation: How the aware variants fit the wheel torques into the limits: ``"scale"``
            (both wheels by one factor: the direction of ``(tau_v, tau_w)`` is kept) or
            ``"per-wheel"`` (each wheel clipped on its own). Unused with ``"none"``.
    """

    kind: str = "paper"
    params: tuple = ()
    anti_windup: str = "none"
    allocation: str = "scale"

    def __post_init__(self) -> None:
        _kind("controller.kind", self.kind, CONTROLLER_KINDS)
        # the paper's controller takes no params table; a baseline's is checked by its own
        # frozen params dataclass when the scenario is built (wmr.scenario.types: wmr.baselines
        # imports wmr.api, which imports this module), a plug-in's by the plug-in
        object.__setattr__(
            self, "params", _params("controller.params", self.params, self.kind, ("paper",))
        )
        V.choice("controller.anti_windup", self.anti_windup, ANTI_WINDUP)
        # a baseline or plug-in has no anti-windup of eq. 22's kind (the TOML refuses the key
        # for either): set, it would be silently unused
        if self.kind != "paper" and self.anti_windup != "none":
            raise V.ConfigError(
                f"controller.anti_windup: only for the paper's controller, not for "
                f"controller.kind {self.kind!r}, got {self.anti_windup!r}"
            )
        V.choice("controller.allocation", self.allocation, ALLOCATIONS)
        if self.anti_windup == "none" and self.allocation != ALLOCATIONS[0]:
            raise V.ConfigError(
                f"controller.allocation: only with anti_windup = "
                f"'conditional' or 'back-calculation' (with 'none' the actuator "
                f"clips each wheel), got {self.allocation!r}"
            )

    @property
    def aware(self) -> bool:
        """True for the saturation-aware variants (anything but ``"none"``)."""
        return self.anti_windup != "none"


def check_anti_windup(controller: ControllerParams, observer_kind: object) -> None:
    """ConfigError unless the observer ``observer.kind`` has a saturation-aware variant: the
    built-in observers do (fed the applied torque instead of the commanded one, their estimate
    stays the lumped disturbance); a plug-in observer's model is its own, so it has none."""
    if controller.aware and isinstance(observer_kind, str) and is_plugin(observer_kind):
        raise V.ConfigError(
            f"controller.anti_windup: {controller.anti_windup!r} has no variant for the plug-in "
            f"observer {observer_kind!r}; use anti_windup = 'none' or a built-in observer "
            f"({', '.join(repr(k) for k in OBSERVER_KINDS)})"
        )


#: The saturation-aware paper controller of the tuned presets and the studies
#: (docs/actuators.md): back-calculation (the demand is bled back to the limit with
#: T_t = kd / kp, where conditional integration can freeze e at a value the unsaturated loop
#: would not hold) and one factor for both wheels (the heading command keeps its direction).
SATURATION_AWARE = ControllerParams(anti_windup="back-calculation", allocation="scale")

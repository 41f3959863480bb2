"""The public plug-in API: what a controller sees, and what it must provide.

A controller turns a :class:`Measurement` into two wheel torques every control step::

    class MyController(wmr.api.Controller):
        modes = ("velocity",)                  # the scenario modes it can run (checked first)
        def reset(self, m):                    # once, with the first measurement (t = 0)
            self.e = 0.0
        def compute(self, m):                  # every step: (tau_r, tau_l) [N m]
            return 0.5 * (m.v_ref - m.v), 0.5 * (m.v_ref - m.v)
        def applied(self, tau_r, tau_l):       # after the step: what the motors delivered
            pass

A controller that declares ``outputs = "channels"`` returns the channel forces ``(tau_v [N],
tau_w [N m])`` of the paper's reduced model instead, and its ``applied`` gets the delivered
channel forces: the loop maps them with :func:`channel_to_wheel` (and back with
:func:`wheel_to_channel`) and the controller's nominal ``r``, ``R`` (``Measurement.robot``).

    trace = wmr.loop.run(scenario, "mujoco", controller=MyController())

The loop of a run is (:mod:`wmr.loop`): measure, ``compute``, actuate and record, advance the
plant one control step, ``applied`` with the torques the actuators actually delivered (a
torque-limited or DC motor clips), and again. ``reset`` comes once before the first
``compute``. The controller never sees the true disturbance (it is recorded for scoring only)
nor the plant's internals: only what a real robot's controller could measure.

Observers (the disturbance estimate of one channel, docs/design.md "The velocity loop and its
observer") and kinematic
tracking laws (Section 5) are smaller seams of the paper's controller,
:class:`wmr.control.paper_controller.PaperController`: a scenario names them as ``observer.kind``
and ``controller.law``, either a built-in name or ``"package.module:ClassName"``
(:mod:`wmr.control.plugins`). A whole controller can be named as ``controller.kind`` the same way.
"""

from __future__ import annotations

import math
import warnings
from abc import ABC, abstractmethod

from wmr.dynamics import channel_to_wheel, wheel_to_channel
from wmr.scenario.params import RobotParams

NAN = math.nan
#: What a controller's ``compute`` returns (:attr:`Controller.outputs`): the wheel torques
#: ``(tau_r, tau_l)`` [N m], or the channel forces ``(tau_v [N], tau_w [N m])``.
OUTPUTS = ("wheels", "channels")
#: The scenario modes (:data:`wmr.scenario.types.MODES`), the default of
#: :attr:`Controller.modes`.
ALL_MODES = ("velocity", "trajectory")

#: The measured state of :class:`Measurement` (updated every step, in either mode).
STATE_FIELDS = (
    "v",
    "omega",
    "x",
    "y",
    "theta",
    "wheel_speed_r",
    "wheel_speed_l",
    "tau_r_applied",
    "tau_l_applied",
)
#: The reference fields of each mode (the other mode's stay NaN).
MODE_FIELDS = {
    "velocity": ("v_ref", "omega_ref", "v_ref_rate", "omega_ref_rate"),
    "trajectory": ("x_r", "y_r", "theta_r", "v_r", "omega_r", "x_e", "y_e", "theta_e"),
}
#: Names the velocity reference had in wmr 0.1 -> today's, the trace's (``v_ref``...): still
#: readable and writable on a measurement, with a DeprecationWarning, until a later release.
RENAMED = {
    "v_d": "v_ref",
    "omega_d": "omega_ref",
    "v_d_rate": "v_ref_rate",
    "omega_d_rate": "omega_ref_rate",
}
#: Fields of :class:`Measurement`, in documentation order.
MEASUREMENT_FIELDS = (
    ("t", "step")
    + STATE_FIELDS
    + MODE_FIELDS["velocity"]
    + MODE_FIELDS["trajectory"]
    + ("dt", "robot", "mode", "actuator")
)


class Measurement:
    """What a controller may see at control step ``step`` (time ``t = step * dt``).

    One object per run, updated in place every step (no allocation on the hot path): read
    what you need during ``compute``; copy what you keep.

    Attributes:
        t: Time [s]. step: Control step index (0 at reset).
        v, omega: Measured forward velocity of P [m/s] and yaw rate [rad/s], with the
            scenario's measurement noise.
        x, y, theta: Pose of P [m, m, rad] (theta unwrapped: continuous over turns).
        wheel_speed_r, wheel_speed_l: Wheel encoder rates [rad/s] (positive rolls forward).
        tau_r_applied, tau_l_applied: The torques the actuators delivered over the previous
            step [N m] (0 at reset); the same values as the last ``applied`` call.
        v_ref, omega_ref, v_ref_rate, omega_ref_rate: Velocity mode: the velocity reference
            [m/s, rad/s] and its rates [m/s^2, rad/s^2], the trace's ``v_ref``...
            (``v_d``... in 0.1: :data:`RENAMED`); NaN in trajectory mode.
        x_r, y_r, theta_r, v_r, omega_r: Trajectory mode: the reference robot's pose (eq. 31)
            [m, m, rad] and speeds [m/s, rad/s]; NaN in velocity mode.
        x_e, y_e, theta_e: Trajectory mode: the pose error in the robot frame (eq. 32)
            [m, m, rad], theta_e wrapped to (-pi, pi]; NaN in velocity mode.
        dt: Control period [s].
        robot: The nominal reduced model :class:`wmr.scenario.params.RobotParams` (m_v [kg], m_w
            [kg m^2], r, R, d [m]): what the controller may assume, not the plant's truth.
        mode: ``"velocity"`` or ``"trajectory"``.
        actuator: The wheel actuators' model (:class:`wmr.actuators.Actuator`): e.g.
            ``actuator.torque_range(wheel_speed)`` -> ``(lo, hi)`` [N m] achievable now.
    """

    __slots__ = MEASUREMENT_FIELDS

    def __init__(self, *, dt: float, robot: RobotParams, mode: str, actuator=None):
        for name in MEASUREMENT_FIELDS:
            object.__setattr__(self, name, NAN)
        self.step = 0
        self.tau_r_applied = self.tau_l_applied = 0.0
        self.dt = dt
        self.robot = robot
        self.mode = mode
        self.actuator = actuator

    def as_dict(self) -> dict:
        """A snapshot of every field (for logging and tests; allocates)."""
        return {name: getattr(self, name) for name in MEASUREMENT_FIELDS}

    def __repr__(self) -> str:
        shown = ", ".join(f"{k}={getattr(self, k)!r}" for k in MEASUREMENT_FIELDS[:9])
        return f"Measurement({shown}, ...)"


def _renamed(old: str, new: str) -> property:
    """A deprecated alias of the field ``new`` (reads and writes it, with a warning)."""
    why = f"Measurement.{old} is deprecated; use Measurement.{new} (the trace's name)"

    def get(self):
        warnings.warn(why, DeprecationWarning, stacklevel=2)
        return getattr(self, new)

    def set(self, value):
        warnings.warn(why, DeprecationWarning, stacklevel=2)
        setattr(self, new, value)

    return property(get, set, doc=f"Deprecated alias of :attr:`{new}`.")


def add_renamed(cls: type) -> type:
    """Give ``cls`` (a measurement class of :data:`MEASUREMENT_FIELDS`) the aliases of
    :data:`RENAMED`."""
    for old, new in RENAMED.items():
        setattr(cls, old, _renamed(old, new))
    return cls


add_renamed(Measurement)


class Controller(ABC):
    """A wheel-torque controller (the protocol of :func:`wmr.loop.run`).

    Subclassing is optional: any object with ``reset``, ``compute`` and ``applied`` of these
    signatures is accepted (duck typing); ``signals``, ``bind``, ``record`` and ``metadata``
    are optional too.

    Attributes:
        name: Shown in errors and stored in the trace's metadata (``controller``).
        modes: The scenario modes it runs in (``"velocity"``, ``"trajectory"``); a scenario
            of another mode is a one-line ConfigError before the first step (a velocity-mode
            controller would read the NaN velocity reference of a trajectory run). Default:
            both.
        outputs: What ``compute`` returns and ``applied`` receives: ``"wheels"`` (default),
            the wheel torques ``(tau_r, tau_l)`` [N m]; or ``"channels"``, the channel forces
            ``(tau_v [N], tau_w [N m])`` of eqs. 12-13, mapped to wheel torques by the loop
            with :func:`channel_to_wheel` and the nominal ``r``, ``R``; ``applied`` then gets
            the delivered channel forces (:func:`wheel_to_channel` of the applied wheel
            torques). The trace records wheel torques either way.
        signals: Names of per-step signals the controller records into the trace
            (:meth:`record`), e.g. its internal states.
        signal_arrays: After :meth:`bind` (the default one): one writable view of the trace's
            array per name of ``signals``, in that order; ``record(j)`` writes element ``j``.
    """

    name: str = ""
    modes: tuple[str, ...] = ALL_MODES
    outputs: str = "wheels"
    signals: tuple[str, ...] = ()

    def reset(self, measurement: Measurement) -> None:
        """Start a run; ``measurement`` is that of t = 0 (called once, before ``compute``)."""

    @abstractmethod
    def compute(self, measurement: Measurement) -> tuple[float, float]:
        """The wheel torques ``(tau_r, tau_l)`` [N m] to hold over the coming control step
        (with ``outputs = "channels"``: the channel forces ``(tau_v [N], tau_w [N m])``).

        They must be finite real numbers; the actuators may deliver less (see ``applied``)."""

    def applied(self, tau_r: float, tau_l: float) -> None:
        """The torques ``(tau_r, tau_l)`` [N m] the actuators delivered over the step just
        taken (the commanded torques clipped by the actuator; a DC motor also by its speed);
        with ``outputs = "channels"`` the delivered channel forces ``(tau_v [N], tau_w
        [N m])``."""

    def bind(self, arrays: dict) -> None:
        """Receive the preallocated trace arrays named by :attr:`signals` (called once) and keep
        views of them in :attr:`signal_arrays` (memoryviews: a scalar write allocates nothing)."""
        self.signal_arrays = [memoryview(arrays[name]) for name in self.signals]

    def record(self, j: int) -> None:
        """Write the values of :attr:`signals` at record index ``j`` (after ``compute``)."""

    def metadata(self) -> dict:
        """Stored in the trace's metadata under ``controller``."""
        return {"name": self.name or type(self).__name__}

    @classmethod
    def batch(cls, params: list[dict]) -> BatchController | None:
        """This class's vectorized form for the runs of a batch (:class:`BatchController`),
        built from each run's ``[controller.params]`` (``params[i]``, as the single run's
        constructor gets them), or None: each run goes through the single-run loop. Each run
        of the batch form must be its single run, bit for bit where the arithmetic allows."""
        return None


class BatchMeasurement:
    """What the controllers of N runs see at control step ``step``: the fields of
    :class:`Measurement`, each an array of N (index ``i``: run ``i``), updated in place
    every step (read during ``compute``, copy what you keep); ``t``, ``step``, ``dt``,
    ``mode`` are the batch's.

    Attributes:
        n: The number of runs.
        rows: The ``(21, n)`` array behind the per-run fields (one row each, in
            :data:`wmr.kernel.step.MEASURED` order): ``v, omega, x, y, theta,
            wheel_speed_r, wheel_speed_l, tau_r_applied, tau_l_applied`` and the reference
            fields of :data:`MODE_FIELDS` (the other mode's NaN).
        robot: The nominal robots: ``robot.m_v``, ``m_w``, ``r``, ``R``, ``d``, arrays of N.
        torque_lo: Each run's lowest torque [N m] (the torque source's range).
        torque_hi: Each run's highest torque [N m].
    """

    def __init__(self, n: int, *, dt: float, robots, mode: str, torque_lo, torque_hi):
        from types import SimpleNamespace

        import numpy as np

        from wmr.kernel.step import MEASURED

        self.n = n
        self.rows = np.full((len(MEASURED), n), np.nan)
        for k, name in enumerate(MEASURED):
            setattr(self, name, self.rows[k])
        self.rows[MEASURED.index("tau_r_applied")] = 0.0
        self.rows[MEASURED.index("tau_l_applied")] = 0.0
        self.t = 0.0
        self.step = 0
        self.dt = dt
        self.mode = mode
        self.robot = SimpleNamespace(
            **{
                k: np.array([getattr(r, k) for r in robots], dtype=float)
                for k in ["m_v", "m_w", "r", "R", "d"]
            }
        )
        self.torque_lo = np.asarray(torque_lo, dtype=float)
        self.torque_hi = np.asarray(torque_hi, dtype=float)


class BatchController(ABC):
    """The controllers of the N runs of a batch at once, on arrays of N: the vectorized form
    of a :class:`Controller` (its ``batch`` classmethod builds it), so that a user's
    controller runs in :func:`wmr.batch.run` and ``wmr sweep`` at the batch's speed.

    The protocol is the scalar one with arrays: ``reset(m)`` once with the measurement of
    t = 0, ``compute(m)`` every step returning ``(tau_r, tau_l)`` (arrays of N [N m], or the
    channel forces with ``outputs = "channels"``), ``applied(tau_r, tau_l)`` with what the
    actuators delivered (arrays of N). ``signals`` are recorded through ``bind`` (one
    ``(N, samples)`` array per name) and ``record(j)`` (write column ``j``). A run whose
    torque is not finite is stopped and rerun alone (its single run's error line); entries of
    stopped runs are computed but ignored. ``metadata(i)``: run ``i``'s, as its single
    controller's ``metadata()``.
    """

    name: str = ""
    modes: tuple[str, ...] = ALL_MODES
    outputs: str = "wheels"
    signals: tuple[str, ...] = ()

    def reset(self, m: BatchMeasurement) -> None:
        """Start the runs; ``m`` is the measurement of t = 0."""

    @abstractmethod
    def compute(self, m: BatchMeasurement):
        """The wheel torques ``(tau_r, tau_l)`` of every run, arrays of N [N m]."""

    def applied(self, tau_r, tau_l) -> None:
        """What the actuators delivered over the step just taken, arrays of N (the loop's own,
        reused every step: copy what you keep)."""

    def bind(self, arrays: dict) -> None:
        """Receive the ``(N, samples)`` arrays named by :attr:`signals` (called once)."""
        self.signal_arrays = [arrays[name] for name in self.signals]

    def record(self, j: int) -> None:
        """Write every run's :attr:`signals` at record index ``j`` (after ``compute``)."""

    def metadata(self, i: int) -> dict:
        """Run ``i``'s controller metadata (its single run's ``metadata()``)."""
        return {"name": self.name or type(self).__name__}


class Observer(ABC):
    """Estimator of the lumped disturbance ``delta`` of one channel of ``m e'' = tau - delta``
    (docs/design.md "The velocity loop and its observer"): ``delta = d + m v_d'`` [N on the v
    channel, N m on omega].

    Constructed as ``Observer(m=..., dt=..., **params)``: the channel's nominal inertia ``m``
    [kg or kg m^2], the control period ``dt`` [s] and the scenario's ``[observer.params]``
    (a two-element list ``[v, omega]`` is split per channel; other values pass as they are).
    Per control step k: ``delta_hat = estimate(de_k)``, then, after the plant has advanced,
    ``update(tau_k, de_k)`` with the channel force ``tau_k`` the actuators applied (or the
    commanded one, ``anti_windup = "none"``) held over the step and the ``e'`` sampled at its
    start (:meth:`step` fuses one step's update with the next estimate). ``reset(de0)`` starts
    a run at ``delta_hat = 0``.
    """

    def __init__(self, m: float, dt: float):
        from wmr import _validate as V

        self.m = V.positive("observer.m", m)
        self.dt = V.positive("control_dt", dt)

    @abstractmethod
    def reset(self, de0: float) -> None:
        """Start at ``delta_hat = 0`` given the first sampled ``e'(0)`` [m/s or rad/s]."""

    @abstractmethod
    def estimate(self, de: float) -> float:
        """``delta_hat`` at the current sample, given the current ``e'``."""

    @abstractmethod
    def update(self, tau: float, de: float) -> None:
        """Advance one step: ``tau`` [N or N m] held over it, ``de`` sampled at its start."""

    def step(self, tau: float, de_prev: float, de: float) -> float:
        """``update(tau, de_prev)`` then ``estimate(de)`` in one call (what the paper's
        controller does every step after the first); override it for speed, with the same
        arithmetic."""
        self.update(tau, de_prev)
        return self.estimate(de)


class TrackingLaw(ABC):
    """A kinematic tracking law (paper Section 5): velocity commands from the pose error.

    Constructed as ``TrackingLaw(**params)`` (``[controller.params]``); called every step as
    ``law(x_e, y_e, theta_e, v_r, omega_r) -> (v_c [m/s], omega_c [rad/s])`` with the pose
    error of eq. 32 [m, m, rad] and the reference speeds.
    """

    @abstractmethod
    def __call__(
        self, x_e: float, y_e: float, theta_e: float, v_r: float, omega_r: float
    ) -> tuple[float, float]:
        """``(v_c, omega_c)``, the commands of the velocity loop."""


__all__ = [
    "ALL_MODES",
    "BatchController",
    "BatchMeasurement",
    "Controller",
    "MEASUREMENT_FIELDS",
    "Measurement",
    "OUTPUTS",
    "Observer",
    "RENAMED",
    "TrackingLaw",
    "channel_to_wheel",
    "wheel_to_channel",
]

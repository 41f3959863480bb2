"""The scenario's frozen dataclasses: a complete, validated run description and the small
records it is made of (initial state, measurement noise, payload events, MuJoCo options).

Reading and writing them as TOML is :mod:`wmr.scenario.toml`; users import both through
:mod:`wmr.scenario`.
"""

from __future__ import annotations

from dataclasses import dataclass, fields, replace

from wmr import _validate as V
from wmr.actuators import ActuatorSpec
from wmr.errors import ConfigError
from wmr.model import ArenaSpec, RobotSpec
from wmr.scenario import disturbances as D
from wmr.scenario.params import (
    BASELINE_KINDS,
    ControllerParams,
    Gains,
    ObserverParams,
    RobotParams,
    TrackingParams,
)
from wmr.scenario.references import (
    TRAJECTORY_KINDS,
    TRAJECTORY_TYPES,
    CircleReference,
    VelocityReference,
)
from wmr.scenario.sensors import SensorSpec

MODES = ("velocity", "trajectory")
# ~40 signals x 8 B x 20e6 samples = 6.4 GB: the most a trace may hold on a 24 GiB machine.
MAX_RECORDS = 20_000_000


@dataclass(frozen=True)
class InitialState:
    """Initial conditions.

    Attributes:
        v, omega: Initial forward velocity [m/s] and yaw rate [rad/s].
        pose: Initial pose (x, y, theta) [m, m, rad] in velocity mode.
        pose_error: ``E_p(0) = (x_e, y_e, theta_e)`` of eq. 32 in trajectory mode [m, m, rad];
            the robot starts at the pose with this error against the reference's pose0.
    """

    v: float = 0.0
    omega: float = 0.0
    pose: tuple[float, float, float] = (0.0, 0.0, 0.0)
    pose_error: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        V.finite("initial.v", self.v)
        V.finite("initial.omega", self.omega)
        for name in ("pose", "pose_error"):
            p = getattr(self, name)
            if not isinstance(p, (list, tuple)) or len(p) != 3:
                raise ConfigError(
                    f"initial.{name}: expected three numbers [x, y, theta], got {p!r}"
                )
            object.__setattr__(
                self, name, tuple(V.finite(f"initial.{name}[{i}]", x) for i, x in enumerate(p))
            )


VELOCITY_SOURCES = ("body", "encoders")
EVENT_KINDS = ("payload",)


@dataclass(frozen=True)
class MeasurementNoise:
    """White Gaussian noise added to the controller's v and omega measurements, seeded.

    Attributes:
        v: Standard deviation on v [m/s]. omega: on omega [rad/s]. seed: generator seed.
    """

    v: float = 0.0
    omega: float = 0.0
    seed: int = 0

    def __post_init__(self) -> None:
        V.nonnegative("noise.v", self.v)
        V.nonnegative("noise.omega", self.omega)
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise ConfigError(f"noise.seed: expected an integer >= 0, got {self.seed!r}")

    @property
    def active(self) -> bool:
        return self.v > 0.0 or self.omega > 0.0


@dataclass(frozen=True)
class PayloadEvent:
    """A payload of ``mass`` [kg] set down on the robot at P at ``time`` [s] (negative: removed).

    A point mass at P adds ``mass`` to the true m_v and nothing to m_w; the controller's nominal
    model keeps the unloaded values, so the DOB sees ``mass * v'`` as a disturbance.
    """

    time: float
    mass: float
    kind: str = "payload"

    def __post_init__(self) -> None:
        V.choice("event.kind", self.kind, EVENT_KINDS)
        V.nonnegative("event.time", self.time)
        V.finite("event.mass", self.mass)


@dataclass(frozen=True)
class NominalModel:
    """What the controller believes the robot to be, where it differs from the robot itself.

    Both plants simulate the true robot (``[robot]``, and payload events); the built-in
    controller, its observers and tracking law, and every plug-in (through
    ``Measurement.robot``) get the nominal one. A field left None is the true robot's value
    (the reduced inertia of the compiled MJCF, :func:`wmr.plants.nominal_robot`): with every
    field None the controller's model is the robot's, exactly as before this table existed.

    Attributes:
        m_v: Forward-channel inertia the controller assumes [kg].
        m_w: Yaw-channel inertia about P the controller assumes [kg m^2].
        wheel_radius: Wheel radius r the controller assumes [m] (its wheel-torque map).
        half_track: Half the track width R the controller assumes [m].
    """

    m_v: float | None = None
    m_w: float | None = None
    wheel_radius: float | None = None
    half_track: float | None = None

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if value is not None:
                object.__setattr__(self, f.name, V.positive(f"nominal.{f.name}", value))

    @property
    def active(self) -> bool:
        """True if the controller's model differs from the robot in some field."""
        return any(getattr(self, f.name) is not None for f in fields(self))

    def of(self, robot: RobotParams) -> RobotParams:
        """The controller's model of ``robot`` (the true reduced model): ``robot`` itself
        (the same object) when no field is set."""
        if not self.active:
            return robot
        pick = {"m_v": "m_v", "m_w": "m_w", "r": "wheel_radius", "R": "half_track"}
        return replace(
            robot,
            **{k: getattr(self, n) for k, n in pick.items() if getattr(self, n) is not None},
        )


@dataclass(frozen=True)
class MujocoOptions:
    """Options of the MuJoCo plant (ignored by the ideal plant).

    Attributes:
        velocity_source: Where the controller's v, omega come from: ``"body"`` (chassis
            velocimeter and gyro at P) or ``"encoders"`` (wheel odometry).
        timestep: Physics timestep [s]; None keeps robot.xml's 1 ms. ``control_dt`` must be an
            integer multiple of it.
    """

    velocity_source: str = "body"
    timestep: float | None = None

    def __post_init__(self) -> None:
        V.choice("mujoco.velocity_source", self.velocity_source, VELOCITY_SOURCES)
        if self.timestep is not None:
            V.positive("mujoco.timestep", self.timestep)


@dataclass(frozen=True)
class Scenario:
    """A complete, validated run description. Units: seconds, metres, radians, newtons.

    ``gains`` (eq. 22's kp, kd) and ``tracking`` (the kinematic law's rho, law) are the paper
    controller's: required (gains) for ``controller.kind = "paper"``; for a baseline or a
    plug-in ``controller.kind`` they are not the controller's settings (those are its
    ``controller.params``), so ``gains`` must be None and ``tracking`` the default, as a
    scenario file of such a controller may not set ``controller.kp``, ``rho`` or ``law``
    (a ConfigError naming the field otherwise: nothing given is silently unused).
    :func:`wmr.scenario.override` switches a scenario's controller with the paper's keys of
    the base left out.

    Attributes:
        name: The run's name (its output directory's, by default).
        mode: ``"velocity"`` (the velocity loop alone, Section 4) or ``"trajectory"`` (the
            tracking law in front of it, Section 5).
        duration: Length of the run [s].
        control_dt: Control period [s]; the torques are held over it.
        record_every: Keep every n-th control step in the trace.
        description: Free text, kept with the run.
        plugin_path: Directories plug-ins are imported from, relative to the scenario file
            (default: its own directory when it names a plug-in).
    """

    name: str
    mode: str
    duration: float
    reference: VelocityReference | CircleReference
    gains: Gains | None = None
    observer: ObserverParams = ObserverParams()
    tracking: TrackingParams = TrackingParams()
    initial: InitialState = InitialState()
    disturbances: tuple = ()
    control_dt: float = 0.001
    record_every: int = 1
    description: str = ""
    robot: RobotSpec = RobotSpec()
    mujoco: MujocoOptions = MujocoOptions()
    arena: ArenaSpec = ArenaSpec()
    noise: MeasurementNoise = MeasurementNoise()
    events: tuple = ()
    controller: ControllerParams = ControllerParams()
    actuator: ActuatorSpec = ActuatorSpec()
    plugin_path: tuple[str, ...] = ()
    nominal: NominalModel = NominalModel()
    sensors: SensorSpec = SensorSpec()

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name.strip():
            raise ConfigError(f"name: expected a non-empty string, got {self.name!r}")
        V.choice("mode", self.mode, MODES)
        V.positive("duration", self.duration)
        V.positive("control_dt", self.control_dt)
        if self.control_dt > self.duration:
            raise ConfigError(
                f"duration: {self.duration} s is shorter than one control step "
                f"(control_dt = {self.control_dt} s)"
            )
        if (
            isinstance(self.record_every, bool)
            or not isinstance(self.record_every, int)
            or self.record_every < 1
        ):
            raise ConfigError(f"record_every: expected an integer >= 1, got {self.record_every!r}")
        if not isinstance(self.description, str):
            raise ConfigError(
                f"description: expected a string, got {type(self.description).__name__}"
            )
        records = self.steps // self.record_every + 1  # an int: exact however large
        if records > MAX_RECORDS:
            shown = f"{records:,}" if records < 10**12 else f"{float(records):.3g}"
            raise ConfigError(
                f"duration: {self.duration} s at control_dt={self.control_dt} s "
                f"records {shown} samples per signal "
                f"(limit {MAX_RECORDS:,}); raise record_every"
            )
        if self.mode == "trajectory" and not isinstance(self.reference, TRAJECTORY_TYPES):
            raise ConfigError(
                f"reference: mode 'trajectory' needs a trajectory reference (kind "
                f"{', '.join(TRAJECTORY_KINDS)}: wmr.scenario.references, wmr.scenario.paths)"
            )
        if self.mode == "velocity" and not isinstance(self.reference, VelocityReference):
            raise ConfigError("reference: mode 'velocity' needs a VelocityReference")
        object.__setattr__(self, "disturbances", tuple(self.disturbances))
        object.__setattr__(self, "events", tuple(self.events))
        for name, value, cls in (
            ("observer", self.observer, ObserverParams),
            ("tracking", self.tracking, TrackingParams),
            ("initial", self.initial, InitialState),
            ("robot", self.robot, RobotSpec),
            ("mujoco", self.mujoco, MujocoOptions),
            ("arena", self.arena, ArenaSpec),
            ("noise", self.noise, MeasurementNoise),
            ("controller", self.controller, ControllerParams),
            ("actuator", self.actuator, ActuatorSpec),
            ("nominal", self.nominal, NominalModel),
            ("sensors", self.sensors, SensorSpec),
        ):
            if not isinstance(value, cls):
                raise ConfigError(f"{name}: expected a {cls.__name__}, got {type(value).__name__}")
        self._check_paper_settings()
        if self.controller.kind in BASELINE_KINDS:  # its [controller.params], field by field
            from wmr.baselines import check_params

            check_params(self.controller.kind, self.controller.params)
        for i, d in enumerate(self.disturbances):
            if not isinstance(d, D.SPECS_TUPLE):
                raise ConfigError(
                    f"disturbance[{i}]: expected a disturbance spec "
                    f"({', '.join(D.KINDS)}), got {type(d).__name__}"
                )
        for i, ev in enumerate(self.events):
            if not isinstance(ev, PayloadEvent):
                raise ConfigError(f"event[{i}]: expected a PayloadEvent, got {type(ev).__name__}")
            if ev.time > self.duration:
                raise ConfigError(
                    f"event[{i}].time: {ev.time} s is after the end of the run "
                    f"(duration = {self.duration} s)"
                )
        object.__setattr__(self, "events", tuple(sorted(self.events, key=lambda e: e.time)))
        # whole control steps (wmr.actuators.delay_steps), checked here: the dt is the scenario's
        self.actuator.delay_steps(self.control_dt)
        self.sensors.delay_steps(self.control_dt)
        if self.mujoco.timestep is not None:
            if self.robot.tyre_timeconst < 2.0 * self.mujoco.timestep:
                raise ConfigError(
                    f"mujoco.timestep: robot.tyre_timeconst = "
                    f"{self.robot.tyre_timeconst} s needs a timestep <= "
                    f"{self.robot.tyre_timeconst / 2} s (MuJoCo: >= 2 steps)"
                )
            ratio = self.control_dt / self.mujoco.timestep
            if ratio < 1.0 - 1e-9 or abs(ratio - round(ratio)) > 1e-9 * ratio:
                raise ConfigError(
                    f"mujoco.timestep: control_dt={self.control_dt} s must be an "
                    f"integer multiple of it, got {self.mujoco.timestep} s"
                )

    def _check_paper_settings(self) -> None:
        """The paper controller's own settings (gains, tracking law) present exactly when
        ``controller.kind`` is the paper's (class docstring)."""
        kind = self.controller.kind
        if kind == "paper":
            if self.gains is None:
                raise ConfigError(
                    "controller.kp: the paper's controller needs its gains "
                    "(controller.kp and controller.kd)"
                )
            if not isinstance(self.gains, Gains):
                raise ConfigError(f"gains: expected a Gains, got {type(self.gains).__name__}")
            return
        what = "baseline" if kind in BASELINE_KINDS else "plug-in controller"
        if self.gains is not None:
            raise ConfigError(
                f"controller.kp: the {what} {kind!r} takes its settings from "
                f"[controller.params], not the paper's gains (leave gains None)"
            )
        if self.tracking != TrackingParams():
            raise ConfigError(
                f"controller.law: the {what} {kind!r} has no tracking law of the paper's "
                f"(controller.rho, controller.law); leave tracking at its default"
            )

    @property
    def steps(self) -> int:
        """Number of control steps: ``round(duration / control_dt)`` (a ConfigError naming
        ``duration`` when the ratio is beyond the float range)."""
        return max(1, V.count("duration", self.duration, self.control_dt))

    def with_duration(self, duration: float) -> Scenario:
        return replace(self, duration=V.positive("duration", duration))

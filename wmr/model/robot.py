"""The robot: :class:`RobotSpec` (its physical parameters) applied to ``models/robot.xml``.

Mass budget (automatic): the spec holds the paper's reduced inertias ``target_m_v`` [kg] and
``target_m_w`` [kg m^2] (eqs. 12-13, wheel spin included); the chassis mass and yaw inertia are
solved so that ``m_v = m_total + 2 J_w / r^2`` and ``m_w = I_P + 2 J_w R^2 / r^2`` hit them exactly
whatever the wheel mass, radius or track. A ``payload_mass`` is added ON TOP of the targets:
:func:`reduced_inertia` then reports the larger values, which the ideal plant and the controller
use too (a loaded robot, not a mismatch; payload events, ``[[event]]``, make a mismatch).
"""

from __future__ import annotations

from dataclasses import dataclass

from dm_control import mjcf

from wmr import _validate as V
from wmr.errors import ConfigError
from wmr.model.names import ROBOT_PREFIX
from wmr.model.paths import ROBOT_XML
from wmr.scenario.params import RobotParams

#: Physics timestep of robot.xml [s] (1 kHz, docs/design.md "The paper's simulations").
TIMESTEP = 0.001

# Geometry of robot.xml that scales with the spec (the values in robot.xml, paper robot).
_XML_R = 0.052
_XML_HALF_TRACK = 0.153
_CHASSIS_BOX = (0.15, 0.12, 0.035)  # half sizes [m]
_CHASSIS_BOX_Z = 0.01  # box centre above P [m]
_SPOKE = (0.045, 0.013, 0.006)
_PAYLOAD_RADIUS = 0.05  # [m] payload modelled as a solid sphere


@dataclass(frozen=True)
class RobotSpec:
    """Physical parameters of the robot; ``RobotSpec()`` is the paper robot of robot.xml.

    Attributes:
        wheel_radius: r [m] (paper 4.2: 0.052).
        half_track: R, wheel-to-P distance [m] (paper 4.2: 2R = 0.306).
        target_m_v: Reduced forward inertia of the unloaded robot [kg] (paper: m = 9).
        target_m_w: Reduced yaw inertia about P of the unloaded robot [kg m^2] (paper: I = 5).
        wheel_mass: Mass of one wheel [kg] (solid cylinder of radius r).
        wheel_width: [m].
        com_offset: d, the unloaded robot's centre of mass ahead of P [m] (paper preset: 0).
        chassis_pitch_inertia: Chassis Iyy [kg m^2] (realistic: ~0.07 for 9 kg and 0.3 m); the
            chassis roll Ixx is set to its (large) Izz, as MuJoCo needs Ixx + Iyy >= Izz.
        payload_mass: Extra point-like mass (solid sphere, radius 0.05 m) on the chassis [kg],
            added on top of the targets. It is part of the robot: the ideal plant and the
            controller's nominal model include it (for a model-plant mismatch use a payload
            event, ``[[event]]``).
        payload_position: (x forward of P, z above P) of the payload centre [m].
        wheel_friction: Tyre-floor Coulomb friction coefficient [-].
        tyre_timeconst: Time constant of the tyre-floor contact [s] (solref, damping ratio 1).
            It sets the cornering creep (MuJoCo's contact velocity stabilization):
            lateral slip ~= v omega * 0.95 * tyre_timeconst / 2 [m/s]. MuJoCo needs
            >= 2 timesteps (0.002 s).
        caster_radius: [m]; caster_offset: caster distance ahead of / behind P [m].
        caster_mass: Mass of the caster bogie [kg] (two point masses at +-caster_offset).
        suspension_stiffness: Bogie spring [N/m]; suspension_damping: [N s/m].
    """

    wheel_radius: float = 0.052
    half_track: float = 0.153
    target_m_v: float = 9.0
    target_m_w: float = 5.0
    wheel_mass: float = 0.25
    wheel_width: float = 0.025
    com_offset: float = 0.0
    chassis_pitch_inertia: float = 0.1
    payload_mass: float = 0.0
    payload_position: tuple[float, float] = (0.0, 0.0)
    wheel_friction: float = 1.0
    tyre_timeconst: float = 0.004
    caster_radius: float = 0.02
    caster_offset: float = 0.12
    caster_mass: float = 0.1
    suspension_stiffness: float = 1000.0
    suspension_damping: float = 20.0

    def __post_init__(self) -> None:
        for name in (
            "wheel_radius",
            "half_track",
            "target_m_v",
            "target_m_w",
            "wheel_mass",
            "wheel_width",
            "wheel_friction",
            "tyre_timeconst",
            "caster_radius",
            "caster_offset",
            "caster_mass",
            "suspension_stiffness",
            "chassis_pitch_inertia",
        ):
            object.__setattr__(self, name, V.positive(f"robot.{name}", getattr(self, name)))
        object.__setattr__(self, "com_offset", V.finite("robot.com_offset", self.com_offset))
        object.__setattr__(
            self, "payload_mass", V.nonnegative("robot.payload_mass", self.payload_mass)
        )
        pp = self.payload_position
        if not isinstance(pp, (list, tuple)) or len(pp) != 2:
            raise ConfigError(
                f"robot.payload_position: expected [x, z] (two numbers) in metres, got {pp!r}"
            )
        object.__setattr__(
            self,
            "payload_position",
            tuple(V.finite(f"robot.payload_position[{i}]", v) for i, v in enumerate(pp)),
        )
        object.__setattr__(
            self,
            "suspension_damping",
            V.nonnegative("robot.suspension_damping", self.suspension_damping),
        )
        if self.tyre_timeconst < 2 * TIMESTEP:
            raise ConfigError(
                f"robot.tyre_timeconst: must be >= 2 timesteps = {2 * TIMESTEP!r} s, "
                f"got {self.tyre_timeconst!r}"
            )
        if self.half_track <= self.wheel_width / 2:
            raise ConfigError(
                f"robot.half_track: must exceed wheel_width / 2 = "
                f"{self.wheel_width / 2!r}, got {self.half_track!r}"
            )
        if self.caster_radius >= self.wheel_radius:
            raise ConfigError(
                f"robot.caster_radius: must be < wheel_radius = "
                f"{self.wheel_radius!r}, got {self.caster_radius!r}"
            )
        if abs(self.com_offset) >= self.caster_offset:
            raise ConfigError(
                f"robot.com_offset: |d| must be < caster_offset = "
                f"{self.caster_offset!r} (else the robot tips), got "
                f"{self.com_offset!r}"
            )
        if self.chassis_mass <= 0.0:
            raise ConfigError(
                f"robot.target_m_v: {self.target_m_v!r} kg leaves no chassis mass "
                f"(wheels take {self.target_m_v - self.chassis_mass!r} kg)"
            )
        _, iyy, izz = self.chassis_inertia
        if izz <= 0.0:
            raise ConfigError(
                f"robot.target_m_w: {self.target_m_w!r} kg m^2 leaves no chassis "
                f"yaw inertia (wheels, casters and COM offset take more)"
            )
        if iyy > 2.0 * izz:
            raise ConfigError(
                f"robot.chassis_pitch_inertia: {iyy!r} violates Ixx + Izz >= Iyy "
                f"(Ixx = Izz = {izz!r}); use <= {2 * izz!r}"
            )

    # Derived quantities (the mass budget, models/README.md).
    @property
    def wheel_spin_inertia(self) -> float:
        """J_w = m r^2 / 2 about the axle [kg m^2]."""
        return 0.5 * self.wheel_mass * self.wheel_radius**2

    @property
    def wheel_transverse_inertia(self) -> float:
        """m (3 r^2 + w^2) / 12 about a wheel diameter [kg m^2]."""
        return self.wheel_mass * (3.0 * self.wheel_radius**2 + self.wheel_width**2) / 12.0

    @property
    def chassis_mass(self) -> float:
        """``target_m_v - 2 m_wheel - 2 J_w / r^2 - m_bogie`` [kg]."""
        return (
            self.target_m_v
            - 2.0 * self.wheel_mass
            - self.caster_mass
            - 2.0 * self.wheel_spin_inertia / self.wheel_radius**2
        )

    @property
    def chassis_com_x(self) -> float:
        """Chassis COM ahead of P [m], placing the unloaded robot's COM at ``com_offset``."""
        return self.com_offset * self._unloaded_mass / self.chassis_mass

    @property
    def _unloaded_mass(self) -> float:
        return self.chassis_mass + 2.0 * self.wheel_mass + self.caster_mass

    @property
    def bogie_inertia(self) -> tuple[float, float, float]:
        """Caster bogie (Ixx, Iyy, Izz) about its COM [kg m^2]: point masses at +-offset."""
        i = self.caster_mass * self.caster_offset**2
        return (0.1 * i, i, i)

    @property
    def chassis_inertia(self) -> tuple[float, float, float]:
        """Chassis (Ixx, Iyy, Izz) about its COM [kg m^2]; Izz closes the yaw budget."""
        R, r = self.half_track, self.wheel_radius
        wheels = 2.0 * (self.wheel_transverse_inertia + self.wheel_mass * R**2)
        spin = 2.0 * self.wheel_spin_inertia * R**2 / r**2
        izz = (
            self.target_m_w
            - wheels
            - spin
            - self.bogie_inertia[2]
            - self.chassis_mass * self.chassis_com_x**2
        )
        return (izz, self.chassis_pitch_inertia, izz)

    @property
    def total_mass(self) -> float:
        """Sum of all body masses [kg] (payload included)."""
        return self._unloaded_mass + self.payload_mass

    def expected_params(self) -> RobotParams:
        """The reduced parameters this spec should compile to (closed form; payload included)."""
        px, _ = self.payload_position
        mp = self.payload_mass
        m_unloaded = self._unloaded_mass
        ip = 0.4 * mp * _PAYLOAD_RADIUS**2 + mp * px**2
        d = (m_unloaded * self.com_offset + mp * px) / (m_unloaded + mp)
        return RobotParams(
            m_v=self.target_m_v + mp,
            m_w=self.target_m_w + ip,
            r=self.wheel_radius,
            R=self.half_track,
            d=d,
        )


def _set_inertial(body, mass: float, pos, diag) -> None:
    inertial = body.inertial
    inertial.mass = mass
    inertial.pos = list(pos)
    inertial.diaginertia = list(diag)


def load_robot(robot: RobotSpec = RobotSpec()) -> mjcf.RootElement:
    """robot.xml with ``robot`` applied (still with its free joint and home keyframe removed)."""
    model = mjcf.from_path(str(ROBOT_XML))
    model.model = ROBOT_PREFIX.rstrip("/")
    r, R = robot.wheel_radius, robot.half_track
    s_r, s_t = r / _XML_R, R / _XML_HALF_TRACK

    # Chassis: mass budget, geometry scaled with r (height) and R (width).
    chassis = model.find("body", "chassis")
    _set_inertial(
        chassis, robot.chassis_mass, (robot.chassis_com_x, 0.0, 0.0), robot.chassis_inertia
    )
    bx, by, bz = _CHASSIS_BOX
    box_size = [bx, by * s_t, bz * s_r]
    for name in ("chassis_visual", "chassis_collision"):
        g = model.find("geom", name)
        g.size = box_size
        g.pos = [0.0, 0.0, _CHASSIS_BOX_Z * s_r]
    model.find("geom", "heading_marker").pos = [0.11, 0.0, (_CHASSIS_BOX_Z + bz) * s_r + 0.003]

    # Casters on the sprung bogie: they touch the floor at the wheels' contact height.
    zc = -(r - robot.caster_radius)
    bogie = model.find("body", "caster_bogie")
    _set_inertial(bogie, robot.caster_mass, (0.0, 0.0, zc), robot.bogie_inertia)
    susp = model.find("joint", "caster_suspension")
    susp.stiffness = robot.suspension_stiffness
    susp.damping = robot.suspension_damping
    for name, sign in (("caster_front", 1.0), ("caster_rear", -1.0)):
        for suffix in ("", "_visual"):
            g = model.find("geom", name + suffix)
            g.pos = [sign * robot.caster_offset, 0.0, zc]
            g.size = [robot.caster_radius]
    caster = model.find("default", "caster").geom
    caster.size = [robot.caster_radius]
    caster.solref = [robot.tyre_timeconst, 1.0]

    # Wheels.
    tyre = model.find("default", "tyre").geom
    tyre.size = [r]
    tyre.friction = [robot.wheel_friction, 0.0, 0.0]
    tyre.solref = [robot.tyre_timeconst, 1.0]
    it, jw = robot.wheel_transverse_inertia, robot.wheel_spin_inertia
    for side, y in (("right", -R), ("left", R)):
        body = model.find("body", f"wheel_{side}")
        body.pos = [0.0, y, 0.0]
        _set_inertial(body, robot.wheel_mass, (0.0, 0.0, 0.0), (it, jw, it))
        model.find("geom", f"wheel_{side}_visual").size = [r, robot.wheel_width / 2]
        model.find("geom", f"wheel_{side}_spoke").size = [
            _SPOKE[0] * s_r,
            robot.wheel_width / 2 + 0.0005,
            _SPOKE[2] * s_r,
        ]

    # Motors: robot.xml's (1.5 N m torque motors); a scenario's [actuator] reconfigures them
    # on the compiled model (wmr.plants.mujoco.MujocoPlant).

    # Payload (only when present: a massless welded body would be pointless).
    if robot.payload_mass > 0.0:
        px, pz = robot.payload_position
        body = chassis.add("body", name="payload", pos=[px, 0.0, pz])
        ip = 0.4 * robot.payload_mass * _PAYLOAD_RADIUS**2
        body.add("inertial", pos=[0, 0, 0], mass=robot.payload_mass, diaginertia=[ip, ip, ip])
        body.add(
            "geom",
            name="payload_visual",
            dclass=model.find("default", "visual"),
            type="sphere",
            size=[_PAYLOAD_RADIUS],
            rgba=[0.8, 0.3, 0.2, 1],
        )
    return model

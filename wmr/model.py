"""The MuJoCo model of the robot and its world, composed in Python with ``dm_control.mjcf``.

``models/robot.xml`` is the robot (MuJoCo Menagerie conventions); :class:`RobotSpec` changes it
without editing XML, :class:`ArenaSpec` describes the world (floor, drawn reference path, ramp,
low-friction patch, obstacles). :func:`build_scene` composes both, :func:`compile_scene` returns a
``mujoco.MjModel``, and :func:`reduced_inertia` computes the ideal model's parameters
``(m_v, m_w, r, R, d)`` from the compiled model, the single source of truth (DESIGN.md section 2).

Mass budget (automatic): the spec holds the paper's reduced inertias ``target_m_v`` [kg] and
``target_m_w`` [kg m^2] (eqs. 12-13, wheel spin included); the chassis mass and yaw inertia are
solved so that ``m_v = m_total + 2 J_w / r^2`` and ``m_w = I_P + 2 J_w R^2 / r^2`` hit them exactly
whatever the wheel mass, radius or track. A ``payload_mass`` is added ON TOP of the targets:
:func:`reduced_inertia` then reports the larger values, which the ideal plant and the controller
use too (a loaded robot, not a mismatch; payload events, ``[[event]]``, make a mismatch).

Nothing here imports a renderer of its own (dm_control's import may probe for an OpenGL backend;
set ``MUJOCO_GL=egl`` on a headless machine to silence GLFW's warning).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import mujoco
import numpy as np
from dm_control import mjcf

from wmr import _validate as V
from wmr.errors import ConfigError
from wmr.params import RobotParams

MODELS_DIR = Path(__file__).resolve().parent.parent / "models"
ROBOT_XML = MODELS_DIR / "robot.xml"
SCENE_XML = MODELS_DIR / "scene.xml"

#: Namespace of the robot in the composed scene (``robot/chassis``, ``robot/right``, ...).
ROBOT_PREFIX = "robot/"

#: Static sink of the paper robot [m]: how far P settles below ``r`` at rest on a flat floor
#: (soft-contact penetration of the tyres under ~42.4 N each, measured with robot.xml's contact
#: settings). Other specs differ by a few micrometres, which the robot absorbs without a visible drop.
STATIC_SINK = 8.91e-6

#: Physics timestep of robot.xml [s] (1 kHz, DESIGN.md section 5).
TIMESTEP = 0.001

# Geometry of robot.xml that scales with the spec (the values in robot.xml, paper robot).
_XML_R = 0.052
_XML_HALF_TRACK = 0.153
_CHASSIS_BOX = (0.15, 0.12, 0.035)  # half sizes [m]
_CHASSIS_BOX_Z = 0.01  # box centre above P [m]
_SPOKE = (0.045, 0.013, 0.006)
_PAYLOAD_RADIUS = 0.05  # [m] payload modelled as a solid sphere


@dataclass(frozen=True)
class Names:
    """Full names of the robot's elements in the composed scene (``prefix`` + robot.xml name).

    ``free_joint`` sits on the attachment frame body ``root_body`` (mjcf cannot attach a model
    whose root body has a free joint); ``chassis`` is welded to it with P at its origin.
    In ``models/scene.xml`` (``<include>``) the same elements have no prefix: use ``Names("")``;
    there the free joint is ``root`` on ``chassis``.
    """

    prefix: str = ROBOT_PREFIX

    def _n(self, name: str) -> str:
        return self.prefix + name

    @property
    def root_body(self) -> str:
        return self.prefix if self.prefix else "chassis"

    @property
    def free_joint(self) -> str:
        return self.prefix + "root/" if self.prefix else "root"

    chassis = property(lambda self: self._n("chassis"))
    caster_bogie = property(lambda self: self._n("caster_bogie"))
    caster_suspension_joint = property(lambda self: self._n("caster_suspension"))
    wheel_right_body = property(lambda self: self._n("wheel_right"))
    wheel_left_body = property(lambda self: self._n("wheel_left"))
    wheel_right_joint = property(lambda self: self._n("wheel_right"))
    wheel_left_joint = property(lambda self: self._n("wheel_left"))
    wheel_right_geom = property(lambda self: self._n("wheel_right_collision"))
    wheel_left_geom = property(lambda self: self._n("wheel_left_collision"))
    site_p = property(lambda self: self._n("P"))
    actuator_right = property(lambda self: self._n("right"))
    actuator_left = property(lambda self: self._n("left"))
    sensors = property(lambda self: {k: self._n(k) for k in SENSORS})


#: Sensor names of robot.xml (before the prefix), in their order in sensordata.
SENSORS = ("wheel_right_pos", "wheel_left_pos", "wheel_right_vel", "wheel_left_vel",
           "chassis_vel", "chassis_gyro", "chassis_pos", "chassis_quat")

#: Names in the scene built by :func:`build_scene`.
NAMES = Names()


# --------------------------------------------------------------------------------------------
# Robot
# --------------------------------------------------------------------------------------------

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
        torque_limit: Symmetric ctrl range of each wheel motor [N m].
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
    torque_limit: float = 1.5
    tyre_timeconst: float = 0.004
    caster_radius: float = 0.02
    caster_offset: float = 0.12
    caster_mass: float = 0.1
    suspension_stiffness: float = 1000.0
    suspension_damping: float = 20.0

    def __post_init__(self) -> None:
        for name in ("wheel_radius", "half_track", "target_m_v", "target_m_w", "wheel_mass",
                     "wheel_width", "wheel_friction", "torque_limit", "tyre_timeconst",
                     "caster_radius", "caster_offset", "caster_mass", "suspension_stiffness",
                     "chassis_pitch_inertia"):
            object.__setattr__(self, name, V.positive(f"robot.{name}", getattr(self, name)))
        object.__setattr__(self, "com_offset", V.finite("robot.com_offset", self.com_offset))
        object.__setattr__(self, "payload_mass",
                           V.nonnegative("robot.payload_mass", self.payload_mass))
        pp = self.payload_position
        if not isinstance(pp, (list, tuple)) or len(pp) != 2:
            raise ConfigError(f"robot.payload_position: expected [x, z] (two numbers) in metres, "
                              f"got {pp!r}")
        object.__setattr__(self, "payload_position",
                           tuple(V.finite(f"robot.payload_position[{i}]", v)
                                 for i, v in enumerate(pp)))
        object.__setattr__(self, "suspension_damping",
                           V.nonnegative("robot.suspension_damping", self.suspension_damping))
        if self.tyre_timeconst < 2 * TIMESTEP:
            raise ConfigError(f"robot.tyre_timeconst: must be >= 2 timesteps = {2 * TIMESTEP!r} s, "
                              f"got {self.tyre_timeconst!r}")
        if self.half_track <= self.wheel_width / 2:
            raise ConfigError(f"robot.half_track: must exceed wheel_width / 2 = "
                              f"{self.wheel_width / 2!r}, got {self.half_track!r}")
        if self.caster_radius >= self.wheel_radius:
            raise ConfigError(f"robot.caster_radius: must be < wheel_radius = "
                              f"{self.wheel_radius!r}, got {self.caster_radius!r}")
        if abs(self.com_offset) >= self.caster_offset:
            raise ConfigError(f"robot.com_offset: |d| must be < caster_offset = "
                              f"{self.caster_offset!r} (else the robot tips), got "
                              f"{self.com_offset!r}")
        if self.chassis_mass <= 0.0:
            raise ConfigError(f"robot.target_m_v: {self.target_m_v!r} kg leaves no chassis mass "
                              f"(wheels take {self.target_m_v - self.chassis_mass!r} kg)")
        _, iyy, izz = self.chassis_inertia
        if izz <= 0.0:
            raise ConfigError(f"robot.target_m_w: {self.target_m_w!r} kg m^2 leaves no chassis "
                              f"yaw inertia (wheels, casters and COM offset take more)")
        if iyy > 2.0 * izz:
            raise ConfigError(f"robot.chassis_pitch_inertia: {iyy!r} violates Ixx + Izz >= Iyy "
                              f"(Ixx = Izz = {izz!r}); use <= {2 * izz!r}")

    # Derived quantities (the mass budget, models/README.md).
    @property
    def wheel_spin_inertia(self) -> float:
        """J_w = m r^2 / 2 about the axle [kg m^2]."""
        return 0.5 * self.wheel_mass * self.wheel_radius ** 2

    @property
    def wheel_transverse_inertia(self) -> float:
        """m (3 r^2 + w^2) / 12 about a wheel diameter [kg m^2]."""
        return self.wheel_mass * (3.0 * self.wheel_radius ** 2 + self.wheel_width ** 2) / 12.0

    @property
    def chassis_mass(self) -> float:
        """``target_m_v - 2 m_wheel - 2 J_w / r^2 - m_bogie`` [kg]."""
        return (self.target_m_v - 2.0 * self.wheel_mass - self.caster_mass
                - 2.0 * self.wheel_spin_inertia / self.wheel_radius ** 2)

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
        i = self.caster_mass * self.caster_offset ** 2
        return (0.1 * i, i, i)

    @property
    def chassis_inertia(self) -> tuple[float, float, float]:
        """Chassis (Ixx, Iyy, Izz) about its COM [kg m^2]; Izz closes the yaw budget."""
        R, r = self.half_track, self.wheel_radius
        wheels = 2.0 * (self.wheel_transverse_inertia + self.wheel_mass * R ** 2)
        spin = 2.0 * self.wheel_spin_inertia * R ** 2 / r ** 2
        izz = (self.target_m_w - wheels - spin - self.bogie_inertia[2]
               - self.chassis_mass * self.chassis_com_x ** 2)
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
        ip = 0.4 * mp * _PAYLOAD_RADIUS ** 2 + mp * px ** 2
        d = (m_unloaded * self.com_offset + mp * px) / (m_unloaded + mp)
        return RobotParams(m_v=self.target_m_v + mp, m_w=self.target_m_w + ip,
                           r=self.wheel_radius, R=self.half_track, d=d)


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
    _set_inertial(chassis, robot.chassis_mass, (robot.chassis_com_x, 0.0, 0.0),
                  robot.chassis_inertia)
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
            _SPOKE[0] * s_r, robot.wheel_width / 2 + 0.0005, _SPOKE[2] * s_r]

    # Motors.
    for name in ("right", "left"):
        model.find("actuator", name).ctrlrange = [-robot.torque_limit, robot.torque_limit]

    # Payload (only when present: a massless welded body would be pointless).
    if robot.payload_mass > 0.0:
        px, pz = robot.payload_position
        body = chassis.add("body", name="payload", pos=[px, 0.0, pz])
        ip = 0.4 * robot.payload_mass * _PAYLOAD_RADIUS ** 2
        body.add("inertial", pos=[0, 0, 0], mass=robot.payload_mass, diaginertia=[ip, ip, ip])
        body.add("geom", name="payload_visual", dclass=model.find("default", "visual"),
                 type="sphere", size=[_PAYLOAD_RADIUS], rgba=[0.8, 0.3, 0.2, 1])
    return model


# --------------------------------------------------------------------------------------------
# Arena
# --------------------------------------------------------------------------------------------

def _floats(name: str, value, n: int, check=V.finite) -> tuple[float, ...]:
    if not isinstance(value, (list, tuple)) or len(value) != n:
        raise ConfigError(f"{name}: expected {n} numbers, got {value!r}")
    return tuple(check(f"{name}[{i}]", v) for i, v in enumerate(value))


@dataclass(frozen=True)
class Incline:
    """A planar ramp rising along +x, its corners rounded so the robot drives on smoothly.

    The nominal profile is the floor up to ``x = start``, a straight slope of ``length``
    (along the slope) at ``angle_deg``, then a flat top of ``top_length``. Both corners are
    rounded with circular arcs of ``fillet_radius`` (tangent to both lines, so the arcs begin
    ``fillet_radius * tan(alpha / 2)`` before each corner): no step and no kink. The fillet is
    needed, not cosmetic: the robot rests on four collinear points (rear caster, wheels, front
    caster), and a sharp valley would lift the wheels off the ground on the casters.

    Attributes:
        angle_deg: Slope angle alpha [deg], in (0, 30].
        start: x of the (nominal) foot corner [m].
        length: Length along the slope between the nominal corners [m].
        width: Across the slope (y) [m], centred on ``y``.
        top_length: Flat top after the slope [m] (0: none, the ramp ends in a drop).
        fillet_radius: Radius of the rounded corners [m]. Over a crest, keep
            ``v^2 / fillet_radius`` well below g (the arcs are chords of <= 0.5 deg, each a
            small kick): at ~2 m/s over a 1 m crest the wheels skip for a few ms.
        y: Centre line of the ramp [m].
    """

    angle_deg: float = 10.0
    start: float = 1.0
    length: float = 2.0
    width: float = 2.0
    top_length: float = 1.0
    fillet_radius: float = 2.0
    y: float = 0.0

    def __post_init__(self) -> None:
        a = V.positive("arena.incline.angle_deg", self.angle_deg)
        if a > 30.0:
            raise ConfigError(f"arena.incline.angle_deg: must be <= 30 (casters and chassis "
                              f"need clearance), got {a!r}")
        for name in ("length", "width", "fillet_radius"):
            V.positive(f"arena.incline.{name}", getattr(self, name))
        V.nonnegative("arena.incline.top_length", self.top_length)
        V.finite("arena.incline.start", self.start)
        V.finite("arena.incline.y", self.y)
        n_corners = 2 if self.top_length > 0 else 1
        if n_corners * self.tangent > self.length:
            raise ConfigError(f"arena.incline.length: {self.length!r} m is shorter than the "
                              f"fillets need ({n_corners} x {self.tangent:.3g} m)")
        if 0 < self.top_length < self.tangent:
            raise ConfigError(f"arena.incline.top_length: must be 0 or >= {self.tangent:.3g} m "
                              f"(the crest fillet), got {self.top_length!r}")

    @property
    def alpha(self) -> float:
        """Slope angle [rad]."""
        return math.radians(self.angle_deg)

    @property
    def height(self) -> float:
        """Height of the top [m]."""
        return self.length * math.sin(self.alpha)

    @property
    def tangent(self) -> float:
        """Distance from a nominal corner to where its fillet begins or ends [m]."""
        return self.fillet_radius * math.tan(self.alpha / 2)

    @property
    def crest_x(self) -> float:
        """x of the nominal crest corner [m]."""
        return self.start + self.length * math.cos(self.alpha)

    @property
    def end_x(self) -> float:
        """x where the ramp ends [m]."""
        return self.crest_x + self.top_length

    def surface_height(self, x: float) -> float:
        """Ground height [m] at ``x`` along the ramp's centre line (0 off the ramp)."""
        a, rho, t, h = self.alpha, self.fillet_radius, self.tangent, self.height
        xs, xc = self.start, self.crest_x
        if x <= xs - t or x > self.end_x:
            return 0.0
        if x <= xs + t * math.cos(a):  # foot fillet, centre (xs - t, rho)
            return rho - math.sqrt(max(rho ** 2 - (x - (xs - t)) ** 2, 0.0))
        if self.top_length == 0.0 or x <= xc - t * math.cos(a):  # straight slope
            return (x - xs) * math.tan(a)
        if x <= xc + t:  # crest fillet, centre (xc + t, h - rho)
            return h - rho + math.sqrt(max(rho ** 2 - (x - (xc + t)) ** 2, 0.0))
        return h

    def slope_at(self, x: float) -> float:
        """Surface angle [rad] at ``x`` (the robot's nose-up pitch there)."""
        e = 1e-6
        return math.atan((self.surface_height(x + e) - self.surface_height(x - e)) / (2 * e))

    def profile(self, max_step_deg: float = 0.5) -> np.ndarray:
        """(K, 2) points (x, z) [m] of the surface, arcs split into chords of <= max_step_deg."""
        a, t = self.alpha, self.tangent
        n = max(2, math.ceil(self.angle_deg / max_step_deg))
        xs, xc = self.start, self.crest_x
        pts = [(xs - t, 0.0)]
        # foot arc: angle phi from 0 to alpha around (xs - t, rho)
        rho = self.fillet_radius
        for k in range(1, n + 1):
            phi = a * k / n
            pts.append((xs - t + rho * math.sin(phi), rho - rho * math.cos(phi)))
        if self.top_length == 0.0:
            pts.append((xc, self.height))
            return np.array(pts)
        h = self.height
        for k in range(0, n + 1):  # crest arc: slope angle from alpha down to 0
            phi = a * (n - k) / n
            pts.append((xc + t - rho * math.sin(phi), h - rho + rho * math.cos(phi)))
        pts.append((self.end_x, h))
        return np.array(pts)


@dataclass(frozen=True)
class FrictionPatch:
    """Rectangle ``[x0, x1] x [y0, y1]`` [m] of the floor with tyre friction ``mu`` [-].

    Flush with the floor: with a patch the floor collides as five coplanar boxes (the patch
    and four around it) whose tops are at z = 0; the patch's geom priority (2) beats the tyre's
    (1) so its friction governs; the casters (priority 3) stay frictionless.
    """

    x0: float
    x1: float
    y0: float
    y1: float
    mu: float = 0.1

    def __post_init__(self) -> None:
        for n in ("x0", "x1", "y0", "y1"):
            V.finite(f"arena.low_friction_patch.{n}", getattr(self, n))
        V.positive("arena.low_friction_patch.mu", self.mu)
        if not (self.x0 < self.x1 and self.y0 < self.y1):
            raise ConfigError(f"arena.low_friction_patch: need x0 < x1 and y0 < y1, got "
                              f"[{self.x0}, {self.x1}, {self.y0}, {self.y1}]")


@dataclass(frozen=True)
class Obstacle:
    """A static box standing on the floor: centre (x, y) [m], half sizes [m], yaw [deg]."""

    x: float
    y: float
    size: tuple[float, float, float] = (0.1, 0.1, 0.1)
    yaw_deg: float = 0.0

    def __post_init__(self) -> None:
        V.finite("arena.obstacle.x", self.x)
        V.finite("arena.obstacle.y", self.y)
        V.finite("arena.obstacle.yaw_deg", self.yaw_deg)
        object.__setattr__(self, "size", _floats("arena.obstacle.size", self.size, 3, V.positive))


@dataclass(frozen=True)
class ArenaSpec:
    """The world around the robot.

    Attributes:
        floor_size: Floor half sizes (x, y) [m].
        path: Optional (N, 2) xy points [m] of the reference path, drawn as visual-only
            segments (group 1, no collision). Decimate long paths (one geom per segment).
        incline: Optional :class:`Incline`.
        low_friction_patch: Optional :class:`FrictionPatch` (or ``(x0, x1, y0, y1, mu)``).
        obstacles: Static boxes (:class:`Obstacle`).
        top_camera: (x, y, height) [m] of the top-down camera ``top`` (fovy 60 deg: it sees a
            square of side ~1.15 height).
    """

    floor_size: tuple[float, float] = (10.0, 10.0)
    path: tuple[tuple[float, float], ...] | None = None
    incline: Incline | None = None
    low_friction_patch: FrictionPatch | None = None
    obstacles: tuple[Obstacle, ...] = ()
    top_camera: tuple[float, float, float] = (0.0, 0.0, 10.0)

    def __post_init__(self) -> None:
        object.__setattr__(self, "floor_size",
                           _floats("arena.floor_size", self.floor_size, 2, V.positive))
        object.__setattr__(self, "top_camera", _floats("arena.top_camera", self.top_camera, 3))
        if self.top_camera[2] <= 0:
            raise ConfigError(f"arena.top_camera: height must be > 0, got {self.top_camera[2]!r}")
        if self.path is not None:
            try:
                pts = np.asarray(self.path, dtype=float)
            except (TypeError, ValueError):
                raise ConfigError("arena.path: expected an (N, 2) sequence of xy points") from None
            if pts.ndim != 2 or pts.shape[1] != 2 or pts.shape[0] < 2:
                raise ConfigError(f"arena.path: expected an (N, 2) sequence with N >= 2, got "
                                  f"shape {pts.shape}")
            if not np.all(np.isfinite(pts)):
                raise ConfigError("arena.path: points must be finite")
            object.__setattr__(self, "path", tuple(map(tuple, pts.tolist())))
        if self.incline is not None and not isinstance(self.incline, Incline):
            raise ConfigError(f"arena.incline: expected an Incline, got {self.incline!r}")
        p = self.low_friction_patch
        if p is not None and not isinstance(p, FrictionPatch):
            if isinstance(p, (list, tuple)) and len(p) == 5:
                p = FrictionPatch(*p)
            else:
                raise ConfigError(f"arena.low_friction_patch: expected [x0, x1, y0, y1, mu], "
                                  f"got {p!r}")
            object.__setattr__(self, "low_friction_patch", p)
        if p is not None:
            lx, ly = self.floor_size
            if p.x0 <= -lx or p.x1 >= lx or p.y0 <= -ly or p.y1 >= ly:
                raise ConfigError("arena.low_friction_patch: must lie inside the floor")
        obstacles = tuple(self.obstacles)
        for o in obstacles:
            if not isinstance(o, Obstacle):
                raise ConfigError(f"arena.obstacles: expected Obstacle items, got {o!r}")
        object.__setattr__(self, "obstacles", obstacles)


_FLOOR_THICKNESS = 0.05  # [m] half thickness of the collision boxes that replace the plane


def _build_arena(arena: ArenaSpec, robot: RobotSpec) -> mjcf.RootElement:
    root = mjcf.RootElement(model="wmr_scene")
    root.statistic.center = [0, 0, 0.1]
    root.statistic.extent = 1.0
    root.visual.headlight.diffuse = [0.6, 0.6, 0.6]
    root.visual.headlight.ambient = [0.3, 0.3, 0.3]
    root.visual.headlight.specular = [0, 0, 0]
    getattr(root.visual, "global").offwidth = 1280
    getattr(root.visual, "global").offheight = 720
    root.asset.add("texture", name="skybox", type="skybox", builtin="gradient",
                   rgb1=[0.3, 0.5, 0.7], rgb2=[0, 0, 0], width=512, height=3072)
    tex = root.asset.add("texture", name="groundplane", type="2d", builtin="checker",
                         mark="edge", rgb1=[0.2, 0.3, 0.4], rgb2=[0.1, 0.2, 0.3],
                         markrgb=[0.8, 0.8, 0.8], width=300, height=300)
    mat = root.asset.add("material", name="groundplane", texture=tex, texuniform=True,
                         texrepeat=[2, 2], reflectance=0.2)
    wb = root.worldbody
    wb.add("light", name="sun", pos=[0, 0, 5], dir=[0, 0, -1], directional=True)
    lx, ly = arena.floor_size
    patch = arena.low_friction_patch
    floor = wb.add("geom", name="floor", type="plane", size=[lx, ly, 0.05], material=mat,
                   friction=[1, 0, 0])
    if patch is not None:
        # The plane cannot have a hole: it becomes visual only and the floor collides as the
        # patch plus four boxes around it, all with their tops at z = 0 (flush).
        floor.contype = 0
        floor.conaffinity = 0
        t = _FLOOR_THICKNESS

        def floor_box(name, x0, x1, y0, y1, **kw):
            wb.add("geom", name=name, type="box", group=3, rgba=[0.5, 0.5, 0.5, 0],
                   pos=[(x0 + x1) / 2, (y0 + y1) / 2, -t],
                   size=[(x1 - x0) / 2, (y1 - y0) / 2, t], **kw)

        floor_box("floor_xneg", -lx, patch.x0, -ly, ly, friction=[1, 0, 0])
        floor_box("floor_xpos", patch.x1, lx, -ly, ly, friction=[1, 0, 0])
        floor_box("floor_yneg", patch.x0, patch.x1, -ly, patch.y0, friction=[1, 0, 0])
        floor_box("floor_ypos", patch.x0, patch.x1, patch.y1, ly, friction=[1, 0, 0])
        # priority 2 > tyre (1): the patch's friction, condim AND solref govern tyre contacts,
        # so it carries the tyre's contact time constant (same sink and creep as the floor).
        floor_box("low_friction_patch", patch.x0, patch.x1, patch.y0, patch.y1,
                  friction=[patch.mu, 0, 0], condim=3, priority=2,
                  solref=[robot.tyre_timeconst, 1.0])
        wb.add("geom", name="low_friction_patch_visual", type="box", group=1, contype=0,
               conaffinity=0, rgba=[0.9, 0.9, 1.0, 0.6],
               pos=[(patch.x0 + patch.x1) / 2, (patch.y0 + patch.y1) / 2, 0.0],
               size=[(patch.x1 - patch.x0) / 2, (patch.y1 - patch.y0) / 2, 0.0005])

    inc = arena.incline
    if inc is not None:
        # one box per chord of the profile, its top face on the chord (1 cm thick below it):
        # consecutive tops meet at the profile points, so the surface is continuous.
        t = 0.01
        pts = inc.profile()
        for k in range(len(pts) - 1):
            (x0, z0), (x1, z1) = pts[k], pts[k + 1]
            length = math.hypot(x1 - x0, z1 - z0)
            if length < 1e-9:
                continue
            phi = math.atan2(z1 - z0, x1 - x0)  # nose-up angle of this chord
            centre = [(x0 + x1) / 2 + t * math.sin(phi), inc.y, (z0 + z1) / 2 - t * math.cos(phi)]
            wb.add("geom", name=f"ramp_{k}", type="box", size=[length / 2, inc.width / 2, t],
                   pos=centre, quat=[math.cos(-phi / 2), 0.0, math.sin(-phi / 2), 0.0],
                   friction=[1, 0, 0], rgba=[0.6, 0.5, 0.4, 1])

    for i, o in enumerate(arena.obstacles):
        yaw = math.radians(o.yaw_deg)
        wb.add("geom", name=f"obstacle_{i}", type="box", size=list(o.size),
               pos=[o.x, o.y, o.size[2]], quat=[math.cos(yaw / 2), 0, 0, math.sin(yaw / 2)],
               rgba=[0.7, 0.3, 0.3, 1])

    if arena.path is not None:
        pts = arena.path
        for i in range(len(pts) - 1):
            (x0, y0), (x1, y1) = pts[i], pts[i + 1]
            if (x0, y0) == (x1, y1):
                continue
            wb.add("geom", name=f"path_{i}", type="capsule", group=1, contype=0, conaffinity=0,
                   size=[0.01], fromto=[x0, y0, 0.002, x1, y1, 0.002],
                   rgba=[0.95, 0.2, 0.2, 0.8])

    # track: follows the robot's centre of mass (the world's subtree COM = the robot's: the
    # world's geoms are massless) without rotating with it: smooth.
    wb.add("camera", name="track", mode="trackcom", pos=[-1.6, -1.6, 1.2],
           xyaxes=[1, -1, 0, 0.4, 0.4, 1])
    cx, cy, ch = arena.top_camera
    wb.add("camera", name="top", mode="fixed", pos=[cx, cy, ch], xyaxes=[1, 0, 0, 0, 1, 0],
           fovy=60)
    return root


# --------------------------------------------------------------------------------------------
# Composition
# --------------------------------------------------------------------------------------------

def build_scene(robot: RobotSpec = RobotSpec(), arena: ArenaSpec = ArenaSpec()) -> mjcf.RootElement:
    """Compose the arena and the robot (attached under :data:`ROBOT_PREFIX`, with a free joint).

    The scene carries a ``home`` keyframe: the robot at rest at the origin, heading +x.
    """
    if not isinstance(robot, RobotSpec):
        raise ConfigError(f"robot: expected a RobotSpec, got {type(robot).__name__}")
    if not isinstance(arena, ArenaSpec):
        raise ConfigError(f"arena: expected an ArenaSpec, got {type(arena).__name__}")
    model = load_robot(robot)
    chassis = model.find("body", "chassis")
    chassis.freejoint.remove()
    chassis.pos = None  # P = the attachment frame's origin = the free body's origin
    for key in list(model.keyframe.all_children()):
        key.remove()
    root = _build_arena(arena, robot)
    frame = root.attach(model)
    frame.add("freejoint", name="root")
    z0 = robot.wheel_radius - STATIC_SINK
    frame.pos = [0.0, 0.0, z0]
    root.keyframe.add("key", name="home", qpos=[0, 0, z0, 1, 0, 0, 0, 0, 0, 0])
    return root


def compile_scene(robot: RobotSpec = RobotSpec(), arena: ArenaSpec = ArenaSpec()) -> mujoco.MjModel:
    """:func:`build_scene` compiled to a ``mujoco.MjModel`` (via the XML string and its assets)."""
    root = build_scene(robot, arena)
    try:
        return mujoco.MjModel.from_xml_string(root.to_xml_string(), root.get_assets())
    except ValueError as exc:  # a spec MuJoCo rejects (should be caught by validation first)
        raise ConfigError(f"scene: MuJoCo cannot compile it: {exc}") from exc


def _names_for(model: mujoco.MjModel) -> Names:
    """The :class:`Names` that fit ``model``: the composed scene, or robot.xml / scene.xml."""
    if mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, NAMES.chassis) >= 0:
        return NAMES
    if mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "chassis") >= 0:
        return Names("")
    raise ConfigError("model: no body named 'robot/chassis' or 'chassis'")


def _free_joint(model: mujoco.MjModel, names: Names) -> int:
    chassis = model.body(names.chassis).id
    root = int(model.body_rootid[chassis])
    for j in range(model.body_jntadr[root], model.body_jntadr[root] + model.body_jntnum[root]):
        if model.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE:
            return j
    raise ConfigError("model: the robot has no free joint")


def wheel_radius(model: mujoco.MjModel) -> float:
    """r [m]: radius of the right tyre's collision sphere."""
    return float(model.geom(_names_for(model).wheel_right_geom).size[0])


def initial_qpos(model: mujoco.MjModel, x: float = 0.0, y: float = 0.0, theta: float = 0.0,
                 *, ground_height: float = 0.0, pitch: float = 0.0) -> np.ndarray:
    """qpos with the robot at rest at pose ``(x, y, theta)`` [m, m, rad] (the home keyframe
    generalised): P at ``(x, y)``, settled on the ground (r minus :data:`STATIC_SINK` above it),
    wheel angles 0. ``ground_height`` [m] is the ground under P and ``pitch`` [rad] the nose-up
    slope along the heading (for a robot placed on an :class:`Incline`: ``incline.alpha``)."""
    names = _names_for(model)
    j = _free_joint(model, names)
    adr = model.jnt_qposadr[j]
    qpos = model.qpos0.copy()
    h = (wheel_radius(model) - STATIC_SINK) / math.cos(pitch)
    # orientation: yaw theta about world z, then nose-up pitch (rotation about body y by -pitch)
    qyaw = np.array([math.cos(theta / 2), 0, 0, math.sin(theta / 2)])
    qpitch = np.array([math.cos(-pitch / 2), 0, math.sin(-pitch / 2), 0])
    quat = np.empty(4)
    mujoco.mju_mulQuat(quat, qyaw, qpitch)
    qpos[adr:adr + 7] = [x, y, ground_height + h, *quat]
    for jn in (names.wheel_right_joint, names.wheel_left_joint, names.caster_suspension_joint):
        qpos[model.jnt_qposadr[model.joint(jn).id]] = 0.0
    return qpos


def rolling_jacobian(model: mujoco.MjModel, data: mujoco.MjData) -> np.ndarray:
    """S (nv x 2): qvel = S [v, omega] under rolling without slipping, at ``data``'s pose.

    v [m/s] is P's velocity along the heading, omega [rad/s] the yaw rate. Free joint: linear
    velocity of the free body's origin in the world frame, angular velocity in its body frame
    (MuJoCo's convention). Wheel rates make each tyre's ground contact point stand still.
    Needs ``mj_kinematics`` (or ``mj_forward``) on ``data``.
    """
    names = _names_for(model)
    j = _free_joint(model, names)
    dof = model.jnt_dofadr[j]
    body = model.jnt_bodyid[j]
    p = data.site(names.site_p).xpos
    heading = data.site(names.site_p).xmat.reshape(3, 3)[:, 0].copy()
    heading[2] = 0.0
    heading /= np.linalg.norm(heading)
    z = np.array([0.0, 0.0, 1.0])
    S = np.zeros((model.nv, 2))
    S[dof:dof + 3, 0] = heading
    S[dof:dof + 3, 1] = np.cross(z, data.xpos[body] - p)
    S[dof + 3:dof + 6, 1] = data.xmat[body].reshape(3, 3).T @ z
    r = wheel_radius(model)
    for jn, bn in ((names.wheel_right_joint, names.wheel_right_body),
                   (names.wheel_left_joint, names.wheel_left_body)):
        jid = model.joint(jn).id
        centre = data.xpos[model.body(bn).id]
        axis = data.xaxis[jid]
        contact_arm = -r * z  # wheel centre -> ground contact point
        gain = np.cross(axis, contact_arm) @ heading  # contact velocity per unit joint rate
        # velocity of the wheel centre due to (v, omega): v heading + omega z x (c - p)
        for k, vc in enumerate((heading, np.cross(z, centre - p))):
            S[model.jnt_dofadr[jid], k] = -(vc @ heading) / gain
    return S


def reduced_inertia(model: mujoco.MjModel, *, coupling_tol: float = 1e-6) -> RobotParams:
    """The ideal model's parameters computed from the compiled model (single source of truth).

    ``[m_v, m_vw; m_vw, m_w] = S^T M S`` at the home pose (M from ``mj_fullM``, S from
    :func:`rolling_jacobian`); r from the tyre collision sphere, R from the wheel body
    positions, d from the robot's COM relative to P along the heading. Raises ConfigError if
    the channels couple (``|m_vw| > coupling_tol sqrt(m_v m_w)``: a lateral COM offset).
    Works on the composed scene and on robot.xml / scene.xml.
    """
    names = _names_for(model)
    data = mujoco.MjData(model)
    data.qpos[:] = initial_qpos(model)
    mujoco.mj_forward(model, data)
    M = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, data, M)
    S = rolling_jacobian(model, data)
    Mbar = S.T @ M @ S
    m_v, m_w, m_vw = float(Mbar[0, 0]), float(Mbar[1, 1]), float(Mbar[0, 1])
    if abs(m_vw) > coupling_tol * math.sqrt(m_v * m_w):
        raise ConfigError(f"model: v and omega couple (S^T M S off-diagonal {m_vw:.3g}); the "
                          "decoupled model (12)-(13) needs the COM on the robot's x axis")
    p = data.site(names.site_p).xpos
    heading = data.site(names.site_p).xmat.reshape(3, 3)[:, 0]
    root = model.jnt_bodyid[_free_joint(model, names)]
    d = float((data.subtree_com[root] - p) @ heading)
    wr = data.xpos[model.body(names.wheel_right_body).id]
    wl = data.xpos[model.body(names.wheel_left_body).id]
    R = 0.5 * float(np.linalg.norm(wl - wr))
    return RobotParams(m_v=m_v, m_w=m_w, r=wheel_radius(model), R=R, d=d)

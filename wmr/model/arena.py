"""The world around the robot: :class:`ArenaSpec` (floor, drawn reference path, ramp,
low-friction patch, obstacles, cameras) and its MJCF root, :func:`_build_arena`."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from dm_control import mjcf

from wmr import _validate as V
from wmr.errors import ConfigError
from wmr.model.robot import RobotSpec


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
            raise ConfigError(
                f"arena.incline.angle_deg: must be <= 30 (casters and chassis "
                f"need clearance), got {a!r}"
            )
        for name in ("length", "width", "fillet_radius"):
            V.positive(f"arena.incline.{name}", getattr(self, name))
        V.nonnegative("arena.incline.top_length", self.top_length)
        V.finite("arena.incline.start", self.start)
        V.finite("arena.incline.y", self.y)
        n_corners = 2 if self.top_length > 0 else 1
        if n_corners * self.tangent > self.length:
            raise ConfigError(
                f"arena.incline.length: {self.length!r} m is shorter than the "
                f"fillets need ({n_corners} x {self.tangent:.3g} m)"
            )
        if 0 < self.top_length < self.tangent:
            raise ConfigError(
                f"arena.incline.top_length: must be 0 or >= {self.tangent:.3g} m "
                f"(the crest fillet), got {self.top_length!r}"
            )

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
            return rho - math.sqrt(max(rho**2 - (x - (xs - t)) ** 2, 0.0))
        if self.top_length == 0.0 or x <= xc - t * math.cos(a):  # straight slope
            return (x - xs) * math.tan(a)
        if x <= xc + t:  # crest fillet, centre (xc + t, h - rho)
            return h - rho + math.sqrt(max(rho**2 - (x - (xc + t)) ** 2, 0.0))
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
            raise ConfigError(
                f"arena.low_friction_patch: need x0 < x1 and y0 < y1, got "
                f"[{self.x0}, {self.x1}, {self.y0}, {self.y1}]"
            )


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
        object.__setattr__(
            self, "floor_size", _floats("arena.floor_size", self.floor_size, 2, V.positive)
        )
        object.__setattr__(self, "top_camera", _floats("arena.top_camera", self.top_camera, 3))
        if self.top_camera[2] <= 0:
            raise ConfigError(f"arena.top_camera: height must be > 0, got {self.top_camera[2]!r}")
        if self.path is not None:
            try:
                pts = np.asarray(self.path, dtype=float)
            except (TypeError, ValueError):
                raise ConfigError("arena.path: expected an (N, 2) sequence of xy points") from None
            if pts.ndim != 2 or pts.shape[1] != 2 or pts.shape[0] < 2:
                raise ConfigError(
                    f"arena.path: expected an (N, 2) sequence with N >= 2, got shape {pts.shape}"
                )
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
                raise ConfigError(
                    f"arena.low_friction_patch: expected [x0, x1, y0, y1, mu], got {p!r}"
                )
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
    root.asset.add(
        "texture",
        name="skybox",
        type="skybox",
        builtin="gradient",
        rgb1=[0.3, 0.5, 0.7],
        rgb2=[0, 0, 0],
        width=512,
        height=3072,
    )
    tex = root.asset.add(
        "texture",
        name="groundplane",
        type="2d",
        builtin="checker",
        mark="edge",
        rgb1=[0.2, 0.3, 0.4],
        rgb2=[0.1, 0.2, 0.3],
        markrgb=[0.8, 0.8, 0.8],
        width=300,
        height=300,
    )
    mat = root.asset.add(
        "material",
        name="groundplane",
        texture=tex,
        texuniform=True,
        texrepeat=[2, 2],
        reflectance=0.2,
    )
    wb = root.worldbody
    wb.add("light", name="sun", pos=[0, 0, 5], dir=[0, 0, -1], directional=True)
    lx, ly = arena.floor_size
    patch = arena.low_friction_patch
    floor = wb.add(
        "geom", name="floor", type="plane", size=[lx, ly, 0.05], material=mat, friction=[1, 0, 0]
    )
    if patch is not None:
        # The plane cannot have a hole: it becomes visual only and the floor collides as the
        # patch plus four boxes around it, all with their tops at z = 0 (flush).
        floor.contype = 0
        floor.conaffinity = 0
        t = _FLOOR_THICKNESS

        def floor_box(name, x0, x1, y0, y1, **kw):
            wb.add(
                "geom",
                name=name,
                type="box",
                group=3,
                rgba=[0.5, 0.5, 0.5, 0],
                pos=[(x0 + x1) / 2, (y0 + y1) / 2, -t],
                size=[(x1 - x0) / 2, (y1 - y0) / 2, t],
                **kw,
            )

        floor_box("floor_xneg", -lx, patch.x0, -ly, ly, friction=[1, 0, 0])
        floor_box("floor_xpos", patch.x1, lx, -ly, ly, friction=[1, 0, 0])
        floor_box("floor_yneg", patch.x0, patch.x1, -ly, patch.y0, friction=[1, 0, 0])
        floor_box("floor_ypos", patch.x0, patch.x1, patch.y1, ly, friction=[1, 0, 0])
        # priority 2 > tyre (1): the patch's friction, condim AND solref govern tyre contacts,
        # so it carries the tyre's contact time constant (same sink and creep as the floor).
        floor_box(
            "low_friction_patch",
            patch.x0,
            patch.x1,
            patch.y0,
            patch.y1,
            friction=[patch.mu, 0, 0],
            condim=3,
            priority=2,
            solref=[robot.tyre_timeconst, 1.0],
        )
        wb.add(
            "geom",
            name="low_friction_patch_visual",
            type="box",
            group=1,
            contype=0,
            conaffinity=0,
            rgba=[0.9, 0.9, 1.0, 0.6],
            pos=[(patch.x0 + patch.x1) / 2, (patch.y0 + patch.y1) / 2, 0.0],
            size=[(patch.x1 - patch.x0) / 2, (patch.y1 - patch.y0) / 2, 0.0005],
        )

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
            wb.add(
                "geom",
                name=f"ramp_{k}",
                type="box",
                size=[length / 2, inc.width / 2, t],
                pos=centre,
                quat=[math.cos(-phi / 2), 0.0, math.sin(-phi / 2), 0.0],
                friction=[1, 0, 0],
                rgba=[0.6, 0.5, 0.4, 1],
            )

    for i, o in enumerate(arena.obstacles):
        yaw = math.radians(o.yaw_deg)
        wb.add(
            "geom",
            name=f"obstacle_{i}",
            type="box",
            size=list(o.size),
            pos=[o.x, o.y, o.size[2]],
            quat=[math.cos(yaw / 2), 0, 0, math.sin(yaw / 2)],
            rgba=[0.7, 0.3, 0.3, 1],
        )

    if arena.path is not None:
        pts = arena.path
        for i in range(len(pts) - 1):
            (x0, y0), (x1, y1) = pts[i], pts[i + 1]
            if (x0, y0) == (x1, y1):
                continue
            wb.add(
                "geom",
                name=f"path_{i}",
                type="capsule",
                group=1,
                contype=0,
                conaffinity=0,
                size=[0.01],
                fromto=[x0, y0, 0.002, x1, y1, 0.002],
                rgba=[0.95, 0.2, 0.2, 0.8],
            )

    # track: follows the robot's centre of mass (the world's subtree COM = the robot's: the
    # world's geoms are massless) without rotating with it: smooth.
    wb.add(
        "camera",
        name="track",
        mode="trackcom",
        pos=[-1.6, -1.6, 1.2],
        xyaxes=[1, -1, 0, 0.4, 0.4, 1],
    )
    cx, cy, ch = arena.top_camera
    wb.add("camera", name="top", mode="fixed", pos=[cx, cy, ch], xyaxes=[1, 0, 0, 0, 1, 0], fovy=60)
    return root

"""The composed scene: the arena with the robot attached (free joint, ``home`` keyframe),
compiled to a ``mujoco.MjModel``, and the robot's rest state at any pose (:func:`initial_qpos`)."""

from __future__ import annotations

import copy
import functools
import math

import mujoco
import numpy as np
from dm_control import mjcf

from wmr.errors import ConfigError
from wmr.model.arena import ArenaSpec, _build_arena
from wmr.model.names import _free_joint, _names_for, wheel_radius
from wmr.model.robot import RobotSpec, load_robot

#: Static sink of the paper robot [m]: how far P settles below ``r`` at rest on a flat floor
#: (soft-contact penetration of the tyres under ~42.4 N each, measured with robot.xml's contact
#: settings). Other specs differ by a few micrometres, which the robot absorbs without a visible
#: drop.
STATIC_SINK = 8.91e-6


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


#: Compiled scenes kept for reuse, by ``(robot, arena)`` (compiling one takes ~0.1 s, copying
#: it ~4 ms; a batch, a sweep and the per-run fallback build the same few scenes over and over).
SCENE_CACHE = 16


def compile_scene(robot: RobotSpec = RobotSpec(), arena: ArenaSpec = ArenaSpec()) -> mujoco.MjModel:
    """:func:`build_scene` compiled to a ``mujoco.MjModel`` (via the XML string and its assets):
    a copy of the process's compiled model of ``(robot, arena)``, the caller's own to edit."""
    if not isinstance(robot, RobotSpec):
        raise ConfigError(f"robot: expected a RobotSpec, got {type(robot).__name__}")
    if not isinstance(arena, ArenaSpec):
        raise ConfigError(f"arena: expected an ArenaSpec, got {type(arena).__name__}")
    return copy.copy(_compiled(robot, arena))


@functools.lru_cache(maxsize=SCENE_CACHE)
def _compiled(robot: RobotSpec, arena: ArenaSpec) -> mujoco.MjModel:
    """The scene compiled once (never handed out: :func:`compile_scene` copies it)."""
    root = build_scene(robot, arena)
    try:
        return mujoco.MjModel.from_xml_string(root.to_xml_string(), root.get_assets())
    except ValueError as exc:  # a spec MuJoCo rejects (should be caught by validation first)
        raise ConfigError(f"scene: MuJoCo cannot compile it: {exc}") from exc


def initial_qpos(
    model: mujoco.MjModel,
    x: float = 0.0,
    y: float = 0.0,
    theta: float = 0.0,
    *,
    ground_height: float = 0.0,
    pitch: float = 0.0,
) -> np.ndarray:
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
    qpos[adr : adr + 7] = [x, y, ground_height + h, *quat]
    for jn in (names.wheel_right_joint, names.wheel_left_joint, names.caster_suspension_joint):
        qpos[model.jnt_qposadr[model.joint(jn).id]] = 0.0
    return qpos

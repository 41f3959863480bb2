"""The MuJoCo model of the robot and its world, composed in Python with ``dm_control.mjcf``.

``models/robot.xml`` is the robot (MuJoCo Menagerie conventions); :class:`RobotSpec` changes it
without editing XML, :class:`ArenaSpec` describes the world (floor, drawn reference path, ramp,
low-friction patch, obstacles). :func:`build_scene` composes both, :func:`compile_scene` returns a
``mujoco.MjModel``, and :func:`reduced_inertia` computes the ideal model's parameters
``(m_v, m_w, r, R, d)`` from the compiled model, the single source of truth (docs/design.md
"Notation and the reduced model").

One concept per module, all re-exported here (``from wmr import model as M`` keeps working):

- :mod:`wmr.model.paths`: where the MJCF files are (:data:`MODELS_DIR`, :data:`ROBOT_XML`,
  :data:`SCENE_XML`);
- :mod:`wmr.model.names`: element names in a compiled model (:class:`Names`, :data:`NAMES`,
  :data:`SENSORS`, :data:`ROBOT_PREFIX`) and the lookups that find them;
- :mod:`wmr.model.robot`: :class:`RobotSpec`, its mass budget, and :func:`load_robot`;
- :mod:`wmr.model.arena`: :class:`ArenaSpec`, :class:`Incline`, :class:`FrictionPatch`,
  :class:`Obstacle`;
- :mod:`wmr.model.compose`: :func:`build_scene`, :func:`compile_scene`, :func:`initial_qpos`;
- :mod:`wmr.model.reduced`: :func:`rolling_jacobian`, :func:`reduced_inertia`.

Imports run one way: paths, names <- robot <- arena <- compose <- reduced (no circles).
Nothing here imports a renderer of its own (dm_control's import may probe for an OpenGL backend;
set ``MUJOCO_GL=egl`` on a headless machine to silence GLFW's warning).
"""

from wmr.model.arena import ArenaSpec, FrictionPatch, Incline, Obstacle
from wmr.model.arena import _build_arena as _build_arena  # re-exported (tests)
from wmr.model.compose import STATIC_SINK, build_scene, compile_scene, initial_qpos
from wmr.model.names import (
    NAMES,
    ROBOT_PREFIX,
    SENSORS,
    Names,
    wheel_radius,
)
from wmr.model.names import _free_joint as _free_joint  # re-exported: wmr.plants.mujoco
from wmr.model.names import _names_for as _names_for
from wmr.model.paths import MODELS_DIR, ROBOT_XML, SCENE_XML
from wmr.model.reduced import reduced_inertia, rolling_jacobian
from wmr.model.robot import TIMESTEP, RobotSpec, load_robot

__all__ = [
    "MODELS_DIR",
    "NAMES",
    "ROBOT_PREFIX",
    "ROBOT_XML",
    "SCENE_XML",
    "SENSORS",
    "STATIC_SINK",
    "TIMESTEP",
    "ArenaSpec",
    "FrictionPatch",
    "Incline",
    "Names",
    "Obstacle",
    "RobotSpec",
    "build_scene",
    "compile_scene",
    "initial_qpos",
    "load_robot",
    "reduced_inertia",
    "rolling_jacobian",
    "wheel_radius",
]

"""Names of the robot's elements in a compiled model, and the lookups that find them.

The composed scene (:func:`wmr.model.build_scene`) puts robot.xml under :data:`ROBOT_PREFIX`;
``models/robot.xml`` and ``models/scene.xml`` have no prefix; :func:`_names_for` tells them apart.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco

from wmr.errors import ConfigError

#: Namespace of the robot in the composed scene (``robot/chassis``, ``robot/right``, ...).
ROBOT_PREFIX = "robot/"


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
SENSORS = (
    "wheel_right_pos",
    "wheel_left_pos",
    "wheel_right_vel",
    "wheel_left_vel",
    "chassis_vel",
    "chassis_gyro",
    "chassis_pos",
    "chassis_quat",
)

#: Names in the scene built by :func:`build_scene`.
NAMES = Names()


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

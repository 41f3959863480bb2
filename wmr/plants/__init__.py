"""Plants behind one interface: the paper's ideal model and the MuJoCo contact model."""

from __future__ import annotations

import functools

from wmr import _validate as V
from wmr.plants.base import Plant

PLANTS = ("ideal", "mujoco")


@functools.lru_cache(maxsize=16)
def _reduced(spec):
    from wmr import model

    return model.reduced_inertia(model.compile_scene(spec))


def nominal_robot(spec=None):
    """The reduced model (m_v, m_w, r, R, d) that both plants and the controller share,
    computed from the compiled MJCF of ``spec`` (a :class:`wmr.model.RobotSpec`; default: the
    paper robot): the MuJoCo model is the single source of truth (docs/design.md "Notation and the
    reduced model")."""
    from wmr.model import RobotSpec

    return _reduced(RobotSpec() if spec is None else spec)


def make_plant(kind: str, scenario, **options) -> Plant:
    """Build plant ``kind`` (one of :data:`PLANTS`) for ``scenario``."""
    V.choice("plant", kind, PLANTS)
    if kind == "ideal":
        from wmr.plants.ideal import IdealPlant

        if options:
            raise V.ConfigError(
                f"plant: the ideal plant takes no options, got {', '.join(options)}"
            )
        return IdealPlant(
            nominal_robot(scenario.robot),
            scenario.control_dt,
            scenario.disturbances,
            scenario.events,
            scenario.actuator,
        ).built_for(scenario)
    from wmr.plants.mujoco import MujocoPlant

    return MujocoPlant.from_scenario(scenario, **options)


__all__ = ["PLANTS", "Plant", "make_plant", "nominal_robot"]

"""Plants behind one interface: the paper's ideal model and the MuJoCo contact model."""

from __future__ import annotations

from wmr import _validate as V
from wmr.plants.base import Plant

PLANTS = ("ideal", "mujoco")


def nominal_robot():
    """The reduced model (m_v, m_w, r, R, d) both plants and the controller share."""
    from wmr.params import PAPER_ROBOT

    return PAPER_ROBOT


def make_plant(kind: str, scenario, **options) -> Plant:
    """Build plant ``kind`` (one of :data:`PLANTS`) for ``scenario``."""
    V.choice("plant", kind, PLANTS)
    if kind == "ideal":
        from wmr.plants.ideal import IdealPlant

        if options:
            raise V.ConfigError(f"plant: the ideal plant takes no options, got {', '.join(options)}")
        return IdealPlant(nominal_robot(), scenario.control_dt, scenario.disturbances)
    from wmr.plants.mujoco import MujocoPlant

    return MujocoPlant.from_scenario(scenario, **options)


__all__ = ["PLANTS", "Plant", "make_plant", "nominal_robot"]

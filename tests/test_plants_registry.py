"""wmr.plants: make_plant's registry and the nominal robot both plants share.

``make_plant(kind, scenario)`` builds exactly the plant of that kind for the scenario's
physics (its robot, control rate, disturbances, payload events and actuator), built for it
(``check_scenario`` accepts it); a bad kind or option is a one-line ConfigError naming the
field and the valid choices. ``nominal_robot`` is the reduced model of the compiled MJCF.
"""

from __future__ import annotations

from dataclasses import replace

import pytest

from wmr import plants
from wmr.actuators import ActuatorSpec
from wmr.errors import ConfigError
from wmr.model import RobotSpec, compile_scene, reduced_inertia
from wmr.plants import PLANTS, make_plant, nominal_robot
from wmr.plants.ideal import IdealPlant
from wmr.plants.mujoco import MujocoPlant
from wmr.scenario import MujocoOptions, PayloadEvent, presets
from wmr.scenario import disturbances as D


def _scenario():
    base = presets.get("paper-velocity").with_duration(0.2)
    return replace(
        base,
        name="registry",
        control_dt=0.002,
        robot=replace(base.robot, target_m_v=10.5, wheel_friction=0.8),
        disturbances=(D.Sinusoid("v", 0.4, 3.0, 20.0), D.Step("omega", 0.05, time=0.01)),
        events=(PayloadEvent(time=0.02, mass=1.5),),
        actuator=ActuatorSpec(torque_limit=0.6),
    )


def _states(plant, steps: int = 20):
    """The plant's state after ``steps`` control steps of the same wheel torques."""
    plant.reset((0.0, 0.0, 0.0), 0.1, 0.0)
    out = []
    for k in range(steps):
        plant.step(0.9, 0.2 - 0.01 * k)
        out.append((plant.t, plant.x, plant.y, plant.theta, plant.v, plant.omega, plant.d_v))
    return out


def test_the_registry_lists_both_plants():
    assert PLANTS == ("ideal", "mujoco") and plants.PLANTS is PLANTS
    assert set(plants.__all__) == {"PLANTS", "Plant", "make_plant", "nominal_robot"}


def test_nominal_robot_is_the_reduced_model_of_the_compiled_robot():
    assert nominal_robot() == reduced_inertia(compile_scene(RobotSpec()))
    assert nominal_robot(None) == nominal_robot(RobotSpec())
    heavy = RobotSpec(target_m_v=12.0, target_m_w=0.9)
    got = nominal_robot(heavy)
    assert got == reduced_inertia(compile_scene(heavy)) and got != nominal_robot()
    # the MJCF's mass budget meets its targets: m_v and m_w as asked (to the compiler's
    # rounding of the inertia it sums, ~1e-15 relative)
    assert got.m_v == pytest.approx(12.0, rel=1e-12) and got.m_w == pytest.approx(0.9, rel=1e-12)
    assert nominal_robot(heavy) is got  # cached: one compile per spec


def test_make_plant_ideal_is_the_ideal_plant_of_the_scenario_s_physics():
    sc = _scenario()
    plant = make_plant("ideal", sc)
    assert type(plant) is IdealPlant and plant.name == "ideal"
    assert plant.robot == nominal_robot(sc.robot) and plant.dt == 0.002
    assert plant.actuator.spec == sc.actuator
    direct = IdealPlant(nominal_robot(sc.robot), 0.002, sc.disturbances, sc.events, sc.actuator)
    assert _states(plant) == _states(direct)  # the same physics, bit for bit
    # built for it: its own scenario passes the check, other physics does not
    assert plant.scenario_name == "registry"
    plant.check_scenario(sc)
    with pytest.raises(ConfigError, match="^plant: built for scenario 'registry', whose event "):
        plant.check_scenario(replace(sc, name="other", events=()))
    for change in (
        {"disturbances": ()},
        {"robot": RobotSpec()},
        {"control_dt": 0.001},
    ):
        other = _states(make_plant("ideal", replace(sc, **change)), 10)
        assert other != _states(make_plant("ideal", sc), 10), change


def test_make_plant_mujoco_is_the_mujoco_plant_of_the_scenario():
    sc = replace(_scenario(), mujoco=MujocoOptions(velocity_source="encoders"))
    plant = make_plant("mujoco", sc)
    assert type(plant) is MujocoPlant and plant.name == "mujoco"
    assert plant.scenario_name == "registry" and plant.dt == 0.002
    plant.check_scenario(sc)
    direct = MujocoPlant.from_scenario(sc)
    assert _states(plant, 5) == _states(direct, 5)
    # options go to the MuJoCo plant: another velocity source measures other speeds
    body = make_plant("mujoco", sc, velocity_source="body")
    assert _states(body, 5) == _states(MujocoPlant.from_scenario(sc, velocity_source="body"), 5)
    assert _states(body, 5) != _states(plant, 5)
    with pytest.raises(ConfigError, match=r"^plant: unknown MuJoCo option\(s\) gain; "):
        make_plant("mujoco", sc, gain=2.0)


@pytest.mark.parametrize("kind", ["euler", "Ideal", "", None, 3])
def test_an_unknown_plant_is_a_one_line_error_naming_the_choices(kind):
    with pytest.raises(ConfigError) as info:
        make_plant(kind, _scenario())
    assert str(info.value) == f"plant: {kind!r} is not one of 'ideal', 'mujoco'"


def test_the_ideal_plant_takes_no_options():
    with pytest.raises(ConfigError) as info:
        make_plant("ideal", _scenario(), velocity_source="body", arena=None)
    assert str(info.value) == (
        "plant: the ideal plant takes no options, got velocity_source, arena"
    )

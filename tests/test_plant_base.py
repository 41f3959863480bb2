"""The plant interface (wmr.plants.base) and the registry (wmr.plants.make_plant): what a plant
is before it runs, the physics it was built for and the scenarios it refuses, payload events
through the subclass hooks, the envelope's words and the divergence error."""

from __future__ import annotations

import math
from dataclasses import replace

import pytest

from wmr.actuators import ActuatorSpec
from wmr.errors import ConfigError, DivergedError
from wmr.model.arena import ArenaSpec
from wmr.plants import PLANTS, make_plant
from wmr.plants.base import (
    SPEED_ENVELOPE,
    YAW_RATE_ENVELOPE,
    Plant,
    envelope_cause,
    physics_key,
)
from wmr.plants.ideal import IdealPlant
from wmr.scenario import MujocoOptions, PayloadEvent, presets
from wmr.scenario.params import PAPER_ROBOT

DT = 0.01
MEASUREMENTS = ("t", "x", "y", "theta", "v", "omega", "wheel_speed_r", "wheel_speed_l")
#: given out of time order; three at 0.3 s (step 30) whose sum depends on the order:
#: ((1.0 + 0.1) + 0.7) + 0.6 = 2.4, sorted by mass ((1.0 + 0.1) + 0.6) + 0.7 = 2.4000000000000004
EVENTS = ((0.3, 0.1), (0.3, 0.7), (0.1, 1.0), (0.3, 0.6))


def _events(events=EVENTS):
    return tuple(PayloadEvent(time=t, mass=m) for t, m in events)


class Coast(Plant):
    """A minimal plant from parts: it coasts (v, omega constant, P does not move) and applies
    the payload events due at each step through the base class's hooks."""

    name = "coast"

    def reset(self, pose, v, omega):
        self._k = 0
        self._reset_events()
        self.t = 0.0
        self.v, self.omega = v, omega

    def step(self, u_r, u_l):
        self._due_events(self._k)
        self._k += 1
        self.t = self._k * self.dt


class Loaded(Coast):
    """Coast that supports payload events: it records each ``_add_mass`` call's mass at its
    step and the payload then."""

    name = "loaded"

    def reset(self, pose, v, omega):
        super().reset(pose, v, omega)
        self.added = []

    def _add_mass(self, mass):
        self.added.append((self._k, mass, self.payload))


# --- a plant before it runs ---------------------------------------------------------------------


def test_a_plant_built_from_parts_is_at_rest_unbound_with_an_unlimited_torque_source():
    """Every measurement is the float 0.0, no scenario is recorded (any is accepted), the
    default actuator is the unlimited torque source; an ActuatorSpec is built, an Actuator
    kept as given; the metadata name the plant; poll and close do nothing on it."""
    plant = IdealPlant(PAPER_ROBOT, DT)
    for name in (*MEASUREMENTS, "d_v", "d_w"):
        value = getattr(plant, name)
        assert type(value) is float and value == 0.0, name
    assert plant.scenario_name is None and plant.scenario_key is None
    plant.check_scenario(presets.get("tuned-velocity"))  # built from parts: nothing to refuse
    assert plant.actuator.spec == ActuatorSpec(torque_limit=math.inf)
    assert plant.default_actuator() == ActuatorSpec(torque_limit=math.inf)
    assert plant.metadata() == {"plant": "ideal"} and Coast(PAPER_ROBOT, DT).metadata() == {
        "plant": "coast"
    }
    assert plant.poll() is None and plant.close() is None
    spec = ActuatorSpec(kind="dc", torque_limit=math.inf)
    built = IdealPlant(PAPER_ROBOT, DT, actuator=spec).actuator
    assert built.spec == spec and built.kind == "dc"
    act = ActuatorSpec(torque_limit=2.0).build()
    assert IdealPlant(PAPER_ROBOT, DT, actuator=act).actuator is act


# --- the physics a plant was built for ----------------------------------------------------------


def test_physics_key_is_the_scenarios_physics_and_on_mujoco_its_arena_without_visuals():
    sc = presets.get("tuned-velocity")
    key = physics_key(sc, "ideal")
    assert key == {
        "robot": sc.robot,
        "actuator": sc.actuator,
        "disturbance": sc.disturbances,
        "event": sc.events,
        "control_dt": sc.control_dt,
    }
    arena = ArenaSpec(floor_size=(7.0, 6.0), path=((0.0, 0.0), (1.0, 2.0)), top_camera=(1, 2, 3))
    sc = replace(sc, arena=arena, mujoco=MujocoOptions(velocity_source="encoders"))
    key_mj = physics_key(sc, "mujoco")
    assert key_mj == {
        **physics_key(sc, "ideal"),
        "mujoco": MujocoOptions(velocity_source="encoders"),
        "arena": ArenaSpec(floor_size=(7.0, 6.0)),  # no path markers, the default camera
    }
    # the path markers and the camera are drawn, never collide: the same physics
    drawn = replace(sc, arena=replace(arena, path=None, top_camera=(0.0, 0.0, 10.0)))
    assert physics_key(drawn, "mujoco") == key_mj
    assert physics_key(drawn, "ideal") == physics_key(sc, "ideal")


def test_built_for_records_the_scenario_and_check_scenario_refuses_other_physics():
    """One line naming the plant's scenario, the fields that differ (in the key's order, "differs"
    for one, "differ" for several) and the other scenario; controller settings may differ."""
    a = presets.get("tuned-velocity").with_duration(0.5)
    plant = IdealPlant(PAPER_ROBOT, a.control_dt, a.disturbances, actuator=a.actuator)
    assert plant.built_for(a) is plant
    assert plant.scenario_name == "tuned-velocity"
    assert plant.scenario_key == physics_key(a, "ideal")
    plant.check_scenario(replace(a, name="gains", gains=replace(a.gains, kp=(1.0, 1.0))))
    head = "plant: built for scenario 'tuned-velocity', whose"
    tail = "from those of 'other'; build a plant for it (wmr.plants.make_plant)"
    for change, words in (
        (dict(events=_events(((0.1, 1.0),))), "event differs"),
        (dict(control_dt=0.002), "control_dt differs"),
        (dict(disturbances=()), "disturbance differs"),
        (
            dict(disturbances=(), actuator=ActuatorSpec(torque_limit=2.0)),
            "actuator, disturbance differ",
        ),
    ):
        with pytest.raises(ConfigError) as err:
            plant.check_scenario(replace(a, name="other", **change))
        assert str(err.value) == f"{head} {words} {tail}"


def test_a_mujoco_plant_also_refuses_another_arena_or_options_but_not_other_drawings():
    a = presets.get("tuned-velocity").with_duration(0.5)
    plant = make_plant("mujoco", a)
    assert plant.scenario_key == physics_key(a, "mujoco")
    plant.check_scenario(replace(a, name="drawn", arena=replace(a.arena, top_camera=(1, 1, 5))))
    for change, field in (
        (dict(arena=ArenaSpec(floor_size=(4.0, 4.0))), "arena"),
        (dict(mujoco=MujocoOptions(velocity_source="encoders")), "mujoco"),
    ):
        with pytest.raises(ConfigError, match=f"^plant: .*, whose {field} differs from"):
            plant.check_scenario(replace(a, name="other", **change))


def test_make_plant_builds_each_registered_kind_and_names_them_for_another():
    sc = presets.get("tuned-velocity").with_duration(0.5)
    assert PLANTS == ("ideal", "mujoco")
    for kind in PLANTS:
        plant = make_plant(kind, sc)
        assert plant.name == kind and plant.scenario_name == sc.name
    with pytest.raises(ConfigError) as err:
        make_plant("bullet", sc)
    assert str(err.value) == "plant: 'bullet' is not one of 'ideal', 'mujoco'"
    with pytest.raises(ConfigError) as err:
        make_plant("ideal", sc, video=True, width=3)
    assert str(err.value) == "plant: the ideal plant takes no options, got video, width"


# --- payload events through the base class ------------------------------------------------------


def test_payload_events_are_sorted_by_step_keeping_their_order_within_one():
    """The running totals after each step with events, the events of one step in the order
    given (float addition is not associative: the order is visible in the last bit); the
    ideal plant's payload after them is the same float."""
    plant = IdealPlant(PAPER_ROBOT, DT, events=_events())
    assert plant.payload_after_steps() == [1.0, ((1.0 + 0.1) + 0.7) + 0.6]
    assert plant.payload_after_steps()[1] == 2.4
    plant.reset((0.0, 0.0, 0.0), 0.0, 0.0)
    for _ in range(31):
        plant.step(0.0, 0.0)
    assert plant.payload == 2.4


def test_events_may_remove_mass_down_to_anything_above_zero():
    """A robot of 9 kg may lose 8.5 kg (0.5 kg are left), not 9 kg."""
    assert IdealPlant(PAPER_ROBOT, DT, events=_events(((0.1, -8.5),))).payload_after_steps() == [
        -8.5
    ]
    with pytest.raises(ConfigError) as err:
        IdealPlant(PAPER_ROBOT, DT, events=_events(((0.1, 2.0), (0.2, -11.0))))
    assert str(err.value) == (
        f"event.mass: the payload events remove more than the robot's {PAPER_ROBOT.m_v} kg"
    )


def test_the_hooks_see_each_event_once_at_its_step_in_order():
    """A subclass's _add_mass gets each event's mass at the step the event is due (ceil of
    time / dt: 0.1 s is step 10, 0.3 s step 30), after the payload counts it; a restart
    replays them; a plant that does not support events says so when the first one is due."""
    plant = Loaded(PAPER_ROBOT, DT, events=_events())
    for _ in range(2):
        plant.reset((0.0, 0.0, 0.0), 0.0, 0.0)
        for _ in range(40):
            plant.step(0.0, 0.0)
        assert plant.added == [(10, 1.0, 1.0), (30, 0.1, 1.1), (30, 0.7, 1.8), (30, 0.6, 2.4)]
        assert plant.payload == 2.4
    coast = Coast(PAPER_ROBOT, DT, events=_events(((0.05, 1.0),)))
    coast.reset((0.0, 0.0, 0.0), 0.0, 0.0)
    for _ in range(5):
        coast.step(0.0, 0.0)
    with pytest.raises(ConfigError) as err:
        coast.step(0.0, 0.0)
    assert str(err.value) == "event: the coast plant does not support payload events"


# --- divergence ---------------------------------------------------------------------------------


def test_diverged_names_the_current_time_and_step():
    plant = Coast(PAPER_ROBOT, DT)
    plant.reset((0.0, 0.0, 0.0), 0.0, 0.0)
    for _ in range(37):
        plant.step(0.0, 0.0)
    err = plant.diverged("speed 131.2 m/s outside the +-100 m/s envelope")
    assert isinstance(err, DivergedError) and err.trace is None
    # t = 37 * 0.01 = 0.37000000000000005: the step is the nearest integer to t / dt
    assert (err.time, err.step) == (37 * DT, 37)
    assert str(err) == "diverged at t = 0.37 s: speed 131.2 m/s outside the +-100 m/s envelope"


def test_envelope_cause_words_each_way_out():
    """Non-finite first, then the speed, then the yaw rate; the envelope is closed (a speed of
    exactly v_max is inside it: the yaw rate is what left)."""
    assert (SPEED_ENVELOPE, YAW_RATE_ENVELOPE) == (100.0, 100.0)
    assert (
        envelope_cause(math.nan, 1e9)
        == "non-finite state (v = nan m/s, omega = 1000000000.0 rad/s)"
    )
    assert envelope_cause(0.5, -math.inf) == "non-finite state (v = 0.5 m/s, omega = -inf rad/s)"
    assert envelope_cause(-131.25, 1e9) == "speed -131.2 m/s outside the +-100 m/s envelope"
    assert envelope_cause(100.0, 150.0) == "yaw rate 150 rad/s outside the +-100 rad/s envelope"
    assert envelope_cause(3.0, -2.5e6, 2.0, 1e6) == "speed 3 m/s outside the +-2 m/s envelope"
    assert (
        envelope_cause(2.0, -2.5e6, 2.0, 1e6)
        == "yaw rate -2.5e+06 rad/s outside the +-1e+06 rad/s envelope"
    )

"""wmr.batch.spec: which scenarios share a batch.

A batch needs one structure: exactly the fields :func:`structure` lists (the time axis, the
controller's code, the signal set, and on MuJoCo the scene) must agree; every number may
differ. Each field that differs is a one-line ConfigError naming it, the two runs and both
values in words; :func:`group` splits scenarios by structure in order of first appearance;
:func:`kept` resolves ``keep_traces``.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from wmr.batch.spec import PLANTS, compatible, group, kept, structure
from wmr.errors import ConfigError
from wmr.model import ArenaSpec, Incline
from wmr.scenario import MeasurementNoise, MujocoOptions, PayloadEvent, presets
from wmr.scenario import disturbances as D
from wmr.scenario.params import ControllerParams, ObserverParams

TAIL = "; a batch needs one structure (wmr.batch.group splits scenarios into compatible batches)"


def _velocity():
    return presets.get("paper-velocity").with_duration(1.0)


def _circle():
    return presets.get("paper-circle").with_duration(1.0)


def test_structure_lists_the_fields_that_select_code_in_order():
    sc = _velocity()
    sines = ((1, ()), (1, ()))
    common = [
        ("mode", "velocity"),
        ("duration", 1000),
        ("control_dt", 0.001),
        ("record_every", 1),
        ("controller.kind", "paper"),
        ("controller.anti_windup", "none"),
        ("observer.kind", "dob"),
        ("controller.law", None),  # velocity mode: no tracking law runs
        ("disturbance", sines),
        ("event", 0),
        ("noise", False),
        ("actuator.kind", "torque"),
        ("sensors", False),
    ]
    assert structure(sc, "ideal") == tuple(common)
    scene = [
        ("arena", ArenaSpec()),
        ("mujoco", MujocoOptions()),
        ("robot.payload_mass", False),
        ("actuator.delay", 0.0),
    ]
    assert structure(sc, "mujoco") == tuple(common + scene)
    assert structure(sc) == structure(sc, None) == structure(sc, "mujoco")
    circ = dict(structure(_circle(), "ideal"))
    assert circ["mode"] == "trajectory" and circ["controller.law"] == "paper"
    # a batch may mix trajectories: the kernel reads each run's own (wmr.kernel.step.reference)
    assert not any(field.startswith("reference") for field in circ)
    kan = replace(_circle(), tracking=replace(_circle().tracking, law="kanayama"))
    assert dict(structure(kan, "ideal"))["controller.law"] == "kanayama"
    hash(structure(sc))  # a dict key for group


def test_the_mujoco_scene_leaves_out_what_is_only_drawn():
    sc = _velocity()
    drawn = replace(sc, arena=ArenaSpec(path=((0.0, 0.0), (1.0, 1.0)), top_camera=(1.0, 2.0, 5.0)))
    assert structure(drawn, "mujoco") == structure(sc, "mujoco")
    compatible([sc, drawn], "mujoco")


def test_bad_plant_and_bad_scenarios_are_one_line_errors():
    assert PLANTS == ("ideal", "mujoco")
    with pytest.raises(ConfigError) as info:
        structure(_velocity(), "euler")
    assert str(info.value) == "plant: 'euler' is not one of 'ideal', 'mujoco'"
    with pytest.raises(ConfigError) as info:
        group([_velocity()], "Ideal")
    assert str(info.value) == "plant: 'Ideal' is not one of 'ideal', 'mujoco'"
    with pytest.raises(ConfigError) as info:
        compatible([_velocity(), {"name": "x"}])
    assert str(info.value) == "scenarios: expected Scenario objects, got dict"


def _plugin_kind(length: int) -> str:
    """A plug-in observer kind (never imported here) whose repr is ``length`` characters."""
    return "p.m:" + "C" * (length - 6)


# (change to run 2, field, shown for run 0, shown for run 2, plant)
INCOMPATIBLE = [
    (lambda sc: _circle(), "mode", "'velocity'", "'trajectory'", "ideal"),
    (
        lambda sc: sc.with_duration(1.5),
        "duration",
        "1000 control steps",
        "1500 control steps",
        "ideal",
    ),
    (
        lambda sc: replace(sc, control_dt=0.002, duration=2.0),
        "control_dt",
        "0.001",
        "0.002",
        "ideal",
    ),
    (lambda sc: replace(sc, record_every=2), "record_every", "1", "2", "ideal"),
    (
        lambda sc: replace(sc, controller=ControllerParams(kind="p.m:Ctl"), gains=None),
        "controller.kind",
        "'paper'",
        "'p.m:Ctl'",
        "ideal",
    ),
    (
        lambda sc: replace(sc, controller=ControllerParams(anti_windup="conditional")),
        "controller.anti_windup",
        "'none'",
        "'conditional'",
        "ideal",
    ),
    (
        lambda sc: replace(sc, observer=ObserverParams(kind="eso")),
        "observer.kind",
        "'dob'",
        "'eso'",
        "ideal",
    ),
    (
        lambda sc: replace(sc, disturbances=sc.disturbances[:1]),
        "disturbance",
        "v: 1 sine term; omega: 1 sine term",
        "v: 1 sine term; omega: none",
        "ideal",
    ),
    (
        lambda sc: replace(
            sc, disturbances=(*sc.disturbances, D.Step("v", 0.1, 0.2), D.Ramp("omega", 1.0))
        ),
        "disturbance",
        "v: 1 sine term; omega: 1 sine term",
        "v: 1 sine term, 2 step terms; omega: 1 sine term, 2 ramp terms",
        "ideal",
    ),
    (
        lambda sc: replace(sc, events=(PayloadEvent(0.5, 1.0),)),
        "event",
        "0 payload events",
        "1 payload event",
        "ideal",
    ),
    (
        lambda sc: replace(sc, noise=MeasurementNoise(omega=0.01)),
        "noise",
        "noise off",
        "noise on",
        "ideal",
    ),
    (
        lambda sc: replace(sc, actuator=replace(sc.actuator, kind="dc")),
        "actuator.kind",
        "'torque'",
        "'dc'",
        "ideal",
    ),
    (
        lambda sc: replace(sc, mujoco=MujocoOptions(velocity_source="encoders")),
        "mujoco",
        "MujocoOptions(velocity_source='body', timestep=None)",
        "MujocoOptions(velocity_source='encoders', timestep=None)",
        "mujoco",
    ),
    (
        lambda sc: replace(sc, robot=replace(sc.robot, payload_mass=2.0)),
        "robot.payload_mass",
        "no payload body",
        "a payload body",
        None,
    ),
    (  # a repr of 60 characters is shown whole, a longer one cut to 57 and "..."
        lambda sc: replace(sc, observer=ObserverParams(kind=_plugin_kind(60))),
        "observer.kind",
        "'dob'",
        repr(_plugin_kind(60)),
        "ideal",
    ),
    (
        lambda sc: replace(sc, observer=ObserverParams(kind=_plugin_kind(61))),
        "observer.kind",
        "'dob'",
        repr(_plugin_kind(61))[:57] + "...",
        "ideal",
    ),
]


@pytest.mark.parametrize("change, field, shown_a, shown_b, plant", INCOMPATIBLE)
def test_each_structure_field_that_differs_is_a_one_line_error(
    change, field, shown_a, shown_b, plant
):
    a = _velocity()
    b = replace(change(a), name="other")
    with pytest.raises(ConfigError) as info:
        compatible([a, a, b], plant)
    assert str(info.value) == (
        f"{field}: runs 0 ('paper-velocity') and 2 ('other') of the batch differ "
        f"({shown_a} vs {shown_b})" + TAIL
    )
    assert group([a, b, a, b, b], plant) == [[0, 2], [1, 3, 4]]
    assert group([b, a, a], plant) == [[0], [1, 2]]


def test_a_payload_body_differs_from_none_but_its_mass_may_vary():
    a = _velocity()
    one, two = (replace(a, robot=replace(a.robot, payload_mass=m)) for m in (1.0, 2.0))
    compatible([one, two], "mujoco")
    with pytest.raises(ConfigError) as info:
        compatible([one, a], "mujoco")
    assert "(a payload body vs no payload body)" in str(info.value)
    compatible([a, one], "ideal")  # the ideal plant has no payload body


def test_the_scene_and_a_payload_body_matter_on_mujoco_only():
    a = _velocity()
    ramp = replace(a, name="ramp", arena=ArenaSpec(incline=Incline()))
    enc = replace(a, name="enc", mujoco=MujocoOptions(velocity_source="encoders"))
    loaded = replace(a, name="loaded", robot=replace(a.robot, payload_mass=2.0))
    compatible([a, ramp, enc, loaded], "ideal")
    assert group([a, ramp, enc, loaded], "ideal") == [[0, 1, 2, 3]]
    assert group([a, ramp, enc, loaded], "mujoco") == [[0], [1], [2], [3]]
    assert group([a, ramp, enc, loaded]) == [[0], [1], [2], [3]]
    with pytest.raises(ConfigError, match=r"^arena: runs 0 \('paper-velocity'\) and 1 \('ramp'\)"):
        compatible([a, ramp])  # default: on either plant


def test_the_tracking_law_matters_in_trajectory_mode_only():
    v, c = _velocity(), _circle()
    kan = lambda sc: replace(sc, name="k", tracking=replace(sc.tracking, law="kanayama"))  # noqa: E731
    compatible([v, kan(v)], "ideal")
    with pytest.raises(ConfigError) as info:
        compatible([c, kan(c)], "ideal")
    assert str(info.value) == (
        "controller.law: runs 0 ('paper-circle') and 1 ('k') of the batch differ "
        "('paper' vs 'kanayama')" + TAIL
    )


def test_every_number_may_differ():
    a = _velocity()
    b = replace(
        a,
        name="b",
        gains=replace(a.gains, kp=(9.0, 1.0)),
        observer=replace(a.observer, gamma=(3.0, 30.0), eso_bandwidth=(10.0, 90.0)),
        reference=replace(a.reference, v=2.0, omega_rate=0.1),
        initial=replace(a.initial, v=0.5),
        disturbances=(D.Sinusoid("v", 0.7, 3.0, 40.0), D.Sinusoid("omega", 0.2, 1.0)),
        noise=replace(a.noise, seed=5),
        robot=replace(a.robot, target_m_v=11.0, wheel_friction=0.5),
        actuator=replace(a.actuator, torque_limit=0.7),
        description="other numbers",
    )
    noisy = [replace(sc, noise=MeasurementNoise(v=0.01 * k, seed=k)) for k, sc in ((1, a), (2, b))]
    events = [replace(sc, events=(PayloadEvent(0.1 * k, 1.0 * k),)) for k, sc in ((1, a), (2, b))]
    switched = [
        replace(sc, disturbances=(D.Step("v", 0.1 * k, 0.2 * k, end=0.9 if k == 1 else None),))
        for k, sc in ((1, a), (2, b))
    ]
    for runs in ([a, b], noisy, events, switched):
        for plant in (None, "ideal", "mujoco"):
            assert compatible(runs, plant) is None
            assert group(runs, plant) == [[0, 1]]
        assert structure(runs[0]) == structure(runs[1])


def test_compatible_names_the_first_run_and_the_first_field_that_differ():
    a = _velocity()
    assert compatible([]) is None and compatible([a]) is None
    b = replace(a, name="b", record_every=2, observer=ObserverParams(kind="eso"))
    c = replace(a, name="c", events=(PayloadEvent(0.5, 1.0),))
    with pytest.raises(ConfigError) as info:
        compatible([a, a, c, b])  # run 2 differs first; its first field is the event
    assert str(info.value).startswith("event: runs 0 ('paper-velocity') and 2 ('c')")
    with pytest.raises(ConfigError) as info:
        compatible(iter([a, b]))  # any iterable; record_every comes before observer.kind
    assert str(info.value).startswith("record_every: runs 0 ('paper-velocity') and 1 ('b')")


def test_group_keeps_first_appearance_order_and_splits_by_max_size():
    a, b = _velocity(), replace(_velocity(), record_every=2)
    assert group([]) == []
    assert group([b, a, b, a, a, b, a], "ideal") == [[0, 2, 5], [1, 3, 4, 6]]
    assert group([a] * 5, max_size=2) == [[0, 1], [2, 3], [4]]
    assert group([a, b, a, b, a], max_size=2) == [[0, 2], [4], [1, 3]]
    assert group([a] * 3, max_size=1) == [[0], [1], [2]]
    assert group([a] * 3, max_size=3) == group([a] * 3, max_size=4) == [[0, 1, 2]]
    assert group([a] * 3, max_size=None) == [[0, 1, 2]]


@pytest.mark.parametrize("bad", [0, -1, 1.5, True, "2"])
def test_a_bad_max_size_is_a_one_line_error(bad):
    with pytest.raises(ConfigError) as info:
        group([_velocity()], max_size=bad)
    assert str(info.value) == f"max_size: expected an integer >= 1 or None, got {bad!r}"


@pytest.mark.parametrize(
    "keep, n, want",
    [
        ("none", 3, ()),
        ("all", 3, (0, 1, 2)),
        (0, 3, ()),
        (2, 3, (0, 1)),
        (5, 3, (0, 1, 2)),
        ([2, 0], 3, (0, 2)),
        ((1,), 3, (1,)),
        (np.array([2, 1]), 3, (1, 2)),
        ([0, 4], 5, (0, 4)),
        ([], 3, ()),
    ],
)
def test_kept_resolves_keep_traces_to_sorted_run_indices(keep, n, want):
    got = kept(keep, n)
    assert got == want and all(type(i) is int for i in got)


@pytest.mark.parametrize(
    "keep, msg",
    [
        (
            "some",
            "'some' is not one of 'none', 'all', an integer >= 0 or a sequence of run indices",
        ),
        (True, "expected 'none', 'all', an integer or indices, got True"),
        (False, "expected 'none', 'all', an integer or indices, got False"),
        (-1, "expected an integer >= 0, got -1"),
        (None, "expected 'none', 'all', an integer or a sequence of run indices, got None"),
        (2.0, "expected 'none', 'all', an integer or a sequence of run indices, got 2.0"),
        ([0.5], "run indices are integers, got 0.5"),
        ([True], "run indices are integers, got True"),
        ([3], "run index 3 is outside the batch (0..2)"),
        ([-1], "run index -1 is outside the batch (0..2)"),
        ([0, 2, 0], "run indices must be distinct, got [0, 2, 0]"),
    ],
)
def test_bad_keep_traces_is_a_one_line_error_naming_keep_traces(keep, msg):
    with pytest.raises(ConfigError) as info:
        kept(keep, 3)
    assert str(info.value) == "keep_traces: " + msg

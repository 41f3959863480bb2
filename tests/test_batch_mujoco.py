"""wmr.batch.mujoco_batch: N MuJoCo plants on MuJoCo's thread-pool batch.

Each simulation of a :class:`MujocoBatch` is its single plant (:class:`MujocoPlant` built for
that run's scenario) stepped with the same actuator inputs, bit for bit, for runs whose robots
(mass, friction), motors (torque limit, unlimited), disturbances and payload events differ in
one batch: the state read back (pose, unwrapped heading, velocities, wheel speeds, the raw
signals), the disturbance recorded and the wrench written (the exact step mean, along the body
axes), the whole MuJoCo state. A run leaving the envelope is flagged alone, at the step its
single plant raises; a deactivated run is no longer stepped while the others go on unaffected;
MuJoCo's warnings are reported per run. (MuJoCo documents its batch bit-identical to one MjData
per simulation; the plant's own operations are the single plant's, so no tolerance is needed.)
"""

from __future__ import annotations

import functools
import math
from dataclasses import replace

import numpy as np
import pytest
from mujoco import batch as mjb

from wmr.batch.mujoco_batch import MujocoBatch
from wmr.errors import ConfigError, DivergedError
from wmr.plants.base import SPEED_ENVELOPE, YAW_RATE_ENVELOPE
from wmr.plants.mujoco import MujocoPlant
from wmr.scenario import MujocoOptions, PayloadEvent, presets
from wmr.scenario import disturbances as D

STATE = ("x", "y", "theta", "v", "omega", "wheel_speed_r", "wheel_speed_l", "d_v", "d_w")
BASE = presets.get("paper-velocity")


def _mixed(duration: float = 0.15):
    """Three runs that differ in everything a batch may vary per run: the robot's mass and
    friction, the torque limit (one unlimited), per-run disturbances (a sinusoid per run, steps
    at other times), two payload events per run at other steps (40, 60, 80; 60, 90, 100: two
    runs' events at step 60), run 2's wheel radius (compiled, not patched), the initial state."""
    runs = []
    for i, (mass, friction, limit) in enumerate(
        [(9.0, 1.0, 1.0), (10.5, 0.5, math.inf), (8.0, 0.8, 0.6)]
    ):
        robot = replace(BASE.robot, target_m_v=mass, wheel_friction=friction)
        if i == 2:  # a robot that is compiled, not patched: its own model (initial height)
            robot = replace(robot, wheel_radius=BASE.robot.wheel_radius * 1.1)
        runs.append(
            replace(
                BASE.with_duration(duration),
                name=f"m{i}",
                robot=robot,
                actuator=replace(BASE.actuator, torque_limit=limit),
                disturbances=(
                    D.Sinusoid("v", 0.5 * (i + 1), 12.0 + 4 * i, 40.0 * i),
                    D.Step("omega", 0.2 - 0.1 * i, time=0.02 + 0.03 * i),
                ),
                events=(
                    PayloadEvent(time=0.04 + 0.02 * i, mass=1.5 + i),
                    PayloadEvent(time=(0.06, 0.09, 0.1)[i], mass=1.0 - 0.25 * i),
                ),
                initial=replace(BASE.initial, v=0.3 * i, omega=0.2 - 0.2 * i),
            )
        )
    return runs


def _inputs(k: int, n: int):
    """Actuator inputs of step k, different per run, beyond +-1 N m (the limits clip them)."""
    u_r = np.array([1.5 * math.sin(0.11 * k + i) + 0.2 * i for i in range(n)])
    u_l = np.array([1.2 * math.cos(0.07 * k + 2 * i) for i in range(n)])
    return u_r, u_l


def _pose(sc):
    return (0.1 * len(sc.name), -0.2, 0.5 + 2.9 * (sc.name[-1] == "1"))  # one heading near pi


def _snapshot(p: MujocoPlant):
    return (
        tuple(getattr(p, k) for k in STATE),
        p.data.qpos.copy(),
        p.data.qvel.copy(),
        p.data.xfrc_applied.copy(),
        _raw(p),
        p.data.ctrl.copy(),
    )


def _raw(p: MujocoPlant):
    """The raw signals of a single plant (RAW_SIGNALS, in order) from its sensors, by name."""
    sd, adr = p.data.sensordata, lambda name: int(p.model.sensor("robot/" + name).adr[0])
    return tuple(
        float(sd[adr(name) + j])
        for name, j in (
            ("wheel_right_vel", 0),
            ("wheel_left_vel", 0),
            ("chassis_vel", 0),
            ("chassis_gyro", 2),
            ("chassis_vel", 1),
            ("chassis_pos", 2),
        )
    )


@functools.cache
def _single(runs: tuple, steps: int, push=None):
    """The reference: each run's single plant stepped with :func:`_inputs` (or ``push``: step
    -> inputs of run 1 replaced), a snapshot after reset and after every step, and the
    DivergedError of the step it raises at (computed once: the single plant is not the
    module under test)."""
    out = []
    for i, sc in enumerate(runs):
        p = MujocoPlant.from_scenario(sc)
        p.reset(_pose(sc), sc.initial.v, sc.initial.omega)
        snaps, err = [_snapshot(p)], None
        for k in range(steps):
            u_r, u_l = _inputs(k, len(runs))
            try:
                p.step(float(u_r[i]), float(u_l[i]))
            except DivergedError as exc:
                err = (k, str(exc))
                break
            snaps.append(_snapshot(p))
        out.append((snaps, err, p.metadata(), p.robot, p.torque_limits, p.warnings()))
    return out


def _batch(runs, nthread=2) -> MujocoBatch:
    b = MujocoBatch(runs, nthread=nthread)
    b.reset(
        np.array([_pose(sc) for sc in runs], dtype=float).T,
        np.array([sc.initial.v for sc in runs]),
        np.array([sc.initial.omega for sc in runs]),
    )
    return b


def _assert_run_is(b: MujocoBatch, i: int, snap, k=None) -> None:
    state, qpos, qvel, xfrc, sensors, ctrl = snap
    got = tuple(float(getattr(b, name)[i]) for name in STATE)
    assert got == state, (k, i, [n for n, a, c in zip(STATE, got, state, strict=True) if a != c])
    assert np.array_equal(b.qpos[i], qpos) and np.array_equal(b.qvel[i], qvel), (k, i)
    assert np.array_equal(b.batch.bind("xfrc_applied")[i], xfrc), (k, i)
    assert np.array_equal(b.ctrl[i], ctrl), (k, i)
    want = dict(zip(MujocoPlant.RAW_SIGNALS, sensors, strict=True))
    assert {name: float(a[i]) for name, a in b.extra_arrays().items()} == want, (k, i)


def test_each_simulation_is_its_single_plant_bit_for_bit_with_per_run_robots():
    runs = tuple(_mixed())
    steps = 150
    ref = _single(runs, steps)
    b = _batch(runs)
    assert b.n == 3 and b.dt == BASE.control_dt and b.substeps == 1
    assert b.name == "mujoco" and b.extra_signals == MujocoPlant.RAW_SIGNALS
    # the base robot, the first patched one (checked), run 2's own
    assert b.models_compiled == 3 and b.scenarios is runs
    for i, (snaps, err, _, robot, limits, warns) in enumerate(ref):
        assert err is None and warns == {}
        assert b.robots[i] == robot
        assert (b.lo[i], b.hi[i]) == limits[0] == limits[1]
        assert (b.encoders[0][i], b.encoders[1][i]) == (0.5 * robot.r, robot.r / (2 * robot.R))
        _assert_run_is(b, i, snaps[0], k=-1)
    assert b.bad is None and b.poll() is None
    for k in range(steps):
        b.step(*_inputs(k, len(runs)))
        assert b.bad is None and b.poll() is None
        for i, (snaps, *_) in enumerate(ref):
            _assert_run_is(b, i, snaps[k + 1], k)
    for i, (_, _, meta, *_) in enumerate(ref):
        assert b.metadata(i) == meta
    # a second reset starts every run afresh: the same runs again (payloads taken off)
    b.reset(
        np.array([_pose(sc) for sc in runs], dtype=float).T,
        np.array([sc.initial.v for sc in runs]),
        np.array([sc.initial.omega for sc in runs]),
    )
    for k in range(steps):
        b.step(*_inputs(k, len(runs)))
    for i, (snaps, *_) in enumerate(ref):
        _assert_run_is(b, i, snaps[steps], steps)
    b.close()


@pytest.mark.parametrize(
    "options", [MujocoOptions(timestep=0.0005), MujocoOptions(velocity_source="encoders")]
)
def test_substeps_shared_disturbances_and_encoder_odometry_are_the_single_plant_s(options):
    """Two physics steps per control step (the wrench of each substep's own step mean), a
    disturbance shared by every run (one evaluation for all), the controller's velocities from
    wheel odometry (r/2 (w_r + w_l), r/(2R) (w_r - w_l), per robot)."""
    shared = (D.Sinusoid("v", 0.8, 15.0, 30.0), D.Sinusoid("omega", 0.3, 9.0, 0.0))
    runs = tuple(
        replace(
            BASE.with_duration(0.1),
            name=f"s{i}",
            mujoco=options,
            disturbances=shared,
            robot=replace(BASE.robot, target_m_v=9.0 + i, wheel_friction=1.0 - 0.3 * i),
        )
        for i in range(2)
    )
    steps = 60
    ref = _single(runs, steps)
    b = _batch(runs)
    assert b.substeps == (2 if options.timestep else 1)
    for k in range(steps):
        b.step(*_inputs(k, len(runs)))
        for i, (snaps, *_) in enumerate(ref):
            _assert_run_is(b, i, snaps[k + 1], k)


def test_a_run_without_disturbance_beside_disturbed_ones():
    """A step on v of amplitude 0 in run 0, 0.7 in run 1, nothing on omega: no wrench and
    d = 0 where there is none."""
    runs = tuple(
        replace(BASE.with_duration(0.05), name=f"z{i}", disturbances=dist, events=())
        for i, dist in enumerate([(D.Step("v", 0.0, time=0.01),), (D.Step("v", 0.7, time=0.01),)])
    )
    ref = _single(runs, 40)
    b = _batch(runs)
    for k in range(40):
        b.step(*_inputs(k, 2))
        for i, (snaps, *_) in enumerate(ref):
            _assert_run_is(b, i, snaps[k + 1], k)
    assert not b.batch.bind("xfrc_applied")[0].any() and b.d_v[1] == 0.7 and b.d_w[1] == 0.0


def test_a_run_leaving_the_envelope_is_flagged_alone_and_the_others_go_on():
    """A push of 1e5 N on run 1 only: it leaves the speed envelope at the step its single plant
    raises DivergedError; flagged there (``bad`` only that step), deactivated, it is no longer
    stepped (not in a substep either: two physics steps per control step), and runs 0 and 2
    stay their single runs to the end."""
    base = replace(BASE.with_duration(0.2), mujoco=MujocoOptions(timestep=0.0005))
    runs = tuple(
        replace(
            base,
            name=f"p{i}",
            robot=replace(base.robot, target_m_v=9.0 - 0.5 * i),
            disturbances=(D.Step("v", -1e5 if i == 1 else -1.0 * i, time=0.02),),
            events=(),
        )
        for i in range(3)
    )
    steps = 80
    ref = _single(runs, steps)
    k_bad, cause = ref[1][1]
    assert 20 <= k_bad < 40 and "m/s outside the +-100 m/s envelope" in cause
    assert ref[0][1] is None and ref[2][1] is None
    b = _batch(runs)
    frozen = None
    for k in range(steps):
        b.step(*_inputs(k, 3))
        if k < k_bad:
            assert b.bad is None, k
        elif k == k_bad:
            assert b.bad is not None and b.bad.dtype == bool
            assert b.bad.tolist() == [False, True, False]
            b.deactivate(np.flatnonzero(b.bad))
            frozen = (b.qpos[1].copy(), b.qvel[1].copy())
        else:
            assert b.bad is None, k  # the dead run is never flagged again
            assert np.array_equal(b.qpos[1], frozen[0]) and np.array_equal(b.qvel[1], frozen[1])
        for i in (0, 2):
            _assert_run_is(b, i, ref[i][0][k + 1], k)
    assert b.poll() is None


def test_mujoco_warnings_are_reported_per_run_and_dead_runs_are_not():
    """An input beyond MuJoCo's 1e10 on an unlimited motor of run 1: MuJoCo zeroes it and
    counts mjWARN_BADCTRL in that simulation only; ``poll`` names that run, its metadata
    counts the warning; taken out, it is polled no more, the other runs never stop."""
    runs = tuple(
        replace(
            BASE.with_duration(0.05),
            name=f"w{i}",
            actuator=replace(BASE.actuator, torque_limit=math.inf),
            events=(),
            disturbances=(),
        )
        for i in range(3)
    )
    b = _batch(runs)
    b.step(np.array([0.1, 2e10, 0.1]), np.zeros(3))
    hit = b.poll()
    assert hit is not None and hit.tolist() == [False, True, False]
    assert b.metadata(1)["mujoco_warnings"] == {"mjWARN_BADCTRL": 1}
    assert b.metadata(0)["mujoco_warnings"] == {} == b.metadata(2)["mujoco_warnings"]
    b.deactivate([1])
    b.step(np.array([0.1, 2e10, 0.1]), np.zeros(3))
    assert b.poll() is None and b.metadata(1)["mujoco_warnings"] == {"mjWARN_BADCTRL": 1}
    b.deactivate([0])
    b.step(np.full(3, 0.1), np.zeros(3))
    assert b.bad is None and b.metadata(2)["mujoco_warnings"] == {}
    # a reset brings every run back: stepped alike, the three runs (one robot, at rest) move
    # alike, bit for bit, and the warnings of the last episode are gone
    b.reset(np.zeros((3, 3)), np.zeros(3), np.zeros(3))
    b.step(np.full(3, 0.1), np.zeros(3))
    assert b.v[0] == b.v[1] == b.v[2] > 0.0 and b.poll() is None


def test_a_payload_the_single_plant_refuses_is_flagged_from_the_reset():
    """Removing 20 kg from a 9 kg robot, or all but one ulp of a 4.15 kg chassis (8.9e-16 kg
    left: at most MuJoCo's mjMINVAL, 1e-15, which its single plant refuses): ``bad`` names
    those runs after the reset, and only until the first step."""
    light = replace(BASE.robot, target_m_v=5.0)
    mass0 = 4.15  # the chassis of that robot (5 kg less the wheels and caster)
    left = mass0 - np.nextafter(mass0, 0.0)  # one ulp, in [4, 8): 2^-50
    assert 0.0 < left <= 1e-15 and mass0 + -np.nextafter(mass0, 0.0) == left
    runs = [
        replace(BASE.with_duration(0.05), name=f"r{i}", robot=light, events=(ev,))
        for i, ev in enumerate(
            (
                PayloadEvent(0.01, 1.0),
                PayloadEvent(0.01, -20.0),
                PayloadEvent(0.01, -float(np.nextafter(mass0, 0.0))),
            )
        )
    ]
    p = MujocoPlant.from_scenario(runs[0])
    assert p.model.body("robot/chassis").mass[0] == mass0
    for sc in runs[1:]:
        with pytest.raises(ConfigError, match="^event.mass: the payload events remove more "):
            MujocoPlant.from_scenario(sc)
    b = _batch(runs)
    assert b.bad is not None and b.bad.tolist() == [False, True, True]
    b.step(np.zeros(3), np.zeros(3))
    assert b.bad is None


def test_a_robot_field_the_batch_cannot_vary_is_a_one_line_error(monkeypatch):
    """A robot whose model differs in a field MuJoCo's batch cannot expand per simulation
    (here a name it does not know, given by a RobotModels that reports it)."""
    from wmr.batch import mujoco_batch
    from wmr.batch.robots import RobotModels

    class Reporting(RobotModels):
        def variant(self, spec):
            v = super().variant(spec)
            return replace(v, fields={"not_a_field": np.zeros(1)}) if v.fields else v

    monkeypatch.setattr(mujoco_batch, "RobotModels", Reporting)
    runs = [replace(BASE, robot=replace(BASE.robot, target_m_v=m)) for m in (9.0, 9.5)]
    with pytest.raises(ConfigError) as info:
        MujocoBatch(runs, nthread=1)
    msg = str(info.value)  # MuJoCo's own reason in parentheses (it may add a suggestion)
    assert "\n" not in msg and msg.startswith(
        "robot: the runs' robots differ in not_a_field, which MuJoCo's batch cannot vary per "
        "run (not_a_field is not an expandable MjModel field"
    )


def _envelope_case(p: MujocoPlant, case: int):
    """Run ``case`` of the envelope test on the single plant ``p``: reset, edit, one step; the
    step (-1: the reset) and cause of its DivergedError, or None."""
    v0, w0 = _ENV_START[case]
    try:
        p.reset((0.0, 0.0, 0.0), v0, w0)
    except DivergedError as exc:
        return -1, str(exc)
    _ENV_EDIT[case](p.data.qpos)
    try:
        p.step(0.1, 0.1)
    except DivergedError as exc:
        return 0, str(exc)
    return None


def _tilt_about_y(q):  # 70 deg about the body's y axis (qx = 0): the tilt term is qy^2 alone
    q[3:7] = (math.cos(math.radians(35)), 0.0, math.sin(math.radians(35)), 0.0)


def _below_floor(q):  # P 0.6 m below the floor plane (-0.5 m is the envelope)
    q[2] = -0.6


_V, _W = SPEED_ENVELOPE, YAW_RATE_ENVELOPE
# (v0, w0) per case: nominal; at the speed envelope exactly (inside); 0.5 (m/s)^2 beyond it in
# v^2 (between 0 and 1: a threshold of 1 would miss it); 0.5 (rad/s)^2 beyond in omega^2 only;
# then two at rest whose pose is edited after the reset: tilted, below the floor
_ENV_START = [(1.0, 0.0), (_V, 0.0), (math.sqrt(_V**2 + 0.5), 0.0), (0.0, math.sqrt(_W**2 + 0.5))]
_ENV_START += [(0.0, 0.0), (0.0, 0.0)]
_ENV_EDIT = [lambda q: None] * 4 + [_tilt_about_y, _below_floor]
_ENV_SC = replace(BASE.with_duration(0.05), disturbances=(), events=())


@functools.cache
def _envelope_reference():
    p = MujocoPlant.from_scenario(_ENV_SC)
    return [_envelope_case(p, c) for c in range(len(_ENV_START))]


def test_each_envelope_criterion_flags_only_its_run_when_its_single_plant_raises():
    """Speed (at the envelope exactly: inside; 0.5 beyond in v^2: outside), yaw rate, tilt,
    floor, one run each: each flagged alone, at the reset or at the first step, exactly as its
    single plant raises (its cause names the criterion); runs taken out after the reset are
    masked, the later ones still flagged."""
    ref = _envelope_reference()
    assert ref[0] is None  # at the envelope exactly: inside at the reset, beyond one step on
    assert ref[1] == (0, "diverged at t = 0.001 s: speed 100 m/s outside the +-100 m/s envelope")
    assert ref[2][0] == -1 and "speed" in ref[2][1]
    assert ref[3][0] == -1 and "yaw rate" in ref[3][1]
    assert ref[4][0] == 0 and "tipped over" in ref[4][1]
    assert ref[5][0] == 0 and "fell through the floor" in ref[5][1]
    n = len(_ENV_START)
    b = MujocoBatch([_ENV_SC] * n, nthread=1)
    assert b.bad is None
    b.reset(np.zeros((3, n)), *np.array(_ENV_START).T)
    assert b.bad is not None and b.bad.tolist() == [r is not None and r[0] == -1 for r in ref]
    b.deactivate(np.flatnonzero(b.bad))
    for c in range(n):
        _ENV_EDIT[c](b.qpos[c])
    b.step(np.full(n, 0.1), np.full(n, 0.1))
    assert b.bad is not None and b.bad.tolist() == [r is not None and r[0] == 0 for r in ref]


def test_a_batch_of_one_dc_motor_run_in_trajectory_mode_is_its_single_plant():
    """One run (the first is also the last), DC motors (the single plant's native dcmotor
    actuators, ctrl the driver's voltage), a drawn reference path: the same physics as its
    single plant, on the scene without the path's markers (they never collide)."""
    circle = presets.get("paper-circle")
    sc = replace(
        circle.with_duration(0.05),
        actuator=replace(circle.actuator, kind="dc"),
        robot=replace(circle.robot, wheel_friction=0.7),
    )
    ref = _single((sc,), 40)
    b = _batch([sc])
    for k in range(40):
        b.step(*_inputs(k, 1))
        _assert_run_is(b, 0, ref[0][0][k + 1], k)
    names = [b.batch.model.geom(j).name for j in range(b.batch.model.ngeom)]
    assert not any(name.startswith("path") for name in names) and "floor" in names


def test_the_simulations_mujoco_raises_in_are_flagged_alone(monkeypatch):
    """MuJoCo's batch raises SimulationError naming the simulations it failed in (they keep
    their state, the others ran): exactly those runs are flagged. (No scene here makes MuJoCo
    raise, so its error is injected into the batch's step.)"""
    runs = [replace(BASE.with_duration(0.05), name=f"f{i}", events=()) for i in range(3)]
    b = _batch(runs)
    step = b.batch.step

    def failing(ids=None, **kw):
        step(ids, **kw)
        raise mjb.SimulationError(np.array([1], dtype=np.int32), "injected")

    monkeypatch.setattr(b.batch, "step", failing)
    b.step(np.zeros(3), np.zeros(3))
    assert b.bad is not None and b.bad.dtype == bool and b.bad.tolist() == [False, True, False]

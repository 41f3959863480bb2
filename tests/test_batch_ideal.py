"""The vectorized ideal plant (wmr.batch.ideal): each run of an IdealBatch is its single
IdealPlant (wmr.plants.ideal) bit for bit (same operations, same order; NumPy's sin and cos
are the C library's here, as tests/test_batch.py holds for whole runs), for runs that differ
in robot (inertias, wheel radius, half track), initial state, disturbances (per-run terms and
terms shared by all runs), payload events and torque limits, stepped with random torques;
the envelope flags only the runs outside it, a deactivated run rests at the origin without
touching the others, payload events are scheduled and refused as the single plant does."""

from __future__ import annotations

import math
import tracemalloc
from dataclasses import replace

import numpy as np
import pytest

from wmr.batch import ideal as BI
from wmr.errors import ConfigError, DivergedError
from wmr.plants.ideal import SPEED_ENVELOPE, YAW_RATE_ENVELOPE, IdealPlant
from wmr.scenario import PayloadEvent, presets
from wmr.scenario import disturbances as D
from wmr.scenario.params import RobotParams

DT = 0.001
ROBOTS = [  # every number different per run
    RobotParams(m_v=9.0, m_w=5.0, r=0.052, R=0.153),
    RobotParams(m_v=10.5, m_w=4.0, r=0.06, R=0.14),
    RobotParams(m_v=7.25, m_w=6.5, r=0.045, R=0.17),
]
STATES = ["x", "y", "theta", "v", "omega", "wheel_speed_r", "wheel_speed_l", "d_v", "d_w"]


def _runs(disturbances, events=None, limits=(1.0, 2.5, math.inf)) -> list:
    """Three runs of presets' paper-velocity with per-run disturbances, events and limits."""
    base = presets.get("paper-velocity")
    return [
        replace(
            base,
            name=f"r{i}",
            disturbances=disturbances(i),
            events=() if events is None else events(i),
            actuator=replace(base.actuator, torque_limit=limits[i]),
        )
        for i in range(3)
    ]


def _per_run(i):  # v: per-run sine and step (one without an end); omega: per-run ramp
    return (
        D.Sinusoid("v", 0.5 + 0.3 * i, 20.0 + 7 * i, 30.0 * i),
        D.Step("v", 0.4 - 0.3 * i, time=0.05 + 0.03 * i, end=None if i % 2 else 0.2),
        D.Ramp("omega", 0.5 - 0.4 * i, time=0.02 * i, end=0.15 + 0.02 * i),
    )


def _shared(i):  # the same terms in every run: evaluated once, as floats
    return (D.Sinusoid("v", 0.8, 25.0, 10.0), D.Step("omega", -0.3, time=0.1))


def _omega_only(i):  # v carries nothing: its disturbance is skipped
    return (D.Sinusoid("omega", 0.2 + 0.1 * i, 15.0, 0.0),)


def _v_only(i):
    return (D.Step("v", 0.2 + 0.1 * i, time=0.01 * i),)


def _events(i):
    return (
        PayloadEvent(time=0.04 + 0.03 * i, mass=1.0 + i),
        PayloadEvent(time=0.12 - 0.02 * i, mass=-0.5 * i),
    )


POSES = np.array([[0.1, -0.2, 0.3], [0.5, 0.0, -0.4], [1.5, 2.0, 3.0]])  # x, y, theta rows
V0 = np.array([0.2, -0.5, 1.0])
W0 = np.array([0.3, 0.0, -0.7])


def _singles(runs, robots=ROBOTS):
    out = []
    for i, (sc, robot) in enumerate(zip(runs, robots, strict=True)):
        p = IdealPlant(robot, DT, sc.disturbances, sc.events, sc.actuator)
        p.reset(tuple(POSES[:, i]), V0[i], W0[i])
        out.append(p)
    return out


def _compare(batch, singles, skip=()) -> None:
    for name in STATES:
        got = getattr(batch, name)
        for i, p in enumerate(singles):
            if i not in skip:
                assert got[i] == getattr(p, name), (name, i, got[i] - getattr(p, name))


def _drive(batch, singles, k, seed, scale=1.0) -> None:
    rng = np.random.default_rng(seed)
    for j in range(k):
        tau_r, tau_l = rng.normal(0.0, scale, (2, len(singles)))
        batch.step(tau_r, tau_l)
        assert batch.bad is None
        for i, p in enumerate(singles):
            p.step(float(tau_r[i]), float(tau_l[i]))
        _compare(batch, singles)
        assert all(p.t == (j + 1) * DT for p in singles)


@pytest.mark.parametrize(
    "dist",
    [_per_run, _shared, _omega_only, _v_only, lambda i: ()],
    ids=["per-run", "shared", "omega-only", "v-only", "none"],
)
def test_each_run_is_its_single_plant_bit_for_bit(dist):
    """300 steps (0.3 s: every step's switch-on and switch-off, the payload events) with
    random torques, then a reset and the same again: each run's state is its single
    plant's, bit for bit, from the reset on."""
    runs = _runs(dist, _events)
    batch = BI.IdealBatch(runs, ROBOTS)
    for _ in range(2):
        batch.reset(POSES, V0, W0)
        assert batch.bad is None
        singles = _singles(runs)
        _compare(batch, singles)
        _drive(batch, singles, 300, seed=3)


def test_the_plant_s_constants():
    runs = _runs(_per_run)
    batch = BI.IdealBatch(runs, ROBOTS)
    assert batch.n == 3 and batch.dt == DT and batch.scenarios == runs and batch.robots == ROBOTS
    assert batch.m_v.tolist() == [9.0, 10.5, 7.25]
    assert batch.lo.tolist() == [-1.0, -2.5, -math.inf]
    assert batch.hi.tolist() == [1.0, 2.5, math.inf]
    assert batch.name == "ideal" and batch.extra_signals == () and batch.extra_arrays() == {}
    assert batch.bad is None  # no run flagged before any step
    assert batch.metadata(1) == {"plant": "ideal"} == IdealPlant(ROBOTS[1], DT).metadata()
    batch.reset(POSES, V0, W0)
    assert batch.poll() is None
    batch.close()  # nothing to release: the arrays stay readable
    assert batch.v.tolist() == V0.tolist()


def test_a_dc_motor_is_refused_naming_the_field():
    runs = _runs(_shared)
    runs[2] = replace(runs[2], actuator=replace(runs[2].actuator, kind="dc"))
    with pytest.raises(ConfigError) as info:
        BI.IdealBatch(runs, ROBOTS)
    assert str(info.value) == "actuator.kind: the ideal plant has no 'dc' model"


def test_a_batch_of_one_run():
    runs = _runs(_per_run, _events)[1:2]
    batch = BI.IdealBatch(runs, ROBOTS[1:2])
    batch.reset(POSES[:, 1:2], V0[1:2], W0[1:2])
    p = IdealPlant(ROBOTS[1], DT, runs[0].disturbances, runs[0].events, runs[0].actuator)
    p.reset(tuple(POSES[:, 1]), V0[1], W0[1])
    _compare(batch, [p])
    _drive(batch, [p], 150, seed=4)


def test_the_envelope_flags_exactly_the_runs_outside_it():
    """At |v| = 1e6 exactly a run is inside (as the single plant's -E <= v <= E); beyond, or
    NaN, only that run is flagged; the single plant raises DivergedError at that step."""
    runs = _runs(lambda i: ())
    batch = BI.IdealBatch(runs, ROBOTS)
    for field, env in (("v", SPEED_ENVELOPE), ("omega", YAW_RATE_ENVELOPE)):
        v0 = np.zeros(3)
        w0 = np.zeros(3)
        (v0 if field == "v" else w0)[:] = [env, -env, 0.0]
        batch.reset(POSES, v0, w0)
        zero = np.zeros(3)
        batch.step(zero, zero)  # no force, no disturbance: the speeds stay on the bound
        assert batch.bad is None and getattr(batch, field).tolist() == [env, -env, 0.0]
        push = np.array([0.0, -1e3, 0.0])  # run 1 pushed past -E: only run 1 flagged
        batch.step(push, -push if field == "omega" else push)
        assert batch.bad.tolist() == [False, True, False], field
        single = IdealPlant(ROBOTS[1], DT, (), (), runs[1].actuator)
        single.reset(tuple(POSES[:, 1]), v0[1], w0[1])
        single.step(0.0, 0.0)
        with pytest.raises(DivergedError):
            single.step(-1e3, 1e3 if field == "omega" else -1e3)
        batch.step(zero, zero)  # the flag is recomputed every step
        assert batch.bad.tolist() == [False, True, False]
    batch.reset(POSES, V0, W0)
    nan = np.array([0.0, 0.0, math.nan])
    batch.step(nan, np.zeros(3))
    assert batch.bad.tolist() == [False, False, True]


def test_a_deactivated_run_rests_at_the_origin_and_the_others_go_on():
    runs = _runs(_per_run, _events)
    batch = BI.IdealBatch(runs, ROBOTS)
    batch.reset(POSES, V0, W0)
    singles = _singles(runs)
    _drive(batch, singles, 20, seed=5)
    batch.deactivate([1])
    rng = np.random.default_rng(6)
    for _ in range(30):
        tau = rng.normal(0.0, 1.0, (2, 3))
        tau[:, 1] = (1e300, -math.inf)[_ % 2]  # garbage in the dead run
        with np.errstate(all="ignore"):  # as the batched loop runs (inf - inf in run 1)
            batch.step(tau[0], tau[1])
        for i in (0, 2):
            singles[i].step(float(tau[0, i]), float(tau[1, i]))
        _compare(batch, singles, skip=(1,))
        assert [getattr(batch, k)[1] for k in ("x", "y", "theta", "v", "omega")] == [0.0] * 5
        assert batch.bad is None
    batch.deactivate(np.array([2]))  # more runs later: the first stays out
    batch.step(np.ones(3), np.ones(3))
    singles[0].step(1.0, 1.0)
    _compare(batch, singles, skip=(1, 2))
    assert batch.v[1] == batch.v[2] == 0.0
    batch.reset(POSES, V0, W0)  # every run live again: each its single run afresh
    _drive(batch, _singles(runs), 20, seed=7)


def test_payload_events_are_scheduled_as_the_single_plant_does():
    """ceil(time / dt - 1e-9): an event at an exact multiple of dt acts at that step (0.3 s
    is 299.99999999999994 steps of 1 ms in floats), one just past it at the next; events of
    different index in two runs act at one step; the masses per run."""
    base = presets.get("paper-velocity")
    runs = [
        replace(base, events=(PayloadEvent(time=0.3, mass=1.0), PayloadEvent(time=0.0, mass=2.0))),
        replace(
            base, events=(PayloadEvent(time=0.3004, mass=-1.5), PayloadEvent(time=0.3, mass=0.5))
        ),
    ]
    steps = BI.event_steps(runs, DT)
    assert [(s.tolist(), m.tolist()) for s, m in steps] == [
        ([0, 300], [2.0, 0.5]),  # the scenario keeps its events in time order
        ([300, 301], [1.0, -1.5]),
    ]
    assert BI.event_steps([base, base], DT) == []
    # the two runs on the plant: the mass changes at those steps, as the single plant's
    batch = BI.IdealBatch(runs, ROBOTS[:2])
    batch.reset(POSES[:, :2], V0[:2], W0[:2])
    singles = []
    for i, sc in enumerate(runs):
        p = IdealPlant(ROBOTS[i], DT, sc.disturbances, sc.events, sc.actuator)
        p.reset(tuple(POSES[:, i]), V0[i], W0[i])
        singles.append(p)
    for _ in range(305):
        batch.step(np.array([0.3, -0.2]), np.array([0.1, 0.4]))
        for i, p in enumerate(singles):
            p.step((0.3, -0.2)[i], (0.1, 0.4)[i])
        _compare(batch, singles)


def test_refused_payloads_are_the_runs_the_single_plant_refuses():
    """A payload that leaves the robot at <= 0 kg (-9 kg of 9: exactly 0) is refused; the
    single plant's ConfigError is the same line; the batch marks the run bad from reset."""
    base = presets.get("paper-velocity")

    def run(*masses):
        events = tuple(PayloadEvent(time=0.1 * k, mass=m) for k, m in enumerate(masses))
        return replace(base, events=events)

    runs = [run(1.0, -9.5), run(-9.0, 1.0), run(-8.5, 2.0)]
    got = BI.refused_payloads(runs, [9.0, 9.0, 9.0])
    assert got.tolist() == [False, True, False]  # 1 - 9.5 = -8.5 > -9; -9 + 9 = 0
    assert BI.refused_payloads(runs, [9.0, 9.5, 9.0]) is None
    # a floor (MuJoCo's mjMINVAL): every run's lowest mass is 0.5 kg, at the floor is refused
    assert BI.refused_payloads(runs, [9.0, 9.5, 9.0], floor=0.5).tolist() == [True] * 3
    assert BI.refused_payloads(runs, [9.0, 9.5, 9.0], floor=0.4) is None
    with pytest.raises(ValueError, match="zip"):  # a mass per run, or a programming error
        BI.refused_payloads(runs, [9.0, 9.0])
    assert BI.refused_payloads(runs, [8.5, 9.0, 9.0], floor=0.0).tolist() == [True, True, False]
    robot9 = RobotParams(m_v=9.0, m_w=5.0, r=0.052, R=0.153)
    with pytest.raises(ConfigError, match="^event.mass: "):
        IdealPlant(robot9, DT, (), runs[1].events)
    IdealPlant(robot9, DT, (), runs[0].events)  # accepted
    batch = BI.IdealBatch(runs, [robot9] * 3)
    batch.reset(POSES, V0, W0)
    assert batch.bad.tolist() == [False, True, False]
    batch.bad[:] = True  # reset hands out a copy: the next reset is as fresh
    batch.reset(POSES, V0, W0)
    assert batch.bad.tolist() == [False, True, False]


def test_a_step_allocates_nothing():
    """Module docstring: every array is preallocated, a step allocates nothing. 2000 runs
    (arrays of 16 kB, past NumPy's small-block cache, so each temporary array is traced),
    per-run terms on v and shared ones on omega: the peak of what 5 steps allocate stays
    below half an array (the interpreter's own small objects: ~1 kB measured)."""
    n = 2000
    base = presets.get("paper-velocity")
    runs = [
        replace(
            base,
            disturbances=(
                D.Sinusoid("v", 0.1 + 1e-4 * i, 20.0 + 1e-3 * i, 0.0),
                D.Step("v", 0.2, time=0.001 * (i % 7)),
                D.Sinusoid("omega", 0.15, 10.0, 90.0),
            ),
        )
        for i in range(n)
    ]
    robots = [replace(ROBOTS[i % 3], m_v=9.0 + 1e-3 * i) for i in range(n)]
    batch = BI.IdealBatch(runs, robots)
    z = np.zeros(n)
    batch.reset(np.zeros((3, n)), z, z)
    tau_r, tau_l = np.full(n, 0.1), np.linspace(-0.2, 0.2, n)
    for _ in range(3):
        batch.step(tau_r, tau_l)
    tracemalloc.start()
    try:
        start = tracemalloc.get_traced_memory()[0]
        for _ in range(5):
            batch.step(tau_r, tau_l)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak - start < 8 * n // 2


def test_constant_torques_without_disturbance_follow_the_closed_form():
    """No disturbance, torques held: v = v0 + t tau_v / m_v, omega = w0 + t tau_w / m_w with
    tau_v = (tau_r + tau_l) / r, tau_w = R (tau_r - tau_l) / r of each run's own robot, and
    theta = theta0 + w0 t + tau_w t^2 / (2 m_w); to 1e-12 (200 steps of ~1e-3 increments)."""
    runs = _runs(lambda i: ())
    batch = BI.IdealBatch(runs, ROBOTS)
    batch.reset(POSES, V0, W0)
    tau_r, tau_l = np.array([0.3, -0.2, 0.5]), np.array([0.1, 0.4, 0.5])
    k = 200
    for _ in range(k):
        batch.step(tau_r, tau_l)
    t = k * DT
    r = np.array([rb.r for rb in ROBOTS])
    big_r = np.array([rb.R for rb in ROBOTS])
    m_v = np.array([rb.m_v for rb in ROBOTS])
    m_w = np.array([rb.m_w for rb in ROBOTS])
    tau_v, tau_w = (tau_r + tau_l) / r, big_r * (tau_r - tau_l) / r
    np.testing.assert_allclose(batch.v, V0 + t * tau_v / m_v, rtol=0, atol=1e-12)
    np.testing.assert_allclose(batch.omega, W0 + t * tau_w / m_w, rtol=0, atol=1e-12)
    theta = POSES[2] + W0 * t + 0.5 * tau_w * t * t / m_w
    np.testing.assert_allclose(batch.theta, theta, rtol=0, atol=1e-12)
    # rolling: the wheels turn at (v +- R omega) / r
    np.testing.assert_allclose(
        batch.wheel_speed_r, (batch.v + big_r * batch.omega) / r, rtol=0, atol=1e-12
    )
    assert not batch.d_v.any() and not batch.d_w.any()

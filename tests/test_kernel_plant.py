"""The compiled ideal plant (wmr.kernel.plant) is :class:`wmr.plants.ideal.IdealPlant`, bit for
bit: every run of the kernel's arrays stepped with random torques holds its single plant's
state after every step, for disturbances that differ per run, are shared, sit on one channel
or are absent, with payload events; the envelope is the single plant's."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from wmr.batch import ideal as BI
from wmr.errors import ConfigError, DivergedError
from wmr.kernel import pack
from wmr.kernel import plant as KP
from wmr.plants.ideal import IdealPlant
from wmr.scenario import PayloadEvent, presets
from wmr.scenario import disturbances as D
from wmr.scenario.params import RobotParams

DT = 0.001
ROBOTS = [  # every number different per run
    RobotParams(m_v=9.0, m_w=5.0, r=0.052, R=0.153),
    RobotParams(m_v=10.5, m_w=4.0, r=0.06, R=0.14),
    RobotParams(m_v=7.25, m_w=6.5, r=0.045, R=0.17),
]
ROWS = {
    "x": KP.P_X,
    "y": KP.P_Y,
    "theta": KP.P_TH,
    "v": KP.P_V,
    "omega": KP.P_W,
    "wheel_speed_r": KP.P_WR,
    "wheel_speed_l": KP.P_WL,
    "d_v": KP.P_DV,
    "d_w": KP.P_DW,
}
POSES = np.array([[0.1, -0.2, 0.3], [0.5, 0.0, -0.4], [1.5, 2.0, 3.0]])  # x, y, theta rows
V0 = np.array([0.2, -0.5, 1.0])
W0 = np.array([0.3, 0.0, -0.7])


class Plants:
    """The kernel's plants of ``runs`` (their arrays), stepped from Python."""

    def __init__(self, runs, robots):
        self.q = pack.plant_params(runs, robots)
        self.tables = pack.signal_tables(runs)
        self.ev_step, self.ev_inv = pack.events(runs, robots, DT)
        self.p = np.zeros((KP.N_P, len(runs)))
        self.m_v = [r.m_v for r in robots]
        self.k = 0

    def reset(self, poses, v0, w0):
        sig, *tables = self.tables
        for i in range(self.p.shape[1]):
            KP.reset(
                self.p,
                self.q,
                i,
                *poses[:, i],
                v0[i],
                w0[i],
                sig[0, i],
                sig[1, i],
                *tables,
                1.0 / self.m_v[i],
            )
        self.k = 0

    def step(self, tau_r, tau_l) -> list[bool]:
        sig, *tables = self.tables
        ok = [
            KP.step(
                self.p,
                self.q,
                i,
                self.k,
                DT,
                tau_r[i],
                tau_l[i],
                sig[0, i],
                sig[1, i],
                *tables,
                self.ev_step,
                self.ev_inv,
            )
            for i in range(self.p.shape[1])
        ]
        self.k += 1
        return ok


def _runs(disturbances, events=None, limits=(1.0, 2.5, math.inf)) -> list:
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


def _shared(i):  # the same terms in every run: one table row
    return (D.Sinusoid("v", 0.8, 25.0, 10.0), D.Step("omega", -0.3, time=0.1))


def _events(i):
    return (
        PayloadEvent(time=0.04 + 0.03 * i, mass=1.0 + i),
        PayloadEvent(time=0.12 - 0.02 * i, mass=-0.5 * i),
    )


def _singles(runs, robots=ROBOTS):
    out = []
    for i, (sc, robot) in enumerate(zip(runs, robots, strict=True)):
        p = IdealPlant(robot, DT, sc.disturbances, sc.events, sc.actuator)
        p.reset(tuple(POSES[:, i]), V0[i], W0[i])
        out.append(p)
    return out


def _compare(plants, singles) -> None:
    for name, row in ROWS.items():
        for i, p in enumerate(singles):
            got = plants.p[row, i]
            assert got == getattr(p, name), (name, i, got - getattr(p, name))


def _drive(plants, singles, k, seed, scale=1.0) -> None:
    rng = np.random.default_rng(seed)
    for _ in range(k):
        tau_r, tau_l = rng.normal(0.0, scale, (2, len(singles)))
        assert all(plants.step(tau_r, tau_l))
        for i, p in enumerate(singles):
            p.step(float(tau_r[i]), float(tau_l[i]))
        _compare(plants, singles)


@pytest.mark.parametrize(
    "dist",
    [_per_run, _shared, lambda i: (D.Sinusoid("omega", 0.2 + 0.1 * i, 15.0, 0.0),), lambda i: ()],
    ids=["per-run", "shared", "omega-only", "none"],
)
def test_each_run_is_its_single_plant_bit_for_bit(dist):
    """300 steps (every switch-on and switch-off, the payload events) with random torques,
    then a reset and the same again: each run's state is its single plant's, bit for bit."""
    runs = _runs(dist, _events)
    plants = Plants(runs, ROBOTS)
    for _ in range(2):
        plants.reset(POSES, V0, W0)
        singles = _singles(runs)
        _compare(plants, singles)
        _drive(plants, singles, 300, seed=3)


@settings(max_examples=25, deadline=None)
@given(
    amp=st.floats(-5.0, 5.0),
    freq=st.floats(1e-3, 80.0),
    phase=st.floats(-360.0, 360.0),
    t0=st.floats(0.0, 0.05),
    slope=st.floats(-3.0, 3.0),
    rms=st.floats(0.0, 1.0),
    seed=st.integers(0, 2**16),
)
def test_random_disturbances_are_the_single_plant_s(amp, freq, phase, t0, slope, rms, seed):
    """Randomized terms on both channels (a multisine too): 60 steps bit for bit."""
    dist = (
        D.Sinusoid("v", amp, freq, phase),
        D.Step("v", slope, time=t0, end=t0 + 0.01),
        D.Ramp("omega", slope, time=t0),
        D.Random("omega", rms, seed=seed, components=3),
    )
    runs = _runs(lambda i: dist)
    plants = Plants(runs, ROBOTS)
    plants.reset(POSES, V0, W0)
    singles = _singles(runs)
    _drive(plants, singles, 60, seed=seed)


def test_payload_events_are_scheduled_as_the_single_plant_does():
    """ceil(time / dt - 1e-9): an event at an exact multiple of dt acts at that step, one just
    past it at the next; events out of time order in the scenario act in step order."""
    base = presets.get("paper-velocity")
    runs = [
        replace(base, events=(PayloadEvent(time=0.3, mass=1.0), PayloadEvent(time=0.0, mass=2.0))),
        replace(
            base, events=(PayloadEvent(time=0.3004, mass=-1.5), PayloadEvent(time=0.3, mass=0.5))
        ),
    ]
    ev_step, _ = pack.events(runs, ROBOTS[:2], DT)
    assert ev_step.tolist() == [[0, 300], [300, 301]]
    plants = Plants(runs, ROBOTS[:2])
    plants.reset(POSES[:, :2], V0[:2], W0[:2])
    singles = []
    for i, sc in enumerate(runs):
        p = IdealPlant(ROBOTS[i], DT, sc.disturbances, sc.events, sc.actuator)
        p.reset(tuple(POSES[:, i]), V0[i], W0[i])
        singles.append(p)
    for _ in range(305):
        plants.step((0.3, -0.2), (0.1, 0.4))
        for i, p in enumerate(singles):
            p.step((0.3, -0.2)[i], (0.1, 0.4)[i])
        _compare(plants, singles)


def test_refused_payloads_are_the_runs_the_single_plant_refuses():
    """A payload that leaves the robot at <= 0 kg (-9 kg of 9: exactly 0) is refused; the
    single plant refuses the same runs."""
    base = presets.get("paper-velocity")

    def run(*masses):
        events = tuple(PayloadEvent(time=0.1 * k, mass=m) for k, m in enumerate(masses))
        return replace(base, events=events)

    runs = [run(1.0, -9.5), run(-9.0, 1.0), run(-8.5, 2.0)]
    assert BI.refused_payloads(runs, [9.0, 9.0, 9.0]).tolist() == [False, True, False]
    assert BI.refused_payloads(runs, [9.0, 9.5, 9.0]) is None
    assert BI.refused_payloads(runs, [9.0, 9.5, 9.0], floor=0.5).tolist() == [True] * 3
    assert BI.refused_payloads(runs, [9.0, 9.5, 9.0], floor=0.4) is None
    with pytest.raises(ValueError, match="zip"):  # a mass per run, or a programming error
        BI.refused_payloads(runs, [9.0, 9.0])
    robot9 = RobotParams(m_v=9.0, m_w=5.0, r=0.052, R=0.153)
    with pytest.raises(ConfigError, match="^event.mass: "):
        IdealPlant(robot9, DT, (), runs[1].events)
    IdealPlant(robot9, DT, (), runs[0].events)  # accepted


@pytest.mark.parametrize("tau", [2e9, float("nan")])
def test_the_envelope_fails_where_the_single_plant_diverges(tau):
    """A torque that drives v past 1e6 m/s (or NaN) fails the step on both plants."""
    runs = _runs(lambda i: ())
    plants = Plants(runs, ROBOTS)
    plants.reset(POSES, V0, W0)
    singles = _singles(runs)
    assert plants.step((tau, 0.0, 0.0), (tau, 0.0, 0.0)) == [False, True, True]
    with pytest.raises(DivergedError):
        singles[0].step(tau, tau)


def test_constant_torques_without_disturbance_follow_the_closed_form():
    """v = v0 + t tau_v / m_v, omega = omega0 + t tau_w / m_w, theta = theta0 + integral."""
    runs = _runs(lambda i: ())
    plants = Plants(runs, ROBOTS)
    plants.reset(POSES, V0, W0)
    tau_r, tau_l = np.array([0.3, -0.2, 0.1]), np.array([0.1, 0.4, 0.1])
    for _ in range(200):
        plants.step(tau_r, tau_l)
    t = 200 * DT
    r = np.array([rb.r for rb in ROBOTS])
    big_r = np.array([rb.R for rb in ROBOTS])
    m_v = np.array([rb.m_v for rb in ROBOTS])
    m_w = np.array([rb.m_w for rb in ROBOTS])
    tau_v, tau_w = (tau_r + tau_l) / r, (tau_r - tau_l) * big_r / r
    theta = POSES[2] + W0 * t + 0.5 * tau_w / m_w * t * t
    # 1e-12: 200 steps of round-off on values of order 1 (measured: <= 4e-15)
    np.testing.assert_allclose(plants.p[KP.P_V], V0 + t * tau_v / m_v, rtol=0, atol=1e-12)
    np.testing.assert_allclose(plants.p[KP.P_W], W0 + t * tau_w / m_w, rtol=0, atol=1e-12)
    np.testing.assert_allclose(plants.p[KP.P_TH], theta, rtol=0, atol=1e-12)

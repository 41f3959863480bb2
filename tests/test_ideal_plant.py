"""The ideal plant's own behaviour: payload events against the closed form of constant-torque
segments, restarting a plant that has run, and the state envelope (DivergedError).

With the torques held constant and a constant disturbance, each channel of the ideal model
``m x' = F - d`` is a straight line in time, whose slope changes only where a payload event
changes the true m_v (a point mass at P: m_w is unchanged). The plant integrates this exactly,
so the only differences from the closed form are the roundings of its per-step sums.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from wmr.errors import ConfigError, DivergedError
from wmr.plants.damped import DampedChannel, phis
from wmr.plants.ideal import IdealPlant
from wmr.scenario import PayloadEvent
from wmr.scenario.disturbances import Constant, Sinusoid
from wmr.scenario.params import PAPER_ROBOT

ROBOT = PAPER_ROBOT  # m_v = 9 kg, m_w = 5 kg m^2, r = 0.052 m, R = 0.153 m
DT = 0.01
TAU_R, TAU_L = 0.3, 0.22  # [N m]: F_v = (tau_r + tau_l) / r = 10 N, F_w = 0.2354 N m
C_V, C_W = 4.0, 0.05  # constant disturbances [N], [N m]
#: (time [s], mass [kg]): added at 0.5 s, more at 0.805 s (acting from the next step, 0.81 s),
#: all of it removed at 1.2 s.
EVENTS = ((0.5, 3.0), (0.805, 1.5), (1.2, -4.5))


def _plant(events=EVENTS, disturbances=None):
    if disturbances is None:
        disturbances = (
            Constant(channel="v", amplitude=C_V),
            Constant(channel="omega", amplitude=C_W),
        )
    return IdealPlant(
        ROBOT, DT, disturbances, events=tuple(PayloadEvent(time=t, mass=m) for t, m in events)
    )


def _run(plant, n, pose=(0.2, -0.1, 0.3), v0=0.4, w0=-0.2, torques=(TAU_R, TAU_L)):
    """Signals after reset and after each of n steps, as arrays."""
    names = ("t", "x", "y", "theta", "v", "omega", "wheel_speed_r", "wheel_speed_l", "d_v", "d_w")
    out = {k: np.empty(n + 1) for k in names}
    plant.reset(pose, v0, w0)
    for k in range(n + 1):
        if k:
            plant.step(*torques)
        for name in names:
            out[name][k] = getattr(plant, name)
    return out


def test_payload_events_change_the_forward_channel_only():
    """v follows m_v + payload: on each segment between events dv/dt = (F_v - c_v) / (m_v +
    payload), the slope changing at the step the event is due (an event between two steps
    acts from the next one); omega keeps dw/dt = (F_w - c_w) / m_w throughout (a mass at P
    adds nothing to m_w); removing the mass restores the unloaded slope."""
    n = 160
    tr = _run(_plant(), n)
    f_v = (TAU_R + TAU_L) / ROBOT.r - C_V
    f_w = (TAU_R - TAU_L) * ROBOT.R / ROBOT.r - C_W
    t = np.arange(n + 1) * DT
    # Closed form: piecewise linear v with breaks where the events act (0.5 s, 0.81 s, 1.2 s).
    breaks = [(0.0, 0.0), (0.5, 3.0), (0.81, 4.5), (1.2, 0.0)]  # (from t, payload)
    v_want = np.empty(n + 1)
    v_at = 0.4
    for i, (t0, payload) in enumerate(breaks):
        t1 = breaks[i + 1][0] if i + 1 < len(breaks) else math.inf
        slope = f_v / (ROBOT.m_v + payload)
        seg = (t >= t0 - 1e-9) & (t < t1 - 1e-9)
        v_want[seg] = v_at + slope * (t[seg] - t0)
        v_at += slope * (min(t1, t[-1]) - t0)
    # The plant sums 160 increments of size ~0.007 to values ~1: ~160 eps * 1 = 4e-14 of
    # accumulated rounding; 1e-12 absolute. A wrong mass on any segment is >= 0.03 m/s off.
    np.testing.assert_allclose(tr["v"], v_want, rtol=0, atol=1e-12)
    np.testing.assert_allclose(tr["omega"], -0.2 + f_w / ROBOT.m_w * t, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(tr["t"], t)  # exact multiples k * dt
    # The encoders see rolling: (v +- R omega) / r (a few roundings of values ~20: 1e-13).
    np.testing.assert_allclose(
        tr["wheel_speed_r"], (tr["v"] + ROBOT.R * tr["omega"]) / ROBOT.r, rtol=0, atol=1e-13
    )
    np.testing.assert_allclose(
        tr["wheel_speed_l"], (tr["v"] - ROBOT.R * tr["omega"]) / ROBOT.r, rtol=0, atol=1e-13
    )
    assert np.all(tr["d_v"] == C_V) and np.all(tr["d_w"] == C_W)


def test_payload_position_is_the_integral_of_v():
    """Straight-line driving (equal torques, no yaw disturbance): x - x0 along the heading is
    the exact integral of the piecewise linear v, sum over steps of v_k dt + a_k dt^2 / 2 with
    each step's acceleration a_k = (F_v - c_v) / (m_v + payload_k)."""
    tau = 0.26  # F_v = 10 N each
    plant = _plant(disturbances=(Constant(channel="v", amplitude=C_V),))
    n = 160
    tr = _run(plant, n, pose=(0.0, 0.0, 0.0), v0=0.4, w0=0.0, torques=(tau, tau))
    f_v = 2 * tau / ROBOT.r - C_V
    t = np.arange(n) * DT  # step starts
    payload = np.select([t < 0.5 - 1e-9, t < 0.81 - 1e-9, t < 1.2 - 1e-9], [0.0, 3.0, 4.5], 0.0)
    acc = f_v / (ROBOT.m_v + payload)
    x_want = np.concatenate([[0.0], np.cumsum(tr["v"][:-1] * DT + 0.5 * acc * DT * DT)])
    # Same sums in the same order up to the plant's grouping: ~n eps |x| = 160 * 2.2e-16 * 2
    # = 7e-14; 1e-12 absolute. A wrong mass for one step would be off by ~1e-5 m.
    np.testing.assert_allclose(tr["x"], x_want, rtol=0, atol=1e-12)
    np.testing.assert_allclose(tr["v"][1:], tr["v"][:-1] + acc * DT, rtol=0, atol=1e-13)
    assert np.all(tr["y"] == 0.0) and np.all(tr["theta"] == 0.0)


def test_events_of_one_step_act_together_and_removal_is_bounded():
    """Two events due at the same step add up; removing more than the robot's m_v is refused."""
    a = _run(_plant(events=((0.3, 1.0), (0.3, 2.0))), 60)
    b = _run(_plant(events=((0.3, 3.0),)), 60)
    # 1 + 2 = 3 exactly in binary: the same 1 / (m_v + 3), the same trace bit for bit.
    for k in a:
        np.testing.assert_array_equal(a[k], b[k])
    with pytest.raises(ConfigError, match=r"^event\.mass: the payload events remove more"):
        _plant(events=((0.1, 1.0), (0.2, -10.0)))  # 9 + 1 - 10 = 0 kg: refused


def test_rerunning_a_plant_that_has_run_restarts_it():
    """reset restarts everything a run changed (time, payload, the disturbance's integrals):
    a second run gives the same trace bit for bit, and so does a freshly built plant."""
    dist = (
        Constant(channel="v", amplitude=C_V),
        Sinusoid(channel="v", amplitude=1.5, frequency_hz=3.0, phase_deg=20.0),
        Sinusoid(channel="omega", amplitude=0.2, frequency_hz=7.0),
    )
    plant = _plant(disturbances=dist)
    first = _run(plant, 200)
    _run(plant, 77, pose=(5.0, 5.0, -1.0), v0=-2.0, w0=1.0)  # stopped part-way, elsewhere
    second = _run(plant, 200)
    fresh = _run(_plant(disturbances=dist), 200)
    for k in first:
        np.testing.assert_array_equal(first[k], second[k])
        np.testing.assert_array_equal(first[k], fresh[k])
    # the run did go through all three events and move (a constant trace could not tell)
    assert np.ptp(first["v"]) > 0.5 and np.ptp(first["d_v"]) > 2.0


def test_out_of_envelope_state_raises_diverged():
    plant = _plant()
    # The envelope (the documented +-1e6 m/s, +-1e6 rad/s) is closed: exactly 1e6 is inside,
    # the next float above is out.
    plant.reset((0.0, 0.0, 0.0), 1e6, -1e6)
    for v, w, cause in (
        (math.nextafter(1e6, math.inf), 0.0, "speed"),
        (0.0, -math.nextafter(1e6, math.inf), "yaw rate"),
        (math.nan, 0.0, "non-finite"),
    ):
        with pytest.raises(DivergedError) as err:
            plant.reset((0.0, 0.0, 0.0), v, w)
        assert err.value.cause.startswith(cause) and err.value.step == 0
    # A torque that takes v past the envelope in one step: dv = F_v dt / m_v with F_v =
    # 1e8 / 0.052 = 1.9e9 N: 2.1e6 m/s. The error names the step and time; the state stays
    # the last good one.
    plant.reset((0.0, 0.0, 0.0), 0.0, 0.0)
    for _ in range(3):
        plant.step(TAU_R, TAU_L)
    good = (plant.x, plant.y, plant.theta, plant.v, plant.omega)
    with pytest.raises(DivergedError) as err:
        plant.step(5e7, 5e7)
    assert err.value.step == 4 and err.value.time == pytest.approx(4 * DT, rel=1e-15)
    assert (
        err.value.cause.startswith("speed")
        and "outside the +-1e+06 m/s envelope" in err.value.cause
    )
    assert (plant.x, plant.y, plant.theta, plant.v, plant.omega) == good
    # a yaw torque beyond it: dw = (tau_r - tau_l) R / r dt / m_w = 2e8 * 2.94 * 0.01 / 5
    # = 1.2e6 rad/s
    plant.reset((0.0, 0.0, 0.0), 0.0, 0.0)
    with pytest.raises(DivergedError) as err:
        plant.step(1e8, -1e8)
    assert err.value.cause.startswith("yaw rate") and err.value.step == 1
    plant.reset((0.0, 0.0, 0.0), 0.0, 0.0)
    with pytest.raises(DivergedError, match="non-finite"):
        plant.step(math.nan, 0.0)


# --- the envelope's edges and messages, the yaw channel's heading, the DC step's signals ------


def test_the_envelope_is_closed_at_every_edge_of_a_step():
    """A step that ends exactly on the envelope (+-1e6 held with no input) is inside it, at
    each of the four edges."""
    plant = _plant(events=(), disturbances=())
    for v, w in ((1e6, -1e6), (-1e6, 1e6)):
        plant.reset((0.0, 0.0, 0.0), v, w)
        plant.step(0.0, 0.0)  # dv = dw = 0.0 exactly: v, omega stay on the edge
        assert (plant.v, plant.omega) == (v, w)


def test_envelope_messages_name_the_state_and_the_ideal_envelope():
    """The cause names the offending value and the ideal plant's own +-1e6 envelope (not the
    contact plants' +-100)."""
    plant = _plant(events=(), disturbances=())
    with pytest.raises(DivergedError) as err:
        plant.reset((0.0, 0.0, 0.0), 0.0, -math.nextafter(1e6, math.inf))
    assert err.value.cause == "yaw rate -1e+06 rad/s outside the +-1e+06 rad/s envelope"
    plant.reset((0.0, 0.0, 0.0), 0.0, 0.0)
    # dw = 2e8 N m * R / r * dt / m_w = 2e8 * 0.153 / 0.052 * 0.01 / 5 = 1.177e6 rad/s
    with pytest.raises(DivergedError) as err:
        plant.step(1e8, -1e8)
    assert err.value.cause == "yaw rate 1.177e+06 rad/s outside the +-1e+06 rad/s envelope"


def test_a_yaw_disturbance_turns_the_heading_by_its_double_integral():
    """No torque, omega(0) = w0 and a constant yaw disturbance c: m_w omega' = -c, so theta =
    theta0 + w0 t - c t^2 / (2 m_w) at every step, and omega = w0 - c t / m_w (v = 0: the
    robot turns on the spot)."""
    plant = _plant(events=(), disturbances=(Constant(channel="omega", amplitude=C_W),))
    n = 150
    tr = _run(plant, n, pose=(0.2, -0.1, 0.3), v0=0.0, w0=0.6, torques=(0.0, 0.0))
    t = np.arange(n + 1) * DT
    # 150 steps summing increments ~6e-3 to values ~1: ~150 eps = 3e-14 of rounding; 1e-12.
    # Each wrong term of the step's turn is >= 1e-7 rad off by the end.
    np.testing.assert_allclose(
        tr["theta"], 0.3 + 0.6 * t - C_W * t * t / (2 * ROBOT.m_w), rtol=0, atol=1e-12
    )
    np.testing.assert_allclose(tr["omega"], 0.6 - C_W * t / ROBOT.m_w, rtol=0, atol=1e-12)
    assert np.all(tr["x"] == 0.2) and np.all(tr["y"] == -0.1)


def test_an_event_due_at_the_first_step_acts_from_the_second():
    """A payload at t = dt is due at control step 1: the second step already accelerates the
    heavier robot, F_v dt / (m_v + payload), for the torque source and for the DC motor
    (whose step then decays with the heavier mass: x1 = x0 E + F / b (1 - E), E =
    exp(-b dt / m))."""
    from wmr.actuators import ActuatorSpec

    events = (PayloadEvent(time=DT, mass=3.0),)
    f_v = (TAU_R + TAU_R) / ROBOT.r
    plant = IdealPlant(ROBOT, DT, (), events=events)
    plant.reset((0.0, 0.0, 0.0), 0.0, 0.0)
    plant.step(TAU_R, TAU_R)
    v1 = plant.v
    plant.step(TAU_R, TAU_R)
    # a few roundings of values ~0.02: 1e-15 absolute
    assert v1 == pytest.approx(f_v * DT / ROBOT.m_v, rel=0, abs=1e-15)
    assert plant.v - v1 == pytest.approx(f_v * DT / (ROBOT.m_v + 3.0), rel=0, abs=1e-15)

    spec = ActuatorSpec(kind="dc", torque_limit=math.inf)
    b_v, _ = spec.channel_damping(ROBOT.r, ROBOT.R)
    u = 6.0
    f_dc = spec.motor_gain * 2 * u / ROBOT.r
    dc = IdealPlant(ROBOT, DT, (), events=events, actuator=spec)
    dc.reset((0.0, 0.0, 0.0), 0.0, 0.0)
    v = 0.0
    for m in (ROBOT.m_v, ROBOT.m_v + 3.0):
        dc.step(u, u)
        e = math.exp(-b_v * DT / m)
        v = v * e + f_dc / b_v * (1.0 - e)
        # expm1-based and exp-based forms of the same exponential: ~1e-15 relative; 1e-12.
        # The wrong mass on the second step is 3e-3 relative off.
        assert dc.v == pytest.approx(v, rel=1e-12)


def _dc_plant(disturbances=()):
    from wmr.actuators import ActuatorSpec

    return IdealPlant(
        ROBOT, DT, disturbances, actuator=ActuatorSpec(kind="dc", torque_limit=math.inf)
    )


def test_dc_plant_signals_time_wheels_and_disturbances():
    """With the DC motor the plant reports what the torque source's does: t = k dt exactly,
    the encoders' rolling (v +- R omega) / r, and each channel's disturbance at t (at reset
    too: 3.3 Hz has no period in whole seconds, so d(0) and d(1 s) differ)."""
    dist = (
        Sinusoid(channel="v", amplitude=1.5, frequency_hz=3.3, phase_deg=20.0),
        Sinusoid(channel="omega", amplitude=0.2, frequency_hz=1.7, phase_deg=-40.0),
    )
    plant = _dc_plant(dist)
    plant.reset((0.0, 0.0, 0.0), 0.3, -0.4)

    def d(amp, f, ph, t):
        return amp * math.sin(2 * math.pi * f * t + math.radians(ph))

    # the same sine of nearly the same argument: 1e-12 absolute
    assert plant.d_v == pytest.approx(d(1.5, 3.3, 20.0, 0.0), rel=0, abs=1e-12)
    assert plant.d_w == pytest.approx(d(0.2, 1.7, -40.0, 0.0), rel=0, abs=1e-12)
    for k in range(1, 40):
        plant.step(9.0, -5.0)
        assert plant.t == k * DT
        assert plant.d_v == pytest.approx(d(1.5, 3.3, 20.0, k * DT), rel=0, abs=1e-12)
        assert plant.d_w == pytest.approx(d(0.2, 1.7, -40.0, k * DT), rel=0, abs=1e-12)
        # two roundings of values ~10: 1e-13 absolute
        assert plant.wheel_speed_r == pytest.approx(
            (plant.v + ROBOT.R * plant.omega) / ROBOT.r, rel=0, abs=1e-13
        )
        assert plant.wheel_speed_l == pytest.approx(
            (plant.v - ROBOT.R * plant.omega) / ROBOT.r, rel=0, abs=1e-13
        )
    assert abs(plant.omega) > 0.5  # it turns: the encoders' difference is tested


@pytest.mark.parametrize(
    ("u", "cause", "unit"), [((1e9, 1e9), "speed", "m/s"), ((1e9, -1e9), "yaw rate", "rad/s")]
)
def test_dc_plant_leaving_the_envelope_on_one_channel(u, cause, unit):
    """A voltage that drives one channel past 1e6 while the other stays at 0 diverges, naming
    that channel's value (the closed-form step from rest, F / b (1 - exp(-b dt / m))) and the
    +-1e6 envelope; the state stays the last good one."""
    import re

    from wmr.actuators import ActuatorSpec

    spec = ActuatorSpec(kind="dc", torque_limit=math.inf)
    b_v, b_w = spec.channel_damping(ROBOT.r, ROBOT.R)
    c = spec.motor_gain
    if cause == "speed":
        f, b, m = c * (u[0] + u[1]) / ROBOT.r, b_v, ROBOT.m_v
    else:
        f, b, m = c * ROBOT.R * (u[0] - u[1]) / ROBOT.r, b_w, ROBOT.m_w
    want = f / b * -math.expm1(-b * DT / m)
    plant = _dc_plant()
    plant.reset((0.0, 0.0, 0.0), 0.0, 0.0)
    with pytest.raises(DivergedError) as err:
        plant.step(*u)
    got = re.fullmatch(
        rf"{cause} (\S+) {unit} outside the \+-1e\+06 {unit} envelope", err.value.cause
    )
    assert got is not None, err.value.cause
    # printed with 4 significant digits: 5e-4 relative
    assert float(got.group(1)) == pytest.approx(want, rel=5e-4) and want > 1e6
    assert err.value.step == 1
    assert (plant.x, plant.y, plant.theta, plant.v, plant.omega) == (0.0, 0.0, 0.0, 0.0, 0.0)


def test_a_fresh_plant_is_at_rest_at_the_origin():
    """A plant driven without a reset moves exactly as one reset at the origin at rest (t = 0,
    no payload, the disturbance and its integrals at their values at 0: for a sinusoid the
    integral there is -A cos(phase)/w, not zero)."""
    dist = (
        Constant(channel="v", amplitude=C_V),
        Constant(channel="omega", amplitude=C_W),
        Sinusoid(channel="v", amplitude=0.7, frequency_hz=1.3, phase_deg=30.0),
        Sinusoid(channel="omega", amplitude=0.05, frequency_hz=0.9, phase_deg=60.0),
    )
    fresh, reset = _plant(disturbances=dist), _plant(disturbances=dist)
    reset.reset((0.0, 0.0, 0.0), 0.0, 0.0)
    assert (fresh.d_v, fresh.d_w) == (reset.d_v, reset.d_w)
    # d(0) before any step; 1e-15: sin(pi/6) = 0.5 to one ulp, summed with C_V
    assert fresh.d_v == pytest.approx(C_V + 0.35, abs=1e-15)
    for _ in range(60):  # through the first event at 0.5 s
        fresh.step(TAU_R, TAU_L)
        reset.step(TAU_R, TAU_L)
        a = (fresh.t, fresh.x, fresh.y, fresh.theta, fresh.v, fresh.omega)
        assert a == (reset.t, reset.x, reset.y, reset.theta, reset.v, reset.omega)
    assert fresh.t == 60 * DT and fresh.v > 0.3


# --- the DC channel's exact step (wmr.plants.damped): m x' = F - b x - d(t) ---------------------

B, M = 3.0, 2.0  # damping [N s/m], inertia [kg]: decay rate a = 1.5 1/s
A_RATE = B / M
H = 0.25  # [s]: a binary fraction, so the grid k H and the switching times below are exact
# terms of every kind, switching on on the grid (0.5, 1.0) and between it (0.6, 0.85)
# (the slow one first: 0.6 rad/s, a number also reached as a time, 0.6 s, by the runs below)
SIN2 = [("sin", -0.4, 0.6, -1.1), ("sin", 0.7, 7.0, 0.3)]
POLY = [
    ("poly", 2.0, 0.6, 0),
    ("poly", -1.5, 1.0, 0),
    ("poly", 0.8, 0.85, 1),
    ("poly", 0.3, 0.5, 1),
]


def _d(terms, t):
    """The disturbance d(t), written out apart from DampedChannel.value (a step is on at its
    switching instant)."""
    out = 0.0
    for kind, c, x, y in terms:
        if kind == "sin":
            out += c * math.sin(x * t + y)
        elif t >= x:
            out += c * (t - x) ** y
    return out


def _convolutions(terms, a, t0, h):
    """(I_1, I_2) by quadrature: integral_0^h exp(-a (h - s)) d(t0 + s) ds and integral_0^h
    phi_1(h - s) d(t0 + s) ds with phi_1(L) = (1 - exp(-a L)) / a, split at the switchings."""
    from scipy.integrate import quad

    pts = sorted({x - t0 for kind, _, x, _ in terms if kind == "poly" and 0 < x - t0 < h})
    edges = [0.0, *pts, h]
    i1 = i2 = 0.0
    for lo, hi in zip(edges[:-1], edges[1:], strict=True):
        # inside a piece d is smooth: Gauss-Kronrod reaches ~1e-16 relative
        i1 += quad(lambda s: math.exp(-a * (h - s)) * _d(terms, t0 + s), lo, hi, epsabs=1e-16)[0]
        i2 += quad(
            lambda s: -math.expm1(-a * (h - s)) / a * _d(terms, t0 + s), lo, hi, epsabs=1e-16
        )[0]
    return i1, i2


def test_phis_are_the_integrals_of_the_decaying_powers():
    """phi_n(L) = integral_0^L exp(-a (L - s)) s^(n-1) / (n-1)! ds and E = exp(-a L), for slow,
    moderate and fast decay over the step (quadrature to ~1e-16 relative; the matrix
    exponential to ~1e-15: 1e-13 relative)."""
    from scipy.integrate import quad

    for a, length in ((1e-4, 0.01), (1.5, 0.25), (40.0, 0.3)):
        e, *ph = phis(a, length)
        assert e == pytest.approx(math.exp(-a * length), rel=1e-13)
        for n, got in enumerate(ph, start=1):
            want = quad(
                lambda s, a, L, n: math.exp(-a * (L - s)) * s ** (n - 1) / math.factorial(n - 1),
                0.0,
                length,
                args=(a, length, n),
                epsabs=0.0,
                epsrel=2e-14,
            )[0]
            assert got == pytest.approx(want, rel=1e-13), (a, n)


@pytest.mark.parametrize(
    "terms",
    [SIN2[:1], SIN2, POLY, SIN2 + POLY, [("poly", 0.0, 0.0, 0), *SIN2[:1]]],
    ids=["one-sinusoid", "two-sinusoids", "switched-polynomials", "all", "sinusoid+zero-step"],
)
def test_channel_forced_response_is_the_convolution_of_the_disturbance(terms):
    """From a reset at t = 0.25 s over 6 steps of 0.25 s (through every switching, on the grid
    and inside a step): forced(t0, t1) = (d(t1), I_1, I_2), the closed forms equal to the
    quadrature of the convolutions; reset returns d(t_start). Values ~0.1-1: the closed forms'
    rounding (sin(th1) - E sin(th0) for E ~ 0.7) is ~1e-16; 1e-13 absolute, where any wrong
    term is >= 1e-4 off."""
    ch = DampedChannel(terms, B, M, H)
    assert ch.zero is False
    t_start = 0.25
    assert ch.reset(t_start) == pytest.approx(_d(terms, t_start), rel=0, abs=1e-14)
    for k in range(1, 7):
        t0, t1 = t_start + (k - 1) * H, t_start + k * H
        d1, i1, i2 = ch.forced(t0, t1)
        w1, w2 = _convolutions(terms, A_RATE, t0, H)
        assert d1 == pytest.approx(_d(terms, t1), rel=0, abs=1e-14), k
        assert ch.value(t1) == pytest.approx(_d(terms, t1), rel=0, abs=1e-14), k
        assert i1 == pytest.approx(w1, rel=0, abs=1e-13), k
        assert i2 == pytest.approx(w2, rel=0, abs=1e-13), k


def test_a_mass_change_rescales_the_decay_and_the_sinusoid_response():
    """set_mass (a payload event) sets a = b / m and the step's (E, phi_1, phi_2, 1 / m), and
    the forced response uses the new decay (tolerances as above)."""
    for terms in (SIN2[:1], SIN2 + POLY):
        ch = DampedChannel(terms, B, M, H)
        ch.reset(0.0)
        ch.forced(0.0, H)
        ch.set_mass(5.0)
        a = B / 5.0
        assert ch.a == a and ch.m == 5.0
        e, p1, p2, _ = phis(a, H)
        assert ch.coeffs == (e, p1, p2, 0.2)
        assert e == pytest.approx(math.exp(-a * H), rel=1e-14)
        _, i1, i2 = ch.forced(H, 2 * H)
        w1, w2 = _convolutions(terms, a, H, H)
        assert i1 == pytest.approx(w1, rel=0, abs=1e-13)
        assert i2 == pytest.approx(w2, rel=0, abs=1e-13)


def test_switching_exactly_at_a_step_boundary():
    """A step on at t1 exactly is in d(t1) (on at its switching instant) but adds nothing to
    the integrals, and the terms after it in the list still count; one on at t0 exactly
    integrates over the whole step with the step's own coefficients, bit for bit as one on
    long before; a term not yet on adds nothing."""
    late, early, never = ("poly", 2.0, 0.5, 0), ("poly", -1.5, 0.25, 0), ("poly", 9.0, 3.0, 1)
    ch = DampedChannel([late, early, never], B, M, H)
    ch.reset(0.25)
    d1, i1, i2 = ch.forced(0.25, 0.5)
    assert d1 == 2.0 - 1.5
    assert (i1, i2) == (-1.5 * ch.p1, -1.5 * ch.p2)
    assert ch.value(0.5) == 0.5 and ch.value(math.nextafter(0.5, 0.0)) == -1.5
    ramp = DampedChannel([("poly", 0.8, 0.25, 1)], B, M, H)
    old = DampedChannel([("poly", 0.8, 0.0, 1)], B, M, H)
    # on from t0: delta = 0, I_1 = c phi_2; on from 0.25 s before: c (0.25 phi_1 + phi_2)
    assert ramp.forced(0.25, 0.5) == (0.8 * 0.25, 0.8 * ramp.p2, 0.8 * ramp.p3)
    assert old.forced(0.25, 0.5) == (
        0.8 * 0.5,
        0.8 * (0.25 * old.p1 + old.p2),
        0.8 * (0.25 * old.p2 + old.p3),
    )
    # on the plant's grid t_k = k h the float step t_3 - t_2 = 0.30000000000000004 - 0.2 is not
    # h = 0.1: a term on from t_2 still takes the step's own phi(h), as on every later step
    h = 0.1
    step = DampedChannel([("poly", 2.0, 2 * h, 0)], B, M, h)
    step.reset(2 * h)
    assert step.forced(2 * h, 3 * h) == (2.0, 2.0 * step.p1, 2.0 * step.p2)
    assert step.forced(3 * h, 4 * h) == (2.0, 2.0 * step.p1, 2.0 * step.p2)


def test_a_channel_without_disturbance_is_zero_and_a_fresh_one_starts_at_t0():
    """zero is True only without terms (the plant then skips the forced response). A channel
    stepped without a reset starts at t = 0 as one reset there (reset's default), bit for
    bit; reset(0) returns d(0)."""
    assert DampedChannel([], B, M, H).zero is True
    assert DampedChannel(POLY[:1], B, M, H).zero is False
    assert DampedChannel(SIN2[:1], B, M, H).zero is False
    for terms in (SIN2[:1], SIN2):
        fresh, reset = DampedChannel(terms, B, M, H), DampedChannel(terms, B, M, H)
        assert reset.reset() == _d(terms, 0.0)
        for k in range(3):
            assert fresh.forced(k * H, (k + 1) * H) == reset.forced(k * H, (k + 1) * H)


def test_a_fresh_dc_plant_is_at_rest_at_the_origin():
    """As for the torque source (above): the DC plant driven without a reset moves as one reset
    at the origin at rest, bit for bit, with a sinusoidal disturbance (its phase at t = 0)."""
    dist = (Sinusoid(channel="v", amplitude=1.5, frequency_hz=3.0, phase_deg=20.0),)
    fresh, reset = _dc_plant(dist), _dc_plant(dist)
    reset.reset((0.0, 0.0, 0.0), 0.0, 0.0)
    for _ in range(20):
        fresh.step(6.0, 5.0)
        reset.step(6.0, 5.0)
        assert (fresh.t, fresh.x, fresh.y, fresh.theta, fresh.v, fresh.omega) == (
            reset.t,
            reset.x,
            reset.y,
            reset.theta,
            reset.v,
            reset.omega,
        )
    assert fresh.v > 0.05

"""Disturbance signals: values, exact antiderivatives, validation, and the ideal plant's exact
integration of them (the plant must not hold a disturbance over a control step)."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import quad

from wmr import disturbances as D
from wmr.errors import ConfigError
from wmr.plants import nominal_robot
from wmr.plants.ideal import IdealPlant
from wmr.presets import PAPER_DISTURBANCE

MIXED = (
    D.Sinusoid(channel="v", amplitude=0.7, frequency_hz=3.0, phase_deg=30.0),
    D.Constant(channel="v", amplitude=-0.2),
    D.Step(channel="v", amplitude=0.5, time=0.3, end=1.1),
    D.Ramp(channel="v", slope=0.4, time=0.2, end=0.9),
)


def _value_closed_form(t):
    """The sum of MIXED written out by hand."""
    out = 0.7 * math.sin(2 * math.pi * 3.0 * t + math.radians(30.0)) - 0.2
    if 0.3 <= t < 1.1:
        out += 0.5
    if t >= 0.2:
        out += 0.4 * (min(t, 0.9) - 0.2)
    return out


@pytest.mark.parametrize("t", [0.0, 0.1, 0.2, 0.3, 0.55, 0.9, 1.1, 1.7])
def test_channel_value_matches_closed_form(t):
    sig, other = D.split_channels(MIXED)
    assert other.zero and not sig.zero
    # A few float operations on O(1) values: 1e-15 absolute.
    assert sig.value(t) == pytest.approx(_value_closed_form(t), abs=1e-15)
    assert sig.eval(t)[0] == pytest.approx(sig.value(t), abs=1e-15)


@settings(max_examples=40, deadline=None)
@given(t1=st.floats(0.0, 2.0), span=st.floats(1e-3, 1.5))
def test_antiderivatives_are_exact(t1, span):
    sig, _ = D.split_channels(MIXED)
    t2 = t1 + span
    _, f1a, f2a = sig.eval(t1)
    _, f1b, f2b = sig.eval(t2)
    # Adaptive quadrature across the kinks at 0.2, 0.3, 0.9, 1.1 (given as break points):
    # error ~1e-12; the F differences carry round-off of eps * |F| ~ 1e-15.
    pts = [p for p in (0.2, 0.3, 0.9, 1.1) if t1 < p < t2]
    i1 = quad(sig.value, t1, t2, points=pts or None, epsabs=1e-13, epsrel=1e-12, limit=200)[0]
    assert f1b - f1a == pytest.approx(i1, abs=1e-10)

    def f1(t):
        return sig.eval(t)[1]
    i2 = quad(f1, t1, t2, points=pts or None, epsabs=1e-13, epsrel=1e-12, limit=200)[0]
    assert f2b - f2a == pytest.approx(i2, abs=1e-10)


def test_paper_disturbance_phase_convention():
    # d_v = 0.1 sin(40 pi t), d_w = 0.15 cos(20 pi t) (paper Section 4.2).
    dv, dw = D.split_channels(PAPER_DISTURBANCE)
    for t in np.linspace(0.0, 0.2, 37):
        # sin of an O(10) argument: round-off ~1e-15 times the amplitude.
        assert dv.value(t) == pytest.approx(0.1 * math.sin(40 * math.pi * t), abs=1e-15)
        assert dw.value(t) == pytest.approx(0.15 * math.cos(20 * math.pi * t), abs=1e-15)


def test_step_switching_instants():
    s, _ = D.split_channels([D.Step(channel="v", amplitude=2.0, time=0.5, end=1.0)])
    assert s.value(0.4999) == 0.0
    assert s.value(0.5) == 2.0 and s.eval(0.5)[0] == 2.0  # on at its switching instant
    assert s.value(1.0) == 0.0 and s.eval(1.0)[0] == 0.0  # off at its end instant
    r, _ = D.split_channels([D.Ramp(channel="v", slope=3.0, time=1.0, end=2.0)])
    assert r.value(0.5) == 0.0
    assert r.value(1.5) == pytest.approx(1.5, abs=1e-15)
    assert r.value(5.0) == pytest.approx(3.0, abs=1e-15)  # held after end


def test_random_multisine_rms_and_seed():
    # 32 components from 0.1 to 3.2 Hz: all multiples of 0.1 Hz, so one common period is 10 s;
    # a uniform sampling of that period with N = 20000 (far above Nyquist) makes the
    # cross terms vanish exactly: mean(d^2) = sum A_i^2 / 2 = rms^2 up to round-off.
    spec = D.Random(channel="omega", rms=0.3, f_min_hz=0.1, f_max_hz=3.2, seed=7, components=32)
    _, sig = D.split_channels([spec])
    t = np.arange(20000) * (10.0 / 20000)
    d = np.array([sig.value(x) for x in t])
    assert math.sqrt(np.mean(d ** 2)) == pytest.approx(0.3, rel=1e-12)
    assert abs(np.mean(d)) < 1e-14  # zero mean, same argument
    # Reproducible from the seed, different for another seed.
    assert D.Random(channel="omega", rms=0.3, seed=7).terms() == \
        D.Random(channel="omega", rms=0.3, seed=7).terms()
    assert D.Random(channel="omega", rms=0.3, seed=7).terms() != \
        D.Random(channel="omega", rms=0.3, seed=8).terms()


# --- validation -------------------------------------------------------------------------------

@pytest.mark.parametrize("make, field", [
    (lambda: D.Sinusoid(channel="x", amplitude=1.0, frequency_hz=1.0), "disturbance.channel"),
    (lambda: D.Sinusoid(channel="v", amplitude=1.0, frequency_hz=0.0), "disturbance.frequency_hz"),
    (lambda: D.Sinusoid(channel="v", amplitude=math.nan, frequency_hz=1.0), "disturbance.amplitude"),
    (lambda: D.Sinusoid(channel="v", amplitude="1", frequency_hz=1.0), "disturbance.amplitude"),
    (lambda: D.Step(channel="v", amplitude=1.0, time=-1.0), "disturbance.time"),
    (lambda: D.Step(channel="v", amplitude=1.0, time=2.0, end=1.0), "disturbance.end"),
    (lambda: D.Ramp(channel="v", slope=math.inf), "disturbance.slope"),
    (lambda: D.Random(channel="v", rms=-1.0), "disturbance.rms"),
    (lambda: D.Random(channel="v", rms=1.0, f_min_hz=3.0, f_max_hz=1.0), "disturbance.f_max_hz"),
    (lambda: D.Random(channel="v", rms=1.0, seed=1.5), "disturbance.seed"),
    (lambda: D.Random(channel="v", rms=1.0, components=0), "disturbance.components"),
])
def test_spec_validation_names_the_field(make, field):
    with pytest.raises(ConfigError, match=re.escape(field)):
        make()


def test_from_dict_validates_kind_and_keys():
    with pytest.raises(ConfigError, match=r"disturbance\[2\]\.kind: 'wind' is not one of .*'sinusoid'"):
        D.from_dict({"kind": "wind", "channel": "v"}, "disturbance[2]")
    with pytest.raises(ConfigError, match=r"disturbance\.kind: None"):
        D.from_dict({"channel": "v", "amplitude": 1.0})
    with pytest.raises(ConfigError, match=r"disturbance\.freq: unknown key for kind 'sinusoid'; "
                                          r"valid keys: channel, amplitude, frequency_hz, phase_deg"):
        D.from_dict({"kind": "sinusoid", "channel": "v", "amplitude": 1.0, "freq": 2.0})
    with pytest.raises(ConfigError, match=r"needs amplitude, frequency_hz"):
        D.from_dict({"kind": "sinusoid", "channel": "v"})
    with pytest.raises(ConfigError, match=r"expected a table"):
        D.from_dict([1, 2])


@pytest.mark.parametrize("spec", MIXED + PAPER_DISTURBANCE + (D.Random(channel="v", rms=0.2),))
def test_to_dict_from_dict_round_trip(spec):
    assert D.from_dict(D.to_dict(spec)) == spec


# --- the ideal plant integrates disturbances exactly ------------------------------------------

def _run(disturbances, v0=0.0, w0=0.0, steps=3000, dt=1e-3, tau=(0.0, 0.0), th0=0.0):
    plant = IdealPlant(nominal_robot(), dt, disturbances)
    plant.reset((0.0, 0.0, th0), v0, w0)
    rows = [(plant.t, plant.x, plant.y, plant.theta, plant.v, plant.omega, plant.d_v, plant.d_w)]
    for _ in range(steps):
        plant.step(*tau)
        rows.append((plant.t, plant.x, plant.y, plant.theta, plant.v, plant.omega, plant.d_v,
                     plant.d_w))
    return np.array(rows).T


def test_constant_disturbance_decelerates_at_d_over_m():
    m = nominal_robot().m_v
    d, v0 = 0.9, 1.2
    t, x, y, th, v, w, dv, dw = _run([D.Constant(channel="v", amplitude=d)], v0=v0)
    # Positive d_v brakes (m_v v' = tau_v - d_v): v falls at exactly d/m.
    # Round-off: 3000 telescoping increments of ~1e-4 on F1 ~ 3: ~3000 eps * 3 ~ 2e-12.
    np.testing.assert_allclose(v, v0 - d * t / m, rtol=0, atol=1e-11)
    np.testing.assert_allclose(np.diff(v) / np.diff(t), -d / m, rtol=1e-8)  # eps*v/(dt*d/m)
    # Straight line (omega = 0): x is the exact integral of v; no heading change.
    np.testing.assert_allclose(x, v0 * t - d * t ** 2 / (2 * m), rtol=0, atol=1e-11)
    assert np.all(y == 0.0) and np.all(th == 0.0) and np.all(w == 0.0)
    assert np.all(dv == d)


@pytest.mark.parametrize("channel", ["v", "omega"])
def test_sinusoidal_disturbance_integrated_exactly_not_held(channel):
    robot = nominal_robot()
    m = robot.m_v if channel == "v" else robot.m_w
    A, f, phase = 0.8, 20.0, 40.0
    w_ = 2 * math.pi * f
    phi = math.radians(phase)
    spec = D.Sinusoid(channel=channel, amplitude=A, frequency_hz=f, phase_deg=phase)
    dt, n = 1e-3, 3000
    y0 = 0.7  # initial velocity of the disturbed channel
    t, x, y, th, v, w, dv, dw = _run([spec], v0=y0 if channel == "v" else 0.0,
                                     w0=y0 if channel == "omega" else 0.0, steps=n, dt=dt)
    speed, pos = (v, x) if channel == "v" else (w, th)

    def F1(s):
        return -A * np.cos(w_ * s + phi) / w_

    def F2(s):
        return -A * np.sin(w_ * s + phi) / w_ ** 2
    exact_speed = y0 - (F1(t) - F1(0.0)) / m
    exact_pos = y0 * t - (F2(t) - F2(0.0) - F1(0.0) * t) / m
    # Exact closed form at every sample, up to round-off: eps * |F1| / m per step, telescoping,
    # times 3000 steps ~ 3000 * 2.2e-16 * 6e-3 / 5 < 1e-15; pose sums 3000 increments: 1e-12.
    np.testing.assert_allclose(speed, exact_speed, rtol=0, atol=1e-13)
    np.testing.assert_allclose(pos, exact_pos, rtol=0, atol=1e-12)
    np.testing.assert_allclose(dv if channel == "v" else dw, A * np.sin(w_ * t + phi), atol=1e-14)
    # What holding d(t_k) over each step would have given instead: a dt/2 delay of the force,
    # i.e. a velocity error of amplitude ~ A dt / (2 m) = 4e-5 (v) / 8e-5 (omega).
    held = y0 - np.concatenate([[0.0], np.cumsum(A * np.sin(w_ * t[:-1] + phi) * dt)]) / m
    assert np.max(np.abs(held - exact_speed)) > 0.5 * A * dt / (2 * m)
    assert np.max(np.abs(speed - exact_speed)) < 1e-6 * np.max(np.abs(held - exact_speed))


def test_step_switching_inside_a_control_step_is_exact():
    # Switch on at t = 10.5 ms, i.e. halfway through the 11th 1 ms step.
    m = nominal_robot().m_v
    c, ts = 1.8, 0.0105
    t, x, y, th, v, *_ = _run([D.Step(channel="v", amplitude=c, time=ts)], v0=1.0, steps=40)
    on = np.clip(t - ts, 0.0, None)
    # Only round-off (40 steps of O(1) numbers): 1e-14.
    np.testing.assert_allclose(v, 1.0 - c * on / m, rtol=0, atol=1e-14)
    np.testing.assert_allclose(x, t - c * on ** 2 / (2 * m), rtol=0, atol=1e-14)


def test_random_rejects_a_collapsed_band():
    """Equal frequencies with several components would add coherently (rms 1.342 for 1)."""
    with pytest.raises(ConfigError, match="f_max_hz"):
        D.Random(channel="v", rms=1.0, f_min_hz=2.0, f_max_hz=2.0, components=32)
    spec = D.Random(channel="v", rms=1.0, f_min_hz=2.0, f_max_hz=2.0, components=1)
    sig, _ = D.split_channels([spec])
    # One 2 Hz sinusoid: a uniform sampling of one 0.5 s period gives its exact rms.
    t = np.arange(20000) * (0.5 / 20000)
    d = np.array([sig.value(x) for x in t])
    assert math.sqrt(np.mean(d ** 2)) == pytest.approx(1.0, rel=1e-9)


def test_frequency_floor_and_component_cap():
    """Below 1e-4 Hz the second antiderivative (A / w^2 > 2.5e6 A) swamps the per-step
    increment; more than 1024 multisine components would dominate the per-step cost."""
    with pytest.raises(ConfigError, match=r"^disturbance\.frequency_hz: must be >= 0.0001 Hz"):
        D.Sinusoid(channel="v", amplitude=1.0, frequency_hz=1e-6)
    with pytest.raises(ConfigError, match=r"^disturbance\.components: expected an integer in 1\.\.1024"):
        D.Random(channel="v", rms=1.0, components=5000)

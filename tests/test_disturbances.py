"""Disturbance signals: values, exact antiderivatives, validation, and the ideal plant's exact
integration of them (the plant must not hold a disturbance over a control step)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import quad

from wmr.errors import ConfigError
from wmr.plants import nominal_robot
from wmr.plants.ideal import IdealPlant
from wmr.scenario import disturbances as D
from wmr.scenario.presets import PAPER_DISTURBANCE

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
    assert math.sqrt(np.mean(d**2)) == pytest.approx(0.3, rel=1e-12)
    assert abs(np.mean(d)) < 1e-14  # zero mean, same argument
    # Reproducible from the seed, different for another seed.
    assert (
        D.Random(channel="omega", rms=0.3, seed=7).terms()
        == D.Random(channel="omega", rms=0.3, seed=7).terms()
    )
    assert (
        D.Random(channel="omega", rms=0.3, seed=7).terms()
        != D.Random(channel="omega", rms=0.3, seed=8).terms()
    )


# --- validation -------------------------------------------------------------------------------

# One valid spec of each kind (the minimal fields), for the checks every kind shares.
VALID = {
    "sinusoid": dict(amplitude=1.0, frequency_hz=1.0),
    "constant": dict(amplitude=1.0),
    "step": dict(amplitude=1.0),
    "ramp": dict(slope=1.0),
    "random": dict(rms=1.0),
}


@pytest.mark.parametrize("kind", D.KINDS)
def test_every_kind_checks_its_channel(kind):
    cls = D.SPECS[kind]
    for channel in ("v", "omega"):
        assert cls(channel=channel, **VALID[kind]).channel == channel
    for bad in ("x", "V", "", None):
        with pytest.raises(ConfigError) as exc:
            cls(channel=bad, **VALID[kind])
        assert str(exc.value) == f"disturbance.channel: {bad!r} is not one of 'v', 'omega'"


@pytest.mark.parametrize(
    "make, message",
    [
        (
            lambda: D.Sinusoid(channel="v", amplitude=math.nan, frequency_hz=1.0),
            "disturbance.amplitude: must be finite, got nan",
        ),
        (
            lambda: D.Sinusoid(channel="v", amplitude="1", frequency_hz=1.0),
            "disturbance.amplitude: expected a number, got str '1'",
        ),
        (
            lambda: D.Sinusoid(channel="v", amplitude=1.0, frequency_hz=0.0),
            "disturbance.frequency_hz: must be > 0, got 0.0",
        ),
        (
            lambda: D.Sinusoid(channel="v", amplitude=1.0, frequency_hz=5e-5),
            "disturbance.frequency_hz: must be >= 0.0001 Hz (use a constant or ramp for slower "
            "drifts), got 5e-05",
        ),
        (
            lambda: D.Sinusoid(channel="v", amplitude=1.0, frequency_hz=1.0, phase_deg=math.inf),
            "disturbance.phase_deg: must be finite, got inf",
        ),
        (
            lambda: D.Constant(channel="v", amplitude=-math.inf),
            "disturbance.amplitude: must be finite, got -inf",
        ),
        (
            lambda: D.Step(channel="v", amplitude=math.nan),
            "disturbance.amplitude: must be finite, got nan",
        ),
        (
            lambda: D.Step(channel="v", amplitude=1.0, time=-1.0),
            "disturbance.time: must be >= 0, got -1.0",
        ),
        (
            lambda: D.Step(channel="v", amplitude=1.0, time=1.0, end=math.nan),
            "disturbance.end: must be finite, got nan",
        ),
        (
            lambda: D.Step(channel="v", amplitude=1.0, time=2.0, end=1.0),
            "disturbance.end: must be after time=2.0, got 1.0",
        ),
        # end == time would be a step that is never on: rejected, not silently empty
        (
            lambda: D.Step(channel="v", amplitude=1.0, time=2.0, end=2.0),
            "disturbance.end: must be after time=2.0, got 2.0",
        ),
        (lambda: D.Ramp(channel="v", slope=math.inf), "disturbance.slope: must be finite, got inf"),
        (
            lambda: D.Ramp(channel="v", slope=1.0, time=-0.5),
            "disturbance.time: must be >= 0, got -0.5",
        ),
        (
            lambda: D.Ramp(channel="v", slope=1.0, time=1.0, end=1.0),
            "disturbance.end: must be after time=1.0, got 1.0",
        ),
        (
            lambda: D.Ramp(channel="v", slope=1.0, end="2"),
            "disturbance.end: expected a number, got str '2'",
        ),
        (lambda: D.Random(channel="v", rms=-1.0), "disturbance.rms: must be >= 0, got -1.0"),
        (
            lambda: D.Random(channel="v", rms=1.0, f_min_hz=0.0),
            "disturbance.f_min_hz: must be > 0, got 0.0",
        ),
        (
            lambda: D.Random(channel="v", rms=1.0, f_min_hz=5e-5),
            "disturbance.f_min_hz: must be >= 0.0001 Hz, got 5e-05",
        ),
        (
            lambda: D.Random(channel="v", rms=1.0, f_max_hz=-1.0),
            "disturbance.f_max_hz: must be > 0, got -1.0",
        ),
        (
            lambda: D.Random(channel="v", rms=1.0, f_min_hz=3.0, f_max_hz=1.0),
            "disturbance.f_max_hz: must be > f_min_hz=3.0 (or equal with components = 1: equal "
            "frequencies add coherently), got 1.0",
        ),
        (
            lambda: D.Random(channel="v", rms=1.0, seed=1.5),
            "disturbance.seed: expected an integer >= 0, got 1.5",
        ),
        (
            lambda: D.Random(channel="v", rms=1.0, seed=-1),
            "disturbance.seed: expected an integer >= 0, got -1",
        ),
        (
            lambda: D.Random(channel="v", rms=1.0, seed=True),  # a bool is not a seed
            "disturbance.seed: expected an integer >= 0, got True",
        ),
        (
            lambda: D.Random(channel="v", rms=1.0, components=0),
            "disturbance.components: expected an integer in 1..1024, got 0",
        ),
        (
            lambda: D.Random(channel="v", rms=1.0, components=1025),
            "disturbance.components: expected an integer in 1..1024, got 1025",
        ),
        (
            lambda: D.Random(channel="v", rms=1.0, components=True),  # True == 1, but not a count
            "disturbance.components: expected an integer in 1..1024, got True",
        ),
        (
            lambda: D.Random(channel="v", rms=1.0, components=32.0),
            "disturbance.components: expected an integer in 1..1024, got 32.0",
        ),
    ],
)
def test_spec_validation_message(make, message):
    with pytest.raises(ConfigError) as exc:
        make()
    assert str(exc.value) == message


def test_validation_boundaries_that_are_accepted():
    """The limits themselves are valid: the frequency floor, the component cap, a switch-off
    just after the switch-on, seed 0 and a zero rms."""
    sig, _ = D.split_channels([D.Sinusoid(channel="v", amplitude=2.0, frequency_hz=1e-4)])
    # 1e-4 Hz: a quarter period is 2500 s (rounding of sin near its maximum: 1e-15).
    assert sig.value(2500.0) == pytest.approx(2.0, abs=1e-12)
    assert len(D.Random(channel="v", rms=1.0, f_min_hz=1e-4, f_max_hz=1.0).terms()) == 32
    assert len(D.Random(channel="v", rms=1.0, f_max_hz=200.0, components=1024).terms()) == 1024
    step, _ = D.split_channels([D.Step(channel="v", amplitude=3.0, time=2.0, end=2.5)])
    assert step.value(2.25) == 3.0 and step.value(2.5) == 0.0
    ramp, _ = D.split_channels([D.Ramp(channel="v", slope=2.0, time=1.0, end=1.5)])
    assert ramp.value(1.25) == 0.5 and ramp.value(9.0) == 1.0
    assert D.Random(channel="v", rms=1.0, seed=0) == D.Random(channel="v", rms=1.0)
    quiet, _ = D.split_channels([D.Random(channel="v", rms=0.0)])
    assert all(quiet.value(t) == 0.0 for t in np.linspace(0.0, 3.0, 31))


def test_from_dict_validates_kind_and_keys():
    msgs = []
    for entry, where in [
        ({"kind": "wind", "channel": "v"}, "disturbance[2]"),
        ({"channel": "v", "amplitude": 1.0}, None),
        ({"kind": "sinusoid", "channel": "v", "amplitude": 1.0, "freq": 2.0}, None),
        ({"kind": "sinusoid", "channel": "v"}, None),
        ({"kind": "step", "amplitude": 1.0, "end": 3.0}, "disturbance[0]"),
        ([1, 2], None),
    ]:
        with pytest.raises(ConfigError) as exc:
            D.from_dict(entry) if where is None else D.from_dict(entry, where)
        msgs.append(str(exc.value))
    assert msgs == [
        "disturbance[2].kind: 'wind' is not one of 'sinusoid', 'constant', 'step', 'ramp', "
        "'random'",
        "disturbance.kind: None is not one of 'sinusoid', 'constant', 'step', 'ramp', 'random'",
        "disturbance.freq: unknown key for kind 'sinusoid'; valid keys: channel, amplitude, "
        "frequency_hz, phase_deg",
        "disturbance: kind 'sinusoid' needs amplitude, frequency_hz",
        "disturbance[0]: kind 'step' needs channel",
        "disturbance: expected a table, got [1, 2]",
    ]


@pytest.mark.parametrize(
    "entry, message",
    [
        (
            {"kind": "sinusoid", "channel": "yaw", "amplitude": 1.0, "frequency_hz": 1.0},
            ".channel: 'yaw' is not one of 'v', 'omega'",
        ),
        (
            {"kind": "sinusoid", "channel": "v", "amplitude": 1.0, "frequency_hz": 1e-5},
            ".frequency_hz: must be >= 0.0001 Hz (use a constant or ramp for slower drifts), "
            "got 1e-05",
        ),
        (
            {"kind": "step", "channel": "v", "amplitude": 1.0, "time": 2.0, "end": 2.0},
            ".end: must be after time=2.0, got 2.0",
        ),
        (
            {"kind": "random", "channel": "omega", "rms": 1.0, "components": 2000},
            ".components: expected an integer in 1..1024, got 2000",
        ),
    ],
)
def test_from_dict_raises_spec_errors_naming_the_table(entry, message):
    """An invalid value is an error naming the [[disturbance]] entry, never a None spec."""
    with pytest.raises(ConfigError) as exc:
        D.from_dict(entry)  # the default table name
    assert str(exc.value) == "disturbance" + message
    with pytest.raises(ConfigError) as exc:
        D.from_dict(entry, "disturbance[3]")
    assert str(exc.value) == "disturbance[3]" + message


def test_from_dict_leaves_its_table_alone():
    entry = {"kind": "constant", "channel": "v", "amplitude": 0.5}
    assert D.from_dict(entry) == D.Constant(channel="v", amplitude=0.5)
    assert entry == {"kind": "constant", "channel": "v", "amplitude": 0.5}


def test_to_dict_is_the_toml_table():
    # Exactly the fields, "kind" first, no None (TOML has no null: an unset end is left out).
    assert D.to_dict(D.Step(channel="v", amplitude=1.5, time=0.25)) == {
        "kind": "step",
        "channel": "v",
        "amplitude": 1.5,
        "time": 0.25,
    }
    assert list(D.to_dict(D.Ramp(channel="omega", slope=2.0, end=3.0))) == [
        "kind",
        "channel",
        "slope",
        "time",
        "end",
    ]
    assert D.to_dict(D.Sinusoid(channel="v", amplitude=1.0, frequency_hz=2.0)) == {
        "kind": "sinusoid",
        "channel": "v",
        "amplitude": 1.0,
        "frequency_hz": 2.0,
        "phase_deg": 0.0,
    }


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
        rows.append(
            (plant.t, plant.x, plant.y, plant.theta, plant.v, plant.omega, plant.d_v, plant.d_w)
        )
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
    np.testing.assert_allclose(x, v0 * t - d * t**2 / (2 * m), rtol=0, atol=1e-11)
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
    t, x, y, th, v, w, dv, dw = _run(
        [spec],
        v0=y0 if channel == "v" else 0.0,
        w0=y0 if channel == "omega" else 0.0,
        steps=n,
        dt=dt,
    )
    speed, pos = (v, x) if channel == "v" else (w, th)

    def F1(s):
        return -A * np.cos(w_ * s + phi) / w_

    def F2(s):
        return -A * np.sin(w_ * s + phi) / w_**2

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
    np.testing.assert_allclose(x, t - c * on**2 / (2 * m), rtol=0, atol=1e-14)


def test_random_rejects_a_collapsed_band():
    """Equal frequencies with several components would add coherently (rms 1.342 for 1)."""
    with pytest.raises(ConfigError, match="f_max_hz"):
        D.Random(channel="v", rms=1.0, f_min_hz=2.0, f_max_hz=2.0, components=32)
    spec = D.Random(channel="v", rms=1.0, f_min_hz=2.0, f_max_hz=2.0, components=1)
    sig, _ = D.split_channels([spec])
    # One 2 Hz sinusoid: a uniform sampling of one 0.5 s period gives its exact rms.
    t = np.arange(20000) * (0.5 / 20000)
    d = np.array([sig.value(x) for x in t])
    assert math.sqrt(np.mean(d**2)) == pytest.approx(1.0, rel=1e-9)


def test_frequency_floor_and_component_cap():
    """Below 1e-4 Hz the second antiderivative (A / w^2 > 2.5e6 A) swamps the per-step
    increment; more than 1024 multisine components would dominate the per-step cost."""
    with pytest.raises(ConfigError, match=r"^disturbance\.frequency_hz: must be >= 0.0001 Hz"):
        D.Sinusoid(channel="v", amplitude=1.0, frequency_hz=1e-6)
    with pytest.raises(
        ConfigError, match=r"^disturbance\.components: expected an integer in 1\.\.1024"
    ):
        D.Random(channel="v", rms=1.0, components=5000)


# --- channel signals: sums of terms, and the multisine's spectrum ------------------------------


def test_zero_only_for_a_channel_without_terms():
    sin_only, none = D.split_channels([D.Sinusoid(channel="v", amplitude=1.0, frequency_hz=1.0)])
    poly_only, _ = D.split_channels([D.Constant(channel="v", amplitude=0.2)])
    assert none.zero and not sin_only.zero and not poly_only.zero
    assert none.value(1.3) == 0.0 and none.eval(1.3) == (0.0, 0.0, 0.0)
    # a spec whose values are all zero still has terms: the channel is not "zero"
    assert not D.split_channels([D.Random(channel="v", rms=0.0)])[0].zero
    # and each spec lands on its own channel only
    v, w = D.split_channels([D.Constant(channel="omega", amplitude=0.2)])
    assert v.zero and w.value(0.0) == 0.2


def test_several_sinusoids_add():
    """Two sinusoids and no other term (the multisine's case): value and eval are the sum."""
    specs = [
        D.Sinusoid(channel="omega", amplitude=0.3, frequency_hz=2.0),
        D.Sinusoid(channel="omega", amplitude=0.5, frequency_hz=5.0, phase_deg=90.0),
    ]
    _, sig = D.split_channels(specs)
    for t in (0.01, 0.13, 0.7):
        a, b = 2 * math.pi * 2.0 * t, 2 * math.pi * 5.0 * t
        d = 0.3 * math.sin(a) + 0.5 * math.cos(b)
        f1 = -0.3 * math.cos(a) / (4 * math.pi) + 0.5 * math.sin(b) / (10 * math.pi)
        f2 = -0.3 * math.sin(a) / (4 * math.pi) ** 2 - 0.5 * math.cos(b) / (10 * math.pi) ** 2
        # a few roundings of O(1) values (F2 is O(1e-3)): 1e-15 absolute
        assert sig.value(t) == pytest.approx(d, abs=1e-15)
        assert sig.eval(t) == pytest.approx((d, f1, f2), abs=1e-15)


def test_ramp_starts_from_zero_at_its_switch_instant():
    r, _ = D.split_channels([D.Ramp(channel="v", slope=3.0, time=1.0)])
    assert r.value(1.0) == 0.0 and r.eval(1.0) == (0.0, 0.0, 0.0)
    # just after: slope tau, slope tau^2 / 2, slope tau^3 / 6 (tau = 1e-3; rounding 1e-18)
    assert r.eval(1.001) == pytest.approx((3e-3, 1.5e-6, 5e-10), rel=1e-9, abs=1e-18)


def test_random_spectrum_is_flat_and_phases_fill_the_circle():
    """512 components at 0.1, 0.2, ..., 51.2 Hz: over the common 10 s period, the DFT of 2048
    samples (Nyquist 102.4 Hz) has exactly one bin per component, all of amplitude
    rms sqrt(2 / n), nothing elsewhere, and phases uniform on the circle."""
    n, rms = 512, 0.5
    spec = D.Random(channel="v", rms=rms, f_min_hz=0.1, f_max_hz=51.2, components=n, seed=3)
    sig, _ = D.split_channels([spec])
    N, T = 2048, 10.0
    d = np.array([sig.value(k * T / N) for k in range(N)])
    X = np.fft.rfft(d) / (N / 2)  # A sin(w t + p) -> A exp(i (p - pi/2)) in its bin
    amp = rms * math.sqrt(2.0 / n)
    # Round-off of 512-term sums and of the FFT on values of size ~1: 1e-12 absolute, against
    # component amplitudes of 0.031 (the linspace frequencies are 0.1 k to 1e-15 relative).
    np.testing.assert_allclose(np.abs(X[1 : n + 1]), amp, rtol=0, atol=1e-12)
    assert np.max(np.abs(X[0])) < 1e-12 and np.max(np.abs(X[n + 1 :])) < 1e-12
    # Phases: uniform on [0, 2 pi). Kolmogorov-Smirnov distance to the uniform law; at n = 512
    # a uniform sample exceeds 1.63 / sqrt(n) = 0.072 with probability 1 % (this seed: 0.029).
    # Drawing from a wrong interval ([1, 2 pi), [0, 3 pi) wrapped, [0, 2 / pi)) gives >= 0.159.
    p = np.sort(np.mod(np.angle(X[1 : n + 1]) + math.pi / 2, 2 * math.pi)) / (2 * math.pi)
    i = np.arange(1, n + 1)
    ks = max(np.max(i / n - p), np.max(p - (i - 1) / n))
    assert ks < 1.63 / math.sqrt(n)


def test_first_integrals_are_the_values_and_first_antiderivatives_of_both_channels():
    """first_integrals(d_v, d_w)(t) is (d_v, F1_v, d_w, F1_w) exactly as eval computes them,
    whichever channel holds one sinusoid (its fast path), several terms, or nothing."""
    sin_v = D.Sinusoid(channel="v", amplitude=0.7, frequency_hz=3.0, phase_deg=30.0)
    sin_w = D.Sinusoid(channel="omega", amplitude=0.2, frequency_hz=5.0, phase_deg=-50.0)
    const_w = D.Constant(channel="omega", amplitude=0.1)
    cases = [(sin_v, sin_w), MIXED + (sin_w,), (sin_v, sin_w, const_w), (sin_v,), (sin_w,), ()]
    for specs in cases:
        sv, sw = D.split_channels(specs)
        both = D.first_integrals(sv, sw)
        for t in (0.0, 0.0137, 0.25, 0.9, 1.6):
            (dv, fv, _), (dw, fw, _) = sv.eval(t), sw.eval(t)
            # the same expressions evaluated in the same order: equal to the last bit
            assert both(t) == (dv, fv, dw, fw)

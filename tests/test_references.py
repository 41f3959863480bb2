"""Reference signals: the velocity references of Section 4 and the circle of eq. 31 against
their closed forms, and the validation that names the field."""

from __future__ import annotations

import math
import re

import pytest
from hypothesis import given
from hypothesis import strategies as st

from wmr.errors import ConfigError
from wmr.scenario.references import CircleReference, VelocityReference

EPS = 2.220446049250313e-16


# --- velocity references ----------------------------------------------------------------------


@pytest.mark.parametrize("t", [0.0, 0.5, 2.5, 40.0])
def test_velocity_reference_is_the_ramp_written_out(t):
    # Four distinct values, so a swapped field or a sign flip changes the result.
    ref = VelocityReference(v=0.3, omega=-0.7, v_rate=1.1, omega_rate=0.45)
    v_d, w_d, dv_d, dw_d = ref.at(t)
    # One multiply and one add per component: exact to the rounding of the same expression.
    assert v_d == 0.3 + 1.1 * t
    assert w_d == -0.7 + 0.45 * t
    assert (dv_d, dw_d) == (1.1, 0.45)  # the derivatives are the rates, at any t


def test_velocity_reference_paper_cases():
    # Figs 2-3: constants v = 2, omega = 1; Figs 4-5: v_d = t, omega_d = 0.5 t.
    assert VelocityReference(v=2.0, omega=1.0).at(7.0) == (2.0, 1.0, 0.0, 0.0)
    assert VelocityReference(v_rate=1.0, omega_rate=0.5).at(4.0) == (4.0, 2.0, 1.0, 0.5)


@pytest.mark.parametrize("field", ["v", "omega", "v_rate", "omega_rate"])
@pytest.mark.parametrize(
    "value, message",
    [
        (math.nan, "must be finite"),
        (-math.inf, "must be finite"),
        ("1", "expected a number"),
        (True, "expected a number"),
    ],
)
def test_velocity_reference_validation_names_the_field(field, value, message):
    with pytest.raises(ConfigError, match=rf"^reference\.{field}: {message}"):
        VelocityReference(**{field: value})


# --- the circle of eq. 31 ---------------------------------------------------------------------

speed = st.floats(-5.0, 5.0)
rate = st.floats(-3.0, 3.0).filter(lambda w: abs(w) > 1e-3)
coord = st.floats(-100.0, 100.0)
heading = st.floats(-4 * math.pi, 4 * math.pi)
time = st.floats(0.0, 30.0)


@given(v=speed, w=rate, x0=coord, y0=coord, th0=heading, t=time)
def test_circle_pose_matches_the_unicycle_closed_form(v, w, x0, y0, th0, t):
    """x_r' = v cos th_r, y_r' = v sin th_r, th_r' = w from pose0 (eq. 31), solved."""
    ref = CircleReference(v=v, omega=w, pose0=(x0, y0, th0))
    x, y, th = ref.pose(t)
    ex = x0 + v / w * (math.sin(th0 + w * t) - math.sin(th0))
    ey = y0 - v / w * (math.cos(th0 + w * t) - math.cos(th0))
    # The closed form divides by w: its own rounding is ~4 eps |v / w| <= 4 eps * 5e3 = 4.4e-12;
    # the chord form adds a few eps of |x0| + v t <= 250. 1e-10 covers both with margin.
    assert x == pytest.approx(ex, abs=1e-10)
    assert y == pytest.approx(ey, abs=1e-10)
    # theta_r grows without wrapping (one product and one sum: a few eps of its size).
    assert th == pytest.approx(th0 + w * t, abs=4 * EPS * (abs(th0) + abs(w * t)))


def test_circle_geometry_paper_reference():
    # v = 2, omega = 1 from the origin heading +x: a circle of radius 2 centred on (0, 2),
    # counter-clockwise; after a quarter lap at (2, 2) heading +y, after half a lap at (0, 4).
    ref = CircleReference()
    assert ref.pose(0.0) == (0.0, 0.0, 0.0)
    # Rounding of sin/cos and of the chord product on O(1) values: 1e-15 absolute.
    x, y, th = ref.pose(math.pi / 2)
    assert (x, y, th) == pytest.approx((2.0, 2.0, math.pi / 2), abs=1e-15)
    x, y, th = ref.pose(math.pi)
    assert (x, y, th) == pytest.approx((0.0, 4.0, math.pi), abs=1e-15)
    # Not wrapped: two laps is 4 pi of heading, and the robot is back at the start.
    x, y, th = ref.pose(4 * math.pi)
    assert th == 4 * math.pi
    assert (x, y) == pytest.approx((0.0, 0.0), abs=1e-14)
    # Every point lies on the circle |p - (0, 2)| = 2 (rounding: a few eps of 4).
    for t in (0.3, 1.7, 2.9, 5.5, 11.0):
        x, y, _ = ref.pose(t)
        assert math.hypot(x, y - 2.0) == pytest.approx(2.0, abs=4e-15)


def test_circle_negative_rate_turns_clockwise_and_zero_rate_is_a_line():
    # Radius 2 clockwise about (0, -2): a quarter lap at t = pi ends at (2, -2) heading -y.
    x, y, th = CircleReference(v=1.0, omega=-0.5).pose(math.pi)
    assert (x, y, th) == pytest.approx((2.0, -2.0, -math.pi / 2), abs=1e-15)
    # omega = 0: the straight line along the initial heading, exactly v t long.
    th0 = 0.6
    x, y, th = CircleReference(v=1.5, omega=0.0, pose0=(1.0, -2.0, th0)).pose(4.0)
    # A product and a sum per coordinate on O(10) values: 1e-14.
    assert x == pytest.approx(1.0 + 6.0 * math.cos(th0), abs=1e-14)
    assert y == pytest.approx(-2.0 + 6.0 * math.sin(th0), abs=1e-14)
    assert th == th0


def test_circle_path_samples_the_pose_evenly():
    ref = CircleReference(v=1.2, omega=0.4, pose0=(0.5, -1.0, 0.3))
    pts = ref.path(6.0, n=7)
    assert len(pts) == 7
    # Point i is the pose at t = duration i / (n - 1): the first at 0, the last at duration.
    assert pts == [ref.pose(6.0 * i / 6)[:2] for i in range(7)]
    assert pts[0] == (0.5, -1.0) and pts[-1] == ref.pose(6.0)[:2]
    assert len(ref.path(3.0)) == 720  # the documented default resolution


def test_circle_pose0_is_stored_as_a_float_triple():
    ref = CircleReference(v=1.0, omega=0.0, pose0=[1, 2, 3])
    assert ref.pose0 == (1.0, 2.0, 3.0)
    assert all(type(c) is float for c in ref.pose0)  # TOML round trips write 1.0, not 1
    # A list is turned into a tuple: the frozen reference stays hashable and equal to its twin.
    assert ref == CircleReference(v=1.0, omega=0.0, pose0=(1.0, 2.0, 3.0))
    assert hash(ref) == hash(CircleReference(v=1.0, omega=0.0, pose0=(1.0, 2.0, 3.0)))


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"v": math.nan}, "reference.v: must be finite"),
        ({"v": "2"}, "reference.v: expected a number"),
        ({"omega": math.inf}, "reference.omega: must be finite"),
        ({"omega": None}, "reference.omega: expected a number"),
        ({"pose0": (0.0, 0.0)}, "reference.pose0: expected [x, y, theta], got (0.0, 0.0)"),
        ({"pose0": (0.0, 0.0, 0.0, 0.0)}, "reference.pose0: expected [x, y, theta]"),
        ({"pose0": "xyz"}, "reference.pose0: expected [x, y, theta], got 'xyz'"),
        ({"pose0": 1.0}, "reference.pose0: expected [x, y, theta]"),
        ({"pose0": (0.0, math.nan, 0.0)}, "reference.pose0[1]: must be finite"),
        ({"pose0": (0.0, 0.0, "a")}, "reference.pose0[2]: expected a number"),
    ],
)
def test_circle_validation_names_the_field(kwargs, message):
    with pytest.raises(ConfigError, match="^" + re.escape(message)):
        CircleReference(**kwargs)

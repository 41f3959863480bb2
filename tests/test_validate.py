"""The shared field checks (wmr._validate) and the validated parameter dataclasses
(wmr.scenario.params): what each accepts, what it returns, and the exact one-line message that names
the field."""

from __future__ import annotations

import math

import pytest

from wmr import _validate as V
from wmr.errors import ConfigError
from wmr.scenario.params import (
    CHANNELS,
    OBSERVER_KINDS,
    PAPER_ROBOT,
    TRACKING_LAWS,
    ControllerParams,
    Gains,
    ObserverParams,
    RobotParams,
    TrackingParams,
    check_anti_windup,
)

PLUGIN = "'package.module:ClassName'"


def _message(fn, *args, **kwargs) -> str:
    with pytest.raises(ConfigError) as exc:
        fn(*args, **kwargs)
    return str(exc.value)


# --- finite / positive / nonnegative ----------------------------------------------------------


@pytest.mark.parametrize("value", [0, 3, -7, 2.5, -1e300, 5e-324, 2**60])
def test_finite_returns_the_number_as_a_float(value):
    out = V.finite("x", value)
    assert type(out) is float and out == value


@pytest.mark.parametrize(
    "value, message",
    [
        (True, "f: expected a number, got bool True"),
        (False, "f: expected a number, got bool False"),
        ("1.0", "f: expected a number, got str '1.0'"),
        (None, "f: expected a number, got NoneType None"),
        ([1.0], "f: expected a number, got list [1.0]"),
        ("x" * 50, "f: expected a number, got str '" + "x" * 36 + "..."),
        (1j, "f: expected a number, got complex 1j"),
        (math.nan, "f: must be finite, got nan"),
        (math.inf, "f: must be finite, got inf"),
        (-math.inf, "f: must be finite, got -inf"),
    ],
)
def test_finite_rejects_with_the_field_name(value, message):
    assert _message(V.finite, "f", value) == message


def test_positive_boundary():
    assert V.positive("p", 5e-324) == 5e-324  # the smallest positive float is > 0
    assert type(V.positive("p", 2)) is float
    assert _message(V.positive, "p", 0.0) == "p: must be > 0, got 0.0"
    assert _message(V.positive, "p", -0.0) == "p: must be > 0, got -0.0"
    assert _message(V.positive, "p", -3) == "p: must be > 0, got -3.0"
    # the number checks come first, with the same field name
    assert _message(V.positive, "p", math.nan) == "p: must be finite, got nan"
    assert _message(V.positive, "p", "2") == "p: expected a number, got str '2'"


def test_nonnegative_boundary():
    assert V.nonnegative("n", 0.0) == 0.0  # zero is allowed
    assert V.nonnegative("n", -0.0) == 0.0  # and so is negative zero (== 0)
    assert type(V.nonnegative("n", 4)) is float and V.nonnegative("n", 4) == 4.0
    assert _message(V.nonnegative, "n", -5e-324) == "n: must be >= 0, got -5e-324"
    assert _message(V.nonnegative, "n", -2) == "n: must be >= 0, got -2.0"
    assert _message(V.nonnegative, "n", math.inf) == "n: must be finite, got inf"
    assert _message(V.nonnegative, "n", None) == "n: expected a number, got NoneType None"


def test_finite_integers_beyond_the_float_range():
    assert V.finite("x", 2**1023) == 2.0**1023  # the largest power of two a float holds
    assert (
        _message(V.finite, "x", 10**400)
        == "x: 100000...000 (401 digits) is beyond the range of a float (|x| < 1.8e308)"
    )
    assert (
        _message(V.finite, "x", -(2**1024))
        == "x: -179769...216 (309 digits) is beyond the range of a float (|x| < 1.8e308)"
    )


# --- show / count -----------------------------------------------------------------------------


def test_show_quotes_short_values_in_full():
    assert V.show(12345) == "12345" and V.show(-7) == "-7"
    assert V.show(True) == "True"  # a bool is not abbreviated as an integer
    assert V.show("ab") == "'ab'" and V.show([1.5]) == "[1.5]"
    assert V.show(10**39) == str(10**39)  # 40 digits: the limit itself is quoted in full
    assert V.show("a" * 38) == "'" + "a" * 38 + "'"  # a 40-character repr likewise


def test_show_abbreviates_long_values():
    assert V.show(10**40) == "100000...000 (41 digits)"
    assert V.show(-(10**40) - 7) == "-100000...007 (41 digits)"
    assert V.show(1234567, limit=6) == "123456...567 (7 digits)"
    assert V.show(123456, limit=6) == "123456"
    assert V.show("a" * 39) == "'" + "a" * 36 + "..."  # 40 characters in all
    assert V.show("abcdefgh", limit=6) == "'ab..."
    # Past 13000 bits CPython refuses str() of an int (4300 digits); the size is estimated from
    # the bit length (digits = floor(bits log10 2) + 1, exact here: 2**13000 has 3914 digits).
    assert V.show(2**13000) == "an integer of about 3914 digits"
    assert V.show(10**5000) == "an integer of about 5001 digits"
    assert V.show(2**12999) == f"{str(2**12999)[:6]}...{str(2**12999)[-3:]} (3914 digits)"


def test_count_rounds_the_ratio_to_an_int():
    assert V.count("d", 20.0, 0.001) == 20000 and type(V.count("d", 20.0, 0.001)) is int
    assert V.count("d", 2.6, 1.0) == 3 and V.count("d", 2.4, 1.0) == 2
    assert V.count("d", 1.0, 4.0) == 0  # no floor of 1 here (the caller decides)
    assert (
        _message(V.count, "duration", 1e300, 1e-300)
        == "duration: 1e+300 / 1e-300 is beyond the range of a float (the number of steps would "
        "be infinite)"
    )


# --- choice -----------------------------------------------------------------------------------


def test_choice_returns_a_valid_value_and_lists_the_choices():
    assert V.choice("c", "omega", CHANNELS) == "omega"
    assert _message(V.choice, "c", "w", CHANNELS) == "c: 'w' is not one of 'v', 'omega'"
    # case matters, and a non-string never matches (even one equal to nothing in the list)
    assert _message(V.choice, "c", "V", CHANNELS) == "c: 'V' is not one of 'v', 'omega'"
    assert _message(V.choice, "c", 1, CHANNELS) == "c: 1 is not one of 'v', 'omega'"
    assert _message(V.choice, "c", None, ("a",)) == "c: None is not one of 'a'"


def test_choice_accepts_any_iterable_of_choices():
    # A one-shot iterator is read once: the membership test and the message both see all of it.
    assert V.choice("c", "b", iter(["a", "b"])) == "b"
    assert (
        _message(V.choice, "c", "z", (k for k in ("a", "b", "c")))
        == "c: 'z' is not one of 'a', 'b', 'c'"
    )
    assert V.choice("c", "eso", OBSERVER_KINDS) == "eso"


# --- pair -------------------------------------------------------------------------------------


def test_pair_scalar_applies_to_both_channels():
    assert V.pair("k", 2) == (2.0, 2.0)
    assert V.pair("k", -1.5) == (-1.5, -1.5)  # the default check is finite only
    assert all(type(x) is float for x in V.pair("k", 2))


def test_pair_two_numbers_in_channel_order():
    out = V.pair("k", [1, 2.5])
    assert out == (1.0, 2.5) and type(out) is tuple  # index 0 is v, 1 is omega
    assert V.pair("k", (3.0, 4.0), V.positive) == (3.0, 4.0)


@pytest.mark.parametrize(
    "value, check, message",
    [
        (
            [1.0, 2.0, 3.0],
            V.finite,
            "k: expected [v, omega] (two numbers) or one number, got [1.0, 2.0, 3.0]",
        ),
        ([1.0], V.finite, "k: expected [v, omega] (two numbers) or one number, got [1.0]"),
        ("ab", V.finite, "k: expected [v, omega] (two numbers) or one number, got 'ab'"),
        (True, V.finite, "k: expected [v, omega] (two numbers) or one number, got True"),
        (None, V.finite, "k: expected [v, omega] (two numbers) or one number, got None"),
        ([1.0, math.nan], V.finite, "k[1]: must be finite, got nan"),
        (["x", 1.0], V.finite, "k[0]: expected a number, got str 'x'"),
        ([1.0, 0.0], V.positive, "k[1]: must be > 0, got 0.0"),
        ([-1.0, 1.0], V.nonnegative, "k[0]: must be >= 0, got -1.0"),
        (0.0, V.positive, "k[0]: must be > 0, got 0.0"),
    ],
)
def test_pair_rejects_with_the_element_named(value, check, message):
    assert _message(V.pair, "k", value, check) == message


# --- RobotParams ------------------------------------------------------------------------------


def test_robot_params_accepts_and_exposes_the_channel_inertias():
    rp = RobotParams(m_v=9, m_w=5, r=0.052, R=0.153)
    assert rp.d == 0.0 and rp.inertia == (9, 5)  # (v, omega) order
    assert PAPER_ROBOT.inertia == (9.0, 5.0) and PAPER_ROBOT.d == 0.0
    assert RobotParams(m_v=1.0, m_w=1.0, r=1.0, R=1.0, d=-0.2).d == -0.2  # d may be negative


@pytest.mark.parametrize("field", ["m_v", "m_w", "r", "R"])
def test_robot_params_must_be_positive(field):
    kw = dict(m_v=9.0, m_w=5.0, r=0.052, R=0.153)
    kw[field] = 0.0
    assert _message(RobotParams, **kw) == f"robot.{field}: must be > 0, got 0.0"
    kw[field] = "1"
    assert _message(RobotParams, **kw) == f"robot.{field}: expected a number, got str '1'"


def test_robot_params_offset_must_be_finite():
    assert (
        _message(RobotParams, m_v=9.0, m_w=5.0, r=0.05, R=0.15, d=math.nan)
        == "robot.d: must be finite, got nan"
    )


# --- Gains ------------------------------------------------------------------------------------


def test_gains_are_stored_as_float_pairs():
    g = Gains(kp=3.5, kd=[0, 2])
    assert g.kp == (3.5, 3.5) and g.kd == (0.0, 2.0)
    assert type(g.kp) is tuple and type(g.kd) is tuple
    # normalized: the same gains however they were written, so equal (and hashable alike)
    assert g == Gains(kp=(3.5, 3.5), kd=(0.0, 2.0))
    assert hash(g) == hash(Gains(kp=(3.5, 3.5), kd=(0.0, 2.0)))
    assert Gains(kp=0.0, kd=0.0).kp == (0.0, 0.0)  # zero gains are allowed (open loop)


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"kp": -1.0, "kd": 1.0}, "controller.kp[0]: must be >= 0, got -1.0"),
        ({"kp": 1.0, "kd": [1.0, -2.0]}, "controller.kd[1]: must be >= 0, got -2.0"),
        (
            {"kp": [1.0], "kd": 1.0},
            "controller.kp: expected [v, omega] (two numbers) or one number, got [1.0]",
        ),
        (
            {"kp": 1.0, "kd": "1"},
            "controller.kd: expected [v, omega] (two numbers) or one number, got '1'",
        ),
    ],
)
def test_gains_validation(kwargs, message):
    assert _message(Gains, **kwargs) == message


def test_gains_from_bandwidth_closed_form():
    # kp = m wn^2, kd = 2 zeta wn m per channel, with distinct values on each channel so a
    # swapped channel or factor shows. Products of three floats: exact to 2 roundings.
    g = Gains.from_bandwidth((9.0, 5.0), wn=(2.0, 3.0), zeta=(0.5, 0.25))
    assert g.kp == pytest.approx((9.0 * 4.0, 5.0 * 9.0), rel=4e-16)
    assert g.kd == pytest.approx((2 * 0.5 * 2.0 * 9.0, 2 * 0.25 * 3.0 * 5.0), rel=4e-16)
    # the default damping is critical (zeta = 1), a scalar wn applies to both channels
    g = Gains.from_bandwidth((9.0, 5.0), wn=2.0)
    assert g.kp == (36.0, 20.0) and g.kd == (36.0, 20.0)
    assert g.damping_ratio((9.0, 5.0)) == pytest.approx((1.0, 1.0), rel=1e-15)


def test_gains_from_bandwidth_validation():
    assert (
        _message(Gains.from_bandwidth, (9.0, 5.0), wn=(1.0, 0.0)) == "wn[1]: must be > 0, got 0.0"
    )
    assert (
        _message(Gains.from_bandwidth, (9.0, 5.0), wn=1.0, zeta=(1.0, -1.0))
        == "zeta[1]: must be > 0, got -1.0"
    )


def test_damping_ratio_closed_form_and_no_stiffness():
    g = Gains(kp=(4.0, 0.0), kd=(2.0, 3.0))
    zv, zw = g.damping_ratio((1.0, 2.0))
    assert zv == 2.0 / (2.0 * math.sqrt(4.0 * 1.0))  # 0.5, exact in binary
    assert zw == math.inf  # kp = 0: no spring, the ratio is unbounded
    # the inertia scales as 1 / sqrt(m): four times the mass halves the damping ratio
    assert g.damping_ratio((4.0, 2.0))[0] == 0.25
    # a stiffness below 1 is still a spring: kd / (2 sqrt(kp m)) = 1 / (2 sqrt(0.25)) = 1
    assert Gains(kp=0.25, kd=1.0).damping_ratio((1.0, 1.0)) == (1.0, 1.0)


# --- ObserverParams ---------------------------------------------------------------------------


def test_observer_params_defaults_and_normalization():
    ob = ObserverParams()
    assert (ob.kind, ob.gamma, ob.mu, ob.nu, ob.eso_bandwidth) == (
        "dob",
        (8.0, 8.0),
        None,
        None,
        (40.0, 40.0),
    )
    ob = ObserverParams(kind="eso", gamma=3, mu=[1, 2], nu=0.5, eso_bandwidth=[10, 20])
    assert ob.gamma == (3.0, 3.0) and ob.mu == (1.0, 2.0) and ob.nu == (0.5, 0.5)
    assert ob.eso_bandwidth == (10.0, 20.0)
    assert type(ob.mu) is tuple and type(ob.eso_bandwidth) is tuple
    for kind in OBSERVER_KINDS:
        assert ObserverParams(kind=kind).kind == kind


@pytest.mark.parametrize(
    "kwargs, message",
    [
        (
            {"kind": "kalman"},
            f"observer.kind: 'kalman' is not one of 'dob', 'none', 'tde', 'eso' or {PLUGIN}",
        ),
        (
            {"kind": "pkg.mod"},  # a module without a class is not a plug-in
            f"observer.kind: 'pkg.mod' is not one of 'dob', 'none', 'tde', 'eso' or {PLUGIN}",
        ),
        ({"kind": 3}, f"observer.kind: 3 is not one of 'dob', 'none', 'tde', 'eso' or {PLUGIN}"),
        ({"gamma": (8.0, 0.0)}, "observer.gamma[1]: must be > 0, got 0.0"),
        ({"eso_bandwidth": -1.0}, "observer.eso_bandwidth[0]: must be > 0, got -1.0"),
        ({"mu": (1.0, 0.0)}, "observer.mu[1]: must be > 0, got 0.0"),
        ({"nu": "x"}, "observer.nu: expected [v, omega] (two numbers) or one number, got 'x'"),
        ({"nu": (0.0, 1.0)}, "observer.nu[0]: must be > 0, got 0.0"),
    ],
)
def test_observer_params_validation(kwargs, message):
    assert _message(ObserverParams, **kwargs) == message


# --- TrackingParams ---------------------------------------------------------------------------


def test_tracking_params_normalization():
    tp = TrackingParams(rho=[1, 2, 3], law="kanayama")
    assert tp.rho == (1.0, 2.0, 3.0) and type(tp.rho) is tuple and tp.law == "kanayama"
    assert all(type(x) is float for x in tp.rho)
    assert TrackingParams() == TrackingParams(rho=(1.0, 1.0, 1.0), law="paper")
    assert set(TRACKING_LAWS) == {"paper", "kanayama"}


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"law": "pid"}, f"controller.law: 'pid' is not one of 'paper', 'kanayama' or {PLUGIN}"),
        ({"law": None}, f"controller.law: None is not one of 'paper', 'kanayama' or {PLUGIN}"),
        (
            {"rho": (1.0, 1.0)},
            "controller.rho: expected three numbers [rho1, rho2, rho3], got (1.0, 1.0)",
        ),
        (
            {"rho": (1.0, 1.0, 1.0, 1.0)},
            "controller.rho: expected three numbers [rho1, rho2, rho3], got (1.0, 1.0, 1.0, 1.0)",
        ),
        ({"rho": 1.0}, "controller.rho: expected three numbers [rho1, rho2, rho3], got 1.0"),
        ({"rho": (1.0, 1.0, 0.0)}, "controller.rho[2]: must be > 0, got 0.0"),
        ({"rho": (-1.0, 1.0, 1.0)}, "controller.rho[0]: must be > 0, got -1.0"),
    ],
)
def test_tracking_params_validation(kwargs, message):
    assert _message(TrackingParams, **kwargs) == message


# --- plug-in kinds and their params tables ----------------------------------------------------


def test_plugin_kinds_are_accepted_with_a_frozen_params_table():
    ob = ObserverParams(kind="pkg.mod:MyObserver", params={"z": 1, "a": [1.0, 2.0], "t": "k"})
    # frozen: lists -> tuples, the table -> (key, value) pairs sorted by key; hashable
    assert ob.kind == "pkg.mod:MyObserver"
    assert ob.params == (("a", (1.0, 2.0)), ("t", "k"), ("z", 1))
    assert hash(ob) == hash(
        ObserverParams(kind="pkg.mod:MyObserver", params={"a": [1.0, 2.0], "z": 1, "t": "k"})
    )
    # an already frozen table is kept as it is
    assert ObserverParams(kind="a.b:C", params=(("x", 1),)).params == (("x", 1),)
    law = TrackingParams(law="a.b:Law", params={"k": 0.5})
    assert (law.law, law.params) == ("a.b:Law", (("k", 0.5),))
    ctrl = ControllerParams(kind="a.b.c:Ctrl", params={"gain": 3})
    assert (ctrl.kind, ctrl.params, ctrl.anti_windup) == ("a.b.c:Ctrl", (("gain", 3),), "none")
    assert ControllerParams() == ControllerParams(kind="paper", params=(), anti_windup="none")
    # an empty table is no table: a built-in takes it
    assert ObserverParams(kind="dob", params={}).params == ()


@pytest.mark.parametrize(
    "make, message",
    [
        (
            lambda: ObserverParams(kind="dob", params={"a": 1}),
            "observer.params: the built-in 'dob' takes no params table (its settings are fields of "
            "its own; params are for plug-ins)",
        ),
        (
            lambda: TrackingParams(law="paper", params={"a": 1}),
            "controller.params: the built-in 'paper' takes no params table (its settings are "
            "fields of its own; params are for plug-ins)",
        ),
        (
            lambda: ControllerParams(kind="paper", params={"a": 1}),
            "controller.params: the built-in 'paper' takes no params table (its settings are "
            "fields of its own; params are for plug-ins)",
        ),
        (
            lambda: ObserverParams(kind="a.b:C", params=[1, 2]),
            "observer.params: expected a table of parameters, got [1, 2]",
        ),
        (
            lambda: ObserverParams(kind="a.b:C", params=((1, 2),)),  # keys are strings
            "observer.params: expected a table of parameters, got ((1, 2),)",
        ),
        (
            lambda: ObserverParams(kind="a.b:C", params=(("a", 1, 2),)),  # pairs
            "observer.params: expected a table of parameters, got (('a', 1, 2),)",
        ),
        (
            lambda: ObserverParams(kind="a.b:C", params=("ab",)),
            "observer.params: expected a table of parameters, got ('ab',)",
        ),
        (
            lambda: ControllerParams(kind="x"),
            "controller.kind: 'x' is not one of 'paper', 'lqr', 'smc', 'adrc', 'mpc', "
            f"'policy' or {PLUGIN}",
        ),
        (
            lambda: ControllerParams(anti_windup="clamp"),
            "controller.anti_windup: 'clamp' is not one of 'none'",
        ),
    ],
)
def test_plugin_params_validation(make, message):
    # a prefix: the list of anti-windup choices grows with the controller (params.ANTI_WINDUP)
    assert _message(make).startswith(message)


# --- the saturation-aware controller's settings -----------------------------------------------


def test_anti_windup_and_allocation_choices():
    for aw in ("conditional", "back-calculation"):
        for alloc in ("scale", "per-wheel"):
            c = ControllerParams(anti_windup=aw, allocation=alloc)
            assert (c.anti_windup, c.allocation) == (aw, alloc)
    assert ControllerParams().allocation == "scale"  # the default, also with "none"
    assert (
        _message(ControllerParams, anti_windup="conditional", allocation="wheel")
        == "controller.allocation: 'wheel' is not one of 'scale', 'per-wheel'"
    )
    # with "none" the actuator clips each wheel: an allocation would be a setting with no effect
    assert (
        _message(ControllerParams, allocation="per-wheel")
        == "controller.allocation: only with anti_windup = 'conditional' or 'back-calculation' "
        "(with 'none' the actuator clips each wheel), got 'per-wheel'"
    )


def test_anti_windup_needs_a_built_in_observer():
    aware = ControllerParams(anti_windup="back-calculation")
    for kind in OBSERVER_KINDS:
        check_anti_windup(aware, kind)  # every built-in observer has its aware variant
    check_anti_windup(ControllerParams(), "pkg.obs:Obs")  # "none" takes any observer
    check_anti_windup(aware, None)  # not a plug-in name: left to ObserverParams to reject
    assert (
        _message(check_anti_windup, aware, "pkg.obs:Obs")
        == "controller.anti_windup: 'back-calculation' has no variant for the plug-in observer "
        "'pkg.obs:Obs'; use anti_windup = 'none' or a built-in observer ('dob', 'none', "
        "'tde', 'eso')"
    )


def test_plugin_params_refuse_values_toml_cannot_write_back():
    import datetime

    when = datetime.date(2020, 1, 1)  # TOML reads dates, but a dumped scenario cannot hold them
    assert (
        _message(ObserverParams, kind="a.b:C", params={"when": when})
        == "observer.params.when: expected a number, string, bool or list, got date"
    )


def test_gains_from_bandwidth_needs_both_channel_inertias():
    # one inertia for two channels: the gains come out one short, refused by name (a
    # ConfigError, not zip's bare ValueError)
    assert _message(Gains.from_bandwidth, (9.0,), wn=1.0).startswith(
        "controller.kp: expected [v, omega] (two numbers) or one number, got (9.0,)"
    )

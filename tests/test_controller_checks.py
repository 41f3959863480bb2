"""What the loop holds a controller to (wmr.control.checks): its name in messages, its
signals, its torques, and the one error that ends a run when it raises or misbehaves (docs/design.md
"Architecture and seams": completed, diverged, or a one-line PluginError naming the plug-in and the
step)."""

from __future__ import annotations

import math
import re
from fractions import Fraction

import numpy as np
import pytest

from wmr import api
from wmr.control.checks import checked_torques, controller_error, is_builtin, label, signals_of
from wmr.control.paper_controller import PaperController, make_controller
from wmr.errors import ConfigError, DivergedError, PluginError, WmrError
from wmr.plants import nominal_robot
from wmr.scenario import presets


class Named(api.Controller):
    name = "named"

    def compute(self, m):
        return 0.0, 0.0


class Unnamed(api.Controller):
    def compute(self, m):
        return 0.0, 0.0


@pytest.fixture(scope="module")
def paper():
    sc = presets.get("paper-velocity").with_duration(0.01)
    return make_controller(sc, nominal_robot())


def test_label_is_the_quoted_name_or_the_class_name():
    assert label(Named()) == "'named'"
    assert label(Unnamed()) == "'Unnamed'"  # name "" falls back to the class

    class Duck:  # no name attribute at all
        pass

    assert label(Duck()) == "'Duck'"


def test_only_the_paper_controller_itself_is_builtin(paper):
    assert is_builtin(paper)

    class Sub(PaperController):
        pass

    sub = Sub.__new__(Sub)  # a subclass is a plug-in: its torques are checked
    assert not is_builtin(sub)
    assert not is_builtin(Named()) and not is_builtin(None)


# --- controller_error: one error per kind of failure --------------------------------------------


def test_a_plugin_error_gets_the_step_once():
    err = controller_error(Named(), 12, 0.002, PluginError("observer: 'x' raised KeyError: 'a'"))
    assert str(err) == "observer: 'x' raised KeyError: 'a' at step 12 (t = 0.024 s)"
    # one that names its step already (raised by an inner seam) is passed on as it is
    inner = PluginError("law: 'y' raised at step 3 (t = 0.003 s)")
    assert controller_error(Named(), 12, 0.002, inner) is inner
    assert controller_error(object(), 1, 0.001, inner) is inner


def test_a_wmr_error_from_a_plugin_becomes_a_plugin_error_naming_it(paper):
    exc = ConfigError("gains.kp: expected a number")
    err = controller_error(Named(), 5, 1e-3, exc)
    assert type(err) is PluginError
    assert str(err) == "controller: 'named' at step 5 (t = 0.005 s): gains.kp: expected a number"
    # the built-in controller's own WmrError passes as it is (a DivergedError included)
    assert controller_error(paper, 5, 1e-3, exc) is exc
    div = DivergedError(0.005, 5, "overflow")
    assert controller_error(paper, 5, 1e-3, div) is div


@pytest.mark.parametrize(
    "exc", [OverflowError("math range error"), ValueError("math domain error"), ZeroDivisionError()]
)
def test_bad_arithmetic_in_the_builtin_controller_is_divergence_at_that_step(paper, exc):
    err = controller_error(paper, 7, 2e-3, exc)
    assert type(err) is DivergedError
    assert (err.time, err.step) == (7 * 2e-3, 7)
    assert err.cause == f"{type(exc).__name__} in the controller: {exc}"
    assert err.trace is None  # the loop attaches the partial trace


def test_any_other_exception_of_the_builtin_controller_is_a_bug_and_propagates(paper):
    for exc in (KeyError("a"), TypeError("t"), RuntimeError("r")):
        assert controller_error(paper, 2, 1e-3, exc) is exc


@pytest.mark.parametrize("exc", [KeyError("a"), OverflowError("big"), RuntimeError("r")])
def test_any_exception_of_a_plugin_is_a_plugin_error_naming_it_the_type_and_the_step(exc):
    err = controller_error(Unnamed(), 250, 4e-4, exc)
    assert type(err) is PluginError
    assert (
        str(err)
        == f"controller: 'Unnamed' raised {type(exc).__name__} at step 250 (t = 0.1 s): {exc}"
    )


def test_the_time_in_messages_has_six_significant_digits():
    err = controller_error(Named(), 3, 1 / 3, RuntimeError("x"))
    assert "(t = 1 s)" in str(err)  # 3 x 1/3 = 1 to the float's rounding
    err = controller_error(Named(), 1, 1.23456789, RuntimeError("x"))
    assert "(t = 1.23457 s)" in str(err)


# --- signals_of ---------------------------------------------------------------------------------


def test_signals_of_no_controller_or_one_without_signals_is_empty():
    assert signals_of(None, "'x'") == ()
    assert signals_of(Named(), "'named'") == ()

    class Duck:
        def compute(self, m):
            return 0.0, 0.0

    assert signals_of(Duck(), "'Duck'") == ()


def test_signals_of_returns_the_names_as_a_tuple():
    class Lists(api.Controller):
        signals = ["a", "b"]

        def compute(self, m):
            return 0.0, 0.0

    got = signals_of(Lists(), "'Lists'")
    assert got == ("a", "b") and type(got) is tuple


@pytest.mark.parametrize("signals", ["ab", ("a", ""), ("a", 3), {"a"}, 5, None])
def test_signals_must_be_a_tuple_of_names(signals):
    class Bad(api.Controller):
        def compute(self, m):
            return 0.0, 0.0

    Bad.signals = signals
    with pytest.raises(
        PluginError,
        match=re.escape(f"controller: 'B'.signals must be a tuple of signal names, got {signals!r}")
        + "$",
    ):
        signals_of(Bad(), "'B'")


@pytest.mark.parametrize("missing", ["bind", "record", "both"])
def test_signals_need_a_bind_and_a_record(missing):
    class Duck:
        signals = ("a",)

        def compute(self, m):
            return 0.0, 0.0

    if missing == "record":
        Duck.bind = lambda self, arrays: None
    if missing == "bind":
        Duck.record = lambda self, j: None
    with pytest.raises(
        PluginError,
        match=r"^controller: 'D' declares signals but has no bind\(\) and record\(\) "
        r"\(subclass wmr.api.Controller\)$",
    ):
        signals_of(Duck(), "'D'")
    # an attribute of that name that is not callable does not do either
    Duck.bind = Duck.record = 3
    with pytest.raises(PluginError, match="declares signals"):
        signals_of(Duck(), "'D'")
    Duck.bind = lambda self, arrays: None
    Duck.record = lambda self, j: None
    assert signals_of(Duck(), "'D'") == ("a",)


# --- checked_torques ----------------------------------------------------------------------------


@pytest.mark.parametrize(
    "tau,expected",
    [
        ((1, -2), (1.0, -2.0)),
        ([0.5, 0.25], (0.5, 0.25)),
        ((np.float32(0.5), np.int64(3)), (0.5, 3.0)),
        ((Fraction(1, 4), 2.0), (0.25, 2.0)),
        (np.array([1.5, -1.5]), (1.5, -1.5)),
    ],
)
def test_checked_torques_are_two_python_floats(tau, expected):
    got = checked_torques(tau, "'c'", 0, 1e-3)
    assert got == expected
    assert all(type(x) is float for x in got)


@pytest.mark.parametrize(
    "tau",
    [
        None,
        1.0,
        (1.0,),
        (1.0, 2.0, 3.0),
        "ab",
        ("1", 2.0),
        (1.0, "2"),
        (True, 0.0),
        (0.0, False),
        (1j, 0.0),
        (0.0, None),
    ],
)
def test_checked_torques_refuse_anything_but_two_real_numbers(tau):
    with pytest.raises(PluginError) as info:
        checked_torques(tau, "'c'", 4, 0.5)
    assert str(info.value) == (
        f"controller: 'c' returned {tau!r} at step 4 (t = 2 s); expected two numbers "
        f"(tau_r, tau_l) [N m]"
    )
    assert info.value.__cause__ is None and info.value.__suppress_context__


@pytest.mark.parametrize(
    "tau", [(math.nan, 0.0), (0.0, math.nan), (math.inf, 0.0), (0.0, -math.inf)]
)
def test_checked_torques_refuse_non_finite_ones(tau):
    with pytest.raises(PluginError) as info:
        checked_torques(tau, "'c'", 9, 0.25)
    assert str(info.value) == (
        f"controller: 'c' returned a non-finite torque ({tau[0]!r}, {tau[1]!r}) at step 9 "
        f"(t = 2.25 s)"
    )


def test_checked_torques_largest_finite_floats_pass():
    big = np.finfo(float).max
    assert checked_torques((big, -big), "'c'", 0, 1e-3) == (big, -big)


def test_the_errors_are_wmr_errors():
    assert issubclass(PluginError, WmrError) and issubclass(DivergedError, WmrError)

"""The plug-in plumbing of wmr.api and wmr.control.plugins: per-channel params, freezing TOML data,
recognizing plug-in specs, the registries' error messages, and the Observer base class."""

from __future__ import annotations

import dataclasses
import math

import pytest

from wmr.api import MEASUREMENT_FIELDS, Measurement, Observer
from wmr.control.plugins import Registry, channel_params, freeze, is_plugin, thaw
from wmr.errors import ConfigError
from wmr.scenario.params import PAPER_ROBOT

# --- channel_params ---------------------------------------------------------------------------


def test_channel_params_splits_two_element_lists_only():
    """A two-element list or tuple is [v, omega]; anything else (scalars, strings, longer or
    shorter lists, a two-character string) is the same for both channels."""
    params = {
        "gain": [1.5, 2.5],
        "pair": (3, 4),
        "three": [1.0, 2.0, 3.0],
        "one": [7.0],
        "scalar": 5.0,
        "word": "ab",  # a str of length 2 is not a [v, omega] pair
        "flag": True,
    }
    shared = {"three": [1.0, 2.0, 3.0], "one": [7.0], "scalar": 5.0, "word": "ab", "flag": True}
    assert channel_params(params, 0) == {"gain": 1.5, "pair": 3, **shared}
    assert channel_params(params, 1) == {"gain": 2.5, "pair": 4, **shared}
    assert channel_params({}, 1) == {}
    assert list(channel_params(params, 0)) == list(params)  # keys kept, in order


# --- freeze / thaw ----------------------------------------------------------------------------


def test_freeze_makes_hashable_sorted_data():
    table = {"b": [1, [2, 3]], "a": {"y": 1.5, "x": "s"}, "c": 4.0}
    frozen = freeze(table)
    assert frozen == (("a", (("x", "s"), ("y", 1.5))), ("b", (1, (2, 3))), ("c", 4.0))
    hash(frozen)  # usable in a frozen dataclass's hash
    # the order of keys in the table does not matter (sorted), key types become str
    assert freeze({"c": 4.0, "a": {"x": "s", "y": 1.5}, "b": (1, (2, 3))}) == frozen
    assert freeze({1: 2}) == (("1", 2),)
    # scalars and empty containers
    # lists inside tuples are frozen too (a tuple is not taken as already frozen)
    assert freeze((1, [2, {"a": [3]}])) == (1, (2, (("a", (3,)),)))
    assert freeze(3.5) == 3.5 and freeze("x") == "x" and freeze([]) == () and freeze({}) == ()


@pytest.mark.parametrize(
    "params",
    [
        {},
        {"gain": 2.0},
        {"b": 1.0, "a": -3, "c": 0.5},
        {"wo": (40.0, 25.0), "k": 1e-3},
    ],
)
def test_thaw_inverts_freeze_for_a_params_table(params):
    """A plug-in's params (a flat table of numbers and lists) survive freeze then thaw, as
    tuples where they were lists; freezing again gives the same frozen value."""
    back = thaw(freeze(params))
    assert back == params
    assert freeze(back) == freeze(params)
    assert thaw(freeze({"wo": [40.0, 25.0]})) == {"wo": (40.0, 25.0)}


# --- is_plugin --------------------------------------------------------------------------------


class _Spelled:
    def __init__(self, text):
        self.text = text

    def __str__(self):
        return self.text

    __repr__ = __str__


@pytest.mark.parametrize(
    "spec, ok",
    [
        ("mod:Cls", True),
        ("package.module:ClassName", True),
        ("a.b.c:Outer.Inner", True),
        ("_private:_Cls", True),
        ("m1:C2", True),
        ("dob", False),  # a built-in name, not a plug-in
        ("module", False),
        ("module:", False),
        (":Cls", False),
        ("mod:Cls:Other", False),
        ("mod::Cls", False),
        ("1mod:Cls", False),
        ("mod:1Cls", False),
        ("mod.:Cls", False),
        (".mod:Cls", False),
        ("mod:Cls.", False),
        ("my-mod:Cls", False),
        ("mod:Cls ", False),
        (" mod:Cls", False),
        ("mod:Cls\n", False),  # a trailing newline ("$" would match before it)
        ("path/mod:Cls", False),
        ("", False),
        (None, False),
        (3, False),
        (["mod:Cls"], False),
        (_Spelled("mod:Cls"), False),  # only a str is a spec, not what prints as one
    ],
)
def test_is_plugin(spec, ok):
    assert is_plugin(spec) is ok


# --- Registry ---------------------------------------------------------------------------------


def _registry():
    reg = Registry("observer.kind", {"reset": 1, "estimate": 1, "update": 2})
    reg.register("dob", dict)
    reg.register("none", dict)
    return reg


def test_registry_check_spec_accepts_builtins_and_plugin_paths():
    reg = _registry()
    assert reg.names == ("dob", "none")
    for spec in ("dob", "none", "my.module:Observer"):
        assert reg.check_spec(spec) == spec


@pytest.mark.parametrize("spec", ["DOB", "eso", "dob ", "module", "", 3, None])
def test_registry_check_spec_names_the_field_and_the_choices(spec):
    with pytest.raises(ConfigError) as err:
        _registry().check_spec(spec)
    assert str(err.value) == (
        f"observer.kind: {spec!r} is not one of 'dob', 'none' or 'package.module:ClassName'"
    )


def test_registry_refuses_a_name_registered_twice_and_registers_by_decorator():
    reg = _registry()
    with pytest.raises(ValueError, match=r"^observer.kind: 'dob' is registered twice$"):
        reg.register("dob", list)

    @reg.register("tde")
    def make(**kwargs):
        return ("tde", kwargs)

    assert reg.names == ("dob", "none", "tde")
    assert reg.build("tde", {"m": 2.0}) == ("tde", {"m": 2.0})  # the decorator returns make
    assert make(a=1) == ("tde", {"a": 1})


def test_builtin_registries_messages():
    """The real seams' messages list their built-ins, as a user sees them."""
    from wmr.control.laws import LAWS
    from wmr.control.observers import OBSERVERS

    with pytest.raises(ConfigError) as err:
        OBSERVERS.check_spec("kalman")
    assert str(err.value) == (
        "observer.kind: 'kalman' is not one of 'dob', 'none', 'tde', 'eso' or "
        "'package.module:ClassName'"
    )
    with pytest.raises(ConfigError) as err:
        LAWS.check_spec("pid")
    assert str(err.value) == (
        "controller.law: 'pid' is not one of 'paper', 'kanayama' or 'package.module:ClassName'"
    )


# --- wmr.api base classes ---------------------------------------------------------------------


def test_observer_base_validates_m_and_dt():
    class Zero(Observer):
        def reset(self, de0):
            pass

        def estimate(self, de):
            return 0.0

        def update(self, tau, de):
            pass

    obs = Zero(m=2.5, dt=0.004)
    assert (obs.m, obs.dt) == (2.5, 0.004)
    for m, dt, field in (
        (0.0, 1e-3, "observer.m"),
        (-1.0, 1e-3, "observer.m"),
        (math.nan, 1e-3, "observer.m"),
        (1.0, 0.0, "control_dt"),
        (1.0, -1e-3, "control_dt"),
    ):
        with pytest.raises(ConfigError, match=rf"^{field}: "):
            Zero(m=m, dt=dt)


def test_measurement_starts_unset():
    """A new Measurement: every field NaN but step 0, no torque applied yet, and the run's
    constants; as_dict lists every field in documentation order."""
    m = Measurement(dt=0.002, robot=PAPER_ROBOT, mode="velocity")
    d = m.as_dict()
    assert tuple(d) == MEASUREMENT_FIELDS
    fixed = {
        "step": 0,
        "tau_r_applied": 0.0,
        "tau_l_applied": 0.0,
        "dt": 0.002,
        "robot": PAPER_ROBOT,
        "mode": "velocity",
        "actuator": None,
    }
    for name, value in d.items():
        if name in fixed:
            assert value == fixed[name], name
        else:
            assert math.isnan(value), name
    with pytest.raises(AttributeError):
        m.not_a_field = 1.0  # __slots__: a typo in a controller fails loudly


def test_measurement_carries_its_actuator_and_shows_its_first_fields():
    from wmr.actuators import ActuatorSpec

    act = ActuatorSpec(torque_limit=2.0).build()
    m = Measurement(dt=0.002, robot=PAPER_ROBOT, mode="trajectory", actuator=act)
    assert m.actuator is act and m.actuator.torque_range() == (-2.0, 2.0)
    m.v = 0.5
    assert repr(m) == (
        "Measurement(t=nan, step=0, v=0.5, omega=nan, x=nan, y=nan, theta=nan, "
        "wheel_speed_r=nan, wheel_speed_l=nan, ...)"
    )


def test_controller_defaults_bind_signals_and_name_the_class():
    """The base Controller's metadata names the controller (its name, else its class), and
    the views its bind keeps write through to the run's trace: a subclass whose record
    writes its signals through them finds them in the trace at the loop's record index."""
    import numpy as np

    from wmr import loop
    from wmr.api import Controller
    from wmr.scenario import presets

    class Mine(Controller):
        signals = ("a", "b")

        def compute(self, m):
            self.m = m
            return 0.0, 0.0

        def record(self, j):
            a, b = self.signal_arrays  # the base bind's views, in the order of signals
            a[j] = float(self.m.step)
            b[j] = self.m.t

    c = Mine()
    assert c.metadata() == {"name": "Mine"}
    c.name = "tuned"
    assert c.metadata() == {"name": "tuned"}
    sc = presets.get("tuned-velocity").with_duration(0.02)  # 20 control steps, every 2nd kept
    sc = dataclasses.replace(sc, record_every=2)
    tr = loop.run(sc, "ideal", controller=c)
    assert len(tr) == sc.steps // 2 + 1  # record index j holds step 2 j
    assert np.array_equal(tr["a"], 2.0 * np.arange(len(tr)))  # exact: small integers
    assert np.array_equal(tr["b"], tr["t"])  # the same float the loop records as t
    assert tr.meta["controller"] == {"name": "tuned"}


def test_observer_default_step_is_update_then_estimate():
    calls = []

    class Logged(Observer):
        def reset(self, de0):
            pass

        def estimate(self, de):
            calls.append(("estimate", de))
            return 10.0 * de

        def update(self, tau, de):
            calls.append(("update", tau, de))

    assert Logged(1.0, 0.1).step(2.0, 3.0, 4.0) == 40.0
    assert calls == [("update", 2.0, 3.0), ("estimate", 4.0)]

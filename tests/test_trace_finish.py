"""From the loop's arrays to the trace (wmr.trace.finish): the derived signals (the clipped
torques, the reference, the velocity error and its integral, delta), the metadata, and the
finite partial trace of a diverged run. Checked through runs of probe controllers and plants
on the ideal plant, whose motion under held torques without disturbance is a closed form."""

from __future__ import annotations

import json
import math
import re

import numpy as np
import pytest

from wmr import api, loop
from wmr.actuators import ActuatorSpec
from wmr.errors import DivergedError, PluginError
from wmr.plants import nominal_robot
from wmr.plants.ideal import IdealPlant
from wmr.scenario import InitialState, Scenario
from wmr.scenario import disturbances as D
from wmr.scenario.params import Gains, ObserverParams
from wmr.scenario.references import CircleReference, VelocityReference
from wmr.trace.finish import REFERENCE_SIGNALS

ROBOT = nominal_robot()
UNLIMITED = ActuatorSpec(torque_limit=math.inf)


def _scenario(steps=10, record_every=1, **kw) -> Scenario:
    kw.setdefault("reference", VelocityReference(v=2.0, omega=-1.0, v_rate=0.5, omega_rate=0.75))
    kw.setdefault("actuator", UNLIMITED)
    return Scenario(
        name="finish",
        mode=kw.pop("mode", "velocity"),
        duration=steps * 1e-3,
        record_every=record_every,
        gains=Gains(kp=1.0, kd=1.0),
        observer=ObserverParams(kind="none"),
        **kw,
    )


class Held(api.Controller):
    name = "held"

    def __init__(self, tau=(0.0, 0.0)):
        self.tau = tau

    def compute(self, m):
        return self.tau(m.step) if callable(self.tau) else self.tau


class Recording(Held):
    """Records ``values[name](step)`` into each of its signals."""

    def __init__(self, values, tau=(0.0, 0.0)):
        super().__init__(tau)
        self.values = values
        self.signals = tuple(values)

    def bind(self, arrays):
        self.arrays = arrays

    def compute(self, m):
        self.k = m.step
        return super().compute(m)

    def record(self, j):
        for name, f in self.values.items():
            self.arrays[name][j] = f(self.k)


def test_the_reference_and_velocity_error_of_a_controller_that_records_none():
    """Zero torque, no disturbance: v, omega stay at their start (v0 = 0.5, w0 = 0.2); with
    v_d = 2 + 0.5 t, omega_d = -1 + 0.75 t the error is linear in t and its trapezoidal
    integral over the record grid (every 2nd step, 2 ms) is exact: e = (v0 - v) t - rate t^2/2.
    Rounding of ~10 sums of <= 1e-2: 1e-15."""
    sc = _scenario(steps=20, record_every=2, initial=InitialState(v=0.5, omega=0.2))
    tr = loop.run(sc, "ideal", Held())
    t = np.arange(11) * 2e-3
    assert np.array_equal(tr["t"], t)
    assert set(REFERENCE_SIGNALS) <= set(tr.names)
    np.testing.assert_allclose(tr["v_ref"], 2.0 + 0.5 * t, rtol=0, atol=1e-15)
    np.testing.assert_allclose(tr["omega_ref"], -1.0 + 0.75 * t, rtol=0, atol=1e-15)
    np.testing.assert_allclose(tr["de_v"], 0.5 - (2.0 + 0.5 * t), rtol=0, atol=1e-15)
    np.testing.assert_allclose(tr["de_w"], 0.2 - (-1.0 + 0.75 * t), rtol=0, atol=1e-15)
    np.testing.assert_allclose(tr["e_v"], -1.5 * t - 0.25 * t**2, rtol=0, atol=1e-15)
    np.testing.assert_allclose(tr["e_w"], 1.2 * t - 0.375 * t**2, rtol=0, atol=1e-15)
    assert tr["e_v"][0] == 0.0 and tr["e_w"][0] == 0.0


def test_what_a_controller_records_itself_is_kept():
    values = {name: (lambda k, i=i: 100.0 * i + k) for i, name in enumerate(REFERENCE_SIGNALS)}
    tr = loop.run(_scenario(steps=4), "ideal", Recording(values))
    for i, name in enumerate(REFERENCE_SIGNALS):
        assert list(tr[name]) == [100.0 * i + k for k in range(5)], name


def test_no_velocity_reference_is_derived_in_trajectory_mode():
    sc = _scenario(steps=3, mode="trajectory", reference=CircleReference())
    tr = loop.run(sc, "ideal", Held())
    assert not set(REFERENCE_SIGNALS) & set(tr.names)
    assert "delta_v" not in tr


def test_delta_is_the_disturbance_plus_the_inertia_times_the_commanded_rate():
    """A controller recording its velocity command's rates gets delta = d + m v_d' per
    channel (constant disturbances of different sizes, rates that change per step)."""
    sc = _scenario(
        steps=5,
        disturbances=(
            D.Constant(channel="v", amplitude=0.3),
            D.Constant(channel="omega", amplitude=-0.7),
        ),
    )
    rates = {"v_ref_rate": lambda k: 0.1 * k, "omega_ref_rate": lambda k: 2.0 - k}
    tr = loop.run(sc, "ideal", Recording(rates))
    k = np.arange(6)
    # one product and one sum per sample: rounding 2 ulp; rtol 1e-15 (~5 ulp)
    np.testing.assert_allclose(tr["delta_v"], 0.3 + ROBOT.m_v * 0.1 * k, rtol=1e-15, atol=0)
    np.testing.assert_allclose(tr["delta_w"], -0.7 + ROBOT.m_w * (2.0 - k), rtol=1e-15, atol=0)
    # one rate only is no velocity loop to take delta of
    for one in ("v_ref_rate", "omega_ref_rate"):
        tr = loop.run(sc, "ideal", Recording({one: rates[one]}))
        assert "delta_v" not in tr and "delta_w" not in tr


def test_the_torque_sources_applied_torques_are_the_clipped_commands():
    cmds = [(2.0, -2.0), (-0.7, 0.7), (0.3, -0.29), (0.0, 0.0)]
    sc = _scenario(steps=3, actuator=ActuatorSpec(torque_limit=0.5))
    tr = loop.run(sc, "ideal", Held(lambda k: cmds[k]))
    assert list(tr["tau_r_applied"]) == [0.5, -0.5, 0.3, 0.0]
    assert list(tr["tau_l_applied"]) == [-0.5, 0.5, -0.29, 0.0]
    assert list(tr["tau_r"]) == [c[0] for c in cmds]


def test_metadata_of_a_run():
    sc = _scenario(steps=6, record_every=3, actuator=ActuatorSpec(torque_limit=1.25))
    tr = loop.run(sc, "ideal", Held())
    meta = tr.meta
    assert meta == {
        "scenario": "finish",
        "mode": "velocity",
        "control_dt": 1e-3,
        "steps": 6,
        "record_every": 3,
        "m_v": ROBOT.m_v,
        "m_w": ROBOT.m_w,
        "r": ROBOT.r,
        "R": ROBOT.R,
        "d": ROBOT.d,
        "controller": {"name": "held"},
        "actuator": meta["actuator"],
        "torque_limit": [[-1.25, 1.25], [-1.25, 1.25]],
        "plant": "ideal",
    }
    assert meta["actuator"]["kind"] == "torque" and meta["actuator"]["torque_limit"] == 1.25
    json.dumps(meta, allow_nan=False)  # it goes into trace.npz


def test_an_unlimited_actuator_has_no_torque_limit_and_a_dc_motor_its_clamp_at_rest():
    assert "torque_limit" not in loop.run(_scenario(steps=1), "ideal", Held()).meta
    # at 5 V the stall torque c V = 0.3 x 5 = 1.5 N m is the clamp: at rest exactly it, at any
    # speed less on one side (the back EMF)
    dc = ActuatorSpec(kind="dc", torque_limit=1.5, supply_voltage=5.0)
    meta = loop.run(_scenario(steps=1, actuator=dc), "ideal", Held()).meta
    assert meta["torque_limit"] == [[-1.5, 1.5], [-1.5, 1.5]]


def test_the_controllers_metadata_is_stored_or_its_name():
    class Meta(Held):
        def metadata(self):
            return {"name": "m", "gain": [1, 2.5]}

    assert loop.run(_scenario(steps=1), "ideal", Meta()).meta["controller"] == {
        "name": "m",
        "gain": [1, 2.5],
    }

    class XDuckX:  # duck-typed, no metadata(): its name, unquoted
        def reset(self, m):
            pass

        def compute(self, m):
            return 0.0, 0.0

        def applied(self, tr, tl):
            pass

    assert loop.run(_scenario(steps=1), "ideal", XDuckX()).meta["controller"] == {"name": "XDuckX"}
    duck = XDuckX()
    duck.name = "it's"
    assert loop.run(_scenario(steps=1), "ideal", duck).meta["controller"] == {"name": "it's"}


@pytest.mark.parametrize(
    "meta,why",
    [
        ({"gain": math.nan}, "Out of range float values are not JSON compliant"),
        ({"f": object}, "Object of type type is not JSON serializable"),
    ],
)
def test_metadata_that_json_cannot_store_is_a_plugin_error(meta, why):
    class Bad(Held):
        name = "bad"

        def metadata(self):
            return meta

    with pytest.raises(PluginError) as info:
        loop.run(_scenario(steps=1), "ideal", Bad())
    assert str(info.value).startswith(
        "controller: 'bad'.metadata() must return a JSON-serializable dict of finite values: "
    )
    assert why in str(info.value)
    assert info.value.__cause__ is None and info.value.__suppress_context__


def test_metadata_that_raises_is_a_plugin_error():
    class Raises(Held):
        name = "raises"

        def metadata(self):
            raise KeyError("k")

    with pytest.raises(
        PluginError,
        match=re.escape(
            "controller: 'raises'.metadata() must return a JSON-serializable dict of finite "
            "values: 'k'"
        ),
    ):
        loop.run(_scenario(steps=1), "ideal", Raises())


# --- the partial trace of a diverged run --------------------------------------------------------


class Breaks(IdealPlant):
    """The ideal plant that diverges when stepped to step ``at``; it records the commanded
    right torque (``spy_raw``) and derives an infinite ``inf_derived``."""

    extra_signals = ("spy_raw", "inf_derived")

    def __init__(self, sc, at):
        super().__init__(ROBOT, sc.control_dt, sc.disturbances, actuator=sc.actuator)
        self.at = at
        self.finalized = []
        inner = self.step  # the torque or the DC step, whichever the loop would call

        def step(u_r, u_l):
            inner(u_r, u_l)
            if round(self.t / self.dt) == self.at:
                raise self.diverged("broke")

        self.step = step

    def bind(self, arrays):
        self.arrays = arrays

    def record(self, j, tau_r, tau_l):
        self.arrays["spy_raw"][j] = tau_r

    def finalize(self, arrays, n):
        self.finalized.append((n, len(arrays["t"])))
        arrays["inf_derived"][:n] = math.inf


def test_partial_trace_ends_at_the_last_good_sample_clips_and_names_what_it_dropped():
    sc = _scenario(steps=10, record_every=2, actuator=ActuatorSpec(torque_limit=0.5))
    plant = Breaks(sc, at=7)
    with pytest.raises(DivergedError) as info:
        loop.run(sc, plant, Held(lambda k: (0.1 * k, -0.1 * k)))
    err, tr = info.value, info.value.trace
    assert err.step == 7 and err.cause == "broke"
    # steps 0, 2, 4, 6 were recorded; the step from 6 failed
    assert np.array_equal(tr["t"], np.array([0, 2, 4, 6]) * 1e-3)
    # 1e-15: the torque is 0.1 k summed in floats (0.6000000000000001 at k = 6)
    assert list(tr["tau_r"]) == [0.0, 0.2, 0.4, pytest.approx(0.6, abs=1e-15)]
    assert list(tr["tau_r_applied"]) == [0.0, 0.2, 0.4, 0.5]  # derived: the clip
    assert list(tr["tau_l_applied"]) == [0.0, -0.2, -0.4, -0.5]
    assert list(tr["spy_raw"]) == list(tr["tau_r"])
    assert set(REFERENCE_SIGNALS) <= set(tr.names)  # derived from the kept samples
    assert "inf_derived" not in tr
    assert tr.meta["dropped_signals"] == ["inf_derived"]
    assert tr.meta["status"] == "diverged" and tr.meta["steps"] == 6
    assert tr.meta["controller"] == {"name": "held"}
    assert plant.finalized == [(4, 4)]  # finalized once, on the kept samples only
    assert all(np.all(np.isfinite(tr[k])) for k in tr.names)


def test_partial_trace_of_a_dc_motor_keeps_the_torques_applied_at_the_wheel_speeds():
    """The DC driver's clip depends on the wheel speed: the partial trace keeps the applied
    torques of each step (what applied() was told), not a clip at rest. Near the no-load speed
    (3.5 m/s: the wheels at ~67 rad/s) the driver has ~1.2 N m of its 1.5 N m clamp left."""
    dc = ActuatorSpec(kind="dc", torque_limit=1.5)
    sc = _scenario(steps=10, actuator=dc, initial=InitialState(v=3.5))
    told = []

    class Told(Held):
        def applied(self, tau_r, tau_l):
            told.append((tau_r, tau_l))

    with pytest.raises(DivergedError) as info:
        loop.run(sc, Breaks(sc, at=4), Told((1.4, -1.4)))
    tr = info.value.trace
    assert len(tr) == 4  # steps 0..3 recorded; the step from 3 failed before its applied()
    rows = [(tr["tau_r_applied"][k], tr["tau_l_applied"][k]) for k in range(4)]
    assert rows[:3] == told
    assert all(a_r < 1.3 and a_l == -1.4 for a_r, a_l in rows)  # the back EMF clips the right


def test_partial_trace_drops_trailing_samples_a_controller_recorded_non_finite():
    """The controller records NaN from step 3 on; the plant breaks at step 6: the trace ends
    at step 2, the last sample whose every value is finite."""

    class Good(IdealPlant):
        def __init__(self):
            super().__init__(ROBOT, 1e-3, actuator=UNLIMITED)

        def step(self, u_r, u_l):
            super().step(u_r, u_l)
            if round(self.t / self.dt) == 6:
                raise self.diverged("broke")

    rec = Recording({"sig": lambda k: math.nan if k >= 3 else float(k)})
    with pytest.raises(DivergedError) as info:
        loop.run(_scenario(steps=10), Good(), rec)
    tr = info.value.trace
    assert list(tr["sig"]) == [0.0, 1.0, 2.0]
    assert tr.meta["steps"] == 2 and "dropped_signals" not in tr.meta


@pytest.mark.parametrize("at", [1, None])
def test_no_partial_trace_when_no_sample_is_finite(at):
    """A controller that records NaN from the start: no good sample, no trace; also when the
    run fails in the poll after its last sample (every row written)."""

    class End(IdealPlant):
        def __init__(self):
            super().__init__(ROBOT, 1e-3, actuator=UNLIMITED)

        def step(self, u_r, u_l):
            super().step(u_r, u_l)
            if at is not None and round(self.t / self.dt) == at:
                raise self.diverged("broke")

        def poll(self):
            if at is None:
                raise self.diverged("broke at the end")

    rec = Recording({"sig": lambda k: math.nan})
    with pytest.raises(DivergedError, match="broke") as info:
        loop.run(_scenario(steps=3), End(), rec)
    assert info.value.trace is None

"""The user API's seams (issue 19, part 5): channel outputs, declared modes, one scenario
override, one result type, the trace's DataFrame and plot, one vocabulary of names."""

from __future__ import annotations

import math
import sys
import warnings
from dataclasses import replace

import numpy as np
import pytest

import wmr
from wmr import api, loop
from wmr import scenario as S
from wmr.actuators import ActuatorSpec
from wmr.batch import run as batch_run
from wmr.dynamics import channel_to_wheel, wheel_to_channel
from wmr.errors import ConfigError, PluginError
from wmr.scenario import presets
from wmr.sweep import keys as K
from wmr.trace import BASE_SIGNALS
from wmr.trace.result import RunResult, simulate, trace_metrics

VEL = presets.get("tuned-velocity").with_duration(0.3)
CIRCLE = presets.get("tuned-circle").with_duration(0.3)


class _PD:
    """A PD loop on the velocity error, in channel forces [N, N m]; ``applied`` records what it
    is given."""

    name = "pd"

    def __init__(self):
        self.seen = []

    def reset(self, m):
        self.seen = []

    def forces(self, m):
        return 40.0 * (m.v_ref - m.v), 6.0 * (m.omega_ref - m.omega)

    def applied(self, a, b):
        self.seen.append((a, b))


class ChannelPD(_PD, api.Controller):
    outputs = "channels"
    modes = ("velocity",)

    def compute(self, m):
        return self.forces(m)


class WheelPD(_PD, api.Controller):
    modes = ("velocity",)

    def compute(self, m):
        tau_v, tau_w = self.forces(m)
        return channel_to_wheel(tau_v, tau_w, m.robot.r, m.robot.R)


# --- 1. the channel-to-wheel map and channel outputs --------------------------------------------


def test_channel_to_wheel_is_public_and_inverts_eqs_12_13():
    assert wmr.channel_to_wheel is api.channel_to_wheel is channel_to_wheel
    assert wmr.wheel_to_channel is api.wheel_to_channel is wheel_to_channel
    r, R = 0.05, 0.2
    tau_r, tau_l = channel_to_wheel(3.0, 0.4, r, R)
    # (r/2)(tau_v +- tau_w / R) = 0.025 (3 +- 2): exact in binary to within one rounding
    assert (tau_r, tau_l) == pytest.approx((0.125, 0.025), rel=1e-15)
    back = wheel_to_channel(tau_r, tau_l, r, R)
    # two roundings each way: 4 ulp of the values (measured: 0 and 1 ulp)
    assert back == pytest.approx((3.0, 0.4), rel=1e-15, abs=0.0)


def test_a_channel_controller_is_its_wheel_twin_bit_for_bit():
    """The loop maps (tau_v, tau_w) with channel_to_wheel and the nominal r, R: the trace of a
    channel controller is that of the wheel controller doing the map itself, bit for bit, with a
    torque limit that clips; its applied() gets the delivered channel forces (wheel_to_channel
    of the applied wheel torques), the wheel twin's the wheel torques."""
    sc = replace(VEL, actuator=ActuatorSpec(torque_limit=0.3))
    ch, wh = ChannelPD(), WheelPD()
    a, b = loop.run(sc, "ideal", ch), loop.run(sc, "ideal", wh)
    assert a.equal(b)
    assert np.any(np.abs(a["tau_r"]) > 0.3)  # the limit binds
    r, R = a.meta["r"], a.meta["R"]
    want = [
        wheel_to_channel(x, y, r, R)
        for x, y in zip(a["tau_r_applied"][:-1], a["tau_l_applied"][:-1], strict=True)
    ]
    assert ch.seen == want
    assert wh.seen == list(zip(b["tau_r_applied"][:-1], b["tau_l_applied"][:-1], strict=True))


def test_channel_outputs_declared_wrong_or_returned_wrong_are_one_line():
    class Bad(ChannelPD):
        outputs = "wheel"

    with pytest.raises(PluginError) as e:
        loop.run(VEL, "ideal", Bad())
    assert (
        str(e.value) == "controller: 'pd'.outputs must be one of 'wheels', 'channels', got 'wheel'"
    )

    class Three(ChannelPD):
        def compute(self, m):
            return 1.0, 2.0, 3.0

    with pytest.raises(PluginError) as e:
        loop.run(VEL, "ideal", Three())
    assert str(e.value) == (
        "controller: 'pd' returned (1.0, 2.0, 3.0) at step 0 (t = 0 s); expected two numbers "
        "(tau_v [N], tau_w [N m])"
    )


# --- 2. declared modes ----------------------------------------------------------------------------


def test_a_mode_the_controller_does_not_declare_is_refused_before_the_run():
    ctl = ChannelPD()
    ctl.reset = None  # never reached: the check comes first
    with pytest.raises(ConfigError) as e:
        loop.run(CIRCLE, "ideal", ctl)
    assert str(e.value) == (
        "controller.kind: 'pd' supports mode 'velocity', not this scenario's mode 'trajectory'"
    )

    class Odd(WheelPD):
        modes = "velocity"

    with pytest.raises(PluginError) as e:
        loop.run(VEL, "ideal", Odd())
    assert str(e.value) == (
        "controller: 'pd'.modes must be a non-empty tuple of 'velocity', 'trajectory', "
        "got 'velocity'"
    )


def test_the_built_in_controllers_declare_both_modes_and_run_in_both():
    from wmr.baselines import BASELINES
    from wmr.control.paper_controller import PaperController

    for cls in (PaperController, *BASELINES.values()):
        assert cls.modes == ("velocity", "trajectory"), cls
    assert api.Controller.modes == api.ALL_MODES == S.MODES


def test_a_plugin_in_the_wrong_mode_is_a_failed_batch_row(tmp_path):
    (tmp_path / "velonly.py").write_text(
        "import wmr\n"
        "class Ctl(wmr.Controller):\n"
        "    modes = ('velocity',)\n"
        "    def compute(self, m):\n"
        "        return 0.0, 0.0\n"
    )
    sc = S.override(
        replace(CIRCLE, plugin_path=(str(tmp_path),)), {"controller.kind": "velonly:Ctl"}
    )
    res = batch_run([sc], "ideal")
    assert (res.status, res.error) == (
        ["failed"],
        ["controller.kind: 'Ctl' supports mode 'velocity', not this scenario's mode 'trajectory'"],
    )


# --- 4. one override by dotted key ---------------------------------------------------------------


def test_override_sets_dotted_nested_and_indexed_keys_as_a_file_would():
    got = S.override(
        VEL,
        {
            "controller.kp": [2, 3],
            "controller.kd.1": 0.25,
            "duration": 5,
            "noise": {"v": 1e-3},
            "observer.gamma": 9.0,  # a number for a list: both channels
        },
    )
    assert got.gains.kp == (2.0, 3.0) and got.gains.kd == (VEL.gains.kd[0], 0.25)
    assert (got.duration, got.noise.v, got.observer.gamma) == (5.0, 1e-3, (9.0, 9.0))
    edited = S.to_dict(VEL)
    edited["controller"].update(kp=[2, 3], kd=[VEL.gains.kd[0], 0.25])
    edited["observer"]["gamma"] = [9.0, 9.0]
    edited.update(duration=5)
    edited["noise"] = {**edited["noise"], "v": 1e-3}
    assert got == S.from_dict(edited)  # the loader's own reading
    assert S.override(VEL, {}) is VEL and VEL.duration == 0.3  # the base is never changed


@pytest.mark.parametrize(
    "changes, line",
    [
        ({"noise.vv": 1.0}, "noise.vv: unknown key; valid keys: v, omega, seed"),
        ({"controller.kp": [-1, 1]}, "controller.kp[0]: must be >= 0, got -1.0"),
        ({"duration.x": 1.0}, "duration.x: duration is a value, not a table"),
        (
            {"disturbance.9.amplitude": 1.0},
            "disturbance.9.amplitude: disturbance has 1 entries; expected an index 0 to 0",
        ),
        (
            {"controller..kp": 1.0},
            "scenario: 'controller..kp' is not a dotted scenario key such as controller.kp",
        ),
    ],
)
def test_override_errors_are_the_loaders_one_line(changes, line):
    base = S.override(
        VEL, {"disturbance": [{"kind": "constant", "channel": "v", "amplitude": 1.0}]}
    )
    with pytest.raises(ConfigError) as e:
        S.override(base, changes)
    assert str(e.value) == line


def test_override_switches_to_a_custom_controller_without_the_papers_keys():
    got = S.override(VEL, {"controller.kind": "lqr"})
    assert got.controller.kind == "lqr" and got.gains is None
    assert got.controller.anti_windup == "none" and VEL.controller.anti_windup != "none"
    with pytest.raises(ConfigError) as e:  # given with the new kind: refused, as in a file
        S.override(VEL, {"controller": {"kind": "lqr", "kp": [1, 1]}})
    assert str(e.value) == (
        "controller.kp: the baseline 'lqr' takes its settings from [controller.params], "
        "not controller.kp"
    )


def test_the_sweep_and_the_environments_assign_through_override():
    from wmr.envs import core as C
    from wmr.scenario.overrides import get_key, set_key

    assert K.assign is set_key and K.get is get_key
    assert C.with_overrides(VEL, {"noise.v": 1e-3}) == S.override(VEL, {"noise.v": 1e-3})


# --- 5. one result type --------------------------------------------------------------------------


def test_simulate_is_wmr_run_as_data_and_a_batch_row_is_the_same_result():
    r = wmr.simulate(VEL, "ideal")
    tr = wmr.run(VEL, "ideal")
    assert isinstance(r, wmr.RunResult) and r.ok and r.error is None and r.plant == "ideal"
    assert r.trace.equal(tr) and r.metrics == trace_metrics(tr) and r.metrics
    row = batch_run([VEL], "ideal", keep_traces="all")[0]
    assert isinstance(row, RunResult)
    assert (row.status, row.error, row.plant, row.scenario) == ("completed", None, "ideal", VEL)
    # the vectorized batch equals the single run to 1e-12 relative (wmr.batch: NumPy's arctan
    # may differ from the C library's in the last bit); measured here: identical
    for k in tr.names:
        np.testing.assert_allclose(row.trace[k], tr[k], rtol=1e-12, atol=0.0)
    assert row.metrics == pytest.approx(r.metrics, rel=1e-9)


def test_simulate_reports_a_divergence_and_a_failure_instead_of_raising():
    class Kick(WheelPD):  # 1e9 N m on an unlimited torque source from step 5
        def compute(self, m):
            return (1e9, 1e9) if m.step >= 5 else (0.0, 0.0)

    sc = presets.get("paper-velocity").with_duration(0.3)
    r = simulate(sc, "ideal", Kick())
    assert r.status == "diverged" and len(r.trace) == 6  # steps 0-5, the last good one
    assert (
        r.error == "diverged at t = 0.006 s: speed 4.274e+06 m/s outside the +-1e+06 m/s envelope"
    )
    assert r.metrics == trace_metrics(r.trace) and r.metrics["max_abs_tau_r"] == 1e9

    class NaN(WheelPD):  # a plug-in's NaN never reaches the plant: the run failed
        def compute(self, m):
            return math.nan, 0.0

    r = simulate(VEL, "ideal", NaN())
    assert (r.status, r.error) == (
        "failed",
        "controller: 'pd' returned a non-finite torque (nan, 0.0) at step 0 (t = 0 s)",
    )

    class Raises(WheelPD):
        def compute(self, m):
            raise RuntimeError("boom")

    r = simulate(VEL, "ideal", Raises())
    assert (r.status, r.metrics, r.trace) == ("failed", {}, None)
    assert r.error == "controller: 'pd' raised RuntimeError at step 0 (t = 0 s): boom"
    with pytest.raises(ConfigError) as e:
        RunResult(VEL, "ok")
    assert str(e.value) == "status: 'ok' is not one of 'completed', 'diverged', 'failed'"


def test_a_trace_converts_to_a_dataframe_and_plots_itself(monkeypatch):
    tr = wmr.run(CIRCLE, "ideal")
    pd = pytest.importorskip("pandas")
    df = tr.to_dataframe()
    assert isinstance(df, pd.DataFrame) and tuple(df.columns) == tr.names
    assert all(np.array_equal(df[k].to_numpy(), tr[k]) for k in tr.names)
    assert df.attrs["meta"] == tr.meta
    fig = tr.plot()
    panels = [[ln.get_label() for ln in ax.get_lines()] for ax in fig.axes]
    assert panels == [
        ["v", "v_ref"],
        ["omega", "omega_ref"],
        ["tau_r", "tau_l"],
        ["x_e", "y_e", "theta_e"],
    ]
    assert np.array_equal(fig.axes[0].get_lines()[1].get_ydata(), tr["v_ref"])
    assert fig.get_suptitle() == "tuned-circle [ideal]"
    with pytest.raises(KeyError, match="no signal 'nope'"):
        tr.plot(["v", ("nope",)])
    monkeypatch.setitem(sys.modules, "pandas", None)  # as if not installed
    with pytest.raises(ImportError) as e:
        tr.to_dataframe()
    assert str(e.value) == "Trace.to_dataframe() needs pandas: pip install 'wmr[dataframe]'"


# --- 6. one vocabulary ---------------------------------------------------------------------------


def test_the_measurement_uses_the_traces_names_and_keeps_the_old_ones_deprecated():
    assert api.MODE_FIELDS["velocity"] == ("v_ref", "omega_ref", "v_ref_rate", "omega_ref_rate")
    assert set(api.MODE_FIELDS["velocity"][:2]) <= set(BASE_SIGNALS)
    seen = []

    class Probe(WheelPD):
        def compute(self, m):
            seen.append((m.v_ref, m.omega_ref))
            return super().compute(m)

    tr = loop.run(VEL, "ideal")  # the paper controller records its reference as v_ref
    loop.run(VEL, "ideal", Probe())
    assert seen == list(zip(tr["v_ref"], tr["omega_ref"], strict=True))
    m = api.Measurement(dt=1e-3, robot=None, mode="velocity")
    m.v_ref = 2.0
    for old, new in api.RENAMED.items():
        with pytest.warns(DeprecationWarning) as w:
            setattr(m, old, 0.5 if old != "v_d" else 2.0)
            assert getattr(m, old) == getattr(m, new)
        assert str(w[0].message) == (
            f"Measurement.{old} is deprecated; use Measurement.{new} (the trace's name)"
        )
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert m.v_ref == 2.0  # today's names warn nothing

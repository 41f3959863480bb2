"""A plug-in controller's batch form (wmr.api.BatchController, wmr.batch.vectorized): each
batched run is its single run bit for bit (trace, metadata, metrics) on both plants, with
per-run gains, noise, channel outputs, recorded signals and ``applied``; a run whose torque is
not finite is that single run's divergence while the others go on; a form that raises,
returns other than two arrays of N, or lacks the scenario's mode gives way to the per-run
loop; groups bounded by memory change nothing."""

from __future__ import annotations

import textwrap
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

import wmr.scenario as S
from wmr import batch, loop
from wmr.batch import vectorized
from wmr.scenario import MeasurementNoise
from wmr.trace.result import trace_metrics

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"
PLANTS = ("ideal", "mujoco")


def _wheel_pd_runs(n=4, duration=0.3, **changes):
    sc = S.load(EXAMPLES / "wheel_pd.toml").with_duration(duration)
    sc = replace(sc, **changes)
    params = [{"kp": 0.02 + 0.01 * i, "kd": 0.0002 * (i + 1)} for i in range(n)]
    return [
        replace(sc, name=f"pd{i}", controller=replace(sc.controller, params=p))
        for i, p in enumerate(params)
    ]


def _assert_single(res, runs, plant, which=None):
    for i in range(len(runs)) if which is None else which:
        single = loop.run(runs[i], plant)
        tr = res.traces[i]
        assert tr.names == single.names, i
        assert [k for k in single.names if not np.array_equal(tr[k], single[k])] == [], i
        assert tr.meta == single.meta, i
        assert res.metrics[i] == trace_metrics(single), i


@pytest.mark.parametrize("plant", PLANTS)
def test_the_example_s_batch_form_gives_each_run_its_single_run(plant):
    runs = _wheel_pd_runs()
    res = batch.run(runs, plant, keep_traces="all")
    assert res.engine == "vectorized" and res.status == ["completed"] * 4
    _assert_single(res, runs, plant)
    lean = batch.run(runs, plant)  # no traces kept: the same metrics
    assert lean.metrics == res.metrics and lean.traces == {}


def test_noise_is_each_run_s_own_sequence():
    runs = _wheel_pd_runs(3, 0.6)  # 601 steps: the noise drawn in blocks of 250
    runs = [
        replace(sc, noise=MeasurementNoise(v=0.02, omega=0.05, seed=7 + i))
        for i, sc in enumerate(runs)
    ]
    res = batch.run(runs, "ideal", keep_traces="all")
    assert res.engine == "vectorized"
    _assert_single(res, runs, "ideal")


_CHANNEL_PD = '''
import numpy as np
from wmr.api import BatchController, Controller


class ChanPD(Controller):
    """A PD on the channel speeds returning channel forces, recording its error, told what
    was applied (which it feeds back)."""

    name = "chan-pd"
    modes = ("velocity",)
    outputs = "channels"
    signals = ("chan_err_v",)

    def __init__(self, k=2.0, fail_after=-1):
        self.k, self.fail_after = float(k), int(fail_after)

    def reset(self, m):
        self.last = 0.0
        self.steps = 0

    def compute(self, m):
        self.err = m.v_ref - m.v
        self.steps += 1
        if self.fail_after >= 0 and self.steps > self.fail_after:
            return float("nan"), 0.0
        tau_w = self.k * (m.omega_ref - m.omega) + 0.01 * m.tau_r_applied
        return self.k * self.err + 0.1 * self.last, tau_w

    def applied(self, tau_v, tau_w):
        self.last = tau_v

    def record(self, j):
        self.signal_arrays[0][j] = self.err

    @classmethod
    def batch(cls, params):
        return ChanPDBatch(params)


class ChanPDBatch(BatchController):
    name = "chan-pd"
    modes = ("velocity",)
    outputs = "channels"
    signals = ("chan_err_v",)
    MODE = "ok"

    def __init__(self, params):
        one = [ChanPD(**p) for p in params]
        self.k = np.array([c.k for c in one])
        self.fail_after = np.array([c.fail_after for c in one])

    def reset(self, m):
        self.last = np.zeros(m.n)
        self.steps = 0

    def compute(self, m):
        if self.MODE == "raise":
            raise RuntimeError("broken batch form")
        if self.MODE == "shape":
            return np.zeros(3), np.zeros(3)
        self.err = m.v_ref - m.v
        self.steps += 1
        tau_v = self.k * self.err + 0.1 * self.last
        tau_v = np.where((self.fail_after >= 0) & (self.steps > self.fail_after), np.nan, tau_v)
        return tau_v, self.k * (m.omega_ref - m.omega) + 0.01 * m.tau_r_applied

    def applied(self, tau_v, tau_w):
        self.last = tau_v.copy()

    def record(self, j):
        self.signal_arrays[0][:, j] = self.err

    def metadata(self, i):
        return {"name": self.name}
'''


@pytest.fixture
def chan_runs(tmp_path):
    (tmp_path / "chanpd.py").write_text(textwrap.dedent(_CHANNEL_PD))
    (tmp_path / "chan.toml").write_text(
        textwrap.dedent(
            """
            name = "chan"
            mode = "velocity"
            duration = 0.3
            [reference]
            v = 1.0
            omega = 0.5
            [controller]
            kind = "chanpd:ChanPD"
            [actuator]
            torque_limit = 1.5
            """
        )
    )
    sc = S.load(tmp_path / "chan.toml")

    def make(*params):
        return [
            replace(sc, name=f"c{i}", controller=replace(sc.controller, params=p))
            for i, p in enumerate(params)
        ]

    return make


@pytest.mark.parametrize("plant", PLANTS)
def test_channel_outputs_signals_and_applied_are_the_single_run_s(chan_runs, plant):
    runs = chan_runs({"k": 2.0}, {"k": 3.0}, {"k": 0.5})
    res = batch.run(runs, plant, keep_traces="all")
    assert res.engine == "vectorized" and res.status == ["completed"] * 3
    assert "chan_err_v" in res.traces[0].names
    _assert_single(res, runs, plant)


@pytest.mark.parametrize("plant", PLANTS)
def test_a_non_finite_torque_is_that_run_s_failure_alone(chan_runs, plant):
    """Run 1's form returns NaN from step 40: stopped there, rerun alone it is its single
    run's failed row (a plug-in's non-finite output is its error, not a divergence)."""
    runs = chan_runs({"k": 2.0}, {"k": 2.0, "fail_after": 40}, {"k": 3.0})
    res = batch.run(runs, plant, keep_traces="all")
    assert res.engine == "vectorized"
    assert res.status == ["completed", "failed", "completed"]
    assert "non-finite force (nan, 0.0) at step 40 (t = 0.04 s)" in res.error[1]
    _assert_single(res, runs, plant, which=(0, 2))


def test_a_form_declaring_other_outputs_than_its_class_gives_way(chan_runs, monkeypatch):
    """The batch form must declare what its class declares (here its channel outputs): one
    that does not would map its forces as wheel torques, so the batch runs per run."""
    runs = chan_runs({"k": 2.0}, {"k": 3.0})
    monkeypatch.setattr(type(vectorized.batch_form(runs)), "outputs", "wheels")
    assert vectorized.batch_form(runs) is None
    res = batch.run(runs, "ideal", keep_traces="all")
    assert res.engine == "per-run"
    _assert_single(res, runs, "ideal")


@pytest.mark.parametrize("mode", ["raise", "shape"])
def test_a_batch_form_that_raises_or_misshapes_gives_way_to_the_per_run_loop(
    chan_runs, monkeypatch, mode
):
    runs = chan_runs({"k": 2.0}, {"k": 3.0})
    form = vectorized.batch_form(runs)
    monkeypatch.setattr(type(form), "MODE", mode)
    res = batch.run(runs, "ideal", keep_traces="all")
    assert res.engine == "per-run" and res.status == ["completed"] * 2
    _assert_single(res, runs, "ideal")


def test_a_mode_the_form_lacks_runs_per_run_and_fails_as_alone():
    """WheelPD runs in velocity mode only: a trajectory batch of it is not batched, and each
    run fails with its single run's mode error."""
    from wmr.scenario import presets

    pd = S.load(EXAMPLES / "wheel_pd.toml")
    circle = presets.get("paper-circle").with_duration(0.1)
    sc = replace(circle, controller=pd.controller, gains=None, plugin_path=pd.plugin_path)
    assert vectorized.batch_form([sc]) is None
    res = batch.run([sc, replace(sc, name="b")], "ideal")
    assert res.engine == "per-run" and res.status == ["failed", "failed"]
    assert "velocity" in res.error[0]


def test_groups_bounded_by_memory_change_nothing(monkeypatch):
    runs = _wheel_pd_runs(5)
    whole = batch.run(runs, "ideal", keep_traces="all")
    monkeypatch.setattr(vectorized, "MEMORY", 1)  # one run per group
    assert vectorized.group_size(runs, "ideal", 32) == 1
    grouped = batch.run(runs, "ideal", keep_traces=[0, 4])
    assert grouped.metrics == whole.metrics and sorted(grouped.traces) == [0, 4]
    assert grouped.traces[4].equal(whole.traces[4])

"""Trajectory references whose speeds vary (the lemniscate, the sine, the spline) in the
compiled loop: read from a table of ``reference.motion(k dt)`` made by the method the Python
loop calls per step (wmr.kernel.pack.references), so a compiled run is the Python loop's bit
for bit on both plants; runs of one reference share a row; a batch may mix reference kinds
(the circle still in closed form) and each run is its single run; a batch form's measurement
reads the same table; tables past their bound take the Python loop, with the same trace."""

from __future__ import annotations

import textwrap
from dataclasses import replace

import numpy as np
import pytest

import wmr.scenario as S
from wmr import batch, loop
from wmr.control.paper_controller import make_controller
from wmr.kernel import pack
from wmr.kernel import step as KS
from wmr.plants import make_plant
from wmr.scenario import presets
from wmr.scenario.paths import LemniscateReference
from wmr.trace.result import trace_metrics

PATHS = ("tuned-lemniscate", "tuned-sine", "tuned-spline")


def _path(name, duration=1.0):
    return presets.get(name).with_duration(duration)


def _same(got, want):
    assert got.names == want.names
    assert [k for k in want.names if not np.array_equal(got[k], want[k])] == []
    assert got.meta == want.meta


def test_the_table_is_the_reference_s_own_motion_and_equal_references_share_a_row():
    lem, sine = _path("tuned-lemniscate"), _path("tuned-sine")
    circle = replace(lem, reference=presets.get("tuned-circle").reference)
    twin = replace(lem, name="twin", reference=LemniscateReference(a=2.0, period=30.0))
    assert twin.reference == lem.reference and twin.reference is not lem.reference
    ref, rtab = pack.references([lem, circle, sine, twin])
    assert ref.shape == (KS.N_REF, 4)
    assert ref[KS.REF_TABLE].tolist() == [0.0, -1.0, 1.0, 0.0]  # the circle: closed form
    assert rtab.shape == (2, lem.steps + 1, KS.N_REF_TABLE)
    dt = lem.control_dt
    for row, sc in ((0, lem), (1, sine)):
        want = np.array([sc.reference.motion(k * dt) for k in range(sc.steps + 1)])
        assert np.array_equal(rtab[row], want)  # the Python loop's floats, not a resampling
    velocity = presets.get("paper-velocity").with_duration(1.0)
    ref, rtab = pack.references([velocity])
    assert ref[KS.REF_TABLE, 0] == -1.0 and rtab.shape == (1, 1, KS.N_REF_TABLE)


@pytest.mark.parametrize(
    ("plant", "name"),
    [("ideal", p) for p in PATHS] + [("mujoco", "tuned-lemniscate"), ("mujoco", "tuned-spline")],
)
def test_a_compiled_run_on_a_varying_reference_is_the_python_loop_bit_for_bit(plant, name):
    # 2 s of the spline: it starts at rest and accelerates, so its speed profile changes
    sc = _path(name, 2.0)
    p = make_plant(plant, sc)
    assert loop._compiled(sc, p, make_controller(sc, sc.nominal.of(p.robot)))
    want = loop.run(sc, plant, progress=False, compiled=False)
    _same(loop.run(sc, plant, progress=False), want)


def _mixed():
    lem = _path("tuned-lemniscate", 0.5)
    return [
        lem,
        replace(lem, name="circle", reference=presets.get("tuned-circle").reference),
        replace(lem, name="sine", reference=_path("tuned-sine").reference),
        replace(lem, name="spline", reference=_path("tuned-spline").reference),
        replace(lem, name="lem-fast", reference=LemniscateReference(a=1.5, period=12.0)),
        replace(lem, name="lem-again", gains=replace(lem.gains, kp=(1.5, 1.5))),
    ]


@pytest.mark.parametrize("plant", ["ideal", "mujoco"])
def test_a_batch_mixing_reference_kinds_gives_each_run_its_single_run(plant):
    runs = _mixed()
    batch.compatible(runs, plant)  # one structure: the reference's kind is not part of it
    res = batch.run(runs, plant, keep_traces="all")
    assert res.engine == "vectorized" and res.status == ["completed"] * len(runs)
    for i, sc in enumerate(runs):
        single = loop.run(sc, plant, progress=False)
        _same(res.traces[i], single)
        assert res.metrics[i] == trace_metrics(single), sc.name


def test_tables_past_their_bound_take_the_python_loop_with_the_same_trace(monkeypatch):
    runs = _mixed()[:3]  # two tables (the circle has none) of 501 steps
    one_table = (runs[0].steps + 1) * KS.N_REF_TABLE * 8
    compiled = batch.run(runs, "ideal", keep_traces="all")
    assert pack.tables_fit(runs) and pack.tables_fit(runs[:1])
    monkeypatch.setattr(pack, "TABLE_BYTES", one_table)
    assert pack.tables_fit(runs[:1]) and not pack.tables_fit(runs)
    assert pack.tables_fit(runs[1:2])  # the circle needs no table
    res = batch.run(runs, "ideal", keep_traces="all")
    assert res.engine == "per-run"
    for i in range(len(runs)):
        _same(res.traces[i], compiled.traces[i])
    monkeypatch.setattr(pack, "TABLE_BYTES", one_table - 1)
    sc = runs[0]
    p = make_plant("ideal", sc)
    assert not loop._compiled(sc, p, make_controller(sc, sc.nominal.of(p.robot)))
    _same(loop.run(sc, "ideal", progress=False), compiled.traces[0])


_TRACKER = '''
import numpy as np
from wmr.api import BatchController, Controller


class Track(Controller):
    """Kanayama's law on the pose error into a PD on the channel speeds (channel forces),
    recording the reference heading it was given."""

    name = "track"
    modes = ("trajectory",)
    outputs = "channels"
    signals = ("seen_theta_r",)

    def __init__(self, k=3.0):
        self.k = float(k)

    def reset(self, m):
        pass

    def compute(self, m):
        self.th_r = m.theta_r
        v_d = m.v_r * np.cos(m.theta_e) + 1.0 * m.x_e
        w_d = m.omega_r + m.v_r * (2.0 * m.y_e + 1.0 * np.sin(m.theta_e))
        return self.k * (v_d - m.v), self.k * (w_d - m.omega)

    def record(self, j):
        self.signal_arrays[0][j] = self.th_r

    @classmethod
    def batch(cls, params):
        return TrackBatch(params)


class TrackBatch(BatchController):
    name = "track"
    modes = ("trajectory",)
    outputs = "channels"
    signals = ("seen_theta_r",)

    def __init__(self, params):
        self.k = np.array([Track(**p).k for p in params])

    def reset(self, m):
        pass

    def compute(self, m):
        self.th_r = m.theta_r.copy()
        v_d = m.v_r * np.cos(m.theta_e) + 1.0 * m.x_e
        w_d = m.omega_r + m.v_r * (2.0 * m.y_e + 1.0 * np.sin(m.theta_e))
        return self.k * (v_d - m.v), self.k * (w_d - m.omega)

    def record(self, j):
        self.signal_arrays[0][:, j] = self.th_r

    def metadata(self, i):
        return {"name": self.name}
'''


def test_a_batch_form_reads_the_table_as_its_single_run_reads_the_reference(tmp_path):
    (tmp_path / "track.py").write_text(textwrap.dedent(_TRACKER))
    (tmp_path / "track.toml").write_text(
        textwrap.dedent(
            """
            name = "track"
            mode = "trajectory"
            duration = 0.5
            [reference]
            kind = "lemniscate"
            [controller]
            kind = "track:Track"
            [actuator]
            torque_limit = 1.5
            """
        )
    )
    sc = S.load(tmp_path / "track.toml")
    runs = [
        replace(sc, name=f"t{i}", controller=replace(sc.controller, params={"k": k}), reference=r)
        for i, (k, r) in enumerate(
            [(3.0, sc.reference), (2.0, _path("tuned-sine").reference), (4.0, sc.reference)]
        )
    ]
    res = batch.run(runs, "ideal", keep_traces="all")
    assert res.engine == "vectorized" and res.status == ["completed"] * 3
    for i, run in enumerate(runs):
        single = loop.run(run, "ideal", progress=False)
        _same(res.traces[i], single)
        # what the controller saw is the reference the loop recorded
        assert np.array_equal(single["seen_theta_r"], single["theta_r"])

"""wmr.batch.result: a BatchResult's defaults, length and run-steps; a result's metrics are
wmr.analysis.metrics.compute of a trace with the non-finite values left out (never a NaN, never a
numerical warning), {} for no trace, an empty one or one without the paper's signals."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from wmr import loop
from wmr.analysis import metrics
from wmr.batch import STATUSES, BatchResult
from wmr.batch.result import finite_metrics, trace_metrics
from wmr.scenario import presets
from wmr.trace import Trace


def test_statuses_and_a_results_defaults_length_and_run_steps():
    assert STATUSES == ("completed", "diverged", "failed")
    base = presets.get("paper-velocity")
    runs = (base.with_duration(0.2), base.with_duration(0.5))
    res = BatchResult(runs, ["completed"] * 2, [None] * 2, [{}, {}])
    assert (res.traces, res.plant, res.engine, res.wall_s) == ({}, "ideal", "vectorized", 0.0)
    assert res.traces is not BatchResult(runs, [], [], []).traces  # a dict of its own
    assert len(res) == 2 and len(BatchResult((), [], [], [])) == 0
    # 1 kHz control: 200 + 500 control steps
    assert runs[0].steps == 200 and res.run_steps == 700


def test_finite_metrics_leaves_out_nan_and_inf_and_gives_floats():
    got = finite_metrics({"a": 1, "b": math.nan, "c": -math.inf, "d": np.float64(2.5)})
    assert got == {"a": 1.0, "d": 2.5}
    assert [type(v) for v in got.values()] == [float, float]


def test_trace_metrics_is_compute_of_the_trace_finite_values_only():
    sc = replace(presets.get("paper-velocity").with_duration(0.2), name="m")
    trace = loop.run(sc, "ideal")
    assert trace_metrics(trace) == metrics.compute(trace)
    # a run gone far: 1e200 squares past the largest float, the RMS is inf (left out, and no
    # RuntimeWarning, which the suite makes an error); the peaks stay finite
    wild = Trace({**trace.signals, "de_v": np.full(len(trace), 1e200)}, trace.meta)
    got = trace_metrics(wild)
    want = metrics.compute(trace)
    assert "rms_de_v" not in got and "ss_rms_de_v" not in got
    assert got["final_abs_de_v"] == 1e200
    assert {k: v for k, v in got.items() if k != "final_abs_de_v"} == {
        k: v for k, v in want.items() if k not in ("rms_de_v", "ss_rms_de_v", "final_abs_de_v")
    }


def test_trace_metrics_of_no_trace_an_empty_one_or_a_plug_ins_is_empty():
    assert trace_metrics(None) == {}
    assert trace_metrics(Trace({"t": np.zeros(0), "tau_r": np.zeros(0)})) == {}
    # a plug-in that records no torques of the paper's names: nothing to score
    assert trace_metrics(Trace({"t": np.zeros(3), "v": np.ones(3)})) == {}
    one = Trace({"t": np.zeros(1), "tau_r": np.array([2.0]), "tau_l": np.array([-3.0])})
    assert trace_metrics(one) == {"max_abs_tau_r": 2.0, "max_abs_tau_l": 3.0}

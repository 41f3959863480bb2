"""wmr.batch.fallback: one run of a batch through the single-run loop. Its status, error line,
metrics and trace are those of wmr.loop.run: completed (its trace and that trace's metrics),
diverged (the DivergedError's line, its finite partial trace and the metrics of that), failed
(a WmrError's line, or MuJoCo's fatal error, prefixed; no metrics, no trace); anything else
is not a run's result and propagates."""

from __future__ import annotations

import math
import sys
from dataclasses import replace

import numpy as np
import pytest

from wmr import loop
from wmr.analysis import metrics
from wmr.batch import fallback
from wmr.batch.fallback import one_line, run_one
from wmr.errors import DivergedError
from wmr.scenario import PayloadEvent, presets

BASE = presets.get("paper-velocity").with_duration(0.2)


def _finite(values: dict) -> dict:
    return {k: v for k, v in values.items() if math.isfinite(v)}


@pytest.mark.parametrize("keep", [True, False])
def test_a_completed_run_is_its_single_run(keep):
    sc = replace(BASE, name="c", gains=replace(BASE.gains, kp=(5.0, 2.0)))
    single = loop.run(sc, "ideal")
    status, error, got, trace = run_one(sc, "ideal", keep)
    assert (status, error) == ("completed", None)
    assert got == metrics.compute(single)
    if keep:
        assert trace.equal(single) and trace.meta == single.meta
    else:
        assert trace is None


@pytest.mark.parametrize("keep", [True, False])
def test_a_diverged_run_is_its_single_runs_error_and_partial_trace(keep):
    # kp = kd = 1e9 on unlimited motors: kd dt / m >> 2, the sampled loop leaves the ideal
    # plant's envelope within a few steps (as in test_batch)
    sc = replace(
        BASE,
        name="wild",
        gains=replace(BASE.gains, kp=(1e9, 1e9), kd=(1e9, 1e9)),
        actuator=replace(BASE.actuator, torque_limit=math.inf),
    )
    with pytest.raises(DivergedError) as info:
        loop.run(sc, "ideal")
    partial = info.value.trace
    assert 1 < len(partial) < sc.steps
    status, error, got, trace = run_one(sc, "ideal", keep)
    assert status == "diverged" and error == str(info.value) and "\n" not in error
    assert error.startswith("diverged at t = ")
    assert got == _finite(metrics.compute(partial)) and got
    if keep:
        assert trace.equal(partial)
    else:
        assert trace is None


def test_a_run_its_single_plant_refuses_fails_without_metrics_or_trace():
    # removing 20 kg from a 9 kg robot: the single plant refuses it (event.mass)
    sc = replace(BASE, name="bad", events=(PayloadEvent(time=0.1, mass=-20.0),))
    status, error, got, trace = run_one(sc, "ideal", True)
    assert status == "failed" and error.startswith("event.mass: ") and "\n" not in error
    assert got == {} and trace is None


def test_mujocos_fatal_error_is_a_failed_run_and_other_errors_propagate(monkeypatch):
    mujoco = pytest.importorskip("mujoco")

    def fatal(*args, **kwargs):
        raise mujoco.FatalError("mj_stackAlloc: out of\n  memory")

    monkeypatch.setattr(loop, "run", fatal)
    assert run_one(BASE, "mujoco", True) == (
        "failed",
        "MuJoCo: mj_stackAlloc: out of memory",
        {},
        None,
    )

    def broken(*args, **kwargs):
        raise RuntimeError("not a run's result")

    monkeypatch.setattr(loop, "run", broken)
    with pytest.raises(RuntimeError, match="^not a run's result$"):
        run_one(BASE, "ideal", False)
    monkeypatch.setitem(sys.modules, "mujoco", None)  # MuJoCo absent: no fatal error to catch
    with pytest.raises(RuntimeError, match="^not a run's result$"):
        run_one(BASE, "ideal", False)


def test_one_line_collapses_whitespace_and_names_an_empty_errors_type():
    assert one_line(ValueError("a\n  b\tc ")) == "a b c"
    assert one_line(KeyError()) == "KeyError"
    assert one_line(RuntimeError("")) == "RuntimeError"
    assert fallback.one_line(ZeroDivisionError(" x ")) == "x"


def test_the_metrics_of_a_kept_and_an_unkept_run_are_equal():
    sc = replace(BASE, name="k", reference=replace(BASE.reference, v=1.5))
    kept, lean = run_one(sc, "ideal", True), run_one(sc, "ideal", False)
    assert kept[:3] == lean[:3]
    assert all(np.isfinite(v) for v in kept[2].values())


def test_the_single_run_is_on_the_batchs_plant_without_a_bar_of_its_own(monkeypatch, capsys):
    """A batch reports its own progress: each single run is asked for no tqdm bar (False, not
    None: a long run on a terminal would show one), on the plant the batch was given."""
    calls = []
    real = loop.run

    def spy(*args, **kwargs):
        calls.append((args, kwargs))
        return real(*args, **kwargs)

    monkeypatch.setattr(loop, "run", spy)
    sc = BASE.with_duration(0.05)
    for plant in ("ideal", "mujoco"):
        status, _, got, trace = run_one(sc, plant, True)
        assert status == "completed" and trace.meta["plant"] == plant
        assert got == metrics.compute(real(sc, plant))
    assert calls == [((sc, p), {"progress": False}) for p in ("ideal", "mujoco")]
    assert capsys.readouterr().err == ""

"""The single loop's compiled path (wmr.loop on the ideal plant with the built-in controller:
wmr.kernel, a batch of one) is the Python loop (wmr.loop.steps) bit for bit: every signal,
a rerun, and a divergence at the same step with the same line and partial trace."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from wmr import loop
from wmr.control.paper_controller import make_controller
from wmr.errors import DivergedError
from wmr.plants import make_plant
from wmr.scenario import MeasurementNoise, PayloadEvent, presets
from wmr.scenario import disturbances as D
from wmr.scenario.params import ControllerParams


def _python_loop(sc):
    plant = make_plant("ideal", sc)
    ctl = make_controller(sc, sc.nominal.of(plant.robot))
    assert loop._compiled(sc, plant, ctl)  # the path run() takes
    try:
        next(loop.steps(sc, plant, ctl))
    except StopIteration as stop:
        return stop.value


def _cases():
    v = presets.get("paper-velocity").with_duration(2.0)
    c = presets.get("tuned-circle").with_duration(2.0)
    yield replace(
        v,
        noise=MeasurementNoise(v=0.01, omega=0.02, seed=4),
        record_every=3,
        events=(PayloadEvent(time=0.5, mass=2.0),),
    )
    yield replace(c, tracking=replace(c.tracking, law="kanayama"))
    yield replace(c, controller=ControllerParams(anti_windup="conditional", allocation="per-wheel"))
    yield replace(v, observer=replace(v.observer, kind="eso"))


@pytest.mark.parametrize("sc", list(_cases()), ids=lambda sc: sc.name)
def test_the_compiled_run_is_the_python_loop_bit_for_bit(sc):
    want = _python_loop(sc)
    for _ in range(2):  # and a rerun
        got = loop.run(sc, "ideal", progress=False)
        assert sorted(got.names) == sorted(want.names)
        assert [k for k in want.names if not np.array_equal(got[k], want[k])] == []
        assert got.meta == want.meta


def test_a_divergence_is_the_python_loop_s_step_line_and_partial_trace():
    """A ramp of 1e9 N/s drives v past the 1e6 m/s envelope: the same DivergedError and
    partial trace."""
    sc = presets.get("paper-velocity").with_duration(2.0)
    sc = replace(sc, disturbances=(D.Ramp("v", 1e9, time=0.3),))
    with pytest.raises(DivergedError) as want:
        _python_loop(sc)
    with pytest.raises(DivergedError) as got:
        loop.run(sc, "ideal", progress=False)
    a, b = got.value, want.value
    assert (a.step, a.time, a.cause) == (b.step, b.time, b.cause)
    assert [k for k in b.trace.names if not np.array_equal(a.trace[k], b.trace[k])] == []

"""An actuator delay (``[actuator] delay``) in the compiled loop: the wheels get the command of
``delay_steps`` control steps before (zero before then) while the controller keeps seeing its
own command's clip, on the ideal plant through the kernel's ring of past commands and on MuJoCo
through the model's own history buffers; a compiled run is the Python loop's bit for bit; a
batch may mix delays on the ideal plant (on MuJoCo they are the model's, one per batch) and
each run is its single run."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from wmr import batch, loop
from wmr.control.paper_controller import make_controller
from wmr.errors import ConfigError, DivergedError
from wmr.plants import make_plant
from wmr.scenario import disturbances as D
from wmr.scenario import presets
from wmr.scenario.params import ControllerParams
from wmr.trace.result import trace_metrics

AWARE = ControllerParams(anti_windup="conditional", allocation="per-wheel")


def _delayed(name, delay, duration=1.0, **changes):
    sc = presets.get(name).with_duration(duration)
    return replace(sc, actuator=replace(sc.actuator, delay=delay), **changes)


def _same(got, want):
    assert got.names == want.names
    assert [k for k in want.names if not np.array_equal(got[k], want[k])] == []
    assert got.meta == want.meta


def _cases():
    for plant in ("ideal", "mujoco"):
        yield plant, _delayed("tuned-velocity", 0.001)
        yield plant, _delayed("tuned-circle", 0.003, controller=AWARE)
    yield "ideal", _delayed("tuned-velocity", 0.002, record_every=3)


@pytest.mark.parametrize(("plant", "sc"), list(_cases()))
def test_a_compiled_delayed_run_is_the_python_loop_bit_for_bit(plant, sc):
    p = make_plant(plant, sc)
    assert loop._compiled(sc, p, make_controller(sc, sc.nominal.of(p.robot)))
    want = loop.run(sc, plant, progress=False, compiled=False)
    got = loop.run(sc, plant, progress=False)
    _same(got, want)
    # what the wheels got: the clip of the command of delay_steps before, zero before then
    d, every = sc.actuator.delay_steps(sc.control_dt), sc.record_every
    lim = sc.actuator.torque_limit
    k = np.arange(len(got)) * every
    for side in ("r", "l"):
        clipped = np.clip(got[f"tau_{side}"], -lim, lim)
        if every == 1:  # the command of step k - d is a recorded sample
            want_applied = np.where(k >= d, np.roll(clipped, d), 0.0)
            assert np.array_equal(got[f"tau_{side}_applied"], want_applied)
        assert np.all(got[f"tau_{side}_applied"][k < d] == 0.0)
    # the delay changes the run (it is not ignored)
    prompt = loop.run(replace(sc, actuator=replace(sc.actuator, delay=0.0)), plant, progress=False)
    assert not np.array_equal(prompt["x"], got["x"])


def test_an_ideal_batch_mixing_delays_gives_each_run_its_single_run():
    base = presets.get("tuned-circle").with_duration(0.5)
    runs = [
        replace(base, name=f"d{d}", actuator=replace(base.actuator, delay=d))
        for d in (0.0, 0.001, 0.003, 0.002)
    ]
    res = batch.run(runs, "ideal", keep_traces="all")
    assert res.engine == "vectorized" and res.status == ["completed"] * len(runs)
    for i, sc in enumerate(runs):
        single = loop.run(sc, "ideal", progress=False)
        _same(res.traces[i], single)
        assert res.metrics[i] == trace_metrics(single), sc.name
    lean = batch.run(runs, "ideal")  # the online metrics score the delayed torques too
    for a, b in zip(lean.metrics, res.metrics, strict=True):
        for key in a:  # the same samples summed in another order: to round-off
            assert a[key] == pytest.approx(b[key], rel=1e-9, abs=1e-15), key


def test_a_mujoco_batch_shares_its_model_s_delay():
    base = _delayed("tuned-velocity", 0.002, 0.3)
    runs = [replace(base, name=f"kp{k}", gains=replace(base.gains, kp=(k, 3.5))) for k in (2, 4)]
    res = batch.run(runs, "mujoco", keep_traces="all")
    assert res.engine == "vectorized" and res.status == ["completed"] * 2
    for i, sc in enumerate(runs):
        _same(res.traces[i], loop.run(sc, "mujoco", progress=False))
    other = replace(runs[1], actuator=replace(base.actuator, delay=0.003))
    with pytest.raises(ConfigError, match=r"^actuator\.delay: runs 0 .* and 1 .* differ"):
        batch.compatible([runs[0], other], "mujoco")
    batch.compatible([runs[0], other], "ideal")  # the ideal plant's delay is the kernel's


@pytest.mark.parametrize("plant", ["ideal", "mujoco"])
def test_a_delayed_run_that_diverges_keeps_its_delayed_torques_in_the_partial_trace(plant):
    # a push from 0.05 s that its motors cannot hold: the speed envelope, after the step that
    # crossed it (1e5 N takes MuJoCo's robot there; the ideal plant's envelope is wider)
    sc = _delayed("tuned-velocity", 0.002, 0.2)
    push = -1e5 if plant == "mujoco" else -1e9
    sc = replace(sc, disturbances=(D.Step("v", push, time=0.05),))
    errors = []
    for compiled in (True, False):
        with pytest.raises(DivergedError) as info:
            loop.run(sc, plant, progress=False, compiled=compiled)
        errors.append(info.value)
    got, want = errors
    assert str(got) == str(want)
    _same(got.trace, want.trace)
    tr, d = got.trace, sc.actuator.delay_steps(sc.control_dt)
    lim = sc.actuator.torque_limit
    # as in a completed run: the command of d steps before, not today's clip
    for side in ("r", "l"):
        applied = np.clip(tr[f"tau_{side}"], -lim, lim)
        assert np.array_equal(tr[f"tau_{side}_applied"][d:], applied[:-d])

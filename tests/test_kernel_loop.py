"""The single loop's compiled path (wmr.loop on the ideal plant with the built-in controller:
wmr.kernel, a batch of one) is the Python loop (wmr.loop.steps) bit for bit: every signal,
a rerun, and a divergence at the same step with the same line and partial trace. A batch's
disturbance evaluated once per table row and step (blocks of steps) is each run's own."""

from __future__ import annotations

import os
import subprocess
import sys
from dataclasses import replace

import numpy as np
import pytest

from wmr import batch, loop
from wmr.bench import startup
from wmr.control.paper_controller import make_controller
from wmr.errors import ConfigError, DivergedError
from wmr.kernel import jit, pack
from wmr.kernel import loop as KL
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


def _mixed_runs(base):
    """Runs of one layout (a sinusoid and a step on v, a sinusoid and a ramp on omega) whose
    channels share table rows with some runs and not with others."""
    sin_v, sin_w = base.disturbances[:2]
    out = []
    for i, (phase, t_step, t_ramp) in enumerate(
        [(0.0, 0.1, 0.2), (0.0, 0.1, 0.2), (0.0, 0.1, 0.2), (45.0, 0.1, 0.2), (0.0, 0.25, 0.2)]
        + [(0.0, 0.1, 0.05 * j) for j in range(1, 4)]
    ):
        dist = (
            replace(sin_v, phase_deg=phase),
            sin_w,
            D.Step("v", 0.2 + 0.1 * (i % 2), time=t_step),
            D.Ramp("omega", 0.3, time=t_ramp),
        )
        kp = (base.gains.kp[0] + 0.25 * i, base.gains.kp[1])
        out.append(
            replace(base, name=f"run-{i}", disturbances=dist, gains=replace(base.gains, kp=kp))
        )
    return out


@pytest.mark.parametrize("block", [None, 1, 7, 64])
@pytest.mark.parametrize("name", ["paper-velocity", "paper-circle"])
def test_the_shared_disturbance_table_gives_each_run_its_single_run_bit_for_bit(
    name, block, monkeypatch
):
    """Every run of a batch whose disturbance comes from the shared table (in blocks of 1, 7,
    64 steps or the default) is its single run (which evaluates its own) bit for bit."""
    base = replace(
        presets.get(name).with_duration(0.4),
        noise=MeasurementNoise(v=0.01, omega=0.02, seed=3),
        record_every=3,
        events=(PayloadEvent(time=0.15, mass=1.5),),
    )
    runs = _mixed_runs(base)
    n_rows = len(pack.signal_tables(runs)[2])  # 4 rows of v and 4 of omega: some shared
    assert n_rows == 8 and KL.table_block(len(runs), n_rows) > 0  # the default path shares
    assert KL.table_block(1, 2) == 0  # a single run evaluates its own
    if block is not None:
        monkeypatch.setattr(KL, "table_block", lambda n, rows: block)
    res = batch.run(runs, "ideal", keep_traces="all")
    assert res.engine == "vectorized"
    for i, sc in enumerate(runs):
        want = loop.run(sc, "ideal", progress=False)
        got = res.traces[i]
        assert [k for k in want.names if not np.array_equal(got[k], want[k])] == []


@pytest.mark.parametrize("name", ["paper-velocity", "tuned-circle"])
def test_every_run_s_metrics_at_once_are_each_run_s(name):
    """:meth:`IdealRuns.all_metrics` (arrays over the runs) is :meth:`IdealRuns.metrics` of each
    run without its non-finite values, value for value; a failed run's too."""
    from wmr.batch.robots import ideal_robots
    from wmr.kernel.runs import IdealRuns
    from wmr.loop import initial_pose
    from wmr.trace.result import finite_metrics

    base = presets.get(name).with_duration(0.3)
    runs = _mixed_runs(base)
    runs[2] = replace(runs[2], controller=replace(runs[2].controller, anti_windup="conditional"))
    runs = [replace(sc, controller=runs[2].controller) for sc in runs]  # one structure
    runs[5] = replace(runs[5], disturbances=(*runs[5].disturbances[:2], D.Step("v", 1e12)))
    plant = ideal_robots(runs)
    ir = IdealRuns(runs, plant, [sc.nominal.of(r) for sc, r in zip(runs, plant, strict=True)])
    poses = np.array([initial_pose(sc) for sc in runs], dtype=float).T
    ir.reset(poses, np.array([[sc.initial.v for sc in runs], [sc.initial.omega for sc in runs]]))
    for k0, k1 in ir.chunks(100):
        ir.advance(k0, k1)
    assert ir.status[5] >= 0 and (np.delete(ir.status, 5) < 0).all()
    assert ir.all_metrics() == [finite_metrics(ir.metrics(i)) for i in range(len(runs))]


@pytest.mark.skipif(jit.CACHE_DIR is None, reason="no writable cache directory here")
def test_a_new_process_loads_the_compiled_kernels_from_the_cache():
    """Start-up (docs/compiled-loop.md): the machine code is cached where wmr chooses, so a
    process after the first compiles nothing: its loop's entry points are cache hits, no
    misses. The first process compiles only where no earlier one (of this session, or the
    CI's reproduction) has filled the cache."""
    code = (
        startup.RUN + "; from wmr.kernel import loop as KL; "
        "print(*[sum(getattr(f.stats, w).values()) for f in (KL.run, KL.reset) "
        "for w in ('cache_hits', 'cache_misses')])"
    )
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    for _ in range(2):  # the second sees what the first (or an earlier process) left
        out = subprocess.run(
            [sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True
        ).stdout.split()
    run_hits, run_misses, reset_hits, reset_misses = map(int, out)
    assert (run_hits, run_misses, reset_hits, reset_misses) == (1, 0, 1, 0)


def test_compiled_false_runs_the_python_loop_with_the_same_trace(monkeypatch):
    """``loop.run(..., compiled=False)`` (the benchmarks' like-for-like switch) takes the
    Python loop, whose trace is the compiled one's bit for bit; anything but a bool is a
    one-line ConfigError naming the argument."""
    sc = presets.get("tuned-circle").with_duration(1.0)
    fast = loop.run(sc, progress=False)

    def refuse(*a, **k):
        raise AssertionError("the compiled loop ran")

    monkeypatch.setattr(loop, "_compiled_run", refuse)
    slow = loop.run(sc, progress=False, compiled=False)
    assert slow.names == fast.names and slow.equal(fast)
    with pytest.raises(ConfigError, match=r"^compiled: expected True or False, got 'no'$"):
        loop.run(sc, compiled="no")

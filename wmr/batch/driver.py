"""The batched closed loop: N runs of one structure stepped together over time.

The per-step path is the compiled loop (:mod:`wmr.kernel`, docs/compiled-loop.md), the one
the single loop runs: :class:`wmr.kernel.runs.IdealRuns` on the ideal plant,
:class:`wmr.kernel.mujoco_runs.MujocoRuns` on MuJoCo (each run its own
:class:`~wmr.plants.mujoco.MujocoPlant`, stepped through MuJoCo's C functions on numba's
threads across runs). So a batched run is its single run bit for bit.

A run that diverges (a non-finite torque, a state outside the plant's envelope, a MuJoCo
warning) is stopped at that step, the others go on; after the batch it is rerun alone
(:func:`wmr.batch.fallback.run_one`), which gives its DivergedError line, its finite partial
trace and that trace's metrics exactly as a single run does. A plug-in controller whose class
has a vectorized form (``batch``: a :class:`wmr.api.BatchController`) runs it on arrays of N
with the compiled plants' half of each step (:mod:`wmr.batch.vectorized`). A batch neither
covers (another plug-in controller, a plug-in observer or law; an actuator other than the
torque source; ``[sensors]``, trajectories whose tables pass
:data:`wmr.kernel.pack.TABLE_BYTES`, a batch form with an actuator delay) runs each run
through the single-run loop instead (``engine = "per-run"``).
"""

from __future__ import annotations

import sys
import time
from collections.abc import Sequence

import numpy as np

from wmr import _validate as V
from wmr.batch.fallback import run_one
from wmr.batch.record import assemble, run_meta
from wmr.batch.result import BatchResult, trace_metrics
from wmr.batch.robots import ideal_robots, mujoco_plants
from wmr.batch.spec import PLANTS, compatible, kept
from wmr.errors import ConfigError
from wmr.kernel.pack import compiled, tables_fit
from wmr.scenario import Scenario

_CHUNK = 2000  # control steps between progress reports and MuJoCo's warning polls


def _progress(progress, total: int):
    """``progress``: None (a tqdm bar on a terminal for big batches), False, True, or a
    callable ``f(done, total)`` [run-steps] -> a callable or None."""
    if callable(progress) and not isinstance(progress, bool):
        return progress, None
    if progress is None:
        progress = sys.stderr.isatty() and total >= 1_000_000
    if not progress:
        return None, None
    from tqdm import tqdm

    bar = tqdm(total=total, desc="batch", unit="step", unit_scale=True, leave=False)
    return (lambda done, _total: bar.update(done - bar.n)), bar


def run(
    scenarios: Sequence[Scenario],
    plant: str = "ideal",
    *,
    keep_traces="none",
    nthread: int | None = None,
    progress=None,
) -> BatchResult:
    """Run ``scenarios`` (one structure: :func:`wmr.batch.compatible`) on ``plant``
    (``"ideal"`` or ``"mujoco"``) together; each run equals its single run
    (:func:`wmr.loop.run`).

    ``keep_traces``: ``"none"`` (metrics only), ``"all"``, an int k (the first k runs) or run
    indices. ``nthread``: the threads across MuJoCo runs (None: every core). ``progress``: a
    callable ``f(done, total)`` in run-steps, True/False for a tqdm bar, None (a bar on a
    terminal for a big batch). A diverged or failed run is a result, never the end of the batch.
    """
    t0 = time.perf_counter()
    scenarios = tuple(scenarios)
    V.choice("plant", plant, PLANTS)
    compatible(scenarios, plant)
    keep = kept(keep_traces, len(scenarios))
    if nthread is not None and (
        isinstance(nthread, bool) or not isinstance(nthread, int) or nthread < 1
    ):
        raise ConfigError(f"nthread: expected an integer >= 1 or None, got {nthread!r}")
    if not scenarios:
        return BatchResult((), [], [], [], {}, plant, "vectorized", 0.0)
    report, bar = _progress(progress, sum(sc.steps for sc in scenarios))
    try:
        # the compiled loop: the paper's controller (eq. 22, or its aware variants) on torque
        # motors (sensors, and reference tables past their bound, exist only in the single
        # loop: per run; a batch form's plants are stepped without an actuator delay)
        sc0 = scenarios[0]
        simple = not sc0.sensors.active and tables_fit(scenarios)
        if plant == "ideal" and simple and compiled(sc0):  # the compiled loop (wmr.kernel)
            result = _compiled_ideal(scenarios, keep, report)
        elif plant == "mujoco" and simple and compiled(sc0) and _mujoco_available():
            result = _compiled_mujoco(scenarios, keep, nthread, report)
        elif (
            simple
            and not sc0.actuator.delay
            and sc0.actuator.kind == "torque"
            and (plant == "ideal" or _mujoco_available())
            and (batched := _batch_form(scenarios, plant, keep, nthread, report)) is not None
        ):  # a plug-in controller's vectorized form (wmr.api.BatchController)
            result = batched
        else:
            result = _per_run(scenarios, plant, keep, report)
    finally:
        if bar is not None:
            bar.close()
    result.wall_s = time.perf_counter() - t0
    return result


def _per_run(scenarios, plant, keep, report) -> BatchResult:
    status, error, metrics, traces = [], [], [], {}
    done, total = 0, sum(sc.steps for sc in scenarios)
    for i, sc in enumerate(scenarios):
        s, e, m, tr = run_one(sc, plant, i in keep)
        status.append(s)
        error.append(e)
        metrics.append(m)
        if tr is not None:
            traces[i] = tr
        done += sc.steps
        if report is not None:
            report(done, total)
    return BatchResult(scenarios, status, error, metrics, traces, plant, "per-run")


def _compiled_ideal(scenarios, keep, report) -> BatchResult:
    """The runs on the ideal plant through the compiled loop (:class:`wmr.kernel.runs.
    IdealRuns`): stepped a chunk of :data:`_CHUNK` steps at a time (progress in between), the
    diverged runs then rerun alone."""
    from wmr.batch.ideal import refused_payloads
    from wmr.kernel.runs import IdealRuns
    from wmr.loop import initial_pose

    plant = ideal_robots(scenarios)
    nominal = [sc.nominal.of(r) for sc, r in zip(scenarios, plant, strict=True)]
    runs = IdealRuns(scenarios, plant, nominal, keep)
    poses = np.array([initial_pose(sc) for sc in scenarios], dtype=float).T
    vel = np.array([[sc.initial.v for sc in scenarios], [sc.initial.omega for sc in scenarios]])
    runs.reset(poses, vel, refused_payloads(scenarios, [r.m_v for r in plant]))
    _step_chunks(runs, report)
    return _results(scenarios, runs, "ideal", keep, plant, nominal, lambda i: {"plant": "ideal"})


def _batch_form(scenarios, plant, keep, nthread, report) -> BatchResult | None:
    """The runs through their controller's batch form (:mod:`wmr.batch.vectorized`), or None
    where it has none or gives way."""
    from wmr.batch import vectorized

    out = vectorized.run(scenarios, plant, keep, nthread, report)
    if out is None:
        return None
    return BatchResult(scenarios, *out, plant, "vectorized")


def _mujoco_available() -> bool:
    from wmr.kernel.mujoco_runs import available

    return available()


def _compiled_mujoco(scenarios, keep, nthread, report) -> BatchResult:
    """The runs on MuJoCo through the compiled loop (:class:`wmr.kernel.mujoco_runs.
    MujocoRuns`): each run its own plant, built from its robot's model
    (:func:`wmr.batch.robots.mujoco_plants`), the runs on ``nthread`` of numba's threads, the
    diverged runs then rerun alone."""
    from wmr.kernel.mujoco_runs import MujocoRuns
    from wmr.loop import initial_pose

    plants, refused = mujoco_plants(scenarios)
    robots = [p.robot for p in plants]
    nominal = [sc.nominal.of(r) for sc, r in zip(scenarios, robots, strict=True)]
    runs = MujocoRuns(scenarios, plants, nominal, keep, nthread=nthread)
    poses = np.array([initial_pose(sc) for sc in scenarios], dtype=float).T
    vel = np.array([[sc.initial.v for sc in scenarios], [sc.initial.omega for sc in scenarios]])
    runs.reset(poses, vel)
    runs.status[refused] = 0
    _step_chunks(runs, report)
    enc = {i: (p._half_r, p._r_over_2R) for i, p in enumerate(plants)}
    return _results(
        scenarios, runs, "mujoco", keep, robots, nominal, lambda i: plants[i].metadata(), enc
    )


def _step_chunks(runs, report) -> None:
    """Step ``runs`` to their end, :data:`_CHUNK` steps at a time (progress in between)."""
    n, steps = runs.n, runs.steps
    sub = runs.noise_block or _CHUNK
    for chunk in range(0, steps + 1, _CHUNK):
        for k0 in range(chunk, min(steps + 1, chunk + _CHUNK), sub):
            runs.advance(k0, min(steps + 1, chunk + _CHUNK, k0 + sub))
        if (runs.status >= 0).all():
            break
        if report is not None:
            report(n * min(steps, chunk + _CHUNK), n * steps)


def _results(scenarios, runs, plant, keep, robots, nominal, plant_meta, encoders=None):
    """The batch's result from the compiled ``runs``: the failed runs rerun alone (their
    single run's DivergedError line, partial trace and its metrics), the kept runs' traces."""
    from wmr.kernel.pack import controller_metadata

    status, error, metric_list, traces = [], [], [], {}
    lean = runs.all_metrics()  # every run's, at once (the kept and the failed runs': below)
    for i, sc in enumerate(scenarios):
        if runs.status[i] >= 0:  # rerun alone: the single run's DivergedError and partial trace
            s, e, mt, tr = run_one(sc, plant, i in keep)
        else:
            s, e, tr = "completed", None, None
            if i in keep:
                meta = run_meta(sc, robots[i], controller_metadata(sc), plant_meta(i))
                enc = None if encoders is None else encoders[i]
                tr = assemble(runs.signals(i), nominal[i], meta, enc)
                mt = trace_metrics(tr)
            else:
                mt = lean[i]
        status.append(s)
        error.append(e)
        metric_list.append(mt)
        if tr is not None:
            traces[i] = tr
    return BatchResult(scenarios, status, error, metric_list, traces, plant, "vectorized")

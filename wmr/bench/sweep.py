"""wmr bench section ``sweep``: a sweep's throughput on one worker, on every core, and on a Dask
LocalCluster (:mod:`wmr.sweep`), each measured in the same section.

The workload is one sweep of ``paper-velocity`` on the ideal plant (controller.kp drawn per
run), cut into :data:`TASKS` batches of :data:`BATCH` runs (fixed, so every executor runs the
same batches: the speedup measures the executors, not the batching). Timed: submitting every
batch through the executor and collecting every outcome (:func:`wmr.sweep.worker.run_batch`,
the sweep's compute; the table and the figures are written once per sweep and not counted).
Each pool is started and warmed up (a first task per worker imports wmr and MuJoCo) before
it is timed; its start-up time is reported beside it. Rates are best of ``repeat``, the
executors interleaved so that each sees the same machine load. Target: all cores >= 1.8x one
worker on 2 cores. Beside each rate: the mean task time on its worker and the busy fraction
(task time over workers x wall time: what the executor leaves idle), and the load average
before the section, since other processes on the cores show up as a lower speedup and
longer tasks, not as idle time.
"""

from __future__ import annotations

import os
import time

DURATION = 2.0  # [s] per run: 2000 control steps
BATCH = 64
TASKS = 16
SPEEDUP_TARGET = 1.8


def _workload():
    from wmr.scenario import presets
    from wmr.sweep import expand, spec
    from wmr.sweep.worker import batching

    sc = presets.get("paper-velocity").with_duration(DURATION)
    sp = spec.build(
        sc, [], ["controller.kp=loguniform(1, 20)"], samples=BATCH * TASKS, seed=0, batch_size=BATCH
    )
    runs = expand.expand(sp)
    batches = expand.plan(sp, runs, batching())
    return sp, runs, batches


def _tasks(sp, runs, batches):
    from wmr.sweep.worker import Task

    return [
        Task(b.id, b.indices, tuple(runs[i].scenario for i in b.indices), sp.plant) for b in batches
    ]


def _drain(executor, tasks) -> tuple[float, float]:
    """(wall time [s] to run ``tasks`` on ``executor`` and collect every outcome, the sum of
    the tasks' own wall times on their workers [s])."""
    from wmr.sweep.worker import run_batch

    t0 = time.perf_counter()
    futures = [executor.submit(run_batch, t) for t in tasks]
    busy = 0.0
    for f in executor.as_completed(futures):
        out = f.result()
        if any(s != "completed" for s in out.status):
            raise RuntimeError(f"benchmark sweep: batch {out.batch}: {out.error[0]}")
        busy += out.wall
    return time.perf_counter() - t0, busy


def _started(make, tasks) -> tuple[object, float]:
    """An executor from ``make()``, warmed up by one small task per worker; its start-up time
    [s] (the pool or cluster, and the workers' first imports)."""
    from dataclasses import replace

    t0 = time.perf_counter()
    ex = make()
    warm = replace(tasks[0], indices=tasks[0].indices[:1], scenarios=tasks[0].scenarios[:1])
    _drain(ex, [warm] * (2 * ex.workers))  # (each worker gets one: the first is slow)
    return ex, time.perf_counter() - t0


def bench_sweep(repeat: int) -> dict:
    try:
        from wmr.sweep import executors as E
    except ImportError as exc:
        return {"sweep": f"skipped: {exc}"}
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else None  # other sessions' work
    sp, runs, batches = _workload()
    cores = E.cpu_count()
    out = {
        "sweep_runs": len(runs),
        "sweep_batch_size": BATCH,
        "sweep_tasks": len(batches),
        "sweep_run_steps_per_run": sp.scenario.steps,
        "sweep_cores": cores,
    }
    pools = {"1_worker": E.InlineExecutor}
    if cores > 1:
        pools["all_cores"] = lambda: E.ProcessExecutor(cores)
    try:
        import distributed  # noqa: F401

        pools["dask_local"] = lambda: E.DaskExecutor(None, cores)
    except ImportError:
        out["sweep_dask"] = "skipped: dask.distributed not installed (pip install -e '.[cluster]')"
    tasks = _tasks(sp, runs, batches)
    started = {}
    try:
        for name, make in pools.items():
            started[name] = (*_started(make, tasks), tasks)
            out[f"sweep_{name}_start_s"] = started[name][1]
        best = {name: (float("inf"), 0.0) for name in started}
        for _ in range(repeat):
            for name, (ex, _, tasks) in started.items():
                best[name] = min(best[name], _drain(ex, tasks))
    finally:
        for ex, _, _ in started.values():
            ex.close()
    one = len(runs) / best["1_worker"][0]
    out["sweep_1_worker_runs_per_s"] = one
    for name in ("all_cores", "dask_local"):
        if name in best:
            rate = len(runs) / best[name][0]
            out[f"sweep_{name}_runs_per_s"] = rate
            out[f"sweep_{name}_speedup"] = rate / one
    out["sweep_speedup_target"] = SPEEDUP_TARGET
    for name, (wall, busy) in best.items():
        # a task's wall time on its worker: longer than on one worker when the cores are shared
        # with other load; busy / (workers x wall) < 1 is the executor's own idle time
        out[f"sweep_{name}_mean_task_s"] = busy / len(batches)
        out[f"sweep_{name}_busy_fraction"] = busy / (started[name][0].workers * wall)
    if hasattr(os, "getloadavg"):
        out["sweep_load_average_before"] = load
    return out

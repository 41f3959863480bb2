"""Running the suite: every (task, plant, contestant) on the batch engine, locally or on Dask.

Each run is one batch of one (:func:`wmr.batch.run`, which runs the paper's controller on the
compiled loop where it applies and every other controller through its single-run loop):
a run's scores never depend on which other runs are in the evaluation, how many workers
there are or in which order they finish, so a rerun gives the same table bit for bit (and a
task's row is the same in a run of ``--tasks`` that task alone). The runs go through the
executors of ``wmr sweep`` (:mod:`wmr.sweep.executors`: in this process, local processes,
or a Dask cluster), each worker scoring its run's trace and returning the row only.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

from wmr.errors import one_line
from wmr.evaluate.contestants import Contestant
from wmr.evaluate.score import row
from wmr.evaluate.suite import Task
from wmr.scenario import Scenario


@dataclass(frozen=True)
class Run:
    """One run of the evaluation: ``task`` on ``plant`` by ``controller``; ``scenario`` is
    the task's with the contestant's controller (plain picklable data)."""

    index: int
    task: str
    plant: str
    controller: str
    scenario: Scenario


def plan(
    tasks: Sequence[Task],
    plants: Sequence[str],
    contestants: Sequence[Contestant],
    scale: float = 1.0,
) -> list[Run]:
    """The runs, in the table's order: task, then plant (each task's own plants among
    ``plants``), then contestant."""
    runs = []
    for task in tasks:
        sc = task.scenario(scale)
        for plant in (p for p in plants if p in task.plants):
            for c in contestants:
                runs.append(Run(len(runs), task.name, plant, c.name, c.apply(sc)))
    return runs


def keys(run: Run) -> dict:
    return {"task": run.task, "plant": run.plant, "controller": run.controller}


def simulate(run: Run, keep: bool = False):
    """``(row, trace or None)`` of ``run``: its batch of one on the batch engine, scored
    (:func:`wmr.evaluate.score.row`). Never raises for a run that diverges or fails."""
    from wmr import batch
    from wmr.control.plugin_values import FAULTS, what

    try:
        res = batch.run([run.scenario], run.plant, keep_traces="all", nthread=1, progress=False)
    except FAULTS as exc:  # the batch as a whole failed (a plug-in, MuJoCo): the run's row
        return {
            **keys(run),
            **row(
                "failed", f"{type(exc).__name__}: {one_line(what(exc), 300)}", None, run.scenario
            ),
        }, None
    trace = res.traces.get(0)
    error = None if res.error[0] is None else one_line(res.error[0], 300)
    return {**keys(run), **row(res.status[0], error, trace, run.scenario)}, (
        trace if keep else None
    )


def score_run(run: Run) -> dict:
    """The row of ``run`` (what a worker returns: no trace crosses the wire)."""
    return simulate(run)[0]


def evaluate(runs: Sequence[Run], executor, progress: Callable[[dict], None] | None = None):
    """The rows of ``runs`` in their order, through ``executor`` (:mod:`wmr.sweep.executors`);
    ``progress(row)`` after each run finishes. Returns ``(rows, wall [s])``."""
    t0 = time.perf_counter()
    futures = {executor.submit(score_run, r): r.index for r in runs}
    rows: dict[int, dict] = {}
    for f in executor.as_completed(list(futures)):
        i = futures[f]
        try:
            rows[i] = f.result()
        except Exception as exc:  # the worker itself was lost: that run's row says so
            r = runs[i]
            why = f"worker: {one_line(exc, 300)}"
            rows[i] = {**keys(r), **row("failed", why, None, r.scenario)}
        if progress is not None:
            progress(rows[i])
    return [rows[r.index] for r in runs], time.perf_counter() - t0

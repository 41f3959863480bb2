"""What runs on a worker: one batch of a sweep through :func:`wmr.batch.run`.

A :class:`Task` is plain, picklable data (frozen scenarios, the plant's name, which traces to
keep); :func:`run_batch` returns an :class:`Outcome` (status, error and metrics of every run,
the kept traces) and never raises for a run that diverges or fails: those are rows with their
error. The same function runs in-process, in a local process pool and on Dask workers.
"""

from __future__ import annotations

import math
import os
import signal
import threading
import time
from dataclasses import dataclass, field

from wmr.control.plugin_values import FAULTS, what
from wmr.errors import one_line


def batching():
    """The batched loop, :mod:`wmr.batch` (imported where it is used: the command's parser
    imports this package)."""
    from wmr import batch

    return batch


@dataclass(frozen=True)
class Task:
    """One batch: run ``indices`` of the sweep with ``scenarios`` on ``plant``; ``keep``: the
    positions in the batch whose traces come back; ``nthread``: MuJoCo batch threads."""

    batch: int
    indices: tuple[int, ...]
    scenarios: tuple
    plant: str
    keep: tuple[int, ...] = ()
    nthread: int | None = None


@dataclass
class Outcome:
    """The result of a :class:`Task`, one entry per run in batch order. ``wall``: the task's
    time on the worker [s]."""

    batch: int
    indices: tuple[int, ...]
    status: list[str]
    error: list[str | None]
    metrics: list[dict]
    traces: dict = field(default_factory=dict)  # position -> Trace
    wall: float = 0.0

    @classmethod
    def failed(cls, task: Task, why: str, wall: float = 0.0) -> Outcome:
        """Every run of ``task`` failed with ``why`` (one line)."""
        n = len(task.indices)
        return cls(task.batch, task.indices, ["failed"] * n, [why] * n, [{}] * n, {}, wall)


def _clean(metrics: dict) -> dict:
    """Finite metrics as Python floats (a non-finite one is left out: never NaN in a row)."""
    out = {}
    for k, v in metrics.items():
        try:
            v = float(v)
        except (TypeError, ValueError):
            continue
        if math.isfinite(v):
            out[str(k)] = v
    return out


def run_batch(task: Task) -> Outcome:
    """Run ``task``'s batch; a failure of the batch as a whole fails each of its runs."""
    t0 = time.perf_counter()
    try:
        res = batching().run(
            list(task.scenarios),
            task.plant,
            keep_traces=list(task.keep) if task.keep else "none",
            nthread=task.nthread,
            progress=False,
        )
    # any error of the batch is its rows' error, not the sweep's end; a SystemExit too (a
    # plug-in's sys.exit() is a PluginError where it is called: this is the last line, for
    # one that escaped, which would otherwise end a pool worker's task and then the sweep)
    except FAULTS as exc:
        return Outcome.failed(
            task, f"{type(exc).__name__}: {one_line(what(exc), 300)}", time.perf_counter() - t0
        )
    n = len(task.indices)
    status = [str(s) for s in res.status]
    if len(status) != n or len(res.error) != n or len(res.metrics) != n:
        return Outcome.failed(
            task,
            f"wmr.batch.run returned results for {len(status)} of {n} runs",
            time.perf_counter() - t0,
        )
    errors = [None if e is None else one_line(e, 500) for e in res.error]
    traces = {int(i): t for i, t in (res.traces or {}).items() if int(i) in task.keep}
    return Outcome(
        task.batch,
        task.indices,
        status,
        errors,
        [_clean(m or {}) for m in res.metrics],
        traces,
        time.perf_counter() - t0,
    )


# --- local worker processes ---------------------------------------------------------------


def _watch(parent: int) -> None:
    """Exit when the sweep's process is gone (killed with SIGKILL: nothing tells a pool
    worker, which would otherwise wait for work forever)."""
    while True:
        time.sleep(1.0)
        try:
            os.kill(parent, 0)
        except ProcessLookupError:
            os._exit(1)
        except PermissionError:  # alive, another user's (pid reused): keep going
            pass


def init_worker(parent: int) -> None:
    """Initializer of a local worker process: Ctrl-C goes to the whole process group, but
    only the sweep's process handles it (it cancels the work and stops the pool)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    for s in ("SIGTERM", "SIGHUP"):
        if hasattr(signal, s):
            signal.signal(getattr(signal, s), signal.SIG_DFL)
    threading.Thread(target=_watch, args=(parent,), daemon=True, name="wmr-parent").start()

"""One run of a batch through the single-run loop (:func:`wmr.loop.run`).

Used for a batch whose controller, observer or tracking law has no vectorized form (a
plug-in), whose actuator is a DC motor or delayed, or that has ``[sensors]``: every run goes
through its own loop, one after the other, slower but the single run exactly. The vectorized
batch uses it too for a run that diverged: its finite partial trace (and the metrics of it)
are those of the single run, which diverges at the same step.
"""

from __future__ import annotations

from wmr import errors


def one_line(exc: Exception) -> str:
    """An error's message on one line (:func:`wmr.errors.one_line`; its type if empty)."""
    return errors.one_line(exc) or type(exc).__name__


def run_one(scenario, plant: str, keep: bool):
    """``(status, error, metrics, trace or None)`` of ``scenario`` run alone on ``plant``:
    :func:`wmr.trace.result.simulate`'s :class:`~wmr.trace.result.RunResult` (completed; diverged
    with the DivergedError's line and the partial trace's metrics; or failed: a plug-in that
    raised or misbehaved, any other :class:`~wmr.errors.WmrError`, or a MuJoCo fatal error in
    the simulation), as the batch's columns."""
    from wmr.trace.result import simulate

    r = simulate(scenario, plant, keep_trace=keep, progress=False)
    return r.status, r.error, r.metrics, r.trace

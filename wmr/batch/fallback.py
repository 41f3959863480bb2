"""One run of a batch through the single-run loop (:func:`wmr.loop.run`).

Used for a batch whose controller, observer or tracking law has no vectorized form (a
plug-in), whose actuator is a DC motor or delayed, or that has ``[sensors]``: every run goes
through its own loop, one after the other, slower but the single run exactly. The vectorized
batch uses it too for a run that diverged: its finite partial trace (and the metrics of it)
are those of the single run, which diverges at the same step.
"""

from __future__ import annotations

from wmr import errors
from wmr.batch.result import trace_metrics
from wmr.errors import DivergedError, WmrError


def one_line(exc: Exception) -> str:
    """An error's message on one line (:func:`wmr.errors.one_line`; its type if empty)."""
    return errors.one_line(exc) or type(exc).__name__


def _fatal() -> tuple:
    """MuJoCo's own fatal error (``mju_error`` in a simulation), if MuJoCo is there."""
    try:
        import mujoco
    except ImportError:
        return ()
    return (mujoco.FatalError,)


def run_one(scenario, plant: str, keep: bool):
    """``(status, error, metrics, trace or None)`` of ``scenario`` run alone on ``plant``:
    completed; diverged (the DivergedError's line, the partial trace's metrics); or failed (a
    plug-in that raised or misbehaved, any other :class:`~wmr.errors.WmrError`, or a MuJoCo
    fatal error in the simulation)."""
    from wmr import loop

    try:
        trace = loop.run(scenario, plant, progress=False)
    except DivergedError as exc:
        return "diverged", one_line(exc), trace_metrics(exc.trace), exc.trace if keep else None
    except WmrError as exc:
        return "failed", one_line(exc), {}, None
    except _fatal() as exc:
        return "failed", f"MuJoCo: {one_line(exc)}", {}, None
    return "completed", None, trace_metrics(trace), trace if keep else None

"""The outcome of one run as data: :class:`RunResult`, the same for a single run
(:func:`simulate`) and for each run of a batch (:meth:`wmr.batch.BatchResult.__getitem__`).

:func:`wmr.run` returns the :class:`~wmr.trace.Trace` and raises when a run does not complete
(:class:`~wmr.errors.DivergedError` carrying the partial trace, :class:`~wmr.errors.PluginError`,
:class:`~wmr.errors.ConfigError`); :func:`simulate` runs the same loop and returns what happened
instead: ``status`` ``"completed"``, ``"diverged"`` or ``"failed"``, the one-line ``error``,
the metrics and the trace. A batch's per-run path is this function (:mod:`wmr.batch.fallback`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from wmr.errors import ConfigError, DivergedError, WmrError, one_line

#: What a run ended as: completed; diverged (a non-finite torque, or the plant left its state
#: envelope: :class:`~wmr.errors.DivergedError`); failed (a plug-in raised or misbehaved, bad
#: input found when the run was built, or MuJoCo's own fatal error).
STATUSES = ("completed", "diverged", "failed")


@dataclass(frozen=True)
class RunResult:
    """One run's outcome.

    Attributes:
        scenario: The run's :class:`~wmr.scenario.Scenario`.
        status: One of :data:`STATUSES`.
        error: The one-line reason (None when completed), e.g. ``"diverged at t = 1.2 s:
            ..."``.
        metrics: :func:`wmr.analysis.metrics.compute` of the trace (of the finite partial trace when
            diverged), finite values only; ``{}`` when failed, or for a controller that does not
            record the paper controller's signals.
        trace: The :class:`~wmr.trace.Trace` (the partial one when diverged), or None (failed,
            or not kept).
        plant: The plant's name (``"ideal"``, ``"mujoco"``).
    """

    scenario: object
    status: str
    error: str | None = None
    metrics: dict = field(default_factory=dict)
    trace: object = None
    plant: str = ""

    def __post_init__(self) -> None:
        if self.status not in STATUSES:
            raise ConfigError(
                f"status: {self.status!r} is not one of {', '.join(map(repr, STATUSES))}"
            )
        if (self.error is None) != (self.status == "completed"):
            raise ConfigError("error: a one-line reason exactly when the run did not complete")

    @property
    def ok(self) -> bool:
        """True for a completed run."""
        return self.status == "completed"


def finite_metrics(values: dict) -> dict:
    """``values`` without the non-finite entries (undefined on a short trace, or overflowing):
    a result never holds a NaN."""
    return {k: float(v) for k, v in values.items() if math.isfinite(v)}


def trace_metrics(trace) -> dict:
    """:func:`wmr.analysis.metrics.compute` of ``trace``, finite values only; ``{}`` for no trace or
    a trace without the paper controller's signals (a plug-in controller's)."""
    import numpy as np

    from wmr.analysis import metrics

    if trace is None or len(trace) == 0:
        return {}
    try:
        with np.errstate(all="ignore"):
            return finite_metrics(metrics.compute(trace))
    except KeyError:  # a plug-in controller that records none of e_v, de_v, delta_hat_v ...
        return {}


def _line(exc: BaseException) -> str:
    return one_line(exc) or type(exc).__name__


def _fatal() -> tuple:
    """MuJoCo's own fatal error (``mju_error`` in a simulation), if MuJoCo is there."""
    try:
        import mujoco
    except ImportError:
        return ()
    return (mujoco.FatalError,)


def simulate(
    scenario, plant="ideal", controller=None, *, keep_trace: bool = True, **options
) -> RunResult:
    """Run ``scenario`` as :func:`wmr.loop.run` does (same arguments; ``options`` are its
    ``progress`` and the plant's options) and return the :class:`RunResult` rather than raise
    for a run that does not complete: diverged (the error line, the partial trace and its
    metrics) or failed (any :class:`~wmr.errors.WmrError`, a MuJoCo fatal error).
    ``keep_trace=False`` leaves the trace out (a batch keeps only the traces asked for)."""
    from wmr import loop

    name = plant if isinstance(plant, str) else getattr(plant, "name", type(plant).__name__)
    args = (scenario, plant) if controller is None else (scenario, plant, controller)
    try:
        trace = loop.run(*args, **options)
    except DivergedError as exc:
        return RunResult(
            scenario,
            "diverged",
            _line(exc),
            trace_metrics(exc.trace),
            exc.trace if keep_trace else None,
            name,
        )
    except WmrError as exc:
        return RunResult(scenario, "failed", _line(exc), {}, None, name)
    except _fatal() as exc:
        return RunResult(scenario, "failed", f"MuJoCo: {_line(exc)}", {}, None, name)
    return RunResult(
        scenario, "completed", None, trace_metrics(trace), trace if keep_trace else None, name
    )


__all__ = ["STATUSES", "RunResult", "finite_metrics", "simulate", "trace_metrics"]

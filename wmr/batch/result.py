"""What a batch returns: per run its status, error line, metrics and (if kept) trace."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from wmr.scenario import Scenario
from wmr.trace import Trace

STATUSES = ("completed", "diverged", "failed")


@dataclass
class BatchResult:
    """The outcome of :func:`wmr.batch.run`, one entry per scenario, in order.

    Attributes:
        scenarios: The runs' scenarios.
        status: ``"completed"``, ``"diverged"`` (left the state envelope or produced a
            non-finite torque: see :class:`~wmr.errors.DivergedError`) or ``"failed"`` (a
            plug-in raised or misbehaved: :class:`~wmr.errors.PluginError`).
        error: One line per run (None when completed), e.g. ``"diverged at t = 1.2 s: ..."``.
        metrics: :func:`wmr.analysis.metrics.compute` of each run's trace (of its finite partial
            trace when diverged), finite values only; ``{}`` when failed or when no sample was good.
        traces: Run index -> :class:`~wmr.trace.Trace`, for the runs kept (``keep_traces``).
        plant: ``"ideal"`` or ``"mujoco"``.
        engine: How the batch ran: ``"vectorized"`` (one loop over time on arrays of N) or
            ``"per-run"`` (a plug-in without a vectorized form: the single-run loop per run).
        wall_s: Wall time of the batch [s].
    """

    scenarios: tuple[Scenario, ...]
    status: list[str]
    error: list[str | None]
    metrics: list[dict]
    traces: dict[int, Trace] = field(default_factory=dict)
    plant: str = "ideal"
    engine: str = "vectorized"
    wall_s: float = 0.0

    def __len__(self) -> int:
        return len(self.scenarios)

    @property
    def run_steps(self) -> int:
        """Control steps simulated, summed over the runs (diverged runs count in full)."""
        return sum(sc.steps for sc in self.scenarios)


def finite_metrics(values: dict) -> dict:
    """``values`` without the non-finite entries (undefined on a short trace, or overflowing):
    a result never holds a NaN."""
    return {k: float(v) for k, v in values.items() if math.isfinite(v)}


def trace_metrics(trace: Trace | None) -> dict:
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

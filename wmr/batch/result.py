"""What a batch returns: per run its status, error line, metrics and (if kept) trace."""

from __future__ import annotations

from dataclasses import dataclass, field

from wmr.scenario import Scenario
from wmr.trace import Trace

# a batch's run and a single run are one result type; the metrics of a trace are computed one way
from wmr.trace.result import STATUSES, RunResult, finite_metrics, trace_metrics  # noqa: F401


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

    def __getitem__(self, i: int) -> RunResult:
        """Run ``i`` as a :class:`~wmr.trace.result.RunResult` (its trace None unless kept), as
        :func:`wmr.simulate` returns a single run."""
        if isinstance(i, bool) or not isinstance(i, int) or not -len(self) <= i < len(self):
            raise IndexError(f"run index {i!r} out of range for a batch of {len(self)}")
        i %= len(self)
        return RunResult(
            self.scenarios[i],
            self.status[i],
            self.error[i],
            self.metrics[i],
            self.traces.get(i),
            self.plant,
        )

    @property
    def results(self) -> list[RunResult]:
        """Every run as a :class:`~wmr.trace.result.RunResult`, in order."""
        return [self[i] for i in range(len(self))]

    @property
    def run_steps(self) -> int:
        """Control steps simulated, summed over the runs (diverged runs count in full)."""
        return sum(sc.steps for sc in self.scenarios)

"""Summary figures of a sweep: each metric against each swept parameter, with its spread.

One figure per swept KEY (``sweep-<KEY>.png``), one panel per summary metric
(:data:`SUMMARY_METRICS`). Every completed run is a grey dot; the line is the median and the
band the 10-90 % range of the metric:

* per value, for a grid axis (over the other axes and the draws);
* per bin, for a sampled axis (bins hold equal numbers of runs; the line is drawn at the
  median parameter value of each bin).

Non-numeric values (``observer.kind``) are categories on the x axis, and so are the values
of an axis that takes ``inf`` (``actuator.torque_limit = 1.5, inf``). Diverged and failed runs
are not drawn (the title counts them); the x axis is logarithmic for ``loguniform`` and
``geomspace`` values, the y axis when a metric spans more than two decades.
"""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure

from wmr import plots
from wmr.outputs.pathnames import safe_name
from wmr.outputs.report import COLUMN_UNITS
from wmr.sweep.distributions import LogUniform, toml_value
from wmr.sweep.spec import SampleAxis

SUMMARY_METRICS = {
    "velocity": ("rms_de_v", "rms_de_w", "final_abs_de_v", "final_abs_de_w"),
    "trajectory": ("final_pos_error", "rms_pos_error", "final_abs_theta_e", "rms_de_v"),
}
BAND = (10, 90)  # [%] the spread drawn around the median
MAX_BINS = 12


def _numeric(values) -> bool:
    return all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values)


def _stats(y: np.ndarray) -> tuple[float, float, float]:
    lo, med, hi = np.percentile(y, [BAND[0], 50, BAND[1]])
    return float(lo), float(med), float(hi)


def _log_x(axis, x: np.ndarray) -> bool:
    if isinstance(axis, SampleAxis):
        return isinstance(axis.dist, LogUniform)
    return bool(
        len(x) > 2
        and np.all(x > 0)
        and x.max() / x.min() >= 20
        and np.allclose(np.diff(np.log(np.unique(x))), np.diff(np.log(np.unique(x)))[0], rtol=1e-6)
    )


def _panel(ax, axis, xs: list, y: np.ndarray, metric: str) -> None:
    ax.grid(True, alpha=0.3)
    unit = COLUMN_UNITS.get(metric)
    ax.set_ylabel(f"{metric} [{unit}]" if unit else metric)
    if len(y) == 0:
        ax.text(0.5, 0.5, "no completed run", transform=ax.transAxes, ha="center")
        return
    # categories: non-numeric values, and numbers with an inf (no axis place to draw it at)
    if not _numeric(xs) or not np.all(np.isfinite(np.asarray(xs, float))):
        labels = list(dict.fromkeys(toml_value(v) for v in xs))
        pos = np.array([labels.index(toml_value(v)) for v in xs], float)
        ax.plot(pos, y, ".", color="0.6", markersize=3)
        for i in range(len(labels)):
            lo, med, hi = _stats(y[pos == i])
            ax.errorbar([i], [med], yerr=[[med - lo], [hi - med]], fmt="o", color="C0", capsize=4)
        ax.set_xticks(range(len(labels)), labels)
        return
    x = np.asarray(xs, float)
    ax.plot(x, y, ".", color="0.6", markersize=3, label="runs")
    if isinstance(axis, SampleAxis):
        order = np.argsort(x, kind="stable")
        nbins = int(np.clip(len(x) // 8, 1, MAX_BINS))
        groups = [g for g in np.array_split(order, nbins) if len(g)]
        centers = [float(np.median(x[g])) for g in groups]
        st = [_stats(y[g]) for g in groups]
    else:
        centers = sorted(set(x.tolist()))
        st = [_stats(y[x == c]) for c in centers]
    lo, med, hi = (np.array(s) for s in zip(*st, strict=True))
    ax.fill_between(centers, lo, hi, color="C0", alpha=0.25, label=f"{BAND[0]}-{BAND[1]} %")
    ax.plot(centers, med, "o-", color="C0", markersize=4, label="median")
    if _log_x(axis, x):
        ax.set_xscale("log")
    if np.all(y > 0) and y.max() > 100 * y.min():
        ax.set_yscale("log")


def summary_figures(spec, table) -> dict[str, Figure]:
    """The figures (module docstring) of the results ``table``, by file stem."""
    cols = set(table.column_names)
    metrics = [m for m in SUMMARY_METRICS[spec.scenario.mode] if m in cols]
    if not metrics or not spec.axes:
        return {}
    status = table.column("status").to_pylist()
    ok = np.array([s == "completed" for s in status])
    n_bad = int((~ok).sum())
    figs = {}
    for axis in spec.axes:
        xs_all = table.column(axis.key).to_pylist()
        xs = [v for v, good in zip(xs_all, ok, strict=True) if good]
        fig = Figure(figsize=(7.5, 0.8 + 2.4 * len(metrics)), dpi=plots.DPI, layout="constrained")
        axes = fig.subplots(len(metrics), 1, squeeze=False, sharex="col")[:, 0]
        for ax, metric in zip(axes, metrics, strict=True):
            y = np.array(table.column(metric).to_pylist(), dtype=object)[ok]
            good = np.array([v is not None for v in y], bool)
            _panel(
                ax,
                axis,
                [v for v, g in zip(xs, good, strict=True) if g],
                np.asarray(y[good], float),
                metric,
            )
        what = axis.dist.text if isinstance(axis, SampleAxis) else "grid"
        axes[-1].set_xlabel(f"{axis.key} ({what})")
        if axes[0].get_legend_handles_labels()[0]:
            axes[0].legend(loc="best", fontsize="small")
        note = f"; {n_bad} of {len(status)} runs diverged or failed (not drawn)" if n_bad else ""
        fig.suptitle(
            f"{spec.scenario.name} on the {spec.plant} plant: metrics vs {axis.key}"
            f" (median, {BAND[0]}-{BAND[1]} % band){note}",
            fontsize="medium",
        )
        figs[f"sweep-{safe_name(axis.key)}"] = fig
    return figs

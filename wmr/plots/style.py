"""Shared style and helpers of the figures: sizes, the reference line style, min/max
decimation of long traces, figure and panel builders, and :func:`save`."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from wmr.trace import Trace

MAX_POINTS = 5000  # per plotted line
DPI = 110
REF_STYLE = {"linestyle": "--", "linewidth": 1.2}
_REF_COLOR = "0.25"

Runs = Trace | Sequence[tuple[str, Trace]]


def decimate(t: np.ndarray, y: np.ndarray, max_points: int = MAX_POINTS):
    """``(t, y)`` reduced to at most ~``max_points`` samples, keeping each bucket's min and max
    (in time order) plus the first and last sample, so ripple envelopes and peaks survive."""
    t = np.asarray(t)
    y = np.asarray(y)
    n = len(t)
    if n <= max_points:
        return t, y
    buckets = max(1, (max_points - 2) // 2)
    size = -(-n // buckets)  # ceil
    m = n // size
    body = y[: m * size].reshape(m, size)
    offsets = np.arange(m) * size
    with np.errstate(invalid="ignore"):
        idx = np.concatenate(
            [
                body.argmin(axis=1) + offsets,
                body.argmax(axis=1) + offsets,
                np.arange(m * size, n),
                [0, n - 1],
            ]
        )
    idx = np.unique(idx)
    return t[idx], y[idx]


def _runs(runs: Runs) -> list[tuple[str, Trace]]:
    if isinstance(runs, Trace):
        return [(str(runs.meta.get("plant", "")), runs)]
    runs = list(runs)
    if not runs:
        raise ValueError("no traces to plot")
    return runs


def _label(label: str, what: str, multi: bool) -> str:
    return f"{what} ({label})" if multi and label else what


def _figure(nrows: int, ncols: int = 1, height: float = 2.6, width: float = 7.5):
    fig = Figure(figsize=(width, 0.6 + height * nrows), dpi=DPI, layout="constrained")
    axes = fig.subplots(nrows, ncols, squeeze=False, sharex="col")
    return fig, axes


def _finish(ax, ylabel: str, xlabel: str | None = "time t [s]") -> None:
    ax.set_ylabel(ylabel)
    if xlabel:
        ax.set_xlabel(xlabel)
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize="small")


def _line(ax, t, y, **kw):
    ax.plot(*decimate(t, y), **kw)


def _signal_panel(
    ax, runs, name: str, what: str, ref: str | None = None, ref_what: str = "reference"
) -> None:
    """One signal of every run (colour per run), its reference dashed: once in grey when all
    runs share it (velocity mode), else per run in the run's colour (trajectory commands)."""
    multi = len(runs) > 1
    shared = ref is not None and all(
        np.array_equal(tr[ref], runs[0][1][ref]) and np.array_equal(tr["t"], runs[0][1]["t"])
        for _, tr in runs
    )
    for i, (label, tr) in enumerate(runs):
        color = f"C{i}"
        _line(ax, tr["t"], tr[name], color=color, linewidth=1.0, label=_label(label, what, multi))
        if ref is not None and not shared:
            _line(
                ax, tr["t"], tr[ref], color=color, label=_label(label, ref_what, multi), **REF_STYLE
            )
    if shared:
        tr = runs[0][1]
        _line(ax, tr["t"], tr[ref], color=_REF_COLOR, label=ref_what, **REF_STYLE)


def _title(fig, runs, text: str, paper_fig: str | None) -> None:
    scen = runs[0][1].meta.get("scenario", "")
    head = f"{scen}: {text}" if scen else text
    if paper_fig:
        head += f"  (cf. paper {paper_fig})"
    fig.suptitle(head, fontsize="medium")


def _xy(ax, x, y, **kw):
    n = len(x)
    step = max(1, -(-n // MAX_POINTS))
    idx = np.r_[np.arange(0, n, step), n - 1] if n else np.arange(0)
    ax.plot(x[idx], y[idx], **kw)


def save(fig: Figure, path: str | Path, dpi: int = DPI) -> Path:
    """Write ``fig`` to ``path`` (format from the suffix, PNG by default) and free it."""
    path = Path(path)
    fig.savefig(path, dpi=dpi)
    fig.clear()
    return path

"""Figures of runs: the paper's Figs 2-8, xy paths and observer estimates.

Every function takes a :class:`~wmr.trace.Trace` (or several, as ``[(label, trace), ...]`` to
overlay plants) and returns a :class:`matplotlib.figure.Figure`; :func:`save` writes it.
Figures are built as plain ``Figure`` objects, never through pyplot's figure manager, so no
window opens and nothing accumulates in memory; the Agg backend is selected on import unless
the caller has already imported pyplot (an interactive session keeps its own backend).

Conventions: measured signals solid, reference / true signals dashed; units in axis labels;
long traces are reduced to at most :data:`MAX_POINTS` points per line by min/max decimation,
which keeps the envelope of the paper's 10-20 Hz disturbance ripple visible.

Modules: :mod:`wmr.plots.style` (sizes, decimation, panel helpers, :func:`save`),
:mod:`wmr.plots.run` (figures of runs), :mod:`wmr.plots.paper` (the paper's Figs 2-8),
:mod:`wmr.plots.comparison` (ideal vs MuJoCo) and :mod:`wmr.plots.studies`; every name of
them is re-exported here.
"""

from __future__ import annotations

import sys

import matplotlib

if "matplotlib.pyplot" not in sys.modules:
    matplotlib.use("Agg")

from wmr.plots.comparison import (  # noqa: E402
    observer_compare,
    plant_difference,
)
from wmr.plots.paper import (  # noqa: E402
    PAPER_FIGURES,
    paper_figures,
)
from wmr.plots.run import (  # noqa: E402, F401
    _differs,
    _torque_limits,
    heading_error,
    observer,
    path,
    position_errors,
    run_figures,
    torques,
    velocities,
    velocity,
    velocity_errors,
)
from wmr.plots.studies import (  # noqa: E402, F401
    _OBS_COLORS,
    _PLANT_MARKERS,
    _VARIANT_COLORS,
    noise_bars,
    noise_sensors,
    rejection,
    rejection_ratio,
    saturation,
)
from wmr.plots.style import (  # noqa: E402, F401
    _REF_COLOR,
    DPI,
    MAX_POINTS,
    REF_STYLE,
    Runs,
    _figure,
    _finish,
    _label,
    _line,
    _runs,
    _signal_panel,
    _title,
    _xy,
    decimate,
    save,
)

__all__ = [
    "DPI",
    "MAX_POINTS",
    "PAPER_FIGURES",
    "REF_STYLE",
    "Runs",
    "decimate",
    "heading_error",
    "noise_bars",
    "noise_sensors",
    "observer",
    "observer_compare",
    "paper_figures",
    "path",
    "plant_difference",
    "position_errors",
    "rejection",
    "rejection_ratio",
    "run_figures",
    "saturation",
    "save",
    "torques",
    "velocities",
    "velocity",
    "velocity_errors",
]

"""Figures of the model-mismatch study (:mod:`wmr.studies.mismatch`): errors against the
nominal/true inertia ratio, measured beside predicted, and the stability boundary."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from matplotlib.figure import Figure

from wmr.plots.studies import _OBS_COLORS, _PLANT_MARKERS
from wmr.plots.style import _figure

_PANELS = (
    ("steady_error", "steady error mean |e'|", True),
    ("ripple", "ripple |e'| at f_d", True),
    ("settling_time", "settling time [s]", False),
)


def mismatch_errors(rows: Sequence[dict], disturbance: str = "paper") -> Figure:
    """Steady error, ripple and settling time (rows) per channel (columns) against the ratio
    q = nominal/true, with ``disturbance``: markers measured (o ideal, x MuJoCo), dashed lines
    the sampled loop's prediction; an unstable prediction has no point (no steady state)."""
    fig, ax = _figure(3, 2, height=2.8, width=11.0)
    sel = [r for r in rows if r["disturbance"] == disturbance]
    observers = list(dict.fromkeys(r["observer"] for r in sel))
    plants = list(dict.fromkeys(r["plant"] for r in sel))
    for j, ch in enumerate(("v", "omega")):
        unit = "m/s" if ch == "v" else "rad/s"
        for i, (key, label, log) in enumerate(_PANELS):
            a = ax[i, j]
            for kind in observers:
                color = _OBS_COLORS.get(kind, "k")
                for k, plant in enumerate(plants):
                    cell = sorted(
                        (
                            r
                            for r in sel
                            if (r["observer"], r["channel"], r["plant"]) == (kind, ch, plant)
                        ),
                        key=lambda r: r["ratio"],
                    )
                    if not cell:
                        continue
                    q = [r["ratio"] for r in cell]
                    y = np.array([r[key] for r in cell], dtype=float)
                    a.plot(
                        q,
                        np.where(y > 0, y, np.nan) if log else y,
                        _PLANT_MARKERS.get(plant, "s"),
                        color=color,
                        fillstyle="none",
                        label=f"{kind} ({plant})",
                    )
                    if k == 0:  # the prediction does not depend on the plant
                        p = np.array([r[key + "_pred"] for r in cell], dtype=float)
                        a.plot(
                            q,
                            np.where(p > 0, p, np.nan) if log else p,
                            "--",
                            color=color,
                            linewidth=0.9,
                        )
            a.set_xscale("log")
            if log:
                a.set_yscale("log")
            a.set_ylabel(label if key == "settling_time" else f"{label} [{unit}]")
            a.grid(True, alpha=0.3, which="both")
            if i == 0:
                a.set_title(f"m_{'v' if ch == 'v' else 'w'} mismatch, {ch} channel")
            if i == len(_PANELS) - 1:
                a.set_xlabel("nominal / true inertia q [-]")
    ax[0, 0].legend(loc="best", fontsize="x-small", ncol=2)
    return fig


def mismatch_boundary(cfg, bsum: Sequence[dict], curves: dict) -> Figure:
    """The predicted spectral radius against q per observer (one panel per channel), the
    predicted boundaries (vertical dotted) and the measured runs nearest it: the last
    completed (o) and the first diverged (x)."""
    fig, ax = _figure(1, 2, height=3.8, width=11.0)
    for j, ch in enumerate(("v", "omega")):
        a = ax[0, j]
        for (kind, c), (q, rho) in curves.items():
            if c != ch:
                continue
            color = _OBS_COLORS.get(kind, "k")
            a.plot(q, rho, "-", color=color, linewidth=1.0, label=kind)
        for b in bsum:
            if b["channel"] != ch or not b["plant"]:
                continue
            color = _OBS_COLORS.get(b["observer"], "k")
            a.axvline(b["boundary_pred"], color=color, linestyle=":", linewidth=0.9)
            a.plot([b["last_completed"]], [1.0], "o", color=color, fillstyle="none")
            a.plot([b["first_diverged"]], [1.0], "x", color=color)
        a.axhline(1.0, color="0.5", linewidth=0.8)
        a.set_xscale("log")
        a.set_yscale("log")
        a.set_ylim(0.998, None)
        a.set_xlabel("nominal / true inertia q [-]")
        a.set_ylabel("spectral radius rho [-]")
        a.set_title(f"{ch} channel (o completed, x diverged, unlimited torque)")
        a.grid(True, alpha=0.3, which="both")
        a.legend(loc="best", fontsize="small")
    return fig

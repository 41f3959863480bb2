"""The evaluation's figures (house style of :mod:`wmr.plots`): per task, the RMS position
error of every controller on each plant (failed runs marked); an overview of the ranks
(tasks x controllers); and the paths of the best and the worst run."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from matplotlib.figure import Figure

from wmr.plots.style import DPI, _figure


def task_bars(task: str, rows: Sequence[dict]) -> Figure:
    """RMS position error per controller of ``task``, one bar group per plant (log axis);
    a failed run's bar is hatched and labelled with its status."""
    mine = [r for r in rows if r["task"] == task]
    controllers = list(dict.fromkeys(r["controller"] for r in mine))
    plants = list(dict.fromkeys(r["plant"] for r in mine))
    fig, ax = _figure(1, 1, height=3.4, width=max(6.0, 1.1 * len(controllers) + 2.0))
    a = ax[0, 0]
    width = 0.8 / len(plants)
    x = np.arange(len(controllers))
    for g, plant in enumerate(plants):
        for n, name in enumerate(controllers):
            r = next((r for r in mine if r["plant"] == plant and r["controller"] == name), None)
            if r is None:
                continue
            v = r["rms_pos_error"]
            pos = x[n] + (g - (len(plants) - 1) / 2) * width
            failed = r["status"] != "completed"
            if math.isfinite(v) and v > 0:
                a.bar(
                    pos,
                    v,
                    width,
                    color=f"C{g}",
                    hatch="//" if failed else None,
                    alpha=0.5 if failed else 1.0,
                    label=plant if n == 0 else None,
                )
            if failed:
                a.annotate(
                    r["status"],
                    (pos, 0.02),
                    xycoords=("data", "axes fraction"),
                    ha="center",
                    rotation=90,
                    fontsize="x-small",
                    color="C3",
                )
    a.set_yscale("log")
    a.set_xticks(x, controllers, rotation=20)
    a.set_ylabel("rms position error [m]")
    a.grid(True, axis="y", which="both", alpha=0.3)
    a.legend(loc="best", fontsize="small")
    fig.suptitle(f"task {task}: rms position error per controller", fontsize="medium")
    return fig


def overview(rows: Sequence[dict]) -> Figure:
    """The rank of every controller (columns) on every task and plant (rows), annotated with
    the rms position error [m] or the failure."""
    controllers = list(dict.fromkeys(r["controller"] for r in rows))
    cases = list(dict.fromkeys((r["task"], r["plant"]) for r in rows))
    grid = np.full((len(cases), len(controllers)), np.nan)
    fig = Figure(
        figsize=(2.0 + 1.2 * len(controllers), 1.2 + 0.32 * len(cases)),
        dpi=DPI,
        layout="constrained",
    )
    ax = fig.subplots()
    for r in rows:
        i, j = cases.index((r["task"], r["plant"])), controllers.index(r["controller"])
        grid[i, j] = r["rank"]
        text = f"{r['rms_pos_error']:.3g}" if r["status"] == "completed" else r["status"]
        ax.text(j, i, text, ha="center", va="center", fontsize="x-small")
    im = ax.imshow(grid, cmap="RdYlGn_r", aspect="auto", vmin=1, vmax=max(2, len(controllers)))
    ax.set_xticks(range(len(controllers)), controllers, rotation=20)
    ax.set_yticks(range(len(cases)), [f"{t} [{p}]" for t, p in cases], fontsize="small")
    fig.colorbar(im, ax=ax, label="rank (1 = lowest rms position error)")
    fig.suptitle(
        "wmr evaluate: rank per task and plant (cell: rms position error [m])", fontsize="medium"
    )
    return fig


def best_and_worst(ranked: Sequence[dict]) -> dict[str, dict]:
    """``{"best": row, "worst": row}``: the completed run of least rms position error, and
    the worst run: the earliest failure among the failed runs that have a path (diverged or
    left the arena), else the completed run of largest rms position error. Ties: the first in
    table order."""
    done = [r for r in ranked if r["status"] == "completed"]
    failed = [r for r in ranked if r["status"] != "completed" and math.isfinite(r["failed_at"])]
    out = {}
    if done:
        out["best"] = min(done, key=lambda r: r["rms_pos_error"])
    if failed:
        out["worst"] = min(failed, key=lambda r: r["failed_at"])
    elif done:
        out["worst"] = max(done, key=lambda r: r["rms_pos_error"])
    return out

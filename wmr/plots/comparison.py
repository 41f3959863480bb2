"""Ideal vs MuJoCo comparison figures (wmr.analysis.compare): observer estimates against the
effective disturbance, and the difference between the two plants."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from matplotlib.figure import Figure

from wmr.plots.style import REF_STYLE, _figure, _finish, _line
from wmr.trace import Trace


def observer_compare(runs: Sequence[tuple[str, Trace, dict]], window: float = 0.5) -> Figure:
    """delta_hat of each run (solid) against its effective lumped disturbance (dashed, same
    colour; :func:`wmr.analysis.responses.effective_disturbance`), per channel: whole run (left) and
    the final ``window`` seconds (right). ``runs``: ``[(label, trace, {"v": dbar_v, "omega":
    dbar_w}), ...]``."""
    fig, ax = _figure(2, 2, width=10.5)
    rows = (
        ("v", "delta_hat_v", "forward channel [N]"),
        ("omega", "delta_hat_w", "yaw channel [N m]"),
    )
    for r, (ch, est, ylabel) in enumerate(rows):
        for c in range(2):
            a = ax[r, c]
            for i, (label, tr, eff) in enumerate(runs):
                t = tr["t"]
                mask = slice(None) if c == 0 else t >= t[-1] - window
                _line(
                    a,
                    t[mask],
                    tr[est][mask],
                    color=f"C{i}",
                    linewidth=1.0,
                    label=f"delta_hat ({label})",
                )
                _line(
                    a,
                    t[mask],
                    eff[ch][mask],
                    color=f"C{i}",
                    alpha=0.7,
                    label=f"effective delta ({label})",
                    **REF_STYLE,
                )
            _finish(a, ylabel if c == 0 else "", "time t [s]" if r == 1 else None)
    ax[0, 0].set_title("whole run", fontsize="small")
    ax[0, 1].set_title(f"final {window:g} s", fontsize="small")
    scen = runs[0][1].meta.get("scenario", "")
    fig.suptitle(
        f"{scen}: observer estimate vs effective lumped disturbance dbar = tau - m de'/dt",
        fontsize="medium",
    )
    return fig


def plant_difference(ideal: Trace, mujoco: Trace) -> Figure:
    """MuJoCo minus ideal: v, omega and (both plants' P) xy distance over time."""
    fig, ax = _figure(3, height=2.2)
    t = ideal["t"]
    _line(
        ax[0, 0], t, mujoco["v"] - ideal["v"], color="C0", linewidth=1.0, label="v (mujoco - ideal)"
    )
    _finish(ax[0, 0], "dv [m/s]", None)
    _line(
        ax[1, 0],
        t,
        mujoco["omega"] - ideal["omega"],
        color="C1",
        linewidth=1.0,
        label="omega (mujoco - ideal)",
    )
    _finish(ax[1, 0], "domega [rad/s]", None)
    _line(
        ax[2, 0],
        t,
        np.hypot(mujoco["x"] - ideal["x"], mujoco["y"] - ideal["y"]),
        color="C2",
        linewidth=1.0,
        label="|xy (mujoco) - xy (ideal)|",
    )
    _finish(ax[2, 0], "position difference [m]")
    fig.suptitle(f"{ideal.meta.get('scenario', '')}: MuJoCo minus ideal plant", fontsize="medium")
    return fig

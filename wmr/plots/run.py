"""Figures of one run or of runs overlaid: velocities, torques, tracking errors, the xy path,
the observer estimate, and :func:`run_figures` (the set a run writes)."""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure

from wmr.plots.style import (
    _REF_COLOR,
    DPI,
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
)
from wmr.trace import Trace


def velocities(runs: Runs, paper_fig: str | None = "Fig. 2") -> Figure:
    """v and omega against their references (paper Fig. 2; Fig. 6-8 runs: against v_c, w_c)."""
    runs = _runs(runs)
    traj = "x_e" in runs[0][1]
    fig, ax = _figure(2)
    _signal_panel(ax[0, 0], runs, "v", "v", "v_ref", "v_c (eq. 34)" if traj else "v_d")
    _finish(ax[0, 0], "forward velocity v [m/s]", None)
    _signal_panel(
        ax[1, 0], runs, "omega", "omega", "omega_ref", "omega_c (eq. 35)" if traj else "omega_d"
    )
    _finish(ax[1, 0], "angular velocity omega [rad/s]")
    _title(fig, runs, "velocities vs references", paper_fig)
    return fig


def velocity(runs: Runs, channel: str = "v", paper_fig: str | None = None) -> Figure:
    """One velocity channel (``"v"`` or ``"omega"``) against its reference (paper Figs 4, 5)."""
    runs = _runs(runs)
    if channel not in ("v", "omega"):
        raise ValueError(f"channel: {channel!r} is not one of 'v', 'omega'")
    fig, ax = _figure(1, height=3.4)
    if channel == "v":
        _signal_panel(ax[0, 0], runs, "v", "v", "v_ref", "v_d")
        _finish(ax[0, 0], "forward velocity v [m/s]")
        text = "forward velocity v vs v_d"
    else:
        _signal_panel(ax[0, 0], runs, "omega", "omega", "omega_ref", "omega_d")
        _finish(ax[0, 0], "angular velocity omega [rad/s]")
        text = "angular velocity omega vs omega_d"
    _title(fig, runs, text, paper_fig)
    return fig


def _torque_limits(trace: Trace) -> tuple[tuple[float, float], tuple[float, float]] | None:
    """The motor limits at rest ``((lo, hi) right, (lo, hi) left)`` [N m] from ``trace.meta
    ["torque_limit"]`` (a number L for +-L, a pair (lo, hi), or one pair per wheel), or None
    when the trace has none (an unlimited torque source, the paper's)."""
    lim = trace.meta.get("torque_limit")
    if lim is None:
        return None
    try:
        a = np.asarray(lim, dtype=float)
        if a.ndim == 0:
            pair = (-abs(float(a)), abs(float(a)))
            return pair, pair
        if a.shape == (2,):
            return (float(a[0]), float(a[1])), (float(a[0]), float(a[1]))
        if a.shape == (2, 2):
            return (float(a[0, 0]), float(a[0, 1])), (float(a[1, 0]), float(a[1, 1]))
    except (TypeError, ValueError):
        pass
    return None


def _differs(tr: Trace, a: str, b: str) -> bool:
    return a in tr and b in tr and not np.array_equal(tr[a], tr[b])


def torques(runs: Runs, paper_fig: str | None = None) -> Figure:
    """Wheel input torques tau_r, tau_l (paper Figs 3, 8), kept apart: the torque commanded
    (solid), eq. 22's demand before the saturation-aware controller's own limit (dash-dot, where
    it differs from the command), the torque the motors applied (dashed, thin, where it differs)
    and the motor limit at rest (dotted black), from ``trace.meta["torque_limit"]``. A DC
    motor's limit also falls with the wheel speed (its applied curve shows it)."""
    runs = _runs(runs)
    multi = len(runs) > 1
    fig, ax = _figure(2)
    for row, (side, ylabel) in enumerate(
        (("r", "right wheel torque tau_r [N m]"), ("l", "left wheel torque tau_l [N m]"))
    ):
        a = ax[row, 0]
        name = f"tau_{side}"
        _signal_panel(a, runs, name, f"{name} commanded")
        limits_drawn = set()
        for i, (label, tr) in enumerate(runs):
            demand, applied = f"{name}_demand", f"{name}_applied"
            if _differs(tr, demand, name):
                _line(
                    a,
                    tr["t"],
                    tr[demand],
                    color=f"C{i}",
                    linewidth=0.8,
                    linestyle="-.",
                    label=_label(label, f"{name} demanded (eq. 22)", multi),
                )
            if _differs(tr, applied, name):
                _line(
                    a,
                    tr["t"],
                    tr[applied],
                    color=f"C{i}",
                    linewidth=0.6,
                    alpha=0.9,
                    linestyle=(0, (4, 1)),
                    label=_label(label, f"{name} applied", multi),
                )
            lim = _torque_limits(tr)
            if lim is not None:
                lo, hi = lim[row]
                if (lo, hi) not in limits_drawn:
                    limits_drawn.add((lo, hi))
                    a.axhline(
                        hi,
                        color="k",
                        linestyle=":",
                        linewidth=1.0,
                        label=f"motor limit ±{max(abs(lo), abs(hi)):g} N m",
                    )
                    a.axhline(lo, color="k", linestyle=":", linewidth=1.0)
        _finish(a, ylabel, None if row == 0 else "time t [s]")
    _title(fig, runs, "input torques", paper_fig)
    return fig


def velocity_errors(runs: Runs, paper_fig: str | None = None) -> Figure:
    """Velocity tracking errors ``e' = v - v_d`` per channel."""
    runs = _runs(runs)
    fig, ax = _figure(2)
    _signal_panel(ax[0, 0], runs, "de_v", "v - v_d")
    _finish(ax[0, 0], "velocity error de_v [m/s]", None)
    _signal_panel(ax[1, 0], runs, "de_w", "omega - omega_d")
    _finish(ax[1, 0], "yaw-rate error de_w [rad/s]")
    _title(fig, runs, "velocity tracking errors", paper_fig)
    return fig


def position_errors(runs: Runs, paper_fig: str | None = "Fig. 6") -> Figure:
    """Position tracking errors x_e, y_e in the robot frame (eq. 32; paper Fig. 6)."""
    runs = _runs(runs)
    fig, ax = _figure(2)
    _signal_panel(ax[0, 0], runs, "x_e", "x_e")
    _finish(ax[0, 0], "x_e [m]", None)
    _signal_panel(ax[1, 0], runs, "y_e", "y_e")
    _finish(ax[1, 0], "y_e [m]")
    for a in ax[:, 0]:
        a.axhline(0.0, color=_REF_COLOR, **REF_STYLE)
    _title(fig, runs, "position tracking errors (robot frame)", paper_fig)
    return fig


def heading_error(runs: Runs, paper_fig: str | None = "Fig. 7") -> Figure:
    """Heading tracking error theta_e, wrapped to (-pi, pi] (eq. 32; paper Fig. 7)."""
    runs = _runs(runs)
    fig, ax = _figure(1, height=3.4)
    _signal_panel(ax[0, 0], runs, "theta_e", "theta_e")
    ax[0, 0].axhline(0.0, color=_REF_COLOR, **REF_STYLE)
    _finish(ax[0, 0], "theta_e [rad]")
    _title(fig, runs, "angle tracking error", paper_fig)
    return fig


def path(runs: Runs, paper_fig: str | None = None) -> Figure:
    """The robot's xy path (point P) against the reference path, equal axes."""
    runs = _runs(runs)
    multi = len(runs) > 1
    fig = Figure(figsize=(6.0, 6.0), dpi=DPI, layout="constrained")
    ax = fig.subplots()
    for i, (label, tr) in enumerate(runs):
        c = f"C{i}"
        _xy(ax, tr["x"], tr["y"], color=c, linewidth=1.0, label=_label(label, "robot", multi))
        ax.plot(tr["x"][0], tr["y"][0], "o", color=c, label=_label(label, "robot start", multi))
    tr = runs[0][1]
    if "x_r" in tr:
        _xy(ax, tr["x_r"], tr["y_r"], color=_REF_COLOR, label="reference (eq. 31)", **REF_STYLE)
        ax.plot(
            tr["x_r"][0], tr["y_r"][0], "x", color=_REF_COLOR, markersize=8, label="reference start"
        )
    ax.set_aspect("equal", adjustable="datalim")
    _finish(ax, "y [m]", "x [m]")
    _title(fig, runs, "xy path", paper_fig)
    return fig


def observer(trace: Trace, window: float = 0.5) -> Figure:
    """The observer's estimate delta_hat against the true lumped disturbance
    ``delta = d + m v_d'`` per channel: whole run (left) and its final ``window`` seconds
    (right), where the first-order DOB's lag and attenuation of the ripple show."""
    fig, ax = _figure(2, 2, width=10.5)
    t = trace["t"]
    tail = t >= t[-1] - window
    rows = (
        ("v", "delta_v", "delta_hat_v", "forward channel delta_v [N]"),
        ("omega", "delta_w", "delta_hat_w", "yaw channel delta_w [N m]"),
    )
    for r, (_, true, est, ylabel) in enumerate(rows):
        for c, mask in enumerate((slice(None), tail)):
            a = ax[r, c]
            _line(a, t[mask], trace[est][mask], color="C0", linewidth=1.0, label=est)
            _line(
                a, t[mask], trace[true][mask], color=_REF_COLOR, label=f"true {true}", **REF_STYLE
            )
            _finish(a, ylabel if c == 0 else "", "time t [s]" if r == 1 else None)
    ax[0, 1].set_title(f"final {window:g} s", fontsize="small")
    ax[0, 0].set_title("whole run", fontsize="small")
    scen = trace.meta.get("scenario", "")
    plant = trace.meta.get("plant", "")
    fig.suptitle(
        f"{scen} [{plant}]: disturbance observer estimate vs true delta (paper eq. 24)",
        fontsize="medium",
    )
    return fig


def run_figures(trace: Trace) -> dict[str, Figure]:
    """The figures of one run, by file stem: velocities, velocity errors, torques and observer;
    in trajectory mode also the xy path and the pose errors."""
    figs = {}
    if "v_ref" in trace:  # a velocity command: velocity mode, or the paper's controller
        figs["velocities"] = velocities(trace, paper_fig=None)
        figs["velocity_errors"] = velocity_errors(trace)
    figs["torques"] = torques(trace)
    if "x_e" in trace:
        figs["path"] = path(trace)
        figs["position_errors"] = position_errors(trace, paper_fig=None)
        figs["heading_error"] = heading_error(trace, paper_fig=None)
    if "delta_hat_v" in trace:  # an observer's estimate (the paper's controller)
        figs["observer"] = observer(trace)
    return figs

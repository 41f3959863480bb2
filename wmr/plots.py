"""Figures of runs: the paper's Figs 2-8, xy paths and observer estimates.

Every function takes a :class:`~wmr.trace.Trace` (or several, as ``[(label, trace), ...]`` to
overlay plants) and returns a :class:`matplotlib.figure.Figure`; :func:`save` writes it.
Figures are built as plain ``Figure`` objects, never through pyplot's figure manager, so no
window opens and nothing accumulates in memory; the Agg backend is selected on import unless
the caller has already imported pyplot (an interactive session keeps its own backend).

Conventions: measured signals solid, reference / true signals dashed; units in axis labels;
long traces are reduced to at most :data:`MAX_POINTS` points per line by min/max decimation,
which keeps the envelope of the paper's 10-20 Hz disturbance ripple visible.
"""

from __future__ import annotations

import sys
from collections.abc import Callable, Sequence
from pathlib import Path

import matplotlib

if "matplotlib.pyplot" not in sys.modules:
    matplotlib.use("Agg")

import numpy as np  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from wmr.trace import Trace  # noqa: E402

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
        idx = np.concatenate([body.argmin(axis=1) + offsets, body.argmax(axis=1) + offsets,
                              np.arange(m * size, n), [0, n - 1]])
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


def _signal_panel(ax, runs, name: str, what: str, ref: str | None = None,
                  ref_what: str = "reference") -> None:
    """One signal of every run (colour per run), its reference dashed: once in grey when all
    runs share it (velocity mode), else per run in the run's colour (trajectory commands)."""
    multi = len(runs) > 1
    shared = ref is not None and all(np.array_equal(tr[ref], runs[0][1][ref]) and
                                     np.array_equal(tr["t"], runs[0][1]["t"]) for _, tr in runs)
    for i, (label, tr) in enumerate(runs):
        color = f"C{i}"
        _line(ax, tr["t"], tr[name], color=color, linewidth=1.0, label=_label(label, what, multi))
        if ref is not None and not shared:
            _line(ax, tr["t"], tr[ref], color=color, label=_label(label, ref_what, multi),
                  **REF_STYLE)
    if shared:
        tr = runs[0][1]
        _line(ax, tr["t"], tr[ref], color=_REF_COLOR, label=ref_what, **REF_STYLE)


def _title(fig, runs, text: str, paper_fig: str | None) -> None:
    scen = runs[0][1].meta.get("scenario", "")
    head = f"{scen}: {text}" if scen else text
    if paper_fig:
        head += f"  (cf. paper {paper_fig})"
    fig.suptitle(head, fontsize="medium")


def velocities(runs: Runs, paper_fig: str | None = "Fig. 2") -> Figure:
    """v and omega against their references (paper Fig. 2; Fig. 6-8 runs: against v_c, w_c)."""
    runs = _runs(runs)
    traj = "x_e" in runs[0][1]
    fig, ax = _figure(2)
    _signal_panel(ax[0, 0], runs, "v", "v", "v_ref", "v_c (eq. 34)" if traj else "v_d")
    _finish(ax[0, 0], "forward velocity v [m/s]", None)
    _signal_panel(ax[1, 0], runs, "omega", "omega", "omega_ref",
                  "omega_c (eq. 35)" if traj else "omega_d")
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
    for row, (side, ylabel) in enumerate((("r", "right wheel torque tau_r [N m]"),
                                          ("l", "left wheel torque tau_l [N m]"))):
        a = ax[row, 0]
        name = f"tau_{side}"
        _signal_panel(a, runs, name, f"{name} commanded")
        limits_drawn = set()
        for i, (label, tr) in enumerate(runs):
            demand, applied = f"{name}_demand", f"{name}_applied"
            if _differs(tr, demand, name):
                _line(a, tr["t"], tr[demand], color=f"C{i}", linewidth=0.8, linestyle="-.",
                      label=_label(label, f"{name} demanded (eq. 22)", multi))
            if _differs(tr, applied, name):
                _line(a, tr["t"], tr[applied], color=f"C{i}", linewidth=0.6, alpha=0.9,
                      linestyle=(0, (4, 1)), label=_label(label, f"{name} applied", multi))
            lim = _torque_limits(tr)
            if lim is not None:
                lo, hi = lim[row]
                if (lo, hi) not in limits_drawn:
                    limits_drawn.add((lo, hi))
                    a.axhline(hi, color="k", linestyle=":", linewidth=1.0,
                              label=f"motor limit ±{max(abs(lo), abs(hi)):g} N m")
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
        ax.plot(tr["x_r"][0], tr["y_r"][0], "x", color=_REF_COLOR, markersize=8,
                label="reference start")
    ax.set_aspect("equal", adjustable="datalim")
    _finish(ax, "y [m]", "x [m]")
    _title(fig, runs, "xy path", paper_fig)
    return fig


def _xy(ax, x, y, **kw):
    n = len(x)
    step = max(1, -(-n // MAX_POINTS))
    idx = np.r_[np.arange(0, n, step), n - 1] if n else np.arange(0)
    ax.plot(x[idx], y[idx], **kw)


def observer(trace: Trace, window: float = 0.5) -> Figure:
    """The observer's estimate delta_hat against the true lumped disturbance
    ``delta = d + m v_d'`` per channel: whole run (left) and its final ``window`` seconds
    (right), where the first-order DOB's lag and attenuation of the ripple show."""
    fig, ax = _figure(2, 2, width=10.5)
    t = trace["t"]
    tail = t >= t[-1] - window
    rows = (("v", "delta_v", "delta_hat_v", "forward channel delta_v [N]"),
            ("omega", "delta_w", "delta_hat_w", "yaw channel delta_w [N m]"))
    for r, (_, true, est, ylabel) in enumerate(rows):
        for c, mask in enumerate((slice(None), tail)):
            a = ax[r, c]
            _line(a, t[mask], trace[est][mask], color="C0", linewidth=1.0, label=est)
            _line(a, t[mask], trace[true][mask], color=_REF_COLOR, label=f"true {true}",
                  **REF_STYLE)
            _finish(a, ylabel if c == 0 else "", "time t [s]" if r == 1 else None)
    ax[0, 1].set_title(f"final {window:g} s", fontsize="small")
    ax[0, 0].set_title("whole run", fontsize="small")
    scen = trace.meta.get("scenario", "")
    plant = trace.meta.get("plant", "")
    fig.suptitle(f"{scen} [{plant}]: disturbance observer estimate vs true delta "
                 f"(paper eq. 24)", fontsize="medium")
    return fig


def save(fig: Figure, path: str | Path, dpi: int = DPI) -> Path:
    """Write ``fig`` to ``path`` (format from the suffix, PNG by default) and free it."""
    path = Path(path)
    fig.savefig(path, dpi=dpi)
    fig.clear()
    return path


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


# File stem -> (preset, description, figure builder). The builders take [(label, trace), ...].
PAPER_FIGURES: dict[str, tuple[str, str, Callable]] = {
    "fig2_velocities": ("paper-velocity", "Fig. 2: velocities v, omega vs references",
                        lambda r: velocities(r, "Fig. 2")),
    "fig3_torques": ("paper-velocity", "Fig. 3: input torques tau_r, tau_l",
                     lambda r: torques(r, "Fig. 3")),
    "fig4_velocity": ("paper-ramp", "Fig. 4: forward velocity v vs ramp v_d = t",
                      lambda r: velocity(r, "v", "Fig. 4")),
    "fig5_angular_velocity": ("paper-ramp", "Fig. 5: angular velocity omega vs omega_d = 0.5 t",
                              lambda r: velocity(r, "omega", "Fig. 5")),
    "fig6_position_errors": ("paper-circle", "Fig. 6: position tracking errors x_e, y_e",
                             lambda r: position_errors(r, "Fig. 6")),
    "fig7_angle_error": ("paper-circle", "Fig. 7: angle tracking error theta_e",
                         lambda r: heading_error(r, "Fig. 7")),
    "fig8_torques": ("paper-circle", "Fig. 8: input torques tau_r, tau_l",
                     lambda r: torques(r, "Fig. 8")),
}


def paper_figures(runs: dict[str, Sequence[tuple[str, Trace]]]) -> dict[str, Figure]:
    """Paper Figs 2-8 from ``{preset: [(plant, trace), ...]}``; figures whose preset is
    missing are skipped."""
    return {stem: build(runs[preset]) for stem, (preset, _, build) in PAPER_FIGURES.items()
            if runs.get(preset)}


# --- ideal vs MuJoCo comparison and studies (wmr.compare, wmr.studies) -----------------------

def observer_compare(runs: Sequence[tuple[str, Trace, dict]], window: float = 0.5) -> Figure:
    """delta_hat of each run (solid) against its effective lumped disturbance (dashed, same
    colour; :func:`wmr.analysis.effective_disturbance`), per channel: whole run (left) and the
    final ``window`` seconds (right). ``runs``: ``[(label, trace, {"v": dbar_v, "omega":
    dbar_w}), ...]``."""
    fig, ax = _figure(2, 2, width=10.5)
    rows = (("v", "delta_hat_v", "forward channel [N]"),
            ("omega", "delta_hat_w", "yaw channel [N m]"))
    for r, (ch, est, ylabel) in enumerate(rows):
        for c in range(2):
            a = ax[r, c]
            for i, (label, tr, eff) in enumerate(runs):
                t = tr["t"]
                mask = slice(None) if c == 0 else t >= t[-1] - window
                _line(a, t[mask], tr[est][mask], color=f"C{i}", linewidth=1.0,
                      label=f"delta_hat ({label})")
                _line(a, t[mask], eff[ch][mask], color=f"C{i}", alpha=0.7,
                      label=f"effective delta ({label})", **REF_STYLE)
            _finish(a, ylabel if c == 0 else "", "time t [s]" if r == 1 else None)
    ax[0, 0].set_title("whole run", fontsize="small")
    ax[0, 1].set_title(f"final {window:g} s", fontsize="small")
    scen = runs[0][1].meta.get("scenario", "")
    fig.suptitle(f"{scen}: observer estimate vs effective lumped disturbance "
                 f"dbar = tau - m de'/dt", fontsize="medium")
    return fig


def plant_difference(ideal: Trace, mujoco: Trace) -> Figure:
    """MuJoCo minus ideal: v, omega and (both plants' P) xy distance over time."""
    fig, ax = _figure(3, height=2.2)
    t = ideal["t"]
    _line(ax[0, 0], t, mujoco["v"] - ideal["v"], color="C0", linewidth=1.0,
          label="v (mujoco - ideal)")
    _finish(ax[0, 0], "dv [m/s]", None)
    _line(ax[1, 0], t, mujoco["omega"] - ideal["omega"], color="C1", linewidth=1.0,
          label="omega (mujoco - ideal)")
    _finish(ax[1, 0], "domega [rad/s]", None)
    _line(ax[2, 0], t, np.hypot(mujoco["x"] - ideal["x"], mujoco["y"] - ideal["y"]), color="C2",
          linewidth=1.0, label="|xy (mujoco) - xy (ideal)|")
    _finish(ax[2, 0], "position difference [m]")
    fig.suptitle(f"{ideal.meta.get('scenario', '')}: MuJoCo minus ideal plant", fontsize="medium")
    return fig


_OBS_COLORS = {"dob": "C0", "none": "C3", "tde": "C2", "eso": "C1"}
_PLANT_MARKERS = {"ideal": "o", "mujoco": "x"}


def rejection(rows: Sequence[dict], analytic: dict) -> Figure:
    """Rejection study: measured steady ripple |e'|/A (left) and estimation error
    |dbar - delta_hat|/A (right) per channel (rows) against frequency; markers: measured (o
    ideal, x MuJoCo), solid: continuous analytic curve, dotted: exact sampled loop.

    ``analytic``: the curves on a dense frequency grid, ``{observer: {channel:
    {"frequency_hz": f, "continuous": {key: values}, "discrete": {key: values}}}}``
    (:func:`wmr.studies.analytic_curves`)."""
    fig, ax = _figure(2, 2, height=3.4, width=11.0)
    observers = list(dict.fromkeys(r["observer"] for r in rows))
    plants = list(dict.fromkeys(r["plant"] for r in rows))
    for i, ch in enumerate(("v", "omega")):
        for j, (key, ylabel) in enumerate((
                ("ripple", f"ripple |e'|/A [{'m/s per N' if ch == 'v' else 'rad/s per N m'}]"),
                ("estimation", "estimation error |dbar - delta_hat|/A [-]"))):
            a = ax[i, j]
            for kind in observers:
                color = _OBS_COLORS.get(kind, "k")
                curve = analytic.get(kind, {}).get(ch)
                # "none" has no estimate: its estimation "error" is the disturbance itself
                if curve is not None and (kind != "none" or key == "ripple"):
                    f = np.asarray(curve["frequency_hz"])
                    a.loglog(f, np.maximum(curve["continuous"][key], 1e-12), "-", color=color,
                             linewidth=1.0, label=f"{kind} analytic")
                    a.loglog(f, np.maximum(curve["discrete"][key], 1e-12), ":", color=color,
                             linewidth=1.0)
                for plant in plants:
                    sel = sorted((r for r in rows if r["observer"] == kind and r["channel"] == ch
                                  and r["plant"] == plant), key=lambda r: r["frequency_hz"])
                    a.loglog([r["frequency_hz"] for r in sel], [r[key] for r in sel],
                             _PLANT_MARKERS.get(plant, "s"), color=color, markersize=5,
                             fillstyle="none", label=f"{kind} measured ({plant})")
            a.set_ylabel(ylabel)
            a.set_xlabel("disturbance frequency [Hz]" if i == 1 else "")
            a.grid(True, which="both", alpha=0.3)
            a.set_title(f"{ch} channel", fontsize="small")
    handles, labels = ax[0, 0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside lower center", ncol=4, fontsize="x-small")
    fig.suptitle("Disturbance rejection vs frequency: measured (markers) vs analytic (lines; "
                 "dotted: exact sampled loop)", fontsize="medium")
    return fig


def rejection_ratio(rows: Sequence[dict]) -> Figure:
    """Velocity ripple of each observer divided by the plain PD loop's (``none``) at the same
    frequency, plant and channel: below 1 the observer rejects, at 1 only the inertia does."""
    fig, ax = _figure(1, 2, height=3.6, width=11.0)
    observers = [k for k in dict.fromkeys(r["observer"] for r in rows) if k != "none"]
    plants = list(dict.fromkeys(r["plant"] for r in rows))
    for j, ch in enumerate(("v", "omega")):
        a = ax[0, j]
        for kind in observers:
            for plant in plants:
                base = {r["frequency_hz"]: r for r in rows if r["observer"] == "none"
                        and r["channel"] == ch and r["plant"] == plant}
                sel = sorted((r for r in rows if r["observer"] == kind and r["channel"] == ch
                              and r["plant"] == plant and r["frequency_hz"] in base),
                             key=lambda r: r["frequency_hz"])
                if not sel:
                    continue
                a.loglog([r["frequency_hz"] for r in sel],
                         [r["ripple"] / base[r["frequency_hz"]]["ripple"] for r in sel],
                         "-" + _PLANT_MARKERS.get(plant, "s"), color=_OBS_COLORS.get(kind, "k"),
                         fillstyle="none", linewidth=0.8, label=f"{kind} ({plant})")
        a.axhline(1.0, color=_REF_COLOR, **REF_STYLE)
        a.set_xlabel("disturbance frequency [Hz]")
        a.set_ylabel("ripple / ripple without observer [-]")
        a.set_title(f"{ch} channel", fontsize="small")
        a.grid(True, which="both", alpha=0.3)
        a.legend(loc="best", fontsize="x-small")
    fig.suptitle("Ripple reduction by the observer (1 = no rejection: the plant's inertia alone)",
                 fontsize="medium")
    return fig


def noise_bars(rows: Sequence[dict]) -> Figure:
    """Noise study: rms torque and rms estimation error per observer, plant and channel (log).
    The estimation error of ``none`` (no estimate) is not drawn: marked n/a."""
    fig, ax = _figure(1, 2, height=3.6, width=11.0)
    observers = list(dict.fromkeys(r["observer"] for r in rows))
    plants = list(dict.fromkeys(r["plant"] for r in rows))
    groups = [(p, ch) for p in plants for ch in ("v", "omega")]
    width = 0.8 / len(groups)
    x = np.arange(len(observers))
    for j, (key, ylabel) in enumerate((("rms_tau", "rms channel torque [N or N m]"),
                                       ("rms_estimation_error",
                                        "rms(dbar - delta_hat) [N or N m]"))):
        a = ax[0, j]
        missing = set()
        for g, (plant, ch) in enumerate(groups):
            vals = []
            for n, kind in enumerate(observers):
                r = next((r for r in rows if r["observer"] == kind and r["plant"] == plant
                          and r["channel"] == ch), None)
                v = np.nan if r is None or r[key] is None else float(r[key])
                if key == "rms_estimation_error" and kind == "none":
                    v = np.nan  # no estimate, no estimation error
                if not v > 0:  # NaN, 0 or negative: nothing to draw on a log axis
                    v = np.nan
                    missing.add(n)
                vals.append(v)
            a.bar(x + (g - (len(groups) - 1) / 2) * width, vals, width, label=f"{ch} ({plant})")
        a.set_yscale("log")
        a.set_xticks(x, observers)
        for n in sorted(missing):
            text = "n/a\n(no estimate)" if observers[n] == "none" and j == 1 else "n/a"
            a.annotate(text, (x[n], 0.5), xycoords=("data", "axes fraction"), ha="center",
                       va="center", fontsize="small", color="0.35")
        a.set_ylabel(ylabel)
        a.grid(True, axis="y", which="both", alpha=0.3)
        a.legend(loc="best", fontsize="x-small")
    fig.suptitle("Measurement-noise study: torque noise and estimate noise per observer",
                 fontsize="medium")
    return fig


_VARIANT_COLORS = {("none", "scale"): "C3", ("conditional", "scale"): "C2",
                   ("back-calculation", "scale"): "C0", ("back-calculation", "per-wheel"): "C1",
                   ("conditional", "per-wheel"): "C4"}


def saturation(rows: Sequence[dict], limit: float | None = None) -> Figure:
    """Saturation study: final position error (left; a diverged run is drawn at the top,
    marked) and peak demanded wheel torque (right, eq. 22 before any limit) against the
    reference speed, per anti-windup variant (colour) and plant (marker); the motor limit
    dotted."""
    fig, ax = _figure(1, 2, height=3.8, width=11.0)
    variants = list(dict.fromkeys((r["anti_windup"], r["allocation"]) for r in rows))
    plants = list(dict.fromkeys(r["plant"] for r in rows))
    finite = [r["final_pos_error"] for r in rows if r["final_pos_error"] == r["final_pos_error"]
              and r["final_pos_error"] > 0]
    top = 10.0 * max(finite) if finite else 1.0
    for (aw, alloc) in variants:
        color = _VARIANT_COLORS.get((aw, alloc), "k")
        name = aw if aw == "none" else f"{aw} ({alloc})"
        for plant in plants:
            sel = sorted((r for r in rows if r["anti_windup"] == aw and r["allocation"] == alloc
                          and r["plant"] == plant), key=lambda r: r["v_r"])
            if not sel:
                continue
            v = [r["v_r"] for r in sel]
            err = [r["final_pos_error"] if not r["cause"] else np.nan for r in sel]
            mark = _PLANT_MARKERS.get(plant, "s")
            ax[0, 0].semilogy(v, np.maximum(err, 1e-12), "-" + mark, color=color,
                              fillstyle="none", linewidth=0.8, label=f"{name} ({plant})")
            div = [r["v_r"] for r in sel if r["cause"]]
            if div:
                ax[0, 0].semilogy(div, [top] * len(div), "v", color=color, markersize=7,
                                  label=f"{name} ({plant}) diverged")
            ax[0, 1].semilogy(v, [r["peak_demand"] for r in sel], "-" + mark, color=color,
                              fillstyle="none", linewidth=0.8, label=f"{name} ({plant})")
    if limit is not None and limit < float("inf"):
        ax[0, 1].axhline(limit, color="k", linestyle=":", linewidth=1.0,
                         label=f"motor limit {limit:g} N m")
    for a, ylabel in ((ax[0, 0], "final position error |(x_e, y_e)| [m]"),
                      (ax[0, 1], "peak demanded wheel torque (eq. 22) [N m]")):
        a.set_xlabel("reference speed v_r from rest [m/s]")
        a.set_ylabel(ylabel)
        a.grid(True, which="both", alpha=0.3)
        a.legend(loc="best", fontsize="x-small")
    fig.suptitle("Saturation: eq. 22 as it is (none) vs the saturation-aware variants, both "
                 "plants with the same motors", fontsize="medium")
    return fig

"""Figures of the studies (wmr.studies): disturbance rejection, measurement noise and
actuator saturation."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from matplotlib.figure import Figure

from wmr.plots.style import _REF_COLOR, REF_STYLE, _figure

_OBS_COLORS = {"dob": "C0", "none": "C3", "tde": "C2", "eso": "C1"}
_PLANT_MARKERS = {"ideal": "o", "mujoco": "x"}


def rejection(rows: Sequence[dict], analytic: dict) -> Figure:
    """Rejection study: measured steady ripple ``|e'|/A`` (left) and estimation error
    ``|dbar - delta_hat|/A`` (right) per channel (rows) against frequency; markers: measured (o
    ideal, x MuJoCo), solid: continuous analytic curve, dotted: exact sampled loop.

    ``analytic``: the curves on a dense frequency grid, ``{observer: {channel:
    {"frequency_hz": f, "continuous": {key: values}, "discrete": {key: values}}}}``
    (:func:`wmr.studies.analytic_curves`)."""
    fig, ax = _figure(2, 2, height=3.4, width=11.0)
    observers = list(dict.fromkeys(r["observer"] for r in rows))
    plants = list(dict.fromkeys(r["plant"] for r in rows))
    for i, ch in enumerate(("v", "omega")):
        for j, (key, ylabel) in enumerate(
            (
                ("ripple", f"ripple |e'|/A [{'m/s per N' if ch == 'v' else 'rad/s per N m'}]"),
                ("estimation", "estimation error |dbar - delta_hat|/A [-]"),
            )
        ):
            a = ax[i, j]
            for kind in observers:
                color = _OBS_COLORS.get(kind, "k")
                curve = analytic.get(kind, {}).get(ch)
                # "none" has no estimate: its estimation "error" is the disturbance itself
                if curve is not None and (kind != "none" or key == "ripple"):
                    f = np.asarray(curve["frequency_hz"])
                    a.loglog(
                        f,
                        np.maximum(curve["continuous"][key], 1e-12),
                        "-",
                        color=color,
                        linewidth=1.0,
                        label=f"{kind} analytic",
                    )
                    a.loglog(
                        f,
                        np.maximum(curve["discrete"][key], 1e-12),
                        ":",
                        color=color,
                        linewidth=1.0,
                    )
                for plant in plants:
                    sel = sorted(
                        (
                            r
                            for r in rows
                            if r["observer"] == kind and r["channel"] == ch and r["plant"] == plant
                        ),
                        key=lambda r: r["frequency_hz"],
                    )
                    a.loglog(
                        [r["frequency_hz"] for r in sel],
                        [r[key] for r in sel],
                        _PLANT_MARKERS.get(plant, "s"),
                        color=color,
                        markersize=5,
                        fillstyle="none",
                        label=f"{kind} measured ({plant})",
                    )
            a.set_ylabel(ylabel)
            a.set_xlabel("disturbance frequency [Hz]" if i == 1 else "")
            a.grid(True, which="both", alpha=0.3)
            a.set_title(f"{ch} channel", fontsize="small")
    handles, labels = ax[0, 0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside lower center", ncol=4, fontsize="x-small")
    fig.suptitle(
        "Disturbance rejection vs frequency: measured (markers) vs analytic (lines; "
        "dotted: exact sampled loop)",
        fontsize="medium",
    )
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
                base = {
                    r["frequency_hz"]: r
                    for r in rows
                    if r["observer"] == "none" and r["channel"] == ch and r["plant"] == plant
                }
                sel = sorted(
                    (
                        r
                        for r in rows
                        if r["observer"] == kind
                        and r["channel"] == ch
                        and r["plant"] == plant
                        and r["frequency_hz"] in base
                    ),
                    key=lambda r: r["frequency_hz"],
                )
                if not sel:
                    continue
                a.loglog(
                    [r["frequency_hz"] for r in sel],
                    [r["ripple"] / base[r["frequency_hz"]]["ripple"] for r in sel],
                    "-" + _PLANT_MARKERS.get(plant, "s"),
                    color=_OBS_COLORS.get(kind, "k"),
                    fillstyle="none",
                    linewidth=0.8,
                    label=f"{kind} ({plant})",
                )
        a.axhline(1.0, color=_REF_COLOR, **REF_STYLE)
        a.set_xlabel("disturbance frequency [Hz]")
        a.set_ylabel("ripple / ripple without observer [-]")
        a.set_title(f"{ch} channel", fontsize="small")
        a.grid(True, which="both", alpha=0.3)
        a.legend(loc="best", fontsize="x-small")
    fig.suptitle(
        "Ripple reduction by the observer (1 = no rejection: the plant's inertia alone)",
        fontsize="medium",
    )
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
    for j, (key, ylabel) in enumerate(
        (
            ("rms_tau", "rms channel torque [N or N m]"),
            ("rms_estimation_error", "rms(dbar - delta_hat) [N or N m]"),
        )
    ):
        a = ax[0, j]
        missing = set()
        for g, (plant, ch) in enumerate(groups):
            vals = []
            for n, kind in enumerate(observers):
                r = next(
                    (
                        r
                        for r in rows
                        if r["observer"] == kind and r["plant"] == plant and r["channel"] == ch
                    ),
                    None,
                )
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
            a.annotate(
                text,
                (x[n], 0.5),
                xycoords=("data", "axes fraction"),
                ha="center",
                va="center",
                fontsize="small",
                color="0.35",
            )
        a.set_ylabel(ylabel)
        a.grid(True, axis="y", which="both", alpha=0.3)
        a.legend(loc="best", fontsize="x-small")
    fig.suptitle(
        "Measurement-noise study: torque noise and estimate noise per observer", fontsize="medium"
    )
    return fig


_VARIANT_COLORS = {
    ("none", "scale"): "C3",
    ("conditional", "scale"): "C2",
    ("back-calculation", "scale"): "C0",
    ("back-calculation", "per-wheel"): "C1",
    ("conditional", "per-wheel"): "C4",
}


def saturation(rows: Sequence[dict], limit: float | None = None) -> Figure:
    """Saturation study: final position error (left; a diverged run is drawn at the top,
    marked) and peak demanded wheel torque (right, eq. 22 before any limit) against the
    reference speed, per anti-windup variant (colour) and plant (marker); the motor limit
    dotted."""
    fig, ax = _figure(1, 2, height=3.8, width=11.0)
    variants = list(dict.fromkeys((r["anti_windup"], r["allocation"]) for r in rows))
    plants = list(dict.fromkeys(r["plant"] for r in rows))
    finite = [
        r["final_pos_error"]
        for r in rows
        if r["final_pos_error"] == r["final_pos_error"] and r["final_pos_error"] > 0
    ]
    top = 10.0 * max(finite) if finite else 1.0
    for aw, alloc in variants:
        color = _VARIANT_COLORS.get((aw, alloc), "k")
        name = aw if aw == "none" else f"{aw} ({alloc})"
        for plant in plants:
            sel = sorted(
                (
                    r
                    for r in rows
                    if r["anti_windup"] == aw and r["allocation"] == alloc and r["plant"] == plant
                ),
                key=lambda r: r["v_r"],
            )
            if not sel:
                continue
            v = [r["v_r"] for r in sel]
            err = [r["final_pos_error"] if not r["cause"] else np.nan for r in sel]
            mark = _PLANT_MARKERS.get(plant, "s")
            ax[0, 0].semilogy(
                v,
                np.maximum(err, 1e-12),
                "-" + mark,
                color=color,
                fillstyle="none",
                linewidth=0.8,
                label=f"{name} ({plant})",
            )
            div = [r["v_r"] for r in sel if r["cause"]]
            if div:
                ax[0, 0].semilogy(
                    div,
                    [top] * len(div),
                    "v",
                    color=color,
                    markersize=7,
                    label=f"{name} ({plant}) diverged",
                )
            ax[0, 1].semilogy(
                v,
                [r["peak_demand"] for r in sel],
                "-" + mark,
                color=color,
                fillstyle="none",
                linewidth=0.8,
                label=f"{name} ({plant})",
            )
    if limit is not None and limit < float("inf"):
        ax[0, 1].axhline(
            limit, color="k", linestyle=":", linewidth=1.0, label=f"motor limit {limit:g} N m"
        )
    for a, ylabel in (
        (ax[0, 0], "final position error |(x_e, y_e)| [m]"),
        (ax[0, 1], "peak demanded wheel torque (eq. 22) [N m]"),
    ):
        a.set_xlabel("reference speed v_r from rest [m/s]")
        a.set_ylabel(ylabel)
        a.grid(True, which="both", alpha=0.3)
        a.legend(loc="best", fontsize="x-small")
    fig.suptitle(
        "Saturation: eq. 22 as it is (none) vs the saturation-aware variants, both "
        "plants with the same motors",
        fontsize="medium",
    )
    return fig


def noise_sensors(rows: Sequence[dict]) -> Figure:
    """Noise study on the sensor axes (v channel): rms torque per observer against the actuator
    delay (hollow: the loop is predicted unstable) and against the encoder resolution
    (markers: measured; dashed: the white count-error model)."""
    fig, ax = _figure(1, 2, height=3.6, width=11.0)
    observers = list(dict.fromkeys(r["observer"] for r in rows))
    plant = rows[0]["plant"]
    for n, kind in enumerate(observers):
        color = f"C{n}"
        sel = [
            r for r in rows if r["observer"] == kind and r["channel"] == "v" and r["plant"] == plant
        ]
        d = [r for r in sel if r["axis"] == "actuator_delay"]
        a = ax[0, 0]
        a.plot([r["level"] for r in d], [r["rms_tau"] for r in d], "-", color=color, label=kind)
        for r in d:
            a.plot(
                r["level"],
                r["rms_tau"],
                "o",
                color=color,
                mfc=color if r["stable_predicted"] else "none",
            )
        q = [r for r in sel if r["axis"] == "counts_per_rev" and r["level"] is not None]
        a = ax[0, 1]
        a.plot([r["level"] for r in q], [r["rms_tau"] for r in q], "o", color=color, label=kind)
        a.plot(
            [r["level"] for r in q],
            [np.nan if r["rms_tau_predicted"] is None else r["rms_tau_predicted"] for r in q],
            "--",
            color=color,
        )
    ax[0, 0].set_xlabel("actuator delay [control steps]")
    ax[0, 1].set_xlabel("encoder counts per revolution")
    ax[0, 1].set_xscale("log", base=2)
    for a in ax[0]:
        a.set_yscale("log")
        a.set_ylabel("rms tau_v [N]")
        a.grid(True, which="both", alpha=0.3)
        a.legend(loc="best", fontsize="x-small")
    fig.suptitle(
        f"Noise study with sensors ({plant} plant): delay (hollow: predicted unstable) and "
        "quantization (dashed: white count-error model)",
        fontsize="medium",
    )
    return fig

"""The disturbance-rejection sweep (:func:`rejection_study`), its analytic curves and outputs.

**Rejection study** (:func:`rejection_study`): for each observer kind and plant, straight-line
motion (v_d = 1 m/s, omega_d = 0) with ``d_v = A_v sin(w t)``, ``d_w = A_w sin(w t)`` at
log-spaced frequencies; the steady amplitudes of ``e'`` (velocity ripple) and of
``dbar - delta_hat`` (estimation error, :func:`wmr.analysis.responses.effective_disturbance`) are
measured by a least-squares sinusoid fit over an integer number of periods after the transient and
compared with the continuous analytic curves and the exact sampled-loop response
(:mod:`wmr.analysis.responses`).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from wmr.analysis import responses as A
from wmr.outputs.report import json_clean, md_table
from wmr.scenario import Scenario
from wmr.scenario import disturbances as D
from wmr.scenario.params import ObserverParams
from wmr.scenario.tuning import TUNED_GAINS, TUNED_OBSERVER
from wmr.studies.noise import (
    NOISE_TEXT,
    NoiseConfig,
    noise_sensor_lines,
    noise_summary,
    write_noise,
)
from wmr.studies.scenarios import OBSERVERS, STUDY_V, straight_line
from wmr.studies.sensors_report import rejection_sensor_summary, sensors_text, write_sensor_rows
from wmr.studies.writers import _cfg_dict, _g, write_rows


@dataclass(frozen=True)
class RejectionConfig:
    """Settings of the rejection sweep.

    Amplitudes: 5 N on v and 1 N m on omega need at most ~0.13 + 0.17 = 0.3 N m per wheel
    (limit 1.5 N m) and ~5 N of traction (a wheel carries ~40 N at mu = 1): no saturation, no
    slip. Durations: a transient of ``transient_low`` s below 1 Hz (the slowest closed-loop
    pole is zeta wn = 0.42 1/s on omega: e^{-0.42 * 15} < 2e-3) and ``transient_high`` s above
    (the start transient there is a slowly decaying offset that the fit's constant and the
    window's many periods absorb), then a fit window of at least ``min_periods`` periods and
    ``min_window`` s.
    """

    frequencies: tuple[float, ...] = tuple(np.logspace(math.log10(0.05), math.log10(50.0), 13))
    observers: tuple[str, ...] = OBSERVERS
    plants: tuple[str, ...] = ("ideal", "mujoco")
    amplitude_v: float = 5.0  # [N]
    amplitude_w: float = 1.0  # [N m]
    gamma: float = 20.0  # [rad/s] DOB bandwidth
    transient_low: float = 15.0  # [s]
    transient_high: float = 8.0  # [s]
    min_periods: int = 2
    min_window: float = 4.0  # [s]

    def window(self, f: float) -> tuple[float, int]:
        """(transient [s], fit periods) at frequency ``f`` [Hz]."""
        periods = max(self.min_periods, int(math.ceil(self.min_window * f - 1e-9)))
        return (self.transient_low if f < 1.0 else self.transient_high), periods


QUICK_REJECTION = RejectionConfig(
    frequencies=(0.5, 5.0, 50.0), plants=("ideal",), transient_low=8.0
)


def rejection_scenario(f: float, kind: str, cfg: RejectionConfig = RejectionConfig()) -> Scenario:
    """The straight-line run at disturbance frequency ``f`` [Hz] with observer ``kind``."""
    transient, periods = cfg.window(f)
    duration = transient + periods / f
    dist = (
        D.Sinusoid(channel="v", amplitude=cfg.amplitude_v, frequency_hz=f),
        D.Sinusoid(channel="omega", amplitude=cfg.amplitude_w, frequency_hz=f),
    )
    obs = ObserverParams(
        kind=kind, gamma=(cfg.gamma, cfg.gamma), eso_bandwidth=TUNED_OBSERVER.eso_bandwidth
    )
    return straight_line(f"rejection-{kind}-{f:.4g}Hz", duration, dist, observer=obs)


def predictions(kind: str, freqs, robot, cfg: RejectionConfig, dt: float) -> dict:
    """``{channel: {"continuous": {...}, "discrete": {...}}}`` per unit amplitude."""
    out = {}
    for i, ch in enumerate(("v", "omega")):
        m = robot.inertia[i]
        kp, kd = TUNED_GAINS.kp[i], TUNED_GAINS.kd[i]
        kw = dict(gamma=cfg.gamma, eso_bandwidth=TUNED_OBSERVER.eso_bandwidth[i])
        out[ch] = {
            "continuous": A.continuous_response(kind, freqs, m, kp, kd, dt=dt, **kw),
            "discrete": A.discrete_response(kind, freqs, m, kp, kd, dt=dt, **kw),
        }
    return out


def measure_rejection(trace, f: float, periods: int) -> dict[str, dict[str, float]]:
    """Fitted steady amplitudes at ``f`` over the last ``periods`` periods, per channel:
    ``ripple`` ``|e'|`` [m/s, rad/s], ``estimation`` ``|dbar - delta_hat|`` [N, N m], ``torque``
    ``|tau|`` [N, N m], and the largest wheel torque over the window [N m]."""
    t = trace["t"]
    eff = A.effective_disturbance(trace)
    sl = A.fit_window(t, f, periods)
    out = {}
    for ch, (sig, ref, tau, dh, _, _) in A.CHANNEL_KEYS.items():
        de = trace[sig] - trace[ref]
        # dbar_k is the mean over [t_k, t_k+1]: drop the last record (a repeat, no next sample)
        err = (eff[ch] - trace[dh])[:-1]
        out[ch] = {
            "ripple": A.fit_sinusoid(t, de, f, periods)["amplitude"],
            "estimation": A.fit_sinusoid(t[:-1], err, f, periods)["amplitude"],
            "torque": A.fit_sinusoid(t, trace[tau], f, periods)["amplitude"],
        }
    out["max_abs_tau_wheel"] = float(
        max(np.max(np.abs(trace["tau_r"][sl])), np.max(np.abs(trace["tau_l"][sl])))
    )
    out["max_abs_slip_v"] = (
        float(np.max(np.abs(trace["slip_v"][sl]))) if "slip_v" in trace else None
    )
    return out


def rejection_study(cfg: RejectionConfig = RejectionConfig(), progress=None) -> list[dict]:
    """Run the sweep; one row per (plant, observer, channel, frequency). ``progress``: optional
    callable(str) told about every finished run."""
    from wmr import loop
    from wmr.plants import nominal_robot

    rows = []
    freqs = np.asarray(cfg.frequencies, dtype=float)
    robot = nominal_robot()
    for plant in cfg.plants:
        for kind in cfg.observers:
            pred = None
            for j, f in enumerate(freqs):
                sc = rejection_scenario(float(f), kind, cfg)
                if pred is None:
                    pred = predictions(kind, freqs, robot, cfg, sc.control_dt)
                _, periods = cfg.window(float(f))
                trace = loop.run(sc, plant, progress=False)
                meas = measure_rejection(trace, float(f), periods)
                for ch, amp in (("v", cfg.amplitude_v), ("omega", cfg.amplitude_w)):
                    c, d = pred[ch]["continuous"], pred[ch]["discrete"]
                    rows.append(
                        {
                            "plant": plant,
                            "observer": kind,
                            "channel": ch,
                            "frequency_hz": float(f),
                            "amplitude": amp,
                            "duration": sc.duration,
                            "fit_periods": periods,
                            "ripple": meas[ch]["ripple"] / amp,
                            "ripple_continuous": float(c["ripple"][j]),
                            "ripple_discrete": float(d["ripple"][j]),
                            "estimation": meas[ch]["estimation"] / amp,
                            "estimation_continuous": float(c["estimation"][j]),
                            "estimation_discrete": float(d["estimation"][j]),
                            "torque": meas[ch]["torque"] / amp,
                            "torque_discrete": float(d["torque"][j]),
                            "max_abs_tau_wheel": meas["max_abs_tau_wheel"],
                            "max_abs_slip_v": meas["max_abs_slip_v"],
                        }
                    )
                if progress is not None:
                    progress(
                        f"{plant:<6} {kind:<4} {f:8.4g} Hz  ripple_v/A = "
                        f"{rows[-2]['ripple']:.3e}  ripple_w/A = {rows[-1]['ripple']:.3e}"
                    )
    return rows


def analytic_curves(cfg: RejectionConfig, n: int = 200, dt: float | None = None) -> dict:
    """The analytic rejection curves for the figure, on ``n`` log-spaced frequencies spanning
    ``cfg.frequencies``: ``{observer: {channel: {"frequency_hz": f, "continuous": {...},
    "discrete": {...}}}}`` (:func:`predictions`; ``dt``: the study's control period)."""
    from wmr.plants import nominal_robot

    lo, hi = min(cfg.frequencies), max(cfg.frequencies)
    freqs = np.logspace(math.log10(lo), math.log10(hi), n) if hi > lo else np.array([lo])
    if dt is None:
        dt = rejection_scenario(float(lo), cfg.observers[0], cfg).control_dt
    robot = nominal_robot()
    out = {}
    for kind in cfg.observers:
        pred = predictions(kind, freqs, robot, cfg, dt)
        out[kind] = {ch: {"frequency_hz": freqs, **pred[ch]} for ch in pred}
    return out


def _deviation(rows: list[dict], key: str, ref: str) -> str:
    """Largest relative deviation ``|row[key] / row[ref] - 1|`` over ``rows`` (where
    ``row[ref] > 0``), as a percentage."""
    return f"{max(abs(r[key] / r[ref] - 1.0) for r in rows if r[ref] > 0):.2%}"


def rejection_summary(rows: list[dict], cfg: RejectionConfig) -> list[str]:
    """Markdown lines: per plant and channel, the ripple per observer at each frequency, and the
    largest deviation of the ideal plant's measurement from the analytic curves."""
    lines = []
    plants = list(dict.fromkeys(r["plant"] for r in rows))
    freqs = sorted({r["frequency_hz"] for r in rows})
    for plant in plants:
        for ch in ("v", "omega"):
            unit = "m/s per N" if ch == "v" else "rad/s per N m"
            table = []
            for f in freqs:
                cell = {
                    r["observer"]: r
                    for r in rows
                    if r["plant"] == plant and r["channel"] == ch and r["frequency_hz"] == f
                }
                ratio = (
                    cell["dob"]["ripple"] / cell["none"]["ripple"]
                    if "dob" in cell and "none" in cell
                    else None
                )
                table.append(
                    [f"{f:.3g}"]
                    + [_g(cell[k]["ripple"]) if k in cell else "" for k in cfg.observers]
                    + [_g(ratio)]
                )
            lines += [
                f"### Velocity ripple |e'|/A, {ch} channel, {plant} plant [{unit}]",
                "",
                *md_table(["f [Hz]", *cfg.observers, "dob / none"], table),
                "",
            ]
    table = []
    for kind in cfg.observers:
        for ch in ("v", "omega"):
            sel = [
                r
                for r in rows
                if r["plant"] == "ideal" and r["observer"] == kind and r["channel"] == ch
            ]
            if not sel:
                continue
            table.append(
                [
                    kind,
                    ch,
                    _deviation(sel, "ripple", "ripple_continuous"),
                    _deviation(sel, "ripple", "ripple_discrete"),
                    _deviation(sel, "estimation", "estimation_continuous"),
                    _deviation(sel, "estimation", "estimation_discrete"),
                ]
            )
    lines += [
        "### Measured / analytic (ideal plant: largest relative deviation over the band)",
        "",
        *md_table(
            [
                "observer",
                "channel",
                "ripple vs continuous",
                "ripple vs sampled-exact",
                "estimation vs continuous",
                "estimation vs sampled-exact",
            ],
            table,
        ),
        "",
    ]
    return lines


REJECTION_TEXT = """\
Straight line at v_d = {v:g} m/s, omega_d = 0, tuned gains (wn = 0.8 / 0.6 rad/s, zeta = 0.7),
DOB gamma = {gamma:g} rad/s, ESO bandwidth {wo:g} rad/s, TDE at dt = 1 ms. Disturbance
d_v = {av:g} sin(w t) N and d_w = {aw:g} sin(w t) N m at the same frequency. Amplitudes are
least-squares fits at the known frequency over an integer number of periods after the
transient. Estimation error = dbar - delta_hat with dbar the effective lumped disturbance
(`wmr.analysis.responses.effective_disturbance`: exact step-mean on the ideal plant, the definition
on MuJoCo). Analytic curves: continuous `|s (1 - G) / (m s^2 + kd s + kp)|` and `|1 - G|` with
G from `wmr.control.observers.estimate_transfer`: gamma/(s+gamma) (DOB), 0 (none), wo^2/(s+wo)^2
(ESO), the one-step delay of the step-mean (TDE); dotted: the exact response of the sampled
loop (`wmr.analysis.responses.discrete_response`).

Note on the ESO: it estimates (e', delta) from e' alone, so G = wo^2/(s+wo)^2: its
low-frequency error is 2 s / wo, that of a DOB with gamma = wo/2 = 20 rad/s.
"""


def write_rejection(
    out: Path,
    rows: list[dict],
    cfg: RejectionConfig,
    noise_rows: list[dict] | None = None,
    noise_cfg: NoiseConfig | None = None,
    sensor_rows: list[dict] | None = None,
    noise_sensor_rows: list[dict] | None = None,
    axes=None,
) -> list[str]:
    """Write rejection.csv/json, the figures and summary.md (plus noise.* if given) into
    the existing directory ``out``; return the file names written. Nothing written depends on
    the machine or the time: a rerun writes the same summary.md."""
    from wmr import plots

    files = []
    write_rows(out / "rejection.csv", rows)
    (out / "rejection.json").write_text(
        json.dumps({"config": _cfg_dict(cfg), "rows": json_clean(rows)}, indent=1) + "\n"
    )
    files += ["rejection.csv", "rejection.json"]
    plots.save(plots.rejection(rows, analytic_curves(cfg)), out / "rejection.png")
    plots.save(plots.rejection_ratio(rows), out / "rejection_ratio.png")
    files += ["rejection.png", "rejection_ratio.png"]
    lines = [
        "# wmr study rejection",
        "",
        REJECTION_TEXT.format(
            v=STUDY_V,
            gamma=cfg.gamma,
            av=cfg.amplitude_v,
            aw=cfg.amplitude_w,
            wo=TUNED_OBSERVER.eso_bandwidth[0],
        ),
        "![rejection](rejection.png)",
        "",
        "![rejection ratio](rejection_ratio.png)",
        "",
        "## Results",
        "",
        *rejection_summary(rows, cfg),
    ]
    if sensor_rows:
        files += write_sensor_rows(out, "rejection_sensors", sensor_rows, axes)
        lines += [
            "## With sensors: actuator delay and encoder quantization",
            "",
            sensors_text(axes),
            *rejection_sensor_summary(sensor_rows),
        ]
    if noise_rows:
        files += write_noise(
            out, noise_rows, noise_cfg, summary=False, sensor_rows=noise_sensor_rows, axes=axes
        )
        lines += [
            "## Noise study",
            "",
            NOISE_TEXT.format(**_cfg_dict(noise_cfg)),
            "![noise](noise.png)",
            "",
            *noise_summary(noise_rows),
            *(noise_sensor_lines(noise_sensor_rows, axes) if noise_sensor_rows else []),
        ]
    (out / "summary.md").write_text("\n".join(lines) + "\n")
    files.append("summary.md")
    return files

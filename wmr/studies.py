"""Studies on both plants: named disturbance scenarios, the rejection sweep and the noise study.

**Study scenarios** (:data:`STUDY_SCENARIOS`, usable wherever a preset is, e.g. ``wmr compare
study-incline``): straight-line driving at ``v = 1 m/s`` with the tuned gains
(:data:`wmr.presets.TUNED_GAINS`, zeta = 0.7) and the DOB at gamma = 20 rad/s, each facing one
disturbance of an unknown environment. The physical ones (incline, friction patch) exist only
on the MuJoCo plant: on the ideal plant the same scenario runs on a flat, uniform floor.

**Rejection study** (:func:`rejection_study`): for each observer kind and plant, straight-line
motion (v_d = 1 m/s, omega_d = 0) with ``d_v = A_v sin(w t)``, ``d_w = A_w sin(w t)`` at
log-spaced frequencies; the steady amplitudes of ``e'`` (velocity ripple) and of
``dbar - delta_hat`` (estimation error, :func:`wmr.analysis.effective_disturbance`) are measured
by a least-squares sinusoid fit over an integer number of periods after the transient and
compared with the continuous analytic curves and the exact sampled-loop response
(:mod:`wmr.analysis`).

**Noise study** (:func:`noise_study`): the same straight line without disturbance, with seeded
white noise on the controller's v and omega: RMS of the estimation error and of the torque per
observer, against the sampled loop's prediction.
"""

from __future__ import annotations

import csv
import json
import math
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from wmr import analysis as A
from wmr import disturbances as D
from wmr.model import ArenaSpec, FrictionPatch, Incline
from wmr.params import OBSERVER_KINDS, ObserverParams
from wmr.presets import TUNED_GAINS, TUNED_OBSERVER
from wmr.report import fmt, json_clean, md_table
from wmr.references import VelocityReference
from wmr.scenario import InitialState, MeasurementNoise, PayloadEvent, Scenario

STUDY_V = 1.0  # [m/s] straight-line speed of every study: slow enough that no wheel slips
OBSERVERS = ("dob", "none", "tde", "eso")
assert set(OBSERVERS) == set(OBSERVER_KINDS)

# The incline of study-incline: 10 deg, 4 m of slope from x = 1 m, 2.5 m flat top (the top ends
# in a drop at x = 1 + 4 cos(10 deg) + 2.5 = 7.44 m: the 6.5 s run stops at x ~ 6.4 m).
STUDY_INCLINE = Incline(angle_deg=10.0, start=1.0, length=4.0, width=2.0, top_length=2.5,
                        fillet_radius=2.0)
# mu = 0.05 on x in [2, 4] m: ~0.05 x 86 N ~ 4 N of traction, less than the 6 N drag.
STUDY_PATCH = FrictionPatch(x0=2.0, x1=4.0, y0=-1.0, y1=1.0, mu=0.05)


def straight_line(name: str, duration: float, disturbances=(), *,
                  observer: ObserverParams = TUNED_OBSERVER, description: str = "",
                  **changes) -> Scenario:
    """Straight driving at :data:`STUDY_V` from rest at the reference speed (no start transient),
    tuned gains, DOB gamma = 20 unless ``observer`` says otherwise."""
    base = Scenario(name=name, mode="velocity", duration=duration,
                    description=description or name,
                    reference=VelocityReference(v=STUDY_V, omega=0.0),
                    initial=InitialState(v=STUDY_V, omega=0.0),
                    gains=TUNED_GAINS, observer=observer, disturbances=tuple(disturbances))
    return replace(base, **changes) if changes else base


def _study_scenarios() -> dict[str, Scenario]:
    return {
        "study-incline": straight_line(
            "study-incline", 6.5, arena=ArenaSpec(incline=STUDY_INCLINE),
            description="Straight drive at 1 m/s onto a 10 deg incline (MuJoCo only): the DOB "
                        "should settle at m g sin(alpha) on the slope."),
        "study-low-friction": straight_line(
            "study-low-friction", 7.0, (D.Constant(channel="v", amplitude=6.0),),
            arena=ArenaSpec(low_friction_patch=STUDY_PATCH),
            description="Straight drive at 1 m/s against a 6 N drag across a mu = 0.05 patch "
                        "(x in [2, 4] m, MuJoCo only): the tyres slip."),
        "study-payload": straight_line(
            "study-payload", 10.0, reference=VelocityReference(v=0.2, v_rate=0.25),
            initial=InitialState(v=0.2), events=(PayloadEvent(time=4.0, mass=4.0),),
            description="Velocity ramp 0.2 + 0.25 t m/s; a 4 kg payload is set down at t = 4 s "
                        "(the DOB sees 4 kg x 0.25 m/s^2 = 1 N)."),
        "study-step": straight_line(
            "study-step", 10.0, (D.Step(channel="v", amplitude=10.0, time=2.0),
                                 D.Step(channel="omega", amplitude=0.5, time=5.0)),
            description="Straight drive at 1 m/s; steps d_v = 10 N at 2 s, d_w = 0.5 N m at 5 s."),
        "study-random": straight_line(
            "study-random", 15.0, (D.Random(channel="v", rms=5.0, f_min_hz=0.1, f_max_hz=5.0,
                                            seed=1),
                                   D.Random(channel="omega", rms=0.5, f_min_hz=0.1,
                                            f_max_hz=5.0, seed=2)),
            description="Straight drive at 1 m/s; band-limited random disturbance 0.1-5 Hz, "
                        "5 N and 0.5 N m rms."),
    }


STUDY_SCENARIOS: dict[str, Scenario] = _study_scenarios()


# --- rejection study ------------------------------------------------------------------------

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


QUICK_REJECTION = RejectionConfig(frequencies=(0.5, 5.0, 50.0), plants=("ideal",),
                                  transient_low=8.0)


def rejection_scenario(f: float, kind: str, cfg: RejectionConfig = RejectionConfig()) -> Scenario:
    """The straight-line run at disturbance frequency ``f`` [Hz] with observer ``kind``."""
    transient, periods = cfg.window(f)
    duration = transient + periods / f
    dist = (D.Sinusoid(channel="v", amplitude=cfg.amplitude_v, frequency_hz=f),
            D.Sinusoid(channel="omega", amplitude=cfg.amplitude_w, frequency_hz=f))
    obs = ObserverParams(kind=kind, gamma=(cfg.gamma, cfg.gamma),
                         eso_bandwidth=TUNED_OBSERVER.eso_bandwidth)
    return straight_line(f"rejection-{kind}-{f:.4g}Hz", duration, dist, observer=obs)


def predictions(kind: str, freqs, robot, cfg: RejectionConfig, dt: float) -> dict:
    """``{channel: {"continuous": {...}, "discrete": {...}}}`` per unit amplitude."""
    out = {}
    for i, ch in enumerate(("v", "omega")):
        m = robot.inertia[i]
        kp, kd = TUNED_GAINS.kp[i], TUNED_GAINS.kd[i]
        kw = dict(gamma=cfg.gamma, eso_bandwidth=TUNED_OBSERVER.eso_bandwidth[i])
        out[ch] = {"continuous": A.continuous_response(kind, freqs, m, kp, kd, dt=dt, **kw),
                   "discrete": A.discrete_response(kind, freqs, m, kp, kd, dt=dt, **kw)}
    return out


def measure_rejection(trace, f: float, periods: int) -> dict[str, dict[str, float]]:
    """Fitted steady amplitudes at ``f`` over the last ``periods`` periods, per channel:
    ``ripple`` |e'| [m/s, rad/s], ``estimation`` |dbar - delta_hat| [N, N m], ``torque``
    |tau| [N, N m], and the largest wheel torque over the window [N m]."""
    t = trace["t"]
    eff = A.effective_disturbance(trace)
    sl = A.fit_window(t, f, periods)
    out = {}
    for ch, (sig, ref, tau, dh, _, _) in A.CHANNEL_KEYS.items():
        de = trace[sig] - trace[ref]
        # dbar_k is the mean over [t_k, t_k+1]: drop the last record (a repeat, no next sample)
        err = (eff[ch] - trace[dh])[:-1]
        out[ch] = {"ripple": A.fit_sinusoid(t, de, f, periods)["amplitude"],
                   "estimation": A.fit_sinusoid(t[:-1], err, f, periods)["amplitude"],
                   "torque": A.fit_sinusoid(t, trace[tau], f, periods)["amplitude"]}
    out["max_abs_tau_wheel"] = float(max(np.max(np.abs(trace["tau_r"][sl])),
                                         np.max(np.abs(trace["tau_l"][sl]))))
    out["max_abs_slip_v"] = (float(np.max(np.abs(trace["slip_v"][sl])))
                             if "slip_v" in trace else None)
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
                    rows.append({
                        "plant": plant, "observer": kind, "channel": ch,
                        "frequency_hz": float(f), "amplitude": amp,
                        "duration": sc.duration, "fit_periods": periods,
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
                    })
                if progress is not None:
                    progress(f"{plant:<6} {kind:<4} {f:8.4g} Hz  ripple_v/A = "
                             f"{rows[-2]['ripple']:.3e}  ripple_w/A = {rows[-1]['ripple']:.3e}")
    return rows


# --- noise study ----------------------------------------------------------------------------

@dataclass(frozen=True)
class NoiseConfig:
    """Settings of the noise study.

    sigma_v = 5e-4 m/s and sigma_w = 2e-4 rad/s: TDE turns them into ~m/dt sqrt(2) sigma =
    6.4 N and 1.4 N m rms of torque, i.e. ~0.17 + 0.24 N m rms per wheel (limit 1.5 N m: a few
    3-sigma peaks clip on MuJoCo); the DOB's gain is ~gamma m (180 N per m/s).
    """

    observers: tuple[str, ...] = OBSERVERS
    plants: tuple[str, ...] = ("ideal", "mujoco")
    sigma_v: float = 5e-4  # [m/s]
    sigma_w: float = 2e-4  # [rad/s]
    seed: int = 7
    duration: float = 10.0  # [s]
    settle: float = 2.0  # [s] excluded from the statistics
    gamma: float = 20.0


QUICK_NOISE = NoiseConfig(plants=("ideal",), duration=3.0, settle=1.0)


def noise_scenario(kind: str, cfg: NoiseConfig = NoiseConfig(), noisy: bool = True) -> Scenario:
    obs = ObserverParams(kind=kind, gamma=(cfg.gamma, cfg.gamma),
                         eso_bandwidth=TUNED_OBSERVER.eso_bandwidth)
    noise = (MeasurementNoise(v=cfg.sigma_v, omega=cfg.sigma_w, seed=cfg.seed) if noisy
             else MeasurementNoise())
    return straight_line(f"noise-{kind}{'' if noisy else '-clean'}", cfg.duration,
                         observer=obs, noise=noise)


def _noise_stats(trace, settle: float) -> dict[str, dict[str, float]]:
    t = trace["t"]
    sel = t[:-1] >= settle
    eff = A.effective_disturbance(trace)
    out = {}
    for ch, (sig, ref, tau, dh, _, _) in A.CHANNEL_KEYS.items():
        err = (eff[ch] - trace[dh])[:-1][sel]
        tq = trace[tau][:-1][sel]
        de = (trace[sig] - trace[ref])[:-1][sel]
        out[ch] = {"rms_estimation_error": float(np.sqrt(np.mean(err ** 2))),
                   "rms_tau": float(np.std(tq)),
                   "rms_de": float(np.sqrt(np.mean(de ** 2)))}
    return out


def noise_study(cfg: NoiseConfig = NoiseConfig(), progress=None) -> list[dict]:
    """One row per (plant, observer, channel): noisy and noise-free statistics, and the sampled
    loop's prediction for the ideal plant (:func:`wmr.analysis.noise_response`)."""
    from wmr import loop
    from wmr.plants import nominal_robot

    robot = nominal_robot()
    rows = []
    for plant in cfg.plants:
        for kind in cfg.observers:
            clean = _noise_stats(loop.run(noise_scenario(kind, cfg, False), plant,
                                          progress=False), cfg.settle)
            sc = noise_scenario(kind, cfg, True)
            noisy = _noise_stats(loop.run(sc, plant, progress=False), cfg.settle)
            for i, (ch, sigma) in enumerate((("v", cfg.sigma_v), ("omega", cfg.sigma_w))):
                pred = A.noise_response(kind, robot.inertia[i], TUNED_GAINS.kp[i],
                                        TUNED_GAINS.kd[i], sc.control_dt, cfg.gamma,
                                        TUNED_OBSERVER.eso_bandwidth[i], n_freq=2048)
                rows.append({
                    "plant": plant, "observer": kind, "channel": ch, "sigma": sigma,
                    "rms_estimation_error": noisy[ch]["rms_estimation_error"],
                    "rms_estimation_error_clean": clean[ch]["rms_estimation_error"],
                    "rms_estimation_error_predicted": pred["delta_hat"] * sigma,
                    "rms_tau": noisy[ch]["rms_tau"],
                    "rms_tau_clean": clean[ch]["rms_tau"],
                    "rms_tau_predicted": pred["tau"] * sigma,
                    "tau_noise_gain": noisy[ch]["rms_tau"] / sigma,
                    "rms_de": noisy[ch]["rms_de"],
                })
            if progress is not None:
                progress(f"{plant:<6} {kind:<4} rms tau_v = {rows[-2]['rms_tau']:.3g} N, "
                         f"rms tau_w = {rows[-1]['rms_tau']:.3g} N m")
    return rows


# --- outputs --------------------------------------------------------------------------------

def write_rows(path: Path, rows: list[dict]) -> None:
    """``rows`` as CSV (floats with repr: they read back exactly)."""
    with open(path, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        for r in rows:
            w.writerow({k: ("" if v is None else repr(v) if isinstance(v, float) else v)
                        for k, v in r.items()})


def _g(x) -> str:
    """Summary number format: 3 significant digits."""
    return fmt(x, 3)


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
                cell = {r["observer"]: r for r in rows if r["plant"] == plant
                        and r["channel"] == ch and r["frequency_hz"] == f}
                ratio = (cell["dob"]["ripple"] / cell["none"]["ripple"]
                         if "dob" in cell and "none" in cell else None)
                table.append([f"{f:.3g}"] + [_g(cell[k]["ripple"]) if k in cell else ""
                                             for k in cfg.observers] + [_g(ratio)])
            lines += [f"### Velocity ripple |e'|/A, {ch} channel, {plant} plant [{unit}]", "",
                      *md_table(["f [Hz]", *cfg.observers, "dob / none"], table), ""]
    table = []
    for kind in cfg.observers:
        for ch in ("v", "omega"):
            sel = [r for r in rows if r["plant"] == "ideal" and r["observer"] == kind
                   and r["channel"] == ch]
            if not sel:
                continue

            def dev(key, ref):
                return f"{max(abs(r[key] / r[ref] - 1.0) for r in sel if r[ref] > 0):.2%}"
            table.append([kind, ch, dev("ripple", "ripple_continuous"),
                          dev("ripple", "ripple_discrete"),
                          dev("estimation", "estimation_continuous"),
                          dev("estimation", "estimation_discrete")])
    lines += ["### Measured / analytic (ideal plant: largest relative deviation over the band)",
              "", *md_table(["observer", "channel", "ripple vs continuous",
                             "ripple vs sampled-exact", "estimation vs continuous",
                             "estimation vs sampled-exact"], table), ""]
    return lines


def noise_summary(rows: list[dict]) -> list[str]:
    head = ["plant", "observer", "channel", "sigma", "rms(dbar - delta_hat)", "predicted (ideal)",
            "noise-free", "rms tau", "predicted (ideal)", "noise-free",
            "tau gain (rms tau / sigma)"]
    table = [[r["plant"], r["observer"], r["channel"], f"{r['sigma']:.2g}"]
             + [_g(r[k]) for k in ("rms_estimation_error", "rms_estimation_error_predicted",
                                   "rms_estimation_error_clean", "rms_tau", "rms_tau_predicted",
                                   "rms_tau_clean", "tau_noise_gain")] for r in rows]
    return md_table(head, table) + [""]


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


REJECTION_TEXT = """\
Straight line at v_d = {v:g} m/s, omega_d = 0, tuned gains (wn = 0.8 / 0.6 rad/s, zeta = 0.7),
DOB gamma = {gamma:g} rad/s, ESO bandwidth {wo:g} rad/s, TDE at dt = 1 ms. Disturbance
d_v = {av:g} sin(w t) N and d_w = {aw:g} sin(w t) N m at the same frequency. Amplitudes are
least-squares fits at the known frequency over an integer number of periods after the
transient. Estimation error = dbar - delta_hat with dbar the effective lumped disturbance
(`wmr.analysis.effective_disturbance`: exact step-mean on the ideal plant, the definition on
MuJoCo). Analytic curves: continuous `|s (1 - G) / (m s^2 + kd s + kp)|` and `|1 - G|` with
G from `wmr.observers.estimate_transfer`: gamma/(s+gamma) (DOB), 0 (none), wo^2/(s+wo)^2
(ESO), the one-step delay of the step-mean (TDE); dotted: the exact response of the sampled
loop (`wmr.analysis.discrete_response`).

Note on the ESO: it estimates (e', delta) from e' alone, so G = wo^2/(s+wo)^2: its
low-frequency error is 2 s / wo, that of a DOB with gamma = wo/2 = 20 rad/s.
"""


def write_rejection(out: Path, rows: list[dict], cfg: RejectionConfig,
                    noise_rows: list[dict] | None = None, noise_cfg: NoiseConfig | None = None
                    ) -> list[str]:
    """Write rejection.csv/json, the figures and summary.md (plus noise.* if given) into
    the existing directory ``out``; return the file names written. Nothing written depends on
    the machine or the time: a rerun writes the same summary.md."""
    from wmr import plots

    files = []
    write_rows(out / "rejection.csv", rows)
    (out / "rejection.json").write_text(json.dumps(
        {"config": _cfg_dict(cfg), "rows": json_clean(rows)}, indent=1) + "\n")
    files += ["rejection.csv", "rejection.json"]
    plots.save(plots.rejection(rows, analytic_curves(cfg)), out / "rejection.png")
    plots.save(plots.rejection_ratio(rows), out / "rejection_ratio.png")
    files += ["rejection.png", "rejection_ratio.png"]
    lines = ["# wmr study rejection", "",
             REJECTION_TEXT.format(v=STUDY_V, gamma=cfg.gamma, av=cfg.amplitude_v,
                                   aw=cfg.amplitude_w, wo=TUNED_OBSERVER.eso_bandwidth[0]),
             "![rejection](rejection.png)", "", "![rejection ratio](rejection_ratio.png)", "",
             "## Results", "", *rejection_summary(rows, cfg)]
    if noise_rows:
        files += write_noise(out, noise_rows, noise_cfg, summary=False)
        lines += ["## Noise study", "", NOISE_TEXT.format(**_cfg_dict(noise_cfg)),
                  "![noise](noise.png)", "", *noise_summary(noise_rows)]
    (out / "summary.md").write_text("\n".join(lines) + "\n")
    files.append("summary.md")
    return files


NOISE_TEXT = """\
Straight line at 1 m/s, no disturbance, white Gaussian measurement noise on the controller's
v (sigma = {sigma_v:g} m/s) and omega (sigma = {sigma_w:g} rad/s), seed {seed}; statistics over
t >= {settle:g} s of {duration:g} s. rms(dbar - delta_hat): estimation error against the effective
disturbance of the true (noise-free) velocity; rms tau: standard deviation of the channel torque.
Predicted: the sampled loop's white-noise response (`wmr.analysis.noise_response`, ideal plant).
TDE differentiates the measurement: its gain is ~sqrt(2) m/dt.
"""


def write_noise(out: Path, rows: list[dict], cfg: NoiseConfig, summary: bool = True) -> list[str]:
    from wmr import plots

    write_rows(out / "noise.csv", rows)
    (out / "noise.json").write_text(json.dumps(
        {"config": _cfg_dict(cfg), "rows": json_clean(rows)}, indent=1) + "\n")
    plots.save(plots.noise_bars(rows), out / "noise.png")
    files = ["noise.csv", "noise.json", "noise.png"]
    if summary:
        lines = ["# wmr study noise", "", NOISE_TEXT.format(**_cfg_dict(cfg)),
                 "![noise](noise.png)", "", *noise_summary(rows)]
        (out / "summary.md").write_text("\n".join(lines) + "\n")
        files.append("summary.md")
    return files


def _cfg_dict(cfg) -> dict:
    from dataclasses import asdict

    d = asdict(cfg)
    return {k: (list(v) if isinstance(v, tuple) else v) for k, v in d.items()}

"""The model-mismatch study (``wmr study mismatch``, :func:`mismatch_study`) and its outputs.

The controller believes a wrong inertia (``[nominal]``, :class:`wmr.scenario_types.
NominalModel`) while both plants simulate the true robot. The runs are the ``tuned-velocity``
preset (v_d = 2 m/s, omega_d = 1 rad/s from v = 0.1 m/s, the robot's 1.5 N m motors, the
saturation-aware controller) with one channel's nominal inertia ``m_n = q m_true`` for a ratio
``q`` = nominal/true, every observer kind, and the paper's disturbance (``d_v = 0.1 sin(40 pi
t)`` N, ``d_w = 0.15 cos(20 pi t)`` N m) on or off. The controller is designed on what it
believes: its gains are the tuned presets' design (``wn`` = 0.8 / 0.6 rad/s, ``zeta`` = 0.7:
:data:`wmr.tuning.TUNED_GAINS`) placed on the *nominal* inertia (``kp = m_n wn^2``, ``kd = 2
zeta wn m_n``), and its observer is built on ``m_n``. At ``q = 1`` every run is the preset
itself (with the observer kind swapped, and without the disturbance for "off").

**The prediction** is the channel's sampled closed loop (:func:`wmr.stability.state_matrix`:
true plant, nominal-model observer and eq. 22 at ``dt``), ``s_{k+1} = Phi s_k + b_d dbar_k``
with ``s = [e', e, x]`` and the disturbance's input column, from the ideal plant's exact step
``m_true (e'_{k+1} - e'_k) = dt (tau_k - dbar_k)`` (``dbar_k`` the disturbance's mean over the
step) and the trapezoidal integral ``e_{k+1} = e_k + dt/2 (e'_k + e'_{k+1})``::

    b_d = -[dt / m_true, dt^2 / (2 m_true), 0, ..., 0]

(the observer sees only the torque it commanded and the measured ``e'``: no disturbance
enters it directly). From this:

* the spectral radius ``rho`` of ``Phi`` (stable below 1, :func:`wmr.stability.verdict`);
* the steady ripple: for ``d = A sin(w t + phi)`` the step-mean is ``dbar_k = Im(A e^{j(w t_k
  + phi)} (z - 1) / (j w dt))`` with ``z = e^{j w dt}``, so the amplitude of ``e'`` is ``A
  |e_1^T (z I - Phi)^{-1} b_d (z - 1) / (j w dt)|`` (:func:`predicted_ripple`; none for an
  unstable loop: it has no steady state);
* the steady error and the settling time: the same loop iterated from the run's initial state
  (``e'_0 = v_0 - v_d``, ``e_0 = 0``, the observer as its ``reset(e'_0)`` leaves it) with the
  run's ``dbar_k`` (:func:`predicted_errors`), measured like the runs (:func:`measure`).

The prediction holds while no torque limit binds: the "clipped" column says when the motors
clipped (the loop is then nonlinear).

**The stability boundary**: per observer and channel, the ratio at which ``rho`` crosses 1
(scanned on a log grid of ``boundary_search``, then ``brentq`` on ``rho - 1``), beside runs at
that ratio times ``1 + boundary_offsets`` on an unlimited torque source and without the
disturbance (on the robot's 1.5 N m motors an unstable loop is a limit cycle at the torque
limit, not a divergence): the largest completed and the first diverged ratio, and the measured
growth per step of the diverged runs (the slope of ``log |e'|``'s envelope) beside ``rho``.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from wmr.report import json_clean, md_table
from wmr.studies.scenarios import OBSERVERS
from wmr.studies.writers import _cfg_dict, _g, write_rows

CHANNELS = ("v", "omega")
_CH_INDEX = {"v": 0, "omega": 1}
_MASS_FIELD = {"v": "m_v", "omega": "m_w"}
_UNIT = {"v": "m/s", "omega": "rad/s"}
#: The base preset of every run.
BASE_PRESET = "tuned-velocity"
DISTURBANCES = ("off", "paper")
_DT = 0.001  # [s] the base preset's control step (tests/test_mismatch_study.py checks it)


def _geometric(lo: float, hi: float, n: int) -> tuple[float, ...]:
    return tuple(float(x) for x in np.geomspace(lo, hi, n))


@dataclass(frozen=True)
class MismatchConfig:
    """Settings of the mismatch study.

    Attributes:
        ratios: nominal/true inertia ratios ``q`` [-] of the varied channel (geometric, 1
            included: the preset itself).
        channels: The channels whose inertia is mis-modelled, one at a time (``"v"``: m_v,
            ``"omega"``: m_w; the other channel's nominal is the truth).
        observers, plants: Observer kinds and plants.
        disturbances: ``"off"`` and/or ``"paper"`` (the paper's sinusoids).
        duration: Of each grid run [s] (the preset's 20 s: the slowest designed pole,
            zeta wn = 0.42 1/s, has decayed to e^{-0.42 * 15} < 2e-3 by the steady window).
        steady_window: The last seconds over which steady error and ripple are measured [s].
        settle_band: Settling band as a fraction of the channel's initial error [-].
        boundary_search: ``(lo, hi)`` ratios scanned for the stability boundary [-].
        boundary_offsets: Relative offsets of the boundary runs from the predicted boundary.
        boundary_duration: Of each boundary run [s].
    """

    ratios: tuple[float, ...] = _geometric(0.5, 2.0, 7)
    channels: tuple[str, ...] = CHANNELS
    observers: tuple[str, ...] = OBSERVERS
    plants: tuple[str, ...] = ("ideal", "mujoco")
    disturbances: tuple[str, ...] = DISTURBANCES
    duration: float = 20.0
    steady_window: float = 5.0
    settle_band: float = 0.02
    boundary_search: tuple[float, float] = (0.01, 1000.0)
    boundary_offsets: tuple[float, ...] = (-0.02, -0.005, 0.005, 0.02)
    boundary_duration: float = 3.0


QUICK_MISMATCH = MismatchConfig(
    ratios=(0.5, 1.0, 2.0),
    observers=("none", "dob", "tde"),
    plants=("ideal",),
    duration=0.6,
    steady_window=0.3,
    boundary_search=(0.1, 10.0),
    boundary_offsets=(-0.02, 0.02),
    boundary_duration=1.0,
)


# --- scenarios ------------------------------------------------------------------------------


def true_robot():
    """The true robot of every run (the base preset's compiled reduced model)."""
    from wmr import presets
    from wmr.plants import nominal_robot

    return nominal_robot(presets.get(BASE_PRESET).robot)


def mismatch_scenario(
    kind: str,
    channel: str,
    ratio: float,
    disturbance: str = "paper",
    cfg: MismatchConfig = MismatchConfig(),
    *,
    duration: float | None = None,
    actuator=None,
):
    """The base preset with observer ``kind``, ``channel``'s nominal inertia ``ratio`` times the
    true one, gains placed on the nominal inertia, the paper's disturbance on or "off" (kept as
    zero-amplitude sinusoids: the same batch structure, the same arithmetic as none) and the
    given ``duration`` [s] (default ``cfg.duration``) and ``actuator`` (default the preset's)."""
    from wmr import presets
    from wmr.params import Gains
    from wmr.scenario_types import NominalModel
    from wmr.tuning import TUNED_GAINS

    base = presets.get(BASE_PRESET)
    true = true_robot()
    nominal = {_MASS_FIELD[channel]: ratio * true.inertia[_CH_INDEX[channel]]}
    # the preset's design on m_n: TUNED_GAINS (kp = m wn^2, kd = 2 zeta wn m on the true
    # inertia) scale with the inertia they are placed on; q = 1 keeps them exactly
    scale = tuple(ratio if i == _CH_INDEX[channel] else 1.0 for i in range(2))
    gains = Gains(
        kp=tuple(k * s for k, s in zip(TUNED_GAINS.kp, scale, strict=True)),
        kd=tuple(k * s for k, s in zip(TUNED_GAINS.kd, scale, strict=True)),
    )
    dist = base.disturbances
    if disturbance == "off":
        dist = tuple(replace(d, amplitude=0.0) for d in dist)
    changes = dict(
        name=f"mismatch-{kind}-{channel}-{ratio:.4g}-{disturbance}",
        observer=replace(base.observer, kind=kind),
        nominal=NominalModel(**nominal),
        gains=gains,
        disturbances=dist,
    )
    if actuator is not None:
        changes["actuator"] = actuator
    sc = replace(base, **changes)
    d = cfg.duration if duration is None else duration
    return sc if d == sc.duration else sc.with_duration(d)


def channel_disturbance(sc, channel: str) -> tuple[float, float, float]:
    """``(amplitude [N or N m], frequency [Hz], phase [rad])`` of ``sc``'s sinusoid on
    ``channel``."""
    (d,) = [d for d in sc.disturbances if d.channel == channel]
    return float(d.amplitude), float(d.frequency_hz), math.radians(d.phase_deg)


# --- prediction -----------------------------------------------------------------------------


def loop_matrices(sc, channel: str, true=None) -> tuple[np.ndarray, np.ndarray]:
    """``(Phi, b_d)`` of ``sc``'s ``channel`` (module docstring) on the ``true`` robot."""
    from wmr.stability import state_matrix

    true = true_robot() if true is None else true
    i = _CH_INDEX[channel]
    m_t = true.inertia[i]
    m_n = sc.nominal.of(true).inertia[i]
    dt = sc.control_dt
    phi = state_matrix(
        sc.gains.kp[i],
        sc.gains.kd[i],
        m_n,
        m_t,
        dt,
        sc.observer.kind,
        gamma=sc.observer.gamma[i],
        eso_bandwidth=sc.observer.eso_bandwidth[i],
    )
    b_d = np.zeros(phi.shape[0])
    b_d[0] = -dt / m_t
    b_d[1] = -0.5 * dt * dt / m_t  # the trapezoid's half of the e' increment
    return phi, b_d


def predicted_ripple(sc, channel: str, true=None) -> float | None:
    """Steady amplitude of ``e'`` at the channel's disturbance frequency [m/s or rad/s]
    (module docstring); None when the loop is not stable (no steady state)."""
    from wmr.stability import spectral_radius

    phi, b_d = loop_matrices(sc, channel, true)
    if spectral_radius(phi) >= 1.0:
        return None
    amp, f, _ = channel_disturbance(sc, channel)
    wdt = 2.0 * math.pi * f * sc.control_dt
    z = complex(math.cos(wdt), math.sin(wdt))
    x = np.linalg.solve(z * np.eye(phi.shape[0]) - phi, b_d.astype(complex))
    return float(amp * abs(x[0] * (z - 1.0) / (1j * wdt)))


def _observer_state(sc, channel: str, m_n: float, de0: float) -> list[float]:
    """The observer's state vector (in :func:`wmr.analysis._observer_matrices`' order) as its
    ``reset(de0)`` leaves it."""
    from wmr.observers import make_observer

    i = _CH_INDEX[channel]
    o = make_observer(sc.observer, i, m_n, sc.control_dt)
    o.reset(de0)
    return _OBSERVER_STATE[sc.observer.kind](o)


_OBSERVER_STATE = {
    "none": lambda o: [],
    "dob": lambda o: [o.xi],
    "tde": lambda o: [o._tau_prev, o._de_prev],
    "eso": lambda o: [o.z1, o.z2],
}


def step_means(sc, channel: str, n: int) -> np.ndarray:
    """``dbar_k``, k < ``n``: the mean of the channel's sinusoid over each control step [N or
    N m] (closed form)."""
    amp, f, ph = channel_disturbance(sc, channel)
    if amp == 0.0:
        return np.zeros(n)
    w, dt = 2.0 * math.pi * f, sc.control_dt
    t = np.arange(n + 1) * dt
    c = np.cos(w * t + ph)
    return amp * (c[:-1] - c[1:]) / (w * dt)


def predicted_errors(sc, channel: str, true=None) -> np.ndarray:
    """``e'_k`` [m/s or rad/s] of the channel's linear sampled loop from the run's initial
    state, one per record of the run (``record_every = 1``); overflowing values are inf."""
    true = true_robot() if true is None else true
    phi, b_d = loop_matrices(sc, channel, true)
    i = _CH_INDEX[channel]
    de0 = (sc.initial.v, sc.initial.omega)[i] - (sc.reference.v, sc.reference.omega)[i]
    s = np.array([de0, 0.0, *_observer_state(sc, channel, sc.nominal.of(true).inertia[i], de0)])
    n = sc.steps
    dbar = step_means(sc, channel, n)
    out = np.empty(n + 1)
    out[0] = s[0]
    with np.errstate(all="ignore"):
        for k in range(n):
            s = phi @ s + b_d * dbar[k]
            out[k + 1] = s[0]
    out[~np.isfinite(out)] = math.inf
    return out


# --- measurement ----------------------------------------------------------------------------


#: Degree of the Legendre trend fitted beside the sinusoid (:func:`_steady_fit`).
TREND_DEGREE = 8


def _steady_fit(t, de, f: float, t0: float) -> float:
    """Amplitude at ``f`` [Hz] of ``de`` over ``t >= t0``, cut to an integer number of
    periods, fitted beside a Legendre trend of degree :data:`TREND_DEGREE`: the start
    transient's tail (the designed poles, below 1 rad/s) must not leak into the 10-20 Hz fit.
    Why degree 8: on the linear loop's own e' (:func:`predicted_errors`) a quadratic trend
    leaves the fit up to 1 % off the frequency response (TDE, v channel), degree 8 under
    1.2e-6 over the study's grid."""
    n_per = int(math.floor((t[-1] - t0) * f + 1e-9))
    if n_per < 1:
        return math.nan
    sel = (t >= t[-1] - n_per / f - 1e-12) & (t < t[-1] - 1e-12)
    tt, yy = t[sel], de[sel]
    w = 2.0 * math.pi * f
    x = (tt - tt.mean()) / (0.5 * (tt[-1] - tt[0]))
    a = np.column_stack(
        [np.sin(w * tt), np.cos(w * tt), np.polynomial.legendre.legvander(x, TREND_DEGREE)]
    )
    coef, *_ = np.linalg.lstsq(a, yy, rcond=None)
    return float(math.hypot(coef[0], coef[1]))


def measure(t, de, f: float, cfg: MismatchConfig, band: float) -> dict:
    """Steady error (mean ``|e'|`` over the last ``steady_window`` s), RMS of ``e'`` there,
    the ripple (amplitude at ``f`` [Hz], :func:`_steady_fit`) and the settling time [s] (the
    first record after the last one outside ``band``; NaN if the last one is outside), of
    ``e'`` samples ``de`` at times ``t``; NaN throughout when ``de`` is not finite."""
    t = np.asarray(t, dtype=float)
    de = np.asarray(de, dtype=float)
    nan = {"steady_error": math.nan, "rms_de": math.nan, "ripple": math.nan}
    if not np.all(np.isfinite(de)):
        return {**nan, "settling_time": math.nan}
    t0 = t[-1] - cfg.steady_window
    tail = de[t >= t0 - 1e-12]
    outside = np.flatnonzero(np.abs(de) > band)
    if outside.size == 0:
        settle = float(t[0])
    elif outside[-1] == len(de) - 1:
        settle = math.nan
    else:
        settle = float(t[outside[-1] + 1])
    return {
        "steady_error": float(np.mean(np.abs(tail))),
        "rms_de": float(np.sqrt(np.mean(tail * tail))),
        "ripple": _steady_fit(t, de, f, t0),
        "settling_time": settle,
    }


def _clipped_time(trace, dt: float) -> float:
    """Time [s] the motors delivered less than the controller demanded."""
    if "tau_r_demand" not in trace:
        return 0.0
    clipped = (trace["tau_r_demand"] != trace["tau_r_applied"]) | (
        trace["tau_l_demand"] != trace["tau_l_applied"]
    )
    return float(np.count_nonzero(clipped) * dt)


# --- the study ------------------------------------------------------------------------------


def _grid(cfg: MismatchConfig, kind: str) -> list[tuple[str, float, str]]:
    return [(ch, q, d) for ch in cfg.channels for q in cfg.ratios for d in cfg.disturbances]


def _prediction_row(sc, channel: str, cfg: MismatchConfig, true) -> dict:
    from wmr.stability import predict

    i = _CH_INDEX[channel]
    rho = predict(sc, sc.nominal.of(true), true).spectral_radius[i]
    de = predicted_errors(sc, channel, true)
    t = np.arange(len(de)) * sc.control_dt
    amp, f, _ = channel_disturbance(sc, channel)
    band = cfg.settle_band * abs(de[0])
    pred = measure(t, de, f, cfg, band)
    if rho >= 1.0:  # an unstable loop has no steady state: its iterated errors say nothing
        pred = {k: math.nan for k in pred}
    ripple = predicted_ripple(sc, channel, true) if amp > 0.0 else 0.0
    return {
        "spectral_radius": rho,
        "steady_error_pred": pred["steady_error"],
        "ripple_pred": math.nan if ripple is None else ripple,
        "settling_time_pred": pred["settling_time"],
        "band": band,
        "frequency_hz": f,
    }


def mismatch_study(cfg: MismatchConfig = MismatchConfig(), progress=None) -> list[dict]:
    """One row per (plant, observer, channel, ratio, disturbance): what was measured on the
    varied channel beside the sampled loop's prediction. ``progress``: optional callable(str)
    told about every finished batch."""
    from wmr import batch

    true = true_robot()
    preds: dict[tuple, dict] = {}
    rows = []
    for plant in cfg.plants:
        for kind in cfg.observers:
            grid = _grid(cfg, kind)
            runs = [mismatch_scenario(kind, ch, q, d, cfg) for ch, q, d in grid]
            res = batch.run(runs, plant, keep_traces="all", progress=False)
            for j, ((ch, q, d), sc) in enumerate(zip(grid, runs, strict=True)):
                key = (kind, ch, q, d)
                if key not in preds:
                    preds[key] = _prediction_row(sc, ch, cfg, true)
                p = preds[key]
                tr = res.traces[j]
                sig, ref = ("v", "v_ref") if ch == "v" else ("omega", "omega_ref")
                meas = measure(tr["t"], tr[sig] - tr[ref], p["frequency_hz"], cfg, p["band"])
                if res.status[j] != "completed":
                    meas = {k: math.nan for k in meas}
                rows.append(
                    {
                        "plant": plant,
                        "observer": kind,
                        "channel": ch,
                        "ratio": q,
                        "disturbance": d,
                        "m_nominal": q * true.inertia[_CH_INDEX[ch]],
                        "m_true": true.inertia[_CH_INDEX[ch]],
                        "status": res.status[j],
                        "error": res.error[j] or "",
                        **{k: v for k, v in meas.items()},
                        **{k: v for k, v in p.items() if k not in ("band", "frequency_hz")},
                        "frequency_hz": p["frequency_hz"],
                        "band": p["band"],
                        "clipped_time": _clipped_time(tr, sc.control_dt * sc.record_every),
                    }
                )
            if progress is not None:
                bad = sum(s != "completed" for s in res.status)
                progress(
                    f"{plant:<6} {kind:<4} {len(runs)} runs in {res.wall_s:.1f} s"
                    + (f", {bad} not completed" if bad else "")
                )
    return rows


# --- the stability boundary -----------------------------------------------------------------


def _rho(kind: str, channel: str, ratio: float, true) -> float:
    """The spectral radius of :func:`mismatch_scenario`'s loop at ``ratio`` (built directly:
    the boundary search evaluates it thousands of times)."""
    from wmr.stability import spectral_radius, state_matrix
    from wmr.tuning import TUNED_GAINS, TUNED_OBSERVER

    i = _CH_INDEX[channel]
    m_t = true.inertia[i]
    phi = state_matrix(
        TUNED_GAINS.kp[i] * ratio,
        TUNED_GAINS.kd[i] * ratio,
        ratio * m_t,
        m_t,
        _DT,
        kind,
        gamma=TUNED_OBSERVER.gamma[i],
        eso_bandwidth=TUNED_OBSERVER.eso_bandwidth[i],
    )
    return spectral_radius(phi)


def predicted_boundaries(kind: str, channel: str, cfg: MismatchConfig, true=None) -> list[float]:
    """The ratios in ``cfg.boundary_search`` where the loop's spectral radius crosses 1 (a log
    scan of 241 points, each crossing refined by ``brentq`` to 1e-12 relative), nearest to 1
    first on each side: at most one below and one above 1."""
    from scipy.optimize import brentq

    true = true_robot() if true is None else true
    lo, hi = cfg.boundary_search
    grid = np.geomspace(lo, hi, 241)
    f = [_rho(kind, channel, float(q), true) - 1.0 for q in grid]
    crossings = [
        float(
            math.exp(
                brentq(
                    lambda x: _rho(kind, channel, math.exp(x), true) - 1.0,
                    math.log(grid[j]),
                    math.log(grid[j + 1]),
                    rtol=1e-12,
                )
            )
        )
        for j in range(len(grid) - 1)
        if (f[j] > 0.0) != (f[j + 1] > 0.0)
    ]
    below = [q for q in crossings if q < 1.0]
    above = [q for q in crossings if q > 1.0]
    return ([max(below)] if below else []) + ([min(above)] if above else [])


def measured_growth(t, de) -> float:
    """Growth factor per record of ``|de|``'s envelope [-]: ``exp`` of the slope of the log
    of the largest ``|de|`` in blocks of 20 records over the second half of the (partial)
    trace; NaN when too short."""
    de = np.abs(np.asarray(de, dtype=float))
    half = de[len(de) // 2 :]
    nb = len(half) // 20
    if nb < 3:
        return math.nan
    env = half[: nb * 20].reshape(nb, 20).max(axis=1)
    ok = np.isfinite(env) & (env > 0.0)
    if np.count_nonzero(ok) < 3:
        return math.nan
    x = np.arange(nb)[ok] * 20.0
    slope = np.polyfit(x, np.log(env[ok]), 1)[0]
    return float(math.exp(slope))


def boundary_study(cfg: MismatchConfig = MismatchConfig(), progress=None) -> list[dict]:
    """One row per (plant, observer, channel, predicted boundary, offset): the run at the
    boundary ratio times ``1 + offset`` on an unlimited torque source without the disturbance,
    its status and measured growth per step beside the predicted spectral radius."""
    from wmr import batch
    from wmr.presets import PAPER_ACTUATOR

    true = true_robot()
    rows = []
    bounds = {
        (kind, ch): predicted_boundaries(kind, ch, cfg, true)
        for kind in cfg.observers
        for ch in cfg.channels
    }
    for plant in cfg.plants:
        for kind in cfg.observers:
            cases = [
                (ch, b, o, b * (1.0 + o))
                for ch in cfg.channels
                for b in bounds[(kind, ch)]
                for o in cfg.boundary_offsets
            ]
            if not cases:
                continue
            runs = [
                mismatch_scenario(
                    kind,
                    ch,
                    q,
                    "off",
                    cfg,
                    duration=cfg.boundary_duration,
                    actuator=PAPER_ACTUATOR,
                )
                for ch, _, _, q in cases
            ]
            res = batch.run(runs, plant, keep_traces="all", progress=False)
            for j, ((ch, b, o, q), sc) in enumerate(zip(cases, runs, strict=True)):
                tr = res.traces.get(j)
                sig = ("v", "v_ref") if ch == "v" else ("omega", "omega_ref")
                growth = (
                    measured_growth(tr["t"], tr[sig[0]] - tr[sig[1]]) if tr is not None else None
                )
                rows.append(
                    {
                        "plant": plant,
                        "observer": kind,
                        "channel": ch,
                        "boundary_pred": b,
                        "offset": o,
                        "ratio": q,
                        "spectral_radius": _rho(kind, ch, q, true),
                        "status": res.status[j],
                        "error": res.error[j] or "",
                        "growth_measured": math.nan if growth is None else growth,
                        "duration": sc.duration,
                    }
                )
            if progress is not None:
                progress(f"{plant:<6} {kind:<4} boundary: {len(runs)} runs in {res.wall_s:.1f} s")
    # observer/channel pairs without a boundary in the search range: one row each, no run
    for kind in cfg.observers:
        for ch in cfg.channels:
            if not bounds[(kind, ch)]:
                rows.append(
                    {
                        "plant": "",
                        "observer": kind,
                        "channel": ch,
                        "boundary_pred": math.nan,
                        "offset": math.nan,
                        "ratio": math.nan,
                        "spectral_radius": math.nan,
                        "status": "",
                        "error": "",
                        "growth_measured": math.nan,
                        "duration": math.nan,
                    }
                )
    return rows


def boundary_summary(brows: list[dict]) -> list[dict]:
    """Per (plant, observer, channel, predicted boundary): the largest completed ratio below
    and the first diverged ratio above the boundary, among its runs."""
    out = []
    keys = list(dict.fromkeys((r["plant"], r["observer"], r["channel"]) for r in brows))
    for plant, kind, ch in keys:
        sel = [r for r in brows if (r["plant"], r["observer"], r["channel"]) == (plant, kind, ch)]
        if not plant:
            out.append({"plant": "", "observer": kind, "channel": ch, "boundary_pred": math.nan})
            continue
        for b in dict.fromkeys(r["boundary_pred"] for r in sel):
            runs = sorted((r for r in sel if r["boundary_pred"] == b), key=lambda r: r["ratio"])
            # the unstable side: above an upper boundary, below a lower one
            upper = b > 1.0
            unstable = [r for r in runs if (r["ratio"] > b) == upper]
            stable = [r for r in runs if (r["ratio"] > b) != upper]
            div = [r["ratio"] for r in runs if r["status"] == "diverged"]
            ok = [r["ratio"] for r in runs if r["status"] == "completed"]
            first_div = (min(div) if upper else max(div)) if div else math.nan
            last_ok = (max(ok) if upper else min(ok)) if ok else math.nan
            out.append(
                {
                    "plant": plant,
                    "observer": kind,
                    "channel": ch,
                    "boundary_pred": b,
                    "side": "upper" if upper else "lower",
                    "last_completed": last_ok,
                    "first_diverged": first_div,
                    "brackets": bool(
                        all(r["status"] == "completed" for r in stable)
                        and all(r["status"] == "diverged" for r in unstable)
                    ),
                }
            )
    return out


# --- outputs --------------------------------------------------------------------------------


MISMATCH_TEXT = """\
The `{preset}` preset (v_d = 2 m/s, omega_d = 1 rad/s from v = 0.1 m/s, the robot's 1.5 N m
motors, the saturation-aware controller, dt = 1 ms, {duration:g} s) with one channel's nominal
inertia m_n = q m_true (`[nominal]`, q = nominal/true; the other channel's is the truth), each
observer (DOB and TDE at gamma = {gamma:g} rad/s, ESO at {wo:g} rad/s), the paper's disturbance
(d_v = 0.1 sin(40 pi t) N, d_w = 0.15 cos(20 pi t) N m) on or off. The controller is designed
on what it believes: the tuned gains (wn = 0.8 / 0.6 rad/s, zeta = 0.7) on m_n, its observer
on m_n; at q = 1 each run is the preset. Measured on the varied channel's e' = v - v_d (or
omega - omega_d): steady error = mean |e'| over the last {window:g} s; ripple = the amplitude
at the disturbance's frequency (20 Hz on v, 10 Hz on omega; least squares over an integer
number of periods with a quadratic trend); settling = when |e'| last leaves a band of
{band:g} x the initial error (0.038 m/s, 0.02 rad/s). Predicted ("pred"): the channel's
sampled closed loop (true plant, nominal-model observer and eq. 22 at dt; `wmr.stability`),
its spectral radius rho, its frequency response from the disturbance's step-mean to e' at the
disturbance frequency (ripple), and the same loop iterated from the run's initial state
(steady error, settling): module `wmr.studies.mismatch`. The prediction holds while no torque
limit binds ("clipped": the time the motors clipped).
"""


def _ratio_cell(q: float) -> str:
    return f"{q:.3g}"


def _row_table(rows: list[dict], plant: str, channel: str, disturbance: str) -> list[str]:
    head = [
        "observer",
        "q",
        "rho",
        "steady err",
        "pred",
        "ripple",
        "pred",
        "settling [s]",
        "pred",
        "clipped [s]",
        "status",
    ]
    sel = [
        r
        for r in rows
        if (r["plant"], r["channel"], r["disturbance"]) == (plant, channel, disturbance)
    ]
    table = [
        [
            r["observer"],
            _ratio_cell(r["ratio"]),
            f"{r['spectral_radius']:.6f}",
            _g(r["steady_error"]),
            _g(r["steady_error_pred"]),
            _g(r["ripple"]),
            _g(r["ripple_pred"]),
            _g(r["settling_time"]),
            _g(r["settling_time_pred"]),
            _g(r["clipped_time"]),
            r["status"],
        ]
        for r in sel
    ]
    return md_table(head, table)


def _rel(a: float, b: float) -> float:
    return abs(a / b - 1.0) if b != 0.0 and math.isfinite(a) and math.isfinite(b) else math.nan


def agreement(rows: list[dict]) -> dict:
    """Largest relative deviation of the ideal plant's measurement from the prediction, over
    the runs whose loop is stable and whose motors did not clip: ripple (paper disturbance),
    steady error (both), settling time (both); and how many runs it covers."""
    sel = [
        r
        for r in rows
        if r["plant"] == "ideal"
        and r["status"] == "completed"
        and r["clipped_time"] == 0.0
        and r["spectral_radius"] < 1.0
    ]

    def worst(key, pred, subset):
        vals = [_rel(r[key], r[pred]) for r in subset]
        vals = [v for v in vals if math.isfinite(v)]
        return max(vals) if vals else math.nan

    on = [r for r in sel if r["disturbance"] == "paper"]
    return {
        "runs": len(sel),
        "ripple": worst("ripple", "ripple_pred", on),
        "steady_error": worst("steady_error", "steady_error_pred", sel),
        "settling_time": worst("settling_time", "settling_time_pred", sel),
    }


def _span(vals: list[float]) -> str:
    vals = [v for v in vals if math.isfinite(v)]
    if not vals:
        return "n/a"
    lo, hi = min(vals), max(vals)
    return _g(lo) if _g(lo) == _g(hi) else f"{_g(lo)} to {_g(hi)}"


def keep_paragraph(rows: list[dict], bsum: list[dict], cfg: MismatchConfig) -> list[str]:
    """The "where the DOB earns its keep" paragraph: sentences generated from the rows and
    the boundary summary (no number typed in)."""
    lines = []
    for plant in dict.fromkeys(r["plant"] for r in rows):
        for ch in cfg.channels:

            def pick(kind, dist, rows=rows, plant=plant, ch=ch):
                return {
                    r["ratio"]: r
                    for r in rows
                    if (r["plant"], r["observer"], r["channel"], r["disturbance"])
                    == (plant, kind, ch, dist)
                }

            dob, none = pick("dob", "paper"), pick("none", "paper")
            if not dob or not none:
                continue
            qs = sorted(set(dob) & set(none))
            settle_d = [dob[q]["settling_time"] for q in qs]
            settle_n = [none[q]["settling_time"] for q in qs]
            rip = [dob[q]["ripple"] / none[q]["ripple"] for q in qs if none[q]["ripple"] > 0]
            steady = [
                dob[q]["steady_error"] / none[q]["steady_error"]
                for q in qs
                if none[q]["steady_error"] > 0
            ]
            lo, hi = _ratio_cell(min(qs)), _ratio_cell(max(qs))
            lines.append(
                f"- {plant}, {ch} channel, q = {lo} to {hi}, paper disturbance: settling "
                f"{_span(settle_d)} s with the DOB against {_span(settle_n)} s without an "
                f"observer; DOB/none ripple {_span(rip)}, steady error {_span(steady)}."
            )
            for kind in ("tde", "eso"):
                other = pick(kind, "paper")
                if not other:
                    continue
                bad = [q for q in qs if q in other and other[q]["spectral_radius"] >= 1.0]
                rr = [
                    other[q]["ripple"] / none[q]["ripple"]
                    for q in qs
                    if q in other and none[q]["ripple"] > 0
                ]
                lines.append(
                    f"  {kind.upper()}/none ripple {_span(rr)}"
                    + (
                        f"; predicted unstable at q = {', '.join(_ratio_cell(q) for q in bad)}"
                        if bad
                        else ""
                    )
                    + "."
                )
    for b in bsum:
        if not b["plant"]:
            lines.append(
                f"- {b['observer']} on {b['channel']}: no stability boundary for q in "
                f"[{cfg.boundary_search[0]:g}, {cfg.boundary_search[1]:g}]."
            )
        else:
            lines.append(
                f"- {b['observer']} on {b['channel']} ({b['plant']}): unstable "
                f"{'above' if b['side'] == 'upper' else 'below'} q = {b['boundary_pred']:.6g} "
                f"(predicted); measured: completed at {b['last_completed']:.6g}, "
                + (
                    f"diverged at {b['first_diverged']:.6g}."
                    if math.isfinite(b["first_diverged"])
                    else f"no run diverged within {cfg.boundary_duration:g} s."
                )
            )
    return lines


def mismatch_summary(rows: list[dict], brows: list[dict], cfg: MismatchConfig) -> list[str]:
    lines = []
    for plant in dict.fromkeys(r["plant"] for r in rows):
        for ch in cfg.channels:
            for d in cfg.disturbances:
                lines += [
                    f"### {plant} plant, m_{'v' if ch == 'v' else 'w'} mismatch, disturbance "
                    f"{d} (e' in {_UNIT[ch]})",
                    "",
                    *_row_table(rows, plant, ch, d),
                    "",
                ]
    agree = agreement(rows)
    if agree["runs"]:
        lines += [
            "### Measured / predicted on the ideal plant",
            "",
            f"Over the {agree['runs']} stable runs whose motors did not clip, the largest "
            f"relative deviation: ripple {agree['ripple']:.2e}, steady error "
            f"{agree['steady_error']:.2e}, settling time {agree['settling_time']:.2e}.",
            "",
        ]
    bsum = boundary_summary(brows)
    lines += ["## Stability boundary", ""]
    lines += md_table(
        [
            "plant",
            "observer",
            "channel",
            "predicted q",
            "side",
            "completed at",
            "diverged at",
            "status brackets it",
        ],
        [
            [
                b["plant"] or "-",
                b["observer"],
                b["channel"],
                f"{b['boundary_pred']:.6g}" if math.isfinite(b["boundary_pred"]) else "none",
                b.get("side", ""),
                f"{b['last_completed']:.6g}" if b["plant"] else "",
                f"{b['first_diverged']:.6g}" if b["plant"] else "",
                ("yes" if b["brackets"] else "no") if b["plant"] else "",
            ]
            for b in bsum
        ],
    )
    runs = [r for r in brows if r["plant"]]
    if runs:
        lines += [
            "",
            "Boundary runs (unlimited torque, no disturbance): predicted spectral radius beside "
            "the measured growth of |e'| per step (its envelope over the run's second half: it "
            "measures rho where the unstable mode dominates, rho - 1 >> the designed poles' "
            "decay of ~5e-4 per step; elsewhere it is the start transient's). A run that has "
            "not diverged within its duration may still be unstable: rho - 1 = 2e-4 needs "
            "~70 s to grow e^14.",
            "",
            *md_table(
                ["plant", "observer", "channel", "q", "rho", "growth measured", "status"],
                [
                    [
                        r["plant"],
                        r["observer"],
                        r["channel"],
                        f"{r['ratio']:.6g}",
                        f"{r['spectral_radius']:.6f}",
                        f"{r['growth_measured']:.6f}",
                        r["status"],
                    ]
                    for r in runs
                ],
            ),
        ]
    lines += ["", "## Where the DOB earns its keep", "", *keep_paragraph(rows, bsum, cfg), ""]
    return lines


def write_mismatch(out: Path, rows: list[dict], brows: list[dict], cfg: MismatchConfig):
    """results.csv, boundary.csv, results.json, the figures and report.md into ``out``; the
    file names written (nothing depends on the machine or the time)."""
    from wmr import presets
    from wmr.plots import mismatch as P
    from wmr.plots import save

    write_rows(out / "results.csv", rows)
    write_rows(out / "boundary.csv", brows)
    bsum = boundary_summary(brows)
    (out / "results.json").write_text(
        json.dumps(
            {
                "config": json_clean(_cfg_dict(cfg)),
                "agreement": json_clean(agreement(rows)),
                "boundary": json_clean(bsum),
                "rows": json_clean(rows),
                "boundary_runs": json_clean(brows),
            },
            indent=1,
        )
        + "\n"
    )
    save(P.mismatch_errors(rows), out / "mismatch.png")
    save(P.mismatch_boundary(cfg, bsum, _rho_curves(cfg)), out / "boundary.png")
    base = presets.get(BASE_PRESET)
    text = MISMATCH_TEXT.format(
        preset=BASE_PRESET,
        duration=cfg.duration,
        gamma=base.observer.gamma[0],
        wo=base.observer.eso_bandwidth[0],
        window=cfg.steady_window,
        band=cfg.settle_band,
    )
    lines = [
        "# wmr study mismatch",
        "",
        text,
        "![mismatch](mismatch.png)",
        "",
        "![boundary](boundary.png)",
        "",
        "## Results",
        "",
        *mismatch_summary(rows, brows, cfg),
    ]
    (out / "report.md").write_text("\n".join(lines) + "\n")
    return [
        "results.csv",
        "boundary.csv",
        "results.json",
        "mismatch.png",
        "boundary.png",
        "report.md",
    ]


def _rho_curves(cfg: MismatchConfig, n: int = 121) -> dict:
    """``{(observer, channel): (ratios, rho)}`` on a log grid of ``boundary_search``."""
    true = true_robot()
    q = np.geomspace(*cfg.boundary_search, n)
    return {
        (kind, ch): (q, np.array([_rho(kind, ch, float(x), true) for x in q]))
        for kind in cfg.observers
        for ch in cfg.channels
    }


def run_command(out: Path, plants, quick: bool, progress=None) -> list[str]:
    """``wmr study mismatch``: the study (``--quick``: :data:`QUICK_MISMATCH`) and its
    stability boundary on ``plants``, written into ``out``; the file names."""
    cfg = replace(QUICK_MISMATCH if quick else MismatchConfig(), plants=tuple(plants))
    rows = mismatch_study(cfg, progress=progress)
    brows = boundary_study(cfg, progress=progress)
    return write_mismatch(out, rows, brows, cfg)

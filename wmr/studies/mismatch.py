"""The model-mismatch study (``wmr study mismatch``, :func:`mismatch_study`): its runs and
their measurement (the prediction: :mod:`wmr.studies.mismatch_model`; the outputs:
:mod:`wmr.studies.mismatch_report`).

The controller believes a wrong inertia (``[nominal]``,
:class:`wmr.scenario.types.NominalModel`) while both plants simulate the true robot. The runs are
the ``tuned-velocity`` preset (v_d = 2 m/s, omega_d = 1 rad/s from v = 0.1 m/s, the robot's 1.5 N m
motors, the saturation-aware controller) with one channel's nominal inertia ``m_n = q m_true`` for a
ratio ``q`` = nominal/true, every observer kind, and the paper's disturbance (``d_v = 0.1 sin(40 pi
t)`` N, ``d_w = 0.15 cos(20 pi t)`` N m) on or off. The controller is designed on what it
believes: its gains are the tuned presets' design (``wn`` = 0.8 / 0.6 rad/s, ``zeta`` = 0.7:
:data:`wmr.scenario.tuning.TUNED_GAINS`) placed on the *nominal* inertia (``kp = m_n wn^2``, ``kd =
2 zeta wn m_n``), and its observer is built on ``m_n``. At ``q = 1`` every run is the preset
itself (with the observer kind swapped, and without the disturbance for "off").

**The prediction** (:mod:`wmr.studies.mismatch_model`) is the channel's sampled closed loop
(true plant, nominal-model observer and eq. 22 at ``dt``) with the disturbance's input column:
its spectral radius ``rho``, its steady ripple at the disturbance frequency, and the steady
error and settling time of the same loop iterated from the run's initial state, measured like
the runs (:func:`measure`).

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

import math
from dataclasses import dataclass, replace

import numpy as np

from wmr.studies.mismatch_model import (
    _CH_INDEX,
    BASE_PRESET,
    CHANNELS,
    _rho,
    channel_disturbance,
    predicted_boundaries,
    predicted_errors,
    predicted_ripple,
    true_robot,
)
from wmr.studies.scenarios import OBSERVERS

_MASS_FIELD = {"v": "m_v", "omega": "m_w"}
DISTURBANCES = ("off", "paper")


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
    from wmr.scenario import presets
    from wmr.scenario.params import Gains
    from wmr.scenario.tuning import TUNED_GAINS
    from wmr.scenario.types import NominalModel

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
    from wmr.analysis.stability import predict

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
    from wmr.scenario.presets import PAPER_ACTUATOR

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

"""The rejection and noise studies with real sensors: actuator delay and encoder quantization.

Two axes, per observer, on the plants the studies use (issue 16, item 3):

* **actuator delay** K = 0, 1, 2 control steps (``[actuator] delay``): the plant receives the
  command of ``k - K``, the controller and its observer do not know it. The sampled loop's
  response is :func:`wmr.analysis.responses.discrete_response` /
  :func:`wmr.analysis.responses.noise_response` with ``z^-K`` on the plant's input; its stability is
  :func:`wmr.analysis.stability.predict` (the same characteristic polynomial holds for a measurement
  delay of K steps: the delay sits in the one outer loop either way, while the observer's own torque
  feedback is undelayed). A loop predicted unstable has no steady response: its rows carry the
  spectral radius and what the run did.
* **encoder quantization** ``counts_per_rev`` = ideal, 4096, 1024 with ``velocity =
  "encoders"`` (omega stays the truth): the controller's v is ``r (w_r + w_l) / 2`` from the
  count differences. The model: the angle's count error ``eps_k`` (in counts) uniform, variance
  1/12, independent from step to step, so a wheel's speed error is ``q_w (eps_{k-1} - eps_k)``
  with ``q_w = 2 pi / (N dt)`` [rad/s per count], and v's error ``r q_w (...) = q (...)``, ``q =
  2 pi r / (N dt)`` the velocity quantum [m/s]. Factor for v from two wheels: on a straight
  line both wheels turn alike and count alike, so v's error is one wheel's (variance ``2 q^2 /
  12`` per step), not the average of two independent ones (which would halve it to ``q^2 /
  12``). The noise is ``(1 - z^-1)`` times a white sequence of rms ``q / sqrt(12)``
  (:func:`wmr.analysis.responses.noise_response` with ``differenced=True``, ``step_mean=True``:
  ideal encoders already give the step's mean speed).

  What the measurement shows against it: at a constant speed the count error is not random but
  ``frac(k alpha + c)``, ``alpha = v dt N / (2 pi r)`` counts per step (a Weyl sequence): it is
  uniform over [0, 1) (variance 1/12 holds), but the speed error takes two values, variance
  ``f (1 - f) q^2`` with ``f = frac(alpha)``, not ``q^2 / 6``. :func:`weyl_factor` is the ratio
  of rms ``sqrt(6 f (1 - f))``; where the loop's response is dominated by high frequencies (no
  observer, the DOB, the TDE) the measured torque noise follows the white model times it.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from wmr.analysis import responses as A
from wmr.analysis import stability
from wmr.errors import DivergedError
from wmr.scenario import MeasurementNoise
from wmr.scenario.sensors import SensorSpec
from wmr.scenario.tuning import TUNED_GAINS, TUNED_OBSERVER
from wmr.studies.noise import _noise_stats, noise_scenario
from wmr.studies.rejection import measure_rejection, rejection_scenario
from wmr.studies.sensors_report import QUICK_AXES, SensorAxes


def velocity_quantum(counts_per_rev: int, r: float, dt: float) -> float:
    """``q = 2 pi r / (N dt)`` [m/s]: v's change per count per control step."""
    return 2.0 * math.pi * r / (counts_per_rev * dt)


def counts_per_step(counts_per_rev: int, v: float, r: float, dt: float) -> float:
    """``alpha = v dt N / (2 pi r)`` [counts]: what a wheel counts per step at speed ``v``."""
    return v * dt * counts_per_rev / (2.0 * math.pi * r)


def weyl_factor(counts_per_rev: int, v: float, r: float, dt: float) -> float:
    """``sqrt(6 f (1 - f))``, ``f = frac(alpha)``: the rms of the speed's count difference at a
    constant speed over that of independent uniform count errors (module docstring)."""
    f = counts_per_step(counts_per_rev, v, r, dt) % 1.0
    return math.sqrt(6.0 * f * (1.0 - f))


def _sensor_variants(axes: SensorAxes):
    """``(axis, level, changes(scenario))`` of every variant: the delays, then the encoders."""
    for k in axes.actuator_delays:
        yield (
            "actuator_delay",
            k,
            lambda sc, k=k: replace(sc, actuator=replace(sc.actuator, delay=k * sc.control_dt)),
        )
    for c in axes.counts_per_rev:
        yield (
            "counts_per_rev",
            c,
            lambda sc, c=c: replace(sc, sensors=SensorSpec(velocity="encoders", counts_per_rev=c)),
        )


def _run(sc, plant):
    """The trace, and False; or the partial trace of a run that diverged, and True."""
    from wmr import loop

    try:
        return loop.run(sc, plant, progress=False), False
    except DivergedError as exc:
        return exc.trace, True


def _saturated_fraction(trace, sl, limit: float) -> float:
    """Share of the records in ``sl`` where a wheel's applied torque is at the limit."""
    a = np.maximum(np.abs(trace["tau_r_applied"][sl]), np.abs(trace["tau_l_applied"][sl]))
    return float(np.mean(a >= limit * (1.0 - 1e-12)))


def _radii(sc):
    from wmr.plants import nominal_robot

    pred = stability.predict(sc, nominal_robot())
    return pred.spectral_radius


# --- rejection ---------------------------------------------------------------------------------


def rejection_sensor_study(cfg, axes: SensorAxes = SensorAxes(), progress=None) -> list[dict]:
    """One row per (plant, observer, axis, level, channel, frequency) of the rejection study
    (``cfg``: its :class:`~wmr.studies.rejection.RejectionConfig`) on the sensor axes: the
    measured ripple, estimation error and torque per unit amplitude, and for the delay axis the
    sampled loop's prediction with ``z^-K`` (None where the loop is predicted unstable, or for
    quantized encoders)."""
    from wmr.plants import nominal_robot

    robot = nominal_robot()
    rows = []
    for plant in cfg.plants:
        for kind in axes.observers:
            for axis, level, change in _sensor_variants(axes):
                for f in axes.frequencies:
                    sc = change(rejection_scenario(float(f), kind, cfg))
                    radii = _radii(sc)
                    _, periods = cfg.window(float(f))
                    trace, diverged = _run(sc, plant)
                    meas = None if diverged else measure_rejection(trace, float(f), periods)
                    sl = A.fit_window(trace["t"], f, periods) if meas else slice(None)
                    sat = _saturated_fraction(trace, sl, sc.actuator.torque_limit)
                    for i, (ch, amp) in enumerate(
                        (("v", cfg.amplitude_v), ("omega", cfg.amplitude_w))
                    ):
                        stable = radii[i] < 1.0 - stability.MARGIN
                        pred = None
                        if axis == "actuator_delay" and stable:
                            pred = A.discrete_response(
                                kind,
                                [f],
                                robot.inertia[i],
                                TUNED_GAINS.kp[i],
                                TUNED_GAINS.kd[i],
                                dt=sc.control_dt,
                                gamma=cfg.gamma,
                                eso_bandwidth=TUNED_OBSERVER.eso_bandwidth[i],
                                actuator_delay=level,
                            )
                        m = meas[ch] if meas else None
                        rows.append(
                            {
                                "plant": plant,
                                "observer": kind,
                                "axis": axis,
                                "level": level,
                                "channel": ch,
                                "frequency_hz": float(f),
                                "spectral_radius": radii[i],
                                "stable_predicted": stable,
                                "diverged": diverged,
                                "saturated_fraction": sat,
                                "ripple": m["ripple"] / amp if m else None,
                                "ripple_discrete": float(pred["ripple"][0]) if pred else None,
                                "estimation": m["estimation"] / amp if m else None,
                                "estimation_discrete": (
                                    float(pred["estimation"][0]) if pred else None
                                ),
                                "torque": m["torque"] / amp if m else None,
                                "torque_discrete": float(pred["torque"][0]) if pred else None,
                            }
                        )
                    if progress is not None:
                        progress(
                            f"{plant:<6} {kind:<4} {axis}={level} {f:6.3g} Hz  "
                            f"rho_v = {radii[0]:.6f}  saturated {sat:.0%}"
                        )
    return rows


# --- noise -------------------------------------------------------------------------------------


def noise_sensor_study(cfg, axes: SensorAxes = SensorAxes(), progress=None) -> list[dict]:
    """One row per (plant, observer, axis, level, channel) of the noise study (``cfg``: its
    :class:`~wmr.studies.noise.NoiseConfig`) on the sensor axes. Delay axis: the study's white
    noise with the actuator delayed K steps, against the sampled loop's prediction with
    ``z^-K``. Encoder axis (v channel only: omega stays the truth): no white noise, the
    quantization alone, against the white count-error model (module docstring)."""
    from wmr.plants import nominal_robot

    robot = nominal_robot()
    rows = []
    for plant in cfg.plants:
        for kind in axes.observers:
            for axis, level, change in _sensor_variants(axes):
                quant = axis == "counts_per_rev"
                sc = change(noise_scenario(kind, cfg, True))
                if quant:
                    sc = replace(sc, noise=MeasurementNoise())
                dt = sc.control_dt
                radii = _radii(sc)
                trace, diverged = _run(sc, plant)
                stats = _noise_stats(trace, cfg.settle)
                sel = trace["t"] >= cfg.settle
                sat = _saturated_fraction(trace, sel, sc.actuator.torque_limit)
                for i, ch in enumerate(("v", "omega")):
                    if quant and ch == "omega":
                        continue
                    stable = radii[i] < 1.0 - stability.MARGIN
                    if quant:
                        q = 0.0 if level is None else velocity_quantum(level, robot.r, dt)
                        sigma = q / math.sqrt(12.0)  # of the white count error [m/s]
                        weyl = None if level is None else weyl_factor(level, 1.0, robot.r, dt)
                    else:
                        sigma = (cfg.sigma_v, cfg.sigma_w)[i]
                        weyl = None
                    pred = None
                    if stable:
                        pred = A.noise_response(
                            kind,
                            robot.inertia[i],
                            TUNED_GAINS.kp[i],
                            TUNED_GAINS.kd[i],
                            dt,
                            cfg.gamma,
                            TUNED_OBSERVER.eso_bandwidth[i],
                            n_freq=2048,
                            actuator_delay=0 if quant else level,
                            step_mean=quant,
                            differenced=quant,
                        )
                    sig, meas_key = ("v", "v_meas") if ch == "v" else ("omega", "omega_meas")
                    vn = trace[meas_key][sel] - trace[sig][sel]
                    rows.append(
                        {
                            "plant": plant,
                            "observer": kind,
                            "axis": axis,
                            "level": level,
                            "channel": ch,
                            "sigma": sigma,
                            "spectral_radius": radii[i],
                            "stable_predicted": stable,
                            "diverged": diverged,
                            "saturated_fraction": sat,
                            "rms_velocity_noise": float(np.sqrt(np.mean(vn**2))),
                            "weyl_factor": weyl,
                            "rms_tau": stats[ch]["rms_tau"],
                            "rms_tau_predicted": pred["tau"] * sigma if pred else None,
                            "rms_estimation_error": stats[ch]["rms_estimation_error"],
                            "rms_estimation_error_predicted": (
                                pred["delta_hat"] * sigma if pred else None
                            ),
                        }
                    )
                if progress is not None:
                    progress(
                        f"{plant:<6} {kind:<4} {axis}={level}  rms tau_v = "
                        f"{stats['v']['rms_tau']:.3g} N  saturated {sat:.0%}"
                    )
    return rows


__all__ = [
    "QUICK_AXES",
    "SensorAxes",
    "counts_per_step",
    "noise_sensor_study",
    "rejection_sensor_study",
    "velocity_quantum",
    "weyl_factor",
]

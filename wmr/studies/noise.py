"""The measurement-noise study (:func:`noise_study`) and its outputs.

**Noise study** (:func:`noise_study`): the same straight line without disturbance, with seeded
white noise on the controller's v and omega: RMS of the estimation error and of the torque per
observer, against the sampled loop's prediction.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from wmr.analysis import responses as A
from wmr.outputs.report import json_clean, md_table
from wmr.scenario import MeasurementNoise, Scenario
from wmr.scenario.params import ObserverParams
from wmr.scenario.tuning import TUNED_GAINS, TUNED_OBSERVER
from wmr.studies.scenarios import OBSERVERS, straight_line
from wmr.studies.sensors_report import noise_sensor_summary, sensors_text, write_sensor_rows
from wmr.studies.writers import _cfg_dict, _g, write_rows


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
    obs = ObserverParams(
        kind=kind, gamma=(cfg.gamma, cfg.gamma), eso_bandwidth=TUNED_OBSERVER.eso_bandwidth
    )
    noise = (
        MeasurementNoise(v=cfg.sigma_v, omega=cfg.sigma_w, seed=cfg.seed)
        if noisy
        else MeasurementNoise()
    )
    return straight_line(
        f"noise-{kind}{'' if noisy else '-clean'}", cfg.duration, observer=obs, noise=noise
    )


def _noise_stats(trace, settle: float) -> dict[str, dict[str, float]]:
    t = trace["t"]
    sel = t[:-1] >= settle
    eff = A.effective_disturbance(trace)
    out = {}
    for ch, (sig, ref, tau, dh, _, _) in A.CHANNEL_KEYS.items():
        err = (eff[ch] - trace[dh])[:-1][sel]
        tq = trace[tau][:-1][sel]
        de = (trace[sig] - trace[ref])[:-1][sel]
        out[ch] = {
            "rms_estimation_error": float(np.sqrt(np.mean(err**2))),
            "rms_tau": float(np.std(tq)),
            "rms_de": float(np.sqrt(np.mean(de**2))),
        }
    return out


def noise_study(cfg: NoiseConfig = NoiseConfig(), progress=None) -> list[dict]:
    """One row per (plant, observer, channel): noisy and noise-free statistics, and the sampled
    loop's prediction for the ideal plant (:func:`wmr.analysis.responses.noise_response`)."""
    from wmr import loop
    from wmr.plants import nominal_robot

    robot = nominal_robot()
    rows = []
    for plant in cfg.plants:
        for kind in cfg.observers:
            clean = _noise_stats(
                loop.run(noise_scenario(kind, cfg, False), plant, progress=False), cfg.settle
            )
            sc = noise_scenario(kind, cfg, True)
            noisy = _noise_stats(loop.run(sc, plant, progress=False), cfg.settle)
            for i, (ch, sigma) in enumerate((("v", cfg.sigma_v), ("omega", cfg.sigma_w))):
                pred = A.noise_response(
                    kind,
                    robot.inertia[i],
                    TUNED_GAINS.kp[i],
                    TUNED_GAINS.kd[i],
                    sc.control_dt,
                    cfg.gamma,
                    TUNED_OBSERVER.eso_bandwidth[i],
                    n_freq=2048,
                )
                rows.append(
                    {
                        "plant": plant,
                        "observer": kind,
                        "channel": ch,
                        "sigma": sigma,
                        "rms_estimation_error": noisy[ch]["rms_estimation_error"],
                        "rms_estimation_error_clean": clean[ch]["rms_estimation_error"],
                        "rms_estimation_error_predicted": pred["delta_hat"] * sigma,
                        "rms_tau": noisy[ch]["rms_tau"],
                        "rms_tau_clean": clean[ch]["rms_tau"],
                        "rms_tau_predicted": pred["tau"] * sigma,
                        "tau_noise_gain": noisy[ch]["rms_tau"] / sigma,
                        "rms_de": noisy[ch]["rms_de"],
                    }
                )
            if progress is not None:
                progress(
                    f"{plant:<6} {kind:<4} rms tau_v = {rows[-2]['rms_tau']:.3g} N, "
                    f"rms tau_w = {rows[-1]['rms_tau']:.3g} N m"
                )
    return rows


def noise_summary(rows: list[dict]) -> list[str]:
    head = [
        "plant",
        "observer",
        "channel",
        "sigma",
        "rms(dbar - delta_hat)",
        "predicted (ideal)",
        "noise-free",
        "rms tau",
        "predicted (ideal)",
        "noise-free",
        "tau gain (rms tau / sigma)",
    ]
    table = [
        [r["plant"], r["observer"], r["channel"], f"{r['sigma']:.2g}"]
        + [
            _g(r[k])
            for k in (
                "rms_estimation_error",
                "rms_estimation_error_predicted",
                "rms_estimation_error_clean",
                "rms_tau",
                "rms_tau_predicted",
                "rms_tau_clean",
                "tau_noise_gain",
            )
        ]
        for r in rows
    ]
    return md_table(head, table) + [""]


NOISE_TEXT = """\
Straight line at 1 m/s, no disturbance, white Gaussian measurement noise on the controller's
v (sigma = {sigma_v:g} m/s) and omega (sigma = {sigma_w:g} rad/s), seed {seed}; statistics over
t >= {settle:g} s of {duration:g} s. rms(dbar - delta_hat): estimation error against the effective
disturbance of the true (noise-free) velocity; rms tau: standard deviation of the channel torque.
Predicted: the sampled loop's white-noise response (`wmr.analysis.responses.noise_response`, ideal
plant). TDE differentiates the measurement: its gain is ~sqrt(2) m/dt.
"""


def write_noise(
    out: Path,
    rows: list[dict],
    cfg: NoiseConfig,
    summary: bool = True,
    sensor_rows: list[dict] | None = None,
    axes=None,
) -> list[str]:
    """noise.csv/json/png (and, given ``sensor_rows`` of
    :func:`wmr.studies.sensors.noise_sensor_study` on ``axes``, noise_sensors.csv/json/png) and
    summary.md if ``summary``; the names written."""
    from wmr import plots

    write_rows(out / "noise.csv", rows)
    (out / "noise.json").write_text(
        json.dumps({"config": _cfg_dict(cfg), "rows": json_clean(rows)}, indent=1) + "\n"
    )
    plots.save(plots.noise_bars(rows), out / "noise.png")
    files = ["noise.csv", "noise.json", "noise.png"]
    if sensor_rows:
        files += write_sensor_rows(out, "noise_sensors", sensor_rows, axes)
        plots.save(plots.noise_sensors(sensor_rows), out / "noise_sensors.png")
        files.append("noise_sensors.png")
    if summary:
        lines = [
            "# wmr study noise",
            "",
            NOISE_TEXT.format(**_cfg_dict(cfg)),
            "![noise](noise.png)",
            "",
            *noise_summary(rows),
            *(noise_sensor_lines(sensor_rows, axes) if sensor_rows else []),
        ]
        (out / "summary.md").write_text("\n".join(lines) + "\n")
        files.append("summary.md")
    return files


def noise_sensor_lines(sensor_rows: list[dict], axes) -> list[str]:
    """The summary's section on the sensor axes (:mod:`wmr.studies.sensors`)."""
    return [
        "## With sensors: actuator delay and encoder quantization",
        "",
        sensors_text(axes),
        "![noise with sensors](noise_sensors.png)",
        "",
        *noise_sensor_summary(sensor_rows),
    ]

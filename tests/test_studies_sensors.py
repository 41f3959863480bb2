"""The rejection and noise studies with real sensors (issue 16, item 3; wmr.studies.sensors):
the sampled loop's response with an actuator or measurement delay of K steps (z^-K) is what the
ideal plant does; the TDE's one-step-delay instability is predicted (wmr.analysis.stability) and
shows in the runs; encoder quantization against the white count-error model and the constant-speed
(Weyl) closed form."""

from __future__ import annotations

import math
from dataclasses import replace

import pytest

from wmr import loop, studies
from wmr.analysis import responses as A
from wmr.plants import nominal_robot
from wmr.scenario.sensors import SensorSpec
from wmr.scenario.tuning import TUNED_GAINS, TUNED_OBSERVER
from wmr.studies import sensors as SN

DT = 1e-3


def test_delayed_rejection_follows_the_delayed_sampled_loop():
    """Two steps of actuator delay, DOB and ESO, 5 and 50 Hz on the ideal plant: the measured
    ripple is the sampled loop's response with z^-2 on the plant's input within 1e-3 (the
    bound of tests/test_studies.py: the start transient's leftover, measured 2.5e-4 at worst),
    and the delay moves the prediction by more than that (the check can fail)."""
    cfg = replace(studies.QUICK_REJECTION, transient_high=8.0)
    axes = SN.SensorAxes(
        actuator_delays=(2,), counts_per_rev=(), frequencies=(5.0, 50.0), observers=("dob", "eso")
    )
    rows = SN.rejection_sensor_study(cfg, axes)
    assert len(rows) == 8
    m = nominal_robot()
    for r in rows:
        assert r["stable_predicted"] and not r["diverged"] and r["saturated_fraction"] == 0.0
        assert r["ripple"] == pytest.approx(r["ripple_discrete"], rel=1e-3), r
        i = 0 if r["channel"] == "v" else 1
        undelayed = A.discrete_response(
            r["observer"],
            [r["frequency_hz"]],
            m.inertia[i],
            TUNED_GAINS.kp[i],
            TUNED_GAINS.kd[i],
            gamma=cfg.gamma,
            eso_bandwidth=TUNED_OBSERVER.eso_bandwidth[i],
        )["ripple"][0]
        if r["observer"] == "eso" and r["frequency_hz"] == 5.0:
            # the ESO's estimate lags the most at 5 Hz: the delay shows there (4 %, computed)
            assert abs(r["ripple_discrete"] / undelayed - 1.0) > 1e-2, r


def test_measurement_delay_response_is_the_sampled_loop_with_z_minus_k():
    """Three steps of [sensors] delay, DOB at 5 Hz, ideal plant: ripple and estimation error
    against discrete_response(measurement_delay=3), 1e-3 (as above)."""
    cfg = studies.QUICK_REJECTION
    sc = studies.rejection_scenario(5.0, "dob", cfg)
    sc = replace(sc, sensors=SensorSpec(delay=3 * DT))
    _, periods = cfg.window(5.0)
    meas = studies.measure_rejection(loop.run(sc, "ideal"), 5.0, periods)
    m = nominal_robot()
    pred = A.discrete_response(
        "dob", [5.0], m.m_v, TUNED_GAINS.kp[0], TUNED_GAINS.kd[0], measurement_delay=3
    )
    assert meas["v"]["ripple"] / cfg.amplitude_v == pytest.approx(pred["ripple"][0], rel=1e-3)
    assert meas["v"]["estimation"] / cfg.amplitude_v == pytest.approx(
        pred["estimation"][0], rel=1e-3
    )


@pytest.fixture(scope="module")
def noise_rows():
    axes = SN.SensorAxes(actuator_delays=(0, 1), counts_per_rev=(4096, 1024))
    rows = SN.noise_sensor_study(studies.QUICK_NOISE, axes)
    return {(r["observer"], r["axis"], r["level"], r["channel"]): r for r in rows}


def test_tde_one_step_delay_is_predicted_unstable_and_the_run_saturates(noise_rows):
    """wmr.analysis.stability with delay_steps=1: the TDE's loop leaves the unit circle (rho =
    1.00056 on v, computed) while the other observers keep theirs; the run with the study's noise
    grows into the 1.5 N m limit (a part of the window saturated), the delay-free one never touches
    it, and the others follow the delayed prediction: rms torque within 15 % (the bound of
    tests/test_studies.py; 2 s of statistics here, measured < 1.5 %)."""
    for ch in ("v", "omega"):
        tde0, tde1 = (
            noise_rows[("tde", "actuator_delay", 0, ch)],
            noise_rows[("tde", "actuator_delay", 1, ch)],
        )
        assert tde0["stable_predicted"] and tde0["saturated_fraction"] == 0.0
        assert not tde1["stable_predicted"] and tde1["spectral_radius"] > 1.0
        assert tde1["saturated_fraction"] > 0.0 and tde1["rms_tau_predicted"] is None
        for kind in ("dob", "eso", "none"):
            r = noise_rows[(kind, "actuator_delay", 1, ch)]
            assert r["stable_predicted"] and r["saturated_fraction"] == 0.0
            assert r["rms_tau"] == pytest.approx(r["rms_tau_predicted"], rel=0.15), r


def test_quantization_noise_against_the_white_model_and_the_weyl_closed_form(noise_rows):
    """v from 4096- and 1024-count encoders at 1 m/s, no other noise. Without an observer the
    loop barely moves v (rms 3e-5 m/s), so the count error is the constant-speed sequence
    frac(k alpha): v's error rms is q sqrt(f (1 - f)) (2 %: the equidistribution of ~2000
    samples, discrepancy ~log(n)/n < 0.4 %, and the step-mean vs end-of-step speed, ~1e-3),
    and the torque, kd times it (the kp integral of a differenced bounded sequence adds ~1e-4),
    is the white model's times the Weyl factor (2 %). The DOB at 4096 counts: its torque is
    dominated by its feedthrough gamma m = 180 N per m/s of the noise, which weights the
    high frequencies where both models agree: 5 % (measured 0.6 %). The TDE amplifies it most:
    its commanded torque noise is > 50x the DOB's (measured ~86x), saturating the motors."""
    r = nominal_robot().r
    for cpr in (4096, 1024):
        q = SN.velocity_quantum(cpr, r, DT)
        f = SN.counts_per_step(cpr, 1.0, r, DT) % 1.0
        none = noise_rows[("none", "counts_per_rev", cpr, "v")]
        assert none["sigma"] == pytest.approx(q / math.sqrt(12.0), rel=1e-12)
        assert none["rms_velocity_noise"] == pytest.approx(q * math.sqrt(f * (1 - f)), rel=0.02)
        assert none["rms_tau"] / none["rms_tau_predicted"] == pytest.approx(
            none["weyl_factor"], rel=0.02
        )
    dob = noise_rows[("dob", "counts_per_rev", 4096, "v")]
    assert dob["rms_tau"] / dob["rms_tau_predicted"] == pytest.approx(dob["weyl_factor"], rel=0.05)
    tde = noise_rows[("tde", "counts_per_rev", 4096, "v")]
    assert tde["rms_tau"] > 50.0 * dob["rms_tau"]
    assert tde["saturated_fraction"] > 0.99

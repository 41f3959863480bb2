"""The sampled-data closed loop on the ideal plant: agreement with the continuous-time
reference, long runs, reproducibility, angle wrapping, what the DOB buys, and metrics."""

from __future__ import annotations

import math
import warnings
from dataclasses import replace

import numpy as np
import pytest

from wmr import loop, metrics, presets
from wmr.continuous import solve
from wmr.dynamics import wrap_angle
from wmr.plants import nominal_robot
from wmr.trace import BASE_SIGNALS, TRAJECTORY_SIGNALS, Trace

COMPARED = ("v", "omega", "x", "y", "theta", "e_v", "e_w")
T_COMPARE = 10.0
STRIDE_T = 0.05  # compare every 50 ms


@pytest.fixture(scope="module")
def continuous_refs():
    """solve_ivp references (rtol = atol = 1e-10: error ~1e-9, negligible vs O(dt) = 1e-3)."""
    t_eval = np.arange(0.0, T_COMPARE + 1e-9, STRIDE_T)
    return {
        name: solve(presets.get(name).with_duration(T_COMPARE), nominal_robot(), t_eval=t_eval)
        for name in presets.PAPER_PRESETS
    }


def _discrete_error(name, dt, ref):
    sc = replace(presets.get(name).with_duration(T_COMPARE), control_dt=dt)
    tr = loop.run(sc)
    stride = int(round(STRIDE_T / dt))
    assert np.allclose(tr["t"][::stride], ref["t"], rtol=0, atol=1e-12)
    return {k: float(np.max(np.abs(tr[k][::stride] - ref[k]))) for k in COMPARED}


@pytest.mark.parametrize("name", presets.PAPER_PRESETS)
def test_discrete_loop_agrees_with_continuous_reference(name, continuous_refs):
    ref = continuous_refs[name]
    errs = [_discrete_error(name, dt, ref) for dt in (2e-3, 1e-3, 5e-4)]
    dt = 1e-3
    for k in COMPARED:
        # O(dt): the ZOH acts as a dt/2 delay of the control force (shown exactly for the PD
        # loop in test_controllers); over 10 s a delay moves a state by ~ (dt/2) x its rate
        # (v ~ 2 m/s, omega ~ 1 rad/s) amplified by the lightly damped loops (zeta ~ 0.05):
        # measured err/dt <= 4.8 [unit/s] over all presets and signals. Tolerance 10 dt.
        assert errs[1][k] <= 10.0 * dt, (k, errs[1][k])
        # First-order convergence: halving dt halves the error, up to the O(dt) relative
        # residual of the next order (~dt x rate ~ 0.5 %; measured ratios 1.9994-2.0039 over
        # all presets and signals); (1.95, 2.05).
        for coarse, fine in ((errs[0], errs[1]), (errs[1], errs[2])):
            assert 1.95 < coarse[k] / fine[k] < 2.05, (k, coarse[k], fine[k])


def _ripple(t, sig, w, lo, hi):
    """Amplitude of the w-sinusoid in sig over [lo, hi) by least squares (plus offset and a
    linear trend, which absorb any slow residue); also returns the offset."""
    s = (t >= lo) & (t < hi)
    tt = t[s]
    a = np.column_stack([np.sin(w * tt), np.cos(w * tt), np.ones_like(tt), tt - tt.mean()])
    c, *_ = np.linalg.lstsq(a, sig[s], rcond=None)
    return math.hypot(c[0], c[1]), c[2]


def test_one_hour_run_is_finite_bounded_and_does_not_drift():
    # record_every = 37 (not 100): at 1 kHz, every 100th sample falls at a whole period of
    # both the 20 Hz and the 10 Hz disturbance, which would alias the ripple to a constant.
    # 37 ms sampling aliases 20 Hz to 7 Hz and leaves 10 Hz alone. 97k samples ~ 17 MB.
    sc = replace(presets.get("paper-velocity"), duration=3600.0, record_every=37)
    with warnings.catch_warnings(), np.errstate(all="raise"):
        warnings.simplefilter("error", RuntimeWarning)
        tr = loop.run(sc, progress=False)
    assert len(tr) == 3_600_000 // 37 + 1
    for k in tr.names:
        assert np.all(np.isfinite(tr[k])), k
    t = tr["t"]
    assert t[-1] == pytest.approx(3600.0, abs=0.037)
    robot = nominal_robot()
    # The DOB estimate is a convex combination of step-means of delta = d (constant reference),
    # so it can never exceed the disturbance amplitude (0.1 N, 0.15 N m).
    assert np.max(np.abs(tr["delta_hat_v"])) <= 0.1
    assert np.max(np.abs(tr["delta_hat_w"])) <= 0.15
    gamma, kp, kd = 8.0, 3.5, 0.6
    for ch, m, A, w in (("v", robot.m_v, 0.1, 40 * math.pi), ("w", robot.m_w, 0.15, 20 * math.pi)):
        # Once the start has decayed the estimate is the DOB's steady response to A sin(w t):
        # amplitude A |G| = A gamma / sqrt(w^2 + gamma^2) (6.35e-3 N, 1.89e-2 N m); measured
        # max over t > 600 s 0.998 / 1.000 of it (the 37 ms samples hit near the peaks); the
        # sampled DOB's gain differs from the continuous one by ~1 %: bound 1.05 x.
        steady = t > 600.0
        bound = A * gamma / math.hypot(w, gamma)
        assert np.max(np.abs(tr[f"delta_hat_{ch}"][steady])) <= 1.05 * bound, ch
        de = tr[f"de_{ch}"]
        early, off_early = _ripple(t, de, w, 600.0, 700.0)
        late, off_late = _ripple(t, de, w, 3500.0, 3600.0)
        # No drift: the steady ripple at the end equals the one after the transient decayed.
        # The PD transient decays as exp(-kd t / 2m) (slowest: v, 1/30 s^-1): at 600 s it is
        # ~2 exp(-20) = 4e-9 (5e-5 of the 9e-5 ripple), but it oscillates at ~0.6 rad/s, far
        # from the fitted 40 pi rad/s, and the fit's offset and trend absorb most of it
        # (measured 2.4e-8 relative on v, 1.8e-13 on omega); 1e-6.
        assert late == pytest.approx(early, rel=1e-6)
        # Offsets: no DC drift. Early: the mean of that 4e-9, 0.6 rad/s transient over the
        # 100 s window, ~4e-9 / (0.6 * 100) = 7e-11 (measured 1.2e-11); 1e-10. Late: the
        # transient is e^{-120}, rounding of ~1e-4 values only (measured 4.5e-18); 1e-15.
        assert abs(off_late) < 1e-15 and abs(off_early) < 1e-10
        # The ripple is what the continuous loop predicts: e' = -s (1 - H) / (m s^2 + kd s + kp)
        # delta with H = gamma / (s + gamma). The sampled DOB's extra dt/2 lag changes |1 - H|
        # by ~|H| w dt / 2 < 0.5 %: tolerance 1 %.
        s = 1j * w
        pred = A * abs(s * (1 - gamma / (s + gamma)) / (m * s * s + kd * s + kp))
        assert late == pytest.approx(pred, rel=0.01)


def test_reruns_are_bit_identical(tmp_path):
    for name in ("paper-circle", "paper-velocity"):
        sc = presets.get(name).with_duration(3.0)
        a, b = loop.run(sc), loop.run(sc)
        assert a.equal(b)
        a.save(tmp_path / f"{name}.npz")
        assert Trace.load(tmp_path / f"{name}.npz").equal(a)
    # And equal() does detect a one-ulp change.
    b.signals["v"][7] = np.nextafter(b.signals["v"][7], np.inf)
    assert not a.equal(b)


def test_theta_e_stays_wrapped_over_many_laps():
    base = presets.get("tuned-circle").with_duration(15.0)  # omega_r = 1: 2.4 laps
    tr = loop.run(base)
    the = tr["theta_e"]
    assert np.all(the > -math.pi) and np.all(the <= math.pi)
    assert tr["theta_r"][-1] - tr["theta_r"][0] > 4 * math.pi
    # The recorded error is wrap(theta_r - theta) (theta itself is continuous, unwrapped).
    # Both are float64 angles ~15 rad: their difference is exact to ~4e-15.
    np.testing.assert_allclose(the, wrap_angle(tr["theta_r"] - tr["theta"]), rtol=0, atol=1e-13)
    assert tr["theta"][-1] > 4 * math.pi
    # The law sees only the wrapped error: a start heading two full turns off (th_e(0) =
    # 0.5 + 4 pi) must give the same motion, theta offset by exactly -4 pi.
    pe = base.initial.pose_error
    shifted = replace(
        base, initial=replace(base.initial, pose_error=(pe[0], pe[1], pe[2] + 4 * math.pi))
    )
    tr2 = loop.run(shifted)
    # Differences start at the rounding of pe[2] + 4 pi (~2e-15) and are carried by a stable
    # loop over 15 s (measured 3.7e-14 in theta_e and theta, <= 8.6e-14 in x, y, v, omega);
    # 1e-12.
    np.testing.assert_allclose(tr2["theta_e"], the, rtol=0, atol=1e-12)
    for k in ("x", "y", "v", "omega"):
        np.testing.assert_allclose(tr2[k], tr[k], rtol=0, atol=1e-12, err_msg=k)
    np.testing.assert_allclose(tr2["theta"], tr["theta"] - 4 * math.pi, rtol=0, atol=1e-12)


@pytest.mark.parametrize("kind", ["dob", "none"])
def test_ramp_reference_what_the_dob_buys(kind):
    """paper-ramp: v_d = t, omega_d = 0.5 t, so delta = d + m a with constant m a.

    Closed loop m e'' + kd e' + kp e = delta_hat - delta. Without observer the steady state is
    e = -m a / kp (the robot lags: -9/3.5 = -2.571 m, -2.5/3.5 = -0.714 rad); with the DOB
    delta_hat -> delta and e -> 0. In both cases e' -> 0.
    """
    sc = replace(presets.get("paper-ramp"), duration=400.0, record_every=10)
    sc = replace(sc, observer=replace(sc.observer, kind=kind))
    tr = loop.run(sc)
    t = tr["t"]
    tail = t >= 380.0
    robot = nominal_robot()
    for i, (ch, m, a, A, w) in enumerate(
        (("v", robot.m_v, 1.0, 0.1, 40 * math.pi), ("w", robot.m_w, 0.5, 0.15, 20 * math.pi))
    ):
        kp, kd = sc.gains.kp[i], sc.gains.kd[i]
        expected = 0.0 if kind == "dob" else -m * a / kp
        # Tolerance: disturbance ripple in e, A / |kp - m w^2| <= 7.6e-6, plus the PD transient
        # (amplitude < 5, measured max |e| in the first minute), decaying as exp(-kd t / 2m):
        # at 380 s 5 exp(-12.7) = 1.5e-5 (v) and 5 exp(-22.8) ~ 1e-9 (omega).
        tol = A / abs(kp - m * w * w) + 5.0 * math.exp(-kd / (2 * m) * 380.0)
        assert np.max(np.abs(tr[f"e_{ch}"][tail] - expected)) <= tol
        # e' -> 0 up to its ripple A / (m w) (<= 2.4e-4) and the transient rate (< 1e-6).
        assert np.max(np.abs(tr[f"de_{ch}"][tail])) <= 1.1 * A / (m * w) + 1e-6
        if kind == "dob":
            # The DOB estimates the constant m a: its error is the sinusoid's |1 - H|, <= A.
            err = tr[f"delta_{ch}"][tail] - tr[f"delta_hat_{ch}"][tail]
            assert np.max(np.abs(err)) <= A
            # The mean over the tail: 2001 samples at 100 Hz, whole periods of the 20 / 10 Hz
            # estimate ripple plus one sample, so the mean keeps <= A |G| / 2001 of it
            # (3.2e-6 N, 9.5e-6 N m; measured 3.2e-5 A and 8.0e-6 A); 1e-4 A.
            assert np.mean(tr[f"delta_hat_{ch}"][tail]) == pytest.approx(m * a, abs=1e-4 * A)


# --- metrics on a synthetic trace -------------------------------------------------------------


def _synthetic(n=1000, trajectory=True):
    k = np.arange(n)
    names = BASE_SIGNALS + (TRAJECTORY_SIGNALS if trajectory else ())
    sig = {name: np.zeros(n) for name in names}
    sig["t"] = k * 1e-2
    sig["de_v"] = np.sin(2 * math.pi * 10 * k / n)  # 10 whole periods
    sig["de_w"] = np.full(n, -0.3)
    sig["e_v"] = k * 1e-3
    sig["e_w"] = -np.cos(2 * math.pi * 5 * k / n)
    sig["delta_v"] = np.full(n, 2.5)
    sig["delta_hat_v"] = np.full(n, 0.5)
    sig["delta_w"] = np.cos(2 * math.pi * 10 * k / n)
    sig["tau_r"] = np.where(k == 123, -7.0, 1.0)
    sig["tau_l"] = np.linspace(-2.0, 3.0, n)
    if trajectory:
        sig["x_e"] = np.full(n, 3.0)
        sig["y_e"] = np.full(n, -4.0)
        sig["theta_e"] = np.where(k == 10, 1.5, -0.25)
    sig["slip_v"] = 2.0 * np.sin(2 * math.pi * 10 * k / n)
    return Trace(sig, {})


def test_metrics_closed_form_values():
    m = metrics.compute(_synthetic())
    # Uniform samples of whole periods: mean(sin^2) = 1/2 exactly (discrete orthogonality),
    # so every RMS below is exact to round-off (1e-15).
    r2 = 1 / math.sqrt(2)
    assert m["rms_de_v"] == pytest.approx(r2, rel=1e-14)
    assert m["ss_rms_de_v"] == pytest.approx(r2, rel=1e-14)  # last 200 samples = 2 periods
    assert m["final_abs_de_v"] == pytest.approx(1.0, rel=1e-15)  # last 50 include sin(3pi/2)
    assert m["rms_de_w"] == m["ss_rms_de_w"] == m["final_abs_de_w"] == pytest.approx(0.3)
    assert m["final_abs_e_v"] == pytest.approx(0.999, rel=1e-15)  # max of the last 5 %
    # final_abs_e_w: the largest |e_w| over the last 5 % (k = 950..999), computed directly.
    kk = np.arange(950, 1000)
    assert m["final_abs_e_w"] == pytest.approx(
        np.max(np.abs(np.cos(2 * math.pi * 5 * kk / 1000))), rel=1e-15
    )
    assert m["rms_dob_error_v"] == pytest.approx(2.0, rel=1e-15)
    assert m["ss_rms_dob_error_v"] == pytest.approx(2.0, rel=1e-15)
    assert m["rms_dob_error_w"] == pytest.approx(r2, rel=1e-14)
    assert m["max_abs_tau_r"] == 7.0 and m["max_abs_tau_l"] == 3.0
    assert m["final_pos_error"] == pytest.approx(5.0, rel=1e-15)
    assert m["rms_pos_error"] == pytest.approx(5.0, rel=1e-15)
    assert m["ss_rms_pos_error"] == pytest.approx(5.0, rel=1e-15)
    assert m["final_abs_theta_e"] == 0.25 and m["max_abs_theta_e"] == 1.5
    assert m["rms_slip_v"] == pytest.approx(math.sqrt(2.0), rel=1e-14)
    assert "rms_slip_w" not in m
    assert all(isinstance(v, float) for v in m.values())


def test_metrics_without_trajectory_signals():
    m = metrics.compute(_synthetic(trajectory=False))
    assert "final_pos_error" not in m and "max_abs_theta_e" not in m
    assert m["rms_de_v"] == pytest.approx(1 / math.sqrt(2), rel=1e-14)


def test_plant_built_for_another_control_period_is_refused():
    from wmr.errors import ConfigError
    from wmr.plants.ideal import IdealPlant

    sc = presets.get("paper-velocity").with_duration(1.0)
    plant = IdealPlant(nominal_robot(), 0.002, sc.disturbances)
    with pytest.raises(ConfigError, match=r"^control_dt: the scenario's 0.001 s differs"):
        loop.run(sc, plant)


def test_noise_at_a_step_does_not_depend_on_the_duration():
    """The measurement noise is drawn per step, interleaved: a longer run sees the same noise
    over the common prefix (bit-identical v_meas)."""
    from wmr.scenario import MeasurementNoise

    sc = replace(presets.get("tuned-velocity"), noise=MeasurementNoise(v=1e-3, omega=1e-3, seed=4))
    short = loop.run(sc.with_duration(1.0))
    long = loop.run(sc.with_duration(5.0))
    n = len(short)
    assert np.array_equal(short["v_meas"], long["v_meas"][:n])
    assert np.array_equal(short["omega_meas"], long["omega_meas"][:n])
    # the noise is what was asked for: std within 5 % (5001 samples: relative sd ~ 1 %)
    assert np.std(long["v_meas"] - long["v"]) == pytest.approx(1e-3, rel=0.05)

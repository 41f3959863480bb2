"""The sampled-data closed loop on the ideal plant: agreement with the continuous-time
reference, long runs, reproducibility, angle wrapping, what the DOB buys, and metrics."""

from __future__ import annotations

import math
import re
import sys
import warnings
from dataclasses import replace

import numpy as np
import pytest

from wmr import api, loop
from wmr.actuators import ActuatorSpec
from wmr.analysis import metrics
from wmr.analysis.continuous import solve
from wmr.dynamics import wrap_angle
from wmr.errors import ConfigError, DivergedError, PluginError
from wmr.plants import nominal_robot
from wmr.plants.ideal import IdealPlant
from wmr.scenario import InitialState, MeasurementNoise, Scenario, presets
from wmr.scenario.params import Gains, ObserverParams
from wmr.scenario.references import CircleReference, VelocityReference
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


@pytest.mark.slow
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
    sc = presets.get("paper-velocity").with_duration(1.0)
    plant = IdealPlant(nominal_robot(), 0.002, sc.disturbances)
    with pytest.raises(ConfigError, match=r"^control_dt: the scenario's 0.001 s differs"):
        loop.run(sc, plant)


def test_noise_at_a_step_does_not_depend_on_the_duration():
    """The measurement noise is drawn per step, interleaved: a longer run sees the same noise
    over the common prefix (bit-identical v_meas)."""
    sc = replace(presets.get("tuned-velocity"), noise=MeasurementNoise(v=1e-3, omega=1e-3, seed=4))
    short = loop.run(sc.with_duration(1.0))
    long = loop.run(sc.with_duration(5.0))
    n = len(short)
    assert np.array_equal(short["v_meas"], long["v_meas"][:n])
    assert np.array_equal(short["omega_meas"], long["omega_meas"][:n])
    # the noise is what was asked for: std within 5 % (5001 samples: relative sd ~ 1 %)
    assert np.std(long["v_meas"] - long["v"]) == pytest.approx(1e-3, rel=0.05)


# --- the loop's protocol, observed with probe controllers and plants --------------------------
#
# The probes below see what the loop passes and does; the ideal plant under held torques and no
# disturbance has a closed form (v, omega linear in t), so the motion they cause is checked
# against it, not against the loop's own arithmetic.

UNLIMITED = ActuatorSpec(torque_limit=math.inf)
ROBOT = nominal_robot()


def _probe_scenario(steps=5, **kw) -> Scenario:
    """A velocity scenario of ``steps`` control steps at 1 ms, unlimited torque, no observer."""
    kw.setdefault("reference", VelocityReference(v=2.0, omega=1.0, v_rate=0.5, omega_rate=-0.25))
    kw.setdefault("actuator", UNLIMITED)
    return Scenario(
        name=kw.pop("name", "probe"),
        mode=kw.pop("mode", "velocity"),
        duration=steps * kw.get("control_dt", 1e-3),
        gains=Gains(kp=1.0, kd=1.0),
        observer=ObserverParams(kind="none"),
        **kw,
    )


class _Held(api.Controller):
    """Holds ``torques(step)``; logs every call and a snapshot of each measurement it sees."""

    name = "held"

    def __init__(self, torques=lambda k: (0.0, 0.0), log=None):
        self.torques = torques
        self.log = [] if log is None else log
        self.seen = []

    def reset(self, m):
        self.log.append(("reset", m.step))

    def compute(self, m):
        self.log.append(("compute", m.step))
        self.seen.append(m.as_dict())
        return self.torques(m.step)

    def applied(self, tau_r, tau_l):
        self.log.append(("applied", tau_r, tau_l))


class _SpyPlant(IdealPlant):
    """The ideal plant, logging its inputs, records and polls (with the time it is at)."""

    extra_signals = ("spy_tau_sum",)

    def __init__(self, sc, log=None, **kw):
        super().__init__(ROBOT, sc.control_dt, sc.disturbances, actuator=sc.actuator, **kw)
        self.log = [] if log is None else log
        inner = self.step  # the torque or the DC step, whichever the loop would call

        def step(u_r, u_l):
            self.log.append(("step", u_r, u_l))
            inner(u_r, u_l)

        self.step = step

    def bind(self, arrays):
        self.arrays = arrays

    def record(self, j, tau_r, tau_l):
        self.log.append(("plant.record", j))
        self.arrays["spy_tau_sum"][j] = tau_r + tau_l

    def poll(self):
        self.log.append(("poll", round(self.t / self.dt)))


def test_each_step_measures_computes_records_steps_then_reports_the_applied_torques():
    """The protocol's order: reset once, then per step compute -> controller record -> plant
    record -> plant.step -> applied; the last step (k = n) is measured, computed and recorded
    but not advanced; the plant is polled after the run's last chunk."""
    log = []

    class Rec(_Held):
        signals = ("rec_j",)

        def bind(self, arrays):
            self.rec = arrays["rec_j"]

        def record(self, j):
            log.append(("record", j))
            self.rec[j] = 10.0 + j

    sc = _probe_scenario(steps=3)
    plant = _SpyPlant(sc, log)
    ctrl = Rec(lambda k: (0.1 * k, -0.2), log)
    tr = loop.run(sc, plant, ctrl)
    expected = [("reset", 0)]
    for k in range(4):
        expected += [("compute", k), ("record", k), ("plant.record", k)]
        if k < 3:
            expected += [("step", 0.1 * k, -0.2), ("applied", 0.1 * k, -0.2)]
    expected.append(("poll", 3))
    assert log == expected
    assert list(tr["rec_j"]) == [10.0, 11.0, 12.0, 13.0]
    assert list(tr["spy_tau_sum"]) == [0.1 * k - 0.2 for k in range(4)]
    # 1e-15: the plant's t is k dt in floats (3 * 1e-3 rounds to 0.003 within an ulp)
    assert tr.meta["steps"] == 3 and plant.t == pytest.approx(3e-3, abs=1e-15)


def test_the_measurement_is_the_plants_state_and_the_reference_closed_form():
    """Constant wheel torques on the ideal plant without disturbance: v, omega are linear in t
    (tau_v = (tau_r + tau_l) / r, tau_w = (tau_r - tau_l) R / r); the controller sees exactly
    the plant's state, the velocity reference v + v_rate t (its rates), the applied torques of
    the previous step, NaN for the trajectory fields; the trace records the same."""
    tau_r, tau_l = 0.3, 0.1
    sc = _probe_scenario(steps=20, initial=InitialState(v=0.5, omega=0.2, pose=(1.0, -2.0, 0.3)))
    ctrl = _Held(lambda k: (tau_r, tau_l))
    tr = loop.run(sc, "ideal", ctrl)
    dt, r, R = 1e-3, ROBOT.r, ROBOT.R
    t = np.arange(21) * dt
    assert np.array_equal(tr["t"], t)  # t_k = k dt exactly
    # closed form: the plant integrates the held torques exactly; rounding of ~20 additions
    # of ~1e-4 to ~1: 1e-14
    v = 0.5 + (tau_r + tau_l) / r * t / ROBOT.m_v
    w = 0.2 + (tau_r - tau_l) * R / r * t / ROBOT.m_w
    np.testing.assert_allclose(tr["v"], v, rtol=0, atol=1e-14)
    np.testing.assert_allclose(tr["omega"], w, rtol=0, atol=1e-14)
    # the heading integrates omega exactly (quadratic in t): same rounding
    np.testing.assert_allclose(
        tr["theta"], 0.3 + 0.2 * t + 0.5 * (tau_r - tau_l) * R / r / ROBOT.m_w * t**2, atol=1e-14
    )
    assert tr["x"][0] == 1.0 and tr["y"][0] == -2.0
    assert np.all(np.diff(tr["x"]) > 0) and np.all(np.diff(tr["y"]) > 0)  # heading ~0.3 rad
    seen = ctrl.seen
    assert [m["step"] for m in seen] == list(range(21))
    for k, m in enumerate(seen):
        assert m["t"] == t[k]
        for f in ("v", "omega", "x", "y", "theta"):
            assert m[f] == tr[f][k], (k, f)
        # rolling: the encoders see (v +- R omega) / r (rounding of one sum: 1e-14)
        assert m["wheel_speed_r"] == pytest.approx((m["v"] + R * m["omega"]) / r, abs=1e-14)
        assert m["wheel_speed_l"] == pytest.approx((m["v"] - R * m["omega"]) / r, abs=1e-14)
        assert (m["v_ref"], m["omega_ref"]) == (2.0 + 0.5 * t[k], 1.0 - 0.25 * t[k])
        assert (m["v_ref_rate"], m["omega_ref_rate"]) == (0.5, -0.25)
        expected_applied = (0.0, 0.0) if k == 0 else (tau_r, tau_l)
        assert (m["tau_r_applied"], m["tau_l_applied"]) == expected_applied
        for f in ("x_r", "y_r", "theta_r", "v_r", "omega_r", "x_e", "y_e", "theta_e"):
            assert math.isnan(m[f]), f
        assert (m["dt"], m["robot"], m["mode"]) == (dt, ROBOT, "velocity")
        assert m["actuator"].kind == "torque" and m["actuator"].spec == UNLIMITED
    assert np.all(tr["tau_r"] == tau_r) and np.all(tr["tau_l"] == tau_l)
    assert np.all(tr["tau_r_applied"] == tau_r) and np.all(tr["tau_l_applied"] == tau_l)
    assert "v_meas" not in tr and "x_r" not in tr  # no noise, velocity mode
    # the reference a controller that records none is scored on (one product and sum of values
    # ~2: rounding 4e-16; 1e-15)
    np.testing.assert_allclose(tr["v_ref"], 2.0 + 0.5 * t, rtol=0, atol=1e-15)


def test_the_recorded_disturbance_is_the_plants_and_never_in_the_measurement():
    """d_v, d_w are recorded (different constants per channel); the controller never sees
    them, only their effect: v falls at d_v / m_v, omega at d_w / m_w (closed form)."""
    from wmr.scenario import disturbances as D

    sc = _probe_scenario(
        steps=10,
        disturbances=(
            D.Constant(channel="v", amplitude=0.9),
            D.Constant(channel="omega", amplitude=-0.5),
        ),
    )
    ctrl = _Held()
    tr = loop.run(sc, "ideal", ctrl)
    assert np.all(tr["d_v"] == 0.9) and np.all(tr["d_w"] == -0.5)
    t = tr["t"]
    # v, omega ~1e-4 after 10 exact-integration steps: rounding ~1e-19; 1e-15
    np.testing.assert_allclose(tr["v"], -0.9 * t / ROBOT.m_v, rtol=0, atol=1e-15)
    np.testing.assert_allclose(tr["omega"], 0.5 * t / ROBOT.m_w, rtol=0, atol=1e-15)
    assert not any(k.startswith(("d_", "delta")) for k in ctrl.seen[0])


def test_trajectory_mode_measures_the_reference_robot_and_the_pose_error():
    """Trajectory mode: the robot starts at the pose whose error against the reference's start
    is initial.pose_error; every step the controller sees the reference pose (eq. 31), its
    speeds, the wrapped error (eq. 32), NaN for the velocity reference; the trace records the
    reference and the error."""
    from wmr.dynamics import pose_error

    ref = CircleReference(v=1.5, omega=-0.8, pose0=(0.5, 1.0, 2.0))
    sc = _probe_scenario(
        steps=8,
        mode="trajectory",
        reference=ref,
        initial=InitialState(v=0.3, omega=0.1, pose_error=(0.2, -0.1, 0.4)),
    )
    ctrl = _Held(lambda k: (0.2, -0.1))
    tr = loop.run(sc, "ideal", ctrl)
    x0, y0, th0 = loop.initial_pose(sc)
    # the error of the start pose is the scenario's (pose_from_error inverts eq. 32; rounding
    # of a rotation of ~1 m values: 1e-15)
    assert pose_error(x0, y0, th0, *ref.pose(0.0)) == pytest.approx((0.2, -0.1, 0.4), abs=1e-15)
    assert (tr["x"][0], tr["y"][0], tr["theta"][0]) == (x0, y0, th0)
    for k, m in enumerate(ctrl.seen):
        t = k * 1e-3
        pose_r = ref.pose(t)
        assert (m["x_r"], m["y_r"], m["theta_r"]) == pose_r
        err = pose_error(m["x"], m["y"], m["theta"], *pose_r)
        assert (m["x_e"], m["y_e"], m["theta_e"]) == err
        assert (m["v_r"], m["omega_r"]) == (1.5, -0.8)
        for f in ("v_ref", "omega_ref", "v_ref_rate", "omega_ref_rate"):
            assert math.isnan(m[f]), f
        assert m["mode"] == "trajectory"
        row = tuple(tr[s][k] for s in TRAJECTORY_SIGNALS)
        assert row == pose_r + err
        assert (m["x"], m["y"], m["theta"], m["v"], m["omega"]) == tuple(
            tr[s][k] for s in ("x", "y", "theta", "v", "omega")
        )
    assert "v_ref" not in tr  # no velocity reference to score in trajectory mode


def test_velocity_mode_starts_at_the_initial_pose():
    sc = _probe_scenario(steps=1, initial=InitialState(pose=(3.0, 4.0, -1.0)))
    assert loop.initial_pose(sc) == (3.0, 4.0, -1.0)
    ctrl = _Held()
    loop.run(sc, "ideal", ctrl)
    assert (ctrl.seen[0]["x"], ctrl.seen[0]["y"], ctrl.seen[0]["theta"]) == (3.0, 4.0, -1.0)


def test_record_every_keeps_every_nth_step_and_the_controller_records_at_those_only():
    """record_every = 3 over 10 steps: samples of steps 0, 3, 6, 9 (n // 3 + 1 of them); the
    controller's record gets the sample index; the run still takes all 10 steps."""
    calls = []

    class Rec(_Held):
        signals = ("rec_step",)

        def bind(self, arrays):
            self.out = arrays["rec_step"]

        def compute(self, m):
            self.k = m.step
            return 0.1, 0.1

        def record(self, j):
            calls.append(j)
            self.out[j] = self.k

    sc = replace(_probe_scenario(steps=10), record_every=3)
    plant = _SpyPlant(sc)
    tr = loop.run(sc, plant, Rec())
    assert len(tr) == 4 and calls == [0, 1, 2, 3]
    assert list(tr["rec_step"]) == [0.0, 3.0, 6.0, 9.0]
    assert np.array_equal(tr["t"], np.array([0, 3, 6, 9]) * 1e-3)
    assert sum(1 for e in plant.log if e[0] == "step") == 10
    assert tr.meta["steps"] == 10 and tr.meta["record_every"] == 3
    # v at the samples: the closed form at steps 0, 3, 6, 9 (tau_v = 0.2 / r held); v ~4e-3
    # after 9 sums of 4e-4: rounding ~1e-18; 1e-15
    np.testing.assert_allclose(tr["v"], 0.2 / ROBOT.r * tr["t"] / ROBOT.m_v, rtol=0, atol=1e-15)


def test_a_torque_limit_clips_what_reaches_the_plant_and_the_applied_report():
    """A 0.4 N m torque source: commands beyond it are clipped both ways; the plant moves under
    the clipped torques (closed form), applied() and the next measurement get them, the trace
    keeps the command (tau_*) and the applied torque (tau_*_applied)."""
    cmds = {0: (1.0, -1.0), 1: (-2.0, 3.0), 2: (0.25, -0.3)}
    sc = _probe_scenario(steps=3, actuator=ActuatorSpec(torque_limit=0.4))
    ctrl = _Held(lambda k: cmds.get(k, (0.0, 0.0)))
    plant = _SpyPlant(sc)
    tr = loop.run(sc, plant, ctrl)
    clipped = [(0.4, -0.4), (-0.4, 0.4), (0.25, -0.3)]
    assert [e[1:] for e in plant.log if e[0] == "step"] == clipped
    assert [e[1:] for e in ctrl.log if e[0] == "applied"] == clipped
    assert [(m["tau_r_applied"], m["tau_l_applied"]) for m in ctrl.seen] == [(0.0, 0.0)] + clipped
    assert list(tr["tau_r"]) == [1.0, -2.0, 0.25, 0.0]
    assert list(tr["tau_l"]) == [-1.0, 3.0, -0.3, 0.0]
    assert list(tr["tau_r_applied"]) == [0.4, -0.4, 0.25, 0.0]
    assert list(tr["tau_l_applied"]) == [-0.4, 0.4, -0.3, 0.0]
    # omega after step 0: the clipped pair's tau_w = 0.8 R / r held for 1 ms (rounding 1e-16)
    assert tr["omega"][1] == pytest.approx(0.8 * ROBOT.R / ROBOT.r * 1e-3 / ROBOT.m_w, abs=1e-16)
    assert tr.meta["torque_limit"] == [[-0.4, 0.4], [-0.4, 0.4]]


def test_a_dc_motor_gets_the_drivers_voltages_and_reports_the_torques_at_the_wheel_speeds():
    """A DC actuator: the plant holds the driver's voltages, and the applied torques are the
    driver's clip at the wheel speeds the controller measured (right and left differ: the
    robot turns), the same the trace records as tau_*_applied."""
    spec = ActuatorSpec(kind="dc", torque_limit=1.5)
    # 3.5 m/s, 3 rad/s: the right wheel at ~76 rad/s, where the back EMF leaves the driver
    # ~0.35 N m (c (V - k_e G w) = 0.3 (24 - 0.3 w)), under the 1.5 N m it has at rest
    sc = _probe_scenario(steps=6, actuator=spec, initial=InitialState(v=3.5, omega=3.0))
    ctrl = _Held(lambda k: (2.0, -0.5 + 0.1 * k))  # right beyond the clamp
    plant = _SpyPlant(sc)
    tr = loop.run(sc, plant, ctrl)
    drive = plant.actuator.drive
    steps_ = [e[1:] for e in plant.log if e[0] == "step"]
    applied = [e[1:] for e in ctrl.log if e[0] == "applied"]
    for k in range(6):
        m = ctrl.seen[k]
        assert m["wheel_speed_r"] != m["wheel_speed_l"]
        u_r, u_l, a_r, a_l = drive(2.0, -0.5 + 0.1 * k, m["wheel_speed_r"], m["wheel_speed_l"])
        assert steps_[k] == (u_r, u_l) and applied[k] == (a_r, a_l)
        assert (tr["tau_r_applied"][k], tr["tau_l_applied"][k]) == (a_r, a_l)
        assert a_r < 1.0 and u_r != a_r  # clipped by the speed; a voltage is not a torque
    assert tr.meta["actuator"]["kind"] == "dc"


def test_noise_is_the_seeded_stream_interleaved_v_omega_per_step():
    """Measurement noise: the controller's v, omega are the plant's plus the seed's standard
    normals scaled by (noise.v, noise.omega), drawn (v, omega) per step in step order (so
    across the loop's chunks of steps); the trace keeps the plant's v and what was seen.
    With zero torque and no disturbance the plant's v, omega stay exactly at their start (each
    step adds 0.0), so the seen values are exactly start + noise (the same float addition)."""
    n = 600  # past two chunks of draws
    sc = replace(
        _probe_scenario(
            steps=n, reference=VelocityReference(), initial=InitialState(v=0.7, omega=-0.4)
        ),
        noise=MeasurementNoise(v=0.01, omega=0.03, seed=7),
        record_every=2,
    )
    ctrl = _Held()
    tr = loop.run(sc, "ideal", ctrl)
    noise = np.random.default_rng(7).standard_normal((n + 1, 2)) * [0.01, 0.03]
    seen_v, seen_w = 0.7 + noise[:, 0], -0.4 + noise[:, 1]
    assert np.array_equal([m["v"] for m in ctrl.seen], seen_v)
    assert np.array_equal([m["omega"] for m in ctrl.seen], seen_w)
    assert np.array_equal(tr["v_meas"], seen_v[::2])
    assert np.array_equal(tr["omega_meas"], seen_w[::2])
    assert np.all(tr["v"] == 0.7) and np.all(tr["omega"] == -0.4)
    # the velocity error the trace derives is the one the controller saw (reference 0)
    assert np.array_equal(tr["de_v"], seen_v[::2])
    assert np.array_equal(tr["de_w"], seen_w[::2])


def test_external_mode_yields_each_measurement_and_returns_the_trace():
    """external=True: the generator yields the measurement of each of the n + 1 steps, is sent
    (tau_r, tau_l), and returns the trace: the same as a run with a controller returning
    those torques. A recording controller given there is bound and records, but is never
    reset, computed or told the applied torques."""
    sc = _probe_scenario(steps=7, initial=InitialState(v=0.2, omega=-0.1))
    torques = lambda k: (0.05 * k, 0.3 - 0.02 * k)  # noqa: E731

    class Rec(_Held):
        signals = ("rec_x",)

        def bind(self, arrays):
            self.out = arrays["rec_x"]

        def record(self, j):
            self.log.append(("record", j))
            self.out[j] = -j

    rec = Rec()
    gen = loop.steps(sc, IdealPlant(ROBOT, 1e-3, actuator=UNLIMITED), rec, external=True)
    ts = []
    m = next(gen)
    try:
        while True:
            assert isinstance(m, api.Measurement)
            ts.append((m.step, m.t))
            m = gen.send(torques(m.step))
    except StopIteration as stop:
        tr = stop.value
    assert ts == [(k, k * 1e-3) for k in range(8)]
    assert rec.log == [("record", j) for j in range(8)]
    assert list(tr["rec_x"]) == [-float(j) for j in range(8)]
    ref = loop.run(sc, "ideal", _Held(torques))
    for k in ref.names:
        assert np.array_equal(tr[k], ref[k]), k
    assert tr.meta["controller"] == {"name": "held"}
    # without a controller the agent is named as such
    gen = loop.steps(sc, IdealPlant(ROBOT, 1e-3, actuator=UNLIMITED), None, external=True)
    next(gen)
    with pytest.raises(
        PluginError,
        match=re.escape(
            "controller: agent returned 'ab' at step 1 (t = 0.001 s); expected two numbers "
            "(tau_r, tau_l) [N m]"
        ),
    ):
        gen.send((0.0, 0.0))
        gen.send("ab")


def test_external_mode_without_a_controller_names_the_agent_in_the_metadata():
    sc = _probe_scenario(steps=2)
    gen = loop.steps(sc, IdealPlant(ROBOT, 1e-3, actuator=UNLIMITED), external=True)
    next(gen)
    with pytest.raises(StopIteration) as stop:
        gen.send((0.0, 0.0))
        gen.send((0.0, 0.0))
        gen.send((0.0, 0.0))
    assert stop.value.value.meta["controller"] == {"name": "agent"}


def test_external_mode_checks_the_agents_torques_whatever_controller_records():
    """The agent's torques are checked even when the recording controller is the built-in
    one (whose own torques the loop trusts): a non-finite one is a one-line PluginError that
    names the agent, not the recording controller."""
    from wmr.control.paper_controller import make_controller

    sc = presets.get("paper-velocity").with_duration(0.01)
    plant = IdealPlant(ROBOT, 1e-3, sc.disturbances, actuator=sc.actuator)
    gen = loop.steps(sc, plant, make_controller(sc, ROBOT), external=True)
    next(gen)
    with pytest.raises(PluginError) as err:
        gen.send((math.nan, 0.0))
    assert str(err.value) == (
        "controller: agent returned a non-finite torque (nan, 0.0) at step 0 (t = 0 s)"
    )


def test_a_run_needs_a_controller_unless_external():
    sc = _probe_scenario(steps=2)
    with pytest.raises(
        ConfigError, match=r"^controller: the loop needs a controller \(or external=True\)$"
    ):
        next(loop.steps(sc, IdealPlant(ROBOT, 1e-3, actuator=UNLIMITED)))


def test_a_non_finite_torque_from_the_builtin_controller_is_divergence_with_the_partial_trace():
    """The paper's controller is trusted to return floats; a non-finite one (its arithmetic
    overflowed) ends the run as diverged at that step, with the finite trace before it."""
    from wmr.control.paper_controller import make_controller

    sc = presets.get("paper-velocity").with_duration(0.01)
    ctrl = make_controller(sc, ROBOT)
    reset = ctrl.reset

    def patched_reset(m):  # the controller builds its compute in reset: wrap that one
        reset(m)
        inner = ctrl.compute
        ctrl.compute = lambda m: (math.inf, 0.0) if m.step == 4 else inner(m)

    ctrl.reset = patched_reset
    with pytest.raises(DivergedError) as info:
        loop.run(sc, "ideal", ctrl)
    err = info.value
    assert (err.step, err.time) == (4, 4e-3)
    assert err.cause == "non-finite wheel torque (inf, 0.0) from the controller"
    tr = err.trace
    assert tr.meta["status"] == "diverged" and tr.meta["steps"] == 3
    assert np.array_equal(tr["t"], np.arange(4) * 1e-3)
    assert "delta_hat_v" in tr  # the controller's own signals are kept


class _Raising(api.Controller):
    """Raises RuntimeError('boom') in ``where`` at step ``at``."""

    name = "boom"
    signals = ("boom_sig",)

    def __init__(self, where, at=0):
        self.where, self.at, self.k = where, at, -1

    def _maybe(self, where):
        if where == self.where and self.k == self.at:
            raise RuntimeError("boom")

    def bind(self, arrays):
        self._maybe("bind")

    def reset(self, m):
        self.k = 0
        self._maybe("reset")

    def compute(self, m):
        self.k = m.step
        self._maybe("compute")
        return 0.0, 0.0

    def record(self, j):
        self._maybe("record")

    def applied(self, tau_r, tau_l):
        self._maybe("applied")


@pytest.mark.parametrize(
    "where,at", [("bind", -1), ("reset", 0), ("compute", 3), ("record", 4), ("applied", 2)]
)
def test_a_plugin_raising_anywhere_is_a_plugin_error_naming_it_and_the_step(where, at):
    sc = replace(_probe_scenario(steps=6, control_dt=2e-3), record_every=2)
    step = max(at, 0)
    with pytest.raises(PluginError) as info:
        loop.run(sc, "ideal", _Raising(where, at))
    assert str(info.value) == (
        f"controller: 'boom' raised RuntimeError at step {step} (t = {step * 2e-3:.6g} s): boom"
    )


def test_a_plugin_returning_nan_is_a_plugin_error_not_divergence():
    sc = _probe_scenario(steps=3)
    with pytest.raises(
        PluginError,
        match=re.escape("controller: 'held' returned a non-finite torque (0.0, nan) at step 2"),
    ):
        loop.run(sc, "ideal", _Held(lambda k: (0.0, math.nan) if k == 2 else (0.0, 0.0)))


def test_a_controller_recording_a_loop_signal_is_refused_naming_the_clashes():
    class Clash(_Held):
        signals = ("v", "mine", "d_w", "tau_l")

    with pytest.raises(
        PluginError,
        match=r"^controller: 'held' records signal\(s\) d_w, tau_l, v that the loop or the "
        r"plant records already$",
    ):
        loop.run(_probe_scenario(steps=2), "ideal", Clash())


def test_applied_is_called_when_overridden_on_the_class_or_the_instance_or_duck_typed():
    sc = _probe_scenario(steps=4, actuator=ActuatorSpec(torque_limit=0.5))
    cmd = lambda k: (1.0, 0.2)  # noqa: E731
    got = []

    class NoApplied(api.Controller):  # the protocol's no-op default
        def compute(self, m):
            return cmd(m.step)

    inst = NoApplied()
    skipped = loop.run(sc, "ideal", NoApplied())  # the default no-op: the loop skips it
    inst.applied = lambda tr, tl: got.append(("instance", tr, tl))
    called = loop.run(sc, "ideal", inst)
    for name in ("x", "v", "omega", "tau_r", "tau_r_applied", "tau_l_applied"):  # the same run
        assert np.array_equal(skipped[name], called[name]), name

    class Duck:  # no subclass of wmr.api.Controller
        def reset(self, m):
            pass

        def compute(self, m):
            return cmd(m.step)

        def applied(self, tr, tl):
            got.append(("duck", tr, tl))

    loop.run(sc, "ideal", Duck())

    class Bare:  # duck-typed, its applied an instance attribute only
        def __init__(self):
            self.applied = lambda tr, tl: got.append(("bare", tr, tl))

        def reset(self, m):
            pass

        def compute(self, m):
            return cmd(m.step)

    loop.run(sc, "ideal", Bare())
    assert got == [(who, 0.5, 0.2) for who in ("instance", "duck", "bare") for _ in range(4)]


def test_the_compute_a_controller_builds_in_reset_is_the_one_called():
    class Builds(api.Controller):
        def reset(self, m):
            self.compute = lambda m: (0.1, 0.1)

        def compute(self, m):
            raise AssertionError("replaced in reset")

    tr = loop.run(_probe_scenario(steps=3), "ideal", Builds())
    assert np.all(tr["tau_r"] == 0.1)


def test_a_controller_whose_signals_are_never_written_records_zeros():
    class Silent(_Held):
        signals = ("silent",)

        def bind(self, arrays):
            pass

    tr = loop.run(replace(_probe_scenario(steps=5), record_every=2), "ideal", Silent())
    assert np.array_equal(tr["silent"], np.zeros(3))


@pytest.mark.parametrize("steps,polls", [(600, [250, 500, 600]), (499, [250, 499])])
def test_the_plant_is_polled_after_every_250_steps_and_at_the_end(steps, polls):
    """(499 steps: steps 0..499 are two whole chunks, and no empty third one is polled.)"""
    sc = _probe_scenario(steps=steps)
    plant = _SpyPlant(sc)
    loop.run(sc, plant, _Held())
    assert [e[1] for e in plant.log if e[0] == "poll"] == polls


def test_divergence_found_by_a_poll_keeps_the_recorded_samples():
    """A plant that finds trouble in poll (MuJoCo's warning counters) ends the run as diverged
    with the samples recorded before it, every one finite."""

    class Troubled(_SpyPlant):
        def poll(self):
            raise self.diverged("trouble")

    sc = _probe_scenario(steps=300)
    with pytest.raises(DivergedError, match="trouble") as info:
        loop.run(sc, Troubled(sc), _Held(lambda k: (0.01, 0.0)))
    tr = info.value.trace
    # polled after the first chunk: the plant is at step 250, steps 0..249 are recorded
    assert info.value.step == 250 and len(tr) == 250
    assert tr.meta["steps"] == 249 and tr.meta["status"] == "diverged"


class _FakeBar:
    made = []

    def __init__(self, total, desc, unit, unit_scale, leave):
        self.kw = dict(total=total, desc=desc, unit=unit, unit_scale=unit_scale, leave=leave)
        self.n, self.updates, self.closed = 0, [], 0
        _FakeBar.made.append(self)

    def update(self, k):
        self.n += k
        self.updates.append(k)

    def close(self):
        self.closed += 1


@pytest.fixture
def fake_tqdm(monkeypatch):
    import tqdm

    _FakeBar.made = []
    monkeypatch.setattr(tqdm, "tqdm", _FakeBar)
    return _FakeBar.made


def test_progress_bar_counts_every_step_and_closes(fake_tqdm):
    sc = _probe_scenario(steps=600, name="bar")
    loop.run(sc, "ideal", _Held(), progress=True)
    (bar,) = fake_tqdm
    assert bar.kw == dict(total=600, desc="bar [ideal]", unit="step", unit_scale=True, leave=False)
    assert bar.updates == [250, 250, 100] and bar.closed == 1
    loop.run(sc, "ideal", _Held(), progress=False)
    assert len(fake_tqdm) == 1


def test_progress_bar_closes_on_divergence(fake_tqdm):
    sc = _probe_scenario(steps=10)
    with pytest.raises(DivergedError):
        loop.run(sc, "ideal", _Held(lambda k: (1e300, 1e300)), progress=True)
    assert fake_tqdm[0].closed == 1


@pytest.mark.parametrize(
    "tty,steps,shown", [(True, 50_000, True), (True, 49_999, False), (False, 50_000, False)]
)
def test_progress_default_is_a_terminal_and_a_long_run(fake_tqdm, monkeypatch, tty, steps, shown):
    """progress=None: a bar only on a terminal and for >= 50 000 steps. The controller raises
    in reset, right after the bar would be made: the long run is never simulated."""

    class Tty:
        def isatty(self):
            return tty

        def write(self, s):
            pass

        def flush(self):
            pass

    monkeypatch.setattr(sys, "stderr", Tty())
    sc = _probe_scenario(steps=steps, control_dt=0.01, record_every=100)
    with pytest.raises(PluginError):
        loop.run(sc, "ideal", _Raising("reset"))
    assert len(fake_tqdm) == (1 if shown else 0)


def test_a_plant_built_for_a_slightly_other_period_is_refused_past_rounding():
    # at the bound itself: dt = 2^-50 / 1e-12 makes 1e-12 dt = 2^-50 exactly, and dt + 2^-50
    # is exact (a multiple of dt's ulp): a difference of exactly 1e-12 dt is still rounding
    dt = 2.0**-50 / 1e-12
    assert 1e-12 * dt == 2.0**-50 and (dt + 2.0**-50) - dt == 2.0**-50
    sc = _probe_scenario(steps=2, control_dt=dt)
    loop.run(sc, IdealPlant(ROBOT, dt + 2.0**-50, actuator=UNLIMITED), _Held())
    sc = _probe_scenario(steps=2)
    loop.run(sc, IdealPlant(ROBOT, 1e-3 * (1 + 1e-13), actuator=UNLIMITED), _Held())  # rounding
    with pytest.raises(ConfigError, match=r"^control_dt: the scenario's 0.001 s differs"):
        loop.run(sc, IdealPlant(ROBOT, 1e-3 * (1 + 1e-11), actuator=UNLIMITED), _Held())


def test_plant_options_reach_the_plant_factory():
    with pytest.raises(ConfigError, match=r"^plant: the ideal plant takes no options, got spin$"):
        loop.run(_probe_scenario(steps=1), "ideal", _Held(), spin=1)


def test_bad_signals_name_the_controller():
    class Bad(_Held):
        signals = "v_hat"

    with pytest.raises(
        PluginError, match=r"^controller: 'held'.signals must be a tuple of signal names"
    ):
        loop.run(_probe_scenario(steps=1), "ideal", Bad())


def test_divergence_of_the_builtin_controller_at_the_first_step_has_no_partial_trace():
    """Nothing was recorded before step 0's torque: no trace (not a trace of zeros)."""
    from wmr.control.paper_controller import make_controller

    sc = presets.get("paper-velocity").with_duration(0.01)
    ctrl = make_controller(sc, ROBOT)
    reset = ctrl.reset

    def patched_reset(m):
        reset(m)
        ctrl.compute = lambda m: (0.0, math.nan)

    ctrl.reset = patched_reset
    with pytest.raises(DivergedError, match=r"non-finite wheel torque \(0.0, nan\)") as info:
        loop.run(sc, "ideal", ctrl)
    assert info.value.step == 0 and info.value.trace is None

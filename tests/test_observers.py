"""Disturbance observers on the exact sampled plant channel ``m e'' = tau - delta``.

The channel is simulated here independently of wmr's plant: ``tau`` is held over each step and
``delta`` is integrated in closed form, so ``m (e'_{k+1} - e'_k) = tau_k dt - integral(delta)``
holds to round-off. The observers only ever receive ``tau`` and ``e'`` (see
``test_observer_interface_sees_only_tau_and_de``).
"""

from __future__ import annotations

import cmath
import inspect
import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from wmr import loop
from wmr.control.observers import (
    ExtendedStateObserver,
    FirstOrderDOB,
    NoObserver,
    TimeDelayEstimator,
    dob_error_amplitude,
    make_observer,
)
from wmr.scenario import InitialState, Scenario
from wmr.scenario.disturbances import Constant
from wmr.scenario.params import Gains, ObserverParams
from wmr.scenario.references import VelocityReference

M, DT = 9.0, 1e-3


def run_channel(obs, n, *, A=0.0, w=1.0, c=0.0, kd=5.0, de0=0.3, m=M, dt=DT):
    """Drive ``obs`` on the exact sampled channel with ``delta = c + A sin(w t)`` and the
    stabilizing law ``tau = delta_hat - kd e'`` (as eq. 22 with kp = 0).

    Returns arrays over k = 0..n: t, e', tau, delta_hat, delta(t_k) and the exact step-mean
    ``dbar_k = (1/dt) integral_{t_k}^{t_k+dt} delta``.
    """
    t = np.arange(n + 1) * dt
    de_a, tau_a, dh_a = np.empty(n + 1), np.empty(n + 1), np.empty(n + 1)
    half = 0.5 * w * dt
    # integral of A sin(w s) over [t, t + dt] = (2 A / w) sin(w (t + dt/2)) sin(w dt / 2),
    # written without the cancellation of a cosine difference.
    k_int = 2.0 * A / w * math.sin(half)
    de = de0
    obs.reset(de)
    for k in range(n + 1):
        dh = obs.estimate(de)
        tau = dh - kd * de
        de_a[k], tau_a[k], dh_a[k] = de, tau, dh
        if k == n:
            break
        obs.update(tau, de)
        integral = c * dt + k_int * math.sin(w * (t[k] + 0.5 * dt))
        de = de + (tau * dt - integral) / m
    delta = c + A * np.sin(w * t)
    dbar = c + k_int * np.sin(w * (t + 0.5 * dt)) / dt
    return t, de_a, tau_a, dh_a, delta, dbar


def fit_amplitude(t, y, w):
    """Least-squares amplitude of the w-sinusoid in y (with a constant term)."""
    a = np.column_stack([np.sin(w * t), np.cos(w * t), np.ones_like(t)])
    coef, *_ = np.linalg.lstsq(a, y, rcond=None)
    return math.hypot(coef[0], coef[1])


def steady_error_amplitude(obs, w, settle, A=1.0):
    """Amplitude of delta - delta_hat after ``settle`` seconds, over an integer number of
    periods (at least 2 s of data)."""
    period = 2 * math.pi / w
    periods = max(2, math.ceil(2.0 / period))
    n0 = int(round(settle / DT))
    n = n0 + int(round(periods * period / DT))
    # kd = 45: the e' transient of the channel decays as e^{-5 t}, gone before the window.
    t, de, tau, dh, delta, _ = run_channel(obs, n, A=A, w=w, kd=45.0)
    s = slice(n0, n + 1)
    return fit_amplitude(t[s], (delta - dh)[s], w)


# --- FirstOrderDOB ----------------------------------------------------------------------------


def test_dob_constant_disturbance_error_decays_at_gamma():
    """(a) through the real loop and plant: delta - delta_hat decays as exp(-gamma t)."""
    gamma = (8.0, 3.0)
    sc = Scenario(
        name="dob-const",
        mode="velocity",
        duration=3.0,
        reference=VelocityReference(v=1.0, omega=0.5),
        initial=InitialState(v=1.3, omega=0.2),
        gains=Gains(kp=3.5, kd=0.6),
        observer=ObserverParams(kind="dob", gamma=gamma),
        disturbances=(
            Constant(channel="v", amplitude=2.0),
            Constant(channel="omega", amplitude=-0.7),
        ),
    )
    tr = loop.run(sc)
    t = tr["t"]
    for ch, g, d in (("v", gamma[0], 2.0), ("w", gamma[1], -0.7)):
        err = tr[f"delta_{ch}"] - tr[f"delta_hat_{ch}"]
        assert np.all(tr[f"delta_{ch}"] == d)
        keep = t <= 2.0  # the error falls to exp(-16) ~ 1e-7 of d: far above round-off
        slope = np.polyfit(t[keep], np.log(np.abs(err[keep])), 1)[0]
        # The discrete identity makes err_k = d a^k exactly, so the slope is ln(a)/dt = -gamma;
        # round-off in delta_hat (~eps * |xi| ~ 5e-15 against an error >= 2.3e-7) moves
        # log|err| by <= 2e-8, the fitted slope by less (measured 5.2e-9 on v, 7.5e-13 on
        # omega); 1e-7.
        assert slope == pytest.approx(-g, rel=1e-7)
        assert slope == pytest.approx(-g, rel=0.05)  # the stated bound


def _discrete_dob_error(w, gamma, dt=DT):
    """|1 - H_d| of the sampled DOB: delta_hat_{k+1} = a delta_hat_k + (1 - a) dbar_k with
    dbar_k the step-mean of e^{j w t}: H_d = (1 - a)(z - 1) / ((z - a) j w dt), z = e^{j w dt}."""
    a = math.exp(-gamma * dt)
    z = cmath.exp(1j * w * dt)
    return abs(1.0 - (1.0 - a) * (z - 1.0) / ((z - a) * 1j * w * dt))


@pytest.mark.parametrize("w", [0.5, 2.0, 8.0, 30.0, 100.0])
def test_dob_sinusoid_error_amplitude(w):
    """(b) steady |delta - delta_hat| for delta = A sin(w t) is A w / sqrt(w^2 + gamma^2)."""
    gamma, A = 8.0, 1.7
    # Settle 3 s: the observer transient decays as exp(-gamma t) = exp(-24) ~ 4e-11.
    amp = steady_error_amplitude(FirstOrderDOB(M, DT, gamma), w, settle=3.0, A=A)
    # Continuous formula A w / sqrt(w^2 + gamma^2), written out here: the sampled DOB differs
    # by O((gamma dt)^2, (w dt)^2) (measured 5.3e-6 relative); the 2 % bound.
    assert amp == pytest.approx(A * w / math.hypot(w, gamma), rel=0.02)
    # Exact discrete transfer: the least-squares fit is exact for a pure sinusoid, whatever the
    # window; what is left is the observer transient, e^{-gamma 3 s} = 4e-11 of the error's
    # scale at the window's start, plus round-off (measured 1.4e-12 at worst); 1e-10.
    assert amp == pytest.approx(A * _discrete_dob_error(w, gamma), rel=1e-10)


@pytest.mark.parametrize("w, gamma", [(0.5, 8.0), (8.0, 8.0), (100.0, 8.0), (1.0, 500.0)])
def test_dob_error_amplitude_is_the_documented_formula(w, gamma):
    """wmr.control.observers.dob_error_amplitude (used by the studies' docs and summaries) is
    A w / sqrt(w^2 + gamma^2) = A |s / (s + gamma)| at s = j w."""
    A = 1.7
    assert dob_error_amplitude(A, w, gamma) == A * w / math.hypot(w, gamma)
    # the complex form: two roundings apart, 1e-15 relative
    s = 1j * w
    assert dob_error_amplitude(A, w, gamma) == pytest.approx(A * abs(s / (s + gamma)), rel=1e-15)


def test_observer_interface_sees_only_tau_and_de():
    """(c) the observers' inputs are tau and e' only (never e'' or delta)."""
    for cls in (FirstOrderDOB, TimeDelayEstimator, ExtendedStateObserver, NoObserver):
        assert list(inspect.signature(cls.estimate).parameters) == ["self", "de"]
        assert list(inspect.signature(cls.update).parameters) == ["self", "tau", "de"]
        assert list(inspect.signature(cls.reset).parameters) == ["self", "de0"]


def test_dob_state_bounded_over_a_long_run():
    """(c) xi_{k+1} = a xi_k + (1 - a) u_k (u = tau + g m e') is a convex combination, so
    |xi_k| never exceeds max(|xi_0|, max_j |u_j|): checked at every step of 2e5 steps."""
    obs = FirstOrderDOB(M, DT, 8.0)
    n, w, A, c = 200_000, 40 * math.pi, 0.1, 0.5
    de = 0.4
    obs.reset(de)
    bound = abs(obs.xi)
    worst = 0.0
    for k in range(n):
        t = k * DT
        tau = obs.estimate(de) - 5.0 * de
        u = tau + obs.g * obs.m * de
        obs.update(tau, de)
        bound = max(bound, abs(u))
        # Two roundings in the update: |xi| <= bound (1 + 4 eps).
        worst = max(worst, abs(obs.xi) - bound * (1 + 4 * np.finfo(float).eps))
        integral = c * DT + 2 * A / w * math.sin(w * DT / 2) * math.sin(w * (t + DT / 2))
        de += (tau * DT - integral) / M
    assert worst <= 0.0
    assert math.isfinite(obs.xi) and abs(obs.xi) < 100.0


@given(de0=st.floats(-1e3, 1e3), gamma=st.floats(0.1, 500.0))
def test_dob_starts_at_zero(de0, gamma):
    """(d) delta_hat(0) = 0 exactly, whatever e'(0): no initial kick."""
    obs = FirstOrderDOB(M, DT, gamma)
    obs.reset(de0)
    assert obs.estimate(de0) == 0.0


def test_dob_starts_at_zero_in_the_loop():
    from wmr.scenario import presets

    for name in ("paper-velocity", "paper-circle"):
        tr = loop.run(presets.get(name).with_duration(0.01))
        assert tr["delta_hat_v"][0] == 0.0 and tr["delta_hat_w"][0] == 0.0
        # The first torque is the pure PD term (e(0) = 0): -kd e'(0).
        assert tr["tau_v"][0] == -0.6 * tr["de_v"][0]


def test_dob_exact_discrete_identity():
    """(e) delta_hat_{k+1} = a delta_hat_k + (1 - a) dbar_k on the sampled plant."""
    obs = FirstOrderDOB(M, DT, 8.0)
    t, de, tau, dh, delta, dbar = run_channel(obs, 5000, A=0.7, w=40 * math.pi, c=1.3)
    a = obs.a
    pred = a * dh[:-1] + (1 - a) * dbar[:-1]
    # Round-off: the observer sees dbar through m (e'_{k+1} - e'_k) / dt, whose rounding is
    # m eps |e'| / dt ~ 9 * 2.2e-16 * 0.3 / 1e-3 = 6e-13, times (1 - a) = 8e-3: 5e-15; delta_hat
    # itself is a difference of O(100) numbers: ~2e-14 (measured 5.7e-15). 1e-13 absolute.
    np.testing.assert_allclose(dh[1:], pred, rtol=0, atol=1e-13)


def test_tde_returns_previous_step_mean():
    """(f) time-delay estimation is exactly the previous step's mean disturbance."""
    obs = TimeDelayEstimator(M, DT)
    t, de, tau, dh, delta, dbar = run_channel(obs, 3000, A=0.7, w=40 * math.pi, c=-0.4)
    assert dh[0] == 0.0
    # Round-off of m (e'_{k+1} - e'_k) / dt with |e'| <= 0.3: m eps |e'| / dt = 6e-13 per
    # rounding (measured 2.5e-13); 1e-11.
    np.testing.assert_allclose(dh[1:], dbar[:-1], rtol=0, atol=1e-11)


# --- ESO --------------------------------------------------------------------------------------

WO = 40.0


def test_eso_constant_disturbance_zero_steady_error():
    """(g) a constant delta is estimated with zero steady error."""
    obs = ExtendedStateObserver(M, DT, WO)
    t, de, tau, dh, delta, _ = run_channel(obs, 7000, c=2.5, kd=45.0)
    assert dh[0] == 0.0
    # The discretization holds e' over each step, which biases z2 by O(m dt) e'' (measured
    # 1.4e-3 e''), so the error vanishes once e' settles: with kd = 45 e' decays as e^{-5 t}
    # (e'' ~ 1e-13 at 6 s), the observer's double pole at -wo is long gone (41 e^-40), and the
    # fixed point of the exact discretization is z2 = delta: round-off of O(2.5) values only,
    # 2.5 eps = 5.6e-16 per operation (measured 1.1e-14); 1e-13.
    steady = t >= 6.0
    assert np.max(np.abs(delta[steady] - dh[steady])) < 1e-13
    # Before e' settles the bias is visible but small (not a steady error).
    assert np.max(np.abs(delta[1000:] - dh[1000:])) < 1e-3


def _eso_error(w, wo):
    """|1 - wo^2 / (s + wo)^2| at s = j w: the error transfer of z2 for this ESO structure.

    From z1' = (tau - z2)/m + l1 (e' - z1), z2' = -m l2 (e' - z1), m e'' = tau - delta:
    (e' - z1)(s + l1) = (z2 - delta)/m and s z2 = -m l2 (e' - z1), hence
    z2 = l2 / (s^2 + l1 s + l2) delta = wo^2 / (s + wo)^2 delta.
    """
    s = 1j * w
    return abs(1.0 - wo**2 / (s + wo) ** 2)


@pytest.mark.parametrize("w", [0.5, 2.0, 8.0, 30.0, 100.0])
def test_eso_sinusoid_error_amplitude(w):
    # Settle 1 s: transient (1 + wo t) e^{-wo t} ~ 2e-16.
    amp = steady_error_amplitude(ExtendedStateObserver(M, DT, WO), w, settle=1.0)
    # The discretization holds e' over each step while the true e' ramps: an effective dt/2
    # lag on the measured input, a relative change of the small error |1 - H| of order
    # wo dt / 2 = 2 % at most (measured 0.02-0.9 %, largest near w ~ wo). 2 % as the issue asks.
    assert amp == pytest.approx(_eso_error(w, WO), rel=0.02)


@pytest.mark.parametrize("w", [0.5, 8.0, 100.0])
def test_eso_transfer_function_matches_derivation(w):
    """The library's closed-form ESO transfer (used by the rejection study) is the derived one."""
    from wmr.control.observers import estimate_transfer

    assert abs(1.0 - estimate_transfer("eso", 1j * w, eso_bandwidth=WO)) == pytest.approx(
        _eso_error(w, WO), rel=1e-12
    )  # same formula, two derivations: rounding only


def test_make_observer_kinds_and_channels():
    p = ObserverParams(kind="dob", gamma=(8.0, 3.0), eso_bandwidth=(40.0, 25.0))
    assert make_observer(p, 1, 5.0, DT).gamma == 3.0
    assert isinstance(make_observer(ObserverParams(kind="none"), 0, 9.0, DT), NoObserver)
    assert isinstance(make_observer(ObserverParams(kind="tde"), 0, 9.0, DT), TimeDelayEstimator)
    eso = make_observer(ObserverParams(kind="eso", eso_bandwidth=(40.0, 25.0)), 1, 5.0, DT)
    assert eso.bandwidth == 25.0


# --- make_observer: mass and time step reach the right places --------------------------------

# A channel with m != dt and both far from 1 and from each other, so that a factory that
# swaps them (or drops one) builds a visibly different observer. Dyadic values: m / dt = 2
# exactly, and the TDE sequence below is computed without rounding.
M2, DT2 = 0.5, 0.25


def test_tde_estimates_a_constant_disturbance_exactly():
    """On the sampled channel m (e'_{k+1} - e'_k) = (tau_k - c) dt with constant c, TDE's
    tau_{k-1} - m (e'_k - e'_{k-1}) / dt is c at every step after the first (0 there).

    All values are dyadic rationals with few bits (m / dt = 2, dt / m = 1/2), so both the
    channel and the estimator compute exactly: the equality is exact. Built with m and dt
    swapped, m / dt would be 1/2 and the estimate c + (3/4)(tau - c), not c."""
    c = 1.5
    taus = [4.0, -2.0, 0.5, 3.25, -1.75, 0.0]
    obs = make_observer(ObserverParams(kind="tde"), 0, M2, DT2)
    de = 0.75
    obs.reset(de)
    got = [obs.estimate(de)]
    for tau in taus:
        obs.update(tau, de)
        de = de + (tau - c) * DT2 / M2
        got.append(obs.estimate(de))
    assert got == [0.0] + [c] * len(taus)


def _eso_matrices(m, dt, wo):
    """The ESO's exact ZOH discretization, written out independently of wmr: state (z1, z2),
    inputs (tau, e'), z1' = (tau - z2)/m + l1 (e' - z1), z2' = -m l2 (e' - z1), output z2;
    discretized by scipy's cont2discrete (ZOH)."""
    from scipy.signal import cont2discrete

    l1, l2 = 2.0 * wo, wo * wo
    a = np.array([[-l1, -1.0 / m], [m * l2, 0.0]])
    b = np.array([[1.0 / m, l1], [0.0, -m * l2]])
    c = np.array([[0.0, 1.0]])
    ad, bd, cd, _, _ = cont2discrete((a, b, c, np.zeros((1, 2))), dt, method="zoh")
    return ad, bd, cd


def _observer_frequency_response(obs, w, dt, n):
    """(H_tau, H_de) at z = exp(j w dt) from the observer's impulse responses (estimate only):
    feed a unit tau (or e') over step 0 and zeros after, from rest; H = sum_k h_k z^-k."""
    out = []
    for unit in ((1.0, 0.0), (0.0, 1.0)):
        obs.reset(0.0)
        z = cmath.exp(1j * w * dt)
        h = 0j
        obs.update(*unit)
        for k in range(1, n + 1):
            h += obs.estimate(0.0) * z ** (-k)
            obs.update(0.0, 0.0)
        out.append(h)
    return out


@pytest.mark.parametrize("w", [0.3, 5.0, 40.0, 200.0])
def test_eso_discrete_transfer_is_the_exact_zoh_discretization(w):
    """The ESO's discrete transfer from (tau, e') to delta_hat is C (zI - Ad)^-1 Bd of the
    ZOH discretization written out above, at several frequencies (complex values: a conjugate
    or a sign error shows). m = 2.5, dt = 4 ms: swapping them changes the result entirely."""
    m, dt, wo = 2.5, 4e-3, 40.0
    obs = make_observer(ObserverParams(kind="eso", eso_bandwidth=(7.0, wo)), 1, m, dt)
    ad, bd, cd = _eso_matrices(m, dt, wo)
    z = cmath.exp(1j * w * dt)
    want = (cd @ np.linalg.solve(z * np.eye(2) - ad, bd))[0]
    # 3000 steps: the impulse response decays as (1 + k wo dt) e^{-k wo dt}, at k = 3000
    # e^{-480}: the truncation is nil. Both sides are round-off of O(|entries|) numbers: the
    # response's largest entry is ~m wo^2 dt = 16 (e' input), and 3000 summed roundings of
    # values decaying like e^{-0.16 k} add ~1e-14 relative; 1e-10 relative (of the larger gain).
    got = _observer_frequency_response(obs, w, dt, 3000)
    scale = max(abs(want[0]), abs(want[1]))
    for g, x in zip(got, want, strict=True):
        assert abs(g - x) <= 1e-10 * scale


def test_dob_built_by_make_observer_uses_m_and_dt():
    """The DOB's delta_hat_{k+1} = a delta_hat_k + (1 - a) dbar_k with a = exp(-gamma dt),
    on a constant disturbance from delta_hat_0 = 0: delta_hat_k = c (1 - a^k). m enters through
    dbar_k = tau_k - m (e'_{k+1} - e'_k) / dt, computed here by the channel with the same m;
    a swapped m, dt gives another a and a wrong dbar."""
    c, gamma = 0.8, 3.0
    obs = make_observer(ObserverParams(kind="dob", gamma=(gamma, 1.0)), 0, 2.5, 4e-3)
    t, de, tau, dh, delta, dbar = run_channel(obs, 400, c=c, m=2.5, dt=4e-3)
    a = math.exp(-gamma * 4e-3)
    k = np.arange(401)
    # Round-off: dbar is recovered through m (e'_{k+1} - e'_k) / dt, ~m eps |e'| / dt =
    # 2.5 * 2.2e-16 * 0.3 / 4e-3 = 4e-14 per step, filtered by (1 - a); delta_hat is a
    # difference of numbers of O(g m e' + tau) ~ 10: ~1e-14; 1e-12 absolute.
    np.testing.assert_allclose(dh, c * -np.expm1(k * math.log(a)), rtol=0, atol=1e-12)


# --- ESO start-up and restarting every observer ------------------------------------------------


def test_eso_no_startup_kick():
    """With no disturbance and tau = 0, e' stays at e'(0): the ESO starts at its fixed point
    (z1 = e'(0), z2 = 0), so delta_hat stays 0. Without z1 = e'(0) at reset, z2 would jump by
    ~m l2 dt e'(0) = 2.5 * 1600 * 4e-3 * 0.7 = 11 in one step."""
    m, dt = 2.5, 4e-3
    obs = ExtendedStateObserver(m, dt, 40.0)
    de0 = 0.7
    obs.reset(de0)
    dh = []
    for _ in range(50):
        dh.append(obs.estimate(de0))
        obs.update(0.0, de0)
    assert dh[0] == 0.0
    # The fixed point holds up to the rounding of a11 + b12 = 1 and a21 + b22 = 0 (entries of
    # size <= m l2 dt = 16): ~16 eps |e'| = 2.5e-15 per step, not growing (stable); 1e-12.
    assert max(abs(x) for x in dh) < 1e-12


def _all_kinds(m=M, dt=DT):
    return [
        make_observer(ObserverParams(kind="dob", gamma=(8.0, 8.0)), 0, m, dt),
        make_observer(ObserverParams(kind="none"), 0, m, dt),
        make_observer(ObserverParams(kind="tde"), 0, m, dt),
        make_observer(ObserverParams(kind="eso", eso_bandwidth=(40.0, 40.0)), 0, m, dt),
    ]


@pytest.mark.parametrize("index", range(4), ids=["dob", "none", "tde", "eso"])
def test_reset_restarts_an_observer_that_has_run(index):
    """A second run after reset gives exactly the estimates of the first (and those of a fresh
    observer): reset clears every state a run leaves behind."""
    obs = _all_kinds()[index]
    kw = dict(A=0.7, w=9.0, c=1.3, de0=0.3)
    first = run_channel(obs, 600, **kw)[3]
    # A different run in between, leaving other states behind.
    run_channel(obs, 250, A=2.0, w=3.0, c=-4.0, de0=-1.1)
    second = run_channel(obs, 600, **kw)[3]
    fresh = run_channel(_all_kinds()[index], 600, **kw)[3]
    assert np.array_equal(first, second) and np.array_equal(first, fresh)
    if index != 1:  # the runs do estimate something (a test that compares zeros cannot fail)
        assert np.max(np.abs(first)) > 0.5


@pytest.mark.parametrize("index", range(4), ids=["dob", "none", "tde", "eso"])
def test_fused_step_is_update_then_estimate_bit_for_bit(index):
    """Observer.step(tau, de_prev, de) (what the paper's controller calls) is update(tau,
    de_prev) followed by estimate(de), bit for bit, over a run with a varying e'; and it leaves
    the observer in the state update would: estimate(de) repeats the value, and the two call
    styles can be mixed (a's steps alternate with update-then-estimate, b uses only those)."""
    a, b = _all_kinds()[index], _all_kinds()[index]
    rng = np.random.default_rng(12)
    de_seq = rng.normal(0.0, 0.5, 300)
    tau_seq = rng.normal(0.0, 3.0, 300)
    a.reset(de_seq[0])
    b.reset(de_seq[0])
    fa, fb = [], []
    for k in range(1, 300):
        if k % 3:
            fa.append(a.step(tau_seq[k], de_seq[k - 1], de_seq[k]))
            assert a.estimate(de_seq[k]) == fa[-1]
        else:
            a.update(tau_seq[k], de_seq[k - 1])
            fa.append(a.estimate(de_seq[k]))
        b.update(tau_seq[k], de_seq[k - 1])
        fb.append(b.estimate(de_seq[k]))
    assert fa == fb  # floats compared with ==: bit for bit (no NaN here)
    if index != 1:
        assert max(map(abs, fa)) > 0.1


def test_base_step_and_fused_step_for_plug_ins():
    """The default Observer.step and observers.fused_step (for a duck-typed plug-in without
    step) both mean update(tau, de_prev) and then estimate(de)."""
    from wmr.api import Observer
    from wmr.control.observers import fused_step

    calls = []

    class Logged(Observer):
        def reset(self, de0):
            pass

        def estimate(self, de):
            calls.append(("estimate", de))
            return 10.0 * de

        def update(self, tau, de):
            calls.append(("update", tau, de))

    class Duck:
        estimate = Logged.estimate
        update = Logged.update

    assert Logged(1.0, 0.1).step(2.0, 3.0, 4.0) == 40.0
    assert fused_step(Duck())(5.0, 6.0, 7.0) == 70.0
    assert calls == [
        ("update", 2.0, 3.0),
        ("estimate", 4.0),
        ("update", 5.0, 6.0),
        ("estimate", 7.0),
    ]
    tde = TimeDelayEstimator(M, DT)
    assert fused_step(tde) == tde.step  # a built-in's own fused step is used


# --- estimate_transfer: complex values against the formulas written out -----------------------

S_POINTS = [0.5j, 3.0 + 4.0j, -1.0 + 20.0j, 2.0 - 7.0j, 150.0j]


@pytest.mark.parametrize("s", S_POINTS)
def test_estimate_transfer_dob_eso_none(s):
    from wmr.control.observers import estimate_transfer

    gamma, wo = 6.0, 25.0
    # dob: 1 / (1 + s / gamma); eso: (1 + s / wo)^-2 (the same functions rearranged: a few
    # roundings apart, 1e-14 relative).
    assert estimate_transfer("dob", s, gamma=gamma) == pytest.approx(
        1.0 / (1.0 + s / gamma), rel=1e-14
    )
    assert estimate_transfer("eso", s, eso_bandwidth=wo) == pytest.approx(
        (1.0 + s / wo) ** -2, rel=1e-14
    )
    assert estimate_transfer("none", s) == 0.0
    # defaults gamma = w_o = 1
    assert estimate_transfer("dob", s) == pytest.approx(1.0 / (1.0 + s), rel=1e-14)
    assert estimate_transfer("eso", s) == pytest.approx((1.0 + s) ** -2, rel=1e-14)


@pytest.mark.parametrize("s", S_POINTS)
def test_estimate_transfer_tde_is_the_previous_step_mean(s):
    """TDE's H(s): the mean of e^{s t'} over the step [t - 3 dt/2, t - dt/2] relative to
    e^{s t}, i.e. (e^{-s dt/2} - e^{-3 s dt/2}) / (s dt); checked against that integral by
    quadrature too."""
    from scipy.integrate import quad

    from wmr.control.observers import estimate_transfer

    dt = 0.01
    got = estimate_transfer("tde", s, dt=dt)
    x = s * dt
    # |x| >= 5e-3: the difference of exponentials loses <= 3 digits to cancellation; 1e-12.
    assert got == pytest.approx((cmath.exp(-x / 2) - cmath.exp(-1.5 * x)) / x, rel=1e-12)

    def mean(part):
        f = lambda u: getattr(cmath.exp(s * u), part)  # noqa: E731
        return quad(f, -1.5 * dt, -0.5 * dt, epsabs=0, epsrel=1e-13)[0] / dt

    # Gauss-Kronrod on a smooth integrand: converged to ~1e-13 relative (of |H| ~ 1).
    assert got == pytest.approx(complex(mean("real"), mean("imag")), rel=1e-11, abs=1e-12)


def test_estimate_transfer_tde_limits_and_errors():
    from wmr.control.observers import estimate_transfer
    from wmr.errors import ConfigError

    # dt -> 0: H -> 1 (the exact observer), as 1 - s dt + O(dt^2): at dt = 1e-7, s = 2 + 3j the
    # deviation is |s| dt = 3.6e-7.
    h = estimate_transfer("tde", 2.0 + 3.0j, dt=1e-7)
    assert abs(h - 1.0) == pytest.approx(abs(2.0 + 3.0j) * 1e-7, rel=1e-3)
    # A delay only: |H(j w)| = |sinc(w dt / 2)| <= 1 and phase -w dt (one whole step behind).
    w, dt = 30.0, 0.02
    h = estimate_transfer("tde", 1j * w, dt=dt)
    assert abs(h) == pytest.approx(math.sin(w * dt / 2) / (w * dt / 2), rel=1e-14)
    assert cmath.phase(h) == pytest.approx(-w * dt, rel=1e-14)
    for bad in (0.0, -1e-3):
        with pytest.raises(ConfigError, match=r"^control_dt: time-delay estimation needs dt > 0$"):
            estimate_transfer("tde", 1j, dt=bad)
    with pytest.raises(ConfigError) as err:
        estimate_transfer("mine:Observer", 1j)
    assert str(err.value) == (
        "observer.kind: 'mine:Observer' has no analytic transfer function "
        "(built-ins: dob, none, tde, eso)"
    )


# --- construction: field names, fresh state, plug-ins through make_observer -------------------


def test_invalid_bandwidths_name_their_field():
    from wmr.errors import ConfigError

    with pytest.raises(ConfigError, match=r"^observer\.gamma: must be > 0, got 0\.0$"):
        FirstOrderDOB(M, DT, 0.0)
    with pytest.raises(ConfigError, match=r"^observer\.eso_bandwidth: must be > 0, got -1\.0$"):
        ExtendedStateObserver(M, DT, -1.0)


@pytest.mark.parametrize("index", range(4), ids=["dob", "none", "tde", "eso"])
def test_a_fresh_observer_is_at_rest(index):
    """A freshly built observer, driven without a reset, estimates exactly what one reset with
    e'(0) = 0 does: construction leaves it at rest (delta_hat = 0 at e' = 0, no stored step)."""
    fresh, reset = _all_kinds()[index], _all_kinds()[index]
    reset.reset(0.0)
    rng = np.random.default_rng(5)
    de_seq, tau_seq = rng.normal(0.0, 0.5, 50), rng.normal(0.0, 3.0, 50)
    got = ([], [])
    for obs, out in zip((fresh, reset), got, strict=True):
        out.append(obs.estimate(0.0))
        for k in range(1, 50):
            obs.update(tau_seq[k], de_seq[k - 1])
            out.append(obs.estimate(de_seq[k]))
    assert got[0] == got[1]  # bit for bit: the same arithmetic on the same state
    assert got[0][0] == 0.0
    if index != 1:
        assert max(map(abs, got[0])) > 0.1  # they estimate something: the check can fail


def test_tde_estimates_zero_until_its_first_step():
    """TDE differences the previous step: before any step has passed (fresh, or after reset)
    there is none, and the estimate is 0 whatever e' is, not a derivative kick m / dt (e' -
    e'(0))."""
    tde = TimeDelayEstimator(M, DT)
    assert tde.estimate(0.4) == 0.0
    tde.reset(0.1)
    tde.update(2.0, 0.1)
    assert tde.estimate(0.3) != 0.0  # it has run ...
    tde.reset(0.1)
    assert tde.estimate(0.3) == 0.0  # ... and reset restarts it


_PLUGIN = '''
from wmr.api import Observer
from wmr.errors import ConfigError


class Gained(Observer):
    """delta_hat = gain e' (a toy: it only shows which parameters reached it)."""

    def __init__(self, m, dt, gain, bias=0.0):
        super().__init__(m, dt)
        if gain < 0:
            raise ConfigError("gain: must be >= 0")
        self.gain, self.bias = gain, bias

    def reset(self, de0):
        pass

    def estimate(self, de):
        return self.gain * de + self.bias

    def update(self, tau, de):
        pass
'''


def test_make_observer_builds_a_plug_in_from_its_path_per_channel(tmp_path):
    """A plug-in named by observer.kind is imported from the given path and built with the
    channel's m, dt and its params, a [v, omega] pair split per channel (a scalar passes as
    is); one that rejects its params names the channel."""
    import uuid

    from wmr.errors import PluginError

    # A new module name per run: one imported by an earlier run in this process (mutmut forks
    # its runs from one that ran the tests) must not stand in for the import from the path.
    name = f"obs_plugin_{uuid.uuid4().hex}"
    (tmp_path / f"{name}.py").write_text(_PLUGIN)
    path = [str(tmp_path)]
    p = ObserverParams(kind=f"{name}:Gained", params={"gain": [2.0, 5.0], "bias": 0.5})
    for channel, (m, gain) in enumerate([(9.0, 2.0), (0.25, 5.0)]):
        obs = make_observer(p, channel, m, DT, path)
        assert (obs.m, obs.dt, obs.gain, obs.bias) == (m, DT, gain, 0.5)
        assert obs.estimate(2.0) == 2.0 * gain + 0.5
    bad = ObserverParams(kind=f"{name}:Gained", params={"gain": [1.0, -1.0]})
    make_observer(bad, 0, M, DT, path)  # the v channel's gain is fine
    with pytest.raises(PluginError) as err:
        make_observer(bad, 1, M, DT, path)
    assert str(err.value) == (
        f"observer.kind: '{name}:Gained' (omega channel) rejects its params: gain: must be >= 0"
    )
    bad_v = ObserverParams(kind=f"{name}:Gained", params={"gain": [-1.0, 1.0]})
    with pytest.raises(PluginError, match=rf"'{name}:Gained' \(v channel\) rejects"):
        make_observer(bad_v, 0, M, DT, path)


def test_estimate_transfer_defaults_and_dc():
    """tde without a time step is refused (dt defaults to 0, not to some step); 'none'
    estimates nothing at every s, DC included."""
    from wmr.control.observers import estimate_transfer
    from wmr.errors import ConfigError

    with pytest.raises(ConfigError, match=r"^control_dt: time-delay estimation needs dt > 0$"):
        estimate_transfer("tde", 2.0j)
    assert estimate_transfer("none", 0j) == 0.0
    assert estimate_transfer("dob", 0j, gamma=3.0) == 1.0  # DC gain 1: a constant is found

"""Controllers: the velocity loop of eq. 22 against the analytic closed loop, and the kinematic
law of eqs. 34-35 against its Lyapunov function V3 (eq. 36)."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp
from scipy.signal import cont2discrete

from wmr import loop
from wmr.actuators import ActuatorSpec
from wmr.control.laws import kanayama_law, lyapunov_v3, lyapunov_v3_rate, paper_law, velocity_loop
from wmr.plants import nominal_robot
from wmr.scenario import InitialState, Scenario, presets
from wmr.scenario.params import Gains, ObserverParams
from wmr.scenario.references import VelocityReference

ROBOT = nominal_robot()  # the reduced model the loop's ideal plant and controller use
# The paper's model has no torque limit; the analytic solutions below are of that model.
UNLIMITED = ActuatorSpec(torque_limit=math.inf)


def test_velocity_loop_sign_convention():
    # tau = -(kp e + kd e') + delta_hat (docs/design.md "The velocity loop and its observer").
    assert velocity_loop(2.0, 3.0, 0.5, -0.25, 0.125) == 0.125 - (1.0 - 0.75)
    # A positive velocity error (too fast) brakes; a known disturbance is fed forward 1:1.
    assert velocity_loop(0.0, 1.0, 0.0, 1.0, 0.0) < 0
    assert velocity_loop(1.0, 1.0, 0.0, 0.0, 4.0) == 4.0


# --- velocity loop: m e'' + kd e' + kp e = 0 --------------------------------------------------


def _homogeneous(m, kp, kd, de0, t):
    """Closed-form (e, e') of m e'' + kd e' + kp e = 0 with e(0) = 0, e'(0) = de0."""
    sig = kd / (2 * m)
    disc = sig * sig - kp / m
    if disc < -1e-12:  # underdamped
        wd = math.sqrt(-disc)
        env = np.exp(-sig * t)
        return (
            de0 / wd * env * np.sin(wd * t),
            de0 * env * (np.cos(wd * t) - sig / wd * np.sin(wd * t)),
        )
    if abs(disc) <= 1e-12:  # critically damped
        env = np.exp(-sig * t)
        return de0 * t * env, de0 * (1 - sig * t) * env
    s1, s2 = -sig + math.sqrt(disc), -sig - math.sqrt(disc)  # overdamped
    return (
        de0 * (np.exp(s1 * t) - np.exp(s2 * t)) / (s1 - s2),
        de0 * (s1 * np.exp(s1 * t) - s2 * np.exp(s2 * t)) / (s1 - s2),
    )


def _first_order_correction(m, kp, kd, de0, t):
    """(e1, e1') with e_discrete = e + dt e1 + O(dt^2).

    The loop holds tau_k = -(kp e_k + kd e'_k) over each step; to first order in dt that is
    the continuous force delayed by dt/2: tau(t) - (dt/2) tau'(t) (the in-step ripple around
    the mean integrates to zero in e' at the step ends; the trapezoidal e is O(dt^2)). So
    m e1'' + kd e1' + kp e1 = -(1/2) tau' = (1/2)(kp e' + kd e''), e1(0) = e1'(0) = 0.
    """

    def rhs(_, s):
        e0, d0, e1, d1 = s
        dd0 = -(kd * d0 + kp * e0) / m
        return [d0, dd0, d1, (-(kd * d1 + kp * e1) + 0.5 * (kp * d0 + kd * dd0)) / m]

    sol = solve_ivp(
        rhs, (0.0, t[-1]), [0.0, de0, 0.0, 0.0], t_eval=t, method="DOP853", rtol=1e-12, atol=1e-14
    )
    return sol.y[2], sol.y[3]


GAIN_CASES = {
    "paper-underdamped": Gains(kp=(3.5, 3.5), kd=(0.6, 0.6)),  # zeta = 0.053 / 0.072
    "critical": Gains.from_bandwidth(ROBOT.inertia, wn=1.5, zeta=1.0),
    "overdamped": Gains.from_bandwidth(ROBOT.inertia, wn=(1.5, 1.0), zeta=(2.0, 3.0)),
}


@pytest.mark.parametrize("case", list(GAIN_CASES))
def test_velocity_loop_follows_analytic_solution(case):
    gains = GAIN_CASES[case]
    v_d, w_d, v0, w0 = 2.0, 1.0, 0.1, 0.0
    errs = {}
    for dt in (1e-3, 5e-4):
        sc = Scenario(
            name="pd",
            mode="velocity",
            duration=10.0,
            control_dt=dt,
            reference=VelocityReference(v=v_d, omega=w_d),
            initial=InitialState(v=v0, omega=w0),
            gains=gains,
            observer=ObserverParams(kind="none"),
            actuator=UNLIMITED,
        )
        tr = loop.run(sc)
        t = tr["t"]
        for i, (ch, m, de0) in enumerate((("v", ROBOT.m_v, v0 - v_d), ("w", ROBOT.m_w, w0 - w_d))):
            kp, kd = gains.kp[i], gains.kd[i]
            e, de = _homogeneous(m, kp, kd, de0, t)
            e1, de1 = _first_order_correction(m, kp, kd, de0, t)
            for name, sim, exact, corr in (
                ("de", tr[f"de_{ch}"], de, de1),
                ("e", tr[f"e_{ch}"], e, e1),
            ):
                err = sim - exact
                big = np.max(np.abs(err))
                # The O(dt) error is the ZOH's dt/2 delay, predicted by dt * corr; what is
                # left is O(dt^2): measured < 0.6 % of the error at 1 kHz. Allow 2 %.
                assert np.max(np.abs(err - dt * corr)) <= 0.02 * big + 1e-12
                # Hence the tolerance on the error itself: dt max|corr| (+2 % for O(dt^2)).
                assert big <= 1.02 * dt * np.max(np.abs(corr))
                errs.setdefault((ch, name), []).append(big)
    for key, (e1, e2) in errs.items():
        # First order: halving dt halves the error (ratio 2 up to the O(dt) relative residual).
        assert 1.9 < e1 / e2 < 2.1, key


def _zoh_response(m, kp, kd, dt, u, x0):
    """Exact solution at the sample times of m e'' + kd e' + kp e = u(t), u held over each
    step (zero-order hold, exact discretization by the matrix exponential): rows [e, e']."""
    a = np.array([[0.0, 1.0], [-kp / m, -kd / m]])
    b = np.array([[0.0], [1.0 / m]])
    ad, bd, *_ = cont2discrete((a, b, np.eye(2), np.zeros((2, 1))), dt, method="zoh")
    x = np.empty((len(u), 2))
    x[0] = x0
    for k in range(len(u) - 1):
        x[k + 1] = ad @ x[k] + bd[:, 0] * u[k]
    return x


def test_nominal_loop_with_the_observer_error_removed_follows_analytic_solution():
    """paper-velocity (DOB gamma = 8, 20 Hz / 10 Hz sinusoidal disturbances, 10 s): eq. 22
    with m e'' = tau - delta gives m e'' + kd e' + kp e = delta_hat - delta, the nominal PD
    loop driven by the observer's error. Driving the continuous loop with the trace's
    u = delta_hat - delta (held over each step) must reproduce the trace's e and e'.

    The sampled loop differs from that model at O(dt): it holds the PD force (the continuous
    model does not) and the true delta varies within the step (the model holds delta_k); both
    act as a dt/2 delay, so e_trace = e + dt e1 + O(dt^2) with
    m e1'' + kd e1' + kp e1 = (1/2) d/dt (kp e + kd e' - delta) (cf. the PD-only derivation in
    _first_order_correction)."""
    errs = {}
    for dt in (1e-3, 5e-4):
        sc = replace(presets.get("paper-velocity").with_duration(10.0), control_dt=dt)
        assert sc.observer.kind == "dob" and len(sc.disturbances) == 2
        tr = loop.run(sc)
        for i, (ch, m) in enumerate((("v", ROBOT.m_v), ("w", ROBOT.m_w))):
            kp, kd = sc.gains.kp[i], sc.gains.kd[i]
            delta = tr[f"delta_{ch}"]
            u = tr[f"delta_hat_{ch}"] - delta
            x = _zoh_response(m, kp, kd, dt, u, [tr[f"e_{ch}"][0], tr[f"de_{ch}"][0]])
            q = kp * x[:, 0] + kd * x[:, 1] - delta
            f1 = 0.5 * np.diff(q) / dt
            x1 = _zoh_response(m, kp, kd, dt, np.r_[f1, f1[-1]], [0.0, 0.0])
            for j, name in enumerate(("e", "de")):
                err = tr[f"{name}_{ch}"] - x[:, j]
                big = np.max(np.abs(err))
                # What dt e1 leaves is O(dt^2): measured <= 0.11 % of the error at 1 kHz,
                # 0.05 % at 2 kHz. Allow 0.5 % (dropping u, or a wrong sign of delta, leaves
                # 0.7-55 %: the observer's error is visible at this level).
                assert np.max(np.abs(err - dt * x1[:, j])) <= 5e-3 * big, (ch, name, dt)
                # Hence the tolerance on the error itself: dt max|e1| (+0.5 % for O(dt^2));
                # measured ratio <= 1.0008 (errors 0.8-1.7 dt in m, m/s, rad, rad/s).
                assert big <= 1.005 * dt * np.max(np.abs(x1[:, j])), (ch, name, dt)
                errs.setdefault((ch, name), []).append(big)
    for key, (e1, e2) in errs.items():
        # First order: halving dt halves the error, up to the O(dt) relative residual above
        # (measured 2.0005-2.0008); (1.99, 2.01).
        assert 1.99 < e1 / e2 < 2.01, key


# --- kinematic law (eqs. 33-35) and V3 (eq. 36) -----------------------------------------------


def test_paper_law_zero_error_gives_reference():
    assert paper_law(0.0, 0.0, 0.0, 2.0, 1.0, 1.0, 1.0, 1.0) == (2.0, 1.0)
    assert kanayama_law(0.0, 0.0, 0.0, 2.0, 1.0, 1.0, 1.0, 1.0) == (2.0, 1.0)


@given(
    xe=st.floats(-50, 50),
    ye=st.floats(-50, 50),
    the=st.floats(-math.pi, math.pi),
    vr=st.floats(-3, 3),
    wr=st.floats(-2, 2),
    rho=st.tuples(*[st.floats(0.1, 3.0)] * 3),
)
def test_paper_law_signs_and_bounds(xe, ye, the, vr, wr, rho):
    v_c, w_c = paper_law(xe, ye, the, vr, wr, *rho)
    # Reference ahead (x_e > 0) speeds the robot up, bounded by rho1 (atan < pi/2).
    corr_v = v_c - vr * math.cos(the)
    assert abs(corr_v) < rho[0] + 1e-15
    assert corr_v * xe >= 0.0
    # The heading correction is bounded by rho3; the y_e term by rho2 |v_r| / 2.
    rest = (
        w_c
        - wr
        - rho[1] * vr * ye / (1 + xe * xe + ye * ye) * (math.sin(the) / the if the else 1.0)
    )
    assert abs(rest) < rho[2] + 1e-12
    assert rest * the >= -1e-15


def _error_rhs(rho, vr, wr):
    """Eq. 33 with v = v_c, w = w_c (perfect velocity tracking), th_e unwrapped; the last state
    accumulates integral(lyapunov_v3_rate)."""

    def rhs(_, s):
        xe, ye, the, _q = s
        v, w = paper_law(xe, ye, the, vr, wr, *rho)
        return [
            w * ye - v + vr * math.cos(the),
            -w * xe + vr * math.sin(the),
            wr - w,
            float(lyapunov_v3_rate(xe, ye, the, *rho)),
        ]

    return rhs


near_pi = st.one_of(
    st.floats(-math.pi, math.pi),
    st.floats(math.pi - 1e-3, math.pi),
    st.floats(-math.pi + 1e-9, -math.pi + 1e-3),
)


@settings(max_examples=30, deadline=None)
@given(
    xe=st.floats(-4, 4),
    ye=st.floats(-4, 4),
    the=near_pi,
    vr=st.floats(-3, 3),
    wr=st.floats(-2, 2),
    rho=st.tuples(*[st.floats(0.1, 3.0)] * 3),
)
def test_v3_never_increases_along_kinematic_loop(xe, ye, the, vr, wr, rho):
    t = np.linspace(0.0, 4.0, 401)
    sol = solve_ivp(
        _error_rhs(rho, vr, wr),
        (0.0, 4.0),
        [xe, ye, the, 0.0],
        t_eval=t,
        method="DOP853",
        rtol=1e-11,
        atol=1e-12,
    )
    assert sol.success
    v3 = lyapunov_v3(sol.y[0], sol.y[1], sol.y[2], rho[1])
    # Integration error: DOP853 at rtol 1e-11 keeps the state within ~1e-9 relative over 4 s;
    # V3 is Lipschitz with constant ~ 2 rho2 + 2 |th_e| <= 13 on this set, so 1e-8 (1 + V3(0)).
    tol = 1e-8 * (1.0 + v3[0])
    assert np.all(np.diff(v3) <= tol)
    # And V3 decreases by exactly the integral of the stated rate V3': both come from the same
    # DOP853 solution, whose local error control (rtol 1e-11) lets the global error grow over
    # the ~hundreds of steps of 4 s (measured 6.6e-11 (1 + V3(0)) over these examples, 1.6e-10
    # worst over 1500 drawn with th_e near pi and V3(0) ~ 10); 1e-9 (1 + V3(0)).
    np.testing.assert_allclose(v3 - v3[0], sol.y[3], rtol=0, atol=1e-9 * (1.0 + v3[0]))


@given(
    xe=st.floats(-20, 20),
    ye=st.floats(-20, 20),
    the=near_pi,
    vr=st.floats(-3, 3),
    wr=st.floats(-2, 2),
    rho=st.tuples(*[st.floats(0.1, 3.0)] * 3),
)
def test_v3_rate_is_the_derivative_along_the_loop(xe, ye, the, vr, wr, rho):
    v, w = paper_law(xe, ye, the, vr, wr, *rho)
    f = np.array([w * ye - v + vr * math.cos(the), -w * xe + vr * math.sin(the), wr - w])
    h = 1e-30
    s = np.array([xe, ye, the]) + 1j * h * f
    # Complex-step derivative: no subtractive cancellation, truncation O(h^2) = 1e-60; the
    # only error is round-off in the terms that cancel analytically (the v_r y_e sin(th_e)
    # terms, size <= 2 rho2 |v_r| + 2 rho2 |v_r| |y_e| ...), so scale by their magnitude.
    num = lyapunov_v3(s[0], s[1], s[2], rho[1]).imag / h
    rate = float(lyapunov_v3_rate(xe, ye, the, *rho))
    scale = (
        1.0
        + 4 * rho[1] * (abs(vr) + abs(v) + abs(w)) * (1 + abs(xe) + abs(ye))
        + 4 * abs(the) * (abs(wr) + abs(w))
    )
    assert rate == pytest.approx(num, abs=1e-13 * scale)
    assert rate <= 0.0


def test_v3_rate_vectorizes():
    x = np.linspace(-3, 3, 11)
    r = lyapunov_v3_rate(x, 0.5 * x, 0.2 * x, 1.0, 2.0, 0.5)
    assert r.shape == (11,) and np.all(r <= 0) and r[5] == 0.0


# --- tracking laws away from zero error: values and signs against the formulas written out ----

# x_e, y_e, th_e all nonzero, in every sign combination, with |th_e| well above sinc's Taylor
# switch (1e-4), and v_r of both signs.
POSE_ERRORS = [
    (xe, ye, the) for xe in (0.7, -1.3) for ye in (0.4, -2.1) for the in (0.9, -0.35, 2.8)
]


@pytest.mark.parametrize("xe, ye, the", POSE_ERRORS)
@pytest.mark.parametrize("vr, wr", [(1.5, 0.4), (-0.8, -1.1)])
def test_kanayama_law_is_the_formula(xe, ye, the, vr, wr):
    """Kanayama et al. (1990): v = v_r cos th_e + Kx x_e, w = w_r + v_r (Ky y_e + Kth sin th_e),
    with three distinct gains so that swapping any two shows."""
    from wmr.control.laws import make_kanayama_law

    kx, ky, kth = 0.6, 2.5, 7.0
    v_want = vr * math.cos(the) + kx * xe
    w_want = wr + vr * ky * ye + vr * kth * math.sin(the)
    # The law groups v_r (Ky y_e + Kth sin th_e); written out here it is distributed: a few
    # roundings apart, of terms of size <= 20: 1e-14 absolute.
    for v_c, w_c in (
        kanayama_law(xe, ye, the, vr, wr, kx, ky, kth),
        make_kanayama_law(kx, ky, kth)(xe, ye, the, vr, wr),
    ):
        assert v_c == pytest.approx(v_want, abs=1e-14)
        assert w_c == pytest.approx(w_want, abs=1e-14)
    # Signs: a reference ahead (x_e > 0) speeds up; with v_r > 0 a reference to the left
    # (y_e > 0, th_e in (0, pi)) turns left; both flip with v_r's sign (reversing).
    v_c, w_c = kanayama_law(xe, 0.0, 0.0, vr, wr, kx, ky, kth)
    assert (v_c - vr) * xe > 0.0
    _, w_c = kanayama_law(0.0, ye, 0.0, vr, wr, kx, ky, kth)
    assert (w_c - wr) * ye * vr > 0.0
    _, w_c = kanayama_law(0.0, 0.0, the, vr, wr, kx, ky, kth)
    assert (w_c - wr) * the * vr > 0.0


@pytest.mark.parametrize("xe, ye, the", POSE_ERRORS)
@pytest.mark.parametrize("vr, wr", [(1.5, 0.4), (-0.8, -1.1)])
def test_paper_law_is_the_formula(xe, ye, the, vr, wr):
    """Eqs. 34-35: v = v_r cos th_e + rho1 (2/pi) atan x_e,
    w = w_r + rho2 v_r y_e / (1 + x_e^2 + y_e^2) sin(th_e)/th_e + rho3 (2/pi) atan th_e,
    with three distinct gains."""
    from wmr.control.laws import make_law, make_paper_law
    from wmr.scenario.params import TrackingParams

    rho = (0.6, 2.5, 7.0)
    v_want = vr * math.cos(the) + rho[0] * 2.0 * math.atan(xe) / math.pi
    w_want = (
        wr
        + rho[1] * vr * ye * math.sin(the) / (the * (1.0 + xe**2 + ye**2))
        + rho[2] * 2.0 * math.atan(the) / math.pi
    )
    # Same terms in another order, sinc as sin(x)/x: a few roundings of terms <= 6: 1e-14.
    for v_c, w_c in (
        paper_law(xe, ye, the, vr, wr, *rho),
        make_paper_law(*rho)(xe, ye, the, vr, wr),
        make_law(TrackingParams(rho=rho, law="paper"))(xe, ye, the, vr, wr),
    ):
        assert v_c == pytest.approx(v_want, abs=1e-14)
        assert w_c == pytest.approx(w_want, abs=1e-14)
    # Signs of each correction alone: x_e ahead speeds up; th_e turns toward the reference;
    # y_e turns toward it for v_r > 0 (and away when reversing).
    assert (paper_law(xe, 0.0, 0.0, vr, wr, *rho)[0] - vr) * xe > 0.0
    assert (paper_law(0.0, 0.0, the, vr, wr, *rho)[1] - wr) * the > 0.0
    assert (paper_law(0.0, ye, 0.0, vr, wr, *rho)[1] - wr) * ye * vr > 0.0


def test_make_law_builds_the_registered_laws():
    """controller.law = "kanayama" is Kanayama's law with rho = (Kx, Ky, Kth), "paper" eqs.
    34-35 with rho: the same values as the functions, bit for bit (the same code path)."""
    from wmr.control.laws import LAWS, make_law
    from wmr.scenario.params import TrackingParams

    assert LAWS.names == ("paper", "kanayama")
    rho = (0.6, 2.5, 7.0)
    args = (0.7, -2.1, -0.35, 1.5, 0.4)
    assert make_law(TrackingParams(rho=rho, law="kanayama"))(*args) == kanayama_law(*args, *rho)
    assert make_law(TrackingParams(rho=rho, law="paper"))(*args) == paper_law(*args, *rho)
    # and the two laws differ here (a registry that mixed them up would show)
    assert kanayama_law(*args, *rho) != paper_law(*args, *rho)


_LAW_PLUGIN = '''
from wmr.api import TrackingLaw


class Proportional(TrackingLaw):
    """v_c = v_r + kx x_e, w_c = w_r + kth th_e (a toy: it shows which parameters reached it)."""

    def __init__(self, kx, kth):
        self.kx, self.kth = kx, kth

    def __call__(self, x_e, y_e, th_e, v_r, w_r):
        return v_r + self.kx * x_e, w_r + self.kth * th_e
'''


def test_make_law_builds_a_plug_in_from_its_path_with_its_params(tmp_path):
    """controller.law = "module:Class" is imported from the given path and built with
    [controller.params] (not with rho): its commands are its own formula with those gains."""
    import uuid

    from wmr.control.laws import make_law
    from wmr.scenario.params import TrackingParams

    # A new module name per run: one imported by an earlier run in this process (mutmut forks
    # its runs from one that ran the tests) must not stand in for the import from the path.
    name = f"law_plugin_{uuid.uuid4().hex}"
    (tmp_path / f"{name}.py").write_text(_LAW_PLUGIN)
    tracking = TrackingParams(law=f"{name}:Proportional", params={"kx": 2.0, "kth": 3.0})
    law = make_law(tracking, [str(tmp_path)])
    # dyadic inputs: 1.5 + 2 * 0.25 = 2 and 0.5 + 3 * (-0.5) = -1 exactly
    assert law(0.25, 9.0, -0.5, 1.5, 0.5) == (2.0, -1.0)

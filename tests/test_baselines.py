"""The built-in baselines (wmr.baselines): each one's defining property, its tracking of the
tuned presets on both plants, batches, and its bad-params errors."""

from __future__ import annotations

import importlib.util
import math
import os
from dataclasses import replace

import numpy as np
import pytest
from scipy.linalg import solve_discrete_are

import wmr.batch
from wmr import cli, loop
from wmr.actuators import ActuatorSpec
from wmr.baselines.lqr import LQRController, channel_model
from wmr.control.plugins import freeze
from wmr.errors import ConfigError
from wmr.scenario import presets
from wmr.scenario import toml as T
from wmr.scenario.params import PAPER_ROBOT, ControllerParams, TrackingParams

UNLIMITED = ActuatorSpec(kind="torque", torque_limit=math.inf)
HAVE_OSQP = importlib.util.find_spec("osqp") is not None
#: The MPC's tests need OSQP (pip install -e '.[mpc]'); WMR_REQUIRE_OSQP (CI) makes its absence
#: a failure instead of a skip.
needs_osqp = pytest.mark.skipif(
    not HAVE_OSQP and not os.environ.get("WMR_REQUIRE_OSQP"),
    reason="OSQP missing (pip install -e '.[mpc]'); WMR_REQUIRE_OSQP makes this a failure",
)


def scenario(preset: str, kind: str, **params):
    # (the paper's gains and tracking law are not a baseline's: None and the default, as a
    # scenario file of one reads)
    return replace(
        presets.get(preset),
        controller=ControllerParams(kind=kind, params=freeze(params)),
        gains=None,
        tracking=TrackingParams(),
    )


def ideal(preset: str, kind: str, **params):
    """``preset`` with ``kind`` on the ideal model itself: no disturbance, no torque limit."""
    return replace(scenario(preset, kind, **params), disturbances=(), actuator=UNLIMITED)


# ---------------------------------------------------------------------------- LQR


def test_lqr_gain_is_the_dare_solution_and_the_sampled_loop_is_stable():
    sc = scenario("tuned-velocity", "lqr", q_e=[30.0, 5.0], q_de=[2.0, 0.5], r=[1.5, 0.7])
    ctrl = LQRController(sc, PAPER_ROBOT)
    for i, (m, q_e, q_de, r) in enumerate(
        zip(PAPER_ROBOT.inertia, (30.0, 5.0), (2.0, 0.5), (1.5, 0.7), strict=True)
    ):
        a = np.array([[1.0, sc.control_dt], [0.0, 1.0]])
        b = np.array([[sc.control_dt**2 / (2 * m)], [sc.control_dt / m]])
        a2, b2 = channel_model(m, sc.control_dt)
        assert np.array_equal(a, a2) and np.array_equal(b, b2)
        q, rr = np.diag([q_e, q_de]), np.array([[r]])
        p = solve_discrete_are(a, b, q, rr)
        # P solves the DARE: its residual is roundoff of entries of size |P| (1e-9 relative:
        # P's entries span ~1e5 at dt = 1 ms, so the residual's cancellation loses ~6 digits)
        resid = a.T @ p @ a - p - a.T @ p @ b @ np.linalg.inv(rr + b.T @ p @ b) @ b.T @ p @ a + q
        assert np.abs(resid).max() < 1e-9 * np.abs(p).max()
        k = np.linalg.inv(rr + b.T @ p @ b) @ b.T @ p @ a
        # inv() here, solve() in the controller: the same K to a few ulps of its conditioning
        np.testing.assert_allclose(ctrl.gains[i], k[0], rtol=1e-10)
        eig = np.linalg.eigvals(a - b @ k)
        assert np.all(np.abs(eig) < 1.0)


def test_lqr_runs_its_gain_and_the_sampled_closed_loop_is_a_minus_bk():
    """On the ideal model (no disturbance, no limit) the recorded (e, e') follow
    x_{k+1} = (A - BK) x_k exactly: the controller applies K and the channel model is the
    plant's."""
    sc = ideal("tuned-velocity", "lqr").with_duration(3.0)
    tr = loop.run(sc, "ideal", progress=False)
    ctrl = LQRController(sc, PAPER_ROBOT)
    for i, (e, de, tau, m) in enumerate(
        (("e_v", "de_v", "tau_v", PAPER_ROBOT.m_v), ("e_w", "de_w", "tau_w", PAPER_ROBOT.m_w))
    ):
        k = np.array([ctrl.gains[i]])
        x = np.vstack([tr.signals[e], tr.signals[de]])
        # tau = -K x (a constant reference: no feedforward), the same products as the law
        np.testing.assert_allclose(tr.signals[tau], -(k @ x)[0], rtol=1e-12, atol=1e-12)
        a, b = channel_model(m, sc.control_dt)
        pred = (a - b @ k) @ x[:, :-1]
        # the ideal plant's exact ZOH step and the trapezoidal e agree to roundoff of |x| ~ 2
        np.testing.assert_allclose(x[:, 1:], pred, rtol=0, atol=1e-12)
        assert abs(x[1, 0]) > 0.9  # a real transient: e'(0) = v(0) - v_d (1.9 m/s, 1 rad/s)


# ---------------------------------------------------------------------------- SMC


@pytest.mark.parametrize("ch,lam,eta,phi", [(0, 1.0, 0.5, 0.05), (1, 0.5, 0.3, 0.02)])
def test_smc_reaches_the_boundary_layer_in_the_predicted_time_and_stays(ch, lam, eta, phi):
    """Reaching law s' = -eta sign(s) outside |s| <= phi (d = 0, d_max = 0): |s| falls at
    exactly eta, so the layer is reached at t_r = (|s(0)| - phi) / eta <= |s(0)| / eta."""
    sc = ideal("tuned-velocity", "smc", lam=lam, eta=eta, phi=phi, d_max=0.0).with_duration(8.0)
    tr = loop.run(sc, "ideal", progress=False)
    s = tr.signals[("s_v", "s_w")[ch]]
    t = tr.signals["t"]
    s0 = abs(s[0])
    assert s0 > 10 * phi  # a real reaching phase: 1.9 m/s and 1 rad/s
    inside = np.abs(s) <= phi
    first = int(np.argmax(inside))
    t_r = (s0 - phi) / eta
    assert t[first] <= s0 / eta
    # sampled: |s| falls by eta dt per step to O(lambda dt) relative (the ZOH'd lambda e'
    # term), so the crossing lies within 0.5 % of the ideal time and one step
    assert abs(t[first] - t_r) <= 0.005 * t_r + sc.control_dt
    assert inside[first:].all()
    # and it reaches at the reaching law's speed, not faster: before t_r, |s| = s0 - eta t up
    # to the sampled loop's drift, per step lambda |e''| dt^2 / 2 with |e''| <= eta + lambda
    # |e'| <= eta + lambda s0, summed over the t / dt steps
    before = t < t_r - sc.control_dt
    drift = 0.5 * lam * (eta + lam * s0) * sc.control_dt * t[before]
    assert np.all(np.abs(np.abs(s[before]) - (s0 - eta * t[before])) <= drift + 1e-12)


# ---------------------------------------------------------------------------- ADRC


def test_adrc_is_the_analytic_closed_loop_and_rejects_a_constant_disturbance():
    """Plant m e'' = tau - d (held over the step: exact on the ideal model), the ESO's exact
    discretization and tau = z2 - m w_c z1 form one linear recursion in (e', z1, z2): the
    trace is it, and with the constant d the error goes to zero and z2 to d."""
    from wmr.control.observers import ExtendedStateObserver
    from wmr.scenario.disturbances import Constant

    d = (0.5, -0.2)  # [N, N m]
    w_c, w_o = (1.5, 0.8), (12.0, 6.0)
    sc = replace(
        ideal("tuned-velocity", "adrc", w_c=list(w_c), w_o=list(w_o)),
        disturbances=(Constant("v", d[0]), Constant("omega", d[1])),
    ).with_duration(15.0)
    tr = loop.run(sc, "ideal", progress=False)
    dt = sc.control_dt
    for i, (de, dh) in enumerate((("de_v", "delta_hat_v"), ("de_w", "delta_hat_w"))):
        m = PAPER_ROBOT.inertia[i]
        eso = ExtendedStateObserver(m, dt, w_o[i])
        phi = np.array([[eso._a11, eso._a12], [eso._a21, eso._a22]])
        gam = np.array([[eso._b11, eso._b12], [eso._b21, eso._b22]])
        n = len(tr.signals[de])
        y = np.empty(n)
        z = np.array([tr.signals[de][0], 0.0])  # the ESO starts at (e'(0), 0)
        y[0] = z[0]
        for k in range(n - 1):
            tau = z[1] - m * w_c[i] * z[0]
            z = phi @ z + gam @ np.array([tau, y[k]])
            y[k + 1] = y[k] + dt / m * (tau - d[i])  # the ideal plant's exact step
        # the same linear recursion, evaluated in another order: roundoff of |e'| <= 2 over
        # 15000 steps of a contraction (1e-12 absolute)
        np.testing.assert_allclose(tr.signals[de], y, rtol=0, atol=1e-12)
        assert abs(tr.signals[de][0]) > 0.9  # a real transient
        # zero steady error: the slowest pole, -w_c, leaves exp(-0.8 * 15) ~ 6e-6 of the start
        assert abs(tr.signals[de][-1]) < 1e-5
        assert tr.signals[dh][-1] == pytest.approx(d[i], abs=1e-4)


# ---------------------------------------------------------------------------- MPC

AGGRESSIVE = {"q_e": [3600.0, 400.0], "q_de": [100.0, 100.0]}  # saturates the 1.5 N m motors


@needs_osqp
def test_mpc_never_violates_the_torque_limit_of_a_run_that_would_saturate():
    sc = scenario("tuned-velocity", "mpc", **AGGRESSIVE).with_duration(3.0)
    tr = loop.run(sc, "ideal", progress=False)
    tau = np.abs(np.concatenate([tr.signals["tau_r"], tr.signals["tau_l"]]))
    assert tau.max() <= 1.5  # exactly: the commanded torques, never above the limit
    assert tau.max() > 1.5 - 1e-8  # and the limit is reached (the 1e-9 margin, not more)
    # the LQR of the same weights (the MPC's unconstrained solution) would command more
    lqr = loop.run(scenario("tuned-velocity", "lqr", **AGGRESSIVE).with_duration(3.0), "ideal")
    assert max(np.abs(lqr.signals["tau_r"]).max(), np.abs(lqr.signals["tau_l"]).max()) > 3.0
    # the velocity error still converges (the constraint is the slower ramp, not instability)
    assert abs(tr.signals["de_v"][-1]) < 1e-2
    # solve times: one solve per 20 ms period (steps 0, 20, ..., 3000: 151), all recorded
    meta = tr.meta["controller"]
    assert (meta["rate_hz"], meta["horizon"], meta["solves"]) == (50.0, 20, 151)
    assert meta["failed_solves"] == 0
    assert 0.0 < meta["solve_time_mean_s"] <= meta["solve_time_max_s"]
    assert np.all(tr.signals["mpc_solve_time"] > 0.0)
    assert tr.signals["mpc_solve_time"].max() == meta["solve_time_max_s"]


@needs_osqp
def test_mpc_keeps_the_wheel_speeds_inside_their_limit():
    """v_d = 2 m/s, omega_d = 1 rad/s needs wheel speeds of 41 and 36 rad/s; limited to 30,
    the MPC holds them there (ideal model, no disturbance: its prediction is the plant's, and
    the speeds are linear between its samples, so the samples bound them)."""
    sc = ideal("tuned-velocity", "mpc", wheel_speed_limit=30.0).with_duration(6.0)
    tr = loop.run(sc, "ideal", progress=False)
    v, omega = tr.signals["v"], tr.signals["omega"]
    r, big_r = PAPER_ROBOT.r, PAPER_ROBOT.R  # the ideal plant's wheels roll without slip
    w = np.abs(np.concatenate([(v + big_r * omega) / r, (v - big_r * omega) / r]))
    # OSQP solves to eps = 1e-7 on its scaled rows: measured 1.1e-6 rad/s over; 1e-4 bounds it
    assert w.max() <= 30.0 + 1e-4
    assert w.max() > 29.9  # the limit is active


def test_mpc_horizon_0_is_one_line_exit_2_and_nothing_written(tmp_path, capsys):
    path = tmp_path / "s.toml"
    path.write_text(
        'mode = "velocity"\nduration = 0.1\n[controller]\nkind = "mpc"\n'
        "[controller.params]\nhorizon = 0\n"
    )
    out = tmp_path / "out"
    rc = cli.main(["run", str(path), "--out", str(out), "--no-figures"])
    assert rc == 2
    assert capsys.readouterr().err == (
        "wmr: error: controller.params.horizon: must be an integer >= 1, got 0\n"
    )
    assert not out.exists()


@needs_osqp
def test_mpc_period_must_be_whole_control_steps():
    with pytest.raises(ConfigError) as exc:
        loop.run(scenario("tuned-velocity", "mpc", period=0.0155).with_duration(0.1), "ideal")
    assert str(exc.value) == (
        "controller.params.period: must be a whole number (>= 1) of control_dt = 0.001 s, "
        "got 0.0155"
    )


def test_mpc_without_osqp_names_the_extra(monkeypatch):
    import sys

    monkeypatch.setitem(sys.modules, "osqp", None)  # import osqp raises ImportError
    with pytest.raises(ConfigError) as exc:
        loop.run(scenario("tuned-velocity", "mpc").with_duration(0.1), "ideal")
    assert str(exc.value) == (
        "controller.kind: 'mpc' needs OSQP, which is not installed (pip install 'wmr[mpc]')"
    )


# ---------------------------------------------------------------------------- all baselines

KINDS = ("lqr", "smc", "adrc", pytest.param("mpc", marks=needs_osqp))


@pytest.mark.parametrize("plant", ["ideal", "mujoco"])
@pytest.mark.parametrize("kind", KINDS)
def test_baseline_tracks_tuned_velocity_on_both_plants(kind, plant):
    tr = loop.run(scenario("tuned-velocity", kind), plant, progress=False)
    sig = tr.signals
    assert tr.meta["controller"]["name"] == kind
    # the paper's sinusoids leave a residual of d / (m w): 0.1 N / (9 kg 40 pi/s) = 9e-5 m/s
    # and 0.15 N m / (5 kg m^2 20 pi/s) = 5e-4 rad/s; twice the larger bounds both channels
    assert abs(sig["de_v"][-1]) < 1e-3 and abs(sig["de_w"][-1]) < 1e-3
    # the default tuning fits the tuned presets' 1.5 N m motors (nothing clipped)
    assert np.abs(sig["tau_r"]).max() < 1.5 and np.abs(sig["tau_l"]).max() < 1.5


@pytest.mark.parametrize("plant", ["ideal", pytest.param("mujoco", marks=pytest.mark.slow)])
@pytest.mark.parametrize("kind", KINDS)
def test_baseline_tracks_tuned_circle_on_both_plants(kind, plant):
    tr = loop.run(scenario("tuned-circle", kind), plant, progress=False)
    sig = tr.signals
    err = max(abs(sig["x_e"][-1]), abs(sig["y_e"][-1]))
    # from E_p(0) = [2, 1, 0.5]: ideal, the kinematic LQR leaves only the velocity loop's
    # residual (< 1e-4 m); MuJoCo's tyres and caster leave a few mm (measured 3 mm): 1 cm
    assert err < (1e-4 if plant == "ideal" else 1e-2)
    assert abs(sig["theta_e"][-1]) < 1e-3
    assert abs(sig["x_e"][0]) == pytest.approx(2.0)


def test_kinematic_lqr_gain_is_scheduled_on_the_reference_speeds():
    """Along a figure-eight's speeds the gain in use is always the Riccati design of a point
    within ``schedule`` of the step's (v_r, omega_r), redesigned exactly when they leave it;
    at zero error the commands are the step's reference speeds (the feed-forward); at rest the
    design is that of (dv, 0)."""
    from wmr.baselines.kinematic import KinematicLQR, dlqr, linearized
    from wmr.scenario.paths import LemniscateReference

    q, r, dt, (dv, dw) = (1.0, 2.0, 0.5), (4.0, 3.0), 1e-3, (0.05, 0.04)
    ref = LemniscateReference(a=2.0, period=30.0)
    kin = KinematicLQR(q, r, dt, (dv, dw))
    speeds = [ref.state(t)[3:5] for t in np.arange(0.0, 30.0, 0.01)]
    law = kin.design(*speeds[0])
    point, redesigns = speeds[0], 0
    for v_r, w_r in speeds:
        assert law(0.0, 0.0, 0.0, v_r, w_r) == (v_r, w_r)
        if abs(v_r - point[0]) > dv or abs(w_r - point[1]) > dw:
            point, redesigns = (v_r, w_r), redesigns + 1
        assert abs(v_r - point[0]) <= dv and abs(w_r - point[1]) <= dw
        k, _ = dlqr(*linearized(*point, dt), np.diag(q), np.diag(r))
        assert np.array_equal(kin.gain, k)
    # a figure-eight's omega_r sweeps both signs: the schedule really moves (tens of points)
    assert kin.designs == redesigns + 1 > 10
    # and an error is corrected with the gain of the step: u = -K e
    x = np.array([0.1, -0.2, 0.05])
    v_c, w_c = law(*x, *speeds[-1])
    u = -kin.gain @ x
    # the law's scalar products and the matrix product agree to roundoff of |K x| ~ 1
    assert v_c == pytest.approx(speeds[-1][0] * math.cos(x[2]) - u[0], abs=1e-12)
    assert w_c == pytest.approx(speeds[-1][1] - u[1], abs=1e-12)
    assert np.array_equal(kin.gain_at(0.0, 0.0), kin.gain_at(dv, 0.0))


@pytest.mark.parametrize("kind", KINDS)
def test_baseline_tracks_a_spline_from_and_to_rest(kind):
    """tuned-spline starts and ends at rest, where the linearized error dynamics are not
    controllable: the scheduled kinematic LQR starts from the (dv, 0) design, follows the
    speed profile and brings the robot to the end point."""
    sc = scenario("tuned-spline", kind)
    assert sc.reference.state(0.0)[3:5] == (0.0, 0.0)  # v_r, omega_r at the start
    tr = loop.run(sc, "ideal", progress=False)
    sig = tr.signals
    # the reference has stopped at the last waypoint
    assert (sig["x_r"][-1], sig["y_r"][-1]) == pytest.approx((12.0, 4.0), abs=1e-9)
    err = math.hypot(sig["x_e"][-1], sig["y_e"][-1])
    # measured final errors: lqr and smc 2e-5 m, mpc 4e-4 m, adrc 7e-3 m (its ESO's lag under
    # the paper's disturbance); 1 cm bounds them all, a failed start would leave metres
    assert err < 1e-2 and abs(sig["theta_e"][-1]) < 1e-2
    assert tr.meta["controller"]["kinematic_designs"] > 10


@pytest.mark.parametrize("kind", KINDS)
def test_batched_baseline_equals_its_single_runs(kind):
    base = scenario("tuned-velocity", kind).with_duration(2.0)
    runs = [base, replace(base, name="b", initial=replace(base.initial, v=0.5))]
    res = wmr.batch.run(runs, "ideal", keep_traces="all", progress=False)
    assert res.status == ["completed", "completed"]
    for i, sc in enumerate(runs):
        single = loop.run(sc, "ideal", progress=False)
        for name, a in single.signals.items():
            if name != "mpc_solve_time":  # wall-clock time, the one thing that differs
                assert np.array_equal(res.traces[i].signals[name], a), name


@pytest.mark.parametrize("kind", KINDS)
def test_baseline_scenario_round_trips_through_toml(kind, tmp_path):
    sc = scenario("tuned-circle", kind, q_pose=[2.0, 1.0, 0.5])
    path = tmp_path / "s.toml"
    path.write_text(T.dumps(sc))
    assert T.load(path) == sc
    assert f'kind = "{kind}"' in path.read_text()


# ---------------------------------------------------------------------------- bad params


def _ctrl(**table):
    return {"mode": "velocity", "controller": table}


@pytest.mark.parametrize(
    "table,message",
    [
        (
            {"kind": "lqr", "params": {"q_e": -1}},
            "controller.params.q_e[0]: must be > 0, got -1.0",
        ),
        (
            {"kind": "lqr", "params": {"gain": 1}},
            "controller.params.gain: unknown key for controller.kind 'lqr'; "
            "valid keys: q_pose, r_twist, schedule, q_e, q_de, r",
        ),
        (
            {"kind": "smc", "params": {"phi": [0.1, 0.0]}},
            "controller.params.phi[1]: must be > 0, got 0.0",
        ),
        (
            {"kind": "smc", "params": {"q_pose": [1, 2]}},
            "controller.params.q_pose: expected 3 numbers, got [1, 2]",
        ),
        (
            {"kind": "adrc", "params": {"w_o": [10.0, "fast"]}},
            "controller.params.w_o[1]: expected a number, got str 'fast'",
        ),
        (
            {"kind": "adrc", "anti_windup": "conditional"},
            "controller.anti_windup: the baseline 'adrc' takes its settings from "
            "[controller.params], not controller.anti_windup",
        ),
        (
            {"kind": "mpc", "params": {"horizon": 2.5}},
            "controller.params.horizon: must be an integer >= 1, got 2.5",
        ),
        (
            {"kind": "mpc", "params": {"wheel_speed_limit": -1.0}},
            "controller.params.wheel_speed_limit: must be > 0, got -1.0",
        ),
        (
            {"kind": "lqr", "kp": 1.0, "kd": 1.0},
            "controller.kp: the baseline 'lqr' takes its settings from [controller.params], "
            "not controller.kp",
        ),
        (
            {"kind": "bogus", "kp": 1.0, "kd": 1.0},
            "controller.kind: 'bogus' is not one of 'paper', 'lqr', 'smc', 'adrc', 'mpc', "
            "'policy' or 'package.module:ClassName'",
        ),
    ],
)
def test_bad_baseline_params_are_one_line_errors(table, message):
    with pytest.raises(ConfigError) as exc:
        T.from_dict(_ctrl(**table))
    assert str(exc.value) == message


def test_paper_controller_still_refuses_a_params_table():
    with pytest.raises(ConfigError) as exc:
        ControllerParams(kind="paper", params=freeze({"x": 1}))
    assert str(exc.value).startswith("controller.params: the built-in 'paper' takes no params")


def test_smc_boundary_layer_too_thin_for_the_rate_is_refused_before_running(tmp_path, capsys):
    path = tmp_path / "s.toml"
    path.write_text(
        'mode = "velocity"\nduration = 0.1\n[controller]\nkind = "smc"\n'
        "[controller.params]\neta = 50.0\nphi = 0.01\n"
    )
    out = tmp_path / "out"
    rc = cli.main(["run", str(path), "--out", str(out), "--no-figures"])
    err = capsys.readouterr().err
    assert rc == 2
    assert err == (
        "wmr: error: controller.params.phi[0]: the boundary layer's pole (eta + d_max / m) / "
        "phi = 5002.22 1/s is too fast for control_dt = 0.001 s (needs < 1 / control_dt); "
        "widen phi or lower eta\n"
    )
    assert not out.exists()

"""The vectorized paper controller (wmr.batch.control): each run of a PaperBatch is its single
PaperController (wmr.control.paper_controller) bit for bit, torques and every recorded signal, for
runs that differ in gains, observer bandwidths, references, tracking gains and robots
(inertias, wheel radius, half track) in one batch, fed the same random measurements; the
tracking laws against wmr.control.laws' (the C library's arctan: bit for bit; NumPy's: to
its last bit); which scenarios have a vectorized form; the runs' metadata."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from wmr.api import Measurement
from wmr.batch import control as BC
from wmr.batch.measure import BatchMeasurement
from wmr.control.laws import make_law
from wmr.control.paper_controller import SIGNALS, PaperController
from wmr.scenario import presets
from wmr.scenario.params import ObserverParams, RobotParams

EPS = np.finfo(float).eps

ROBOTS = [  # every nominal number different per run
    RobotParams(m_v=9.0, m_w=5.0, r=0.052, R=0.153),
    RobotParams(m_v=10.5, m_w=4.0, r=0.06, R=0.14),
    RobotParams(m_v=7.25, m_w=6.5, r=0.045, R=0.17),
]


def _velocity_runs(kind: str) -> list:
    base = presets.get("paper-velocity")
    return [
        replace(
            base,
            name=f"v{i}",
            gains=replace(
                base.gains, kp=(3.5 + i, 2.0 - 0.5 * i), kd=(0.6 + 0.2 * i, 0.9 - 0.1 * i)
            ),
            observer=ObserverParams(
                kind=kind, gamma=(4.0 + 3 * i, 9.0 - i), eso_bandwidth=(30.0 + 5 * i, 45.0 - 4 * i)
            ),
            reference=replace(base.reference, v=1.0 + 0.25 * i, omega=0.5 - 0.3 * i),
        )
        for i in range(3)
    ]


def _trajectory_runs(law: str, kind: str = "dob") -> list:
    base = presets.get("paper-circle")
    return [
        replace(
            base,
            name=f"c{i}",
            tracking=replace(
                base.tracking, law=law, rho=(1.0 + 0.3 * i, 0.8 + 0.5 * i, 1.2 - 0.3 * i)
            ),
            reference=replace(base.reference, v=2.0 - 0.4 * i, omega=1.0 - 0.3 * i),
            gains=replace(base.gains, kp=(1.0 + i, 1.5 - 0.25 * i), kd=(0.6 + 0.1 * i, 0.7)),
            observer=ObserverParams(kind=kind, gamma=(5.0 + 2 * i, 8.0 - 2 * i)),
        )
        for i in range(len(ROBOTS))
    ]


def _run_pair(runs, inputs, exact=True, episodes=2):
    """Drive a PaperBatch of ``runs`` and the runs' single controllers with ``inputs`` (a
    list of per-step dicts name -> array of N); every step, the torques and every signal of
    run i equal its single run's, bit for bit. Two episodes: reset restarts every state."""
    n = len(runs)
    mode = runs[0].mode
    dt = runs[0].control_dt
    m = BatchMeasurement(n, dt=dt, robots=ROBOTS[:n], mode=mode)
    if mode == "trajectory":
        m.v_r[:] = [sc.reference.v for sc in runs]
        m.omega_r[:] = [sc.reference.omega for sc in runs]
    else:  # per-run reference rates (the run's constants)
        m.v_ref_rate[:] = [0.1 * (i + 1) for i in range(n)]
        m.omega_ref_rate[:] = [-0.2 * (i + 1) for i in range(n)]
    batch = BC.PaperBatch(runs, ROBOTS[:n], m, exact)
    assert batch.signals == SIGNALS and set(batch.arrays) == set(SIGNALS)
    for _ in range(episodes):
        singles, records, ms = [], [], []
        for i, (sc, robot) in enumerate(zip(runs, ROBOTS[:n], strict=True)):
            c = PaperController(sc, robot)
            arrays = {name: np.zeros(1) for name in c.signals}
            c.bind(arrays)
            one = Measurement(dt=dt, robot=robot, mode=mode)
            for name in ("v_r", "omega_r", "v_ref_rate", "omega_ref_rate"):
                if getattr(m, name) is not None:
                    setattr(one, name, float(getattr(m, name)[i]))
            c.reset(one)
            singles.append(c)
            records.append(arrays)
            ms.append(one)
        batch.reset(m)
        for values in inputs:
            for name, arr in values.items():
                getattr(m, name)[:] = arr
            tau_r, tau_l = batch.compute(m)
            for i, c in enumerate(singles):
                for name, arr in values.items():
                    setattr(ms[i], name, float(arr[i]))
                want = c.compute(ms[i])
                assert (float(tau_r[i]), float(tau_l[i])) == want, i
                c.record(0)
                for name in SIGNALS:
                    assert batch.arrays[name][i] == records[i][name][0], (name, i)
    return batch


def _velocity_inputs(k: int, n: int, seed: int) -> list:
    rng = np.random.default_rng(seed)
    return [
        {
            "v": rng.normal(1.0, 0.5, n),
            "omega": rng.normal(0.0, 0.5, n),
            "v_ref": rng.normal(1.0, 0.2, n),
            "omega_ref": rng.normal(0.3, 0.2, n),
        }
        for _ in range(k)
    ]


def _trajectory_inputs(k: int, n: int, seed: int) -> list:
    rng = np.random.default_rng(seed)
    out = []
    for j in range(k):
        th = rng.normal(0.0, 1.0, n)
        if j % 3 == 1:  # heading errors below sinc's Taylor switch (1e-4) in one run
            th[j % n] = 3e-5
        out.append(
            {
                "v": rng.normal(1.0, 0.5, n),
                "omega": rng.normal(0.0, 0.5, n),
                "x_e": rng.normal(0.0, 1.0, n),
                "y_e": rng.normal(0.0, 1.0, n),
                "theta_e": th,
            }
        )
    return out


@pytest.mark.parametrize("kind", ["dob", "none", "tde", "eso"])
def test_velocity_mode_runs_are_their_single_controllers_bit_for_bit(kind):
    _run_pair(_velocity_runs(kind), _velocity_inputs(12, 3, seed=1))


def _witnesses(runs) -> dict:
    """Step-0 pose errors at which NumPy's arctan would change run 1's v_c (th_e = 0) and run
    2's w_c (y_e = 0) in the last bit (:func:`_atan_witness`); {} where none is found."""
    k1 = runs[1].tracking.rho[0] * (2.0 / math.pi)
    k3 = runs[2].tracking.rho[2] * (2.0 / math.pi)
    x = _atan_witness(runs[1].reference.v, k1)
    th = _atan_witness(runs[2].reference.omega, k3)
    return {"x": x, "th": th}


def _with_witnesses(inputs: list, w: dict) -> list:
    first = inputs[0]
    if w["x"] is not None:
        first["theta_e"][1], first["x_e"][1] = 0.0, w["x"]
    if w["th"] is not None:
        first["y_e"][2], first["theta_e"][2] = 0.0, w["th"]
    return inputs


@pytest.mark.parametrize("law", ["paper", "kanayama"])
def test_trajectory_mode_runs_are_their_single_controllers_bit_for_bit(law):
    """With the C library's arctan (exact=True, as on MuJoCo) and cos, sin: bit for bit, also
    at pose errors where NumPy's arctan would differ in the last bit."""
    runs = _trajectory_runs(law)
    batch = _run_pair(runs, _with_witnesses(_trajectory_inputs(12, 3, seed=2), _witnesses(runs)))
    assert batch.scenarios == runs and batch.robots == ROBOTS


@pytest.mark.parametrize("mode", ["velocity", "trajectory"])
def test_a_batch_of_one_run_is_its_single_controller(mode):
    if mode == "velocity":
        runs, inputs = _velocity_runs("eso")[1:2], _velocity_inputs(6, 1, seed=5)
    else:
        runs, inputs = _trajectory_runs("paper")[:1], _trajectory_inputs(6, 1, seed=6)
    _run_pair(runs, inputs)


def test_the_default_arctan_is_numpy_s():
    """PaperBatch without ``exact``: NumPy's arctan in the law (fast; the ideal plant's batch),
    visible at a pose error where its last bit differs from the C library's."""
    runs = _trajectory_runs("paper")
    w = _witnesses(runs)
    if w["x"] is None:
        pytest.skip("NumPy's arctan equals the C library's at every x tried here")
    m = BatchMeasurement(3, dt=runs[0].control_dt, robots=ROBOTS, mode="trajectory")
    m.v_r[:] = [sc.reference.v for sc in runs]
    m.omega_r[:] = [sc.reference.omega for sc in runs]
    m.x_e[:] = [0.3, w["x"], -0.2]
    m.y_e[:] = [0.1, 0.4, -0.5]
    m.theta_e[:] = [0.2, 0.0, 0.7]
    v_c = []
    for batch in (BC.PaperBatch(runs, ROBOTS, m), BC.PaperBatch(runs, ROBOTS, m, exact=True)):
        batch.reset(m)
        batch.compute(m)
        v_c.append(batch.arrays["v_ref"][1])
    k1 = runs[1].tracking.rho[0] * (2.0 / math.pi)
    assert v_c == [m.v_r[1] + k1 * np.arctan(w["x"]), m.v_r[1] + k1 * math.atan(w["x"])]
    assert v_c[0] != v_c[1]


def _atan_witness(c: float, k: float) -> float | None:
    """An x at which ``c + k atan(x)`` differs with NumPy's arctan from the C library's (their
    last bits differ at some x), None if none among these (this platform's two agree)."""
    x = np.random.default_rng(0).normal(0.0, 1.0, 20000)
    c_lib = np.array([math.atan(v) for v in x.tolist()])
    diff = np.flatnonzero(c + k * np.arctan(x) != c + k * c_lib)
    return float(x[diff[0]]) if diff.size else None


@pytest.mark.parametrize("law", ["paper", "kanayama"])
def test_the_laws_are_wmr_controllers_laws(law):
    """PaperLaw / KanayamaLaw of N runs against make_law's scalar law of each run: exact (the
    C library's arctan): bit for bit. NumPy's arctan may differ from the C library's in the
    last bit (<= 2.2e-16, |atan| < pi/2), times rho (2/pi) <= 1.02, which may move the rounding
    of the sum by one ulp more: v_c (|v_c| < 4, ulp 4.4e-16) within 4 eps, w_c (|w_c| < 8)
    within 8 eps (Kanayama's law has no arctan: bit for bit). At an x where NumPy's arctan
    changes v_c, exact is the C library's."""
    runs = _trajectory_runs(law)
    n = len(runs)
    m = BatchMeasurement(n, dt=runs[0].control_dt, robots=ROBOTS, mode="trajectory")
    m.v_r[:] = [sc.reference.v for sc in runs]
    m.omega_r[:] = [sc.reference.omega for sc in runs]
    laws = [make_law(sc.tracking) for sc in runs]
    exact = BC.BATCH_LAWS[law](runs, m, exact=True)
    fast = BC.BATCH_LAWS[law](runs, m)
    k1 = runs[1].tracking.rho[0] * (2.0 / math.pi)
    k3 = runs[2].tracking.rho[2] * (2.0 / math.pi)
    odd_x = _atan_witness(runs[1].reference.v, k1)  # v_c of run 1 at th_e = 0
    odd_th = _atan_witness(runs[2].reference.omega, k3)  # w_c of run 2 at y_e = 0
    rng = np.random.default_rng(3)
    v_c, w_c, v_f, w_f = (np.empty(n) for _ in range(4))
    for j in range(20):
        m.x_e[:] = rng.normal(0.0, 1.0, n)
        m.y_e[:] = rng.normal(0.0, 1.0, n)
        m.theta_e[:] = rng.normal(0.0, 1.0, n)
        if j == 0 and law == "paper":
            m.theta_e[1] = m.y_e[2] = 0.0
            m.x_e[1] = odd_x if odd_x is not None else 0.5
            m.theta_e[2] = odd_th if odd_th is not None else 0.5
        exact(m, v_c, w_c)
        fast(m, v_f, w_f)
        for i in range(n):
            want = laws[i](m.x_e[i], m.y_e[i], m.theta_e[i], m.v_r[i], m.omega_r[i])
            assert (v_c[i], w_c[i]) == want, (j, i)
            assert abs(v_f[i] - want[0]) <= 4 * EPS and abs(w_f[i] - want[1]) <= 8 * EPS
            if law == "kanayama":  # no arctan: NumPy's cos and sin are the C library's
                assert (v_f[i], w_f[i]) == want
        if j == 0 and law == "paper":  # NumPy's arctan, by default
            assert odd_x is None or v_f[1] != v_c[1]
            assert odd_th is None or w_f[2] != w_c[2]


def test_velocity_reference_rates_are_the_run_s_constants_through_a_reset():
    """In velocity mode the recorded rates are the measurement's (per run) from reset on,
    and a reset restores them after compute has run."""
    runs = _velocity_runs("dob")
    batch = _run_pair(runs, _velocity_inputs(3, 3, seed=4), episodes=2)
    assert batch.arrays["v_ref_rate"].tolist() == [0.1, 0.2, 0.1 * 3]
    assert batch.arrays["omega_ref_rate"].tolist() == [-0.2, -0.4, -0.2 * 3]


def test_metadata_is_the_single_run_s():
    velocity = _velocity_runs("tde")
    traj = _trajectory_runs("kanayama", "eso")
    aware = [
        replace(
            sc, controller=replace(sc.controller, anti_windup="back-calculation", allocation=al)
        )
        for sc, al in zip(velocity[:2], ("per-wheel", "scale"), strict=True)
    ]
    for runs in (velocity, traj, aware):
        n = len(runs)
        m = BatchMeasurement(n, dt=runs[0].control_dt, robots=ROBOTS[:n], mode=runs[0].mode)
        batch = BC.PaperBatch(runs, ROBOTS[:n], m)
        for i, sc in enumerate(runs):
            assert batch.metadata(i) == PaperController(sc, ROBOTS[i]).metadata()
    assert batch.metadata(0)["allocation"] == "per-wheel"


def test_which_scenarios_have_a_vectorized_form():
    vel = presets.get("paper-velocity")
    circle = presets.get("paper-circle")

    def ctl(sc, **kw):  # a plug-in kind takes none of the paper's gains
        gains = sc.gains if kw.get("kind", "paper") == "paper" else None
        return replace(sc, controller=replace(sc.controller, **kw), gains=gains)

    torque = vel.actuator
    dc = replace(vel.actuator, kind="dc")
    assert BC.vectorizable(vel) and BC.vectorizable(circle)
    assert BC.vectorizable(replace(circle, tracking=replace(circle.tracking, law="kanayama")))
    for kind in ("none", "tde", "eso"):
        assert BC.vectorizable(replace(vel, observer=ObserverParams(kind=kind)))
    assert not BC.vectorizable(replace(vel, observer=ObserverParams(kind="mypkg.obs:Mine")))
    assert not BC.vectorizable(ctl(vel, kind="mypkg.ctl:Mine"))
    # a plug-in law: trajectory mode runs it (per run); velocity mode never calls it
    plug_law = replace(circle.tracking, law="mypkg.laws:Mine")
    assert not BC.vectorizable(replace(circle, tracking=plug_law))
    assert BC.vectorizable(replace(vel, tracking=plug_law))
    for aw in ("conditional", "back-calculation"):
        for al in ("scale", "per-wheel"):
            assert BC.vectorizable(
                ctl(replace(vel, actuator=torque), anti_windup=aw, allocation=al)
            )
            assert not BC.vectorizable(
                ctl(replace(vel, actuator=dc), anti_windup=aw, allocation=al)
            )
    assert BC.vectorizable(replace(vel, actuator=dc))  # "none" on a DC motor: eq. 22 as is


def test_a_constant_velocity_error_integrates_and_maps_to_the_wheels_in_closed_form():
    """No observer, e' held at c per run and channel: after k steps e = k dt c (trapezoid of
    a constant), tau = -(kp e + kd e') (eq. 22), and the wheels are (r/2) (tau_v +- tau_w / R)
    of each run's own robot; to 1e-12 (k = 50 sums of ~1e-3: rounding ~1e-15)."""
    runs = _velocity_runs("none")
    m = BatchMeasurement(3, dt=runs[0].control_dt, robots=ROBOTS, mode="velocity")
    batch = BC.PaperBatch(runs, ROBOTS, m)
    c_v, c_w = np.array([0.2, -0.3, 0.5]), np.array([-0.1, 0.4, 0.25])
    m.v_ref[:] = 1.0
    m.omega_ref[:] = 0.5
    m.v[:] = 1.0 + c_v
    m.omega[:] = 0.5 + c_w
    batch.reset(m)
    k = 50
    for _ in range(k + 1):
        tau_r, tau_l = batch.compute(m)
    dt = runs[0].control_dt
    kp = np.array([sc.gains.kp for sc in runs]).T
    kd = np.array([sc.gains.kd for sc in runs]).T
    e_v, e_w = k * dt * c_v, k * dt * c_w
    np.testing.assert_allclose(batch.arrays["e_v"], e_v, rtol=0, atol=1e-12)
    np.testing.assert_allclose(batch.arrays["e_w"], e_w, rtol=0, atol=1e-12)
    tau_v = -(kp[0] * e_v + kd[0] * c_v)
    tau_w = -(kp[1] * e_w + kd[1] * c_w)
    r = np.array([rb.r for rb in ROBOTS])
    big_r = np.array([rb.R for rb in ROBOTS])
    np.testing.assert_allclose(tau_r, 0.5 * r * (tau_v + tau_w / big_r), rtol=0, atol=1e-12)
    np.testing.assert_allclose(tau_l, 0.5 * r * (tau_v - tau_w / big_r), rtol=0, atol=1e-12)
    assert not batch.arrays["delta_hat_v"].any() and not batch.arrays["delta_hat_w"].any()

"""Sensors as real robots have them (issue 16, item 3): ``[sensors]`` and ``[actuator] delay``.

An actuator delay of k steps applies the command of step n - k at step n on both plants (on
MuJoCo through its native delay buffers, checked against the force MuJoCo applied and
against the loop's own ring buffer bit for bit); a measurement delay shows the controller the
state of n - k; encoder speeds take only the quantized values and average to the true speed
within one count per run; the gyro's bias and noise have the stated densities; dead reckoning
with ideal encoders is the true pose to round-off, with quantized ones it drifts; the TDE's
sensitivity to one step of delay is predicted in closed form and measured; bad input is one
line, exit 2, nothing written; with everything off the loop is today's (tests/test_golden.py).
"""

from __future__ import annotations

import hashlib
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import brentq

from wmr import batch, cli, loop, scenario
from wmr.actuators import ActuatorSpec
from wmr.analysis import stability
from wmr.api import Controller
from wmr.control.paper_controller import PaperController
from wmr.plants import make_plant, nominal_robot
from wmr.plants.ideal import IdealPlant
from wmr.plants.mujoco import MujocoPlant
from wmr.scenario import InitialState, Scenario, presets
from wmr.scenario.params import Gains, ObserverParams
from wmr.scenario.references import VelocityReference
from wmr.scenario.sensors import SensorSpec

DT = 1e-3
# 1 N m motors: the start's command (1.2 N m) is clipped
BASE = replace(
    presets.PRESETS["tuned-velocity"].with_duration(0.2), actuator=ActuatorSpec(torque_limit=1.0)
)
PLANTS = ("ideal", "mujoco")


class Recorder(Controller):
    """Fixed torques; keeps what it was shown every step."""

    name = "recorder"

    def __init__(self, tau=(0.0, 0.0)):
        self.tau = tau
        self.seen = []

    def compute(self, m):
        self.seen.append(
            (m.v, m.omega, m.x, m.y, m.theta, m.wheel_speed_r, m.wheel_speed_l, m.tau_r_applied)
        )
        return self.tau


def _coasting(duration=2.0, v0=0.4, w0=0.3, **sensors) -> Scenario:
    """The robot rolling at constant (v, omega) on the ideal plant: no torque, no disturbance."""
    return replace(
        BASE,
        duration=duration,
        disturbances=(),
        initial=InitialState(v=v0, omega=w0),
        sensors=SensorSpec(**sensors),
    )


# --- actuator delay ---------------------------------------------------------------------------


@pytest.mark.parametrize("plant", PLANTS)
@pytest.mark.parametrize("k", [0, 1, 3])
def test_actuator_delay_applies_the_command_of_n_minus_k(plant, k):
    """The torque applied over step n is the clipped command of step n - k (zero before), as
    recorded and, on MuJoCo, as MuJoCo's actuator applied it (``actuator_force`` after each
    step, read through the plant's frame callback): exactly, both are copies of one float."""
    sc = replace(BASE, actuator=replace(BASE.actuator, delay=k * DT))
    p = make_plant(plant, sc)
    forces = []
    if plant == "mujoco":
        assert p.input_delay == k  # the native buffers, not the loop's ring
        act = p._act_r
        p.frame_callback = lambda pl: forces.append(float(pl.data.actuator_force[act]))
    tr = loop.run(sc, p)
    lim = sc.actuator.torque_limit
    want = np.concatenate([np.zeros(k), np.clip(tr["tau_r"], -lim, lim)[: len(tr) - k]])
    assert np.array_equal(tr["tau_r_applied"], want)
    assert tr["tau_r_applied"][0] == (0.0 if k else 1.0)  # the start's 1.2 N m, clipped
    if plant == "mujoco":
        # forces[0] is after reset; forces[n + 1] after step n: what step n applied
        assert np.array_equal(np.array(forces[1:]), want[:-1])


def test_mujoco_native_delay_equals_the_loops_ring_buffer_bit_for_bit():
    """A MuJoCo plant compiled without delay buffers (the loop then delays the input, as on
    the ideal plant) runs the same trace as one with MuJoCo's buffers, bit for bit."""
    from wmr.plants.scene import scene_for

    sc = replace(BASE, actuator=replace(BASE.actuator, delay=2 * DT))
    native = make_plant("mujoco", sc)
    ring = MujocoPlant(
        scene_for(replace(sc, actuator=BASE.actuator)), DT, sc.disturbances, actuator=sc.actuator
    )
    assert (native.input_delay, ring.input_delay) == (2, 0)
    a, b = loop.run(sc, native), loop.run(sc, ring.built_for(sc))
    assert a.equal(b)
    assert not a.equal(loop.run(BASE, "mujoco"))  # and the delay changed the run


def test_a_model_with_a_foreign_delay_buffer_is_refused():
    from wmr.errors import ConfigError
    from wmr.plants.scene import scene_for

    m = scene_for(replace(BASE, actuator=replace(BASE.actuator, delay=2 * DT)))
    with pytest.raises(ConfigError, match=r"^actuator\.delay: the model's wheel actuators"):
        MujocoPlant(m, DT, actuator=replace(BASE.actuator, delay=DT))


# --- measurement delay ------------------------------------------------------------------------


@pytest.mark.parametrize("plant", PLANTS)
def test_measurement_delay_shows_the_state_of_n_minus_k(plant):
    """With ``sensors.delay`` = 3 steps the controller's v, omega and pose at step n are the
    plant's at n - 3 (at step 0 before that): the same floats."""
    k = 3
    sc = replace(BASE, sensors=SensorSpec(delay=k * DT))
    rec = Recorder((0.3, 0.1))
    tr = loop.run(sc, plant, rec)
    seen = np.array(rec.seen)
    idx = np.maximum(np.arange(len(tr)) - k, 0)
    for col, name in enumerate(("v", "omega", "x", "y", "theta")):
        assert np.array_equal(seen[:, col], tr[name][idx]), name
    assert np.array_equal(tr["v_meas"], seen[:, 0])  # and the trace records what was seen
    assert not np.array_equal(seen[:, 0], tr["v"])


# --- encoders ---------------------------------------------------------------------------------


@pytest.mark.parametrize("plant", PLANTS)
def test_encoder_speeds_take_only_the_quantized_values(plant):
    cpr = 512
    sc = replace(_coasting(0.5, counts_per_rev=cpr, velocity="encoders"), duration=0.5)
    rec = Recorder((0.05, 0.02))
    loop.run(sc, plant, rec)
    unit = 2.0 * math.pi / (cpr * DT)
    for w in np.array(rec.seen)[:, 5:7].T:
        c = np.round(w / unit)
        assert np.array_equal(w, c * unit)  # exactly a whole number of counts per period
        assert len(np.unique(c)) >= 2


def test_encoder_speed_averages_to_the_true_speed_within_one_count_per_run():
    """At constant speed the count differences telescope: their mean over N steps is the
    count change over the run, which is the true angle change to less than one count, so
    ``|mean - w| < 2 pi / (cpr N dt)``; and v from the encoders is r (w_r + w_l) / 2."""
    cpr, n = 1000, 3000
    sc = _coasting(n * DT, counts_per_rev=cpr, velocity="encoders", omega="encoders")
    rec = Recorder()
    tr = loop.run(sc, "ideal", rec)
    seen = np.array(rec.seen)[1:]  # steps 1..N
    robot = nominal_robot()
    true = ((0.4 + 0.3 * robot.R) / robot.r, (0.4 - 0.3 * robot.R) / robot.r)
    assert np.all(tr["v"] == 0.4)  # coasting: the plant's speed is exact
    bound = 2.0 * math.pi / (cpr * n * DT)
    for col, w in zip((5, 6), true, strict=True):
        err = abs(seen[:, col].mean() - w)
        assert err < bound
    assert np.allclose(seen[:, 0], 0.5 * robot.r * (seen[:, 5] + seen[:, 6]), rtol=0, atol=1e-15)


# --- gyro -------------------------------------------------------------------------------------


def test_gyro_bias_and_white_noise_have_the_stated_densities():
    """``g - omega = b + n``, n ~ N(0, S^2 / dt): over N = 20000 samples the mean is b within
    5 standard errors (S / sqrt(dt N) = 1.1e-3 rad/s; |z| > 5 has p = 6e-7), and the sample
    variance over S^2 / dt is 1 within 5 sqrt(2 / (N - 1)) (chi-square(N - 1) / (N - 1) has
    that standard deviation, and is normal to ~1e-2 here). A density taken as the sample's
    std (a factor sqrt(dt) = 0.03 off) fails both by orders of magnitude."""
    n, b, s = 20000, 0.02, 0.005
    tr = loop.run(_coasting(n * DT, omega="gyro", gyro_bias=b, gyro_noise=s, seed=7), "ideal")
    e = tr["omega_meas"] - tr["omega"]
    sigma = s / math.sqrt(DT)
    assert abs(e.mean() - b) < 5.0 * sigma / math.sqrt(len(e))
    assert abs(e.var(ddof=1) / sigma**2 - 1.0) < 5.0 * math.sqrt(2.0 / (len(e) - 1))


def test_gyro_bias_walk_has_the_stated_density():
    """Without white noise the step differences of ``g - omega`` are the walk's increments,
    N(0, q^2 dt): their sample variance over q^2 dt is 1 within 5 sqrt(2 / (N - 2)) (chi-
    square, as above), their mean 0 within 5 standard errors; the bias starts at b."""
    n, b, q = 20000, -0.01, 0.02
    tr = loop.run(_coasting(n * DT, omega="gyro", gyro_bias=b, gyro_bias_walk=q), "ideal")
    e = tr["omega_meas"] - tr["omega"]
    assert e[0] == pytest.approx(b, abs=1e-15)  # (omega + b) - omega: one rounding
    d = np.diff(e)
    sd = q * math.sqrt(DT)
    assert abs(d.mean()) < 5.0 * sd / math.sqrt(len(d))
    assert abs(d.var(ddof=1) / sd**2 - 1.0) < 5.0 * math.sqrt(2.0 / (len(d) - 1))


def test_the_gyro_is_seeded():
    sc = _coasting(0.1, omega="gyro", gyro_noise=0.01, seed=3)
    a, b = loop.run(sc, "ideal"), loop.run(sc, "ideal")
    assert a.equal(b)
    c = loop.run(replace(sc, sensors=replace(sc.sensors, seed=4)), "ideal")
    assert not np.array_equal(a["omega_meas"], c["omega_meas"])


# --- dead reckoning ---------------------------------------------------------------------------


@pytest.mark.parametrize("w0", [0.0, 0.3])
def test_dead_reckoning_with_ideal_encoders_is_the_true_pose_to_round_off(w0):
    """On the ideal plant (rolling without slip) odometry from ideal encoders re-integrates the
    plant's own arcs: equal to round-off, 1e-12 m and rad over 2 s at 0.4 m/s (measured at
    most 1e-13: ~eps of the pose per step over 2000 steps)."""
    tr = loop.run(_coasting(2.0, w0=w0, pose="odometry"), "ideal")
    for a, b in (("x", "x_meas"), ("y", "y_meas"), ("theta", "theta_meas")):
        assert np.max(np.abs(tr[a] - tr[b])) < 1e-12


def test_dead_reckoning_drifts_with_quantization():
    """With 200 counts per turn the heading error stays below one count's r q / (2 R) (the
    counts telescope), while the position error grows with the distance travelled."""
    cpr = 200
    tr = loop.run(_coasting(4.0, pose="odometry", counts_per_rev=cpr), "ideal")
    robot = nominal_robot()
    q = 2.0 * math.pi / cpr
    dth = np.abs(tr["theta_meas"] - tr["theta"])
    assert np.max(dth) < robot.r * q / robot.R
    pos = np.hypot(tr["x_meas"] - tr["x"], tr["y_meas"] - tr["y"])
    assert np.max(pos) > 1e-4  # eight orders above the ideal encoders' round-off


def test_odometry_on_mujoco_meets_slip():
    """On MuJoCo the encoders turn with the wheels (qpos), slip included: the odometry pose
    parts from the motion capture, and a trajectory run with it tracks the wrong pose."""
    sc = replace(presets.PRESETS["tuned-circle"].with_duration(2.0))
    truth = loop.run(sc, "mujoco")
    odo = loop.run(replace(sc, sensors=SensorSpec(pose="odometry")), "mujoco")
    assert np.max(np.abs(odo["x_meas"] - odo["x"])) > 1e-3
    assert not np.array_equal(truth["x_e"], odo["x_e"])


# --- the TDE and one step of delay ------------------------------------------------------------


@pytest.mark.parametrize("a", [0.5, 0.77, 1.0, 1.2])
def test_tde_with_one_step_of_delay_is_the_closed_form(a):
    """The TDE alone (kp = kd = 0) on a plant of inertia m / a: without delay its pole is
    ``1 - a`` (stable for 0 < a < 2), with one step of actuator delay the roots of ``z^2 - z
    + a`` (``delta_hat_k = tau_{k-1} - a (tau_{k-2} - d)``): modulus sqrt(a) once complex, so
    stable only for a < 1: the matched estimator (a = 1) is marginal, at 1 / (6 dt). The
    other eigenvalues are e' (open loop: 1) and zeros. Tolerance: simple roots, 1e-12."""
    m = 9.0

    def eig(k):
        ev = np.linalg.eigvals(stability.state_matrix(0.0, 0.0, m, m / a, DT, "tde", delay_steps=k))
        return ev[np.argsort(-np.abs(ev - 0.0))]

    ev0 = np.linalg.eigvals(stability.state_matrix(0.0, 0.0, m, m / a, DT, "tde"))
    assert np.min(np.abs(ev0 - (1.0 - a))) < 1e-12
    ev1 = eig(1)
    for root in np.roots([1.0, -1.0, a]):
        assert np.min(np.abs(ev1 - root)) < 1e-12
    pair = np.roots([1.0, -1.0, a])
    if a > 0.25:  # complex: |z|^2 = a
        assert np.allclose(np.abs(pair), math.sqrt(a), rtol=1e-12)


TRUE = replace(nominal_robot(), m_v=1.3 * nominal_robot().m_v)  # a = 1 / 1.3: delay tolerated
ROBOT = nominal_robot()
N, M = 3000, 1500


def _rho(kd, delay_steps=1):
    phi = stability.state_matrix(0.0, kd, ROBOT.m_v, TRUE.m_v, DT, "tde", delay_steps=delay_steps)
    return stability.spectral_radius(phi), phi


def _hankel_rate(de, n0, n1):
    """The growth per step of a sequence dominated by one complex pair ``rho e^(+-i t)``:
    ``e_n e_(n+2) - e_(n+1)^2 = -A^2 rho^(2n+2) sin^2 t`` exactly for ``e_n = A rho^n cos(n t +
    p)``, so its ratio between two steps is ``rho^(2 (n1 - n0))`` whatever the phase."""
    h0 = de[n0] * de[n0 + 2] - de[n0 + 1] ** 2
    h1 = de[n1] * de[n1 + 2] - de[n1 + 1] ** 2
    return (h1 / h0) ** (1.0 / (2 * (n1 - n0)))


def test_tde_one_step_delay_bound_is_predicted_and_measured():
    """The derivative-only loop (kp = 0) with the TDE on a plant 1.3x heavier than the
    controller's model: without delay kd up to ~2 m / dt is stable; one step of actuator
    delay brings the TDE's oscillatory pair (near ``z^2 - z + a``, 1 / (6 dt)) to the unit
    circle at a kd ~10x lower. At kd 0.1 % below / above that predicted bound the simulated
    loop (the ideal plant, actuator.delay = one step, no limit, TDE fed its own commands)
    decays / grows at the predicted rate per step: 1e-9 relative (the pair dominates: the
    next mode's share at step M is asserted below 1e-10; rounding adds ~eps per step to the
    Hankel determinant's logarithm, over 1500 steps ~1e-13 in the rate)."""
    grid = np.linspace(0.01, 1.0, 100) * TRUE.m_v / DT
    above = [_rho(k)[0] > 1.0 for k in grid]
    i = above.index(True)
    assert i > 0
    kd_star = brentq(lambda k: _rho(k)[0] - 1.0, grid[i - 1], grid[i], xtol=1e-9)
    assert _rho(10.0 * kd_star, delay_steps=0)[0] < 1.0  # without the delay: stable there
    actuator = ActuatorSpec(torque_limit=math.inf, delay=DT)
    for factor, decays in ((1.0 - 1e-3, True), (1.0 + 1e-3, False)):
        kd = kd_star * factor
        rho, phi = _rho(kd)
        lam = np.sort(np.abs(np.linalg.eigvals(phi)))
        assert lam[-1] == pytest.approx(lam[-2], rel=1e-12)  # a complex pair
        assert (lam[-3] / lam[-1]) ** M < 1e-10
        sc = Scenario(
            name="tde-delay",
            mode="velocity",
            duration=N * DT,
            reference=VelocityReference(v=0.0, omega=0.0),
            gains=Gains(kp=(0.0, 5.76), kd=(kd, 4.2)),
            observer=ObserverParams(kind="tde"),
            initial=InitialState(v=0.01, omega=0.01),
            actuator=actuator,
        )
        plant = IdealPlant(TRUE, DT, actuator=actuator).built_for(sc)
        de = loop.run(sc, plant, PaperController(sc, ROBOT))["de_v"]
        assert _hankel_rate(de, M, N - 3) == pytest.approx(rho, rel=1e-9)
        assert (rho < 1.0) is decays
        assert stability.predict(sc, ROBOT, TRUE).spectral_radius[0] == rho
        # and the prediction without the delay is wrong: it calls the loop stable
        assert _rho(kd, delay_steps=0)[0] < 1.0


# --- scenario files, sweeps, batches ----------------------------------------------------------


def test_sensors_table_round_trips_and_is_sweepable():
    from wmr.sweep.keys import full_dict

    s = SensorSpec(
        velocity="encoders",
        omega="gyro",
        pose="odometry+gyro",
        counts_per_rev=4096,
        gyro_bias=0.01,
        gyro_bias_walk=1e-3,
        gyro_noise=2e-3,
        delay=0.002,
        seed=5,
    )
    sc = replace(BASE, sensors=s, actuator=replace(BASE.actuator, delay=0.003))
    assert scenario.from_dict(scenario.to_dict(sc)) == sc
    text = scenario.dumps(sc)
    assert "[sensors]" in text and "delay = 0.003" in text
    assert "[sensors]" not in scenario.dumps(BASE) and "delay" not in scenario.dumps(BASE)
    keys = full_dict(BASE)
    assert set(keys["sensors"]) == {f for f in SensorSpec.__dataclass_fields__}
    assert keys["actuator"]["delay"] == 0.0


def test_a_batch_with_sensors_runs_per_run_and_equals_the_single_runs():
    scs = [replace(BASE, name=f"s{i}", sensors=SensorSpec(delay=i * DT + DT)) for i in range(2)]
    scs += [replace(BASE, name="act", actuator=replace(BASE.actuator, delay=DT))]
    for group in batch.group(scs, "ideal"):
        res = batch.run([scs[i] for i in group], "ideal", keep_traces="all")
        # sensors run per run; an actuator delay alone is the compiled loop's
        # (tests/test_kernel_delay.py)
        sensing = scs[group[0]].sensors.active
        assert res.engine == ("per-run" if sensing else "vectorized")
        for j, i in enumerate(group):
            assert res.traces[j].equal(loop.run(scs[i], "ideal"))


# --- bad input --------------------------------------------------------------------------------


def _tree(root: Path) -> dict:
    return {
        str(p.relative_to(root)): None if p.is_dir() else hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(root.rglob("*"))
    }


@pytest.mark.parametrize(
    "table, line, message",
    [
        ("actuator", "delay = -0.001", "actuator.delay: must be >= 0, got -0.001"),
        ("actuator", "delay = nan", "actuator.delay: must be finite, got nan"),
        ("actuator", "delay = inf", "actuator.delay: must be finite, got inf"),
        (
            "actuator",
            "delay = 0.0015",
            "actuator.delay: 0.0015 s is not a whole number of control steps "
            "(control_dt = 0.001 s); use a multiple of it",
        ),
        ("sensors", "delay = -1.0", "sensors.delay: must be >= 0, got -1.0"),
        ("sensors", "delay = nan", "sensors.delay: must be finite, got nan"),
        (
            "sensors",
            "counts_per_rev = 0",
            "sensors.counts_per_rev: expected an integer >= 1 (leave it out for ideal "
            "encoders), got 0",
        ),
        ("sensors", "gyro_noise = -1e-3", "sensors.gyro_noise: must be >= 0, got -0.001"),
        (
            "sensors",
            "pose = 'gps'",
            "sensors.pose: 'gps' is not one of 'truth', 'odometry', 'odometry+gyro'",
        ),
        ("sensors", "lidar = 1", "sensors.lidar: unknown key; valid keys: velocity, omega"),
    ],
)
def test_bad_input_is_one_line_exit_2_nothing_written(tmp_path, capsys, table, line, message):
    text = scenario.dumps(BASE)
    if f"[{table}]" not in text:
        text += f"\n[{table}]\n"
    text = text.replace(f"[{table}]\n", f"[{table}]\n{line}\n")
    f = tmp_path / "bad.toml"
    f.write_text(text)
    before = _tree(tmp_path)
    rc = cli.main(["run", str(f), "--out", str(tmp_path / "out"), "--no-figures"])
    err = capsys.readouterr().err
    assert rc == 2
    assert err.count("\n") == 1 and err.startswith(f"wmr: error: {message}"), err
    assert _tree(tmp_path) == before

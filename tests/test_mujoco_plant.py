"""The MuJoCo plant driven by the same loop as the ideal plant (issue: contact-physics plant)."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from wmr import loop
from wmr.analysis import metrics
from wmr.errors import ConfigError
from wmr.model import NAMES
from wmr.plants import make_plant, nominal_robot
from wmr.plants.mujoco import MujocoPlant
from wmr.scenario import MujocoOptions, presets
from wmr.scenario.disturbances import Constant
from wmr.scenario.params import ObserverParams


@pytest.fixture(scope="module")
def paper_velocity_pair():
    sc = presets.get("paper-velocity").with_duration(20.0)
    return sc, loop.run(sc, "mujoco"), loop.run(sc, "ideal")


def test_same_trace_keys_and_metrics_as_ideal(paper_velocity_pair):
    sc, tm, ti = paper_velocity_pair
    assert set(ti.names) <= set(tm.names)
    extra = set(tm.names) - set(ti.names)
    assert {"wheel_speed_r", "wheel_speed_l", "slip_v", "slip_w", "v_enc", "v_body"} <= extra
    assert set(metrics.compute(ti)) <= set(metrics.compute(tm))
    assert tm.meta["mujoco_warnings"] == {}


def test_ideal_plant_parameters_come_from_the_compiled_model():
    """One source of truth: the paper robot's reduced inertias, read from the MJCF."""
    robot = nominal_robot()
    # 1e-9 relative: the mass budget is solved in closed form, only float rounding remains.
    assert robot.m_v == pytest.approx(9.0, rel=1e-9)
    assert robot.m_w == pytest.approx(5.0, rel=1e-9)
    assert (robot.r, 2 * robot.R, robot.d) == pytest.approx((0.052, 0.306, 0.0), abs=1e-12)
    plant = make_plant("mujoco", presets.get("paper-velocity"))
    assert plant.robot == robot


def test_paper_velocity_agrees_with_ideal_plant(paper_velocity_pair):
    """v(t), omega(t) of the two plants over 20 s of the paper's lightly damped loop.

    The plants differ by contact compliance: the tyres creep (regularized friction) by up to
    ~2e-3 m/s between wheel surface and ground (slip_v) and laterally by ~4e-3 m/s while
    turning at v omega = 2 m/s^2. The paper's loop has damping ratio 0.05, so these small
    differences in the effective force accumulate in the phase of a slowly decaying 1.9 m/s
    oscillation: we measured max |dv| = 2.1e-3 m/s and max |domega| = 8.9e-5 rad/s. The
    tolerances (5e-3 m/s = 0.26 % of the initial 1.9 m/s error; 3e-4 rad/s) leave a factor
    2.4-3.4 for platform differences.
    """
    _, tm, ti = paper_velocity_pair
    assert np.max(np.abs(tm["v"] - ti["v"])) < 5e-3
    assert np.max(np.abs(tm["omega"] - ti["omega"])) < 3e-4
    # creep is small but real: a rigid-wheel plant would show exactly zero
    assert 1e-6 < np.max(np.abs(tm["slip_v"])) < 5e-3


def test_tuned_velocity_agrees_with_ideal_plant():
    """The well-damped tuned loop: the plants agree to the contact-creep level.

    The commanded torque stays within the motor limit (no clipping separates the plants) and
    the loop is well damped, so differences do not accumulate. During the initial
    acceleration (1.2 N m per wheel, ~23 N of traction) the tyres creep by up to 3e-2 m/s
    at their surface, and v differs by at most 9.4e-4 m/s (measured); once the transient is
    over (t > 3 s) by 5.9e-5 m/s, and omega by 5.7e-6 rad/s. Tolerances: 3e-3 m/s overall,
    3e-4 m/s and 2e-4 rad/s after the transient (factor ~3-35 margin: the omega bound is the
    tyres' yaw creep level, 1.7e-4 rad/s, models/README.md).
    """
    sc = presets.get("tuned-velocity").with_duration(15.0)
    tm, ti = loop.run(sc, "mujoco"), loop.run(sc, "ideal")
    plant = make_plant("mujoco", sc)
    (lo, hi), _ = plant.torque_limits
    assert np.max(np.abs(ti["tau_r"])) < hi, "tuned preset must stay within the motor limit"
    assert np.max(np.abs(tm["v"] - ti["v"])) < 3e-3
    late = tm["t"] > 3.0
    assert np.max(np.abs(tm["v"][late] - ti["v"][late])) < 3e-4
    assert np.max(np.abs(tm["omega"][late] - ti["omega"][late])) < 2e-4
    # Tight: after the transient the tyres' yaw creep at the steady 1 rad/s turn is what is
    # left (measured 5.7e-6 rad/s); 3e-5.
    assert np.max(np.abs(tm["omega"][late] - ti["omega"][late])) < 3e-5


def test_multi_lap_circle_keeps_tracking():
    """60 s = 9.5 laps of the tuned circle on contact physics: final position error < 5 cm,
    theta_e wrapped to (-pi, pi] throughout while theta_r grows by ~60 rad; and the law sees
    only the wrapped heading error: a start two full turns off gives the same motion."""
    sc = presets.get("tuned-circle")
    assert sc.duration == 60.0
    tr = loop.run(sc, "mujoco")
    m = metrics.compute(tr)
    assert m["final_pos_error"] < 0.05  # the bound
    # Tight: after 9.5 laps the error is the tyres' lateral creep in the 1 rad/s turn
    # (~mm; measured 6.7e-4 m); 5e-3 m.
    assert m["final_pos_error"] < 5e-3
    th_e = tr["theta_e"]
    assert np.all(th_e > -math.pi) and np.all(th_e <= math.pi)
    assert tr["theta_r"][-1] - tr["theta_r"][0] > 2 * math.pi * 9
    assert tr.meta["mujoco_warnings"] == {}

    # MuJoCo's theta is continuous and th_e stays small here, so the check above cannot catch
    # an unwrapped error; this one can: th_e(0) = 0.5 + 4 pi is the same start pose (heading
    # differs by two full turns), so with the error wrapped the run is the same, theta offset
    # by -4 pi; unwrapped, the law would act on a 13.07 rad heading error and the runs part.
    short = sc.with_duration(5.0)
    pe = short.initial.pose_error
    shifted = replace(
        short, initial=replace(short.initial, pose_error=(pe[0], pe[1], pe[2] + 4 * math.pi))
    )
    a, b = loop.run(short, "mujoco"), loop.run(shifted, "mujoco")
    # Not bit-identical: the initial quaternion of a -13.07 rad heading rounds differently
    # from that of -0.5 rad (~eps * 13 = 3e-15 rad); the stable loop carries it over 5 s
    # (measured 8.1e-14 in theta_e, 8.0e-14 in theta, <= 8.2e-14 in x, y, v, omega); 1e-12.
    np.testing.assert_allclose(b["theta_e"], a["theta_e"], rtol=0, atol=1e-12)
    np.testing.assert_allclose(b["theta"], a["theta"] - 4 * math.pi, rtol=0, atol=1e-12)
    for k in ("x", "y", "v", "omega"):
        np.testing.assert_allclose(b[k], a[k], rtol=0, atol=1e-12, err_msg=k)


def test_reruns_are_bit_identical():
    sc = presets.get("paper-circle").with_duration(2.0)
    assert loop.run(sc, "mujoco").equal(loop.run(sc, "mujoco"))


def test_encoder_odometry_matches_body_sensors_without_slip():
    """Rolling without slip, odometry v = r (w_r + w_l)/2 equals the velocimeter to the creep
    level (~1e-3 of v here); the encoder-driven loop tracks the same reference."""
    sc = replace(
        presets.get("tuned-velocity").with_duration(8.0),
        mujoco=MujocoOptions(velocity_source="encoders"),
    )
    tr = loop.run(sc, "mujoco")
    assert tr.meta["velocity_source"] == "encoders"
    np.testing.assert_array_equal(tr["v"], tr["v_enc"])
    late = tr["t"] > 6.0
    assert np.max(np.abs(tr["v_enc"][late] - tr["v_body"][late])) < 2e-3
    # Tight: in the steady 2 m/s, 1 rad/s turn the longitudinal creep is what separates them
    # (measured 1.8e-4 m/s); 5e-4.
    assert np.max(np.abs(tr["v_enc"][late] - tr["v_body"][late])) < 5e-4
    assert np.max(np.abs(tr["de_v"][late])) < 0.05


def _coasting(channel, amplitude, v0, omega0):
    """A constant disturbance with no observer and no torque authority (kp = kd = 0: tau = 0),
    0.5 s from (v0, omega0), reference zero."""
    from wmr.scenario.params import Gains

    sc = replace(
        presets.get("tuned-velocity").with_duration(0.5),
        gains=Gains(kp=(0.0, 0.0), kd=(0.0, 0.0)),
        observer=ObserverParams(kind="none"),
        disturbances=(Constant(channel=channel, amplitude=amplitude),),
        initial=replace(presets.get("tuned-velocity").initial, v=v0, omega=omega0),
    )
    return replace(sc, reference=replace(sc.reference, v=0.0, omega=0.0))


def test_constant_disturbance_decelerates_the_robot():
    """Sign check through the loop: d_v > 0 brakes (m_v v' = tau_v - d_v). With no observer
    and no torque authority (kp = kd = 0) the robot decelerates at d_v / m_v."""
    tr = loop.run(_coasting("v", 4.5, 1.0, 0.0), "mujoco")
    slope = np.polyfit(tr["t"][100:], tr["v"][100:], 1)[0]
    # 2 %: the wheels' rolling contact adds a little compliance
    assert slope == pytest.approx(-4.5 / 9.0, rel=0.02)
    # Tight: the wrench is the exact step mean of d_v and acts on the chassis (no rolling
    # radius in the path); tyre creep and chassis pitch remain (measured 4.8e-6); 1e-4.
    assert slope == pytest.approx(-4.5 / 9.0, rel=1e-4)


@pytest.mark.parametrize("plant", ["ideal", "mujoco"])
def test_constant_yaw_disturbance_decelerates_the_turn(plant):
    """The same sign check on the omega channel: d_w > 0 slows a left turn,
    m_w omega' = tau_w - d_w with tau_w = 0, so omega' = -d_w / m_w = -0.3 rad/s^2."""
    tr = loop.run(_coasting("omega", 1.5, 0.0, 1.0), plant)
    assert tr["omega"][-1] < 1.0 - 0.1  # it decelerates (sign): 0.5 s at 0.3 rad/s^2
    slope = np.polyfit(tr["t"][100:], tr["omega"][100:], 1)[0]
    # Ideal plant: exact integration, polyfit rounding only (measured 1.1e-13). MuJoCo: a
    # torque on the chassis, tyre yaw creep only (measured 2.0e-7). 1e-5 for both.
    assert slope == pytest.approx(-1.5 / 5.0, rel=1e-5)


def test_substeps_must_be_an_integer():
    sc = presets.get("paper-velocity")
    with pytest.raises(ConfigError, match="mujoco.timestep"):
        replace(sc, mujoco=MujocoOptions(timestep=0.0003))
    plant = MujocoPlant.from_scenario(replace(sc, mujoco=MujocoOptions(timestep=0.0005)))
    assert plant.substeps == 2
    with pytest.raises(ConfigError, match="velocity_source"):
        MujocoOptions(velocity_source="lidar")


def test_payload_event_keeps_the_state_and_adds_inertia():
    """A payload set down mid-run changes the chassis mass only: the pose stays continuous
    (mj_setConst resets qpos; the plant must restore it) and both plants see the same
    heavier robot (a ramp reference: the DOB settles at (m_v + payload) a)."""
    from wmr.scenario import PayloadEvent
    from wmr.scenario.references import VelocityReference

    sc = replace(
        presets.get("tuned-velocity").with_duration(10.0),
        reference=VelocityReference(v=1.0, omega=0.5, v_rate=0.25),
        initial=replace(presets.get("tuned-velocity").initial, v=1.0, omega=0.5),
        disturbances=(),
        events=(PayloadEvent(time=2.0, mass=3.0),),
    )
    tm, ti = loop.run(sc, "mujoco"), loop.run(sc, "ideal")
    # continuity: no sample-to-sample move longer than the local v dt plus 10 % (v changes by
    # 2.5e-4 m/s per step; a teleport would be metres)
    step = np.hypot(np.diff(tm["x"]), np.diff(tm["y"]))
    assert np.all(step < 1.1 * np.abs(tm["v"][1:]) * sc.control_dt)
    late = tm["t"] > 8.0
    # (m_v + 3 kg) * 0.25 m/s^2 = 3 N; 2 %: the DOB's residual lag on a ramp, A w / gamma ~ 0
    for tr in (tm, ti):
        assert np.mean(tr["delta_hat_v"][late]) == pytest.approx(12.0 * 0.25, rel=0.02)
    assert np.max(np.abs(tm["v"] - ti["v"])) < 3e-3  # the agreement of the unloaded robot
    # Tight: a gentle ramp (no torque step as in tuned-velocity's start): the plants differ by
    # the creep of ~3 N of traction (measured 1.4e-5 m/s); 1e-4.
    assert np.max(np.abs(tm["v"] - ti["v"])) < 1e-4


def test_payload_removal_beyond_the_chassis_mass_is_rejected():
    from wmr.scenario import PayloadEvent

    sc = replace(presets.get("tuned-velocity"), events=(PayloadEvent(time=1.0, mass=-8.5),))
    with pytest.raises(ConfigError, match="^event.mass: .*chassis"):
        make_plant("mujoco", sc)


def test_first_step_after_reset_carries_the_disturbance():
    """The wrench is written after the forward pass: at t = 0 the paper's d_w(0) = 0.15 N m
    (cosine) acts from the first physics step (torque -d_w about z, step mean within
    0.15 (1 - cos(10 * 2 pi * 0.001 / 2)) ~ 1e-4)."""
    sc = presets.get("paper-velocity")
    plant = make_plant("mujoco", sc)
    plant.reset((0.0, 0.0, 0.3), 0.1, 0.0)
    chassis = plant.model.body(NAMES.chassis).id  # public lookup by name
    assert plant.data.xfrc_applied[chassis][5] == pytest.approx(-0.15, abs=2e-4)
    assert plant.d_w == pytest.approx(0.15, abs=1e-12)

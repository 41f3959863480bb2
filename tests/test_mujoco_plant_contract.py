"""The MuJoCo plant's contract, checked against MuJoCo's own data and closed forms (fast).

Most checks use a free-flight rig: the composed scene with gravity off and every contact
disabled, so the only forces on the robot are the plant's own (the disturbance wrench, the
motors). At rest nothing accelerates; a state written into ``plant.data`` after a reset is
then kept exactly by the next physics step (qacc = 0: qvel unchanged, qpos moved by h qvel),
which puts the readings exactly where a test wants them (envelope edges, tilted poses).
"""

from __future__ import annotations

import copy
import math
from dataclasses import replace

import numpy as np
import pytest

from wmr import loop
from wmr import model as M
from wmr.actuators import ActuatorSpec
from wmr.api import Controller
from wmr.errors import ConfigError, DivergedError
from wmr.plants import make_plant
from wmr.plants.mujoco import MujocoPlant
from wmr.plants.mujoco_actuators import DCMOTOR_FIELDS
from wmr.scenario import MujocoOptions, PayloadEvent, presets
from wmr.scenario import disturbances as D

N = M.NAMES

# after wmr: importing wmr sets MUJOCO_GL=egl before MuJoCo reads it
import mujoco  # noqa: E402

SCENE = M.compile_scene()  # compiled once; each plant edits a deep copy of it
H = float(SCENE.opt.timestep)  # 1 ms
R_W, HALF_TRACK = 0.052, 0.153  # wheel radius and half track of the paper robot [m]


def scene(free: bool = True) -> mujoco.MjModel:
    m = copy.deepcopy(SCENE)
    if free:
        m.opt.gravity[:] = 0.0
        m.geom_contype[:] = 0
        m.geom_conaffinity[:] = 0
    return m


def free_plant(dt: float = H, **kw) -> MujocoPlant:
    return MujocoPlant(scene(), dt, **kw)


def ids(m):
    fj = m.joint(N.free_joint).id
    return {
        "qpos": int(m.jnt_qposadr[fj]),
        "dof": int(m.jnt_dofadr[fj]),
        "wr": int(m.jnt_dofadr[m.joint(N.wheel_right_joint).id]),
        "wl": int(m.jnt_dofadr[m.joint(N.wheel_left_joint).id]),
        "chassis": m.body(N.chassis).id,
        "root": m.body(N.root_body).id,
        "site": m.site(N.site_p).id,
        "act_r": m.actuator(N.actuator_right).id,
        "act_l": m.actuator(N.actuator_left).id,
    }


def quat(roll=0.0, pitch=0.0, yaw=0.0) -> np.ndarray:
    q = np.empty(4)
    mujoco.mju_euler2Quat(q, [roll, pitch, yaw], "xyz")
    return q


def place(plant, z=None, q=None, lin=None, ang=None, wheels=None):
    """Reset at rest, write the state into MuJoCo's data, take one zero-torque step (the
    readings are then of the written state, moved by h qvel). Returns the divergence cause or
    None."""
    plant.reset((0.0, 0.0, 0.0), 0.0, 0.0)
    d, i = plant.data, ids(plant.model)
    if z is not None:
        d.qpos[i["qpos"] + 2] = z
    if q is not None:
        d.qpos[i["qpos"] + 3 : i["qpos"] + 7] = q
    if lin is not None:
        d.qvel[i["dof"] : i["dof"] + 3] = lin
    if ang is not None:  # the free joint's angular velocity is in the body frame
        d.qvel[i["dof"] + 3 : i["dof"] + 6] = ang
    if wheels is not None:
        d.qvel[i["wr"]], d.qvel[i["wl"]] = wheels
    try:
        plant.step(0.0, 0.0)
    except DivergedError as exc:
        return exc.cause
    return None


def site_velocity(plant) -> np.ndarray:
    """(angular, linear) velocity of P in its own frame, by MuJoCo's mj_objectVelocity."""
    res = np.zeros(6)
    mujoco.mj_objectVelocity(
        plant.model, plant.data, mujoco.mjtObj.mjOBJ_SITE, ids(plant.model)["site"], res, 1
    )
    return res


# --- state read-back -----------------------------------------------------------------------------


@pytest.mark.parametrize("source", ["body", "encoders"])
def test_state_read_back_is_mujocos_own_state(source):
    """A tilted, spinning, drifting robot: x, y, z are P's position, theta its heading, v and
    omega P's forward and yaw rate in its own frame (velocity_source body) or the encoders'
    odometry, the wheel speeds the wheel joints' qvel; the recorded raw signals are the same
    readings and the derived ones their closed forms."""
    plant = free_plant(velocity_source=source)
    assert plant.velocity_source == source
    cause = place(
        plant,
        q=quat(0.35, -0.25, 2.5),
        lin=(0.7, -0.4, 0.2),
        ang=(0.3, -0.2, 1.3),
        wheels=(4.0, -2.5),
    )
    assert cause is None
    d, i = plant.data, ids(plant.model)
    xpos = d.site_xpos[i["site"]]
    # exact: the frame sensors are the site's position, computed by the same kinematics
    assert (plant.x, plant.y, plant.z) == tuple(xpos)
    rot = d.site_xmat[i["site"]].reshape(3, 3)
    # 1e-12 rad: atan2 of the quaternion sensor vs of the rotation matrix, rounding only
    # (measured 4.4e-16)
    assert plant.theta == pytest.approx(math.atan2(rot[1, 0], rot[0, 0]), abs=1e-12)
    wr, wl = float(d.qvel[i["wr"]]), float(d.qvel[i["wl"]])
    assert (wr, wl) == (4.0, -2.5)  # no torque, no damping at rest: kept exactly
    assert (plant.wheel_speed_r, plant.wheel_speed_l) == (wr, wl)
    w = site_velocity(plant)
    # 1e-12: the velocimeter and gyro vs mj_objectVelocity, the same transport (measured: equal)
    if source == "body":
        assert plant.v == pytest.approx(w[3], abs=1e-12)
        assert plant.omega == pytest.approx(w[2], abs=1e-12)
    else:  # odometry v = r (w_r + w_l) / 2, omega = r (w_r - w_l) / (2 R)
        assert plant.v == pytest.approx(R_W * (wr + wl) / 2, rel=1e-15)
        assert plant.omega == pytest.approx(R_W * (wr - wl) / (2 * HALF_TRACK), rel=1e-15)
    raw = ("wheel_speed_r", "wheel_speed_l", "v_body", "omega_body", "v_lat", "z")
    derived = ("v_enc", "omega_enc", "slip_v", "slip_w")
    assert plant.extra_signals == raw + derived
    arrays = {k: np.full(3, np.nan) for k in raw + derived}
    plant.bind(arrays)
    plant.record(1, 0.0, 0.0)
    got = {k: arrays[k][1] for k in raw}
    want = dict(zip(raw, (wr, wl, w[3], w[2], w[4], xpos[2]), strict=True))
    for k in raw:
        assert got[k] == pytest.approx(want[k], abs=1e-12), k
    assert np.isnan(arrays["v_body"][0]) and np.isnan(arrays["v_body"][2])  # only index 1
    arrays["wheel_speed_r"][0], arrays["wheel_speed_l"][0] = 1.0, 3.0
    arrays["v_body"][0], arrays["omega_body"][0] = 0.5, -0.25
    plant.finalize(arrays, 2)
    for k, (vb, wb, a, b) in enumerate([(0.5, -0.25, 1.0, 3.0), (w[3], w[2], wr, wl)]):
        v_enc, w_enc = R_W * (a + b) / 2, R_W * (a - b) / (2 * HALF_TRACK)
        assert arrays["v_enc"][k] == pytest.approx(v_enc, rel=1e-15)
        assert arrays["omega_enc"][k] == pytest.approx(w_enc, rel=1e-15)
        assert arrays["slip_v"][k] == pytest.approx(vb - v_enc, abs=1e-12)
        assert arrays["slip_w"][k] == pytest.approx(wb - w_enc, abs=1e-12)
    assert np.isnan(arrays["v_enc"][2])  # finalize writes the first n samples only


def test_reset_places_the_robot_and_the_step_reads_the_state_after_it():
    """reset: P at the pose, the chassis moving at (v, omega) in the plane, the wheels rolling
    without slip at (v +- omega R) / r, no command left over from an earlier run; each step
    advances t by dt and the readings are of the new state (mj_step2 then mj_step1: sensors
    computed after the integration, not one step stale)."""
    plant = free_plant(dt=2 * H, actuator=ActuatorSpec(torque_limit=math.inf))
    state = ("t", "x", "y", "z", "theta", "v", "omega", "wheel_speed_r", "wheel_speed_l")
    before = [getattr(plant, k) for k in state]  # a fresh plant: one reset at rest at 0
    plant.reset((0.0, 0.0, 0.0), 0.0, 0.0)
    assert before == [getattr(plant, k) for k in state] and plant.z > 0.0
    plant.step(0.3, -0.2)  # a command, then a new run
    calls = []
    plant.frame_callback = lambda p: calls.append((p.t, p.x))
    plant.reset((1.5, -0.5, 0.6), 0.8, 0.5)
    d, i = plant.data, ids(plant.model)
    assert list(d.ctrl) == [0.0, 0.0]
    assert (plant.t, plant.x, plant.y) == (0.0, 1.5, -0.5)
    assert plant.theta == pytest.approx(0.6, abs=1e-12)  # the quaternion's rounding
    # 1e-12: P's velocity in its frame from the reset's qvel, rounding of cos/sin only
    # (measured 1.1e-16)
    np.testing.assert_allclose(site_velocity(plant), [0, 0, 0.5, 0.8, 0, 0], atol=1e-12)
    assert (plant.v, plant.omega) == pytest.approx((0.8, 0.5), abs=1e-12)
    assert plant.wheel_speed_r == (0.8 + 0.5 * HALF_TRACK) / R_W
    assert plant.wheel_speed_l == (0.8 - 0.5 * HALF_TRACK) / R_W
    assert calls == [(0.0, 1.5)]
    for k in (1, 2):
        plant.step(0.0, 0.0)
        assert plant.t == k * 2 * H
        # two physics steps each; 1e-15: MuJoCo adds h per step, rounding once per add
        assert d.time == pytest.approx(k * 2 * H, abs=1e-15)
        fresh = copy.copy(d)
        mujoco.mj_forward(plant.model, fresh)  # the sensors of the state now in qpos, qvel
        np.testing.assert_array_equal(fresh.sensordata, d.sensordata)
        assert plant.x == fresh.site_xpos[i["site"]][0]
        assert calls[-1] == (plant.t, plant.x)
    assert len(calls) == 3
    # it moved along the heading 0.6 rad at 0.8 m/s for 4 ms (to the turn's curvature)
    assert plant.x - 1.5 == pytest.approx(0.8 * 4 * H * math.cos(0.6), rel=1e-2)


def test_a_fresh_plant_steps_as_one_reset_at_rest_at_the_origin():
    """Built and stepped without a reset, the plant moves exactly as one reset at rest at the
    origin: the disturbance's wrench is applied from the first step and the physics starts
    from a forward pass (bit for bit, every step: the same arithmetic on the same state)."""
    dist = (
        D.Sinusoid(channel="v", amplitude=40.0, frequency_hz=20.0, phase_deg=90.0),
        D.Sinusoid(channel="omega", amplitude=2.0, frequency_hz=7.0, phase_deg=30.0),
    )
    fresh, reset = (free_plant(dt=2 * H, disturbances=dist) for _ in range(2))
    reset.reset((0.0, 0.0, 0.0), 0.0, 0.0)
    for k in range(5):
        fresh.step(0.2, -0.1)
        reset.step(0.2, -0.1)
        a = [fresh.t, fresh.x, fresh.y, fresh.theta, fresh.v, fresh.omega, fresh.d_v, fresh.d_w]
        b = [reset.t, reset.x, reset.y, reset.theta, reset.v, reset.omega, reset.d_v, reset.d_w]
        assert a == b, k
        assert np.array_equal(fresh.data.qvel, reset.data.qvel), k
    assert fresh.x != 0.0 and fresh.d_v != 0.0


def test_theta_is_unwrapped_from_the_requested_heading():
    """A spin at 20 rad/s from a heading of 7 rad (beyond 2 pi): theta starts at 7, not at
    7 - 2 pi, and follows MuJoCo's heading continuously through every half turn."""
    plant = free_plant()
    chassis = []
    plant.frame_callback = lambda p: chassis.append(
        (p.theta, float(p.data.site_xmat[0][3]), float(p.data.site_xmat[0][0]))
    )
    plant.reset((0.0, 0.0, 7.0), 0.0, 20.0)
    for _ in range(400):
        plant.step(0.0, 0.0)
    theta = np.array([c[0] for c in chassis])
    yaw = np.unwrap(np.arctan2([c[1] for c in chassis], [c[2] for c in chassis]))
    assert theta[0] == pytest.approx(7.0, abs=1e-12)
    # 1e-9 rad: 400 unwrapped differences of atan2 results, each exact to ~1e-15
    np.testing.assert_allclose(theta, yaw - yaw[0] + theta[0], rtol=0, atol=1e-9)
    assert theta[-1] > 7.0 + 7.0  # more than a full turn: ~20 rad/s x 0.4 s
    assert np.all(np.diff(theta) > 0)


# --- the disturbance wrench ----------------------------------------------------------------------


def _sin_mean(amplitude, frequency_hz, phase_deg, t, h):
    """Mean of a sin(2 pi f t + phase) over [t, t + h] (closed form)."""
    w, p = 2 * math.pi * frequency_hz, math.radians(phase_deg)
    return amplitude * (math.cos(w * t + p) - math.cos(w * (t + h) + p)) / (w * h)


def test_wrench_is_the_exact_step_mean_along_the_body_axes():
    """After reset and after each step the chassis wrench (world frame, at its COM) is
    -mean(d_v) along the heading and -mean(d_w) about the body z axis, each the disturbance's
    exact mean over the coming physics step; d_v, d_w are the values at t."""
    sv = dict(amplitude=40.0, frequency_hz=20.0, phase_deg=30.0)
    sw = dict(amplitude=3.0, frequency_hz=7.0, phase_deg=-50.0)
    dist = (D.Sinusoid(channel="v", **sv), D.Sinusoid(channel="omega", **sw))
    plant = free_plant(dt=3 * H, disturbances=dist)
    i = ids(plant.model)
    plant.reset((0.0, 0.0, 1.0), 0.0, 0.0)
    d = plant.data
    d.qpos[i["qpos"] + 3 : i["qpos"] + 7] = quat(0.4, -0.3, 1.0)  # tilted: all axes count
    d.qvel[i["dof"] + 3 : i["dof"] + 6] = (2.0, -1.0, 3.0)  # and turning
    for k in range(4):
        if k:
            plant.step(0.0, 0.0)
        t = plant.t
        assert t == k * 3 * H
        rot = d.xmat[i["chassis"]].reshape(3, 3)
        mv, mw = _sin_mean(t=t, h=H, **sv), _sin_mean(t=t, h=H, **sw)
        want = np.concatenate([-mv * rot[:, 0], -mw * rot[:, 2]])
        # 1e-11: the plant's mean is a difference of antiderivatives, (F1(t + h) - F1(t)) / h,
        # which cancels ~ eps A / (2 pi f h) = 3e-14 N; the closed form here rounds alike
        np.testing.assert_allclose(d.xfrc_applied[i["chassis"]], want, rtol=0, atol=1e-11)
        # 1e-12: d(t) evaluated by the plant's terms and by this closed form round apart by
        # ~ eps |A| 2 pi f t (< 1e-12 N for these t)
        want_v = 40 * math.sin(2 * math.pi * 20 * t + math.radians(30))
        assert plant.d_v == pytest.approx(want_v, abs=1e-12)
        assert plant.d_w == pytest.approx(
            3 * math.sin(2 * math.pi * 7 * t - math.radians(50)), abs=1e-12
        )
    assert min(abs(rot[0, 2]), abs(rot[1, 2])) > 0.01  # a tilted body z axis was used


@pytest.mark.parametrize("channel", ["v", "omega"])
def test_every_physics_substep_gets_its_own_step_mean(channel):
    """One channel disturbed (the other zero), 5 physics steps per control step, in free
    flight from rest: the robot's momentum grows by the disturbance's impulse, exactly the
    integral of d over the run, and P's COM moves as the semi-implicit Euler sum of the
    substeps' means (a substep holding another substep's wrench, or one evaluated at another
    time, moves it differently)."""
    a, f = 40.0, 20.0
    dist = (D.Sinusoid(channel=channel, amplitude=a, frequency_hz=f, phase_deg=0.0),)
    plant = free_plant(dt=5 * H, disturbances=dist)
    m, d, i = plant.model, plant.data, ids(plant.model)
    plant.reset((0.0, 0.0, 0.0), 0.0, 0.0)
    mass = float(m.body_subtreemass[i["root"]])
    w = 2 * math.pi * f

    def f1(t):  # antiderivative of a sin(w t), zero at 0
        return a * (1.0 - math.cos(w * t)) / w

    com0 = d.subtree_com[i["root"]].copy()
    n = 15  # three control steps
    for _ in range(3):
        plant.step(0.0, 0.0)
    mujoco.mj_subtreeVel(m, d)
    if channel == "v":
        # momentum: m v_com = -(F1(T) - F1(0)) along the heading; the chassis pitches a
        # little under the push (the force follows its heading): measured 7.8e-12 relative;
        # 1e-9
        vx = float(d.subtree_linvel[i["root"]][0])
        assert vx == pytest.approx(-f1(n * H) / mass, rel=1e-9)
        # semi-implicit Euler: x_N = h sum_{k=1..N} v_k, v_k = -F1(k h) / m; measured 3.1e-12
        # relative, 1e-9 (every mean held one substep late: 16 % off)
        x = sum(-f1(k * H) / mass for k in range(1, n + 1)) * H
        assert float(d.subtree_com[i["root"]][0] - com0[0]) == pytest.approx(x, rel=1e-9)
    else:
        # angular momentum about the COM: L_z = -(F1(T) - F1(0)) about the body z axis
        # (measured 9e-16 relative: the axis stays vertical); 1e-12
        lz = float(d.subtree_angmom[i["root"]][2])
        assert lz == pytest.approx(-f1(n * H), rel=1e-12)
        # the heading: theta = int L_z / I_zz dt, as the sum of the substeps' momenta
        izz = lz / plant.omega  # the yaw inertia of the whole robot about its COM
        th = sum(-f1(k * H) for k in range(1, n + 1)) * H / izz
        assert plant.theta == pytest.approx(th, rel=1e-12)  # measured 7e-16


# --- payload events --------------------------------------------------------------------------


def test_payload_events_add_mass_at_their_step_and_reset_removes_it():
    """A constant 20 N push in free flight accelerates the robot's COM at F / m: 8.75 kg
    before the first event (t = 1 ms: step 1), + 2 kg from step 1, + 1.5 kg more from step 4
    (t = 3.5 ms, due at the next step); the pose stays where it was (mj_setConst resets qpos:
    the plant restores it); a reset restores the chassis' mass and the unloaded acceleration."""
    events = (PayloadEvent(time=0.001, mass=2.0), PayloadEvent(time=0.0035, mass=1.5))
    dist = (D.Constant(channel="v", amplitude=-20.0),)  # -d_v = +20 N along the heading
    plant = free_plant(disturbances=dist, events=events)
    m, d, i = plant.model, plant.data, ids(plant.model)
    m0 = float(m.body_mass[i["chassis"]])
    total = float(m.body_subtreemass[i["root"]])
    assert (m0, total) == (8.15, pytest.approx(8.75, rel=1e-12))

    def com_velocity():
        mujoco.mj_subtreeVel(m, d)
        return float(d.subtree_linvel[i["root"]][0])

    for _ in range(2):  # the second pass: after a reset, the same run
        plant.reset((1.0, -0.5, 0.0), 0.0, 0.0)
        assert m.body_mass[i["chassis"]] == m0
        v, x = [com_velocity()], [plant.x]
        for _ in range(7):
            plant.step(0.0, 0.0)
            v.append(com_velocity())
            x.append(plant.x)
        dv = np.diff(v)
        # F h / m per step: measured within 8.3e-13 relative (the chassis pitches a little
        # under the push, its heading carrying the force); 1e-10. The steps with an event
        # (1 and 4) are left out: there the COM itself moves towards the payload, which moves
        # with the chassis' COM (pitching: 2.6e-6 and 5.5e-6 relative faster)
        masses = np.array([total] + [total + 2.0] * 3 + [total + 3.5] * 3)
        keep = [0, 2, 3, 5, 6]
        np.testing.assert_allclose(dv[keep], 20.0 * H / masses[keep], rtol=1e-10)
        assert m.body_mass[i["chassis"]] == m0 + 3.5
        assert plant.payload == 3.5
        # continuous: P moves by the COM's v h per step (measured within 1.1e-10 m: P is not
        # the COM, which pitches); 1e-8 m (a restart from qpos0 would jump 1.1 m)
        assert np.all(np.abs(np.diff(x) - np.array(v[1:]) * H) < 1e-8)
        assert x[0] == 1.0 and plant.y == pytest.approx(-0.5, abs=1e-9)


def test_payload_removal_beyond_the_chassis_mass_is_rejected():
    """The robot weighs 9 kg (its reduced m_v) but its chassis 8.15 kg: removing all of the
    chassis is refused, one line; removing a little less is a (tiny) chassis."""
    sc = presets.get("tuned-velocity")
    for mass in (-8.15, -8.5):
        with pytest.raises(ConfigError) as info:
            make_plant("mujoco", replace(sc, events=(PayloadEvent(time=1.0, mass=mass),)))
        assert str(info.value) == (
            "event.mass: the payload events remove more than the chassis' 8.15 kg"
        )
    events = (PayloadEvent(time=1.0, mass=-4.0), PayloadEvent(time=2.0, mass=-4.1))
    plant = make_plant("mujoco", replace(sc, events=events))  # 0.05 kg left
    assert plant.payload_after_steps() == [-4.0, -8.1]


# --- actuators -------------------------------------------------------------------------------


def test_torque_motors_are_clipped_to_their_ctrlrange():
    """The actuator spec's torque limit becomes the motors' ctrlrange: MuJoCo applies the
    command clipped to it on each wheel; unlimited, the command itself."""
    for limit, cmd, applied in ((1.2, (5.0, -7.0), (1.2, -1.2)), (math.inf, (5.0, -7.0), None)):
        plant = free_plant(actuator=ActuatorSpec(torque_limit=limit))
        m, d, i = plant.model, plant.data, ids(plant.model)
        assert plant.torque_limits == ((-limit, limit), (-limit, limit))
        for a in (i["act_r"], i["act_l"]):
            assert bool(m.actuator_ctrllimited[a]) == math.isfinite(limit)
            if math.isfinite(limit):
                assert tuple(m.actuator_ctrlrange[a]) == (-limit, limit)
        plant.reset((0.0, 0.0, 0.0), 0.0, 0.0)
        plant.step(*cmd)
        assert (d.ctrl[i["act_r"]], d.ctrl[i["act_l"]]) == cmd
        got = (d.qfrc_actuator[i["wr"]], d.qfrc_actuator[i["wl"]])
        assert got == (applied or cmd)
        assert plant.wheel_speed_r > 0 > plant.wheel_speed_l  # each on its own wheel


def test_a_plant_without_an_actuator_adopts_the_models_motors():
    """No ActuatorSpec: the compiled motors' symmetric ctrlrange is the torque limit
    (no ctrlrange: unlimited); a model whose motors do not fit is refused, one line."""
    m = scene()
    i = ids(m)
    m.actuator_ctrlrange[i["act_r"]] = m.actuator_ctrlrange[i["act_l"]] = (-2.5, 2.5)
    plant = MujocoPlant(m, H)
    assert plant.actuator.spec == ActuatorSpec(torque_limit=2.5)
    assert plant.torque_limits == ((-2.5, 2.5), (-2.5, 2.5))
    m = scene()
    m.actuator_ctrllimited[:] = 0
    assert MujocoPlant(m, H).actuator.spec == ActuatorSpec(torque_limit=math.inf)
    asym = "model: the wheel motors' ctrlrange must be symmetric and equal on both wheels"
    for right, left, limited in (
        ((-1.0, 2.0), (-1.0, 2.0), (1, 1)),  # asymmetric
        ((-2.0, 2.0), (-2.0, 1.0), (1, 1)),  # asymmetric on the left only
        ((-2.0, 2.0), (-3.0, 3.0), (1, 1)),  # unequal
        ((-2.0, 2.0), (-2.0, 2.0), (1, 0)),  # one unlimited
        ((-2.0, 2.0), (-2.0, 2.0), (0, 1)),
    ):
        m = scene()
        m.actuator_ctrlrange[i["act_r"]], m.actuator_ctrlrange[i["act_l"]] = right, left
        m.actuator_ctrllimited[i["act_r"]], m.actuator_ctrllimited[i["act_l"]] = limited
        with pytest.raises(ConfigError) as info:
            MujocoPlant(m, H)
        assert str(info.value) == asym, (right, left, limited)
    not_motor = (
        "model: the wheel actuators are not torque motors (fixed unit gain, no bias, no "
        "dynamics, gear 1); give the plant an ActuatorSpec"
    )

    def gain(m, a):
        m.actuator_gaintype[a] = int(mujoco.mjtGain.mjGAIN_AFFINE)

    def unit(m, a):
        m.actuator_gainprm[a][0] = 2.0  # ctrl would be half the torque

    def bias(m, a):  # a position servo: fixed gain, affine bias
        m.actuator_biastype[a] = int(mujoco.mjtBias.mjBIAS_AFFINE)

    def dyn(m, a):
        m.actuator_dyntype[a] = int(mujoco.mjtDyn.mjDYN_FILTER)

    def gear(m, a):
        m.actuator_gear[a][0] = 3.0  # the torque limit would be 3x the ctrlrange

    for change in (gain, unit, bias, dyn, gear):
        for a in ("act_r", "act_l"):
            m = scene()
            change(m, i[a])
            with pytest.raises(ConfigError) as info:
                MujocoPlant(m, H)
            assert str(info.value) == not_motor, (change.__name__, a)
    # with a spec, the model's motors are made the spec's (here MuJoCo's dcmotor)
    spec = ActuatorSpec(kind="dc", torque_limit=1.5)
    plant = MujocoPlant(m, H, actuator=spec)
    assert plant.actuator.spec == spec
    assert plant.torque_limits == (plant.actuator.torque_range(),) * 2 == ((-1.5, 1.5),) * 2
    assert int(m.actuator_gaintype[i["act_r"]]) == int(mujoco.mjtGain.mjGAIN_DCMOTOR)
    # and a torque spec makes that model's actuators motors again (a model reused after a DC
    # plant): every field as a freshly compiled scene's, the ctrlrange the spec's limit
    torque = MujocoPlant(m, H, actuator=ActuatorSpec(torque_limit=2.0))
    fresh = scene()
    for name in DCMOTOR_FIELDS:
        for a in ("act_r", "act_l"):
            want = getattr(fresh, name)[i[a]]
            if name == "actuator_ctrlrange":
                want = (-2.0, 2.0)
            np.testing.assert_array_equal(getattr(m, name)[i[a]], want, err_msg=name)
    assert torque.torque_limits == ((-2.0, 2.0),) * 2
    assert MujocoPlant(m, H).actuator.spec == ActuatorSpec(torque_limit=2.0)  # adoptable again


def test_an_input_beyond_mujocos_limit_stops_the_run_at_that_step():
    """|u| <= mjMAXVAL (1e10) is passed on (MuJoCo accepts it); beyond it, or NaN, MuJoCo would
    zero the control with a warning: the plant raises, naming the inputs."""
    big = np.nextafter(1e10, np.inf)
    for u, cause in (
        ((big, 0.0), "actuator input (1e+10, 0) beyond MuJoCo's 1e+10"),
        ((0.0, -big), "actuator input (0, -1e+10) beyond MuJoCo's 1e+10"),
        ((math.nan, 0.0), "actuator input (nan, 0) beyond MuJoCo's 1e+10"),
    ):
        plant = free_plant()
        plant.reset((0.0, 0.0, 0.0), 0.0, 0.0)
        plant.step(0.0, 0.0)
        with pytest.raises(DivergedError) as info:
            plant.step(*u)
        assert info.value.cause == cause + " (the commanded torque or voltage)"
        assert info.value.step == 1  # the time of the state it was asked to leave
    plant = free_plant(actuator=ActuatorSpec(torque_limit=math.inf))
    plant.reset((0.0, 0.0, 0.0), 0.0, 0.0)
    plant.step(1e10, -1e10)  # at the limit: applied (a wheel spin, no contact to push)
    assert plant.data.qfrc_actuator[ids(plant.model)["wr"]] == 1e10
    assert "mjWARN_BADCTRL" not in plant.warnings()  # (the wheel's spin is bad: BADQACC)


# --- the divergence envelope -----------------------------------------------------------------


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_speed_and_yaw_rate_envelope_edges(sign):
    """|v| <= 100 m/s and |omega| <= 100 rad/s are inside (the reset's state is read back
    exactly); the next float beyond is not, with one line naming it. A state outside is never
    taken: the readings stay at the last good state."""
    edge = sign * 100.0
    beyond = np.nextafter(edge, sign * np.inf)
    for v, w, cause in (
        (edge, 0.0, None),
        (0.0, edge, None),
        (beyond, 0.0, f"speed {beyond:.4g} m/s outside the +-100 m/s envelope"),
        (0.0, beyond, f"yaw rate {beyond:.4g} rad/s outside the +-100 rad/s envelope"),
    ):
        plant = free_plant()
        if cause is None:
            plant.reset((0.0, 0.0, 0.0), v, w)
            assert (plant.v, plant.omega) == (v, w)
            continue
        with pytest.raises(DivergedError) as info:
            plant.reset((0.0, 0.0, 0.0), v, w)
        assert info.value.cause == cause
        assert (plant.v, plant.omega) == (0.0, 0.0)  # the plant's initial readings


def test_tilt_and_floor_envelope_edges_and_their_messages():
    """Tilt <= 60 deg and z >= -0.5 m are inside, exactly at the edge; one ulp beyond is
    outside, each with its own one-line cause; a state that fails two checks is named by the
    first of: speed or yaw rate, floor, tilt."""
    tq2 = 0.5 * (1.0 - math.cos(math.radians(60.0)))  # qx^2 + qy^2 at 60 deg of roll
    qx = math.sqrt(tq2)
    edge_q = (math.sqrt(1.0 - tq2), qx, 0.0, 0.0)
    over_q = (math.sqrt(1.0 - tq2), np.nextafter(qx, 1.0), 0.0, 0.0)
    over_y = (math.sqrt(1.0 - tq2), 0.0, np.nextafter(qx, 1.0), 0.0)
    upside_down = (0.0, math.sqrt(0.5), math.sqrt(0.5), 0.0)  # qx^2 + qy^2 rounds above 1
    roll90 = quat(math.pi / 2)  # R00 = 1: a speed along world x reads as v exactly
    below = np.nextafter(-0.5, -1.0)
    tipped = "tipped over (tilt 60.0 deg > 60 deg)"
    floor = f"P fell through the floor (z = {below:.3g} m)"
    plant = free_plant()
    cases = [
        (dict(q=edge_q), None),
        (dict(z=-0.5), None),
        (dict(q=edge_q, z=-0.5, lin=(100.0, 0, 0)), None),
        (dict(z=-0.5, lin=(-100.0, 0, 0), ang=(0, 0, -100.0)), None),
        (dict(ang=(0, 0, 100.0)), None),
        (dict(q=over_q), tipped),
        (dict(q=over_y), tipped),
        (dict(z=below), floor),
        (dict(z=below, q=roll90), floor),  # floor before tilt
        (dict(z=-0.5, q=roll90), "tipped over (tilt 90.0 deg > 60 deg)"),
        (dict(q=upside_down), "tipped over (tilt 180.0 deg > 60 deg)"),
        (dict(q=roll90, lin=(100.0, 0, 0)), "tipped over (tilt 90.0 deg > 60 deg)"),
        (dict(q=roll90, lin=(-100.0, 0, 0)), "tipped over (tilt 90.0 deg > 60 deg)"),
        (dict(z=-0.6, ang=(0, 0, 100.0)), "P fell through the floor (z = -0.6 m)"),
        (dict(z=-0.6, ang=(0, 0, -100.0)), "P fell through the floor (z = -0.6 m)"),
        (dict(z=-0.6, lin=(-101.0, 0, 0)), "speed -101 m/s outside the +-100 m/s envelope"),
        # a non-finite pose makes P's velocity non-finite too (the velocimeter transports the
        # velocity along the same pose): that is the cause named
        (dict(z=math.nan), "non-finite state (v = nan m/s, omega = 0.0 rad/s)"),
        (dict(z=math.inf), "non-finite state (v = nan m/s, omega = 0.0 rad/s)"),
        (dict(z=-math.inf), "non-finite state (v = nan m/s, omega = 0.0 rad/s)"),
        (dict(q=(math.nan, 0.0, 0.0, 0.0)), "non-finite state (v = nan m/s, omega = nan rad/s)"),
    ]
    for state, cause in cases:
        assert place(plant, **state) == cause, state
        if cause is None:
            assert plant.t == H


def test_autoreset_is_disabled_and_the_other_flags_are_kept():
    m = scene()
    m.opt.disableflags = int(mujoco.mjtDisableBit.mjDSBL_WARMSTART)
    plant = MujocoPlant(m, H)
    assert plant.model.opt.disableflags == int(mujoco.mjtDisableBit.mjDSBL_WARMSTART) | int(
        mujoco.mjtDisableBit.mjDSBL_AUTORESET
    )
    # a NaN state is not reset by MuJoCo: the readings show it (and the plant raises)
    assert place(plant, z=math.nan).startswith("non-finite state")
    assert math.isnan(plant.data.qpos[ids(m)["qpos"] + 2])


def test_mujoco_warnings_end_the_run_at_the_next_poll():
    """poll() raises for every counted simulation warning, naming it and its count, but not
    for the compiler's (inertia) or the renderer's (visual geoms); warnings() lists those that
    occurred; the loop polls once per chunk of 250 steps."""
    names = [n for n in mujoco.mjtWarning.__members__ if n != "mjNWARNING"]
    assert {"mjWARN_INERTIA", "mjWARN_BADQACC", "mjWARN_BADCTRL"} <= set(names)
    for name in names:
        plant = free_plant()
        plant.reset((0.0, 0.0, 0.0), 0.0, 0.0)
        plant.poll()  # nothing yet
        plant.data.warning[int(mujoco.mjtWarning.__members__[name])].number = 3
        assert plant.warnings() == {name: 3}
        assert plant.metadata()["mujoco_warnings"] == {name: 3}
        if name in ("mjWARN_INERTIA", "mjWARN_VGEOMFULL"):
            plant.poll()
            continue
        with pytest.raises(DivergedError) as info:
            plant.poll()
        assert info.value.cause == f"MuJoCo warning {name} (3x, at or before this time)"

    class Warn(Controller):  # a warning raised during step 10
        name = "warn"

        def __init__(self, plant):
            self.plant = plant

        def compute(self, m):
            if m.step == 10:
                self.plant.data.warning[int(mujoco.mjtWarning.mjWARN_BADQACC)].number = 1
            return 0.0, 0.0

    sc = presets.get("tuned-velocity").with_duration(0.6)
    plant = make_plant("mujoco", sc)
    with pytest.raises(DivergedError) as info:
        loop.run(sc, plant, controller=Warn(plant))
    assert info.value.step == 250 and "mjWARN_BADQACC (1x" in info.value.cause


# --- construction ----------------------------------------------------------------------------


def test_control_dt_must_be_an_integer_multiple_of_the_timestep():
    """substeps = control_dt / h, to 1e-9 relative (at least 1e-9 absolute); at least one."""
    for dt, n in ((H, 1), (H * (1 + 0.5e-9), 1), (0.01, 10), (0.01 * (1 + 5e-10), 10)):
        assert free_plant(dt=dt).substeps == n, dt
    for dt in (1e-13, 0.0004, 0.0006, 0.0015, H * (1 + 1.5e-9), 0.01 * (1 + 2e-9)):
        with pytest.raises(ConfigError) as info:
            free_plant(dt=dt)
        assert str(info.value) == (
            f"control_dt: {dt!r} s is not an integer multiple of the physics timestep 0.001 s"
        )
    with pytest.raises(ConfigError) as info:
        free_plant(velocity_source="lidar")
    assert str(info.value) == "mujoco.velocity_source: 'lidar' is not one of 'body', 'encoders'"


def test_from_scenario_builds_the_scenarios_physics():
    """The scenario's actuator, events, disturbances, velocity source and timestep; the
    options override the velocity source and the arena; unknown options are refused, one
    line; the plant is bound to its scenario and refuses other physics."""
    from wmr.model import ArenaSpec, Obstacle

    sc = replace(
        presets.get("tuned-velocity").with_duration(1.0),
        mujoco=MujocoOptions(velocity_source="encoders", timestep=0.0005),
        events=(PayloadEvent(time=0.5, mass=1.0),),
        disturbances=(D.Constant(channel="v", amplitude=2.0),),
    )
    plant = MujocoPlant.from_scenario(sc)
    assert plant.velocity_source == "encoders"
    assert (plant.substeps, plant.model.opt.timestep) == (2, 0.0005)
    assert plant.actuator.spec == sc.actuator
    assert plant.payload_after_steps() == [1.0]
    plant.reset((0.0, 0.0, 0.0), 0.0, 0.0)
    assert plant.d_v == 2.0
    assert plant.scenario_name == sc.name
    assert MujocoPlant.from_scenario(sc, velocity_source="body").velocity_source == "body"
    arena = ArenaSpec(obstacles=(Obstacle(x=3.0, y=0.0),))
    with_box = MujocoPlant.from_scenario(sc, arena=arena)
    assert with_box.model.ngeom == plant.model.ngeom + 1
    with pytest.raises(ConfigError) as info:
        MujocoPlant.from_scenario(sc, lidar=1, camera=2)
    assert str(info.value) == (
        "plant: unknown MuJoCo option(s) camera, lidar; valid: velocity_source, arena"
    )
    other = replace(sc, mujoco=MujocoOptions(velocity_source="body", timestep=0.0005))
    with pytest.raises(ConfigError, match="whose mujoco differs"):
        plant.check_scenario(other)


def test_metadata_describes_the_physics():
    plant = free_plant(dt=2 * H, velocity_source="encoders")
    assert plant.metadata() == {
        "plant": "mujoco",
        "mujoco_version": mujoco.__version__,
        "timestep": 0.001,
        "substeps": 2,
        "integrator": "mjINT_IMPLICITFAST",
        "cone": "mjCONE_ELLIPTIC",
        "impratio": 10.0,
        "velocity_source": "encoders",
        "mujoco_warnings": {},
    }


def test_dcmotor_xml_is_the_element_that_mujoco_compiles():
    """The default names (joint "j", actuator "m") and the spec's numbers, exactly; compiled on
    a one-joint body, MuJoCo finds the actuator by that name on that joint, with the ctrlrange
    +- the supply voltage."""
    from wmr.plants.mujoco import dcmotor_xml

    spec = ActuatorSpec(kind="dc", torque_limit=1.5, torque_constant=0.05)
    xml = dcmotor_xml(spec)
    assert xml == (
        '<dcmotor name="m" joint="j" gear="12.0" motorconst="0.025 0.025" '
        'resistance="0.5" ctrllimited="true" ctrlrange="-24.0 24.0"/>'
    )
    m = mujoco.MjModel.from_xml_string(
        '<mujoco><worldbody><body><joint name="j" type="hinge"/><geom size="0.1"/></body>'
        f"</worldbody><actuator>{xml}</actuator></mujoco>"
    )
    assert m.actuator("m").trnid[0] == m.joint("j").id
    assert tuple(m.actuator("m").ctrlrange) == (-24.0, 24.0)
    assert dcmotor_xml(spec, "wheel", "motor").startswith('<dcmotor name="motor" joint="wheel" ')

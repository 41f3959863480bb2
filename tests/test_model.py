"""Tests of the MuJoCo model (models/*.xml) and its composition (wmr.model).

The physics tests check the contact model against the paper's reduced dynamics (eqs. 12-13):
``m_v v' = tau_v - d_v`` and ``m_w omega' = tau_w - d_w`` with m_v, m_w from the compiled model.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from wmr import model as W
from wmr.errors import ConfigError
from wmr.scenario.params import PAPER_ROBOT

G = 9.81  # MuJoCo's default gravity magnitude [m/s^2]
OBJ = mujoco.mjtObj


@pytest.fixture(scope="module")
def scene() -> mujoco.MjModel:
    return W.compile_scene()


@pytest.fixture(scope="module")
def params(scene):
    return W.reduced_inertia(scene)


def _data(model, **pose) -> mujoco.MjData:
    data = mujoco.MjData(model)
    data.qpos[:] = W.initial_qpos(model, **pose)
    mujoco.mj_forward(model, data)
    return data


def _sensor(model, data, name):
    s = model.sensor(name)
    return data.sensordata[s.adr[0] : s.adr[0] + s.dim[0]]


def _slope(t, y) -> float:
    """Least-squares slope dy/dt."""
    return float(np.polyfit(t, y, 1)[0])


def _simulate(model, data, seconds, ctrl=(0.0, 0.0), xfrc=None, record=None):
    """Step ``seconds`` with constant ctrl; ``xfrc(data) -> (body, wrench)`` each step;
    ``record(data) -> float`` logged per step. Returns (t, log)."""
    n = int(round(seconds / model.opt.timestep))
    t = np.empty(n)
    log = np.empty(n)
    data.ctrl[:] = ctrl
    for k in range(n):
        if xfrc is not None:
            body, wrench = xfrc(data)
            data.xfrc_applied[body] = wrench
        mujoco.mj_step(model, data)
        t[k] = data.time
        log[k] = record(data) if record else 0.0
    return t, log


# ------------------------------------------------------------------------------------------
# Structure
# ------------------------------------------------------------------------------------------


@pytest.mark.parametrize("path", [W.ROBOT_XML, W.SCENE_XML])
def test_xml_compiles_and_every_element_is_named(path):
    m = mujoco.MjModel.from_xml_path(str(path))
    for objtype, count in (
        (OBJ.mjOBJ_BODY, m.nbody),
        (OBJ.mjOBJ_JOINT, m.njnt),
        (OBJ.mjOBJ_ACTUATOR, m.nu),
        (OBJ.mjOBJ_SENSOR, m.nsensor),
        (OBJ.mjOBJ_SITE, m.nsite),
    ):
        for i in range(1 if objtype == OBJ.mjOBJ_BODY else 0, count):  # body 0 is the world
            assert mujoco.mj_id2name(m, objtype, i), f"unnamed {objtype} {i} in {path.name}"
    for i in range(m.ngeom):  # every robot geom is named (the scene's floor too)
        assert mujoco.mj_id2name(m, OBJ.mjOBJ_GEOM, i)
    assert [m.actuator(i).name for i in range(m.nu)] == ["right", "left"]
    assert [m.sensor(i).name for i in range(m.nsensor)] == list(W.SENSORS)
    assert m.opt.integrator == mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    assert m.opt.cone == mujoco.mjtCone.mjCONE_ELLIPTIC
    assert m.opt.timestep <= 0.001 and m.opt.impratio >= 10
    # every body has an explicit, positive inertia (no geom-derived inertia: visual density 0)
    assert np.all(m.body_mass[1:] > 0) and np.all(m.body_inertia[1:] > 0)


def test_composed_scene_names_resolve(scene):
    n = W.NAMES
    for objtype, names in (
        (OBJ.mjOBJ_BODY, [n.root_body, n.chassis, n.wheel_right_body, n.wheel_left_body]),
        (OBJ.mjOBJ_JOINT, [n.free_joint, n.wheel_right_joint, n.wheel_left_joint]),
        (OBJ.mjOBJ_GEOM, [n.wheel_right_geom, n.wheel_left_geom]),
        (OBJ.mjOBJ_SITE, [n.site_p]),
        (OBJ.mjOBJ_ACTUATOR, [n.actuator_right, n.actuator_left]),
        (OBJ.mjOBJ_SENSOR, list(n.sensors.values())),
        (OBJ.mjOBJ_CAMERA, ["track", "top"]),
    ):
        for name in names:
            assert mujoco.mj_name2id(scene, objtype, name) >= 0, name
    assert scene.actuator(n.actuator_right).id == 0 and scene.actuator(n.actuator_left).id == 1
    assert scene.key("home").qpos.shape == (scene.nq,)


# ------------------------------------------------------------------------------------------
# Mass budget: the compiled model is the single source of truth
# ------------------------------------------------------------------------------------------


@pytest.mark.parametrize("source", ["robot.xml", "scene.xml", "composed"])
def test_reduced_inertia_matches_paper(source, scene):
    m = {
        "robot.xml": lambda: mujoco.MjModel.from_xml_path(str(W.ROBOT_XML)),
        "scene.xml": lambda: mujoco.MjModel.from_xml_path(str(W.SCENE_XML)),
        "composed": lambda: scene,
    }[source]()
    p = W.reduced_inertia(m)
    paper = PAPER_ROBOT
    # 1 %: the budget required by docs/design.md "Notation and the reduced model". Tight: the
    # budget is solved in closed
    # form, so only float rounding (~1e-15) remains; 1e-9 (measured: equal, 0.0).
    for name in ("m_v", "m_w", "r", "R"):
        assert getattr(p, name) == pytest.approx(getattr(paper, name), rel=0.01), name
        assert getattr(p, name) == pytest.approx(getattr(paper, name), rel=1e-9), name
    assert pytest.approx(0.306, rel=0.01) == 2 * p.R
    assert pytest.approx(0.306, rel=1e-9) == 2 * p.R
    assert abs(p.d) < 1e-9
    # m_total = m_v - 2 J_w / r^2: the wheels' spin inertia takes 0.25 kg of the paper's m
    spec = W.RobotSpec()
    total = float(m.body_mass.sum())
    assert total == pytest.approx(spec.total_mass, rel=1e-12)
    assert total + 2 * spec.wheel_spin_inertia / p.r**2 == pytest.approx(paper.m_v, rel=1e-9)


def test_robot_spec_default_reproduces_robot_xml():
    xml = mujoco.MjModel.from_xml_path(str(W.ROBOT_XML))
    root = W.load_robot(W.RobotSpec())
    spec = mujoco.MjModel.from_xml_string(root.to_xml_string(), root.get_assets())
    # same element sets, same numbers (to float round-off of the XML's decimal digits)
    assert (xml.nbody, xml.ngeom, xml.njnt, xml.nu, xml.nsensor) == (
        spec.nbody,
        spec.ngeom,
        spec.njnt,
        spec.nu,
        spec.nsensor,
    )
    for field in (
        "body_mass",
        "body_inertia",
        "body_pos",
        "body_ipos",
        "geom_size",
        "geom_pos",
        "geom_friction",
        "geom_solref",
        "geom_priority",
        "geom_condim",
        "geom_contype",
        "geom_conaffinity",
        "jnt_axis",
        "actuator_ctrlrange",
        "actuator_gear",
    ):
        np.testing.assert_allclose(
            getattr(spec, field), getattr(xml, field), rtol=1e-12, atol=1e-12, err_msg=field
        )
    for field in ("timestep", "impratio", "integrator", "cone", "noslip_iterations"):
        assert getattr(spec.opt, field) == getattr(xml.opt, field), field
    # the XML's home keyframe and the Python initial pose agree
    np.testing.assert_allclose(W.initial_qpos(xml), xml.key("home").qpos, atol=1e-10)


@pytest.mark.parametrize(
    "change",
    [
        dict(wheel_radius=0.08),
        dict(half_track=0.25),
        dict(wheel_mass=0.6, wheel_width=0.04),
        dict(com_offset=0.04),
        dict(target_m_v=12.0, target_m_w=0.8),
    ],
)
def test_mass_budget_is_automatic(change):
    spec = W.RobotSpec(**change)
    p = W.reduced_inertia(W.compile_scene(spec))
    # 1e-9: the budget is solved in closed form; only float round-off remains
    assert p.m_v == pytest.approx(spec.target_m_v, rel=1e-9)
    assert p.m_w == pytest.approx(spec.target_m_w, rel=1e-9)
    assert p.r == pytest.approx(spec.wheel_radius, rel=1e-12)
    assert pytest.approx(spec.half_track, rel=1e-12) == p.R
    assert p.d == pytest.approx(spec.com_offset, abs=1e-12)


def test_payload_adds_on_top_of_the_targets():
    spec = W.RobotSpec(payload_mass=2.0, payload_position=(0.05, 0.1))
    p = W.reduced_inertia(W.compile_scene(spec))
    e = spec.expected_params()
    assert p.m_v == pytest.approx(11.0, rel=1e-9)  # 9 + 2 kg
    assert p.m_w == pytest.approx(e.m_w, rel=1e-9)  # 5 + m_p (x_p^2 + 2 a^2 / 5)
    assert p.d == pytest.approx(2.0 * 0.05 / 10.75, rel=1e-9)  # payload moves the COM forward


@pytest.mark.parametrize(
    "kwargs, field",
    [
        (dict(wheel_radius=-0.05), "robot.wheel_radius"),
        (dict(wheel_radius="big"), "robot.wheel_radius"),
        (dict(target_m_v=0.5), "robot.target_m_v"),
        (dict(target_m_w=0.01), "robot.target_m_w"),
        (dict(chassis_pitch_inertia=11.0), "robot.chassis_pitch_inertia"),
        (dict(com_offset=0.2), "robot.com_offset"),
        (dict(caster_radius=0.06), "robot.caster_radius"),
        (dict(payload_position=(1.0,)), "robot.payload_position"),
        (dict(tyre_timeconst=0.001), "robot.tyre_timeconst"),
    ],
)
def test_robot_spec_errors_name_the_field(kwargs, field):
    with pytest.raises(ConfigError, match=f"^{field}"):
        W.RobotSpec(**kwargs)


@pytest.mark.parametrize(
    "kwargs, field",
    [
        (dict(path=[(0, 0, 0), (1, 1, 1)]), "arena.path"),
        (dict(path=[(0, 0)]), "arena.path"),
        (dict(floor_size=(10,)), "arena.floor_size"),
        (dict(low_friction_patch=(1, 0, 0, 1, 0.1)), "arena.low_friction_patch"),
        (dict(low_friction_patch=(0, 1, 0, 1, -0.1)), "arena.low_friction_patch.mu"),
        (dict(low_friction_patch=(0, 20, 0, 1, 0.1)), "arena.low_friction_patch"),
    ],
)
def test_arena_spec_errors_name_the_field(kwargs, field):
    with pytest.raises(ConfigError, match=f"^{field}"):
        W.ArenaSpec(**kwargs)
    with pytest.raises(ConfigError, match="^arena.incline.angle_deg"):
        W.Incline(angle_deg=45)


def test_reduced_inertia_rejects_coupled_channels():
    # a lateral COM offset couples v and omega (S^T M S off-diagonal = -m y_c): move the wheels'
    # mass asymmetrically by editing the compiled model
    m = W.compile_scene()
    m.body_mass[m.body(W.NAMES.wheel_left_body).id] += 1.0
    with pytest.raises(ConfigError, match="^model: v and omega couple"):
        W.reduced_inertia(m)


# ------------------------------------------------------------------------------------------
# Simulation health
# ------------------------------------------------------------------------------------------

FULL_ARENA = W.ArenaSpec(
    path=[(0, 0), (1, 0.5), (2, 2)],
    incline=W.Incline(start=3.0),
    low_friction_patch=(-2.0, -1.0, -1.0, 1.0, 0.2),
    obstacles=(W.Obstacle(0, 3),),
)


def _random_run(model, seed, seconds=1.0):
    rng = np.random.default_rng(seed)
    data = _data(model)
    lim = model.actuator_ctrlrange[:, 1]
    qpos = []
    for _ in range(int(seconds / model.opt.timestep)):
        data.ctrl[:] = rng.uniform(-lim, lim)
        mujoco.mj_step(model, data)
        qpos.append(data.qpos.copy())
    return data, np.array(qpos)


@pytest.mark.parametrize("arena", [W.ArenaSpec(), FULL_ARENA], ids=["flat", "full"])
def test_random_torques_raise_no_warning_and_are_deterministic(arena):
    m = W.compile_scene(arena=arena)
    data, q1 = _random_run(m, seed=0)
    assert [data.warning[i].number for i in range(len(data.warning))] == [0] * len(data.warning)
    assert np.all(np.isfinite(q1))
    _, q2 = _random_run(m, seed=0)
    np.testing.assert_array_equal(q1, q2)  # same seed, same trajectory (bitwise)


def test_home_pose_is_at_rest(scene):
    data = mujoco.MjData(scene)
    mujoco.mj_resetDataKeyframe(scene, data, scene.key("home").id)
    z0 = data.qpos[2]
    _, z = _simulate(scene, data, 0.5, record=lambda d: d.qpos[2])
    # 1 um: the keyframe holds the measured static sink (9 um); no drop, no bounce.
    # Tight: what is left is the contact solver settling the keyframe's rounded sink
    # (measured 2.8e-9 m over 0.5 s); 1e-8 m.
    assert np.max(np.abs(z - z0)) < 1e-6
    assert np.max(np.abs(z - z0)) < 1e-8


# ------------------------------------------------------------------------------------------
# Signs and open-loop dynamics against the reduced model (eqs. 12-13)
# ------------------------------------------------------------------------------------------


def test_signs(scene):
    n = W.NAMES
    data = _data(scene)
    assert data.body(n.wheel_right_body).xpos[1] < 0 < data.body(n.wheel_left_body).xpos[1]
    # positive ctrl on both wheels drives forward (+x), and both wheel rates are positive
    _simulate(scene, data, 0.3, ctrl=(0.2, 0.2))
    assert _sensor(scene, data, n.sensors["chassis_vel"])[0] > 0.01
    assert data.site(n.site_p).xpos[0] > 0.001
    assert _sensor(scene, data, n.sensors["wheel_right_vel"])[0] > 0
    assert _sensor(scene, data, n.sensors["wheel_left_vel"])[0] > 0
    # tau_r - tau_l > 0 turns left: positive omega about +z
    data = _data(scene)
    _simulate(scene, data, 0.3, ctrl=(0.2, -0.2))
    assert _sensor(scene, data, n.sensors["chassis_gyro"])[2] > 0.01


def _vel(model):
    adr = model.sensor(W.NAMES.sensors["chassis_vel"]).adr[0]
    return lambda d: d.sensordata[adr]


def _gyro_z(model):
    adr = model.sensor(W.NAMES.sensors["chassis_gyro"]).adr[0]
    return lambda d: d.sensordata[adr + 2]


# Window of the least-squares fits: after 0.3 s the chassis pitch has settled on the soft
# casters (time constant 0.1 s) and the motion is a clean ramp.
T_SETTLE, T_END = 0.3, 1.2


def test_forward_acceleration_is_tau_v_over_m_v(scene, params):
    tau = 0.2  # [N m] per wheel: ground force 3.8 N per wheel << mu N = 43 N, no slip
    data = _data(scene)
    t, v = _simulate(scene, data, T_END, ctrl=(tau, tau), record=_vel(scene))
    w = t > T_SETTLE
    expected = (2 * tau / params.r) / params.m_v  # tau_v / m_v
    # 2 %: the soft tyre contact (rolling radius r - 5 um) and the chassis pitch on the
    # casters are the only departures from the rigid reduced model
    assert _slope(t[w], v[w]) == pytest.approx(expected, rel=0.02)
    # Tight: the torque acts through the rolling radius, 5 um short of r: 5e-6 / 0.052 =
    # 1e-4 relative (measured 8.8e-5); 5e-4.
    assert _slope(t[w], v[w]) == pytest.approx(expected, rel=5e-4)


def test_yaw_acceleration_is_tau_w_over_m_w(scene, params):
    tau = 0.2  # [N m]; ground forces +-3.8 N per wheel, no slip
    data = _data(scene)
    t, wz = _simulate(scene, data, T_END, ctrl=(tau, -tau), record=_gyro_z(scene))
    w = t > T_SETTLE
    expected = (2 * tau * params.R / params.r) / params.m_w  # tau_w / m_w
    assert _slope(t[w], wz[w]) == pytest.approx(expected, rel=0.02)  # 2 %: as above
    # Tight: the rolling radius as above, 1e-4 relative (measured 8.6e-5); 5e-4.
    assert _slope(t[w], wz[w]) == pytest.approx(expected, rel=5e-4)


def _moving(model, v=0.0, omega=0.0):
    """At the home pose, rolling at (v, omega) (qvel = S [v, omega])."""
    data = _data(model)
    data.qvel[:] = W.rolling_jacobian(model, data) @ np.array([v, omega])
    mujoco.mj_forward(model, data)
    return data


def test_external_force_decelerates_at_d_v_over_m_v(scene, params):
    d_v = 3.0  # [N] disturbance of eq. 12, applied as -d_v along the heading at the COM
    chassis = scene.body(W.NAMES.chassis).id
    p_site = scene.site(W.NAMES.site_p).id

    def wrench(d):
        h = d.site_xmat[p_site].reshape(3, 3)[:, 0]
        return chassis, np.r_[-d_v * h, 0.0, 0.0, 0.0]

    data = _moving(scene, v=1.0)
    t, v = _simulate(scene, data, T_END, xfrc=wrench, record=_vel(scene))
    w = t > T_SETTLE
    assert v[-1] < 1.0 - 0.1  # it decelerates (sign): 1.2 s at 0.33 m/s^2
    # 2 %: as for the torque tests
    assert _slope(t[w], v[w]) == pytest.approx(-d_v / params.m_v, rel=0.02)
    # Tight: the force acts on the chassis directly (no rolling radius in the path); what is
    # left is tyre creep and the chassis pitch on the casters (measured 4.8e-6); 5e-5.
    assert _slope(t[w], v[w]) == pytest.approx(-d_v / params.m_v, rel=5e-5)


def test_external_torque_decelerates_at_d_w_over_m_w(scene, params):
    d_w = 1.0  # [N m] disturbance of eq. 13, applied as -d_w about +z
    chassis = scene.body(W.NAMES.chassis).id
    data = _moving(scene, omega=1.0)
    t, wz = _simulate(
        scene, data, T_END, xfrc=lambda d: (chassis, [0, 0, 0, 0, 0, -d_w]), record=_gyro_z(scene)
    )
    w = t > T_SETTLE
    assert wz[-1] < 1.0 - 0.1  # it decelerates (sign): 1.2 s at 0.2 rad/s^2
    assert _slope(t[w], wz[w]) == pytest.approx(-d_w / params.m_w, rel=0.02)  # 2 %: as above
    # Tight: a torque on the chassis, no rolling radius; tyre yaw creep only (measured
    # 2.0e-7); 5e-5.
    assert _slope(t[w], wz[w]) == pytest.approx(-d_w / params.m_w, rel=5e-5)


def test_rolling_at_constant_speed_keeps_it(scene):
    # no torque, no disturbance: the model has no rolling resistance (condim 3), so v stays
    data = _moving(scene, v=1.0, omega=0.5)
    t, v = _simulate(scene, data, 1.0, record=_vel(scene))
    # 0.5 %: the tyres' soft contact roll at r - 5 um (0.01 %) and corner with ~1 mm/s creep
    assert np.all(np.abs(v - 1.0) < 0.005)
    # Tight: the start from rigid-rolling qvel settles into the creeping contact within ~1 mm/s
    # (measured max |v - 1| = 3.4e-4 m/s); 1e-3.
    assert np.max(np.abs(v - 1.0)) < 1e-3


# ------------------------------------------------------------------------------------------
# Arena features
# ------------------------------------------------------------------------------------------


def test_gravity_on_the_incline():
    inc = W.Incline(angle_deg=10.0, start=0.5, length=3.0)
    m = W.compile_scene(arena=W.ArenaSpec(incline=inc))
    p = W.reduced_inertia(m)
    x = inc.start + 1.5 * math.cos(inc.alpha)
    data = _data(m, x=x, ground_height=inc.surface_height(x), pitch=inc.alpha)
    t, v = _simulate(m, data, T_END, record=_vel(m))  # body-frame x = along the slope
    w = t > T_SETTLE
    # Gravity's generalized force on the v channel is -m_total g sin(alpha) (the wheels' spin
    # inertia resists but is not pulled): v' = -g sin(alpha) m_total / m_v.
    expected = -G * math.sin(inc.alpha) * float(m.body_mass.sum()) / p.m_v
    assert _slope(t[w], v[w]) == pytest.approx(expected, rel=0.02)  # 2 %: as above
    # Tight: gravity acts on the bodies directly; creep and pitch only (measured 4.7e-6); 5e-5.
    assert _slope(t[w], v[w]) == pytest.approx(expected, rel=5e-5)


def test_robot_drives_onto_the_incline_without_a_step():
    inc = W.Incline(angle_deg=10.0, start=0.5, length=2.0, top_length=0.0, fillet_radius=2.0)
    m = W.compile_scene(arena=W.ArenaSpec(incline=inc))
    data = _moving(m, v=1.0)
    box = m.geom(W.NAMES.prefix + "chassis_collision").id
    p_site = m.site(W.NAMES.site_p).id
    wheel = m.geom(W.NAMES.wheel_right_geom).id
    data.ctrl[:] = 0.3  # [N m]: tau_v = 11.5 N, about what holds ~1 m/s on the 10 deg slope
    height_err, loaded = [], []
    force = np.zeros(6)
    while data.site_xpos[p_site][0] < inc.start + 1.0:  # over the foot fillet, onto the slope
        mujoco.mj_step(m, data)
        assert all(box not in (c.geom1, c.geom2) for c in data.contact[: data.ncon])
        x, _, z = data.site_xpos[p_site]
        # height of P above the surface, along its normal
        height_err.append((z - inc.surface_height(x)) * math.cos(inc.slope_at(x)))
        fw = 0.0
        for i in range(data.ncon):
            if wheel in (data.contact[i].geom1, data.contact[i].geom2):
                mujoco.mj_contactForce(m, data, i, force)
                fw += force[0]
        loaded.append(fw)
        assert data.time < 3.0, "the robot did not climb"
    r = W.wheel_radius(m)
    # 0.5 mm: P rides at r above the surface (tyre sink 9 um; the fillet's chords deviate
    # from the arc by < 0.1 mm), so there is no bump
    assert np.max(np.abs(np.array(height_err) - r)) < 5e-4
    # the sprung caster bogie keeps the wheels loaded across the valley: >= 25 N (60 % of the
    # flat 42 N) on >= 95 % of the steps (chord kinks of the fillet cause short dips)
    assert np.mean(np.array(loaded) > 25.0) > 0.95
    assert [data.warning[i].number for i in range(len(data.warning))] == [0] * len(data.warning)


def test_low_friction_patch_is_flush_and_slippery():
    mu = 0.1
    arena = W.ArenaSpec(low_friction_patch=(0.3, 1.5, -1.0, 1.0, mu))
    m = W.compile_scene(arena=arena)
    data = _moving(m, v=0.5)
    p_site = m.site(W.NAMES.site_p).id
    wheels = {m.geom(W.NAMES.wheel_right_geom).id, m.geom(W.NAMES.wheel_left_geom).id}
    z = []
    frictions = set()
    for _ in range(1500):  # 0.75 m: across the patch's edge at x = 0.3 and onto it
        mujoco.mj_step(m, data)
        z.append(data.site_xpos[p_site][2])
        for c in data.contact[: data.ncon]:
            if wheels & {c.geom1, c.geom2}:
                frictions.add(round(float(c.friction[0]), 6))
            else:  # casters stay frictionless on every floor part (condim 1)
                assert c.dim == 1
    assert data.site_xpos[p_site][0] > 0.5  # on the patch
    assert frictions == {1.0, mu}  # floor, then patch friction
    # 20 um: flush (the seam of coplanar boxes costs a few um at most)
    assert np.ptp(z) < 2e-5
    # on the patch the wheels slip under a torque that would roll on the floor:
    # mu N r = 0.1 * 43 N * 0.052 m = 0.22 N m per wheel
    data.ctrl[:] = 0.5
    for _ in range(300):
        mujoco.mj_step(m, data)
    n = W.NAMES
    v = _sensor(m, data, n.sensors["chassis_vel"])[0]
    v_wheels = W.wheel_radius(m) * _sensor(m, data, n.sensors["wheel_right_vel"])[0]
    assert v_wheels > v + 0.1  # slipping


def test_compile_scene_hands_out_copies_of_one_compile_per_robot_and_arena():
    """The cached compile (wmr.model.compose): each call's model is a fresh copy, equal to an
    uncached compile bit for bit, and edits to one (a payload, an option) reach no other."""
    from wmr.batch.robots import same_model

    spec = W.RobotSpec()
    root = W.build_scene(spec)
    fresh = mujoco.MjModel.from_xml_string(root.to_xml_string(), root.get_assets())
    a, b = W.compile_scene(spec), W.compile_scene(spec)
    assert a is not b and same_model(a, fresh) and same_model(b, fresh)
    a.body_mass[:] += 1.0
    a.opt.timestep = 0.01
    c = W.compile_scene(spec)
    assert same_model(b, fresh) and same_model(c, fresh)
    heavy = W.compile_scene(W.RobotSpec(payload_mass=2.0))  # another key: its own compile
    # the payload is one more body of 2 kg: the total to the round-off of a 7-term sum
    assert heavy.body_mass.sum() == pytest.approx(fresh.body_mass.sum() + 2.0, rel=1e-12)
    with pytest.raises(ConfigError, match="robot: expected a RobotSpec"):
        W.compile_scene({"wheel_radius": 0.05})

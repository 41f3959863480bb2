"""The shared actuator (issue 9): the torque source and the geared DC motor, on both plants.

Closed forms checked: the DC motor's torque-speed line ``c (u - k_e G w)`` and the driver's
range; MuJoCo's native ``dcmotor`` as configured on the compiled scene (bit for bit the scene
compiled with the ``<dcmotor>`` element, and its force against the closed form); the ideal
plant's exact step of ``m x' = F - b x - d(t)`` against a fine ``solve_ivp``; the no-load wheel
speed ``V / (k_e G)`` and the stall torque on both plants; the saturated constant-torque
segment of the torque source. Also the divergences ``tests/test_golden.py`` skips.
"""

from __future__ import annotations

import math
import re
from dataclasses import replace

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from wmr import cli, loop
from wmr import model as M
from wmr.actuators import DC_MOTOR, ActuatorSpec
from wmr.api import Controller
from wmr.errors import ConfigError, DivergedError
from wmr.model.names import ROBOT_PREFIX
from wmr.plants.ideal import IdealPlant
from wmr.plants.mujoco import MujocoPlant, dcmotor_xml
from wmr.scenario import InitialState, PayloadEvent, presets
from wmr.scenario import disturbances as D
from wmr.scenario.params import PAPER_ROBOT

# mujoco is imported inside the tests that use it, after wmr: importing wmr sets MUJOCO_GL=egl
# before MuJoCo reads it (this module is collected first; a mujoco imported at its top would
# leave the render tests of the same session without a backend)

DT = 0.001
R_W, HALF_TRACK, M_V, M_W = PAPER_ROBOT.r, PAPER_ROBOT.R, PAPER_ROBOT.m_v, PAPER_ROBOT.m_w


class Constant(Controller):
    """Commands the same wheel torques every step (the actuator does the rest)."""

    name = "constant"

    def __init__(self, tau_r: float, tau_l: float):
        self.tau = (tau_r, tau_l)

    def compute(self, m):
        return self.tau


def _straight(actuator: ActuatorSpec, duration: float, **changes):
    """tuned-velocity without disturbance: a straight drive for a Constant controller."""
    sc = presets.get("tuned-velocity")
    base = {
        "duration": duration,
        "disturbances": (),
        "actuator": actuator,
        "initial": InitialState(v=0.0, omega=0.0),
    }
    return replace(sc, **{**base, **changes})


# --- the spec -----------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "kwargs, field",
    [
        ({"torque_limit": -1.0}, "actuator.torque_limit"),
        ({"torque_limit": 0.0}, "actuator.torque_limit"),
        ({"torque_limit": math.nan}, "actuator.torque_limit"),
        ({"torque_limit": True}, "actuator.torque_limit"),
        ({"kind": "dc", "current_limit": -2.0}, "actuator.current_limit"),
        ({"kind": "dc", "current_limit": math.nan}, "actuator.current_limit"),
        ({"kind": "servo"}, "actuator.kind"),
        ({"kind": "dc", "resistance": 0.0}, "actuator.resistance"),
        ({"kind": "dc", "gear_ratio": math.nan}, "actuator.gear_ratio"),
        # stall torque c V = 12 x 0.025 / 1 x 2 V = 0.6 N m < the 1.5 N m demanded
        ({"kind": "dc", "supply_voltage": 2.0}, "actuator.supply_voltage"),
        # G k_t I_max = 0.3 x 1 A = 0.3 N m < 1.5 N m
        ({"kind": "dc", "current_limit": 1.0}, "actuator.current_limit"),
        ({"kind": "torque", "gear_ratio": 10.0}, "actuator.gear_ratio"),
    ],
)
def test_bad_actuator_names_the_field(kwargs, field):
    with pytest.raises(ConfigError, match=f"^{re.escape(field)}: ") as info:
        ActuatorSpec(**kwargs)
    assert "\n" not in str(info.value)


def test_unknown_kind_lists_the_kinds():
    with pytest.raises(ConfigError, match="'torque', 'dc'"):
        ActuatorSpec(kind="stepper")


MINIMAL_TOML = """\
name = "bad-motor"
mode = "velocity"
duration = 1.0
[reference]
v = 1.0
[controller]
kp = [5.76, 1.8]
kd = [10.08, 4.2]
[actuator]
"""


@pytest.mark.parametrize(
    "table, field",
    [
        ('kind = "dc"\nsupply_voltage = 2.0', "actuator.supply_voltage"),
        ('kind = "dc"\ncurrent_limit = 1.0', "actuator.current_limit"),
        ("torque_limit = -1.5", "actuator.torque_limit"),
        ("torque_limit = nan", "actuator.torque_limit"),
        ('kind = "servo"', "actuator.kind"),
    ],
)
def test_bad_actuator_in_a_scenario_file_is_one_line_exit_2_nothing_written(
    tmp_path, capsys, table, field
):
    path = tmp_path / "bad.toml"
    path.write_text(MINIMAL_TOML + table + "\n")
    out = tmp_path / "out"
    rc = cli.main(["run", str(path), "--out", str(out)])
    err = capsys.readouterr().err
    assert rc == 2
    assert err.count("\n") == 1 and err.startswith(f"wmr: error: {field}: "), err
    assert not out.exists() and not list(tmp_path.glob(".*"))


def test_dc_scenario_round_trips_through_toml(tmp_path):
    from wmr import scenario

    sc = presets.get("study-low-friction")
    assert sc.actuator == DC_MOTOR
    path = tmp_path / "s.toml"
    path.write_text(scenario.dumps(sc))
    assert scenario.load(path) == replace(sc, plugin_path=())


# --- the DC motor's closed forms ----------------------------------------------------------------


def test_dc_range_is_the_torque_speed_line_clamped():
    """range(w) = [max(c (-V - k_e G w), -T), min(c (V - k_e G w), T)], T = the clamp; past the
    no-load speed only full voltage is left (one torque, braking)."""
    # G k_t I = 0.3 N m/A x 4 A = 1.2 N m: the current limit is the clamp
    spec = ActuatorSpec(kind="dc", current_limit=4.0, torque_limit=math.inf)
    act = spec.build()
    c, kg, volt = spec.motor_gain, spec.emf_gain, spec.supply_voltage
    t_max = spec.gear_ratio * spec.torque_constant * spec.current_limit
    assert t_max == pytest.approx(1.2, rel=1e-15) and spec.stall_torque == t_max
    assert spec.no_load_speed == pytest.approx(80.0, rel=1e-15)  # 24 V / (0.025 x 12)
    for w in np.linspace(-150.0, 150.0, 61):
        lo, hi = act.torque_range(w)
        if abs(w) <= spec.no_load_speed + t_max / (c * kg):
            assert hi == min(c * (volt - kg * w), t_max)
            assert lo == max(c * (-volt - kg * w), -t_max)
        else:  # beyond: the current limit cannot be kept even at +-V
            assert lo == hi == (c * (volt - kg * w) if w > 0 else c * (-volt - kg * w))
    assert act.torque_range(spec.no_load_speed)[1] == pytest.approx(0.0, abs=1e-14)


@pytest.mark.parametrize("w", [0.0, 17.0, -33.0, 70.0, 95.0])
def test_dc_driver_voltage_gives_the_applied_torque(w):
    """Inside the range the command is applied exactly and the voltage u = tau / c + k_e G w
    gives it on the motor's line (to rounding); outside, the bound is applied, u at the
    supply when the voltage limits."""
    spec = ActuatorSpec(kind="dc", torque_limit=math.inf)
    act = spec.build()
    lo, hi = act.torque_range(w)
    for tau in np.linspace(-10.0, 10.0, 41):
        u_r, u_l, a_r, a_l = act.drive(tau, -tau, w, w)
        assert a_r == min(max(tau, lo), hi) and a_l == min(max(-tau, lo), hi)
        for u, a in ((u_r, a_r), (u_l, a_l)):
            assert abs(u) <= spec.supply_voltage
            # c u and c k_e G w are ~ 7 N m: rounding ~ 1e-15 x 7 each
            assert act.applied_torque(u, w) == pytest.approx(a, abs=1e-13)
        if tau > hi:
            assert u_r == pytest.approx(spec.supply_voltage, rel=1e-15)


def _scene_with_dcmotor_elements(spec):
    """The default scene compiled with MuJoCo's ``<dcmotor>`` elements in place of the motors
    (dm_control's schema has no dcmotor element: the XML text is edited)."""
    import mujoco

    root = M.build_scene()
    xml = root.to_xml_string()
    motors = re.findall(r'<motor name="([^"]+)"[^>]*joint="([^"]+)"[^>]*/>', xml)
    assert len(motors) == 2
    for name, joint in motors:
        xml = re.sub(
            rf'<motor name="{re.escape(name)}"[^>]*/>', dcmotor_xml(spec, joint, name), xml
        )
    return mujoco.MjModel.from_xml_string(xml, root.get_assets())


def _dof(plant, joint: str) -> int:
    """The velocity index of robot.xml's hinge ``joint`` in the plant's compiled scene."""
    return int(plant.model.joint(ROBOT_PREFIX + joint).dofadr[0])


def test_mujoco_dc_motor_is_the_native_dcmotor_bit_for_bit():
    """The plant configures the compiled model's actuators; the same scene compiled with the
    <dcmotor> element steps bit-identically (k_t != k_e exercises the constant mapping)."""
    import mujoco

    spec = ActuatorSpec(kind="dc", torque_constant=0.03)
    plant = MujocoPlant(M.compile_scene(), DT, actuator=spec)
    native = _scene_with_dcmotor_elements(spec)
    plant.reset((0.0, 0.0, 0.0), 0.0, 0.0)
    m1, d1 = plant.model, plant.data
    d2 = mujoco.MjData(native)
    d2.qpos[:] = d1.qpos
    d2.qvel[:] = d1.qvel
    for k in range(400):
        u = spec.supply_voltage * math.sin(0.013 * k)
        d1.ctrl[:] = (u, 0.7 * u)
        d2.ctrl[:] = (u, 0.7 * u)
        mujoco.mj_step(m1, d1)
        mujoco.mj_step(native, d2)
    assert np.array_equal(d1.qpos, d2.qpos) and np.array_equal(d1.qvel, d2.qvel)
    assert abs(d1.qvel[_dof(plant, "wheel_right")]) > 10.0  # the wheels did turn


def test_mujoco_dc_torque_speed_curve_is_the_closed_form():
    """MuJoCo's wheel torque at voltage u and wheel speed w equals c (u - k_e G w): stall
    torque c V at w = 0, zero at the no-load speed, braking beyond."""
    import mujoco

    spec = ActuatorSpec(
        kind="dc", torque_constant=0.03, back_emf_constant=0.02, torque_limit=math.inf
    )
    plant = MujocoPlant(M.compile_scene(), DT, actuator=spec)
    plant.reset((0.0, 0.0, 0.0), 0.0, 0.0)
    m, d = plant.model, plant.data
    dof_r, dof_l = _dof(plant, "wheel_right"), _dof(plant, "wheel_left")
    c, kg, volt = spec.motor_gain, spec.emf_gain, spec.supply_voltage
    for u in (volt, 0.4 * volt, -volt):
        for w in (0.0, 25.0, spec.no_load_speed, 1.3 * spec.no_load_speed, -40.0):
            d.qvel[dof_r] = w
            d.qvel[dof_l] = -w
            d.ctrl[:] = (u, u)
            mujoco.mj_forward(m, d)
            # terms of ~10 N m: 1e-12 is ~100 ulp of rounding in MuJoCo's and our arithmetic
            assert d.qfrc_actuator[dof_r] == pytest.approx(c * (u - kg * w), abs=1e-12)
            assert d.qfrc_actuator[dof_l] == pytest.approx(c * (u + kg * w), abs=1e-12)
    d.qvel[dof_r] = 0.0
    d.ctrl[m.actuator(ROBOT_PREFIX + "right").id] = volt
    mujoco.mj_forward(m, d)
    assert d.qfrc_actuator[dof_r] == pytest.approx(spec.stall_torque, rel=1e-14)  # c V


# --- the ideal plant's exact DC step ------------------------------------------------------------

EVERY_KIND = (
    D.Sinusoid(channel="v", amplitude=0.5, frequency_hz=20.0, phase_deg=10.0),
    D.Step(channel="v", amplitude=2.0, time=0.0105, end=0.0302),
    D.Ramp(channel="omega", slope=3.0, time=0.0037, end=0.0451),
    D.Constant(channel="omega", amplitude=0.1),
    D.Random(channel="omega", rms=0.3, seed=1, components=4),
)


@pytest.mark.parametrize(
    "dist", [EVERY_KIND, presets.PAPER_DISTURBANCE], ids=["every-kind", "paper"]
)
def test_ideal_dc_step_matches_a_fine_ode_solution(dist):
    """Random held voltages, every disturbance kind (steps and a ramp switching inside steps,
    a multisine; and the paper's one sinusoid per channel, a code path of its own) and a
    payload event: v and omega equal solve_ivp's of m x' = F - b x - d(t) to its own
    accuracy; theta too (exact sum of the steps' turns); x, y within the arc step's O(h^3)
    local error."""
    spec = DC_MOTOR
    event = PayloadEvent(time=0.025, mass=3.0)
    plant = IdealPlant(PAPER_ROBOT, DT, dist, events=(event,), actuator=spec)
    pose0, v0, w0 = (0.2, -0.1, 0.3), 0.5, 0.2
    plant.reset(pose0, v0, w0)
    n = 60
    volts = np.random.default_rng(0).uniform(-24.0, 24.0, (n, 2))
    got = []
    for k in range(n):
        plant.step(*volts[k])
        got.append((plant.v, plant.omega, plant.x, plant.y, plant.theta))
    got = np.array(got)

    sig_v, sig_w = D.split_channels(dist)
    c = spec.motor_gain
    b_v, b_w = spec.channel_damping(R_W, HALF_TRACK)
    k_event = math.ceil(event.time / DT - 1e-9)

    def rhs(t, z, u, m_v):
        v, w, _, _, th = z
        f_v = c * (u[0] + u[1]) / R_W
        f_w = c * HALF_TRACK * (u[0] - u[1]) / R_W
        return [
            (f_v - b_v * v - sig_v.value(t)) / m_v,
            (f_w - b_w * w - sig_w.value(t)) / M_W,
            v * math.cos(th),
            v * math.sin(th),
            w,
        ]

    z = [v0, w0, *pose0]
    ref = []
    for k in range(n):
        m_v = M_V + (event.mass if k >= k_event else 0.0)
        sol = solve_ivp(
            rhs,
            (k * DT, (k + 1) * DT),
            z,
            args=(volts[k], m_v),
            method="DOP853",
            rtol=1e-13,
            atol=1e-15,
        )
        z = sol.y[:, -1]
        ref.append(z)
    ref = np.array(ref)
    # DOP853 at rtol 1e-13 over 60 steps: ~1e-12 accumulated on values of order 1
    assert np.max(np.abs(got[:, 0] - ref[:, 0])) < 1e-11
    assert np.max(np.abs(got[:, 1] - ref[:, 1])) < 1e-11
    assert np.max(np.abs(got[:, 4] - ref[:, 4])) < 1e-11
    # the arc step is exact for constant (v, omega); with them changing its local error is
    # ~ h^3 (|v'| |omega| + |v| |omega'|): summed over the run, the bound on x, y
    v, w = got[:, 0], got[:, 1]
    dv, dw = np.abs(np.diff(np.r_[v0, v])) / DT, np.abs(np.diff(np.r_[w0, w])) / DT
    bound = np.sum(DT**3 * (dv * np.abs(w) + np.abs(v) * dw))
    err_xy = np.max(np.hypot(got[:, 2] - ref[:, 2], got[:, 3] - ref[:, 3]))
    assert err_xy < bound, (err_xy, bound)


def test_torque_source_on_the_ideal_plant_is_a_saturated_constant_torque_segment():
    """A 10 N m command against the 1.5 N m limit, with a constant drag d_v = 2 N and a
    turning command: v(t) = v0 + (2 L / r - d) t / m_v, omega(t) = (2 L R / r) t / m_w, and the
    heading their integral, exactly (to rounding); commanded and applied recorded apart."""
    limit, drag, v0 = 1.5, 2.0, 0.3
    for tau_l, turn in ((10.0, 0.0), (-10.0, 1.0)):
        sc = _straight(
            ActuatorSpec(torque_limit=limit),
            2.0,
            disturbances=(D.Constant(channel="v", amplitude=drag),),
            initial=InitialState(v=v0, omega=0.0),
        )
        tr = loop.run(sc, "ideal", controller=Constant(10.0, tau_l))
        t = tr["t"]
        a_v = ((1.0 + (tau_l > 0)) * limit / R_W * (1 - turn) - drag) / M_V
        a_w = turn * 2.0 * limit * HALF_TRACK / R_W / M_W
        assert np.all(tr["tau_r"] == 10.0) and np.all(tr["tau_l"] == tau_l)
        assert np.all(tr["tau_r_applied"] == limit)
        assert np.all(tr["tau_l_applied"] == math.copysign(limit, tau_l))
        # values up to ~10: 1e-12 is rounding accumulated over 2000 exact steps
        assert np.max(np.abs(tr["v"] - (v0 + a_v * t))) < 1e-12
        assert np.max(np.abs(tr["omega"] - a_w * t)) < 1e-12
        assert np.max(np.abs(tr["theta"] - 0.5 * a_w * t * t)) < 1e-12
        if not turn:
            assert np.max(np.abs(tr["x"] - (v0 * t + 0.5 * a_v * t * t))) < 1e-12


# --- no-load speed and stall torque on both plants ----------------------------------------------


@pytest.mark.parametrize("plant", ["ideal", "mujoco"])
def test_dc_motor_reaches_the_no_load_speed(plant):
    """Full voltage on both wheels (the command far beyond the range): the wheels run up to
    V / (k_e G) = 80 rad/s, where the torque is zero. The first step applies the stall torque
    (the driver's 1.5 N m clamp), then the torque falls along the motor's line."""
    spec = DC_MOTOR
    sc = _straight(spec, 2.0, initial=InitialState(v=0.0, omega=0.0, pose=(-5.0, 0.0, 0.0)))
    tr = loop.run(sc, plant, controller=Constant(100.0, 100.0))
    assert tr["tau_r_applied"][0] == spec.stall_torque == 1.5
    if plant == "ideal":
        w_r = (tr["v"] + HALF_TRACK * tr["omega"]) / R_W
        w_l = (tr["v"] - HALF_TRACK * tr["omega"]) / R_W
        # from the first step the voltage limits (applied below the clamp) u = V is held for
        # good: v approaches V r / (k_e G) as exp(-t b_v / m_v), exactly
        k0 = int(np.argmax(tr["tau_r_applied"] < 1.5))
        assert 400 < k0 < 600  # ~0.5 s at 6.4 m/s^2 up to 63 rad/s, where c (V - k_e G w) = 1.5
        a = spec.channel_damping(R_W, HALF_TRACK)[0] / M_V
        t = tr["t"][k0:] - tr["t"][k0]
        w_nl = spec.no_load_speed
        expect = w_nl + (w_r[k0] - w_nl) * np.exp(-a * t)
        assert np.max(np.abs(w_r[k0:] - expect)) < 1e-9  # rounding over 1500 exact steps
        assert np.max(np.abs(tr["omega"])) == 0.0  # both wheels alike: no turn
        tol = 1e-5  # what is left at 2 s: 17 rad/s x exp(-1.49 s / 0.135 s) / 80 = 3.5e-6
    else:
        w_r, w_l = tr["wheel_speed_r"], tr["wheel_speed_l"]
        tol = 0.01  # the issue's 1 %: contact creep and the tyres' compliance
    assert abs(w_r[-1] / spec.no_load_speed - 1.0) < tol
    assert abs(w_l[-1] / spec.no_load_speed - 1.0) < tol
    # applied torque at each step is the motor's line at that step's speed, clamped
    line = np.minimum(spec.motor_gain * (spec.supply_voltage - spec.emf_gain * w_r), 1.5)
    assert np.max(np.abs(tr["tau_r_applied"] - line)) < 1e-12
    assert abs(tr["tau_r_applied"][-1]) < 0.01 * spec.stall_torque


@pytest.mark.parametrize("plant", ["ideal", "mujoco"])
def test_dc_motor_stall_torque_without_a_clamp(plant):
    """torque_limit = inf: the stall torque is the voltage's, c V = 0.3 N m/V x 24 V = 7.2 N m;
    on MuJoCo the native actuator's force at rest is the same."""
    spec = ActuatorSpec(kind="dc", torque_limit=math.inf)
    assert spec.stall_torque == pytest.approx(7.2, rel=1e-15)
    sc = _straight(spec, DT)  # one step, from rest
    p = MujocoPlant.from_scenario(sc) if plant == "mujoco" else plant
    tr = loop.run(sc, p, controller=Constant(100.0, 100.0))
    assert tr["tau_r_applied"][0] == spec.stall_torque
    if plant == "mujoco":
        # after the step, qfrc_actuator holds MuJoCo's force at its start (w = 0): mj_step2
        # computes the actuation, the plant's mj_step1 then only the new kinematics
        for dof in (_dof(p, "wheel_right"), _dof(p, "wheel_left")):
            assert p.data.qfrc_actuator[dof] == pytest.approx(7.2, rel=1e-14)
    else:  # v(h) = (F / b_v)(1 - exp(-h b_v / m_v)), F = 2 c V / r
        b_v = spec.channel_damping(R_W, HALF_TRACK)[0]
        f = 2.0 * 7.2 / R_W
        assert tr["v"][1] == pytest.approx(f / b_v * -math.expm1(-DT * b_v / M_V), rel=1e-13)


def test_applied_torque_is_the_driver_on_the_recorded_speeds():
    """Both plants record the commanded and the applied torque; the applied one is the
    driver's clip of the command at each step's measured wheel speed, bit for bit."""
    sc = replace(presets.get("study-low-friction"), duration=4.0)
    act = sc.actuator.build()
    for plant in ("ideal", "mujoco"):
        tr = loop.run(sc, plant)
        if plant == "ideal":
            w_r = (tr["v"] + HALF_TRACK * tr["omega"]) / R_W
            w_l = (tr["v"] - HALF_TRACK * tr["omega"]) / R_W
        else:
            w_r, w_l = tr["wheel_speed_r"], tr["wheel_speed_l"]
        for k in range(0, len(tr), 7):
            _, _, a_r, a_l = act.drive(tr["tau_r"][k], tr["tau_l"][k], w_r[k], w_l[k])
            if plant == "mujoco":  # exact: the same floats went in
                assert (a_r, a_l) == (tr["tau_r_applied"][k], tr["tau_l_applied"][k])
            else:  # the ideal plant's wheel speeds, recomputed from v, omega: to rounding
                assert a_r == pytest.approx(tr["tau_r_applied"][k], abs=1e-12)


# --- what the golden tests skip: the runs that diverge, or no longer do --------------------------


def test_paper_ramp_with_the_papers_unlimited_torques_tips_over_on_mujoco():
    """The ramp v_d = t, omega_d = 0.5 t asks for more centripetal acceleration than mu g from
    t = 4.5 s; with the paper's unlimited torque source the MuJoCo robot tips over at 5.56 s
    (the ramp is not drivable: honest, kept). The partial trace is finite and ends before."""
    sc = presets.get("paper-ramp").with_duration(6.0)
    assert sc.actuator == presets.PAPER_ACTUATOR
    with pytest.raises(DivergedError, match="tipped over") as info:
        loop.run(sc, "mujoco")
    exc = info.value
    assert 5.5 < exc.time < 5.6
    tr = exc.trace
    assert all(np.all(np.isfinite(tr[k])) for k in tr.names)
    assert tr["t"][-1] <= exc.time
    assert np.max(np.abs(tr["tau_r"])) > 10.0  # 7x what the robot's motors have
    assert np.array_equal(tr["tau_r"], tr["tau_r_applied"])  # nothing limits it


def test_study_low_friction_with_the_dc_motor_bounds_the_spin_on_mujoco():
    """With a 1.5 N m torque source the wheels on the mu = 0.05 patch spin up to ~6,000 rad/s
    and the robot, launched off the patch, tips over at 3.88 s (golden case). With the DC
    motor the spin is bounded by its no-load speed (the ground never drives the wheels past
    it here: 1 % for the creep) and the run completes, whatever the controller. The robot
    crosses the patch traction-limited (v falls to ~0.5 m/s); after it, the aware controller
    (the study's) is back on the reference without overshoot, while eq. 22 as it is, its
    integral wound up on the patch, overshoots to ~2 m/s to make up the lost distance."""
    sc = presets.get("study-low-friction")
    assert sc.actuator.kind == "dc" and sc.controller.anti_windup == "back-calculation"
    peak_after = {}
    for aw in ("back-calculation", "none"):
        tr = loop.run(replace(sc, controller=replace(sc.controller, anti_windup=aw)), "mujoco")
        spin = max(np.max(np.abs(tr["wheel_speed_r"])), np.max(np.abs(tr["wheel_speed_l"])))
        assert 0.9 * sc.actuator.no_load_speed < spin <= 1.01 * sc.actuator.no_load_speed
        on_patch = (tr["x"] > 2.1) & (tr["x"] < 3.9)
        assert np.min(tr["slip_v"][on_patch]) < -3.0  # the wheels spin ~3 m/s faster than P
        after = tr["x"] > 4.2
        assert np.count_nonzero(after) > 1000
        peak_after[aw] = np.max(tr["v"][after])
        if aw == "back-calculation":
            assert np.max(np.abs(tr["slip_v"][after])) < 0.01  # measured 2.3e-3 m/s
            assert abs(tr["v"][-1] - 1.0) < 0.05  # measured 1.022 m/s at 7 s, rising to it
    assert peak_after["back-calculation"] < 1.1 and peak_after["none"] > 1.5


# --- the spec's validation and records, the torque source, the DC drive past no-load ----------


def test_limits_refuse_non_numbers_and_take_any_positive_float():
    """torque_limit / current_limit: a string, a bool, NaN, an int beyond a float, 0 are
    refused with the field named; 0.5 (below 1) and an int are taken, as floats."""
    for bad, msg in (
        ("1", "expected a number > 0 (or inf), got '1'"),
        (True, "expected a number > 0 (or inf), got True"),
        (math.nan, "expected a number > 0 (or inf), got nan"),
        (10**400, "100000...000 (401 digits) is beyond the range of a float"),
        (0.0, "must be > 0 (inf: unlimited), got 0.0"),
    ):
        with pytest.raises(ConfigError) as err:
            ActuatorSpec(torque_limit=bad)
        assert str(err.value) == f"actuator.torque_limit: {msg}"
    with pytest.raises(ConfigError, match=r"^actuator\.current_limit: expected a number"):
        ActuatorSpec(kind="dc", current_limit="2")
    half = ActuatorSpec(torque_limit=0.5)
    assert half.torque_limit == 0.5 and half.build().torque_range() == (-0.5, 0.5)
    ints = ActuatorSpec(kind="dc", torque_limit=1, current_limit=100)
    assert type(ints.torque_limit) is float and type(ints.current_limit) is float
    with pytest.raises(ConfigError) as err:
        ActuatorSpec(kind="dc", supply_voltage=0)
    assert str(err.value) == "actuator.supply_voltage: must be > 0, got 0.0"


def test_a_clamp_the_motor_reaches_exactly_is_accepted():
    """torque_limit equal to the stall torque c V and to G k_t I_max is reachable (dyadic
    constants: c = 8 * 0.125 / 1 = 1 and both products are exactly 1.5)."""
    spec = ActuatorSpec(
        kind="dc",
        gear_ratio=8.0,
        torque_constant=0.125,
        resistance=1.0,
        supply_voltage=1.5,
        current_limit=1.5,
        torque_limit=1.5,
    )
    assert spec.stall_torque == 1.5


def test_spec_records_and_channel_damping():
    """as_dict holds the fields of the kind, metadata writes inf as "inf" and adds the DC
    motor's stall torque and no-load speed; the torque source has no back-EMF damping, the
    DC motor b_w = b_v R^2."""
    torque = ActuatorSpec(torque_limit=math.inf)
    assert torque.as_dict() == {"kind": "torque", "torque_limit": math.inf}
    assert torque.build().metadata() == {"kind": "torque", "torque_limit": "inf"}
    assert torque.channel_damping(R_W, HALF_TRACK) == (0.0, 0.0)
    dc = ActuatorSpec(kind="dc", current_limit=8.0)  # G k_t I_max = 2.4 N m >= 1.5
    fields = {
        "kind": "dc",
        "torque_limit": 1.5,
        "gear_ratio": 12.0,
        "torque_constant": 0.025,
        "back_emf_constant": 0.025,
        "resistance": 1.0,
        "supply_voltage": 24.0,
        "current_limit": 8.0,
    }
    assert dc.as_dict() == fields
    assert list(dc.as_dict()) == list(fields)  # as a user writes [actuator]: kind first
    meta = ActuatorSpec(kind="dc").build().metadata()
    assert meta == {
        **fields,
        "current_limit": "inf",
        "stall_torque": 1.5,
        "no_load_speed": ActuatorSpec(kind="dc").no_load_speed,
    }
    assert meta["no_load_speed"] == pytest.approx(80.0, rel=1e-15)  # V / (k_e G) = 24 / 0.3
    b_v, b_w = dc.channel_damping(R_W, HALF_TRACK)
    # 2 c k_e G / r^2 = 2 * 0.3 * 0.3 / r^2; the products in another order: 1e-15 relative
    assert b_v == pytest.approx(0.18 / R_W**2, rel=1e-15)
    assert b_w == pytest.approx(b_v * HALF_TRACK**2, rel=1e-15)


def test_torque_source_clips_to_its_limit_and_applies_the_rest():
    """The torque source applies a command within +-torque_limit as it is and clips one
    beyond, per wheel, whatever the wheel speed; its input is the torque; applied_torque of an
    input is the input."""
    act = ActuatorSpec(torque_limit=1.5).build()
    cases = [(0.7, -0.3), (2.0, -0.2), (0.2, -9.0), (-4.0, 3.0), (1.5, -1.5)]
    for tau_r, tau_l in cases:
        a_r, a_l = (max(-1.5, min(1.5, t)) for t in (tau_r, tau_l))
        assert act.drive(tau_r, tau_l, 40.0, -40.0) == (a_r, a_l, a_r, a_l)
    assert act.applied_torque(0.7, 50.0) == 0.7
    assert act.torque_range(1e3) == (-1.5, 1.5)


@pytest.mark.parametrize("tmax", [1.5, 0.5])
def test_dc_drive_past_the_no_load_speed_applies_the_full_voltage_torque(tmax):
    """Past the no-load speed V / (k_e G) (a wheel driven by the ground) the only torque is
    the one at full voltage nearest zero, c (-+V - k_e G w): drive applies it for any command,
    on each wheel, and torque_range says so (lo == hi), for a clamp above and below 1 N m."""
    spec = ActuatorSpec(kind="dc", torque_limit=tmax)
    act = spec.build()
    c, kg, volt = spec.motor_gain, spec.emf_gain, spec.supply_voltage
    w0 = spec.no_load_speed
    for w in (1.5 * w0, -1.5 * w0):
        only = c * (volt - kg * w) if w > 0 else c * (-volt - kg * w)
        # -+12 V past the supply by 0.5 w0: |only| = c V / 2 = 3.6 N m, beyond either clamp
        assert act.torque_range(w) == (only, only) and abs(only) > tmax
        for tau in (-5.0, 0.0, 5.0):
            u_r, u_l, a_r, a_l = act.drive(tau, tau, w, w)
            assert (a_r, a_l) == (only, only)
            assert abs(u_r) == abs(u_l) == volt
        # one wheel past it, the other at rest within its range
        u_r, u_l, a_r, a_l = act.drive(tau, 0.25 * tmax, w, 0.0)
        assert (a_r, a_l) == (only, 0.25 * tmax)


def test_dc_torque_range_at_rest_by_default():
    """torque_range() is the range at rest: +-c V without a clamp (7.2 N m), which any wheel
    speed would lower."""
    spec = ActuatorSpec(kind="dc", torque_limit=math.inf)
    cv = spec.motor_gain * spec.supply_voltage
    assert spec.build().torque_range() == (-cv, cv)
    assert spec.build().torque_range(1.0)[1] < cv

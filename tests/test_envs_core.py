"""wmr.envs.core and its Gymnasium / dm_env faces, against closed forms: the observation is the
loop's Measurement (never the true disturbance), the action box is the actuator's torque range,
the reward's closed form per step, the episode ends, the noise seeds, and one-line errors naming
the field and the valid choices. Short episodes on the ideal plant (the MuJoCo twins are in
test_envs.py)."""

from __future__ import annotations

import math
import sys
from dataclasses import replace
from decimal import Decimal
from fractions import Fraction

import numpy as np
import pytest

from wmr import loop
from wmr.api import MEASUREMENT_FIELDS
from wmr.envs import core as C
from wmr.envs import spaces as Sp
from wmr.errors import ConfigError, one_line
from wmr.scenario import presets

gym = pytest.importorskip("gymnasium")
import dm_env  # noqa: E402

from wmr.envs import ENV_IDS, make_dm, register  # noqa: E402
from wmr.envs.dm import WmrDmEnv  # noqa: E402
from wmr.envs.gym_env import WmrEnv  # noqa: E402

VEL = ("v_ref", "omega_ref", "v_ref_rate", "omega_ref_rate")
TRAJ = ("x_r", "y_r", "theta_r", "v_r", "omega_r", "x_e", "y_e", "theta_e")
COMMON = (
    "t",
    "v",
    "omega",
    "x",
    "y",
    "theta",
    "wheel_speed_r",
    "wheel_speed_l",
    "tau_r_applied",
    "tau_l_applied",
)


def _sc(name="tuned-velocity", duration=0.02, **noise):
    sc = presets.get(name).with_duration(duration)
    return replace(sc, noise=replace(sc.noise, **noise)) if noise else sc


def _wave(k):  # an action sequence that is neither constant nor symmetric between the wheels
    return np.array([0.3 + 0.1 * np.sin(k), -0.2 + 0.05 * k])


# --- the observation --------------------------------------------------------------------------


def test_observation_fields_are_the_measurement_fields_of_each_mode():
    assert Sp.observation_fields("velocity") == COMMON + VEL
    assert Sp.observation_fields("trajectory") == COMMON + TRAJ
    # every one a Measurement field; no disturbance (d_v, d_w are not in a Measurement)
    assert set(COMMON + VEL + TRAJ) <= set(MEASUREMENT_FIELDS)
    assert not {"d_v", "d_w"} & set(MEASUREMENT_FIELDS)


@pytest.mark.parametrize("name", ["tuned-velocity", "tuned-circle"])
def test_observation_is_the_loops_measurement_and_decodes_back(name):
    """Each step's observation is the loop's Measurement, field by field, bit for bit;
    measurement_from rebuilds it (step included) from the vector alone, for the Gymnasium
    environment (through .unwrapped) and the dm_env one (its .core)."""
    sc = _sc(name, v=1e-3, omega=2e-4, seed=5)
    env = WmrEnv(sc, "ideal", randomize_noise=False)
    dm = WmrDmEnv(sc, "ideal", randomize_noise=False)
    obs, info = env.reset()
    ts = dm.reset()
    assert set(info) == {"t", "step", "d_v", "d_w"}  # reset's info: no error2 yet
    for k in range(6):
        m = env.core.measurement
        for e, o in ((env, obs), (dm, ts.observation)):
            back = Sp.measurement_from(o, e)
            for f in ("step", *COMMON, *VEL, *TRAJ):  # bit for bit (NaN: the other mode's)
                a, b = getattr(back, f), getattr(m, f)
                assert a == b or (a != a and b != b), f
            assert type(back.step) is int and back.step == m.step == k
            assert (back.dt, back.robot, back.mode) == (sc.control_dt, m.robot, sc.mode)
            assert back.actuator is (env if e is env else dm).core.plant.actuator
        assert np.array_equal(obs, [getattr(m, f) for f in Sp.observation_fields(sc.mode)])
        with pytest.raises(ValueError):  # a vector of another length is no observation
            Sp.measurement_from(obs[:-1], env)
        other = Sp.measurement_from(obs, env)
        other.x = 123.0  # observation(m) of another Measurement: that one's fields
        assert env.core.observation(other)[3] == 123.0 != env.core.observation()[3]
        obs = env.step(_wave(k))[0]
        ts = dm.step(_wave(k))
        assert np.array_equal(obs, ts.observation)
    env.close()
    dm.close()


def test_measurement_from_a_made_environment_reads_through_its_wrappers():
    """gym.make wraps the environment (no .core on the wrappers): measurement_from finds the
    core through .unwrapped."""
    env = gym.make("wmr/VelocityTracking-v0", plant="ideal", overrides={"duration": 0.01})
    obs, _ = env.reset(seed=0)
    obs = env.step(np.array([0.2, 0.1]))[0]
    m = Sp.measurement_from(obs, env)
    assert (m.step, m.t, m.v) == (1, 0.001, env.unwrapped.core.measurement.v)
    env.close()


def test_observation_carries_measured_velocities_not_the_true_ones():
    """With noise the observed v, omega are the trace's v_meas, omega_meas; the true v, omega
    (and the disturbance) are never observed."""
    sc = _sc("tuned-velocity", v=1e-2, omega=1e-2, seed=3)
    env = WmrEnv(sc, "ideal", randomize_noise=False)
    obs = [env.reset()[0]]
    truncated = False
    k = 0
    while not truncated:
        o, _, _, truncated, _ = env.step(_wave(k))
        obs.append(o)
        k += 1
    tr = env.trace()
    obs = np.array(obs)
    f = Sp.observation_fields("velocity")
    assert np.array_equal(obs[:, f.index("v")], tr["v_meas"])
    assert np.array_equal(obs[:, f.index("omega")], tr["omega_meas"])
    assert not np.array_equal(obs[:, f.index("v")], tr["v"])
    assert np.array_equal(obs[:, f.index("x")], tr["x"])
    env.close()


# --- the action -------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "actuator, box",
    [
        ({"torque_limit": 1.5}, (-1.5, 1.5)),
        ({"torque_limit": 0.25}, (-0.25, 0.25)),
        ({"torque_limit": 25.0}, (-25.0, 25.0)),  # the actuator's own range, past +-10 N m
        ({"torque_limit": math.inf}, (-C.UNLIMITED_TORQUE_BOX, C.UNLIMITED_TORQUE_BOX)),
        # the DC motor at stall: G k_t V / R_w = 12 * 0.025 * 24 / 1 = 7.2 N m, clamped to 1.5
        ({"kind": "dc"}, (-1.5, 1.5)),
        ({"kind": "dc", "torque_limit": math.inf}, (-7.2, 7.2)),
    ],
)
def test_action_box_is_the_actuators_torque_range(actuator, box):
    sc = _sc()
    sc = replace(sc, actuator=replace(sc.actuator, **actuator))
    env = WmrEnv(sc, "ideal")
    assert C.UNLIMITED_TORQUE_BOX == 10.0
    space = env.action_space
    assert space.shape == (2,) and space.dtype == np.float64
    # 4e-15: the DC stall torque 12 * 0.025 * 24 is 7.200000000000001 in floats (one ulp);
    # every other bound is exact
    assert np.allclose(space.low, box[0], rtol=0, atol=4e-15)
    assert np.allclose(space.high, box[1], rtol=0, atol=4e-15)
    spec = WmrDmEnv(sc, "ideal").action_spec()
    assert np.array_equal(np.broadcast_to(spec.minimum, (2,)), space.low)
    assert np.array_equal(np.broadcast_to(spec.maximum, (2,)), space.high)
    assert spec.name == "wheel_torques" and spec.dtype == np.float64
    obs_space = env.observation_space
    assert obs_space.shape == (14,) and obs_space.dtype == np.float64
    assert np.all(obs_space.low == -np.inf) and np.all(obs_space.high == np.inf)
    env.close()


def test_action_space_is_fixed_at_construction():
    """A reset whose scenario keys change the torque limit rebuilds the plant, not the space
    (vector environments forbid reassigning it): the same Box object with the same bounds;
    the episode's actuator clips an action of the base box to its own 0.5 N m."""
    env = WmrEnv(_sc(), "ideal", randomize_noise=False)
    space = env.action_space
    plant = env.core.plant
    env.reset(options={"scenario": {"actuator.torque_limit": 0.5}})
    assert env.core.plant is not plant  # other physics: another plant
    assert env.action_space is space
    assert np.array_equal(space.low, [-1.5, -1.5]) and np.array_equal(space.high, [1.5, 1.5])
    f = Sp.observation_fields("velocity")
    obs = env.step(np.array([1.2, -0.3]))[0]
    assert (obs[f.index("tau_r_applied")], obs[f.index("tau_l_applied")]) == (0.5, -0.3)
    env.reset()
    assert env.action_space is space and np.array_equal(space.high, [1.5, 1.5])
    kept = env.core.plant
    env.reset(options={"scenario": {"noise.v": 1e-3}})  # same physics: the same plant
    assert env.core.plant is kept and env.action_space is space
    env.close()


def test_actions_beyond_the_box_reach_the_actuator_which_clips():
    """The torque source clips to +-1.5 N m: a 5 N m action is applied as 1.5 (and the reward's
    torque cost is that of the applied torque), an action inside is applied as sent."""
    env = WmrEnv(_sc(), "ideal", randomize_noise=False, torque_weight=0.0)
    env.reset()
    f = Sp.observation_fields("velocity")
    obs = env.step(np.array([5.0, -0.7]))[0]
    assert (obs[f.index("tau_r_applied")], obs[f.index("tau_l_applied")]) == (1.5, -0.7)
    obs = env.step([[-9.0], [0.2]])[0]  # any shape of two numbers
    assert (obs[f.index("tau_r_applied")], obs[f.index("tau_l_applied")]) == (-1.5, 0.2)
    obs = env.step([Decimal("0.5"), Fraction(1, 4)])[0]  # any real numbers: as floats
    assert (obs[f.index("tau_r_applied")], obs[f.index("tau_l_applied")]) == (0.5, 0.25)
    assert type(env.core.last[0]) is float
    for bad in (np.zeros(3), [1.0], np.zeros((2, 2))):
        with pytest.raises(ConfigError) as e:
            env.step(bad)
        assert str(e.value) == (
            "action: expected two real numbers (tau_r, tau_l) [N m], each within [-1.5, 1.5] "
            f"(beyond, the actuator clips); got shape {np.shape(bad)}: {one_line(repr(bad))}"
        )
    env.close()


# --- the reward and the episode ends ----------------------------------------------------------


@pytest.mark.parametrize("name", ["tuned-velocity", "tuned-circle"])
@pytest.mark.parametrize("weight", [0.0, 0.37])
def test_reward_closed_form_per_step_from_the_trace(name, weight):
    """Step k's reward is ``-dt (error2 + w (tau_r_a^2 + tau_l_a^2))`` of sample k (the state
    the action led to, true velocities), error2 of info; the same numbers in the same order of
    operations: exact."""
    sc = _sc(name, v=1e-2, omega=1e-2, seed=2)
    env = WmrEnv(sc, "ideal", randomize_noise=False, torque_weight=weight)
    _, info0 = env.reset()
    assert "error2" not in info0 and (info0["t"], info0["step"]) == (0.0, 0)
    rewards, infos, obs = [], [], []
    truncated = False
    k = 0
    while not truncated:
        o, r, terminated, truncated, info = env.step(_wave(k))
        assert not terminated and type(r) is float
        rewards.append(r)
        infos.append(info)
        obs.append(o)
        k += 1
    tr = env.trace()
    if name == "tuned-velocity":  # true velocities, not the noisy ones the agent sees
        f = Sp.observation_fields("velocity")
        v_d, w_d = (np.array(obs)[:, f.index(n)] for n in ("v_ref", "omega_ref"))
        e2 = np.r_[np.nan, (tr["v"][1:] - v_d) ** 2 + (tr["omega"][1:] - w_d) ** 2]
    else:
        e2 = tr["x_e"] * tr["x_e"] + tr["y_e"] * tr["y_e"] + tr["theta_e"] * tr["theta_e"]
    tq = tr["tau_r_applied"] ** 2 + tr["tau_l_applied"] ** 2
    # the trace's applied torques at sample j are those applied over step j (its record is
    # taken before the step); the measurement's, after it: sample j+1's reward uses tq[j]
    expect = -sc.control_dt * (e2[1:] + weight * tq[:-1])
    assert np.array_equal(rewards, expect)
    assert np.array_equal([i["error2"] for i in infos], e2[1:])
    assert [i["step"] for i in infos] == list(range(1, sc.steps + 1))
    assert np.array_equal([i["t"] for i in infos], tr["t"][1:])
    assert np.array_equal([i["d_v"] for i in infos], tr["d_v"][1:])
    assert np.array_equal([i["d_w"] for i in infos], tr["d_w"][1:])
    assert set(infos[-1]) == {"t", "step", "d_v", "d_w", "error2"}
    env.close()


def test_truncated_exactly_at_the_duration_then_step_needs_a_reset():
    env = WmrEnv(_sc(duration=0.005), "ideal")
    env.reset(seed=1)
    ends = [env.step(np.zeros(2))[2:4] for _ in range(5)]
    assert ends == [(False, False)] * 4 + [(False, True)]
    assert env.core.terminated is False and env.core.cause is None
    with pytest.raises(RuntimeError, match=r"^step\(\) after the episode ended: call reset\(\)$"):
        env.step(np.zeros(2))
    env.close()
    fresh = C.EnvCore(_sc(), "ideal")
    with pytest.raises(RuntimeError, match="call reset"):
        fresh.step(np.zeros(2))  # before any episode
    assert fresh.trace() is None
    fresh.close()


def test_leaving_the_arena_terminates_with_the_penalty_and_its_cause():
    """Full torque forward on a floor of half size 0.02 m: the robot crosses x = 0.02 m; that
    step's reward is the closed form less the penalty, info names the cause, dm_env ends with a
    termination (discount 0)."""
    over = {"arena.floor_size": [0.02, 5.0], "duration": 1.0}
    env = WmrEnv(_sc(), "ideal", overrides=over, termination_penalty=7.5, randomize_noise=False)
    env.reset()
    f = Sp.observation_fields("velocity")
    while True:
        obs, r, terminated, truncated, info = env.step(np.array([1.5, 1.5]))
        if terminated:
            break
        assert abs(obs[f.index("x")]) <= 0.02 and not truncated
    assert not truncated and info["terminated_by"] == "left the arena"
    assert obs[f.index("x")] > 0.02
    m = env.core.measurement
    e2 = (env.core.plant.v - m.v_ref) ** 2 + (env.core.plant.omega - m.omega_ref) ** 2
    assert info["error2"] == e2
    assert r == -env.dt * (e2 + 0.01 * (1.5**2 + 1.5**2)) - 7.5
    tr = env.trace()
    assert tr.meta["status"] == "diverged" and tr["x"][-1] <= 0.02
    assert env.trace() is tr
    env.close()
    # the same on the y half size, in dm_env
    dm = WmrDmEnv(
        _sc(),
        "ideal",
        overrides={"arena.floor_size": [5.0, 1e-4], "duration": 1.0},
        termination_penalty=0.0,
        randomize_noise=False,
    )
    dm.reset()
    ts = dm.step(np.array([1.5, -1.5]))  # a spin in place: y stays 0, inside
    for _ in range(400):
        ts = dm.step(np.array([1.5, 0.5]))  # an arc turning left: y grows
        if ts.last():
            break
    assert ts.step_type == dm_env.StepType.LAST and ts.discount == 0.0
    assert dm.info["terminated_by"] == "left the arena"
    assert dm.step(np.zeros(2)).first()  # after a termination too: a new episode
    dm.close()


def test_divergence_terminates_with_the_cause_and_the_penalty():
    """kd = 1e308 overflows the scenario's own controller at once: in residual mode the episode
    terminates on the first step with that cause, the reward of the last good state (nothing
    was measured after it, no torque applied yet) less the penalty."""
    sc = _sc()
    sc = replace(sc, gains=replace(sc.gains, kd=1e308))
    env = WmrEnv(sc, "ideal", action="residual", termination_penalty=3.0, randomize_noise=False)
    env.reset()
    m0 = env.core.measurement.as_dict()
    obs, r, terminated, truncated, info = env.step(np.zeros(2))
    assert terminated and not truncated
    assert info["terminated_by"].startswith("diverged: non-finite wheel torque (")
    assert info["terminated_by"].endswith(") from the base controller")
    assert (info["t"], info["step"]) == (m0["t"], m0["step"]) == (0.0, 0)
    e2 = (env.core.plant.v - m0["v_ref"]) ** 2 + (env.core.plant.omega - m0["omega_ref"]) ** 2
    assert info["error2"] == e2 and r == -env.dt * e2 - 3.0
    assert env.core.cause == info["terminated_by"] and env.core.terminated
    assert np.array_equal(obs, env.core.observation())
    env.close()


@pytest.mark.parametrize("exc, ends", [(ValueError, True), (RuntimeError, False)])
def test_a_failing_base_controller_is_reported_as_the_loop_reports_it(exc, ends):
    """In residual mode an exception in the scenario's (built-in) controller is what
    wmr.loop.run makes of it: arithmetic gone bad (ValueError) is the run's divergence at that
    step (terminated), any other exception a bug that propagates as it is."""
    env = C.EnvCore(_sc(), "ideal", action="residual")
    env.start()
    compute = env.controller.compute

    def failing(m):
        if m.step == 2:
            raise exc("boom")
        return compute(m)

    env.controller.compute = failing
    env.step(np.zeros(2))
    env.step(np.zeros(2))
    if ends:
        _, _, terminated, _, info = env.step(np.zeros(2))
        assert (
            terminated and info["terminated_by"] == "diverged: ValueError in the controller: boom"
        )
        assert info["step"] == 2
    else:
        with pytest.raises(RuntimeError, match="^boom$"):
            env.step(np.zeros(2))
    env.close()


# --- seeds ------------------------------------------------------------------------------------


def test_noise_seeds_gym_and_dm():
    """Gymnasium: reset(seed=s) draws the episode's noise seed from the seeded generator, the
    same s the same seed; dm_env: the generator of ``seed``; randomize_noise=False, or the
    episode's own noise.seed (dotted or nested), keeps the scenario's seed."""
    sc = _sc(v=1e-3, seed=11)
    g = WmrEnv(sc, "ideal")
    g.reset(seed=4)
    s4 = g.scenario.noise.seed
    expect = int(np.random.default_rng(4).integers(2**31))
    assert s4 == expect and s4 != 11
    g.reset(seed=4)
    assert g.scenario.noise.seed == s4
    g.reset(seed=5)
    assert g.scenario.noise.seed == int(np.random.default_rng(5).integers(2**31))
    g.reset(seed=4, options={"scenario": {"noise.seed": 99}})
    assert g.scenario.noise.seed == 99
    g.reset(seed=4, options={"scenario": {"noise": {"seed": 98}}})
    assert g.scenario.noise.seed == 98
    g.reset(seed=4, options={"scenario": {"noise": {"v": 2e-3}}})
    assert g.scenario.noise.seed == s4 and g.scenario.noise.v == 2e-3
    g.close()
    fixed = WmrEnv(sc, "ideal", randomize_noise=False)
    fixed.reset(seed=4)
    assert fixed.scenario.noise.seed == 11
    fixed.close()
    rng = np.random.default_rng(6)
    dm = WmrDmEnv(sc, "ideal", seed=6)
    for _ in range(2):
        dm.reset()
        assert dm.core.scenario.noise.seed == int(rng.integers(2**31))
    dm.reset(options={"scenario": {"noise.seed": 3}})
    assert dm.core.scenario.noise.seed == 3
    dm.close()
    dm = WmrDmEnv(sc, "ideal", seed=6, randomize_noise=False)
    dm.reset()
    assert dm.core.scenario.noise.seed == 11
    dm.close()


# --- the recorded controller, the residual's hook -----------------------------------------------


class _Probe:
    """A torque agent's companion: records one signal, counts the loop's calls."""

    signals = ("probe",)

    def __init__(self, meta=True):
        self.calls = []
        if meta:
            self.metadata = lambda: {"name": "probe", "k": 1}

    def bind(self, arrays):
        self.arr = arrays["probe"]

    def record(self, j):
        self.calls.append(j)
        self.arr[j] = 10.0 * j


@pytest.mark.parametrize("meta", [True, False])
def test_a_recorded_controller_contributes_its_signals_and_metadata(meta):
    sc = _sc(duration=0.004)
    probe = _Probe(meta)
    env = WmrEnv(sc, "ideal", controller=probe)
    env.reset()
    while not env.step(np.zeros(2))[3]:
        pass
    tr = env.trace()
    assert np.array_equal(tr["probe"], 10.0 * np.arange(5)) and probe.calls == [0, 1, 2, 3, 4]
    assert tr.meta["controller"] == ({"name": "probe", "k": 1} if meta else {"name": "_Probe"})
    env.close()
    plain = WmrEnv(sc, "ideal")
    plain.reset()
    while not plain.step(np.zeros(2))[3]:
        pass
    assert plain.trace().meta["controller"] == {"name": "agent", "action": "torque"}
    plain.close()


def test_trace_final_action_defaults_to_the_last_action():
    sc = _sc(duration=0.003)
    env = C.EnvCore(sc, "ideal")
    for final, expect in ((None, (0.4, -0.3)), ((0.1, 0.2), (0.1, 0.2))):
        env.start()
        assert env.trace() is None  # before the end
        for _ in range(3):
            env.step((0.4, -0.3))
        tr = env.trace(final)
        assert (tr["tau_r"][-1], tr["tau_l"][-1]) == expect
        assert np.array_equal(tr["tau_r"][:-1], [0.4] * 3)
        assert env.trace() is tr
    env.close()
    assert env.plant is None


# --- one-line errors --------------------------------------------------------------------------


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"plant": "rigid"}, "plant: 'rigid' is not one of 'ideal', 'mujoco'"),
        ({"action": "force"}, "action: 'force' is not one of 'torque', 'residual'"),
        ({"torque_weight": -1.0}, "torque_weight: must be >= 0, got -1.0"),
        ({"termination_penalty": -2.0}, "termination_penalty: must be >= 0, got -2.0"),
        (
            {"filmed": True},
            "render_mode: 'rgb_array' films the MuJoCo plant; pass plant='mujoco'",
        ),
        (
            {"action": "residual", "controller": _Probe()},
            "controller: in residual mode the scenario's controller is the one recorded",
        ),
        (
            {"mode": "trajectory"},
            "scenario: 'tuned-velocity' is a velocity-mode scenario; this environment needs "
            "mode 'trajectory'",
        ),
        (
            {"overrides": [("duration", 1.0)]},
            "options: 'scenario' must be a table of scenario keys, got list",
        ),
    ],
)
def test_bad_arguments_are_one_line_errors(kwargs, message):
    kw = {"plant": "ideal", **kwargs}
    with pytest.raises(ConfigError) as e:
        C.EnvCore("tuned-velocity", kw.pop("plant"), **kw)
    assert str(e.value) == message


def test_bad_options_are_one_line_errors():
    env = WmrEnv(_sc(), "ideal")
    with pytest.raises(ConfigError) as e:
        env.reset(options={"seed": 1, "noise": 2})
    assert str(e.value) == "options: unknown key(s) noise, seed; valid: scenario"
    with pytest.raises(ConfigError) as e:
        WmrEnv(_sc(), "ideal", render_mode="human")
    assert str(e.value) == "render_mode: 'human' is not one of None, 'rgb_array'"
    with pytest.raises(ConfigError) as e:
        make_dm("wmr/Nope-v0")
    assert str(e.value) == (
        "env_id: 'wmr/Nope-v0' is not one of 'wmr/VelocityTracking-v0', 'wmr/CircleTracking-v0'"
    )
    with pytest.raises(ConfigError) as e:
        env.core.frame()
    assert str(e.value) == "render_mode: frames need render_mode='rgb_array' (MuJoCo plant)"
    with pytest.raises(ConfigError, match="render_mode"):
        WmrDmEnv(_sc(), "ideal").render()
    assert env.render() is None  # no render mode: no frame
    env.close()


def test_overrides_merge_nested_and_dotted_keys():
    """Scenario keys as in a TOML file: nested tables merge into the scenario's, dotted keys
    reach into them, a table replaces a non-table; the base scenario is never changed."""
    base = _sc()
    got = C.with_overrides(
        base,
        {"noise": {"v": 1e-3}, "noise.omega": 2e-4, "initial.pose": [0.1, 0.2, 0.3]},
    )
    assert (got.noise.v, got.noise.omega, got.noise.seed) == (1e-3, 2e-4, base.noise.seed)
    assert got.initial.pose == (0.1, 0.2, 0.3) and got.initial.v == base.initial.v
    assert base.noise.v == 0.0
    assert C.with_overrides(base, None) is base and C.with_overrides(base, {}) is base
    patch = {"x0": 1.0, "x1": 2.0, "y0": -1.0, "y1": 1.0, "mu": 0.3}
    lfp = C.with_overrides(base, {"arena": {"low_friction_patch": patch}})  # a new table
    assert (lfp.arena.low_friction_patch.mu, lfp.arena.floor_size) == (0.3, base.arena.floor_size)
    # three levels deep: a dotted key and a nested table into the same table
    deep = C.with_overrides(
        lfp, {"arena.low_friction_patch.mu": 0.2, "arena": {"low_friction_patch": {"x1": 3.0}}}
    )
    p = deep.arena.low_friction_patch
    assert (p.x0, p.x1, p.y0, p.y1, p.mu) == (1.0, 3.0, -1.0, 1.0, 0.2)
    assert lfp.arena.low_friction_patch.mu == 0.3 and patch["mu"] == 0.3  # nothing changed


def test_an_episode_cannot_change_the_mode():
    """``mode`` among an episode's scenario keys: the environment's own mode is accepted, the
    other one refused in one line naming ``mode`` (not one of that mode's missing keys)."""
    env = C.EnvCore(_sc(), "ideal")
    env.start({"mode": "velocity", "noise.v": 1e-3})
    assert env.scenario.mode == "velocity" and env.scenario.noise.v == 1e-3
    with pytest.raises(ConfigError) as info:
        env.start({"mode": "trajectory"})
    assert str(info.value) == "mode: an episode cannot change the environment's mode ('velocity')"
    env.close()


# --- registry ---------------------------------------------------------------------------------


def test_registry_ids_and_make_dm_defaults():
    assert ENV_IDS == {
        "wmr/VelocityTracking-v0": ("tuned-velocity", "velocity"),
        "wmr/CircleTracking-v0": ("tuned-circle", "trajectory"),
    }
    assert register() is True  # idempotent
    for env_id, (scenario, mode) in ENV_IDS.items():
        spec = gym.spec(env_id)
        assert spec.entry_point == "wmr.envs.gym_env:WmrEnv"
        assert spec.kwargs == {"scenario": scenario, "mode": mode}
        dm = make_dm(env_id, plant="ideal")
        assert dm.core.scenario.name == scenario and dm.core.scenario.mode == mode
        assert dm.core.plant_kind == "ideal"
        dm.close()
    dm = make_dm(plant="ideal", action="residual", scenario=_sc("tuned-circle"))
    assert dm.core.scenario.duration == 0.02  # scenario= replaces the id's default
    assert dm.action_spec().name == "residual_wheel_torques"
    assert dm.observation_spec().shape == (18,) and dm.observation_spec().dtype == np.float64
    dm.close()


# --- the Gymnasium and dm_env faces: every argument reaches the core ---------------------------


def _episode(env, dm: bool, n: int):
    """n steps of _wave: observations and rewards (the first observation the reset's)."""
    if dm:
        ts = env.reset()
        obs, rewards = [ts.observation], []
        for k in range(n):
            ts = env.step(_wave(k))
            obs.append(ts.observation)
            rewards.append(ts.reward)
            if ts.last():
                break
        return np.array(obs), rewards
    obs, rewards = [env.reset(seed=0)[0]], []
    for k in range(n):
        o, r, terminated, truncated, _ = env.step(_wave(k))
        obs.append(o)
        rewards.append(r)
        if terminated or truncated:
            break
    return np.array(obs), rewards


def test_gym_and_dm_pass_every_argument_to_the_core():
    """Non-default arguments, the same episode through the Gymnasium environment, the dm_env
    one and the core itself: the same observations and rewards, bit for bit."""
    sc = _sc("tuned-circle", duration=0.01)
    kw = dict(
        action="residual",
        mode="trajectory",
        overrides={"noise.v": 1e-3, "arena.floor_size": [0.02, 5.0]},
        torque_weight=0.37,
        termination_penalty=2.5,
    )
    g = WmrEnv(sc, "ideal", randomize_noise=False, **kw)
    d = WmrDmEnv(sc, "ideal", randomize_noise=False, **kw)
    c = C.EnvCore(sc, "ideal", **kw)
    og, rg = _episode(g, False, 10)
    od, rd = _episode(d, True, 10)
    oc = [c.observation(c.start())]
    rc = []
    for k in range(10):
        m, r, terminated, *_ = c.step(_wave(k))
        oc.append(c.observation(m))
        rc.append(r)
        if terminated:
            break
    assert np.array_equal(og, od) and np.array_equal(og, oc)
    assert rg == rd == rc and terminated and len(rc) < 10  # the circle left the 2 cm arena
    e2 = c.info(m)  # no error2 without one: the reward's own is in the step's info
    assert set(e2) == {"t", "step", "d_v", "d_w"}
    err2 = m.x_e * m.x_e + m.y_e * m.y_e + m.theta_e * m.theta_e
    torque2 = m.tau_r_applied**2 + m.tau_l_applied**2
    assert rc[-1] == -c.dt * (err2 + 0.37 * torque2) - 2.5
    assert g.scenario.noise.v == 1e-3 and g.scenario is g.core.scenario
    assert g.dt == sc.control_dt
    g.close()
    d.close()
    c.close()
    for cls in (WmrEnv, WmrDmEnv):
        with pytest.raises(ConfigError, match="this environment needs mode 'velocity'"):
            cls(sc, "ideal", mode="velocity")


def test_gym_and_dm_terminate_with_their_penalty_and_record_their_controller():
    over = {"arena.floor_size": [0.02, 5.0], "duration": 1.0}
    g = WmrEnv(_sc(), "ideal", overrides=over, termination_penalty=2.5, randomize_noise=False)
    d = WmrDmEnv(_sc(), "ideal", overrides=over, termination_penalty=2.5, randomize_noise=False)
    g.reset()
    d.reset()
    while True:
        _, r, terminated, _, info = g.step(np.array([1.5, 1.5]))
        ts = d.step(np.array([1.5, 1.5]))
        assert ts.reward == r and d.info == info
        if terminated:
            break
    assert ts.last() and ts.discount == 0.0
    assert r == -g.dt * (info["error2"] + 0.01 * 4.5) - 2.5
    g.close()
    d.close()
    for cls in (WmrEnv, WmrDmEnv):
        env = cls(_sc(duration=0.002), "ideal", controller=_Probe())
        env.reset()
        env.step(np.zeros(2))
        env.step(np.zeros(2))
        tr = env.trace((0.3, -0.2))  # the record at t = T holds the final action
        assert np.array_equal(tr["probe"], [0.0, 10.0, 20.0])
        assert (tr["tau_r"][-1], tr["tau_l"][-1]) == (0.3, -0.2)
        env.close()
    with pytest.raises(ConfigError, match="'tuned-velocity' is a velocity-mode scenario"):
        make_dm("wmr/CircleTracking-v0", scenario="tuned-velocity", plant="ideal")


def test_defaults_tuned_circle_on_mujoco_weight_and_penalty():
    """Made with no arguments but an arena of half size 2 cm: tuned-circle on MuJoCo, the
    circle leaves the arena within ~10 steps; the last reward is the closed form with the
    torque weight 0.01 less the penalty 100, on every face."""
    over = {"arena.floor_size": [0.02, 5.0]}
    core = C.EnvCore(overrides=over)
    assert core.terminated is False and core.cause is None  # no episode yet
    faces = [core, WmrEnv(overrides=over), WmrDmEnv(overrides=over)]
    for env in faces:
        c = env if env is core else env.core
        assert (c.scenario.name, c.plant_kind) == ("tuned-circle", "mujoco")
        if env is core:
            core.start()
        else:
            env.reset()
        for _ in range(40):
            m, r, terminated, truncated, info = c.step((0.2, 0.2))
            if terminated:
                break
        assert terminated and c.terminated and c.cause == "left the arena"
        err2 = m.x_e * m.x_e + m.y_e * m.y_e + m.theta_e * m.theta_e
        assert r == -c.dt * (err2 + 0.01 * (m.tau_r_applied**2 + m.tau_l_applied**2)) - 100.0
        env.close()


def test_gym_metadata_and_spaces():
    g = WmrEnv(_sc(), "ideal")
    assert g.metadata == {"render_modes": [], "render_fps": 1000}  # the ideal plant: no frames
    assert g.render_mode is None and g.randomize_noise is True
    g.close()
    sc = _sc()
    g = WmrEnv(replace(sc, control_dt=0.004), "ideal", randomize_noise=0)
    assert g.metadata["render_fps"] == 250 and g.randomize_noise is False
    assert WmrEnv.metadata == {"render_modes": ["rgb_array"], "render_fps": 1000}
    g.close()


def test_dm_env_specs_and_the_first_step():
    d = WmrDmEnv(_sc(), "ideal", seed=1)
    assert d.info == {}
    spec = d.observation_spec()
    assert (spec.shape, spec.dtype, spec.name) == ((14,), np.float64, "observation")
    ts = d.step(np.zeros(2))  # a fresh environment: the step is a reset
    assert ts.first() and ts.reward is None and np.array_equal(ts.observation, d.core.observation())
    assert set(d.info) == {"t", "step", "d_v", "d_w"} and d.info["step"] == 0
    ts = d.step(np.array([0.5, 0.5]))
    assert ts.mid() and ts.discount == 1.0 and d.info["step"] == 1 and "error2" in d.info
    d.close()
    assert d.core.plant is None


def test_mujoco_frames_of_the_size_asked():
    """dm_env's render: a frame of the asked size and camera (640 x 480 px from "track" by
    default; the film is rebuilt for another); the Gymnasium one's default size is the same."""
    sc = presets.get("tuned-circle").with_duration(0.01)
    d = WmrDmEnv(sc, "mujoco", filmed=True, randomize_noise=False)
    d.reset()
    a = d.render()
    assert a.shape == (480, 640, 3) and a.dtype == np.uint8
    assert np.array_equal(a, d.core.frame())  # the core's defaults too
    top = d.render(64, 48, "top")
    assert top.shape == (48, 64, 3) and not np.array_equal(top, d.render(64, 48))
    d.close()
    g = WmrEnv(sc, "mujoco", render_mode="rgb_array")
    g.reset()
    assert np.array_equal(g.render(), a) and g.metadata["render_modes"] == ["rgb_array"]
    g.close()
    g = WmrEnv(sc, "mujoco", render_mode="rgb_array", width=64, height=48, camera="top")
    g.reset()
    assert np.array_equal(g.render(), top)  # its own size and camera
    g.close()


def test_a_frame_is_wmr_renders_frame_of_that_step(monkeypatch):
    """The env's frame is the frame wmr.render films of the same run at the same step (no HUD;
    trail, reference and wrench drawn from the episode's arrays): at t = 0 and after the 34
    steps of the second video frame at 30 fps; no progress bar even on a terminal. Closed and
    reset, the environment films again."""
    import io

    from wmr.render.video import render_run

    sc = presets.get("tuned-circle").with_duration(0.2)  # frames at steps 0, 34, ..., 167
    _, frames = render_run(sc, width=64, height=48, fps=30, camera="track", hud=False)
    d = WmrDmEnv(sc, "mujoco", action="residual", filmed=True, randomize_noise=False)

    class Tty(io.StringIO):
        def isatty(self):
            return True

    tty = Tty()
    monkeypatch.setattr(sys, "stderr", tty)
    d.reset()
    assert np.array_equal(d.render(64, 48, "track"), frames[0])
    assert tty.getvalue() == ""
    for _ in range(167):  # 0.167 s: the trail (33 cm) shows behind the robot
        d.step(np.zeros(2))
    assert np.array_equal(d.render(64, 48, "track"), frames[5])
    d.close()
    d.reset()
    assert np.array_equal(d.render(64, 48, "track"), frames[0])
    d.close()


# --- the package: registration, lazy attributes -------------------------------------------------


def test_register_is_idempotent_and_false_without_gymnasium(monkeypatch):
    import importlib.util
    import warnings

    import wmr.envs as E

    registry = dict(gym.registry)
    for env_id in ENV_IDS:
        del gym.registry[env_id]
    try:
        assert E.register() is True
        for env_id, (scenario, mode) in ENV_IDS.items():
            assert gym.spec(env_id).kwargs == {"scenario": scenario, "mode": mode}
        with warnings.catch_warnings():
            warnings.simplefilter("error")  # re-registering an id would warn
            assert E.register() is True
    finally:
        gym.registry.clear()
        gym.registry.update(registry)
    find = importlib.util.find_spec
    monkeypatch.setattr(
        importlib.util, "find_spec", lambda n, *a: None if n == "gymnasium" else find(n, *a)
    )
    assert E.register() is False


def test_package_attributes_resolve_lazily():
    import wmr.envs as E

    assert E.WmrEnv is WmrEnv and E.WmrDmEnv is WmrDmEnv and E.EnvCore is C.EnvCore
    assert E.measurement_from is Sp.measurement_from
    assert E.observation_fields is Sp.observation_fields
    assert E.UNLIMITED_TORQUE_BOX == 10.0 and E.ENTRY_POINT == "wmr.envs.gym_env:WmrEnv"
    for name in E.__all__:
        assert getattr(E, name) is not None
    assert sorted(E.__all__) == sorted(
        ["ENV_IDS", "EnvCore", "UNLIMITED_TORQUE_BOX", "WmrDmEnv", "WmrEnv", "make_dm"]
        + ["measurement_from", "observation_fields", "register"]
    )
    with pytest.raises(AttributeError) as e:
        E.Nope  # noqa: B018
    assert str(e.value) == "module 'wmr.envs' has no attribute 'Nope'"


# --- the arena's edge, the residual's base controller -------------------------------------------


@pytest.mark.parametrize("pose, ends", [((0.02, -0.03, 0.0), False), ((0.0200001, 0.0, 0.0), True)])
def test_the_arena_edge_itself_is_inside(pose, ends):
    """At rest with no disturbance and no torque the robot stays exactly where it was placed:
    on the floor's edge (|x| = 0.02 m, |y| = 0.03 m, the half sizes) it is inside; 0.1 um past
    the edge it leaves the arena on the first step."""
    sc = _sc()
    sc = replace(sc, initial=replace(sc.initial, pose=pose, v=0.0, omega=0.0))
    env = C.EnvCore(sc, "ideal", overrides={"arena.floor_size": [0.02, 0.03], "disturbance": []})
    env.start()
    out = [env.step((0.0, 0.0)) for _ in range(1 if ends else 3)]
    assert (env.measurement.x, env.measurement.y) == pose[:2]
    assert [o[2] for o in out] == ([True] if ends else [False] * 3)
    env.close()


@pytest.mark.parametrize("bad", [(math.nan, 0.0), (0.0, math.inf), (-math.inf, 1.0)])
def test_a_non_finite_base_torque_ends_with_the_loops_partial_trace(bad):
    """A non-finite torque of either wheel from the scenario's controller at step 3: terminated
    there, the cause quoting both torques, the trace the first 3 samples of the whole run."""
    sc = _sc()
    ref = loop.run(sc, "ideal")
    env = C.EnvCore(sc, "ideal", action="residual")
    env.start()
    compute = env.controller.compute
    env.controller.compute = lambda m: bad if m.step == 3 else compute(m)
    ends = [env.step((0.0, 0.0))[2] for _ in range(4)]
    assert ends == [False, False, False, True]
    assert (
        env.cause
        == f"diverged: non-finite wheel torque ({bad[0]!r}, {bad[1]!r}) from the base controller"
    )
    tr = env.trace()
    assert tr.meta["status"] == "diverged" and len(tr["t"]) == 3
    assert all(np.array_equal(tr[k], ref[k][:3]) for k in ref.names)
    env.close()


PLUGIN = """
from wmr.api import Controller

class Ctl:  # duck-typed: no metadata, no Controller base
    signals = ("seen_r",)

    def __init__(self, gain=1.0):
        self.gain = gain

    def reset(self, m):
        self.seen = (0.0, 0.0)

    def compute(self, m):  # depends on what the actuators applied over the last step
        e = m.v_ref - m.v
        return self.gain * e + 0.5 * self.seen[0], self.gain * e - 0.25 * self.seen[1]

    def applied(self, tau_r, tau_l):
        self.seen = (tau_r, tau_l)

    def bind(self, arrays):
        self.arr = arrays["seen_r"]

    def record(self, j):
        self.arr[j] = self.seen[0]

class Named(Controller):  # the class keeps the protocol's no-op; the instance its own
    name = "named"

    def __init__(self):
        self.seen = 0.0
        self.applied = self.got

    def got(self, tau_r, tau_l):
        self.seen = tau_r

    def compute(self, m):
        return 0.3 + self.seen, 0.2
"""


def test_residual_on_a_plugin_controller_feeds_it_the_applied_torques(tmp_path):
    """A plug-in controller whose torque depends on its ``applied`` calls, with a limit that
    clips: a zero residual is wmr.loop.run bit for bit (the applied torques reach it each
    step, its signal is recorded); with no metadata its name is its class's."""
    import uuid

    mod = f"envs_ctl_{uuid.uuid4().hex}"
    (tmp_path / f"{mod}.py").write_text(PLUGIN)
    sc = _sc()
    sc = replace(
        sc,
        controller=replace(
            sc.controller, kind=f"{mod}:Ctl", params={"gain": 20.0}, anti_windup="none"
        ),
        gains=None,  # a plug-in's settings are its params, the paper's anti-windup is not its
        actuator=replace(sc.actuator, torque_limit=0.5),
        plugin_path=(str(tmp_path),),
    )
    ref = loop.run(sc, "ideal")
    assert np.any(np.abs(ref["tau_r"]) > 0.5)  # the limit binds
    env = WmrEnv(sc, "ideal", action="residual", randomize_noise=False)
    env.reset()
    while not env.step(np.zeros(2))[3]:
        pass
    tr = env.trace()
    assert tr.equal(ref) and np.array_equal(tr["seen_r"], ref["seen_r"])
    assert tr.meta["controller"] == {"name": "residual", "base": {"name": "Ctl"}}
    env.close()
    named = replace(sc, controller=replace(sc.controller, kind=f"{mod}:Named", params={}))
    env = C.EnvCore(named, "ideal", action="residual")
    env.start()
    for _ in range(20):
        env.step((0.1, -0.05))
    tr = env.trace()  # the residual on the base's torques, the final record's too
    # tau_r = 0.3 + applied_r + 0.1: 0.4, then 0.8 (0.4 applied), then 0.9 (clipped to 0.5);
    # sums of decimal fractions in floats: equal to within a rounding (1e-15)
    assert np.allclose(tr["tau_r"], [0.4, 0.8] + [0.9] * 19, rtol=0, atol=1e-15)
    assert np.allclose(tr["tau_l"], [0.15] * 21, rtol=0, atol=1e-15)
    assert tr.meta["controller"] == {"name": "residual", "base": {"name": "named"}}
    env.close()


def test_a_recorded_controllers_clashing_signal_is_named_as_the_agents():
    class Clash(_Probe):
        signals = ("x",)

    env = WmrEnv(_sc(), "ideal", controller=Clash())
    with pytest.raises(Exception, match=r"^controller: 'agent' records signal\(s\) x that the"):
        env.reset()
    env.close()

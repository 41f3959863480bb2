"""The Gymnasium and dm_env environments (wmr.envs) on both plants: their ecosystems' own
checkers, the paper's controller as the agent reproducing ``wmr.loop.run`` bit for bit,
deterministic seeding (noise included), scenario overrides per episode, the episode ends, and
frames of the MuJoCo plant."""

from __future__ import annotations

import unittest
from dataclasses import replace

import numpy as np
import pytest

from wmr import loop
from wmr.control.paper_controller import make_controller
from wmr.envs import ENV_IDS, make_dm, measurement_from, observation_fields
from wmr.plants import nominal_robot
from wmr.scenario import presets

gym = pytest.importorskip("gymnasium")  # the [gym] extra; CI installs it with [test]
from gymnasium.utils.env_checker import check_env  # noqa: E402

from wmr.envs.gym_env import WmrEnv  # noqa: E402

PLANTS = ("ideal", "mujoco")
SHORT = {"duration": 0.05}  # 50 control steps: the checkers run several episodes


def _noisy(name: str, duration: float):
    sc = presets.get(name).with_duration(duration)
    return replace(sc, noise=replace(sc.noise, v=1e-3, omega=2e-4, seed=7))


@pytest.mark.parametrize("plant", PLANTS)
@pytest.mark.parametrize("env_id", list(ENV_IDS))
def test_gymnasium_check_env(env_id, plant):
    """Gymnasium's own checker (spaces, reset/step API, seeding determinism, and on MuJoCo the
    rgb_array render mode) on both registered ids and both plants."""
    env = gym.make(env_id, plant=plant, overrides=SHORT)
    assert env.unwrapped.scenario.mode == ENV_IDS[env_id][1]
    assert env.unwrapped.dt == env.unwrapped.scenario.control_dt
    assert env.unwrapped.metadata["render_fps"] == 1000  # one frame per 1 ms control step
    check_env(env.unwrapped)
    env.close()


def test_make_through_the_module_prefix_and_mode_check():
    env = gym.make("wmr.envs:wmr/CircleTracking-v0", scenario="tuned-circle", plant="ideal")
    assert env.unwrapped.scenario.name == "tuned-circle"
    env.close()
    from wmr.errors import ConfigError

    with pytest.raises(ConfigError, match="scenario: 'tuned-velocity' is a velocity-mode"):
        gym.make("wmr/CircleTracking-v0", scenario="tuned-velocity", plant="ideal")


@pytest.mark.parametrize("plant", PLANTS)
@pytest.mark.parametrize("name", ["tuned-circle", "paper-velocity"])
def test_paper_controller_as_agent_reproduces_loop_run(name, plant):
    """The agent sees only the observation vector (decoded into a Measurement) and sends the
    paper controller's torques: the episode's trace is ``wmr.loop.run``'s, every signal bit
    for bit (noise included: randomize_noise=False keeps the scenario's seed), metadata too."""
    sc = _noisy(name, 1.0)
    ref = loop.run(sc, plant)
    ctrl = make_controller(sc, nominal_robot(sc.robot))
    env = WmrEnv(sc, plant, randomize_noise=False, controller=ctrl)
    obs, info = env.reset()
    assert len(obs) == len(observation_fields(sc.mode)) and obs.dtype == np.float64
    ctrl.reset(measurement_from(obs, env))
    steps = 0
    while True:
        obs, reward, terminated, truncated, info = env.step(
            ctrl.compute(measurement_from(obs, env))
        )
        steps += 1
        assert not terminated
        if truncated:
            break
    assert steps == sc.steps and info["t"] == pytest.approx(sc.duration, rel=1e-12)
    trace = env.trace(ctrl.compute(measurement_from(obs, env)))  # the record at t = T
    assert trace.equal(ref), [
        k for k in ref.names if not np.array_equal(ref[k], trace[k], equal_nan=True)
    ]
    assert trace.meta == ref.meta
    # info carries the true disturbance of the new time: the trace's d_v at the last sample
    assert (info["d_v"], info["d_w"]) == (ref["d_v"][-1], ref["d_w"][-1])
    env.close()


@pytest.mark.parametrize("plant", PLANTS)
def test_residual_zero_is_the_scenarios_controller(plant):
    """``action="residual"`` adds the action to the scenario's own controller: a zero residual
    is ``wmr run`` exactly (its signals recorded), the reward is minus the integral of the
    squared pose error and torque cost of that run."""
    sc = _noisy("tuned-circle", 1.0)
    ref = loop.run(sc, plant)
    env = WmrEnv(sc, plant, action="residual", randomize_noise=False)
    env.reset()
    total = 0.0
    truncated = False
    while not truncated:
        _, reward, terminated, truncated, _ = env.step(np.zeros(2))
        total += reward
    trace = env.trace()
    assert trace.equal(ref)
    assert trace.meta["controller"] == {"name": "residual", "base": ref.meta["controller"]}
    # the same sum from the trace: samples 1..n (the state each action led to), applied torques
    # over the step before each; summation order differs: 1e-12 relative
    err2 = ref["x_e"] ** 2 + ref["y_e"] ** 2 + ref["theta_e"] ** 2
    tq2 = ref["tau_r_applied"] ** 2 + ref["tau_l_applied"] ** 2
    expect = -sc.control_dt * np.sum(err2[1:] + 0.01 * tq2[:-1])
    assert total == pytest.approx(expect, rel=1e-12)
    env.close()


@pytest.mark.parametrize("plant", PLANTS)
def test_seeding_is_deterministic_noise_included(plant):
    """Same seed and actions: the same observations (the measurement noise is drawn from the
    environment's seeded generator); another seed: other noise, the same true state."""
    sc = _noisy("tuned-velocity", 0.02)
    env = WmrEnv(sc, plant)

    def episode(seed):
        obs, _ = env.reset(seed=seed)
        out = [obs]
        for k in range(20):
            out.append(env.step(np.array([0.1, -0.05 * k]))[0])
        return np.array(out), env.trace()

    a, ta = episode(3)
    b, tb = episode(3)
    c, tc = episode(4)
    assert np.array_equal(a, b) and ta.equal(tb)
    i_v = observation_fields("velocity").index("v")
    assert not np.array_equal(a[:, i_v], c[:, i_v])  # noisy v differs
    assert np.array_equal(ta["v"], tc["v"]) and np.array_equal(ta["x"], tc["x"])  # true state
    assert not np.array_equal(ta["v_meas"], tc["v_meas"])
    env.close()


@pytest.mark.parametrize("plant", PLANTS)
def test_reset_options_override_the_scenario_for_one_episode(plant):
    env = WmrEnv("tuned-velocity", plant, overrides=SHORT)
    env.reset(options={"scenario": {"reference.v": 0.5, "noise": {"v": 1e-3}}})
    assert env.scenario.reference.v == 0.5 and env.scenario.noise.v == 1e-3
    obs, _ = env.reset()  # the base scenario again
    assert env.scenario.reference.v == 2.0 and env.scenario.noise.v == 0.0
    assert obs[observation_fields("velocity").index("v_ref")] == 2.0
    from wmr.errors import ConfigError

    with pytest.raises(ConfigError, match="reference.vv: unknown key"):
        env.reset(options={"scenario": {"reference.vv": 1.0}})
    with pytest.raises(ConfigError, match="options: unknown key"):
        env.reset(options={"seed": 1})
    env.close()


@pytest.mark.parametrize("plant", PLANTS)
def test_leaving_the_arena_terminates(plant):
    """A 2 m/s, 1 rad/s velocity reference from the origin on a floor of half size 0.5 m: the
    robot crosses |x| = 0.5 m after ~0.26 s (an arc of radius 2 m: x = 2 sin(t)) and the
    episode terminates there, with the loop's partial trace (every sample finite, inside)."""
    sc = replace(
        presets.get("tuned-velocity"),
        initial=replace(presets.get("tuned-velocity").initial, v=2.0, omega=1.0),
    )
    env = WmrEnv(
        sc,
        plant,
        action="residual",
        overrides={"arena.floor_size": [0.5, 0.5]},
        randomize_noise=False,
    )
    env.reset()
    terminated = truncated = False
    while not (terminated or truncated):
        obs, reward, terminated, truncated, info = env.step(np.zeros(2))
    assert terminated and info["terminated_by"] == "left the arena"
    x = obs[observation_fields("velocity").index("x")]
    assert 0.5 < x < 0.5 + 2.0 * sc.control_dt * 1.01  # crossed within the last step
    # arc of radius 2 m: the crossing time asin(0.25) = 0.2527 s, within the loop's transient
    assert info["t"] == pytest.approx(np.arcsin(0.25), abs=0.01)
    assert reward < -env.core.termination_penalty + 1e-9
    trace = env.trace()
    assert trace.meta["status"] == "diverged" and np.all(np.abs(trace["x"]) <= 0.5)
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.zeros(2))
    env.close()


def test_rgb_array_frames_of_the_mujoco_plant():
    """Frames are drawn by wmr.render's film and read the simulation only: the trace of a
    filmed episode is that of an unfilmed one; the robot moves between two frames."""
    sc = presets.get("tuned-circle").with_duration(0.2)
    env = WmrEnv(
        sc,
        "mujoco",
        render_mode="rgb_array",
        width=160,
        height=120,
        camera="top",
        action="residual",
        randomize_noise=False,
    )
    env.reset()
    first = env.render()
    assert first.shape == (120, 160, 3) and first.dtype == np.uint8
    assert np.array_equal(first, env.render())  # the same state, the same picture
    for _ in range(150):
        env.step(np.zeros(2))
    later = env.render()
    assert not np.array_equal(first, later)
    while not env.step(np.zeros(2))[3]:
        pass
    assert env.trace().equal(loop.run(sc, "mujoco"))
    env.close()
    with pytest.raises(Exception, match="render_mode"):
        WmrEnv(sc, "ideal", render_mode="rgb_array")


# --- dm_env -----------------------------------------------------------------------------------

from dm_env import test_utils  # noqa: E402


class _DmEnvChecks(test_utils.EnvironmentTestMixin):
    plant = "ideal"
    env_id = "wmr/CircleTracking-v0"

    def make_object_under_test(self):
        return make_dm(self.env_id, plant=self.plant, overrides={"duration": 0.02}, seed=0)

    def make_action_sequence(self):
        # 20-step episodes: 45 actions cover two whole episodes and the restart after each
        spec = self.environment.action_spec()
        rng = np.random.default_rng(0)
        for _ in range(45):
            yield rng.uniform(spec.minimum, spec.maximum, spec.shape).astype(spec.dtype)


class DmEnvIdealCircle(_DmEnvChecks, unittest.TestCase):
    pass


class DmEnvMujocoCircle(_DmEnvChecks, unittest.TestCase):
    plant = "mujoco"


class DmEnvIdealVelocity(_DmEnvChecks, unittest.TestCase):
    env_id = "wmr/VelocityTracking-v0"


class DmEnvMujocoVelocity(_DmEnvChecks, unittest.TestCase):
    plant = "mujoco"
    env_id = "wmr/VelocityTracking-v0"


@pytest.mark.parametrize("plant", PLANTS)
def test_dm_env_episode_ends_and_matches_the_gym_env(plant):
    """The dm_env environment is the same core: the same rewards and observations as the
    Gymnasium one for the same actions; the episode ends with a truncation (discount 1)."""
    import dm_env

    dm = make_dm("wmr/VelocityTracking-v0", plant=plant, overrides=SHORT, randomize_noise=False)
    g = WmrEnv("tuned-velocity", plant, overrides=SHORT, randomize_noise=False)
    ts = dm.reset()
    obs, _ = g.reset()
    assert ts.first() and np.array_equal(ts.observation, obs)
    for k in range(50):
        a = np.array([0.2, 0.1 * np.sin(k)])
        ts = dm.step(a)
        obs, reward, _, truncated, _ = g.step(a)
        assert np.array_equal(ts.observation, obs) and ts.reward == reward
    assert ts.step_type == dm_env.StepType.LAST and ts.discount == 1.0 and truncated
    assert dm.step(np.zeros(2)).first()  # after LAST: a new episode
    dm.close()
    g.close()


@pytest.mark.parametrize("plant", ["ideal", "mujoco"])
def test_residual_base_controller_divergence_terminates_the_episode(plant):
    """kd = 1e308 makes the scenario's own controller overflow at once: in residual mode that
    is the episode's divergence (terminated, the loop's finite partial trace), not the
    agent's fault, exactly as wmr.loop.run reports it."""
    from dataclasses import replace as _replace

    from wmr import loop as _loop
    from wmr.errors import DivergedError
    from wmr.scenario import presets as _presets
    from wmr.scenario.params import Gains

    sc = _replace(_presets.get("tuned-velocity").with_duration(0.05), gains=Gains(kp=1.0, kd=1e308))
    with pytest.raises(DivergedError) as ref:
        _loop.run(sc, plant)
    env = WmrEnv(sc, plant, action="residual", randomize_noise=False)
    env.reset(seed=0)
    terminated = False
    for _ in range(10):
        _, reward, terminated, truncated, info = env.step(np.zeros(2))
        if terminated:
            break
    assert terminated and "diverged: non-finite wheel torque" in info["terminated_by"]
    assert "non-finite wheel torque" in ref.value.cause  # the same cause, the same step
    assert info["t"] == ref.value.time
    trace = env.trace()
    assert trace is None or all(np.all(np.isfinite(trace[k])) for k in trace.names)
    env.close()

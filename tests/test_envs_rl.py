"""The environments as RL libraries use them (wmr.envs.actions): the action space fixed at
construction, the action repeat (k control steps with the action held are k single steps, bit
for bit), normalized actions (a maps to a * limit exactly), render_fps the rate of the frames
render() returns, ``gymnasium.make_vec`` in sync and async modes equal to single environments
for the same seeds, the dm_env face with the same options, and Stable-Baselines3's own
``check_env`` (skipped where SB3 is not installed: the ``rl`` extra)."""

from __future__ import annotations

import importlib.util
import math
import unittest
import warnings
from dataclasses import replace

import numpy as np
import pytest

from wmr.envs import spaces as Sp
from wmr.envs.actions import UNLIMITED_TORQUE_BOX, ActionSpec
from wmr.errors import ConfigError
from wmr.scenario import presets

gym = pytest.importorskip("gymnasium")
from dm_env import test_utils  # noqa: E402
from gymnasium.vector import AutoresetMode  # noqa: E402

from wmr.envs import ENV_IDS, make_dm  # noqa: E402
from wmr.envs.dm import WmrDmEnv  # noqa: E402
from wmr.envs.gym_env import WmrEnv  # noqa: E402

HAVE_SB3 = importlib.util.find_spec("stable_baselines3") is not None
PLANTS = ("ideal", "mujoco")
VEL = Sp.observation_fields("velocity")
TAU = (VEL.index("tau_r_applied"), VEL.index("tau_l_applied"))
#: A bound on one async vector step's wait [s] (a healthy step of these envs takes ~10 ms).
WAIT = 60.0


def _sc(name="tuned-velocity", duration=0.05, noise=0.0):
    sc = presets.get(name).with_duration(duration)
    return replace(sc, noise=replace(sc.noise, v=noise, omega=0.2 * noise, seed=3))


def _wave(j):  # neither constant nor symmetric between the wheels
    return np.array([0.4 + 0.3 * np.sin(j), -0.2 + 0.05 * j])


# --- the action space -------------------------------------------------------------------------


@pytest.mark.parametrize("normalized", [False, True])
def test_action_space_is_one_object_across_resets(normalized):
    """The space made at construction is the space after any reset, the same object with the
    same bounds, whatever an episode's actuator (vector environments forbid reassigning it)."""
    env = gym.make("wmr/VelocityTracking-v0", plant="ideal", normalized=normalized)
    space = env.action_space
    inner = env.unwrapped.action_space
    low, high = space.low.copy(), space.high.copy()
    box = (-1.0, 1.0) if normalized else (-1.5, 1.5)
    assert np.array_equal(low, [box[0]] * 2) and np.array_equal(high, [box[1]] * 2)
    assert space.dtype == (np.float32 if normalized else np.float64)
    for options in (None, {"scenario": {"actuator.torque_limit": 0.5}}, None):
        env.reset(seed=1, options=options)
        env.step(space.sample())
        assert env.action_space is space and env.unwrapped.action_space is inner
        assert np.array_equal(space.low, low) and np.array_equal(space.high, high)
    env.close()


# --- the action repeat ------------------------------------------------------------------------


def _twins(k, plant, action="torque", sc=None, **kw):
    sc = _sc() if sc is None else sc
    one = WmrEnv(sc, plant, action=action, randomize_noise=False, **kw)
    many = WmrEnv(sc, plant, action=action, randomize_noise=False, action_repeat=k, **kw)
    return one, many


def _held_steps(one, many, k, actions):
    """Step ``many`` (repeat k) with ``actions`` and ``one`` k times with each, held; assert
    every output is the same bit for bit; return the number of agent steps taken."""
    one.reset()
    many.reset()
    for j, a in enumerate(actions):
        obs, reward, terminated, truncated, info = many.step(a)
        total = None
        for _ in range(k):
            o1, r1, te1, tr1, i1 = one.step(a)
            total = r1 if total is None else total + r1  # in step order
            if te1 or tr1:
                break
        assert np.array_equal(obs, o1) and reward == total
        assert (terminated, truncated) == (te1, tr1) and info == i1
        if terminated or truncated:
            return j + 1
    raise AssertionError("the episode did not end")


@pytest.mark.parametrize("plant", PLANTS)
@pytest.mark.parametrize("action", ["torque", "residual"])
def test_action_repeat_is_k_single_steps_with_the_action_held(plant, action):
    """k = 7 over a 50-step episode: 7 agent steps of 7 control steps and one of 1 (the held
    action truncated at the duration); observations, rewards (summed in step order),
    episode ends, info and the trace are the single-step environment's, bit for bit; in
    residual mode the scenario's controller runs every control step under the held residual."""
    one, many = _twins(7, plant, action)
    n = _held_steps(one, many, 7, [_wave(j) for j in range(20)])
    assert n == 8 and many.core.measurement.step == 50
    assert many.trace().equal(one.trace())
    one.close()
    many.close()


@pytest.mark.parametrize("plant", PLANTS)
def test_action_repeat_ends_inside_an_agent_step(plant):
    """Leaving the arena (floor half size 0.05 m at 2 m/s from the origin: ~25 control steps)
    ends the agent step at that control step, with the penalty once; a NaN action terminates
    at its first control step: both as the single steps do."""
    over = {"arena.floor_size": [0.05, 5.0]}
    sc = replace(_sc(), initial=replace(_sc().initial, v=2.0))
    one, many = _twins(10, plant, sc=sc, overrides=over)
    n = _held_steps(one, many, 10, [np.array([0.3, 0.3])] * 10)
    assert n == 3 and many.core.cause == "left the arena"
    assert many.core.measurement.step == one.core.measurement.step < 30
    one.close()
    many.close()
    one, many = _twins(10, plant)
    actions = [_wave(0), np.array([math.nan, 0.0])]
    assert _held_steps(one, many, 10, actions) == 2
    assert many.core.cause.startswith("diverged: non-finite action (nan, 0.0)")
    assert many.core.measurement.step == 10
    one.close()
    many.close()


# --- normalized actions -----------------------------------------------------------------------


@pytest.mark.parametrize(
    "actuator, kw, scale",
    [
        ({"torque_limit": 1.5}, {}, 1.5),
        ({"torque_limit": 0.25}, {}, 0.25),
        ({"torque_limit": math.inf}, {"action_scale": 2.5}, 2.5),  # unlimited: as given
        ({"torque_limit": 1.5}, {"action_scale": 0.75}, 0.75),  # below the limit
    ],
)
def test_normalized_action_is_a_times_the_limit_exactly(actuator, kw, scale):
    """``a`` in [-1, 1] is applied as ``a * scale`` [N m] (one float multiplication), a
    float32 action as its exact value times the scale; beyond [-1, 1] the actuator clips."""
    sc = _sc()
    sc = replace(sc, actuator=replace(sc.actuator, **actuator))
    env = WmrEnv(sc, "ideal", normalized=True, randomize_noise=False, **kw)
    assert env.action_space == gym.spaces.Box(-1.0, 1.0, (2,), np.float32)
    assert env.core.actions.scale == scale
    env.reset()
    for a in ([0.3, -0.7], [1.0, -1.0], np.float32([0.1, -0.123456789]), [1e-300, -0.0]):
        obs = env.step(np.asarray(a))[0]
        expect = tuple(float(x) * scale for x in a)
        assert (obs[TAU[0]], obs[TAU[1]]) == expect
    obs = env.step(np.array([3.0, -2.0]))[0]
    limit = actuator["torque_limit"]
    assert (obs[TAU[0]], obs[TAU[1]]) == (min(3 * scale, limit), max(-2 * scale, -limit))
    spec = WmrDmEnv(sc, "ideal", normalized=True, **kw).action_spec()
    assert (spec.dtype, spec.minimum, spec.maximum) == (np.float32, -1.0, 1.0)
    assert spec.name == "wheel_torques_normalized"
    env.close()


def test_residual_normalized_is_scaled_before_the_base_torques_are_added():
    sc = replace(_sc(), actuator=replace(_sc().actuator, torque_limit=math.inf))
    plain = WmrEnv(sc, "ideal", action="residual", randomize_noise=False)
    norm = WmrEnv(
        sc, "ideal", action="residual", randomize_noise=False, normalized=True, action_scale=4.0
    )
    plain.reset()
    norm.reset()
    for j in range(10):
        a = _wave(j)
        assert np.array_equal(plain.step(a * 4.0)[0], norm.step(a)[0])
    plain.close()
    norm.close()


@pytest.mark.parametrize(
    "kw, message",
    [
        (
            {"normalized": True},
            "action_scale: normalized actions need a finite torque scale [N m], and the "
            "actuator has no torque limit (actuator.torque_limit = inf); give action_scale",
        ),
        (
            {"action_scale": 2.0},
            "action_scale: scales normalized actions only; set normalized = true or drop "
            "action_scale",
        ),
        ({"normalized": True, "action_scale": math.inf}, "action_scale: must be finite, got inf"),
        ({"normalized": True, "action_scale": -1.0}, "action_scale: must be > 0, got -1.0"),
        ({"normalized": 1}, "normalized: must be true or false, got 1"),
        ({"action_repeat": 0}, "action_repeat: must be an integer >= 1, got 0"),
        ({"action_repeat": 2.0}, "action_repeat: must be an integer >= 1, got 2.0"),
        ({"action_repeat": True}, "action_repeat: must be an integer >= 1, got True"),
    ],
)
def test_bad_action_options_are_one_line_errors(kw, message):
    sc = replace(_sc(), actuator=replace(_sc().actuator, torque_limit=math.inf))
    for face in (WmrEnv, WmrDmEnv):
        with pytest.raises(ConfigError) as exc:
            face(sc, "ideal", **kw)
        assert str(exc.value) == message


def test_the_action_box_of_an_unlimited_source_and_the_spec_type():
    spec = ActionSpec(-UNLIMITED_TORQUE_BOX, UNLIMITED_TORQUE_BOX)
    assert (spec.box, spec.dtype, spec.unit, spec.torques(0.5, -2.0)) == (
        (-10.0, 10.0),
        np.float64,
        "[N m]",
        (0.5, -2.0),
    )
    norm = ActionSpec(-1.5, 1.5, normalized=True, scale=1.5)
    assert (norm.box, norm.dtype, norm.unit) == ((-1.0, 1.0), np.float32, "[1] (x 1.5 N m)")
    with pytest.raises(ConfigError, match=r"action: the box \[-inf, 10.0\] N m is not finite"):
        ActionSpec(-math.inf, 10.0)


def test_an_episode_cannot_change_the_control_period():
    env = WmrEnv(_sc(), "ideal", action_repeat=20)
    with pytest.raises(ConfigError) as exc:
        env.reset(options={"scenario": {"control_dt": 0.002}})
    assert str(exc.value) == (
        "control_dt: an episode cannot change the environment's control period (0.001 s; "
        "action_repeat and render_fps are built on it)"
    )
    env.close()


# --- render_fps -------------------------------------------------------------------------------


@pytest.mark.parametrize("k, fps", [(1, 1000), (20, 50), (50, 20), (3, 1000 / 3)])
def test_render_fps_is_one_over_the_agent_step(k, fps):
    g = WmrEnv(_sc(), "ideal", action_repeat=k)
    assert g.metadata["render_fps"] == fps and type(g.metadata["render_fps"]) is type(fps)
    assert g.agent_dt == k * g.dt
    g.close()


def test_render_fps_matches_the_interval_of_the_frames():
    """One frame per step(): consecutive frames are ``action_repeat`` control steps apart,
    so their interval [s] is 1 / render_fps; each is the frame of its state (the robot moved,
    the same state draws the same picture)."""
    sc = presets.get("tuned-circle").with_duration(0.2)
    env = WmrEnv(
        sc,
        "mujoco",
        action="residual",
        render_mode="rgb_array",
        width=64,
        height=48,
        camera="top",
        action_repeat=20,
        randomize_noise=False,
    )
    fps = env.metadata["render_fps"]
    _, info = env.reset()
    frames, steps = [env.render()], [info["step"]]
    for _ in range(3):
        info = env.step(np.zeros(2))[4]
        frames.append(env.render())
        steps.append(info["step"])
    assert fps == 50 and np.diff(steps).tolist() == [20, 20, 20]
    # 20 * 0.001 is 0.02 to one rounding: 1e-15 relative
    assert np.diff(steps)[0] * env.dt == pytest.approx(1.0 / fps, rel=1e-15)
    assert all(not np.array_equal(a, b) for a, b in zip(frames, frames[1:], strict=False))
    assert np.array_equal(frames[-1], env.render())
    env.close()


# --- gymnasium.make_vec -----------------------------------------------------------------------


def _vec_step(v, actions):
    if hasattr(v, "step_wait"):  # async: bounded, never forever
        v.step_async(actions)
        return v.step_wait(timeout=WAIT)
    return v.step(actions)


@pytest.mark.parametrize("plant", PLANTS)
@pytest.mark.parametrize("env_id", list(ENV_IDS))
def test_make_vec_sync_and_async_are_the_single_envs(env_id, plant):
    """Two sub-environments with noise, action repeat 5 and normalized actions, over 14 agent
    steps (two 6-step episodes and the NEXT_STEP autoresets between): sync, async and two
    single environments seeded ``seed + i`` (as the vector env seeds them) give the same
    observations, rewards and ends, bit for bit."""
    kw = dict(
        plant=plant,
        overrides={"duration": 0.03, "noise": {"v": 1e-3, "omega": 2e-4}},
        action_repeat=5,
        normalized=True,
    )
    rng = np.random.default_rng(5)
    actions = rng.uniform(-1, 1, (14, 2, 2)).astype(np.float32)
    runs = {}
    for mode in ("sync", "async"):
        v = gym.make_vec(
            env_id,
            num_envs=2,
            vectorization_mode=mode,
            vector_kwargs={"autoreset_mode": AutoresetMode.NEXT_STEP},
            **kw,
        )
        try:
            assert v.single_action_space == gym.spaces.Box(-1, 1, (2,), np.float32)
            obs, _ = v.reset(seed=11)
            out = [(obs, None, None, None)]
            for a in actions:
                obs, r, te, tr, _ = _vec_step(v, a)
                out.append((obs, r, te, tr))
            runs[mode] = out
        finally:
            v.close()
    singles = [gym.make(env_id, **kw) for _ in range(2)]
    first = [e.reset(seed=11 + i)[0] for i, e in enumerate(singles)]
    out = [(np.array(first), None, None, None)]
    done = [False, False]
    for a in actions:
        rows = []
        for i, e in enumerate(singles):
            if done[i]:  # NEXT_STEP: the step after an end resets, its action ignored
                rows.append((e.reset()[0], 0.0, False, False))
                done[i] = False
            else:
                o, r, te, tr, _ = e.step(a[i])
                rows.append((o, r, te, tr))
                done[i] = te or tr
        out.append(tuple(np.array(col) for col in zip(*rows, strict=True)))
    for e in singles:
        e.close()
    ends = 0
    for (so, sr, ste, stt), (ao, ar, ate, att), (o, r, te, tr) in zip(
        runs["sync"], runs["async"], out, strict=True
    ):
        assert np.array_equal(so, o) and np.array_equal(ao, o)
        if r is not None:
            assert np.array_equal(sr, r) and np.array_equal(ar, r)
            assert np.array_equal(ste, te) and np.array_equal(ate, te)
            assert np.array_equal(stt, tr) and np.array_equal(att, tr)
            ends += int(np.sum(tr))
    assert ends == 4  # both sub-envs truncated twice (6 agent steps, reset, 6 more)
    noisy = out[1][0][:, VEL.index("v")] if env_id.startswith("wmr/Vel") else None
    if noisy is not None:  # the seeds differ: so does the noise
        assert noisy[0] != noisy[1]


# --- the dm_env face --------------------------------------------------------------------------


def test_dm_env_with_repeat_and_normalized_is_the_gym_env():
    kw = dict(overrides={"duration": 0.05}, randomize_noise=False, action_repeat=10)
    dm = make_dm("wmr/VelocityTracking-v0", plant="ideal", normalized=True, **kw)
    g = WmrEnv("tuned-velocity", "ideal", normalized=True, **kw)
    ts = dm.reset()
    assert np.array_equal(ts.observation, g.reset()[0])
    for j in range(5):
        a = np.float32(np.tanh(_wave(j)))
        ts = dm.step(a)
        obs, reward, _, truncated, _ = g.step(a)
        assert np.array_equal(ts.observation, obs) and ts.reward == reward
    assert ts.last() and truncated and dm.info["step"] == 50
    dm.close()
    g.close()


class DmEnvNormalizedRepeat(test_utils.EnvironmentTestMixin, unittest.TestCase):
    """dm_env's own checks on the normalized, repeated face (float32 actions in [-1, 1])."""

    def make_object_under_test(self):
        return make_dm(
            "wmr/CircleTracking-v0",
            plant="ideal",
            overrides={"duration": 0.04},
            seed=0,
            action_repeat=4,
            normalized=True,
        )

    def make_action_sequence(self):
        spec = self.environment.action_spec()
        rng = np.random.default_rng(0)
        for _ in range(25):  # 10-step episodes: two and the restarts
            yield rng.uniform(spec.minimum, spec.maximum, spec.shape).astype(spec.dtype)


# --- Stable-Baselines3's check_env ------------------------------------------------------------

needs_sb3 = pytest.mark.skipif(not HAVE_SB3, reason="Stable-Baselines3 (the rl extra)")


@needs_sb3
@pytest.mark.parametrize("plant", PLANTS)
@pytest.mark.parametrize("env_id", list(ENV_IDS))
def test_sb3_check_env_is_clean_with_normalized_actions(env_id, plant):
    """SB3's checker (reset/step API, spaces, dtypes, its recommendations) warns nothing on
    the normalized environments; in torque units it recommends exactly what ``normalized``
    does (a symmetric [-1, 1], float32 box)."""
    from stable_baselines3.common.env_checker import check_env

    env = gym.make(env_id, plant=plant, overrides={"duration": 0.05}, action_repeat=5)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env.unwrapped)
    got = sorted(str(w.message) for w in caught)
    assert len(got) == 2, got
    assert got[0].startswith("We recommend you to use a symmetric and normalized Box action")
    assert got[1].startswith("Your action space has dtype float64, we recommend using np.float32")
    env.close()
    env = gym.make(
        env_id, plant=plant, overrides={"duration": 0.05}, action_repeat=5, normalized=True
    )
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env.unwrapped)
    env.close()

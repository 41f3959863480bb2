"""Hostile case 7 of issue 20: the environments after a bad action.

A non-finite action (NaN, +-inf) is the loop's divergence (docs/commands.md "When a run
diverges": a torque that is not finite ends the run): Gymnasium returns ``terminated=True`` with
the last valid observation, the last valid reward less the termination penalty (a finite number:
the diverged step measured nothing) and ``info["diverged"]``/``info["terminated_by"]`` saying
so; a step after it is a clear RuntimeError, ``reset()`` starts afresh. dm_env returns a LAST
TimeStep (discount 0) and its next ``step()`` starts a new episode, as dm_env's contract says. A
malformed action (wrong size, strings, booleans, complex, None, ragged) is a ValueError naming
the action, the expected two numbers and the box, and changes nothing. A plant's own divergence
(MuJoCo tipped over, the state envelope) ends the same way. In vector environments
(``gymnasium.make_vec``, sync and async) the bad action ends that sub-environment's episode
only.

Short episodes (5 to 20 steps) on the ideal plant unless MuJoCo is the point; the async vector
environments' workers are waited for with a bound (``step_wait(timeout=)``), never forever.
"""

from __future__ import annotations

import math
from decimal import Decimal
from fractions import Fraction

import numpy as np
import pytest

from wmr.api import Controller
from wmr.envs import core as C
from wmr.envs import spaces as Sp
from wmr.errors import ConfigError, one_line
from wmr.scenario import presets

gym = pytest.importorskip("gymnasium")
import dm_env  # noqa: E402
from gymnasium.vector import AutoresetMode  # noqa: E402

from wmr.envs import make_dm  # noqa: E402
from wmr.envs.dm import WmrDmEnv  # noqa: E402
from wmr.envs.gym_env import WmrEnv  # noqa: E402

DT = 1e-3  # control_dt [s] of the tuned presets
BAD = [(math.nan, 0.0), (0.0, math.inf), (-math.inf, math.nan)]
VEL = Sp.observation_fields("velocity")
T = VEL.index("t")
PENALTY = 7.5
#: A bound on one vector step's wait [s]: a worker that died or hangs fails the test instead
#: of blocking it (a healthy step of the ideal plant takes ~1 ms; the first, ~0.1 s).
WAIT = 30.0


def _sc(name="tuned-velocity", duration=0.005):
    return presets.get(name).with_duration(duration)


def _good(k):  # neither constant nor symmetric between the wheels
    return np.array([0.3 + 0.1 * k, -0.2 + 0.05 * k])


def _prefix():
    return "action: expected two real numbers (tau_r, tau_l) [N m], each within [-1.5, 1.5] "


# --- a non-finite action: the loop's divergence, both faces ----------------------------------


@pytest.mark.parametrize("bad", BAD)
@pytest.mark.parametrize("plant", ["ideal", "mujoco"])
@pytest.mark.parametrize("action", ["torque", "residual"])
def test_gym_non_finite_action_terminates_with_the_last_valid_state(bad, plant, action):
    """Two good steps, then ``bad``: terminated (not truncated), the observation and the info
    of step 2 again (the state the episode ends in), that step's reward less the penalty, the
    loop's partial trace (samples 0 and 1, those of an untouched twin); the next step a clear
    error; reset() a new episode that steps normally."""
    env = WmrEnv(_sc(), plant, action=action, termination_penalty=PENALTY, randomize_noise=False)
    twin = WmrEnv(_sc(), plant, action=action, randomize_noise=False)
    env.reset()
    twin.reset()
    for k in range(2):
        obs, r, terminated, truncated, info = env.step(_good(k))
        twin.step(_good(k))
    obs2, r2, info2 = obs.copy(), r, dict(info)
    info.clear()  # the caller's to change: the termination's info is not built from it
    obs, r, terminated, truncated, info = env.step(np.array(bad))
    assert (terminated, truncated) == (True, False)
    assert np.array_equal(obs, obs2) and np.all(np.isfinite(obs)) and obs[T] == 2 * DT
    assert r == r2 - PENALTY and math.isfinite(r)  # the same float operations: exact
    assert info == {
        **info2,
        "diverged": True,
        "terminated_by": f"diverged: non-finite action ({bad[0]!r}, {bad[1]!r}) from the agent",
    }
    assert env.core.cause == info["terminated_by"] and env.core.terminated
    for _ in range(3):  # twin: to the duration, its complete trace
        twin.step(np.zeros(2))
    full = twin.trace()
    tr = env.trace()
    assert tr.meta["status"] == "diverged" and len(tr["t"]) == 2
    assert all(np.array_equal(tr[name], full[name][:2]) for name in full.names)
    for again in (np.zeros(2), np.array(bad)):  # a step after the end, whatever the action
        with pytest.raises(
            RuntimeError, match=r"^step\(\) after the episode ended: call reset\(\)$"
        ):
            env.step(again)
    obs, info = env.reset()
    assert obs[T] == 0.0 and np.all(np.isfinite(obs)) and "diverged" not in info
    obs, _, terminated, truncated, info = env.step(_good(0))
    assert obs[T] == DT and not terminated and not truncated and "diverged" not in info
    env.close()
    twin.close()


@pytest.mark.parametrize("bad", BAD)
@pytest.mark.parametrize("plant", ["ideal", "mujoco"])
def test_dm_non_finite_action_is_a_termination_then_a_new_episode(bad, plant):
    """dm_env: LAST with discount 0, the last valid observation, the last valid reward less
    the penalty; the next step() is the FIRST of a new episode (dm_env: a step after LAST
    resets), and the one after it a MID step from t = 0."""
    env = make_dm(
        "wmr/VelocityTracking-v0", plant=plant, scenario=_sc(), seed=3, termination_penalty=PENALTY
    )
    assert env.reset().first()
    ts = env.step(_good(0))
    mid = env.step(_good(1))
    assert mid.mid()
    ts = env.step(np.array(bad))
    assert ts.step_type == dm_env.StepType.LAST and ts.last()
    assert ts.discount == 0.0 and ts.reward == mid.reward - PENALTY
    assert np.array_equal(ts.observation, mid.observation) and ts.observation[T] == 2 * DT
    assert np.all(np.isfinite(ts.observation))
    assert env.info["diverged"] is True
    assert env.info["terminated_by"] == (
        f"diverged: non-finite action ({bad[0]!r}, {bad[1]!r}) from the agent"
    )
    ts = env.step(np.array(bad))  # ignored: it starts the new episode
    assert ts.first() and ts.reward is None and ts.discount is None
    assert ts.observation[T] == 0.0 and np.all(np.isfinite(ts.observation))
    ts = env.step(_good(0))
    assert ts.mid() and ts.discount == 1.0 and ts.observation[T] == DT
    assert env.reset().first()  # and reset() works at any time
    env.close()


def test_a_finite_action_plus_the_base_torque_that_overflows_is_a_divergence():
    """Residual mode: 1e308 + 1e308 is inf; the sum is what would reach the loop, so it is
    the episode's divergence, its cause naming both parts."""
    env = C.EnvCore(_sc(), "ideal", action="residual", termination_penalty=PENALTY)
    env.start()
    env.controller.compute = lambda m: (1e308, 0.0)
    _, r, terminated, truncated, info = env.step((1e308, 0.0))
    assert (terminated, truncated) == (True, False) and math.isfinite(r)
    assert info["diverged"] is True and info["terminated_by"] == (
        "diverged: non-finite wheel torque (inf, 0.0): the action (1e+308, 0.0) plus the "
        "base controller's (1e+308, 0.0)"
    )
    env.close()


def test_a_non_finite_final_action_is_the_loops_divergence_at_the_last_sample():
    """trace(final_action) of a truncated episode: a NaN final torque is what ``wmr run``
    makes of one at the last sample, the partial trace without that sample."""
    env = C.EnvCore(_sc(), "ideal")
    env.start()
    for k in range(5):
        _, _, _, truncated, _ = env.step(_good(k))
    assert truncated
    tr = env.trace((math.nan, 0.0))
    assert tr.meta["status"] == "diverged" and len(tr["t"]) == 5 and tr["t"][-1] == 4 * DT
    assert env.trace() is tr
    env.close()


# --- a malformed action: a ValueError, nothing changed ---------------------------------------

MALFORMED = [
    (np.zeros(3), "shape (3,)"),
    ([1.0], "shape (1,)"),
    (np.zeros((2, 2)), "shape (2, 2)"),
    (5.0, "shape ()"),
    ("ab", "shape ()"),
    (["1", "2"], "dtype <U1"),
    ([True, False], "dtype bool"),
    (np.array([1 + 0j, 0j]), "dtype complex128"),
    ([None, 1.0], "dtype object"),  # numpy would make None a NaN
    ([Decimal("1"), "2"], "dtype object"),  # float("2") would take it
    ([Decimal("1"), True], "dtype object"),
    ([Decimal("1"), np.complex128(1)], "dtype object"),  # numpy would drop the imaginary part
    ([1.0, "2"], "dtype <U32"),
    ([10**400, 0], "dtype object"),  # an integer beyond the float range
    ([1.0, [2.0, 3.0]], "no array"),  # ragged
    ({"tau_r": 1.0}, "shape ()"),
]


@pytest.mark.parametrize("bad, got", MALFORMED)
def test_gym_malformed_action_is_a_value_error_and_changes_nothing(bad, got):
    """The exact one-line message (the field, two real numbers, the box, what was sent); the
    episode goes on exactly as an untouched twin's: same observation after the next step."""
    env = WmrEnv(_sc(), "ideal", randomize_noise=False)
    twin = WmrEnv(_sc(), "ideal", randomize_noise=False)
    env.reset()
    twin.reset()
    env.step(_good(0))
    twin.step(_good(0))
    with pytest.raises(ValueError) as e:
        env.step(bad)
    assert isinstance(e.value, ConfigError)  # a one-line wmr error, never a numpy one
    assert str(e.value) == (
        _prefix() + f"(beyond, the actuator clips); got {got}: {one_line(repr(bad), 80)}"
    )
    assert not env.core.done and env.core.last == tuple(_good(0).tolist())
    a, b = env.step(_good(1)), twin.step(_good(1))
    assert np.array_equal(a[0], b[0]) and a[1:4] == b[1:4] and a[0][T] == 2 * DT
    env.close()
    twin.close()


@pytest.mark.parametrize("bad, got", MALFORMED[:3] + MALFORMED[5:7])
def test_dm_malformed_action_is_a_value_error_and_the_episode_goes_on(bad, got):
    env = WmrDmEnv(_sc(), "ideal", randomize_noise=False)
    env.reset()
    with pytest.raises(ValueError, match=r"^action: expected two real numbers") as e:
        env.step(bad)
    assert str(e.value).endswith(f"got {got}: {one_line(repr(bad), 80)}")
    ts = env.step(_good(0))  # the same episode: MID at t = dt, not a restart
    assert ts.mid() and ts.observation[T] == DT
    env.close()


def test_integer_and_real_number_actions_are_taken_as_floats():
    """Integers (Python, numpy, signed or not) and real number objects take the slow path and
    are applied as the floats they are; float32 the fast one."""
    env = C.EnvCore(_sc(), "ideal")
    env.start()
    for action in (
        [1, 0],
        np.array([1, 0], dtype=np.int8),
        np.array([1, 0], dtype=np.uint16),
        np.array([1.0, 0.0], np.float32),
        [Fraction(1), np.float64(0.0)],
    ):
        m = env.step(action)[0]
        assert (m.tau_r_applied, m.tau_l_applied) == (1.0, 0.0)
        assert type(env.last[0]) is float
    env.close()


# --- a plant's own divergence: the same end --------------------------------------------------


@pytest.mark.parametrize(
    "plant, torque, steps, cause",
    [
        ("mujoco", 1e3, 14, "diverged: tipped over (tilt "),
        ("mujoco", 1e5, 0, "diverged: speed "),
        ("ideal", 1e12, 0, "diverged: speed "),
    ],
)
def test_a_plant_divergence_ends_as_a_non_finite_action_does(plant, torque, steps, cause):
    """The paper preset's unlimited torque source: 1 kN m tips the MuJoCo robot over after
    14 steps, 100 kN m leaves its speed envelope at once, 1 TN m the ideal plant's. Gymnasium:
    terminated with the last valid observation, reward and info (the tipped plant's state after
    the diverged step is not the observation: the reward is of the observation's state), less
    the penalty; dm_env: LAST, discount 0, then FIRST."""
    over = {"arena.floor_size": [1e4, 1e4], "duration": 0.1}
    env = WmrEnv(
        "paper-velocity",
        plant,
        overrides=over,
        termination_penalty=PENALTY,
        randomize_noise=False,
    )
    obs, info = env.reset()
    r = -env.dt * info_error2(env)  # step 0's: no torque applied yet
    prev = (obs, r, {**info, "error2": info_error2(env)})
    for _ in range(steps + 1):  # terminates at the last: obs[T] and info['step'] below
        obs, r, terminated, truncated, info = env.step(np.array([torque, 0.3 * torque]))
        if terminated:
            break
        prev = (obs.copy(), r, dict(info))
    assert terminated and not truncated and info["step"] == steps
    assert info["terminated_by"].startswith(cause) and info["diverged"] is True
    assert np.array_equal(obs, prev[0]) and np.all(np.isfinite(obs)) and obs[T] == steps * DT
    assert r == prev[1] - PENALTY and math.isfinite(r)
    assert {k: v for k, v in info.items() if k not in ("diverged", "terminated_by")} == prev[2]
    with pytest.raises(RuntimeError, match="call reset"):
        env.step(np.zeros(2))
    assert env.reset()[0][T] == 0.0
    env.close()
    dm = WmrDmEnv("paper-velocity", plant, overrides=over, randomize_noise=False)
    dm.reset()
    for _ in range(steps + 1):
        ts = dm.step(np.array([torque, 0.3 * torque]))
    assert ts.last() and ts.discount == 0.0 and math.isfinite(ts.reward)
    assert dm.info["diverged"] is True and dm.step(np.zeros(2)).first()
    dm.close()


def info_error2(env):
    m, p = env.core.measurement, env.core.plant
    return (p.v - m.v_ref) ** 2 + (p.omega - m.omega_ref) ** 2


def test_leaving_the_arena_is_a_termination_but_not_a_divergence():
    env = WmrEnv(_sc(duration=1.0), "ideal", overrides={"arena.floor_size": [0.02, 5.0]})
    env.reset(seed=0)
    for _ in range(1000):
        obs, _, terminated, _, info = env.step(np.array([1.5, 1.5]))
        if terminated:
            break
    assert terminated and info["terminated_by"] == "left the arena"
    assert info["diverged"] is False and obs[VEL.index("x")] > 0.02
    env.close()


# --- vector environments: the other sub-environment goes on ----------------------------------


def _vec(env_id, mode, autoreset=AutoresetMode.NEXT_STEP, **kwargs):
    return gym.make_vec(
        env_id,
        num_envs=2,
        vectorization_mode=mode,
        vector_kwargs={"autoreset_mode": autoreset},
        termination_penalty=PENALTY,
        **kwargs,
    )


def _step(v, actions):
    if hasattr(v, "step_wait"):  # async: bounded (module docstring)
        v.step_async(actions)
        return v.step_wait(timeout=WAIT)
    return v.step(actions)


def _reset(v, seed):
    if hasattr(v, "reset_wait"):
        v.reset_async(seed=seed)
        return v.reset_wait(timeout=WAIT)
    return v.reset(seed=seed)


NAN_IN_0 = np.array([[math.nan, 0.0], [0.1, 0.1]])


@pytest.mark.parametrize("mode", ["sync", "async"])
@pytest.mark.parametrize(
    "env_id, plant", [("wmr/VelocityTracking-v0", "ideal"), ("wmr/CircleTracking-v0", "mujoco")]
)
def test_vector_env_nan_in_one_sub_env_next_step_autoreset(mode, env_id, plant):
    """NEXT_STEP (the default): sub-env 0 terminates on the NaN with its last valid
    observation (t = dt) and the divergence in info (masked to it); sub-env 1 goes on (t = 2
    dt). The next step resets sub-env 0 (t = 0, reward 0) while sub-env 1 reaches 3 dt; then
    both step; reset() works after."""
    v = _vec(env_id, mode, plant=plant)
    try:
        obs, _ = _reset(v, 0)
        assert np.array_equal(obs[:, T], [0.0, 0.0])
        obs1 = _step(v, np.full((2, 2), 0.1))[0]
        obs, r, terminated, truncated, info = _step(v, NAN_IN_0)
        assert terminated.tolist() == [True, False] and truncated.tolist() == [False, False]
        assert np.array_equal(obs[0], obs1[0]) and np.all(np.isfinite(obs))
        assert np.array_equal(obs[:, T], [DT, 2 * DT]) and np.all(np.isfinite(r))
        assert info["diverged"][0] and info["_diverged"].tolist() == [True, False]
        assert info["terminated_by"][0] == "diverged: non-finite action (nan, 0.0) from the agent"
        assert info["_terminated_by"].tolist() == [True, False]
        obs, r, terminated, truncated, info = _step(v, NAN_IN_0)  # sub-env 0: reset, ignored
        assert np.array_equal(obs[:, T], [0.0, 3 * DT]) and r[0] == 0.0
        assert terminated.tolist() == [False, False] and "diverged" not in info
        obs = _step(v, np.full((2, 2), 0.1))[0]
        assert np.array_equal(obs[:, T], [DT, 4 * DT]) and np.all(np.isfinite(obs))
        obs, _ = _reset(v, 1)
        assert np.array_equal(obs[:, T], [0.0, 0.0])
        assert np.array_equal(_step(v, np.zeros((2, 2)))[0][:, T], [DT, DT])
    finally:
        v.close()


@pytest.mark.parametrize("mode", ["sync", "async"])
def test_vector_env_nan_in_one_sub_env_same_step_autoreset(mode):
    """SAME_STEP: sub-env 0 is reset within the NaN step (t = 0), its final observation (the
    last valid one, t = dt) and info (diverged) in info["final_obs"]/["final_info"]; sub-env
    1 goes on."""
    v = _vec("wmr/VelocityTracking-v0", mode, AutoresetMode.SAME_STEP, plant="ideal")
    try:
        _reset(v, 0)
        obs1 = _step(v, np.full((2, 2), 0.1))[0]
        obs, r, terminated, _, info = _step(v, NAN_IN_0)
        assert terminated.tolist() == [True, False] and np.all(np.isfinite(r))
        assert np.array_equal(obs[:, T], [0.0, 2 * DT]) and np.all(np.isfinite(obs))
        assert info["_final_obs"].tolist() == [True, False]
        assert np.array_equal(info["final_obs"][0], obs1[0])
        assert info["final_info"]["diverged"][0] and info["final_info"]["_diverged"][0]
        obs = _step(v, np.full((2, 2), 0.1))[0]
        assert np.array_equal(obs[:, T], [DT, 3 * DT])
    finally:
        v.close()


class _Breaks(Controller):
    """Recorded into the trace (torque mode); its record() raises at record index 1 (step 1)."""

    signals = ("probe",)

    def compute(self, m):
        return 0.0, 0.0

    def record(self, j):
        if j == 1:
            raise RuntimeError("boom")


def test_an_error_inside_the_loop_ends_the_episode_and_says_so_on_the_next_step():
    """A recorded controller's record() raising inside the loop: the PluginError propagates
    (as the loop names it: the agent, the step), the loop is over, and the next step is the clear
    RuntimeError (it was a bare StopIteration); reset() works."""
    env = WmrEnv(_sc(), "ideal", controller=_Breaks(), randomize_noise=False)
    env.reset()
    env.step(np.zeros(2))
    with pytest.raises(
        ConfigError,
        match=r"^controller: 'agent' raised RuntimeError at step 1 \(t = 0.001 s\): boom$",
    ):
        env.step(np.zeros(2))
    with pytest.raises(RuntimeError, match=r"^step\(\) after the episode ended: call reset\(\)$"):
        env.step(np.zeros(2))
    assert env.reset()[0][T] == 0.0 and env.step(np.zeros(2))[0][T] == DT
    env.close()

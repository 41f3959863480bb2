"""controller.kind = "policy" (wmr.baselines.policy): a Stable-Baselines3 model as a controller.
Its torques are model.predict's on the observation the Gymnasium environment gives the agent,
held over the action repeat: a closed-loop run equals the environment's episode driven by
the same model, bit for bit, on both plants and in batches (the per-run engine). Bad input
(a missing file, an unknown algorithm, SB3 not installed, a model of other spaces) is one
line naming the field, exit 2, nothing written; those that need no model are tested without
SB3."""

from __future__ import annotations

import importlib.util
import sys
from dataclasses import replace

import numpy as np
import pytest

from wmr import cli, loop
from wmr import scenario as S
from wmr.errors import ConfigError
from wmr.scenario import override, presets

HAVE_SB3 = importlib.util.find_spec("stable_baselines3") is not None
needs_sb3 = pytest.mark.skipif(not HAVE_SB3, reason="Stable-Baselines3 (the rl extra)")
PRESET = {"velocity": "tuned-velocity", "trajectory": "tuned-circle"}
REPEAT = 10


def _policy(mode="velocity", duration=0.2, **params):
    sc = presets.get(PRESET[mode]).with_duration(duration)
    # the one way to switch a preset's controller: the paper's keys go with the old one
    return override(sc, {"controller": {"kind": "policy", "params": params}})


def _toml(tmp_path, params: str) -> str:
    path = tmp_path / "s.toml"
    path.write_text(
        f'mode = "velocity"\nduration = 0.1\n[controller]\nkind = "policy"\n'
        f"[controller.params]\n{params}\n"
    )
    return str(path)


def _cli_error(tmp_path, capsys, params: str) -> str:
    out = tmp_path / "out"
    rc = cli.main(["run", _toml(tmp_path, params), "--out", str(out), "--no-figures"])
    assert rc == 2 and not out.exists()  # nothing written
    err = capsys.readouterr().err
    assert err.count("\n") == 1  # one line
    return err


# --- bad input, with or without SB3 ------------------------------------------------------------


def test_a_missing_policy_file_is_one_line_exit_2(tmp_path, capsys):
    err = _cli_error(tmp_path, capsys, 'file = "nope.zip"')
    path = tmp_path / "nope.zip"  # relative to the scenario file
    assert err == f"wmr: error: controller.params.file: no such file: {str(path)!r}\n"


@pytest.mark.parametrize(
    "params, message",
    [
        (
            'file = "m.zip"\nalgorithm = "PPO2"',
            "controller.params.algorithm: 'PPO2' is not one of 'PPO', 'A2C', 'SAC', 'TD3', 'DDPG'",
        ),
        (
            'algorithm = "PPO"',
            "controller.params.file: required for controller.kind 'policy' (the path of a "
            "Stable-Baselines3 model, .zip)",
        ),
        (
            'file = "m.zip"\nrepeat = 10',
            "controller.params.repeat: unknown key for controller.kind 'policy'; valid keys: "
            "file, algorithm, action_repeat, normalized, action_scale, deterministic",
        ),
        (
            'file = "m.zip"\naction_repeat = 0',
            "controller.params.action_repeat: must be an integer >= 1, got 0",
        ),
        (
            'file = "m.zip"\nnormalized = "yes"',
            "controller.params.normalized: must be true or false, got 'yes'",
        ),
        (
            'file = "m.zip"\naction_scale = -1.0',
            "controller.params.action_scale: must be > 0, got -1.0",
        ),
        (
            'file = ""',
            "controller.params.file: expected the path of a Stable-Baselines3 model (.zip), got ''",
        ),
    ],
)
def test_bad_policy_params_are_one_line_exit_2(tmp_path, capsys, params, message):
    (tmp_path / "m.zip").write_bytes(b"not a model")
    assert _cli_error(tmp_path, capsys, params) == f"wmr: error: {message}\n"


def test_without_sb3_the_policy_names_the_extra(tmp_path, capsys, monkeypatch):
    """The scenario is valid (its file exists): building the controller needs SB3."""
    (tmp_path / "m.zip").write_bytes(b"not a model")
    monkeypatch.setitem(sys.modules, "stable_baselines3", None)  # import raises ImportError
    err = _cli_error(tmp_path, capsys, 'file = "m.zip"')
    assert err == (
        "wmr: error: controller.kind: 'policy' needs Stable-Baselines3, which is not installed "
        "(pip install 'wmr[rl]')\n"
    )


def test_an_unlimited_source_needs_an_action_scale_for_normalized_actions(tmp_path, capsys):
    (tmp_path / "m.zip").write_bytes(b"not a model")
    path = _toml(tmp_path, 'file = "m.zip"\nnormalized = true')
    with open(path, "a") as f:
        f.write("[actuator]\ntorque_limit = inf\n")
    out = tmp_path / "out"
    assert cli.main(["run", path, "--out", str(out), "--no-figures"]) == 2
    assert capsys.readouterr().err == (
        "wmr: error: controller.params.action_scale: normalized actions need a finite torque "
        "scale [N m], and the actuator has no torque limit (actuator.torque_limit = inf); give "
        "controller.params.action_scale\n"
    )
    assert not out.exists()


def test_the_file_is_relative_to_the_scenario_file_and_round_trips(tmp_path):
    (tmp_path / "m.zip").write_bytes(b"x")
    sc = S.load(_toml(tmp_path, 'file = "m.zip"\naction_repeat = 20'))
    params = dict(sc.controller.params)
    assert params == {"file": str(tmp_path / "m.zip"), "action_repeat": 20}
    assert S.from_dict(S.to_dict(sc)) == sc  # written into an output dir, read back


# --- with a model ------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def models(tmp_path_factory):
    """One PPO model per mode, trained on nothing: its action net's weights scaled by 30 so
    that its deterministic actions vary (a fresh net's are ~0)."""
    if not HAVE_SB3:
        pytest.skip("Stable-Baselines3 (the rl extra)")
    import torch
    from stable_baselines3 import PPO

    from wmr.envs.gym_env import WmrEnv

    out = {}
    for mode, preset in PRESET.items():
        env = WmrEnv(preset, "ideal", action_repeat=REPEAT, normalized=True)
        model = PPO("MlpPolicy", env, seed=0, device="cpu", n_steps=64, batch_size=64)
        with torch.no_grad():
            for p in model.policy.action_net.parameters():
                p.mul_(30.0)
        path = tmp_path_factory.mktemp("policy") / f"{mode}.zip"
        model.save(path)
        out[mode] = (str(path), PPO.load(path, device="cpu"))
        env.close()
    return out


def _kw(models, mode="velocity"):
    return {"file": models[mode][0], "action_repeat": REPEAT, "normalized": True}


@needs_sb3
def test_the_torques_are_model_predict_on_the_envs_observation(models):
    """On the environment's observations along an episode: the controller's torques are
    ``model.predict(obs, deterministic=True)`` times 1.5 N m at each agent step (every
    REPEAT control steps) and held in between."""
    from wmr.baselines.policy import PolicyController
    from wmr.envs import measurement_from
    from wmr.envs.gym_env import WmrEnv

    sc = _policy(**_kw(models))
    model = models["velocity"][1]
    ctrl = PolicyController(sc)
    env = WmrEnv(sc, "ideal", randomize_noise=False)  # torque units: the held torques sent
    obs, _ = env.reset()
    ctrl.reset(measurement_from(obs, env))
    distinct = set()
    held = None
    for k in range(40):
        tau = ctrl.compute(measurement_from(obs, env))
        if k % REPEAT == 0:
            a = model.predict(obs, deterministic=True)[0]
            held = (float(a[0]) * 1.5, float(a[1]) * 1.5)
            distinct.add(held)
        assert tau == held
        obs = env.step(np.array(tau))[0]
    assert len(distinct) == 4  # the policy's actions change between agent steps
    env.close()


def _episode_trace(sc, plant, model, mode):
    """The environment's episode of ``sc``, its agent ``model`` (the record at t = T holds the
    policy's action at that sample, as the loop computes it there)."""
    from wmr.envs.gym_env import WmrEnv

    env = WmrEnv(sc, plant, action_repeat=REPEAT, normalized=True, randomize_noise=False)
    obs, _ = env.reset()
    truncated = False
    while not truncated:
        obs, _, terminated, truncated, _ = env.step(model.predict(obs, deterministic=True)[0])
        assert not terminated
    trace = env.trace(model.predict(obs, deterministic=True)[0])
    env.close()
    return trace


@needs_sb3
@pytest.mark.parametrize("plant", ["ideal", "mujoco"])
@pytest.mark.parametrize("mode", ["velocity", "trajectory"])
def test_a_policy_run_is_the_envs_episode_bit_for_bit(models, plant, mode):
    """``wmr.loop.run`` of a policy scenario and the environment's episode driven by the same
    model: every signal they share is equal bit for bit (the state, the torques, the
    references); the run records the policy's actions and its metadata."""
    sc = _policy(mode, **_kw(models, mode))
    ref = loop.run(sc, plant)
    ep = _episode_trace(sc, plant, models[mode][1], mode)
    shared = [k for k in ep.names if k in ref.names]
    assert len(shared) == len(ep.names)
    for k in shared:
        assert np.array_equal(ref[k], ep[k], equal_nan=True), k
    # the recorded action is held over each agent step, and the commanded torques are it
    # times 1.5 N m (SB3's predict clips it into [-1, 1]: within the limit)
    a = ref["policy_a_r"]
    assert np.array_equal(a[:-1].reshape(-1, REPEAT), np.repeat(a[:-1:REPEAT, None], REPEAT, 1))
    assert np.array_equal(ref["tau_r"], a * 1.5)
    assert np.unique(a[::REPEAT]).size == a[::REPEAT].size  # a new action each agent step
    assert ref.meta["controller"] == {
        "name": "policy",
        "file": models[mode][0],
        "algorithm": "PPO",
        "action_repeat": REPEAT,
        "normalized": True,
        "action_scale": 1.5,
        "deterministic": True,
    }


@needs_sb3
def test_a_batch_of_policy_runs_is_per_run_and_equals_single_runs(models):
    from wmr import batch

    sc = _policy(**_kw(models))
    other = replace(sc, initial=replace(sc.initial, v=0.5))
    result = batch.run([sc, other], "ideal", keep_traces="all")
    assert result.engine == "per-run" and result.status == ["completed", "completed"]
    for i, s in enumerate((sc, other)):
        assert result.traces[i].equal(loop.run(s, "ideal"))


@needs_sb3
def test_a_model_of_other_spaces_is_one_line(models, tmp_path):
    kw = _kw(models)
    with pytest.raises(ConfigError) as exc:
        loop.run(_policy(**{**kw, "normalized": False}), "ideal")
    assert str(exc.value) == (
        "controller.params.normalized: the policy's action box is [[-1. -1.], [1. 1.]]; this "
        "scenario's is [-1.5, 1.5] per wheel (normalized = false, actuator.torque_limit)"
    )
    with pytest.raises(ConfigError) as exc:
        loop.run(_policy("trajectory", **kw), "ideal")  # a velocity-mode model
    assert str(exc.value) == (
        "controller.params.file: the policy observes shape (14,); a trajectory-mode "
        "scenario's observation has shape (18,) (wmr.envs.spaces.observation_fields)"
    )
    bad = tmp_path / "bad.zip"
    bad.write_bytes(b"not a zip")
    with pytest.raises(ConfigError) as exc:
        loop.run(_policy(**{**kw, "file": str(bad)}), "ideal")
    assert str(exc.value).startswith(
        f"controller.params.file: {str(bad)!r} is not a Stable-Baselines3 PPO model ("
    )
    assert "\n" not in str(exc.value)

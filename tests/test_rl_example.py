"""examples/rl: the committed PPO run of train_ppo.py and the scenario that runs its policy.
The scenario is the training environment's (the preset, the duration, the action options);
the learning curve's CSV, evaluation.json and the numbers printed in docs/rl.md agree; the
scenario controller's return is recomputed exactly and, with SB3, the policy's by rerunning the
committed model."""

from __future__ import annotations

import csv
import importlib.util
import json
import re
import sys
from pathlib import Path

import numpy as np
import pytest

from wmr import scenario as S
from wmr.scenario import presets

ROOT = Path(__file__).resolve().parent.parent
RL = ROOT / "examples" / "rl"
HAVE_SB3 = importlib.util.find_spec("stable_baselines3") is not None
gym = pytest.importorskip("gymnasium")


@pytest.fixture(scope="module")
def train():
    sys.path.insert(0, str(RL))
    try:
        import train_ppo
    finally:
        sys.path.remove(str(RL))
    return train_ppo


@pytest.fixture(scope="module")
def committed():
    rows = list(csv.DictReader((RL / "learning_curve.csv").open()))
    return rows, json.loads((RL / "evaluation.json").read_text())


def test_policy_toml_is_the_training_environments_scenario(train):
    """Everything the environment steps is the preset's at the training duration; the policy's
    params are the training options; the model file is the committed one (< 1 MB)."""
    sc = S.load(RL / "policy.toml")
    base = presets.get(train.SCENARIO).with_duration(train.DURATION)
    same = ("mode", "duration", "control_dt", "reference", "initial", "actuator")
    same += ("disturbances", "robot", "noise", "arena", "nominal", "sensors", "events", "mujoco")
    for name in same:
        assert getattr(sc, name) == getattr(base, name), name
    assert sc.controller.kind == "policy"
    assert dict(sc.controller.params) == {
        "file": str(RL / "ppo.zip"),
        "algorithm": "PPO",
        **train.ENV_KWARGS,
    }
    assert (RL / "ppo.zip").stat().st_size < 1_000_000


def test_the_learning_curve_csv_and_the_evaluation_agree(committed, train):
    rows, ev = committed
    n = int(train.DURATION / 0.001) // train.ENV_KWARGS["action_repeat"]  # 400 agent steps
    assert len(rows) == ev["episodes"] and ev["timesteps"] == train.TIMESTEPS
    assert [int(r["episode"]) for r in rows] == list(range(1, len(rows) + 1))
    assert all(int(r["length"]) == n for r in rows)  # every episode ran to its truncation
    assert [int(r["timesteps"]) for r in rows] == [n * (i + 1) for i in range(len(rows))]
    assert ev["env"] == {
        "id": train.ENV_ID,
        "scenario": train.SCENARIO,
        "duration": train.DURATION,
        **train.ENV_KWARGS,
    }


def test_the_docs_numbers_are_the_committed_runs(committed):
    rows, ev = committed
    ret = [float(r["return"]) for r in rows]
    expect = [
        f"| {len(rows)} episodes, {ev['timesteps']} timesteps | episode return |",
        f"| first training episode | {ret[0]:.3f} |",
        f"| mean of the first 10 training episodes | {np.mean(ret[:10]):.3f} |",
        f"| mean of the last 10 training episodes | {np.mean(ret[-10:]):.3f} |",
        f"| the trained policy, deterministic | {ev['return_policy']:.3f} |",
        f"| zero torque | {ev['return_zero_torque']:.3f} |",
    ]
    page = (ROOT / "docs" / "rl.md").read_text()
    block = re.search(r"<!-- rl-numbers -->\n(.*?)<!-- /rl-numbers -->", page, re.S).group(1)
    for line in expect:
        assert line in block.splitlines(), line
    own = f'`action="residual"` with 0) | {ev["return_paper_controller"]:.3f} |'
    assert block.splitlines()[6].endswith(own)


def _return(train, act, **kw) -> float:
    env = train.make_env(**kw)
    try:
        return train.episode_return(env, act)
    finally:
        env.close()


def test_the_scenario_controllers_and_zero_torques_returns_are_recomputed(committed, train):
    """No model involved: the same float64 sums on any machine (1e-12 relative: libm's sin in
    the disturbance may differ by an ulp between platforms)."""
    _, ev = committed
    zero = _return(train, lambda obs: np.zeros(2, np.float32))
    paper = _return(train, lambda obs: np.zeros(2, np.float32), action="residual")
    assert zero == pytest.approx(ev["return_zero_torque"], rel=1e-12)
    assert paper == pytest.approx(ev["return_paper_controller"], rel=1e-12)


@pytest.mark.skipif(not HAVE_SB3, reason="Stable-Baselines3 (the rl extra)")
def test_the_committed_policys_return_is_recomputed(committed, train):
    """The committed model, deterministic, on the training environment: the return of
    evaluation.json (1e-6 relative: the float32 network's matrix products may be summed in
    another order by another CPU's kernels; here, the same machine, it is exact)."""
    from stable_baselines3 import PPO

    _, ev = committed
    model = PPO.load(RL / "ppo.zip", device="cpu")
    got = _return(train, lambda obs: model.predict(obs, deterministic=True)[0])
    assert got == pytest.approx(ev["return_policy"], rel=1e-6)

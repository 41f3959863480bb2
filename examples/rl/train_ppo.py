"""Train PPO (Stable-Baselines3) on wmr's velocity-tracking Gymnasium environment and save the
model and its learning curve (``pip install -e ".[rl]"``; docs/rl.md).

The environment: ``wmr/VelocityTracking-v0`` on the ideal plant (the ``tuned-velocity``
preset: v_d = 2 m/s, omega_d = 1 rad/s, the paper's sinusoidal disturbance, 1.5 N m motors),
4 s episodes, the agent acting at 100 Hz (``action_repeat = 10`` over the 1 kHz loop) with
normalized actions (``[-1, 1]`` per wheel, times 1.5 N m). examples/rl/policy.toml runs the
saved policy with ``wmr run`` (its ``[controller.params]`` are :data:`ENV_KWARGS`'s).

Writes into ``--out`` (default: this file's directory): ``ppo.zip`` (the model),
``learning_curve.csv`` (one row per training episode: the timesteps at its end, its return
and length), ``learning_curve.png`` (return vs timesteps, with a moving mean) and
``evaluation.json`` (the deterministic policy's return on one episode beside the scenario's
own controller's, the paper's eq. 22 with its DOB, on the same environment). Runs once, with a
fixed seed, on one CPU thread (minutes for the default budget)::

    python examples/rl/train_ppo.py                 # 100 000 timesteps
    python examples/rl/train_ppo.py --timesteps 5000 --out /tmp/ppo
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
from pathlib import Path

import numpy as np

ENV_ID = "wmr/VelocityTracking-v0"
SCENARIO = "tuned-velocity"
DURATION = 4.0  # [s] per episode: 400 agent steps
#: The environment's options, and the policy controller's [controller.params] in policy.toml.
ENV_KWARGS = {"action_repeat": 10, "normalized": True}
TIMESTEPS = 100_000
SEED = 0
HERE = Path(__file__).resolve().parent


def make_env(**kwargs):
    import gymnasium as gym

    import wmr.envs  # noqa: F401  (registers the ids)

    return gym.make(
        ENV_ID,
        scenario=SCENARIO,
        plant="ideal",
        overrides={"duration": DURATION},
        randomize_noise=False,
        **ENV_KWARGS,
        **kwargs,
    )


def episode_return(env, act) -> float:
    """The return of one episode of ``env`` with ``act(obs) -> action``."""
    obs, _ = env.reset(seed=SEED)
    total, done = 0.0, False
    while not done:
        obs, reward, terminated, truncated, _ = env.step(act(obs))
        total += reward
        done = terminated or truncated
    return total


def write_figure(rows, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    steps = np.array([r["timesteps"] for r in rows])
    ret = np.array([r["return"] for r in rows])
    k = min(10, len(ret))
    mean = np.convolve(ret, np.ones(k) / k, mode="valid")
    fig, ax = plt.subplots(figsize=(6.4, 3.6), layout="constrained")
    ax.plot(steps, ret, ".", ms=3, alpha=0.5, label="episode return")
    ax.plot(steps[k - 1 :], mean, "-", label=f"mean of {k} episodes")
    ax.set_xlabel("timesteps (agent steps at 100 Hz)")
    ax.set_ylabel("episode return")
    ax.set_title(f"PPO on {ENV_ID} (ideal plant, {DURATION:g} s episodes)")
    ax.grid(alpha=0.3)
    ax.legend()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--timesteps", type=int, default=TIMESTEPS)
    p.add_argument("--out", type=Path, default=HERE)
    args = p.parse_args(argv)
    try:
        import torch
        from stable_baselines3 import PPO
        from stable_baselines3.common.monitor import Monitor
    except ImportError:
        print("train_ppo.py: needs Stable-Baselines3: pip install -e '.[rl]'", file=sys.stderr)
        return 2
    torch.manual_seed(SEED)
    torch.set_num_threads(1)  # a small MLP: one thread is as fast, and the run is reproducible
    args.out.mkdir(parents=True, exist_ok=True)
    env = Monitor(make_env())  # records each episode's return and length
    model = PPO("MlpPolicy", env, seed=SEED, device="cpu", verbose=0)
    model.learn(total_timesteps=args.timesteps)
    model.save(args.out / "ppo.zip")

    rows = [
        {"episode": i + 1, "timesteps": int(t), "return": float(r), "length": int(n)}
        for i, (t, r, n) in enumerate(
            zip(
                np.cumsum(env.get_episode_lengths()),
                env.get_episode_rewards(),
                env.get_episode_lengths(),
                strict=True,
            )
        )
    ]
    with open(args.out / "learning_curve.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=["episode", "timesteps", "return", "length"])
        w.writeheader()
        w.writerows(rows)
    write_figure(rows, args.out / "learning_curve.png")

    # the trained policy (deterministic) and the scenario's own controller (residual 0) on
    # the same episode
    policy = episode_return(make_env(), lambda obs: model.predict(obs, deterministic=True)[0])
    paper = episode_return(make_env(action="residual"), lambda obs: np.zeros(2, np.float32))
    zero = episode_return(make_env(), lambda obs: np.zeros(2, np.float32))
    evaluation = {
        "timesteps": args.timesteps,
        "episodes": len(rows),
        "seed": SEED,
        "env": {"id": ENV_ID, "scenario": SCENARIO, "duration": DURATION, **ENV_KWARGS},
        "return_policy": policy,
        "return_paper_controller": paper,
        "return_zero_torque": zero,
        "versions": {
            "stable_baselines3": __import__("stable_baselines3").__version__,
            "torch": torch.__version__,
        },
    }
    (args.out / "evaluation.json").write_text(json.dumps(evaluation, indent=2) + "\n")
    print(
        f"{len(rows)} episodes, {args.timesteps} timesteps: return {rows[0]['return']:.3f} "
        f"(first episode) -> {rows[-1]['return']:.3f} (last); deterministic policy "
        f"{policy:.3f}, paper controller {paper:.3f}, zero torque {zero:.3f}; wrote "
        f"{args.out}/ppo.zip, learning_curve.csv, learning_curve.png, evaluation.json"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""The same environments as :class:`dm_env.Environment` (dm_env comes with dm_control: no new
dependency): :class:`WmrDmEnv`, with :class:`dm_env.TimeStep` and specs.

Observation, action, reward and episode ends are those of :mod:`wmr.envs.core`; truncation at
the scenario's duration is ``dm_env.truncation`` (discount 1), a termination (the robot left
the arena, tipped over or the run diverged: a NaN or inf action too) ``dm_env.termination``
(discount 0); the step after either starts a new episode (dm_env's contract). A malformed
action (not two real numbers) raises ValueError and the episode goes on. The measurement-noise
seed of each episode is drawn from a generator seeded by ``seed``. The ``info`` of the last
step (the true disturbance d_v [N], d_w [N m]; ``terminated_by``, ``diverged``) is
:attr:`WmrDmEnv.info`.
"""

from __future__ import annotations

import dm_env
import numpy as np
from dm_env import specs

from wmr.envs.core import EnvCore


class WmrDmEnv(dm_env.Environment):
    """A scenario as a dm_env environment; arguments as :class:`wmr.envs.core.EnvCore`
    (``action_repeat``, ``normalized`` and ``action_scale`` included: the action spec is fixed
    at construction, ``[-1, 1]`` normalized), plus ``seed`` (the noise seeds) and
    ``randomize_noise`` (False: the scenario's own noise seed, as ``wmr run``)."""

    def __init__(
        self,
        scenario="tuned-circle",
        plant: str = "mujoco",
        *,
        action: str = "torque",
        seed: int | None = None,
        randomize_noise: bool = True,
        mode: str | None = None,
        overrides=None,
        torque_weight: float = 0.01,
        termination_penalty: float = 100.0,
        controller=None,
        filmed: bool = False,
        action_repeat: int = 1,
        normalized: bool = False,
        action_scale: float | None = None,
    ):
        self.core = EnvCore(
            scenario,
            plant,
            action=action,
            mode=mode,
            overrides=overrides,
            torque_weight=torque_weight,
            termination_penalty=termination_penalty,
            controller=controller,
            filmed=filmed,
            action_repeat=action_repeat,
            normalized=normalized,
            action_scale=action_scale,
        )
        self._rng = np.random.default_rng(seed)
        self.randomize_noise = bool(randomize_noise)
        self._running = False
        self.info: dict = {}

    def reset(self, options: dict | None = None) -> dm_env.TimeStep:
        """A new episode; ``options={"scenario": {...}}`` as for the Gymnasium environment."""
        noise_seed = int(self._rng.integers(2**31)) if self.randomize_noise else None
        m = self.core.start((options or {}).get("scenario"), noise_seed)
        self._running = True
        self.info = self.core.info(m)
        return dm_env.restart(self.core.observation(m))

    def step(self, action) -> dm_env.TimeStep:
        if not self._running:  # a fresh environment, or the last episode ended
            return self.reset()
        m, reward, terminated, truncated, self.info = self.core.step(action)
        obs = self.core.observation(m)
        if terminated:
            self._running = False
            return dm_env.termination(float(reward), obs)
        if truncated:
            self._running = False
            return dm_env.truncation(float(reward), obs)
        return dm_env.transition(float(reward), obs)

    def observation_spec(self):
        return specs.Array((len(self.core.fields),), np.float64, name="observation")

    def action_spec(self):
        core = self.core
        return specs.BoundedArray(
            (2,),
            core.actions.dtype,
            core.action_low,
            core.action_high,
            name=("wheel_torques" if core.action == "torque" else "residual_wheel_torques")
            + ("_normalized" if core.actions.normalized else ""),
        )

    def trace(self, final_action=None):
        """The episode's :class:`~wmr.trace.Trace` (:meth:`wmr.envs.core.EnvCore.trace`)."""
        return self.core.trace(final_action)

    def render(self, width: int = 640, height: int = 480, camera: str = "track"):
        """A frame of the MuJoCo plant (made with ``filmed=True``)."""
        return self.core.frame(width, height, camera)

    def close(self) -> None:
        self.core.close()

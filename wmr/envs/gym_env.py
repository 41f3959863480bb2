"""The Gymnasium environment (``pip install -e ".[gym]"``): :class:`WmrEnv`, registered as
``wmr/VelocityTracking-v0`` and ``wmr/CircleTracking-v0`` by :func:`wmr.envs.register`.

Spaces, reward, termination and ``info`` are those of :mod:`wmr.envs.core`:

* observation: ``Box(-inf, inf, (n,), float64)``, the entries
  :func:`wmr.envs.spaces.observation_fields` names (t [s], measured v [m/s] and omega [rad/s] with
  the scenario's noise, pose [m, m, rad], wheel speeds [rad/s], the torques applied over the
  previous step [N m], and the reference: velocity mode v_d, omega_d and their rates; trajectory
  mode the reference pose and speeds and the pose error of eq. 32), float64 so that a controller as
  agent sees exactly what it would in ``wmr run``;
* action: ``Box(lo, hi, (2,), float64)`` [N m] per wheel from the actuator's torque range at
  rest (``actuator.torque_range(0)``), ``+-UNLIMITED_TORQUE_BOX`` for an unlimited actuator, or
  with ``normalized=True`` ``Box(-1, 1, (2,), float32)``, scaled to the torque limit (or to
  ``action_scale`` [N m]; :mod:`wmr.envs.actions`); torques (``action="torque"``) or a residual
  on the scenario's controller (``action="residual"``). The space is built once, from the
  scenario the environment is made with: a reset's scenario keys never change it (Gymnasium's
  vector environments need fixed spaces). Values outside the box reach the actuator, which
  clips to its own limit (that of the episode's scenario). A NaN or inf action
  terminates the episode as a divergence (the last valid observation, ``info["diverged"]``);
  a step after ``terminated`` or ``truncated`` raises RuntimeError until ``reset()``. A
  malformed action (not two real numbers) raises ValueError and changes nothing.
* ``action_repeat=k``: each action is held over ``k`` control steps (the agent acts at ``1 /
  (k control_dt)``; the reward summed over them, the episode's end checked after each);
  ``metadata["render_fps"]`` is then ``1 / (k control_dt)``, the rate of the frames
  ``render()`` returns, one per ``step``.

Vector environments: ``gymnasium.make_vec("wmr/VelocityTracking-v0", num_envs=n,
vectorization_mode="sync" | "async", plant="ideal", action_repeat=20, normalized=True)``.

``reset(seed=, options={"scenario": {...}})``: the scenario keys apply to that episode (nested
tables or dotted keys, as in a TOML file); the episode's measurement-noise seed is drawn from
the environment's seeded generator (same seed, same observations) unless the options set
``noise.seed`` or the environment was made with ``randomize_noise=False`` (then the scenario's
own seed, as ``wmr run``).
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np

from wmr.envs.core import EnvCore


class WmrEnv(gym.Env):
    """A scenario as a Gymnasium environment (see the module docstring).

    Args:
        scenario: A Scenario, a preset or study name, or a TOML path.
        plant: ``"ideal"`` or ``"mujoco"``.
        action: ``"torque"`` or ``"residual"``.
        render_mode: None or ``"rgb_array"`` (frames of the MuJoCo plant, ``width`` x
            ``height`` px, ``camera`` ``"track"`` or ``"top"``).
        randomize_noise: Draw each episode's noise seed from the environment's generator.
        mode: The scenario mode the registered id stands for (checked).
        overrides: As :class:`wmr.envs.core.EnvCore` (so are ``torque_weight``,
            ``termination_penalty``, ``controller``, ``action_repeat``, ``normalized`` and
            ``action_scale``).
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 1000}

    def __init__(
        self,
        scenario="tuned-circle",
        plant: str = "mujoco",
        *,
        action: str = "torque",
        render_mode: str | None = None,
        randomize_noise: bool = True,
        mode: str | None = None,
        overrides=None,
        torque_weight: float = 0.01,
        termination_penalty: float = 100.0,
        controller=None,
        width: int = 640,
        height: int = 480,
        camera: str = "track",
        action_repeat: int = 1,
        normalized: bool = False,
        action_scale: float | None = None,
    ):
        from wmr.errors import ConfigError

        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ConfigError(f"render_mode: {render_mode!r} is not one of None, 'rgb_array'")
        self.render_mode = render_mode
        self.core = EnvCore(
            scenario,
            plant,
            action=action,
            mode=mode,
            overrides=overrides,
            torque_weight=torque_weight,
            termination_penalty=termination_penalty,
            controller=controller,
            filmed=render_mode == "rgb_array",
            action_repeat=action_repeat,
            normalized=normalized,
            action_scale=action_scale,
        )
        self.randomize_noise = bool(randomize_noise)
        self._size = (int(width), int(height), camera)
        core = self.core
        # one frame per step(): agent_dt = action_repeat * control_dt apart
        # frames are of the MuJoCo plant: the ideal plant's environment renders nothing
        self.metadata = {
            **self.metadata,
            "render_fps": _fps(core.agent_dt),
            "render_modes": ["rgb_array"] if plant == "mujoco" else [],
        }
        self.dt = core.dt
        self.agent_dt = core.agent_dt
        n = len(core.fields)
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, (n,), np.float64)
        self.action_space = gym.spaces.Box(
            core.action_low, core.action_high, (2,), core.actions.dtype
        )

    @property
    def scenario(self):
        """The current episode's scenario."""
        return self.core.scenario

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        options = dict(options or {})
        unknown = set(options) - {"scenario"}
        if unknown:
            from wmr.errors import ConfigError

            raise ConfigError(
                f"options: unknown key(s) {', '.join(sorted(unknown))}; valid: scenario"
            )
        noise_seed = int(self.np_random.integers(2**31)) if self.randomize_noise else None
        m = self.core.start(options.get("scenario"), noise_seed)
        return self.core.observation(m), self.core.info(m)

    def step(self, action):
        m, reward, terminated, truncated, info = self.core.step(action)
        return self.core.observation(m), float(reward), terminated, truncated, info

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        width, height, camera = self._size
        return self.core.frame(width, height, camera)

    def trace(self, final_action=None):
        """The episode's :class:`~wmr.trace.Trace` (:meth:`wmr.envs.core.EnvCore.trace`)."""
        return self.core.trace(final_action)

    def close(self):
        self.core.close()


def _fps(period: float) -> int | float:
    """The frame rate [1/s] of frames ``period`` [s] apart: an integer where ``1 / period`` is
    one (1000, 50, 20 for 1 ms x 1, 20, 50), else the float (333.33... for 3 ms)."""
    fps = 1.0 / period
    return int(fps) if fps.is_integer() else fps

"""One agent-driven episode of a scenario, over the loop's stepping core (:func:`wmr.loop.steps`
with ``external=True``): what the Gymnasium and dm_env environments share.

Per agent step the agent sees the observation vector (:func:`observation_fields`: the
:class:`~wmr.api.Measurement`'s fields, never the true disturbance), sends two numbers and the
loop actuates, records and advances the plant ``action_repeat`` control periods ``dt =
control_dt``, the action held (:mod:`wmr.envs.actions`: the box, fixed at construction, and the
normalized-action scale):

* ``action = "torque"``: the numbers are the wheel torques ``(tau_r, tau_l)`` [N m] (times the
  scale, ``normalized=True``);
* ``action = "residual"``: they are added to the torques of the scenario's own controller
  (:func:`wmr.control.paper_controller.make_controller`: by default the paper's eq. 22 + observer),
  which still runs every control step.

An agent step is exactly ``action_repeat`` single steps with the action held: the same
trajectory bit for bit, its reward the sum of theirs (in step order), the episode's end checked
after each control step (a termination inside ends the agent step there, with the rewards so
far); its observation and ``info`` are those of the last control step.

Reward per control step, over the state the action led to (true v, omega; the pose is noise-free):
``-dt * (error2 + torque_weight * (tau_r_applied^2 + tau_l_applied^2))`` with ``error2 =
(v - v_d)^2 + (omega - omega_d)^2`` [m^2/s^2 + rad^2/s^2] in velocity mode and ``x_e^2 + y_e^2 +
theta_e^2`` [m^2 + rad^2] (eq. 32) in trajectory mode: the return is minus the integral of the
squared tracking error plus a torque cost. A terminated episode adds ``-termination_penalty``.

An episode is truncated at the scenario's duration (after ``steps`` control steps: the last
action is held for what remains when ``action_repeat`` does not divide them) and terminated when
the robot leaves the arena (``|x| > floor_size[0]`` or ``|y| > floor_size[1]`` [m], the floor's
half sizes, on both plants) or the run diverges (tips over on MuJoCo, leaves the state
envelope, or a non-finite torque: a NaN or inf action, as in ``wmr run``). ``info`` carries what
scores an agent but the agent must not see: the injected disturbance ``d_v`` [N], ``d_w`` [N m]
at the new time, and ``error2``; a terminating step's adds ``terminated_by`` (the cause) and
``diverged`` (False only for leaving the arena).

A diverged step measured nothing (the plant's state after it may be anything): it returns the
last valid observation, with that step's reward and ``info``, less the penalty; every number
stays finite. A malformed action (not two real numbers: another size, strings, booleans,
complex, None) is a :class:`~wmr.errors.ConfigError` (a ValueError) naming it and the box, and
leaves the episode as it was.

:meth:`EnvCore.trace` returns the episode's :class:`~wmr.trace.Trace`, as ``wmr run`` writes it.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from wmr.control.checks import channels_out, check_modes, checked_torques, is_builtin, label
from wmr.control.plugin_values import FAULTS
from wmr.dynamics import channel_to_wheel, wheel_to_channel
from wmr.envs.actions import UNLIMITED_TORQUE_BOX, action_spec
from wmr.envs.frames import EpisodeFilm, filmed_plant
from wmr.envs.recorded import Recorder, applied_hook, metadata_of
from wmr.envs.spaces import numeric_action, observation_fields, observation_getter
from wmr.errors import ConfigError, DivergedError

__all__ = ["ACTIONS", "PLANT_KINDS", "UNLIMITED_TORQUE_BOX", "EnvCore", "with_overrides"]

ACTIONS = ("torque", "residual")
PLANT_KINDS = ("ideal", "mujoco")


def with_overrides(scenario, overrides: Mapping | None):
    """``scenario`` with ``overrides`` (the TOML's keys, nested or dotted) applied by
    :func:`wmr.scenario.override`, validated as a scenario file is (unknown keys are named)."""
    from wmr.scenario.overrides import override

    if overrides and not isinstance(overrides, Mapping):
        raise ConfigError(
            f"options: 'scenario' must be a table of scenario keys, got {type(overrides).__name__}"
        )
    return override(scenario, overrides)


class EnvCore:
    """The state of one environment: scenario, plant (rebuilt only when an episode's physics
    differ), the episode's stepping core and the rewards.

    Args:
        scenario: A Scenario, a preset or study name, or a TOML path.
        plant: ``"ideal"`` or ``"mujoco"``.
        action: ``"torque"`` or ``"residual"`` (module docstring).
        mode: The mode the environment is for (``"velocity"`` or ``"trajectory"``) or None.
        overrides: Scenario keys applied to every episode (nested or dotted).
        torque_weight: Weight of the applied torques in the reward [1/(N m)^2].
        termination_penalty: Subtracted from the reward of a terminating step.
        controller: Recorded into the trace (its ``signals``) though the agent drives
            (``action = "torque"`` only; in residual mode the base controller is recorded).
        filmed: Build the MuJoCo plant so that frames can be drawn (:meth:`frame`).
        action_repeat: Control steps each action is held over (:mod:`wmr.envs.actions`).
        normalized: Actions in ``[-1, 1]`` per wheel, scaled to the torque limit.
        action_scale: The scale [N m] of a normalized action (default: the actuator's torque
            limit; required for an unlimited torque source).
    """

    def __init__(
        self,
        scenario="tuned-circle",
        plant: str = "mujoco",
        *,
        action="torque",
        mode: str | None = None,
        overrides: Mapping | None = None,
        torque_weight: float = 0.01,
        termination_penalty: float = 100.0,
        controller=None,
        filmed: bool = False,
        action_repeat: int = 1,
        normalized: bool = False,
        action_scale: float | None = None,
    ):
        from wmr import _validate as V
        from wmr.render.video import _as_scenario

        self.plant_kind = V.choice("plant", plant, PLANT_KINDS)
        self.action = V.choice("action", action, ACTIONS)
        self.torque_weight = V.nonnegative("torque_weight", torque_weight)
        self.termination_penalty = V.nonnegative("termination_penalty", termination_penalty)
        if filmed and plant != "mujoco":
            raise ConfigError(
                "render_mode: 'rgb_array' films the MuJoCo plant; pass plant='mujoco'"
            )
        if controller is not None and action == "residual":
            raise ConfigError(
                "controller: in residual mode the scenario's controller is the one recorded"
            )
        self.filmed = filmed
        self.base = with_overrides(_as_scenario(scenario), overrides)
        if mode is not None and self.base.mode != mode:
            raise ConfigError(
                f"scenario: {self.base.name!r} is a {self.base.mode}-mode "
                f"scenario; this environment needs mode {mode!r}"
            )
        self.record_controller = controller
        self.plant = None
        self._film = EpisodeFilm() if filmed else None
        self._gen = None
        self._trace = None
        self.done = self.terminated = False  # no episode yet: trace() is None
        self.cause = None
        self._prepare(self.base)  # sets scenario
        try:  # the spaces, fixed here: an episode's scenario keys never change them
            self.actions = action_spec(
                self.plant.actuator,
                action_repeat=action_repeat,
                normalized=normalized,
                action_scale=action_scale,
            )
        except ConfigError:
            self.close()
            raise
        self.repeat = self.actions.repeat
        self.action_low, self.action_high = self.actions.box
        #: The seconds [s] between two agent steps (and two frames).
        self.agent_dt = self.repeat * self.dt

    # -- episodes ----------------------------------------------------------------------------

    def _prepare(self, sc) -> None:
        """Make ``sc`` the current scenario: plant, constants (the spaces stay)."""
        self.scenario = sc
        if self.plant is not None:
            try:
                self.plant.check_scenario(sc)
            except ConfigError:  # other physics: a new plant
                self.close()
        if self.plant is None:
            self.plant = self._make_plant(sc)
        self.dt = sc.control_dt
        self.robot = sc.nominal.of(self.plant.robot)  # the controller's model ([nominal])
        self.fields = observation_fields(sc.mode)
        self._observed = observation_getter(sc.mode)
        self.floor = sc.arena.floor_size

    def _make_plant(self, sc):
        if self.plant_kind == "ideal":
            from wmr.plants import make_plant

            return make_plant("ideal", sc)
        if self.filmed:
            return filmed_plant(sc)
        from wmr.plants.mujoco import MujocoPlant

        return MujocoPlant.from_scenario(sc)

    def start(self, overrides: Mapping | None = None, noise_seed: int | None = None):
        """A new episode (the previous one is dropped); returns its first Measurement."""
        from dataclasses import replace

        from wmr import loop

        self.stop()
        # refused before the merge, whose validation would name one of the mode's keys instead
        mode = self.base.mode
        if isinstance(overrides, Mapping) and overrides.get("mode", mode) != mode:
            raise ConfigError(f"mode: an episode cannot change the environment's mode ({mode!r})")
        sc = with_overrides(self.base, overrides)
        if sc.control_dt != self.base.control_dt:  # the agent's rate and render_fps are fixed
            raise ConfigError(
                f"control_dt: an episode cannot change the environment's control period "
                f"({self.base.control_dt!r} s; action_repeat and render_fps are built on it)"
            )
        explicit = isinstance(overrides, Mapping) and (
            "noise.seed" in overrides or "seed" in dict(overrides.get("noise", {}) or {})
        )
        if noise_seed is not None and not explicit:
            sc = replace(sc, noise=replace(sc.noise, seed=int(noise_seed)))
        self._prepare(sc)
        if self.action == "residual":
            from wmr.control.paper_controller import make_controller

            self.controller = make_controller(sc, self.robot)
            self._check_base = not is_builtin(self.controller)
            check_modes(self.controller, sc.mode, label(self.controller))
            self._base_channels = channels_out(self.controller, label(self.controller))
            recorder = Recorder(
                self.controller, {"name": "residual", "base": metadata_of(self.controller)}
            )
            self._applied = applied_hook(self.controller)
        else:
            self.controller = None
            recorder = Recorder(
                self.record_controller,
                None
                if self.record_controller is not None
                else {"name": "agent", "action": "torque"},
            )
            self._applied = None
            self._base_channels = False
        if self.filmed:
            self._film.start(self.plant)  # built on the first frame (for this scenario)
        self._gen = loop.steps(sc, self.plant, recorder, external=True)
        self._trace = None
        self.done = False
        self.terminated = False
        self.cause = None
        m = self.measurement = next(self._gen)
        self.last = (0.0, 0.0)
        if self.controller is not None:
            self._call(self.controller.reset, m.step, m)
        # the state a divergence at step 0 stays in (step() keeps those of each later one)
        self._reward, self._error2 = self.reward(m)
        self._d_v, self._d_w = self.plant.d_v, self.plant.d_w
        return m

    def _call(self, fn, k: int, *args):
        """``fn(*args)`` of the residual's base controller at step ``k``: what it raises
        (sys.exit() too) as wmr.loop.run reports it."""
        try:
            return fn(*args)
        except FAULTS as exc:
            from wmr.loop import controller_error

            raise controller_error(self.controller, k, self.dt, exc) from exc

    def _agent(self, action) -> tuple[float, float]:
        """The agent's part of the wheel torques [N m], ``action`` scaled
        (:class:`~wmr.envs.actions.ActionSpec`); ``self.last`` the action as floats. A
        malformed action (not two real numbers) is a ConfigError (a ValueError) and leaves the
        episode as it was; a non-finite one a DivergedError."""
        try:
            a = np.asarray(action)
        except (TypeError, ValueError):  # ragged nesting
            a = None
        if a is None or a.dtype.kind != "f" or a.size != 2:  # two floats: the per-step path
            a = numeric_action(action, a, self.action_low, self.action_high, self.actions.unit)
        a_r, a_l = a.reshape(-1).tolist()
        if a_r - a_r != 0.0 or a_l - a_l != 0.0:  # NaN or inf: the loop would refuse it
            m = self.measurement
            raise DivergedError(m.t, m.step, f"non-finite action ({a_r!r}, {a_l!r}) from the agent")
        self.last = (a_r, a_l)
        return self.actions.torques(a_r, a_l)

    def _torques(self, action) -> tuple[float, float]:
        """The wheel torques [N m] ``action`` asks for at the current step (:meth:`_agent`,
        plus the base controller's in residual mode)."""
        return self._with_base(self._agent(action))

    def _with_base(self, tau) -> tuple[float, float]:
        """``tau`` (the agent's torques [N m]) plus, in residual mode, the base controller's
        at the current measurement; a non-finite sum is a DivergedError."""
        tau_r, tau_l = tau
        if self.controller is not None:  # the residual's base: errors as in wmr.loop.run
            m = self.measurement
            tau = self._call(self.controller.compute, m.step, m)
            channels = self._base_channels
            if self._check_base:  # a plug-in's: two finite numbers, as the loop holds it to
                b_r, b_l = checked_torques(tau, label(self.controller), m.step, self.dt, channels)
            else:
                b_r, b_l = tau
            if channels:  # (tau_v, tau_w) -> wheels, as wmr.loop maps them
                b_r, b_l = channel_to_wheel(b_r, b_l, self.robot.r, self.robot.R)
            if b_r - b_r != 0.0 or b_l - b_l != 0.0:  # NaN or inf: the base loop diverged
                raise DivergedError(
                    m.t,
                    m.step,
                    f"non-finite wheel torque ({b_r!r}, {b_l!r}) from the base controller",
                )
            tau_r += b_r
            tau_l += b_l
            if tau_r - tau_r != 0.0 or tau_l - tau_l != 0.0:  # two finite ones overflowed
                raise DivergedError(
                    m.t,
                    m.step,
                    f"non-finite wheel torque ({tau_r!r}, {tau_l!r}): the action "
                    f"{self.last!r} plus the base controller's ({b_r!r}, {b_l!r})",
                )
        return tau_r, tau_l

    def step(self, action):
        """Apply ``action`` over one agent step (``action_repeat`` control steps, the action
        held; module docstring): ``(measurement, reward, terminated, truncated, info)``. A
        malformed action raises ConfigError and changes nothing; a non-finite one ends the
        episode as a divergence (terminated, :meth:`_end`)."""
        if self._gen is None or self.done:
            raise RuntimeError("step() after the episode ended: call reset()")
        try:
            held = self._agent(action)
        except DivergedError as exc:  # nothing reached the loop: it ends with its partial trace
            return self._diverge(exc)
        out = self._step1(held)
        for _ in range(self.repeat - 1):
            if out[2] or out[3]:
                break
            reward = out[1]
            out = self._step1(held)
            out = (out[0], reward + out[1], *out[2:])  # in step order, as k single steps sum
        return out

    def _diverge(self, exc: DivergedError):
        """End the episode with the loop's partial trace: ``exc`` stopped a step before the
        loop took it."""
        try:
            self._gen.throw(exc)
        except DivergedError as ended:
            return self._end(f"diverged: {ended.cause}", ended.trace)

    def _step1(self, held):
        """One control step with the agent's torques ``held`` [N m] (:meth:`step`)."""
        try:
            tau = self._with_base(held)
        except DivergedError as exc:
            return self._diverge(exc)
        try:
            m = self._gen.send(tau)
        except DivergedError as exc:
            return self._end(f"diverged: {exc.cause}", exc.trace)
        except BaseException:  # the loop raised: it is over, and a step after says so
            self._gen = None
            self.done = True
            raise
        self.measurement = m  # the loop's one Measurement, updated in place
        if self._applied is not None:  # the step the torques were applied over
            applied = (m.tau_r_applied, m.tau_l_applied)
            if self._base_channels:  # as wmr.loop gives them
                applied = wheel_to_channel(*applied, self.robot.r, self.robot.R)
            self._call(self._applied, m.step - 1, *applied)
        reward, error2 = self.reward(m)
        info = self.info(m, error2)
        if abs(m.x) > self.floor[0] or abs(m.y) > self.floor[1]:
            try:  # ended the loop's way: its partial trace, every sample finite
                self._gen.throw(DivergedError(m.t, m.step, "left the arena"))
            except DivergedError as exc:
                return self._end("left the arena", exc.trace, reward, info)
        # the last good state's, for a divergence on the next step: scalars, since the caller
        # owns (and may change) the info dict
        self._reward = reward
        self._error2 = error2
        self._d_v = info["d_v"]
        self._d_w = info["d_w"]
        truncated = m.step >= self.scenario.steps
        self.done = truncated
        return m, reward, False, truncated, info

    def _end(self, cause: str, trace, reward=None, info=None):
        """Terminate: ``reward`` and ``info`` of the state the last action led to (the robot
        left the arena there), or, for a divergence (``reward`` None: the diverged step
        measured nothing, and the plant's state after it may be anything), those of the last
        good state, which is the observation returned; less the penalty either way.
        ``info["terminated_by"]`` is the cause, ``info["diverged"]`` whether it is a
        divergence."""
        self.done = self.terminated = True
        self.cause = cause
        self._gen = None
        self._trace = trace
        m = self.measurement  # the last good one
        diverged = reward is None
        if diverged:
            reward, info = self._reward, self.info(m, self._error2)
            info["d_v"] = self._d_v  # the plant's may be of the diverged step's time
            info["d_w"] = self._d_w
        info["terminated_by"] = cause
        info["diverged"] = diverged
        return m, reward - self.termination_penalty, True, False, info

    def reward(self, m) -> tuple[float, float]:
        """``(reward, error2)`` of the state ``m`` (module docstring)."""
        if self.scenario.mode == "velocity":
            p = self.plant
            error2 = (p.v - m.v_ref) ** 2 + (p.omega - m.omega_ref) ** 2
        else:
            error2 = m.x_e * m.x_e + m.y_e * m.y_e + m.theta_e * m.theta_e
        torque2 = m.tau_r_applied**2 + m.tau_l_applied**2
        return -self.dt * (error2 + self.torque_weight * torque2), error2

    def info(self, m, error2: float | None = None) -> dict:
        p = self.plant
        out = {"t": m.t, "step": m.step, "d_v": p.d_v, "d_w": p.d_w}
        if error2 is not None:
            out["error2"] = error2
        return out

    def observation(self, m=None) -> np.ndarray:
        """The observation vector of ``m`` (default the current measurement)."""
        m = self.measurement if m is None else m
        return np.array(self._observed(m), dtype=np.float64)

    def trace(self, final_action=None):
        """The episode's Trace: complete once truncated (the record at t = T holds
        ``final_action``, default the last action: the loop records the torque computed at
        the last sample, never applied), the loop's partial trace (every sample finite) once
        terminated; None before the episode ended. A non-finite final torque is the loop's
        divergence at the last sample (its partial trace), as in ``wmr run``."""
        if self._trace is None and self.done and self._gen is not None:
            try:  # the base controller's at t = T too, in residual mode
                tau = self._torques(self.last if final_action is None else final_action)
            except DivergedError as exc:
                try:
                    self._gen.throw(exc)
                except DivergedError as ended:
                    self._trace = ended.trace
            else:
                try:
                    self._gen.send(tau)
                except StopIteration as stop:
                    self._trace = stop.value
            self._gen = None
        return self._trace

    def frame(self, width: int = 640, height: int = 480, camera: str = "track"):
        """The current state drawn by wmr.render's film (:mod:`wmr.envs.frames`)."""
        if not self.filmed:
            raise ConfigError("render_mode: frames need render_mode='rgb_array' (MuJoCo plant)")
        return self._film.frame(
            self.scenario, self.plant, self.measurement.step, width, height, camera
        )

    def stop(self) -> None:
        if self._gen is not None:
            self._gen.close()
            self._gen = None

    def __del__(self):
        try:  # a generator left suspended would be finalized at exit, after its module
            self.stop()
        except Exception:
            pass

    def close(self) -> None:
        self.stop()
        if self._film is not None:
            self._film.close()
        if self.plant is not None:
            self.plant.close()
            self.plant = None

"""A learned policy as a controller (``controller.kind = "policy"``): a Stable-Baselines3 model
trained on the Gymnasium face (:mod:`wmr.envs`), loaded from its file when the controller is
built (``pip install 'wmr[rl]'``; examples/rl/train_ppo.py trains one).

Per control step it does what the environment's agent does: every ``action_repeat`` steps
(at ``m.step % action_repeat == 0``: the environment's agent steps) it builds the observation
vector the environment gives the agent (:func:`wmr.envs.spaces.observation_getter`: the
Measurement's fields, in the same order, float64), asks the model for its action
(``model.predict(obs, deterministic=...)``) and turns it into wheel torques as the environment
does (:class:`wmr.envs.actions.ActionSpec`: times the scale for normalized actions); between
two it holds them. ``action_repeat``, ``normalized`` and ``action_scale`` must be those the
policy was trained with (the action box is checked against the model's; the repeat cannot be).

The policy's raw action is recorded as the signals ``policy_a_r``, ``policy_a_l`` (in its
units: [1] normalized, else [N m]).
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from wmr import _validate as V
from wmr.api import Controller, Measurement
from wmr.baselines._params import field_name, integer, known_keys
from wmr.errors import ConfigError, one_line

#: Stable-Baselines3's algorithms whose policies act in a Box (continuous torques).
ALGORITHMS = ("PPO", "A2C", "SAC", "TD3", "DDPG")


def _flag(obj, key: str) -> None:
    value = getattr(obj, key)
    if not isinstance(value, bool):
        raise ConfigError(f"{field_name(key)}: must be true or false, got {V.show(value)}")


@dataclass(frozen=True)
class PolicyParams:
    """``[controller.params]`` of ``"policy"``.

    Attributes:
        file: The model's ``.zip`` (as ``model.save`` wrote it); in a scenario file, relative
            to the file's directory.
        algorithm: The Stable-Baselines3 class that loads it (:data:`ALGORITHMS`).
        action_repeat: Control steps each action is held over (the environment's).
        normalized: The policy's actions are in ``[-1, 1]``, scaled to the torque limit.
        action_scale: The scale [N m] of a normalized action (default: the actuator's limit).
        deterministic: ``model.predict``'s: the distribution's mode; false samples it with
            torch's global generator, which the scenario does not seed (reruns differ).
    """

    file: str = ""
    algorithm: str = "PPO"
    action_repeat: int = 1
    normalized: bool = False
    action_scale: float | None = None
    deterministic: bool = True

    def __post_init__(self) -> None:
        if not isinstance(self.file, str) or not self.file:
            raise ConfigError(
                f"{field_name('file')}: expected the path of a Stable-Baselines3 model "
                f"(.zip), got {V.show(self.file)}"
            )
        if not Path(self.file).is_file():
            raise ConfigError(f"{field_name('file')}: no such file: {V.show(self.file, 160)}")
        V.choice(field_name("algorithm"), self.algorithm, ALGORITHMS)
        integer(self, "action_repeat", 1)
        _flag(self, "normalized")
        _flag(self, "deterministic")
        if self.action_scale is not None:
            V.positive(field_name("action_scale"), self.action_scale)

    @classmethod
    def from_table(cls, kind: str, table: dict):
        """The params from ``[controller.params]``; ConfigError naming the first unknown key
        or bad value (``file`` is required)."""
        known_keys(cls, kind, table)
        if "file" not in table:
            raise ConfigError(
                f"{field_name('file')}: required for controller.kind {kind!r} (the path of a "
                f"Stable-Baselines3 model, .zip)"
            )
        return cls(**table)


def load_model(params: PolicyParams):
    """The model of ``params.file``, loaded on the CPU by ``params.algorithm``; ConfigError
    (one line) where Stable-Baselines3 is not installed or the file is not such a model."""
    try:
        sb3 = importlib.import_module("stable_baselines3")
    except ImportError:
        raise ConfigError(
            "controller.kind: 'policy' needs Stable-Baselines3, which is not installed "
            "(pip install 'wmr[rl]')"
        ) from None
    try:
        return getattr(sb3, params.algorithm).load(params.file, device="cpu")
    except Exception as exc:  # a zip of another kind, another algorithm's, a broken file
        raise ConfigError(
            f"{field_name('file')}: {V.show(params.file, 160)} is not a Stable-Baselines3 "
            f"{params.algorithm} model ({one_line(f'{type(exc).__name__}: {exc}', 120)})"
        ) from None


class PolicyController(Controller):
    """The policy of ``[controller.params]`` (module docstring), built as
    ``PolicyController(scenario=..., robot=...)`` by
    :func:`wmr.control.paper_controller.make_controller` (the nominal ``robot`` is unused: the
    policy is its own model)."""

    name = "policy"
    Params = PolicyParams
    signals = ("policy_a_r", "policy_a_l")

    def __init__(self, scenario, robot=None):
        # imported here: wmr.envs registers its Gymnasium ids on import (gymnasium loads), and
        # every controller kind's module is imported with wmr.control.paper_controller
        from wmr.baselines.base import params_of
        from wmr.envs.actions import action_spec
        from wmr.envs.spaces import observation_fields, observation_getter

        if scenario.controller.kind != self.name:
            raise ConfigError(
                f"controller.kind: {self.name!r} built for a scenario of kind "
                f"{scenario.controller.kind!r}"
            )
        p = self.params = params_of(self.name, PolicyParams, scenario.controller.params)
        self.actions = action_spec(
            scenario.actuator.build(),
            action_repeat=p.action_repeat,
            normalized=p.normalized,
            action_scale=p.action_scale,
            field=field_name(""),
        )
        self.mode = scenario.mode
        self.dt = scenario.control_dt
        self.model = load_model(p)
        self._check_spaces()
        self._observed = observation_getter(self.mode)
        self._obs = np.zeros(len(observation_fields(self.mode)), dtype=np.float64)
        self._predict = self.model.predict
        self._repeat = self.actions.repeat
        self._action = (0.0, 0.0)
        self._held = (0.0, 0.0)
        self._arrays = None

    def _check_spaces(self) -> None:
        """The model's spaces against this scenario's observation and action box."""
        from wmr.envs.spaces import observation_fields

        obs, act = self.model.observation_space, self.model.action_space
        n = len(observation_fields(self.mode))
        if getattr(obs, "shape", None) != (n,):
            raise ConfigError(
                f"{field_name('file')}: the policy observes shape {getattr(obs, 'shape', None)}; "
                f"a {self.mode}-mode scenario's observation has shape ({n},) "
                f"(wmr.envs.spaces.observation_fields)"
            )
        box = self.actions.box
        shape = getattr(act, "shape", None)
        bounds = None
        if shape == (2,):
            bounds = (act.low.tolist(), act.high.tolist())
        if bounds != ([box[0]] * 2, [box[1]] * 2):
            got = f"shape {shape}" if bounds is None else f"[{act.low}, {act.high}]"
            raise ConfigError(
                f"{field_name('normalized')}: the policy's action box is {got}; this scenario's "
                f"is [{box[0]:g}, {box[1]:g}] per wheel (normalized = "
                f"{str(self.actions.normalized).lower()}, actuator.torque_limit)"
            )

    def metadata(self) -> dict:
        p = self.params
        return {
            "name": self.name,
            "file": p.file,
            "algorithm": p.algorithm,
            "action_repeat": p.action_repeat,
            "normalized": p.normalized,
            "action_scale": self.actions.scale,
            "deterministic": p.deterministic,
        }

    def bind(self, arrays: dict) -> None:
        self._arrays = [memoryview(arrays[name]) for name in self.signals]

    def reset(self, m: Measurement) -> None:
        if m.mode != self.mode or abs(m.dt - self.dt) > 1e-12 * self.dt:
            raise ConfigError(
                f"controller: the policy controller was built for a {self.mode} scenario at "
                f"control_dt = {self.dt} s, not for this {m.mode} run at {m.dt} s"
            )
        self._action = (0.0, 0.0)
        self._held = (0.0, 0.0)

    def act(self, m: Measurement) -> tuple[float, float]:
        """The policy's action on ``m``'s observation (its units) and its wheel torques [N m];
        the model allocates (torch), once per agent step."""
        obs = self._obs
        obs[:] = self._observed(m)
        a, _ = self._predict(obs, deterministic=self.params.deterministic)
        a_r, a_l = np.asarray(a).reshape(-1).tolist()
        self._action = (a_r, a_l)
        self._held = self.actions.torques(a_r, a_l)
        return self._held

    def compute(self, m: Measurement) -> tuple[float, float]:
        if m.step % self._repeat == 0:  # the environment's agent steps
            return self.act(m)
        return self._held

    def record(self, j: int) -> None:
        if self._arrays is not None:
            a_r, a_l = self._arrays
            a_r[j], a_l[j] = self._action

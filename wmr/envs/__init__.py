"""Reinforcement-learning environments over the loop's stepping core (issue 8).

The same environments in two ecosystems, built from any scenario (a preset, a study scenario
or a TOML file) on either plant:

* Gymnasium (``pip install -e ".[gym]"``): ``import wmr.envs`` registers ``wmr/VelocityTracking-
  v0`` (default scenario ``tuned-velocity``) and ``wmr/CircleTracking-v0`` (``tuned-circle``)::

      import gymnasium, wmr.envs
      env = gymnasium.make("wmr/CircleTracking-v0", scenario="tuned-circle", plant="mujoco")

  (or ``gymnasium.make("wmr.envs:wmr/CircleTracking-v0", ...)``, which imports this module);
* dm_env (comes with dm_control): ``wmr.envs.make_dm("wmr/CircleTracking-v0", ...)`` or
  :class:`wmr.envs.dm.WmrDmEnv`.

Both take ``action_repeat`` (the agent acts every k control steps), ``normalized`` (actions in
``[-1, 1]`` scaled to the torque limit) and ``action_scale`` (:mod:`wmr.envs.actions`); the
spaces are fixed at construction, so ``gymnasium.make_vec(..., vectorization_mode="sync" |
"async")`` works (docs/rl.md).

Spaces, reward, episode ends and ``info``: :mod:`wmr.envs.core`. Importing this package needs
neither gymnasium nor dm_env; without gymnasium nothing is registered.
"""

from __future__ import annotations

import importlib.util

#: Registered ids: (default scenario, the scenario mode they stand for).
ENV_IDS = {
    "wmr/VelocityTracking-v0": ("tuned-velocity", "velocity"),
    "wmr/CircleTracking-v0": ("tuned-circle", "trajectory"),
}
ENTRY_POINT = "wmr.envs.gym_env:WmrEnv"


def register() -> bool:
    """Register :data:`ENV_IDS` with Gymnasium (idempotent); False where it is not installed."""
    if importlib.util.find_spec("gymnasium") is None:
        return False
    import gymnasium

    for env_id, (scenario, mode) in ENV_IDS.items():
        if env_id not in gymnasium.registry:
            gymnasium.register(
                env_id, entry_point=ENTRY_POINT, kwargs={"scenario": scenario, "mode": mode}
            )
    return True


def make_dm(env_id: str = "wmr/CircleTracking-v0", **kwargs):
    """The dm_env environment of ``env_id`` (:data:`ENV_IDS`), ``kwargs`` as for
    :class:`wmr.envs.dm.WmrDmEnv` (``scenario=`` replaces the id's default scenario)."""
    from wmr import _validate as V
    from wmr.envs.dm import WmrDmEnv

    scenario, mode = ENV_IDS[V.choice("env_id", env_id, tuple(ENV_IDS))]
    return WmrDmEnv(**{"scenario": scenario, "mode": mode, **kwargs})


def __getattr__(name: str):
    if name == "WmrEnv":
        from wmr.envs.gym_env import WmrEnv

        return WmrEnv
    if name == "WmrDmEnv":
        from wmr.envs.dm import WmrDmEnv

        return WmrDmEnv
    if name in ("EnvCore", "UNLIMITED_TORQUE_BOX"):
        from wmr.envs import core

        return getattr(core, name)
    if name in ("measurement_from", "observation_fields"):
        from wmr.envs import spaces

        return getattr(spaces, name)
    raise AttributeError(f"module 'wmr.envs' has no attribute {name!r}")


__all__ = [
    "ENV_IDS",
    "EnvCore",
    "UNLIMITED_TORQUE_BOX",
    "WmrDmEnv",
    "WmrEnv",
    "make_dm",
    "measurement_from",
    "observation_fields",
    "register",
]

register()

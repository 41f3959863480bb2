"""What the agent of an environment (:mod:`wmr.envs.core`) sees and sends: the observation
vector's entries (:func:`observation_fields`), a Measurement rebuilt from an observation (for a
controller as agent), and the check of a malformed action (:func:`numeric_action`: not two
real numbers is a ConfigError naming it and the box)."""

from __future__ import annotations

from numbers import Complex, Number, Real
from operator import attrgetter

import numpy as np

from wmr.api import MODE_FIELDS, STATE_FIELDS
from wmr.errors import ConfigError, one_line

OBS_COMMON = ("t",) + STATE_FIELDS
OBS_MODE = MODE_FIELDS


def observation_fields(mode: str) -> tuple[str, ...]:
    """Names of the observation vector's entries (Measurement fields, units as there)."""
    return OBS_COMMON + OBS_MODE[mode]


def observation_getter(mode: str) -> attrgetter:
    """``get(m)``: the observation's entries of a Measurement ``m`` as a tuple of floats, in
    :func:`observation_fields` order (built once: no lookup by name per step)."""
    return attrgetter(*observation_fields(mode))


def measurement_from(observation, env) -> object:
    """A :class:`~wmr.api.Measurement` holding ``observation`` (for a controller as agent)."""
    from wmr.api import Measurement

    core = env.unwrapped.core if hasattr(env, "unwrapped") else env.core
    m = Measurement(
        dt=core.dt, robot=core.robot, mode=core.scenario.mode, actuator=core.plant.actuator
    )
    for name, value in zip(core.fields, np.asarray(observation).tolist(), strict=True):
        setattr(m, name, value)
    m.step = int(round(m.t / core.dt))
    return m


def numeric_action(action, a, low: float, high: float, unit: str = "[N m]") -> np.ndarray:
    """``a`` (``np.asarray(action)``, not of two floats) as two floats, or ConfigError
    naming what was sent and the action box ``[low, high]`` (in ``unit``): integers and real number
    objects (Decimal, Fraction) are taken as floats; strings, booleans, complex numbers, None
    (numpy's NaN) and other shapes are refused, as the controller seam
    (:func:`wmr.control.checks.checked_torques`) does."""
    if (
        a is not None
        and a.size == 2
        and (a.dtype.kind in "iu" or (a.dtype.kind == "O" and all(map(_real, a.flat))))
    ):
        try:
            return a.astype(np.float64)
        except (TypeError, ValueError, OverflowError):
            pass
    got = "no array" if a is None else f"shape {a.shape}" if a.size != 2 else f"dtype {a.dtype}"
    raise ConfigError(
        f"action: expected two real numbers (tau_r, tau_l) {unit}, each within "
        f"[{low:g}, {high:g}] (beyond, the actuator clips); got "
        f"{got}: {one_line(repr(action), 80)}"
    )


def _real(x) -> bool:
    """``x`` is a real number other than a boolean (a Decimal is one; a complex is not)."""
    return (
        isinstance(x, Number)
        and not isinstance(x, (bool, np.bool_))
        and (isinstance(x, Real) or not isinstance(x, Complex))
    )

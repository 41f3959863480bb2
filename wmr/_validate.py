"""Small checks shared by the frozen parameter dataclasses (one-line messages naming the field)."""

from __future__ import annotations

import math
from collections.abc import Iterable

from wmr.errors import ConfigError


def finite(name: str, value: object) -> float:
    """Return ``value`` as a float, or raise if it is not a finite real number."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ConfigError(f"{name}: expected a number, got {type(value).__name__} {value!r}")
    value = float(value)
    if not math.isfinite(value):
        raise ConfigError(f"{name}: must be finite, got {value!r}")
    return value


def positive(name: str, value: object) -> float:
    value = finite(name, value)
    if value <= 0.0:
        raise ConfigError(f"{name}: must be > 0, got {value!r}")
    return value


def nonnegative(name: str, value: object) -> float:
    value = finite(name, value)
    if value < 0.0:
        raise ConfigError(f"{name}: must be >= 0, got {value!r}")
    return value


def choice(name: str, value: object, choices: Iterable[str]) -> str:
    choices = tuple(choices)
    if not isinstance(value, str) or value not in choices:
        raise ConfigError(f"{name}: {value!r} is not one of {', '.join(repr(c) for c in choices)}")
    return value


def pair(name: str, value: object, check=finite) -> tuple[float, float]:
    """A per-channel pair ``[v channel, omega channel]``; a scalar applies to both channels."""
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        value = (value, value)
    if not isinstance(value, (list, tuple)) or len(value) != 2:
        raise ConfigError(f"{name}: expected [v, omega] (two numbers) or one number, got {value!r}")
    return (check(f"{name}[0]", value[0]), check(f"{name}[1]", value[1]))

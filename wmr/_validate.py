"""Small checks shared by the frozen parameter dataclasses (one-line messages naming the field).

Every number is checked for range before use: an integer that does not fit a float (TOML
allows ``1`` followed by 400 zeros) is a ConfigError naming the field, not an OverflowError,
and so is a count derived from a ratio of valid floats that is not finite
(``duration / control_dt`` with ``1e300 / 1e-300``). Messages show such numbers abbreviated
(:func:`show`) so that they stay one readable line.
"""

from __future__ import annotations

import math
from collections.abc import Iterable

from wmr.errors import ConfigError

#: Longest repr of a value quoted in full in a message; longer ones are abbreviated.
SHOW_LIMIT = 40


def show(value: object, limit: int = SHOW_LIMIT) -> str:
    """``repr(value)`` for a message, abbreviated when long: an integer of hundreds of digits
    becomes ``100000...000 (401 digits)``, anything else is cut to ``limit`` characters."""
    if isinstance(value, int) and not isinstance(value, bool):
        if value.bit_length() > 13000:  # > ~3900 digits: CPython refuses str() beyond 4300
            return f"an integer of about {int(value.bit_length() * math.log10(2)) + 1} digits"
        digits = str(abs(value))
        if len(digits) > limit:
            sign = "-" if value < 0 else ""
            return f"{sign}{digits[:6]}...{digits[-3:]} ({len(digits)} digits)"
        return str(value)
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def finite(name: str, value: object) -> float:
    """Return ``value`` as a float, or raise if it is not a finite real number (an integer
    beyond the float range, ``|x| >= 2**1024``, included)."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ConfigError(f"{name}: expected a number, got {type(value).__name__} {show(value)}")
    try:
        value = float(value)
    except OverflowError:
        raise ConfigError(
            f"{name}: {show(value)} is beyond the range of a float (|x| < 1.8e308)"
        ) from None
    if not math.isfinite(value):
        raise ConfigError(f"{name}: must be finite, got {value!r}")
    return value


def count(name: str, numerator: float, denominator: float) -> int:
    """``round(numerator / denominator)`` as an int (a number of steps or samples), or a
    ConfigError naming ``name`` when the ratio overflows a float (both operands finite)."""
    ratio = numerator / denominator
    if not math.isfinite(ratio):
        raise ConfigError(
            f"{name}: {numerator!r} / {denominator!r} is beyond the range of a "
            f"float (the number of steps would be infinite)"
        )
    return round(ratio)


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
        raise ConfigError(
            f"{name}: {show(value)} is not one of {', '.join(repr(c) for c in choices)}"
        )
    return value


def pair(name: str, value: object, check=finite) -> tuple[float, float]:
    """A per-channel pair ``[v channel, omega channel]``; a scalar applies to both channels."""
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        value = (value, value)
    if not isinstance(value, (list, tuple)) or len(value) != 2:
        raise ConfigError(
            f"{name}: expected [v, omega] (two numbers) or one number, got {show(value)}"
        )
    return (check(f"{name}[0]", value[0]), check(f"{name}[1]", value[1]))

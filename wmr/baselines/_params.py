"""The ``[controller.params]`` of the built-in baselines: one frozen, validated dataclass per
controller, read from the scenario's table with one-line errors naming the field
(``controller.params.<key>: ...``)."""

from __future__ import annotations

from dataclasses import dataclass, fields

from wmr import _validate as V
from wmr.errors import ConfigError

FIELD = "controller.params"


def field_name(key: str) -> str:
    return f"{FIELD}.{key}"


def known_keys(cls, kind: str, table: dict) -> None:
    """ConfigError naming the first key of ``table`` that is not a field of the params dataclass
    ``cls`` of ``controller.kind = kind``, with the valid keys."""
    names = tuple(f.name for f in fields(cls))
    for key in table:
        if key not in names:
            raise ConfigError(
                f"{field_name(key)}: unknown key for controller.kind {kind!r}; "
                f"valid keys: {', '.join(names)}"
            )


def pair(obj, key: str, check=V.positive) -> None:
    """Validate the per-channel ``[v, omega]`` field ``key`` of the frozen ``obj`` in place."""
    object.__setattr__(obj, key, V.pair(field_name(key), getattr(obj, key), check))


def integer(obj, key: str, lo: int) -> None:
    """Validate the integer field ``key`` (>= ``lo``) of the frozen ``obj``."""
    value = getattr(obj, key)
    if isinstance(value, bool) or not isinstance(value, int) or value < lo:
        raise ConfigError(f"{field_name(key)}: must be an integer >= {lo}, got {V.show(value)}")


def numbers(obj, key: str, n: int, check=V.positive) -> None:
    """Validate the field ``key`` of ``n`` numbers (a list) of the frozen ``obj``."""
    value = getattr(obj, key)
    if not isinstance(value, (list, tuple)) or len(value) != n:
        raise ConfigError(f"{field_name(key)}: expected {n} numbers, got {V.show(value)}")
    object.__setattr__(
        obj, key, tuple(check(f"{field_name(key)}[{i}]", x) for i, x in enumerate(value))
    )


@dataclass(frozen=True)
class KinematicWeights:
    """The trajectory-mode outer loop shared by every baseline (:mod:`wmr.baselines.kinematic`).

    Attributes:
        q_pose: LQR state weights on ``(x_e, y_e, theta_e)`` [1/m^2, 1/m^2, 1/rad^2].
        r_twist: LQR input weights on the corrections of ``(v, omega)`` [s^2/m^2, s^2/rad^2].
        schedule: How far the reference's ``(v_r, omega_r)`` may move from the design point
            of the gain in use before the gain is designed again [m/s, rad/s].
    Unused in velocity mode.
    """

    q_pose: tuple[float, float, float] = (1.0, 1.0, 1.0)
    r_twist: tuple[float, float] = (4.0, 4.0)
    schedule: tuple[float, float] = (0.05, 0.05)

    def __post_init__(self) -> None:
        numbers(self, "q_pose", 3, V.nonnegative)
        pair(self, "r_twist")
        pair(self, "schedule")

    @classmethod
    def from_table(cls, kind: str, table: dict):
        """The params of ``controller.kind = kind`` from ``[controller.params]``; ConfigError
        naming the first unknown key or bad value."""
        known_keys(cls, kind, table)
        return cls(**table)

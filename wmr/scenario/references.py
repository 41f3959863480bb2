"""Reference signals: velocity references (Section 4) and the circle trajectory (eq. 31)."""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import ClassVar

from wmr import _validate as V
from wmr.dynamics import arc_step
from wmr.errors import ConfigError
from wmr.scenario import paths, spline_paths


@dataclass(frozen=True)
class VelocityReference:
    """``v_d(t) = v + v_rate t`` [m/s], ``omega_d(t) = omega + omega_rate t`` [rad/s].

    The paper's Figs 2-3 use constants (v = 2, omega = 1), Figs 4-5 ramps (v_d = t,
    omega_d = 0.5 t).
    """

    v: float = 0.0
    omega: float = 0.0
    v_rate: float = 0.0  # [m/s^2]
    omega_rate: float = 0.0  # [rad/s^2]

    def __post_init__(self) -> None:
        for name in ("v", "omega", "v_rate", "omega_rate"):
            V.finite(f"reference.{name}", getattr(self, name))

    def at(self, t: float):
        """``(v_d, omega_d, v_d', omega_d')`` at time ``t`` [s]."""
        return (
            self.v + self.v_rate * t,
            self.omega + self.omega_rate * t,
            self.v_rate,
            self.omega_rate,
        )


@dataclass(frozen=True)
class CircleReference:
    """Reference robot of eq. 31 with constant ``v_r`` [m/s] and ``omega_r`` [rad/s] (any sign;
    ``omega_r = 0`` is a straight line), starting at ``pose0 = (x, y, theta)`` [m, m, rad].

    ``reference.kind = "circle"`` (the default); the other kinds are in :mod:`wmr.scenario.paths`.
    """

    kind: ClassVar[str] = "circle"
    varying: ClassVar[bool] = False  # v_r, omega_r constant: the loop reads them once

    v: float = 2.0
    omega: float = 1.0
    pose0: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        V.finite("reference.v", self.v)
        V.finite("reference.omega", self.omega)
        p = self.pose0
        if not isinstance(p, (list, tuple)) or len(p) != 3:
            raise V.ConfigError(f"reference.pose0: expected [x, y, theta], got {p!r}")
        object.__setattr__(
            self, "pose0", tuple(V.finite(f"reference.pose0[{i}]", x) for i, x in enumerate(p))
        )

    def pose(self, t: float):
        """Closed-form solution of eq. 31: ``(x_r, y_r, theta_r)`` at time ``t`` [s].

        Chord form of the arc (``chord = v t sinc(w t / 2)`` along ``theta0 + w t / 2``):
        exact for any ``omega_r`` including 0, with no ``v / omega`` to lose precision.
        ``theta_r`` is not wrapped (it grows by 2 pi per lap); errors are wrapped in eq. 32.
        """
        x0, y0, th0 = self.pose0
        return arc_step(x0, y0, th0, self.v * t, self.omega * t)

    def state(self, t: float):
        """``(x_r, y_r, theta_r, v_r, omega_r, v_r', omega_r')`` at time ``t`` [s]."""
        return (*self.pose(t), self.v, self.omega, 0.0, 0.0)

    def motion(self, t: float):
        """``(x_r, y_r, theta_r, v_r, omega_r)`` at time ``t`` [s]."""
        return (*self.pose(t), self.v, self.omega)

    def span(self, duration: float) -> float:
        """How much of the reference [s] a plot draws: one lap (it repeats), or it all."""
        if self.omega != 0.0:
            return min(duration, 2.0 * math.pi / abs(self.omega))
        return duration

    def path(self, duration: float, n: int = 720):
        """``n`` xy points along the reference over ``[0, duration]`` (for plots and markers)."""
        pts = []
        for i in range(n):
            x, y, _ = self.pose(duration * i / (n - 1))
            pts.append((x, y))
        return pts


#: Trajectory-mode references by ``reference.kind``: the circle (the default) first.
TRAJECTORY_KINDS: dict[str, type] = {"circle": CircleReference} | {
    cls.kind: cls
    for cls in (
        paths.LemniscateReference,
        paths.SineReference,
        spline_paths.SplineReference,
        spline_paths.CsvReference,
    )
}
TRAJECTORY_TYPES = tuple(TRAJECTORY_KINDS.values())


def make_trajectory(keys: dict):
    """The trajectory reference of the ``[reference]`` table ``keys`` (``kind`` names it;
    default ``"circle"``); an unknown kind or key is a ConfigError naming the field."""
    keys = dict(keys)
    kind = V.choice("reference.kind", keys.pop("kind", "circle"), TRAJECTORY_KINDS)
    cls = TRAJECTORY_KINDS[kind]
    allowed = [f.name for f in fields(cls) if f.init]
    for key in keys:
        if key not in allowed:
            raise ConfigError(
                f"reference.{key}: unknown key; valid keys: kind, {', '.join(allowed)} "
                f"(of kind {kind!r})"
            )
    return cls(**keys)


def trajectory_keys(ref) -> dict:
    """The ``[reference]`` table of ``ref`` (the inverse of :func:`make_trajectory`): ``kind``
    first unless it is the circle (whose table is unchanged), unset optional keys left out."""
    out = {} if ref.kind == "circle" else {"kind": ref.kind}
    for f in fields(ref):
        if f.init:
            value = getattr(ref, f.name)
            if value is not None:
                out[f.name] = [list(p) for p in value] if f.name == "waypoints" else value
    return out

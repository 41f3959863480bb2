"""Trajectory references beyond the circle in closed form: a figure-eight and a sine
(``[reference] kind = ...``); the spline and CSV references are :mod:`wmr.scenario.spline_paths`.


Every trajectory reference (the circle of :mod:`wmr.scenario.references` included) offers

* ``state(t) -> (x_r, y_r, theta_r, v_r, omega_r, v_r', omega_r')`` [m, m, rad, m/s, rad/s,
  m/s^2, rad/s^2]: the reference robot and the exact derivatives of its speeds;
* ``motion(t) -> (x_r, y_r, theta_r, v_r, omega_r)``: what the loop needs per step;
* ``pose(t)``, ``path(duration, n)`` and ``span(duration)`` (how much of it to draw).

They are unicycle motions: ``x_r' = v_r cos theta_r``, ``y_r' = v_r sin theta_r``, ``theta_r' =
omega_r``. From a curve's time derivatives ``x', y', x'', ...``: ``v = |(x', y')|`` (> 0: the
reference drives forwards; a reference that reverses or stops mid-path is refused, since its
heading is undefined there), ``theta = atan2(y', x')`` continued without jumps, ``omega =
(x' y'' - y' x'') / v^2``, ``v' = (x' x'' + y' y'') / v`` and ``omega' = (x' y''' - y' x''') /
v^2 - 2 omega v' / v``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

from wmr import _validate as V
from wmr.dynamics import wrap_angle

_TWO_PI = 2.0 * math.pi


def kinematics(x1, y1, x2, y2, x3, y3):
    """``(v, omega, v', omega')`` of a planar motion from its first three time derivatives."""
    v2 = x1 * x1 + y1 * y1
    v = math.sqrt(v2)
    dot = x1 * x2 + y1 * y2
    w = (x1 * y2 - y1 * x2) / v2
    return v, w, dot / v, (x1 * y3 - y1 * x3) / v2 - 2.0 * w * dot / v2


class Trajectory:
    """The protocol's shared methods (subclasses define ``state``)."""

    kind: ClassVar[str]
    #: whether v_r, omega_r change with time (the circle's do not: the loop reads them once)
    varying: ClassVar[bool] = True

    def motion(self, t: float):
        """``(x_r, y_r, theta_r, v_r, omega_r)`` at time ``t`` [s]."""
        return self.state(t)[:5]

    def pose(self, t: float):
        """``(x_r, y_r, theta_r)`` at time ``t`` [s]; ``theta_r`` continuous (not wrapped)."""
        return self.state(t)[:3]

    def span(self, duration: float) -> float:
        """How much of the reference [s] a plot draws: it all (or one period)."""
        return duration

    def path(self, duration: float, n: int = 720):
        """``n`` xy points along the reference over ``[0, duration]`` (for plots and markers)."""
        return [tuple(self.pose(duration * i / (n - 1))[:2]) for i in range(n)]


class _ClosedForm(Trajectory):
    """A curve given in closed form in time: ``_derivs(t)`` is ``(x, y, x', y', x'', y'', x''',
    y''')``, ``_heading(t, x', y')`` the continuous heading."""

    def state(self, t: float):
        x, y, x1, y1, x2, y2, x3, y3 = self._derivs(t)
        return (x, y, self._heading(t, x1, y1), *kinematics(x1, y1, x2, y2, x3, y3))


@dataclass(frozen=True)
class LemniscateReference(_ClosedForm):
    """Lemniscate of Gerono (a figure-eight): ``x = a sin(phi)``, ``y = (a / 2) sin(2 phi)``,
    ``phi = 2 pi t / period``: half-width ``a`` [m], one figure-eight per ``period`` [s],
    starting at the crossing point (the origin) heading pi/4.

    Its speed never vanishes (``x' = 0`` only where ``|y'| = a 2 pi / period``); its heading
    swings by 3 pi / 4 either side of -pi/2 (turning number 0), which makes
    ``-pi/2 + wrap(atan2(y', x') + pi/2)`` the continuous heading in closed form.
    """

    kind: ClassVar[str] = "lemniscate"
    a: float = 2.0
    period: float = 30.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "a", V.positive("reference.a", self.a))
        object.__setattr__(self, "period", V.positive("reference.period", self.period))

    def _derivs(self, t: float):
        a, w = self.a, _TWO_PI / self.period
        s1, c1 = math.sin(w * t), math.cos(w * t)
        s2, c2 = math.sin(2.0 * w * t), math.cos(2.0 * w * t)
        aw, aw2, aw3 = a * w, a * w * w, a * w * w * w
        return (
            a * s1,
            0.5 * a * s2,
            aw * c1,
            aw * c2,
            -aw2 * s1,
            -2.0 * aw2 * s2,
            -aw3 * c1,
            -4.0 * aw3 * c2,
        )

    def _heading(self, t: float, x1: float, y1: float) -> float:
        return -0.5 * math.pi + wrap_angle(math.atan2(y1, x1) + 0.5 * math.pi)

    def span(self, duration: float) -> float:
        return min(duration, self.period)


@dataclass(frozen=True)
class SineReference(_ClosedForm):
    """``y = amplitude sin(2 pi x / wavelength)`` traversed with ``x = vx t``: ``amplitude``
    [m] (0: a straight line), ``wavelength`` [m] > 0, forward speed along x ``vx`` [m/s] > 0
    (the path speed is ``vx sqrt(1 + y'(x)^2)``). Heading ``atan2(y', vx)`` stays within
    (-pi/2, pi/2)."""

    kind: ClassVar[str] = "sine"
    amplitude: float = 1.0
    wavelength: float = 8.0
    vx: float = 0.5

    def __post_init__(self) -> None:
        object.__setattr__(self, "amplitude", V.finite("reference.amplitude", self.amplitude))
        object.__setattr__(self, "wavelength", V.positive("reference.wavelength", self.wavelength))
        object.__setattr__(self, "vx", V.positive("reference.vx", self.vx))

    def _derivs(self, t: float):
        u, k, amp = self.vx, _TWO_PI / self.wavelength, self.amplitude
        ku = k * u
        s, c = math.sin(ku * t), math.cos(ku * t)
        return (
            u * t,
            amp * s,
            u,
            amp * ku * c,
            0.0,
            -amp * ku * ku * s,
            0.0,
            -amp * ku * ku * ku * c,
        )

    def _heading(self, t: float, x1: float, y1: float) -> float:
        return math.atan2(y1, x1)

"""Trajectory references through points: a natural cubic spline through waypoints driven
under a speed profile (``kind = "spline"``), and a path read from a CSV file (``"csv"``).
The protocol they offer, and the unicycle kinematics of a curve, are those of
:mod:`wmr.scenario.paths`.

``spline`` (and a CSV file of ``x, y`` columns) joins waypoints by a natural cubic spline (C2)
and drives it under a speed profile: ``v <= v_max``, ``|v'| <= a_max`` and the lateral
acceleration ``v^2 |kappa| <= a_lat_max``, time-optimal on a
fine arc-length grid (the usual forward-backward pass; ``v^2`` linear in arc length between
grid points, i.e. constant tangential acceleration), from ``v_start`` to rest at the last
waypoint, where the reference then stands still. A CSV file of ``t, x, y`` columns is a
spline in time instead: its timing is the file's.
"""

from __future__ import annotations

import bisect
import csv
import math
from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np

from wmr import _validate as V
from wmr.dynamics import wrap_angle
from wmr.errors import ConfigError
from wmr.scenario.paths import Trajectory, kinematics

#: Gauss-Legendre nodes and weights on [0, 1] (4 points: exact for degree 7; the arc-length
#: integrand |r_u| of a cubic is smooth on a grid cell of 1/64 of a waypoint interval, so the
#: error there is ~(1/64)^8 times its 8th derivative: at round-off).
_GL_X, _GL_W = np.polynomial.legendre.leggauss(4)
_GL = tuple(zip((0.5 * (_GL_X + 1.0)).tolist(), (0.5 * _GL_W).tolist(), strict=True))
#: Grid cells per spline interval for the arc length, the curvature and the speed profile.
_CELLS = 64


# --- splines ---------------------------------------------------------------------------------


def _check_points(name: str, points) -> tuple[tuple[float, float], ...]:
    if not isinstance(points, (list, tuple)) or len(points) < 2:
        raise ConfigError(f"{name}: expected at least 2 points [[x, y], ...], got {V.show(points)}")
    out = []
    for i, p in enumerate(points):
        if not isinstance(p, (list, tuple)) or len(p) != 2:
            raise ConfigError(f"{name}[{i}]: expected [x, y], got {V.show(p)}")
        out.append((V.finite(f"{name}[{i}][0]", p[0]), V.finite(f"{name}[{i}][1]", p[1])))
    for i in range(1, len(out)):
        if out[i] == out[i - 1]:
            raise ConfigError(f"{name}[{i}]: repeats point {i - 1} {list(out[i])}; drop it")
    return tuple(out)


def _cubic(knots: np.ndarray, values: np.ndarray):
    """Natural cubic spline (C2) of ``values`` (n x 2) over ``knots``: per interval the
    coefficients ``(c3, c2, c1, c0)`` of ``c3 h^3 + c2 h^2 + c1 h + c0`` per coordinate, as
    plain floats (scalar evaluation per step without numpy)."""
    from scipy.interpolate import CubicSpline

    c = CubicSpline(knots, values, bc_type="natural").c  # (4, n - 1, 2)
    return tuple(
        tuple(tuple(float(c[p, i, d]) for p in range(4)) for d in range(2))
        for i in range(c.shape[1])
    )


def _eval(cx, cy, h: float):
    """``(x, y, x', y', x'', y'', x''', y''')`` of one spline interval at offset ``h``."""
    a3, a2, a1, a0 = cx
    b3, b2, b1, b0 = cy
    return (
        ((a3 * h + a2) * h + a1) * h + a0,
        ((b3 * h + b2) * h + b1) * h + b0,
        (3.0 * a3 * h + 2.0 * a2) * h + a1,
        (3.0 * b3 * h + 2.0 * b2) * h + b1,
        6.0 * a3 * h + 2.0 * a2,
        6.0 * b3 * h + 2.0 * b2,
        6.0 * a3,
        6.0 * b3,
    )


def _grid(knots: np.ndarray, coefs):
    """The fine grid ``_CELLS`` cells per interval: parameters, first and second derivatives."""
    u, d1, d2 = [], [], []
    for i, (cx, cy) in enumerate(coefs):
        width = knots[i + 1] - knots[i]
        for j in range(_CELLS + (i == len(coefs) - 1)):
            h = width * j / _CELLS
            e = _eval(cx, cy, h)
            u.append(knots[i] + h)
            d1.append(e[2:4])
            d2.append(e[4:6])
    return np.array(u), np.array(d1), np.array(d2)


def _first(mask: np.ndarray) -> int:
    return int(np.argmax(mask))


@dataclass(frozen=True)
class SplineReference(Trajectory):
    """``waypoints`` [[x, y], ...] [m] joined by a natural cubic spline (in chord length),
    driven under the speed profile of the module docstring: ``v_max`` [m/s], ``a_max``
    [m/s^2] (tangential), ``a_lat_max`` [m/s^2] (lateral, ``v^2 |kappa|``), from ``v_start``
    [m/s] (0: from rest) to rest at the last waypoint, where it then stands still.

    The limits hold exactly (to round-off) on the profile's grid (``_CELLS`` cells per
    waypoint interval; the lateral one at the cells' ends and midpoints); a start speed the
    limits do not allow, or from which the path is too short to stop, is refused.
    """

    kind: ClassVar[str] = "spline"
    waypoints: tuple = ((0.0, 0.0), (4.0, 2.0), (8.0, -2.0), (12.0, 0.0))
    v_max: float = 1.0
    a_max: float = 0.5
    a_lat_max: float = 0.5
    v_start: float = 0.0
    _p: dict = field(default=None, init=False, repr=False, compare=False, hash=False)

    def __post_init__(self) -> None:
        pts = _check_points("reference.waypoints", self.waypoints)
        object.__setattr__(self, "waypoints", pts)
        for name in ("v_max", "a_max", "a_lat_max"):
            object.__setattr__(self, name, V.positive(f"reference.{name}", getattr(self, name)))
        object.__setattr__(self, "v_start", V.nonnegative("reference.v_start", self.v_start))
        object.__setattr__(self, "_p", _profile(self, pts, "reference.waypoints"))

    @property
    def duration(self) -> float:
        """The time [s] the profile takes to the last waypoint."""
        return self._p["t"][-1]

    def span(self, duration: float) -> float:
        return min(duration, self.duration)

    def state(self, t: float):
        p = self._p
        tk = p["t"]
        if t >= tk[-1]:
            return p["end"]
        i = max(0, bisect.bisect_right(tk, t) - 1)
        tau = t - tk[i]
        vi, ai = p["v"][i], p["a"][i]
        v = vi + ai * tau
        s = p["s"][i] + (vi + 0.5 * ai * tau) * tau
        # u(s) on cell i by Newton's method on s_i + int_{u_i}^{u} |r_u| = s (|r_u| > 0)
        u0, u1, s0, s1 = p["u"][i], p["u"][i + 1], p["s"][i], p["s"][i + 1]
        seg = i // _CELLS
        cx, cy = p["coefs"][seg]
        k0 = p["knots"][seg]
        u = u0 + (s - s0) / (s1 - s0) * (u1 - u0)
        for _ in range(8):  # 2-3 iterations from the cell's linear guess
            h = u - u0
            acc = 0.0
            for xg, wg in _GL:
                e = _eval(cx, cy, u0 - k0 + xg * h)
                acc += wg * math.hypot(e[2], e[3])
            e = _eval(cx, cy, u - k0)
            step = (s0 + acc * h - s) / math.hypot(e[2], e[3])
            u -= step
            if abs(step) <= 1e-15 * (1.0 + abs(u)):
                break
        x, y, x1, y1, x2, y2, x3, y3 = _eval(cx, cy, u - k0)
        return (x, y, *_geometry(p["theta"][i], v, ai, x1, y1, x2, y2, x3, y3))


def _geometry(theta_near, v, a, x1, y1, x2, y2, x3, y3):
    """``(theta, v, omega, v', omega')`` of a motion at path speed ``v`` [m/s] and tangential
    acceleration ``a`` [m/s^2] along a curve with parameter derivatives ``x1 .. y3``."""
    q2 = x1 * x1 + y1 * y1
    q = math.sqrt(q2)
    cross = x1 * y2 - y1 * x2
    kappa = cross / (q2 * q)
    dkappa = ((x1 * y3 - y1 * x3) * q2 - 3.0 * cross * (x1 * x2 + y1 * y2)) / (q2 * q2 * q) / q
    theta = theta_near + wrap_angle(math.atan2(y1, x1) - theta_near)
    return theta, v, kappa * v, a, dkappa * v * v + kappa * a


def _profile(ref: SplineReference, pts, where: str) -> dict:
    """The arc-length grid, the speed profile and the tables :meth:`SplineReference.state`
    reads (plain lists: scalar indexing per step)."""
    xy = np.array(pts)
    knots = np.concatenate(([0.0], np.cumsum(np.hypot(*np.diff(xy, axis=0).T))))
    coefs = _cubic(knots, xy)
    u, d1, d2 = _grid(knots, coefs)
    q = np.hypot(d1[:, 0], d1[:, 1])
    if q.min() <= 1e-9:  # in chord length |r_u| is ~1: near 0 is a cusp (no heading)
        near = xy[min(_first(q <= 1e-9) // _CELLS, len(pts) - 1)].tolist()
        raise ConfigError(
            f"{where}: the spline through them has a cusp near {near}; spread the waypoints"
        )
    # arc length of each cell by Gauss-Legendre, evaluated per interval
    s = [0.0]
    mids = []
    for i in range(len(u) - 1):
        seg = min(i // _CELLS, len(coefs) - 1)
        cx, cy = coefs[seg]
        a0, h = u[i] - knots[seg], u[i + 1] - u[i]
        s.append(s[-1] + h * sum(w * math.hypot(*_eval(cx, cy, a0 + x * h)[2:4]) for x, w in _GL))
        e = _eval(cx, cy, a0 + 0.5 * h)
        mids.append(abs(e[2] * e[5] - e[3] * e[4]) / math.hypot(e[2], e[3]) ** 3)
    s = np.array(s)
    kap = np.abs(d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0]) / q**3
    mids = np.array(mids)
    # the lateral cap at a grid point covers its own curvature and its cells' midpoints
    kmax = kap.copy()
    kmax[:-1] = np.maximum(kmax[:-1], mids)
    kmax[1:] = np.maximum(kmax[1:], mids)
    with np.errstate(divide="ignore"):
        cap = np.minimum(ref.v_max, np.sqrt(ref.a_lat_max / kmax))
    ds = np.diff(s)
    two_a = 2.0 * ref.a_max
    if ref.v_start > cap[0]:
        raise ConfigError(
            f"reference.v_start: {ref.v_start!r} m/s exceeds the {cap[0]:.6g} m/s that "
            f"v_max and a_lat_max allow at the first waypoint"
        )
    v = cap.copy()
    v[0] = ref.v_start
    for i in range(len(ds)):  # forward: accelerate at most a_max
        v[i + 1] = min(cap[i + 1], math.sqrt(v[i] * v[i] + two_a * ds[i]))
    v[-1] = 0.0  # it ends at rest (and stands still there)
    for i in range(len(ds) - 1, -1, -1):  # backward: brake at most a_max
        v[i] = min(v[i], math.sqrt(v[i + 1] * v[i + 1] + two_a * ds[i]))
    if v[0] < ref.v_start:
        raise ConfigError(
            f"reference.v_start: {ref.v_start!r} m/s cannot brake in time for the path "
            f"(at most {v[0]:.6g} m/s under a_max and a_lat_max)"
        )
    acc = np.clip((v[1:] ** 2 - v[:-1] ** 2) / (2.0 * ds), -ref.a_max, ref.a_max)
    dt = 2.0 * ds / (v[1:] + v[:-1])
    t = np.concatenate(([0.0], np.cumsum(dt)))
    theta = np.unwrap(np.arctan2(d1[:, 1], d1[:, 0]))
    e = _eval(*coefs[-1], knots[-1] - knots[-2])
    end = (e[0], e[1], float(theta[-1]), 0.0, 0.0, 0.0, 0.0)
    return {
        "knots": knots.tolist(),
        "coefs": coefs,
        "u": u.tolist(),
        "s": s.tolist(),
        "t": t.tolist(),
        "v": v.tolist(),
        "a": acc.tolist(),
        "theta": theta.tolist(),
        "kappa": kap,
        "kappa_mid": mids,
        "end": end,
    }


@dataclass(frozen=True)
class _TimeSpline(Trajectory):
    """``(t, x, y)`` samples joined by a natural cubic spline in time (the file's timing);
    stands still at the last sample after it."""

    kind: ClassVar[str] = "csv"
    samples: tuple
    where: str

    def __post_init__(self) -> None:
        t = np.array([r[0] for r in self.samples])
        xy = np.array([r[1:] for r in self.samples])
        coefs = _cubic(t, xy)
        tt, d1, _ = _grid(t, coefs)
        q = np.hypot(d1[:, 0], d1[:, 1])
        scale = float(np.max(q))
        if q.min() <= 1e-9 * scale:  # a stop or a reversal: no heading there
            raise ConfigError(
                f"{self.where}: the path stops near "
                f"t = {float(tt[_first(q <= 1e-9 * scale)]):.6g} s "
                f"(speed 0: no heading); the reference must keep moving forwards"
            )
        theta = np.unwrap(np.arctan2(d1[:, 1], d1[:, 0]))
        object.__setattr__(self, "_t", t.tolist())
        object.__setattr__(self, "_coefs", coefs)
        object.__setattr__(self, "_grid_t", tt.tolist())
        object.__setattr__(self, "_theta", theta.tolist())
        last = _eval(*coefs[-1], float(t[-1] - t[-2]))
        object.__setattr__(self, "_end", (last[0], last[1], float(theta[-1]), 0.0, 0.0, 0.0, 0.0))

    @property
    def duration(self) -> float:
        return self._t[-1]

    def state(self, t: float):
        tk = self._t
        if t >= tk[-1]:
            return self._end
        i = max(0, bisect.bisect_right(tk, t) - 1)
        x, y, x1, y1, x2, y2, x3, y3 = _eval(*self._coefs[i], t - tk[i])
        near = self._theta[
            min(i * _CELLS + int((t - tk[i]) / (tk[i + 1] - tk[i]) * _CELLS), len(self._theta) - 1)
        ]
        theta = near + wrap_angle(math.atan2(y1, x1) - near)
        return (x, y, theta, *kinematics(x1, y1, x2, y2, x3, y3))


def _read_csv(path: str, name: str):
    """``(columns, rows)`` of a CSV path file with a header naming ``x, y`` or ``t, x, y``."""
    shown = V.show(path, 160)
    try:
        with open(path, newline="", encoding="utf-8") as f:
            rows = list(csv.reader(f))
    except (OSError, ValueError) as exc:
        why = getattr(exc, "strerror", None) or " ".join(str(exc).split())
        raise ConfigError(f"{name}: cannot read {shown}: {why}") from None
    rows = [r for r in rows if any(c.strip() for c in r)]
    if not rows:
        raise ConfigError(f"{name}: {shown} is empty; expected a header x,y or t,x,y")
    head = tuple(c.strip() for c in rows[0])
    if head not in (("x", "y"), ("t", "x", "y")):
        raise ConfigError(
            f"{name}: {shown} has columns {','.join(head)}; expected a header x,y or t,x,y"
        )
    out = []
    for n, r in enumerate(rows[1:], start=2):
        if len(r) != len(head):
            raise ConfigError(f"{name}: {shown} line {n}: {len(r)} values, expected {len(head)}")
        try:
            vals = tuple(float(c) for c in r)
        except ValueError:
            raise ConfigError(f"{name}: {shown} line {n}: {','.join(r)!r} is not numbers") from None
        if not all(math.isfinite(v) for v in vals):
            raise ConfigError(f"{name}: {shown} line {n}: non-finite value")
        out.append(vals)
    if len(out) < 2:
        raise ConfigError(f"{name}: {shown} holds {len(out)} point(s); a path needs at least 2")
    return head, out


@dataclass(frozen=True)
class CsvReference(Trajectory):
    """A path read from the CSV ``file`` (a header line, then one point per line): columns
    ``x,y`` [m] are waypoints driven as ``spline`` is, under ``v_max``, ``a_max``,
    ``a_lat_max`` and from ``v_start`` (the spline's defaults when unset); ``t,x,y`` [s, m, m]
    give the timing too (``t`` from 0, strictly increasing: the limits do not apply and must
    be unset). A relative ``file`` is relative to the scenario file's directory."""

    kind: ClassVar[str] = "csv"
    file: str = ""
    v_max: float | None = None
    a_max: float | None = None
    a_lat_max: float | None = None
    v_start: float | None = None
    _impl: object = field(default=None, init=False, repr=False, compare=False, hash=False)

    def __post_init__(self) -> None:
        if not isinstance(self.file, str) or not self.file:
            raise ConfigError(
                f"reference.file: expected the path of a CSV file, got {V.show(self.file)}"
            )
        head, rows = _read_csv(self.file, "reference.file")
        limits = {k: getattr(self, k) for k in ("v_max", "a_max", "a_lat_max", "v_start")}
        if head[0] == "t":
            for k, val in limits.items():
                if val is not None:
                    raise ConfigError(
                        f"reference.{k}: the file's t column sets the timing; drop {k} "
                        f"(or give x,y columns to have a speed profile)"
                    )
            shown = V.show(self.file, 160)
            if rows[0][0] != 0.0:
                raise ConfigError(f"reference.file: {shown}: t must start at 0, got {rows[0][0]!r}")
            for n in range(1, len(rows)):
                if not rows[n][0] > rows[n - 1][0]:
                    raise ConfigError(
                        f"reference.file: {shown} line {n + 2}: t = {rows[n][0]!r} after "
                        f"{rows[n - 1][0]!r}; t must be strictly increasing"
                    )
            impl = _TimeSpline(tuple(rows), "reference.file")
        else:
            given = {k: v for k, v in limits.items() if v is not None}
            impl = SplineReference(waypoints=tuple(rows), **given)
        object.__setattr__(self, "_impl", impl)

    @property
    def duration(self) -> float:
        return self._impl.duration

    def span(self, duration: float) -> float:
        return min(duration, self.duration)

    def state(self, t: float):
        return self._impl.state(t)

    def motion(self, t: float):
        return self._impl.state(t)[:5]

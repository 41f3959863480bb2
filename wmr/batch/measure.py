"""What the controllers of N runs see: :class:`BatchMeasurement`, arrays of N, and the
vectorized geometry of a run's measurement step (references, pose error, arc step).

The fields are those of :class:`wmr.api.Measurement` (same names, same units), each an array
of N runs (``t``, ``step``, ``dt`` and ``mode`` are shared scalars; ``robot`` and ``actuator``
are tuples of the runs' own). The formulas are the scalar ones of :mod:`wmr.dynamics` and
:mod:`wmr.scenario.references`, with the same operations in the same order, on preallocated arrays.
"""

from __future__ import annotations

import math

import numpy as np

from wmr.api import MEASUREMENT_FIELDS, MODE_FIELDS, STATE_FIELDS, add_renamed

PI = math.pi
TWO_PI = 2.0 * math.pi
_SINC_TAYLOR = 1e-4  # wmr.dynamics.sinc: below it, 1 - x^2 / 6


@add_renamed  # the names of wmr 0.1 (v_d, ...), as on the single run's Measurement
class BatchMeasurement:
    """The measurement of control step ``step`` for N runs, updated in place every step.

    Attributes: as :class:`wmr.api.Measurement`, per run arrays of N [same units]; ``t`` [s],
    ``step``, ``dt`` [s] and ``mode`` are shared; ``robot`` is the tuple of the runs' nominal
    :class:`~wmr.scenario.params.RobotParams`, ``actuator`` that of their actuators; ``n`` the
    number of runs. Read during ``compute``; the arrays are reused at the next step.
    """

    __slots__ = MEASUREMENT_FIELDS + ("n",)

    def __init__(self, n: int, *, dt: float, robots, mode: str, actuators=None):
        for name in MEASUREMENT_FIELDS:
            object.__setattr__(self, name, None)
        for name in STATE_FIELDS + MODE_FIELDS[mode]:
            setattr(self, name, np.zeros(n))
        self.n = n
        self.t = 0.0
        self.step = 0
        self.dt = dt
        self.robot = tuple(robots)
        self.mode = mode
        self.actuator = None if actuators is None else tuple(actuators)


def atan_into(x, out, exact: bool) -> None:
    """``out = atan(x)``. NumPy's arctan (SIMD) may differ from the C library's (``math.atan``,
    a single run's) in the last bit; ``exact`` takes the C library's per element (a list
    per call: ~55 ns a run, worth it where the runs are few and costly, as on MuJoCo, whose
    contact solver would carry a last-bit difference up to ~1e-11 in a second)."""
    if exact:
        out[:] = list(map(math.atan, x.tolist()))
    else:
        np.arctan(x, out=out)


def atan2_into(y, x, out, exact: bool) -> None:
    """``out = atan2(y, x)``, NumPy's or, with ``exact``, the C library's (see
    :func:`atan_into`)."""
    if exact:
        out[:] = list(map(math.atan2, y.tolist(), x.tolist()))
    else:
        np.arctan2(y, x, out=out)


class Scratch:
    """Temporary arrays of N for the formulas below (allocated once)."""

    def __init__(self, n: int):
        self.a, self.b, self.c, self.d = (np.empty(n) for _ in range(4))
        self.mask = np.empty(n, dtype=bool)


def sinc_into(x, out, s: Scratch) -> None:
    """``out = sin(x) / x``, and ``1 - x^2 / 6`` where ``|x| < 1e-4`` (:func:`wmr.dynamics.sinc`).
    Uses ``s.a`` and ``s.mask``."""
    mask = s.mask
    np.abs(x, out=s.a)
    np.less(s.a, _SINC_TAYLOR, out=mask)
    small = mask.any()
    if not (small and mask.all()):
        with np.errstate(invalid="ignore", divide="ignore"):  # x = 0: replaced below
            np.sin(x, out=out)
            np.divide(out, x, out=out)
    if small:
        np.multiply(x, x, out=s.a)
        np.divide(s.a, 6.0, out=s.a)
        np.subtract(1.0, s.a, out=s.a)
        np.copyto(out, s.a, where=mask)


def wrap_into(a, out, s: Scratch) -> None:
    """``out = a`` wrapped to (-pi, pi], as :func:`wmr.dynamics.wrap_angle` does a float:
    ``fmod(a + pi, 2 pi)``, plus 2 pi where <= 0, minus pi. (fmod is exact and the identity
    for ``|a + pi| < 2 pi``, the usual case, so it is skipped then.) Uses ``s.a``, ``s.mask``."""
    np.add(a, PI, out=out)
    np.abs(out, out=s.a)
    if not s.a.max() < TWO_PI:  # NaN too: fmod then propagates it
        np.fmod(out, TWO_PI, out=out)
    np.less_equal(out, 0.0, out=s.mask)
    np.add(out, TWO_PI, out=out, where=s.mask)
    np.subtract(out, PI, out=out)


def arc_into(x, y, th, ds, dpsi, ox, oy, oth, s: Scratch) -> None:
    """:func:`wmr.dynamics.arc_step` of N poses: ``(ox, oy, oth)`` (may be ``x, y, th``)
    after an arc of length ``ds`` [m] turning by ``dpsi`` [rad]. Uses every scratch array."""
    half, chord, mid = s.b, s.c, s.d
    np.multiply(dpsi, 0.5, out=half)
    sinc_into(half, chord, s)
    np.multiply(ds, chord, out=chord)
    np.add(th, half, out=mid)
    np.add(th, dpsi, out=oth)
    np.cos(mid, out=s.a)
    np.multiply(chord, s.a, out=s.a)
    np.add(x, s.a, out=ox)
    np.sin(mid, out=s.a)
    np.multiply(chord, s.a, out=s.a)
    np.add(y, s.a, out=oy)


def pose_error_into(m: BatchMeasurement, s: Scratch) -> None:
    """Eq. 32 for N runs: ``m.x_e, m.y_e, m.theta_e`` from the pose and the reference pose
    (:func:`wmr.dynamics.pose_error`). Uses every scratch array."""
    c, sn, dx, dy = s.a, s.b, s.c, s.d
    np.subtract(m.x_r, m.x, out=dx)
    np.subtract(m.y_r, m.y, out=dy)
    np.cos(m.theta, out=c)
    np.sin(m.theta, out=sn)
    xe, ye = m.x_e, m.y_e
    np.multiply(c, dx, out=xe)
    np.multiply(sn, dy, out=ye)
    np.add(xe, ye, out=xe)  # c dx + s dy
    np.multiply(c, dy, out=ye)
    np.multiply(sn, dx, out=dx)
    np.subtract(ye, dx, out=ye)  # -s dx + c dy
    np.subtract(m.theta_r, m.theta, out=dy)
    wrap_into(dy, m.theta_e, s)


class VelocityReferences:
    """``v_d = v + v_rate t``, ``omega_d = omega + omega_rate t`` of N runs
    (:meth:`wmr.scenario.references.VelocityReference.at`)."""

    def __init__(self, scenarios, m: BatchMeasurement):
        refs = [sc.reference for sc in scenarios]
        self.v = np.array([r.v for r in refs], dtype=float)
        self.omega = np.array([r.omega for r in refs], dtype=float)
        m.v_ref_rate[:] = [r.v_rate for r in refs]
        m.omega_ref_rate[:] = [r.omega_rate for r in refs]

    def at(self, t: float, m: BatchMeasurement) -> None:
        np.multiply(m.v_ref_rate, t, out=m.v_ref)
        np.add(self.v, m.v_ref, out=m.v_ref)
        np.multiply(m.omega_ref_rate, t, out=m.omega_ref)
        np.add(self.omega, m.omega_ref, out=m.omega_ref)


class CircleReferences:
    """The reference robots of eq. 31 of N runs
    (:meth:`wmr.scenario.references.CircleReference.pose`): one reference shared by all runs is
    evaluated once per step as floats."""

    def __init__(self, scenarios, m: BatchMeasurement):
        refs = [sc.reference for sc in scenarios]
        self.shared = refs[0] if all(r == refs[0] for r in refs) else None
        m.v_r[:] = [r.v for r in refs]
        m.omega_r[:] = [r.omega for r in refs]
        self.x0, self.y0, self.th0 = (
            np.array([r.pose0[i] for r in refs], dtype=float) for i in range(3)
        )
        n = len(refs)
        self._ds = np.empty(n)
        self._dpsi = np.empty(n)
        self._s = Scratch(n)

    def at(self, t: float, m: BatchMeasurement) -> None:
        if self.shared is not None:
            x, y, th = self.shared.pose(t)
            m.x_r.fill(x)
            m.y_r.fill(y)
            m.theta_r.fill(th)
            return
        np.multiply(m.v_r, t, out=self._ds)
        np.multiply(m.omega_r, t, out=self._dpsi)
        arc_into(self.x0, self.y0, self.th0, self._ds, self._dpsi, m.x_r, m.y_r, m.theta_r, self._s)

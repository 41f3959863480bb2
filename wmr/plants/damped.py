"""One reduced channel with linear damping, stepped exactly: ``m x' = F - b x - d(t)``.

The ideal plant's channel with a DC motor whose voltage is held over the step
(:mod:`wmr.actuators`): the back-EMF adds the damping ``b`` [N s/m or N m s/rad], ``F`` [N or
N m] is the held voltage's force, ``d(t)`` the disturbance (sinusoids and switched polynomials
of degree 0 and 1, :meth:`wmr.scenario.disturbances.Sinusoid.terms` etc.). With ``a = b / m`` and
the step's start ``t_0``, over ``0 <= s <= h``:

    x(h)          = E x_0 + phi_1 F / m - I_1 / m,        E = exp(-a h)
    integral(x)   = phi_1 x_0 + phi_2 F / m - I_2 / m

where ``phi_n(L) = integral_0^L exp(-a (L - s)) s^(n-1) / (n-1)! ds`` (``phi_1 = (1 - E) / a``,
``phi_2 = (h - phi_1) / a``, ``phi_3 = integral(phi_2)``), all four from one matrix exponential
(:func:`phis`: no cancellation in ``h - phi_1`` for small ``a h``), and the disturbance's
convolutions in closed form (``D_1 = integral_0^h d``, the antiderivative difference):

    I_1 = integral_0^h exp(-a (h - s)) d(t_0 + s) ds,     I_2 = integral_0^h phi_1(h - s) d ds
        = (D_1 - I_1) / a

* sinusoid ``A sin(w t + p)``, ``th = w t + p``: ``I_1 = A [a (sin th_1 - E sin th_0) -
  w (cos th_1 - E cos th_0)] / (a^2 + w^2)`` (the imaginary part of ``A e^(i th_0) (e^(i w h)
  - E) / (a + i w)``), ``D_1 = -A (cos th_1 - cos th_0) / w``;
* ``c (t - t_s)^n`` on from ``t_s``: over the part of the step where it is on, of length
  ``L = t_1 - max(t_0, t_s)`` and starting at ``delta = max(0, t_0 - t_s)``: ``n = 0``:
  ``I_1 = c phi_1(L)``, ``I_2 = c phi_2(L)``; ``n = 1``: ``I_1 = c (delta phi_1(L) +
  phi_2(L))``, ``I_2 = c (delta phi_2(L) + phi_3(L))`` (a step that switches inside the step
  needs ``phi(L)`` for that ``L``: one more matrix exponential, at the switching step only).

Exact up to rounding for any step length (tested against a fine ``solve_ivp``). Scalar float
math on the hot path; the sinusoids' ``sin``, ``cos`` at the step's start are kept from the
step before.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.linalg import expm


def phis(a: float, length: float) -> tuple[float, float, float, float]:
    """``(E, phi_1, phi_2, phi_3)`` of decay rate ``a`` [1/s] over ``length`` [s] (module
    docstring): the first row of ``expm`` of the chain ``x' = -a x + y_1, y_1' = y_2,
    y_2' = y_3, y_3' = 0``; beyond ``a length = 700`` (``E`` below 1e-304) the recursion
    ``phi_(n+1) = (length^n / n! - phi_n) / a``, which has no cancellation there and stays
    finite where ``expm``'s scaling overflows (``a length`` ~ 1e47: NaN)."""
    if a * length > 700.0:
        e = math.exp(-a * length)
        p1 = (1.0 - e) / a
        p2 = (length - p1) / a
        return e, p1, p2, (0.5 * length * length - p2) / a
    m = np.zeros((4, 4))
    m[0, 0] = -a
    m[0, 1] = m[1, 2] = m[2, 3] = 1.0
    e, p1, p2, p3 = expm(m * length)[0].tolist()
    return e, p1, p2, p3


class DampedChannel:
    """``m x' = F - b x - d(t)`` stepped exactly over control steps of ``h`` [s].

    Args:
        terms: The channel's disturbance terms, ``("sin", A, w, phase)`` and ``("poly", c,
            t_s, degree)`` (``spec.terms()`` of :mod:`wmr.scenario.disturbances`).
        b: Damping [N s/m or N m s/rad], > 0. m: Inertia [kg or kg m^2]. h: Step [s].
    """

    def __init__(self, terms, b: float, m: float, h: float):
        self.b = float(b)
        self.h = float(h)
        self._sin = [(float(a), float(w), float(p)) for kind, a, w, p in terms if kind == "sin"]
        self._poly = [(float(c), float(ts), int(n)) for kind, c, ts, n in terms if kind != "sin"]
        self.zero = not self._sin and not self._poly
        # sin, cos of each sinusoid at the step's start: t = 0 until a reset says otherwise (a
        # channel stepped without a reset starts at t = 0, as one reset there)
        self._s0 = [math.sin(p) for _, _, p in self._sin]
        self._c0 = [math.cos(p) for _, _, p in self._sin]
        self.set_mass(m)

    def set_mass(self, m: float) -> None:
        """Set the inertia [kg or kg m^2] (a payload event): the decay rate ``a = b / m``."""
        self.m = float(m)
        self.inv_m = 1.0 / self.m
        a = self.a = self.b / self.m
        self.e, self.p1, self.p2, self.p3 = phis(a, self.h)
        self._inv_a = 1.0 / a
        # per sinusoid: A a / (a^2 + w^2), A w / (a^2 + w^2), A / w
        self._k = [
            (amp * a / (a * a + w * w), amp * w / (a * a + w * w), amp / w)
            for amp, w, _ in self._sin
        ]
        #: ``(E, phi_1, phi_2, 1 / m)`` of the step (one attribute read on the hot path)
        self.coeffs = (self.e, self.p1, self.p2, self.inv_m)
        self.forced = (
            self._single_sinusoid() if len(self._sin) == 1 and not self._poly else self._forced
        )

    def _single_sinusoid(self):
        """:meth:`_forced` for one sinusoid alone (the paper's disturbance): the same
        arithmetic in a closure, no loops."""
        (amp, w, p), (ka, kw, aw) = self._sin[0], self._k[0]
        e, inv_a = self.e, self._inv_a
        s0, c0 = self._s0, self._c0
        sin, cos = math.sin, math.cos

        def forced(t0: float, t1: float) -> tuple[float, float, float]:
            th = w * t1 + p
            sn = sin(th)
            cs = cos(th)
            j1 = ka * (sn - e * s0[0]) - kw * (cs - e * c0[0])
            i2 = (-aw * (cs - c0[0]) - j1) * inv_a
            s0[0] = sn
            c0[0] = cs
            return amp * sn, j1, i2

        return forced

    def value(self, t: float) -> float:
        """``d(t)`` [N or N m] (a step is on at its switching instant)."""
        out = 0.0
        for amp, w, p in self._sin:
            out += amp * math.sin(w * t + p)
        for c, ts, n in self._poly:
            if t >= ts:
                out += c if n == 0 else c * (t - ts)
        return out

    def reset(self, t: float = 0.0) -> float:
        """Start at time ``t`` [s]; returns ``d(t)``."""
        for i, (_, w, p) in enumerate(self._sin):
            self._s0[i] = math.sin(w * t + p)
            self._c0[i] = math.cos(w * t + p)
        return self.value(t)

    def _forced(self, t0: float, t1: float) -> tuple[float, float, float]:
        """``(d(t1), I_1, I_2)`` of the step from ``t0`` to ``t1 = t0 + h`` [s] (module
        docstring); advances the kept ``sin``, ``cos`` to ``t1``. Called as :attr:`forced`
        (specialized for a single sinusoid)."""
        d1 = i1 = i2s = 0.0  # i2s: D_1 - I_1 of the sinusoids (divided by a at the end)
        e = self.e
        s0, c0 = self._s0, self._c0
        for i, (amp, w, p) in enumerate(self._sin):
            th = w * t1 + p
            sn = math.sin(th)
            cs = math.cos(th)
            ka, kw, aw = self._k[i]
            j1 = ka * (sn - e * s0[i]) - kw * (cs - e * c0[i])
            i1 += j1
            i2s += -aw * (cs - c0[i]) - j1
            d1 += amp * sn
            s0[i] = sn
            c0[i] = cs
        i2 = i2s * self._inv_a
        for c, ts, n in self._poly:
            if t1 < ts:
                continue
            d1 += c if n == 0 else c * (t1 - ts)
            if ts <= t0:
                length, delta = self.h, t0 - ts
                p1, p2, p3 = self.p1, self.p2, self.p3
            else:  # switched on inside this step
                length, delta = t1 - ts, 0.0
                if length <= 0.0:  # on at t1 exactly: nothing to integrate yet
                    continue
                _, p1, p2, p3 = phis(self.a, length)
            if n == 0:
                i1 += c * p1
                i2 += c * p2
            else:
                i1 += c * (delta * p1 + p2)
                i2 += c * (delta * p2 + p3)
        return d1, i1, i2

"""The disturbances of N runs, evaluated on arrays of N: value and exact antiderivatives.

The terms and formulas are those of :class:`wmr.scenario.disturbances.ChannelSignal` (each spec's
own ``terms()``), summed in the same order with the same operations, so a run's ``d, F1, F2``
here equal its single run's: sinusoid terms ``A sin(w t + phi)`` first, then the switched
polynomial terms ``c (t - t0)^deg`` of steps and ramps. A step or ramp without an ``end``
gets a switch-off at ``t0 = inf`` (it never comes, and adds exact zeros), so it shares a
batch with one that has an end.

A channel whose terms are the same in every run (the common case: a sweep over other numbers)
is evaluated once per step by the first run's own :class:`~wmr.scenario.disturbances.ChannelSignal`
(:attr:`BatchChannel.shared`). Otherwise, a term whose frequency and phase are the same in
every run is evaluated once per step as a Python float (``math.sin`` is the C library's
``sin``, as is NumPy's: the same bits); a term that differs per run costs two array trig calls
per step. Hot path: preallocated arrays and
``out=`` ufuncs only.
"""

from __future__ import annotations

import functools
import math

import numpy as np

from wmr.scenario.disturbances import ChannelSignal, split_channels
from wmr.scenario.params import CHANNELS

_INF = math.inf


@functools.lru_cache(maxsize=256)
def channel_terms(specs: tuple, channel: str):
    """``(sines, polys)`` of one run's channel (``specs``: its disturbance tuple):
    ``((A, w, phi), ...)`` and ``((c, t0, deg), ...)``, in
    :class:`~wmr.scenario.disturbances.ChannelSignal`'s order, with the never-reached switch-off of
    a step or ramp without an end appended after its switch-on. Cached: a batch's runs mostly
    share their disturbances."""
    sines, polys = [], []
    for spec in specs:
        if spec.channel != channel:
            continue
        for kind, a, b, c in spec.terms():
            (sines if kind == "sin" else polys).append((a, b, c))
        if getattr(spec, "end", 0.0) is None:
            c, _, deg = polys[-1]
            polys.append((-c, _INF, deg))
    return tuple(sines), tuple(polys)


@functools.lru_cache(maxsize=256)
def layout(specs: tuple) -> tuple:
    """The structure of a run's disturbance: per channel ``(number of sinusoid terms,
    degrees of the switched terms)``; runs in one batch share it."""
    out = []
    for ch in CHANNELS:
        sines, polys = channel_terms(specs, ch)
        out.append((len(sines), tuple(deg for _, _, deg in polys)))
    return tuple(out)


def describe(lay: tuple) -> str:
    """Words for a :func:`layout`: ``v: 1 sine term, 2 step terms; omega: none``."""
    parts = []
    for ch, (n_sin, degs) in zip(CHANNELS, lay, strict=True):
        words = []
        if n_sin:
            words.append(f"{n_sin} sine term{'s' if n_sin != 1 else ''}")
        for deg, name in ((0, "step"), (1, "ramp")):
            k = degs.count(deg)
            if k:
                words.append(f"{k} {name} term{'s' if k != 1 else ''}")
        parts.append(f"{ch}: {', '.join(words) if words else 'none'}")
    return "; ".join(parts)


def _column(values) -> tuple[np.ndarray, float | None]:
    """Per-run values as an array, and the common value when they are all equal (else None)."""
    arr = np.array(values, dtype=float)
    first = float(arr[0])
    return arr, (first if np.all(arr == first) else None)


class BatchChannel:
    """One channel's disturbance for N runs. :meth:`eval` writes ``d(t), F1(t), F2(t)`` into
    three arrays of N (as :meth:`wmr.scenario.disturbances.ChannelSignal.eval` returns them)."""

    def __init__(self, per_run: list[tuple[list, list]], first: ChannelSignal):
        n = len(per_run)
        self.n = n
        n_sin = len(per_run[0][0])
        n_poly = len(per_run[0][1])
        self.zero = n_sin == 0 and n_poly == 0
        self._sin = []
        for p in range(n_sin):
            a, _ = _column([run[0][p][0] for run in per_run])
            w, w0 = _column([run[0][p][1] for run in per_run])
            phi, phi0 = _column([run[0][p][2] for run in per_run])
            uniform = (w0, phi0) if w0 is not None and phi0 is not None else None
            self._sin.append((a, w, phi, w * w, uniform))
        self._poly = []
        for p in range(n_poly):
            c, _ = _column([run[1][p][0] for run in per_run])
            t0, t00 = _column([run[1][p][1] for run in per_run])
            self._poly.append((c, t0, t00, per_run[0][1][p][2]))
        uniform = all(
            u is not None and float(a.min()) == float(a.max()) for a, _, _, _, u in self._sin
        ) and all(
            t00 is not None and float(c.min()) == float(c.max()) for c, _, t00, _ in self._poly
        )
        #: Every run has the same terms: the first run's own ChannelSignal (``first``), whose
        #: ``eval`` gives every run's floats.
        self.shared = first if uniform and not self.zero else None
        self._arg = np.empty(n)
        self._s = np.empty(n)
        self._c = np.empty(n)
        self._tmp = np.empty(n)
        self._tau = np.empty(n)
        self._on = np.empty(n)

    def eval(self, t: float, d: np.ndarray, f1: np.ndarray, f2: np.ndarray) -> None:
        """``d(t)`` [N or N m] and the first and second antiderivatives at time ``t`` [s]."""
        d.fill(0.0)
        f1.fill(0.0)
        f2.fill(0.0)
        tmp, mul, add, sub, div = self._tmp, np.multiply, np.add, np.subtract, np.divide
        for a, w, phi, w2, uniform in self._sin:
            if uniform is not None:  # one frequency and phase: scalar trig, exactly as a run
                arg = uniform[0] * t + uniform[1]
                s = self._s
                s.fill(math.sin(arg))
                c = self._c
                c.fill(math.cos(arg))
            else:
                arg = self._arg
                mul(w, t, out=arg)
                add(arg, phi, out=arg)
                s = np.sin(arg, out=self._s)
                c = np.cos(arg, out=self._c)
            mul(a, s, out=tmp)  # d += a sin
            add(d, tmp, out=d)
            mul(a, c, out=tmp)  # f1 -= a cos / w
            div(tmp, w, out=tmp)
            sub(f1, tmp, out=f1)
            mul(a, s, out=tmp)  # f2 -= a sin / w^2
            div(tmp, w2, out=tmp)
            sub(f2, tmp, out=f2)
        for c, t0, t00, deg in self._poly:
            if t00 is not None:  # one switching time: the scalar branch of a run
                if t > t00:
                    self._poly_on(c, t - t00, deg, d, f1, f2, tmp)
                elif t == t00 and deg == 0:
                    add(d, c, out=d)  # a step is on at its switching instant
                continue
            tau = self._tau
            sub(t, t0, out=tau)
            np.maximum(tau, 0.0, out=tau)  # 0 before the switch: the terms add exact zeros
            if deg == 0:
                on = self._on
                np.greater_equal(t, t0, out=on, casting="unsafe")
                mul(c, on, out=tmp)
                add(d, tmp, out=d)
            self._poly_on(c, tau, deg, d, f1, f2, tmp, step_value=deg != 0)

    @staticmethod
    def _poly_on(c, tau, deg, d, f1, f2, tmp, step_value: bool = True) -> None:
        """Add ``c (t - t0)^deg`` switched on, ``tau = t - t0`` (a float or an array), with the
        single run's operation order: ``d += c``, ``F1 += c tau``, ``F2 += 0.5 c tau tau``
        (step); ``d += c tau``, ``F1 += 0.5 c tau tau``, ``F2 += c tau tau tau / 6`` (ramp)."""
        mul, add = np.multiply, np.add
        if deg == 0:
            if step_value:
                add(d, c, out=d)
            mul(c, tau, out=tmp)
            add(f1, tmp, out=f1)
            mul(c, 0.5, out=tmp)
            mul(tmp, tau, out=tmp)
            mul(tmp, tau, out=tmp)
            add(f2, tmp, out=f2)
        else:
            mul(c, tau, out=tmp)
            add(d, tmp, out=d)
            mul(c, 0.5, out=tmp)
            mul(tmp, tau, out=tmp)
            mul(tmp, tau, out=tmp)
            add(f1, tmp, out=f1)
            mul(c, tau, out=tmp)
            mul(tmp, tau, out=tmp)
            mul(tmp, tau, out=tmp)
            np.divide(tmp, 6.0, out=tmp)
            add(f2, tmp, out=f2)


def batch_channels(scenarios) -> tuple[BatchChannel, BatchChannel]:
    """``(d_v, d_w)`` of the runs of ``scenarios`` (one structure: :func:`layout`)."""
    firsts = split_channels(scenarios[0].disturbances)
    return tuple(
        BatchChannel([channel_terms(sc.disturbances, ch) for sc in scenarios], first)
        for ch, first in zip(CHANNELS, firsts, strict=True)
    )

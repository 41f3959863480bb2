"""The built-in disturbance observers on arrays of N runs (one channel each).

Each is built from the single runs' own observer objects
(:func:`wmr.control.observers.make_observer`: their validated parameters and discretization
constants, computed once per run) and advances all runs with the same operations in the same order
as :meth:`wmr.api.Observer.step`, into preallocated arrays:

* ``"dob"``: ``xi <- a xi + (1 - a) (tau + g m e'_prev)``, ``delta_hat = xi - g m e'``;
* ``"tde"``: ``delta_hat = tau - (m / dt) (e' - e'_prev)`` (0 at the first sample);
* ``"eso"``: the exact ZOH update of ``(z1, z2)``, ``delta_hat = z2``;
* ``"none"``: ``delta_hat = 0``.

Protocol (what :class:`wmr.batch.control.PaperBatch` calls): ``reset(de0, out)`` at the first
sample writes ``delta_hat`` (0) into ``out``; ``step(tau, de_prev, de, out)`` the update over
the step just taken (channel force ``tau`` held, ``e'_prev`` at its start) and the estimate
at the new sample ``e'``.
"""

from __future__ import annotations

import numpy as np

from wmr.control.observers import (
    ExtendedStateObserver,
    FirstOrderDOB,
    NoObserver,
    TimeDelayEstimator,
    make_observer,
)
from wmr.control.plugins import Registry


def _attr(observers, name: str) -> np.ndarray:
    return np.array([getattr(o, name) for o in observers], dtype=float)


class NoneBatch:
    """``delta_hat = 0``."""

    def __init__(self, observers):
        pass

    def reset(self, de0, out) -> None:
        out.fill(0.0)

    def step(self, tau, de_prev, de, out) -> None:
        pass  # out stays 0


class DobBatch:
    """:class:`wmr.control.observers.FirstOrderDOB` of N runs."""

    def __init__(self, observers):
        n = len(observers)
        self.a = _attr(observers, "a")
        self.one_minus_a = _attr(observers, "_one_minus_a")
        self.gm = _attr(observers, "_gm")
        self.xi = np.zeros(n)
        self._t = np.empty(n)

    def reset(self, de0, out) -> None:
        np.multiply(self.gm, de0, out=self.xi)
        np.multiply(self.gm, de0, out=out)
        np.subtract(self.xi, out, out=out)  # xi - g m e'(0): exactly 0

    def step(self, tau, de_prev, de, out) -> None:
        t, xi = self._t, self.xi
        np.multiply(self.gm, de_prev, out=t)
        np.add(tau, t, out=t)
        np.multiply(self.one_minus_a, t, out=t)
        np.multiply(self.a, xi, out=xi)
        np.add(xi, t, out=xi)
        np.multiply(self.gm, de, out=t)
        np.subtract(xi, t, out=out)


class TdeBatch:
    """:class:`wmr.control.observers.TimeDelayEstimator` of N runs."""

    def __init__(self, observers):
        self.m_over_dt = _attr(observers, "_m_over_dt")
        self._t = np.empty(len(observers))

    def reset(self, de0, out) -> None:
        out.fill(0.0)

    def step(self, tau, de_prev, de, out) -> None:
        t = self._t
        np.subtract(de, de_prev, out=t)
        np.multiply(self.m_over_dt, t, out=t)
        np.subtract(tau, t, out=out)


class EsoBatch:
    """:class:`wmr.control.observers.ExtendedStateObserver` of N runs (update, then estimate z2)."""

    _PHI = ("_a11", "_a12", "_a21", "_a22", "_b11", "_b12", "_b21", "_b22")

    def __init__(self, observers):
        n = len(observers)
        (self.a11, self.a12, self.a21, self.a22, self.b11, self.b12, self.b21, self.b22) = (
            _attr(observers, k) for k in self._PHI
        )
        self.z1 = np.zeros(n)
        self.z2 = np.zeros(n)
        self._n1 = np.empty(n)
        self._n2 = np.empty(n)
        self._t = np.empty(n)

    def reset(self, de0, out) -> None:
        np.copyto(self.z1, de0)
        self.z2.fill(0.0)
        out.fill(0.0)

    def _row(self, c1, c2, c3, c4, tau, de, out) -> None:
        # ((c1 z1 + c2 z2) + c3 tau) + c4 e', left to right as the scalar update
        t = self._t
        np.multiply(c1, self.z1, out=out)
        np.multiply(c2, self.z2, out=t)
        np.add(out, t, out=out)
        np.multiply(c3, tau, out=t)
        np.add(out, t, out=out)
        np.multiply(c4, de, out=t)
        np.add(out, t, out=out)

    def step(self, tau, de_prev, de, out) -> None:
        self._row(self.a11, self.a12, self.b11, self.b12, tau, de_prev, self._n1)
        self._row(self.a21, self.a22, self.b21, self.b22, tau, de_prev, self._n2)
        self.z1, self._n1 = self._n1, self.z1  # both from the old (z1, z2), then swapped in
        self.z2, self._n2 = self._n2, self.z2
        np.copyto(out, self.z2)


#: Vectorized forms by the single observer's class (plug-ins have none: per-run batches).
BATCH_OBSERVERS = Registry("observer.kind", {})
BATCH_OBSERVERS.register("dob", DobBatch)
BATCH_OBSERVERS.register("none", NoneBatch)
BATCH_OBSERVERS.register("tde", TdeBatch)
BATCH_OBSERVERS.register("eso", EsoBatch)
_CLASSES = {
    "dob": FirstOrderDOB,
    "none": NoObserver,
    "tde": TimeDelayEstimator,
    "eso": ExtendedStateObserver,
}


def has_batch_form(kind: str) -> bool:
    """Whether observer ``kind`` has a vectorized form."""
    return kind in BATCH_OBSERVERS.names


def make_batch_observer(scenarios, robots, channel: int, dt: float):
    """The vectorized observer of channel ``channel`` (0 = v, 1 = omega) of the runs, built
    from each run's own observer (:func:`wmr.control.observers.make_observer`) for its nominal
    robot."""
    kind = scenarios[0].observer.kind
    singles = []
    cache: dict = {}
    for sc, robot in zip(scenarios, robots, strict=True):
        m = robot.inertia[channel]
        key = (sc.observer, m)
        if key not in cache:
            cache[key] = make_observer(sc.observer, channel, m, dt, sc.plugin_path)
        singles.append(cache[key])
    if not all(type(o) is _CLASSES[kind] for o in singles):  # a subclass: not ours to copy
        raise TypeError(f"observer.kind {kind!r}: unexpected observer class")
    return BATCH_OBSERVERS.factory(kind)(singles)

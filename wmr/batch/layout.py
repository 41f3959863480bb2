"""The structure of a run's disturbance (:func:`layout`), which the runs of one batch share,
and its words for an error message (:func:`describe`).

The terms are those of :class:`wmr.scenario.disturbances.ChannelSignal` (each spec's own
``terms()``), per channel: sinusoid terms ``A sin(w t + phi)`` first, then the switched
polynomial terms ``c (t - t0)^deg`` of steps and ramps. A step or ramp without an ``end`` gets
a switch-off at ``t0 = inf`` (it never comes), so it shares a batch with one that has an end.
"""

from __future__ import annotations

import functools
import math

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

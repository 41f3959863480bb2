"""Payload events of N runs, as :class:`wmr.plants.base.Plant` schedules them: their steps and
masses per run, and the runs whose payloads their single plant refuses. (The ideal plant of a
batch is the compiled one, :mod:`wmr.kernel.plant`; these serve it and the MuJoCo batch.)"""

from __future__ import annotations

import math

import numpy as np


def event_steps(scenarios, dt: float):
    """Per payload event (in time order): the control step at which it acts in each run
    (``ceil(time / dt - 1e-9)``, as :class:`wmr.plants.base.Plant` schedules it) and its mass
    [kg] in each run, as arrays of N."""
    out = []
    for e in range(len(scenarios[0].events)):
        steps = np.array([int(math.ceil(sc.events[e].time / dt - 1e-9)) for sc in scenarios])
        masses = np.array([float(sc.events[e].mass) for sc in scenarios])
        out.append((steps, masses))
    return out


def refused_payloads(scenarios, base_masses, floor: float = 0.0):
    """The runs (a bool array, or None if none) whose payload events leave ``base_masses``
    (per run, kg) at or below ``floor``, which their single plant refuses (``event.mass``):
    such a run is taken out of the batch from the start, and its rerun alone gives the
    single plant's error (a failed run, not the end of the batch)."""
    out = np.zeros(len(scenarios), dtype=bool)
    for i, (sc, base) in enumerate(zip(scenarios, base_masses, strict=True)):
        total = 0.0
        for ev in sc.events:
            total += ev.mass
            out[i] |= base + total <= floor
    return out if out.any() else None

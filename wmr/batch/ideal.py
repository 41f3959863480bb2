"""The runs of a batch on the ideal plant whose payload events their single plant refuses.
(The ideal plant of a batch is the compiled one, :mod:`wmr.kernel.plant`; its events are
packed by :func:`wmr.kernel.pack.events`.)"""

from __future__ import annotations

import numpy as np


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

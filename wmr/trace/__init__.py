"""The result of a run: named time series plus metadata, saved as ``trace.npz`` + JSON."""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

# Signals the loop records for every controller (units in docs/controllers.md, "The protocol"): the
# plant's state, commanded and applied wheel torques [N m], the injected disturbance.
LOOP_SIGNALS = (
    "t",
    "x",
    "y",
    "theta",
    "v",
    "omega",
    "tau_r",
    "tau_l",
    "tau_r_applied",
    "tau_l_applied",
    "d_v",
    "d_w",
)
# What the controller saw, with measurement noise (runs with [noise] only).
NOISE_SIGNALS = ("v_meas", "omega_meas")
# The signals of a run of the paper's controller (the loop's, the controller's and the
# lumped disturbance of its velocity loop); wmr.analysis.continuous writes these too.
BASE_SIGNALS = (
    "t",
    "x",
    "y",
    "theta",
    "v",
    "omega",
    "v_ref",
    "omega_ref",
    "e_v",
    "de_v",
    "e_w",
    "de_w",
    "tau_v",
    "tau_w",
    "tau_r",
    "tau_l",
    "d_v",
    "d_w",
    "delta_v",
    "delta_w",
    "delta_hat_v",
    "delta_hat_w",
)
TRAJECTORY_SIGNALS = ("x_r", "y_r", "theta_r", "x_e", "y_e", "theta_e")


@dataclass
class Trace:
    """Named, equally long 1-D arrays (``trace["v"]``) and a metadata dict."""

    signals: dict[str, np.ndarray]
    meta: dict = field(default_factory=dict)

    def __getitem__(self, name: str) -> np.ndarray:
        try:
            return self.signals[name]
        except KeyError:
            raise KeyError(f"no signal {name!r}; signals: {', '.join(self.signals)}") from None

    def __contains__(self, name: str) -> bool:
        return name in self.signals

    def __len__(self) -> int:
        return len(self.signals["t"])

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(self.signals)

    def save(self, path: str | Path) -> None:
        """Write ``path`` (an .npz; metadata is stored inside as JSON under ``__meta__``)."""
        arrays = dict(self.signals)
        arrays["__meta__"] = np.array(json.dumps(self.meta, sort_keys=True))
        np.savez_compressed(path, **arrays)

    @classmethod
    def load(cls, path: str | Path) -> Trace:
        with np.load(path, allow_pickle=False) as f:
            meta = json.loads(str(f["__meta__"])) if "__meta__" in f.files else {}
            return cls({k: f[k] for k in f.files if k != "__meta__"}, meta)

    def equal(self, other: Trace) -> bool:
        """Bit-identical signals (NaN-aware) and the same signal names."""
        if self.names != other.names:
            return False
        return all(np.array_equal(self[k], other[k], equal_nan=True) for k in self.names)

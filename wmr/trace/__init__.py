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

    def to_dataframe(self):
        """The signals as a :class:`pandas.DataFrame`, one column per signal in order (``t``
        [s] first), the metadata in ``DataFrame.attrs["meta"]``. Needs pandas (the
        ``dataframe`` extra): an ImportError of one line otherwise."""
        try:
            import pandas as pd
        except ImportError:
            raise ImportError(
                "Trace.to_dataframe() needs pandas: pip install 'wmr[dataframe]'"
            ) from None
        df = pd.DataFrame(dict(self.signals))
        df.attrs["meta"] = self.meta
        return df

    def plot(self, signals=None, *, title: str | None = None):
        """A :class:`matplotlib.figure.Figure` of the trace against ``t`` [s]: one panel per
        entry of ``signals`` (a name, or a tuple of names drawn together); by default the
        velocities against their references, the wheel torques and, in trajectory mode, the
        pose error. No pyplot state is touched (save it with ``fig.savefig``; a notebook shows
        it as the cell's value). A name the trace lacks is a KeyError listing the signals."""
        from matplotlib.figure import Figure

        if signals is None:
            signals = [
                g
                for g in (
                    ("v", "v_ref"),
                    ("omega", "omega_ref"),
                    ("tau_r", "tau_l"),
                    ("x_e", "y_e", "theta_e"),
                )
                if g[0] in self
            ]
        panels = [(g,) if isinstance(g, str) else tuple(g) for g in signals]
        for name in (n for g in panels for n in g):
            self[name]  # noqa: B018  (KeyError naming the signals)
        fig = Figure(figsize=(7.0, 1.8 * max(1, len(panels)) + 0.6), layout="constrained")
        axes = fig.subplots(max(1, len(panels)), 1, sharex=True, squeeze=False)[:, 0]
        t = self["t"]
        for ax, group in zip(axes, panels, strict=False):
            for name in group:
                ax.plot(t, self[name], label=name, lw=1.0)
            ax.legend(loc="upper right", fontsize="small")
            ax.grid(alpha=0.3)
        axes[-1].set_xlabel("t [s]")
        name = self.meta.get("scenario", "")  # wmr.trace.finish.metadata: the scenario's name
        plant = self.meta.get("plant", "")
        fig.suptitle(title if title is not None else f"{name} [{plant}]" if plant else name)
        return fig

    def equal(self, other: Trace) -> bool:
        """Bit-identical signals (NaN-aware) and the same signal names."""
        if self.names != other.names:
            return False
        return all(np.array_equal(self[k], other[k], equal_nan=True) for k in self.names)

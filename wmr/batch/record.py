"""Recording N runs: the kept runs' traces and every run's metrics, without keeping N traces.

Each recorded sample is copied into chunk buffers (a few dozen samples x N runs per signal);
when a chunk is full its samples are reduced into per-run accumulators of the metrics of
:func:`wmr.metrics.compute` (sums of squares over the whole run and over its final 20 %,
largest magnitudes over the run and its final 5 %, the last position error, the saturated
samples) and the kept runs' columns are copied into their traces. Memory: per run a few
dozen floats of accumulators; per kept run ``signals x samples x 8`` bytes (about 27 signals
in velocity mode, 33 in trajectory mode, +2 with noise, +10 on MuJoCo: 60 s at 1 kHz in
velocity mode on the ideal plant is 60,001 x 26 x 8 B = 12.5 MB).

The metrics equal :func:`wmr.metrics.compute` of the run's trace but for the order of the
additions in the sums (chunk by chunk rather than NumPy's pairwise sum over the trace): a
relative difference of order 1e-16 x log(samples). A kept run's metrics are computed from its
trace by :func:`wmr.metrics.compute` itself.
"""

from __future__ import annotations

import numpy as np

from wmr.metrics import _tail
from wmr.trace import Trace

#: Samples x runs of one chunk buffer (its rows per step are copies of N floats).
CHUNK_ELEMENTS = 1 << 18


def windows(n: int) -> tuple[int, int]:
    """Start indices of the steady-state (final 20 %) and final (5 %) windows of a trace of
    ``n`` samples, as :mod:`wmr.metrics` takes them."""
    return _tail(n, 0.20).start, _tail(n, 0.05).start


def metric_signals(traj: bool, mujoco: bool) -> tuple[str, ...]:
    """The recorded signals the metrics are computed from."""
    out = ("de_v", "de_w", "e_v", "e_w", "d_v", "d_w", "v_ref_rate", "omega_ref_rate",
           "delta_hat_v", "delta_hat_w", "tau_r", "tau_l", "tau_r_applied", "tau_l_applied")
    if traj:
        out += ("x_e", "y_e", "theta_e")
    if mujoco:
        out += ("v_body", "omega_body", "wheel_speed_r", "wheel_speed_l")
    return out


class OnlineMetrics:
    """Per-run accumulators of :func:`wmr.metrics.compute` over chunks of samples."""

    def __init__(self, n_runs: int, n_rec: int, m_v, m_w, traj: bool, slip=None):
        self.n = n_rec
        self.ss, self.fin = windows(n_rec)
        self.m = {"v": np.asarray(m_v, dtype=float), "w": np.asarray(m_w, dtype=float)}
        self.traj = traj
        self.slip = slip  # (r / 2, r / (2 R)) per run on MuJoCo: encoder odometry
        z = lambda: np.zeros(n_runs)  # noqa: E731
        self.sums = {}  # name -> (all, steady state) sums of squares
        self.peaks = {}  # name -> (all, final) largest magnitudes
        names = ["de_v", "de_w", "err_v", "err_w"] + (["pos"] if traj else [])
        names += ["slip_v", "slip_w"] if slip is not None else []
        for name in names:
            self.sums[name] = (z(), z())
        for name in ["de_v", "de_w", "e_v", "e_w", "tau_r", "tau_l", "tau_r_applied",
                     "tau_l_applied"] + (["theta_e"] if traj else []):
            self.peaks[name] = (z(), z())
        self.saturated = z()
        self.last_pos = z()

    def add(self, j0: int, b: dict) -> None:
        """Reduce the samples ``j0 .. j0 + len`` of the chunk ``b`` (name -> (len, N))."""
        m = len(b["de_v"])
        ss0 = max(self.ss - j0, 0)
        fin0 = max(self.fin - j0, 0)
        data = {"de_v": b["de_v"], "de_w": b["de_w"]}
        for ch, name in (("v", "v"), ("w", "omega")):  # delta - delta_hat, delta = d + m v_d'
            data[f"err_{ch}"] = (b[f"d_{ch}"] + self.m[ch] * b[f"{name}_ref_rate"]
                                 - b[f"delta_hat_{ch}"])
        if self.traj:
            data["pos"] = np.hypot(b["x_e"], b["y_e"])
            if j0 + m == self.n:
                self.last_pos[:] = data["pos"][-1]
        if self.slip is not None:
            half_r, r_over_2R = self.slip
            wr, wl = b["wheel_speed_r"], b["wheel_speed_l"]
            data["slip_v"] = b["v_body"] - half_r * (wr + wl)
            data["slip_w"] = b["omega_body"] - r_over_2R * (wr - wl)
        for name, (s_all, s_ss) in self.sums.items():
            x = data[name]
            s_all += np.einsum("ij,ij->j", x, x)
            if ss0 < m:
                s_ss += np.einsum("ij,ij->j", x[ss0:], x[ss0:])
        for name, (p_all, p_fin) in self.peaks.items():
            a = np.abs(b[name])
            np.maximum(p_all, a.max(axis=0), out=p_all)
            if fin0 < m:
                np.maximum(p_fin, a[fin0:].max(axis=0), out=p_fin)
        self.saturated += ((b["tau_r"] != b["tau_r_applied"])
                           | (b["tau_l"] != b["tau_l_applied"])).sum(axis=0)

    def result(self, i: int) -> dict:
        """Run i's metrics, named and ordered as :func:`wmr.metrics.compute` names them."""
        n, n_ss = self.n, self.n - self.ss
        rms = lambda name, k, count: float(np.sqrt(self.sums[name][k][i] / count))  # noqa: E731
        peak = lambda name, k: float(self.peaks[name][k][i])  # noqa: E731
        out = {}
        for ch in ("v", "w"):
            out[f"rms_de_{ch}"] = rms(f"de_{ch}", 0, n)
            out[f"ss_rms_de_{ch}"] = rms(f"de_{ch}", 1, n_ss)
            out[f"final_abs_de_{ch}"] = peak(f"de_{ch}", 1)
            out[f"final_abs_e_{ch}"] = peak(f"e_{ch}", 1)
            out[f"rms_dob_error_{ch}"] = rms(f"err_{ch}", 0, n)
            out[f"ss_rms_dob_error_{ch}"] = rms(f"err_{ch}", 1, n_ss)
        for side in ("r", "l"):
            out[f"max_abs_tau_{side}"] = peak(f"tau_{side}", 0)
        if self.traj:
            out["final_pos_error"] = float(self.last_pos[i])
            out["rms_pos_error"] = rms("pos", 0, n)
            out["ss_rms_pos_error"] = rms("pos", 1, n_ss)
            out["final_abs_theta_e"] = peak("theta_e", 1)
            out["max_abs_theta_e"] = peak("theta_e", 0)
        for side in ("r", "l"):
            out[f"max_abs_tau_{side}_applied"] = peak(f"tau_{side}_applied", 0)
        out["saturated_fraction"] = float(self.saturated[i] / n)
        if self.slip is not None:
            out["rms_slip_v"] = rms("slip_v", 0, n)
            out["rms_slip_w"] = rms("slip_w", 0, n)
        return out


class Recorder:
    """Samples of N runs: ``sources`` maps each trace signal to the array of N holding it at
    the current step (``"t"`` is written from :meth:`record`'s time); runs ``keep`` get
    traces, every run gets :class:`OnlineMetrics` (``metrics``; None: no metrics)."""

    def __init__(self, sources: dict, n_runs: int, n_rec: int, keep, metrics: OnlineMetrics,
                 metric_names):
        self.names = tuple(sources)
        self.n_rec = n_rec
        self.keep = np.asarray(keep, dtype=np.intp)
        self.metrics = metrics
        full = [k for k in self.names if k in set(metric_names)]
        self.chunk = max(1, min(n_rec, CHUNK_ELEMENTS // max(n_runs, 1)))
        c = self.chunk
        # every run's samples of the metric signals; the kept runs' samples of the others
        self._full = [(sources[k], np.empty((c, n_runs))) for k in full]
        self._kept = ([(sources[k], np.empty((c, len(self.keep)))) for k in self.names
                       if k not in full and k != "t"] if len(self.keep) else [])
        self._t = np.empty(c)
        self._rows_full = [[buf[i] for i in range(c)] for _, buf in self._full]
        self._rows_kept = [[buf[i] for i in range(c)] for _, buf in self._kept]
        self._store = ({k: np.empty((len(self.keep), n_rec)) for k in self.names}
                       if len(self.keep) else {})
        self._full_names = full
        self._kept_names = [k for k in self.names if k not in full and k != "t"]
        self._j0 = 0  # record index of the chunk's first row
        self._i = 0  # rows filled

    def record(self, t: float) -> None:
        """Copy the current sample (time ``t`` [s]) of every run."""
        i = self._i
        self._t[i] = t
        for (src, _), rows in zip(self._full, self._rows_full, strict=True):
            np.copyto(rows[i], src)
        if self._kept:
            keep = self.keep
            for (src, _), rows in zip(self._kept, self._rows_kept, strict=True):
                np.take(src, keep, out=rows[i])
        self._i = i + 1
        if self._i == self.chunk:
            self.flush()

    def flush(self) -> None:
        """Reduce and store the filled rows (at a chunk's end and at the run's end)."""
        m = self._i
        if m == 0:
            return
        j0 = self._j0
        block = {k: buf[:m] for k, (_, buf) in zip(self._full_names, self._full, strict=True)}
        if self.metrics is not None:
            with np.errstate(all="ignore"):  # a diverged run's garbage: it is rerun alone
                self.metrics.add(j0, block)
        if self._store:
            self._store["t"][:, j0:j0 + m] = self._t[:m]
            for k, buf in block.items():
                self._store[k][:, j0:j0 + m] = buf[:, self.keep].T
            for k, (_, buf) in zip(self._kept_names, self._kept, strict=True):
                self._store[k][:, j0:j0 + m] = buf[:m].T
        self._j0 = j0 + m
        self._i = 0

    def trace_signals(self, i: int) -> dict:
        """Kept run ``i``'s recorded signals (views of the store), in recording order."""
        row = int(np.searchsorted(self.keep, i))
        return {k: self._store[k][row] for k in self.names}


def assemble(signals: dict, robot, meta: dict, encoders=None) -> Trace:
    """A kept run's :class:`~wmr.trace.Trace`, with the derived signals of its single run:
    on MuJoCo (``encoders`` = ``(r / 2, r / (2 R))``) the encoder odometry and slip, then the
    lumped disturbance ``delta = d + m v_d'`` of the velocity loop."""
    out = dict(signals)
    if encoders is not None:
        half_r, r_over_2R = encoders
        wr, wl = out["wheel_speed_r"], out["wheel_speed_l"]
        out["v_enc"] = half_r * (wr + wl)
        out["omega_enc"] = r_over_2R * (wr - wl)
        out["slip_v"] = out["v_body"] - out["v_enc"]
        out["slip_w"] = out["omega_body"] - out["omega_enc"]
    out["delta_v"] = out["d_v"] + robot.m_v * out["v_ref_rate"]
    out["delta_w"] = out["d_w"] + robot.m_w * out["omega_ref_rate"]
    return Trace(out, meta)

"""Recording N runs: every run's metrics as it goes, and the kept runs' traces.

The metrics of :func:`wmr.analysis.metrics.compute` are accumulated per run at every recorded sample
(:class:`OnlineMetrics`: sums of squares over the run and over its final 20 %, largest
magnitudes over the run and over its final 5 %, the last position error, the saturated
samples), so no run needs its trace for them: memory per run is a few dozen floats. The kept
runs' samples go through small chunk buffers into their traces (:class:`Recorder`); a kept run
costs ``signals x samples x 8`` bytes (26 signals in velocity mode, 32 in trajectory mode, +2
with noise, +10 on MuJoCo: 60 s at 1 kHz in velocity mode on the ideal plant is
60,001 x 26 x 8 B = 12.5 MB).

The metrics equal :func:`wmr.analysis.metrics.compute` of the run's trace but for the order of the
additions in the sums (blocks of :data:`BLOCK` samples added up, against NumPy's pairwise sum
over the trace): relative differences of order 1e-15. A kept run's metrics are computed from
its trace by :func:`wmr.analysis.metrics.compute` itself.
"""

from __future__ import annotations

import numpy as np

from wmr.analysis.metrics import windows
from wmr.trace import Trace

#: Samples x runs of one chunk buffer of the kept runs' traces.
CHUNK_ELEMENTS = 1 << 18
#: Samples summed per block before the block joins the run's total (bounds the rounding).
BLOCK = 256


class OnlineMetrics:
    """Per-run accumulators of :func:`wmr.analysis.metrics.compute`, fed every recorded sample.

    ``src`` maps the recorded signals to their arrays of N (updated in place every step);
    ``m_v, m_w`` are the runs' nominal inertias (``delta = d + m v_d'``), ``lo, hi`` their
    torque limits, ``encoders`` ``(r / 2, r / (2 R))`` per run on MuJoCo (slip)."""

    def __init__(self, src: dict, n_rec: int, m_v, m_w, lo, hi, traj: bool, encoders=None):
        n = len(src["x"])
        self.n = n_rec
        self.ss, self.fin = windows(n_rec)
        self.traj = traj
        self.hi, self.lo = hi, lo
        z = lambda: np.zeros(n)  # noqa: E731
        self._t = z()
        self._b1 = np.empty(n, dtype=bool)
        self._b2 = np.empty(n, dtype=bool)
        # delta - delta_hat per channel, then the position error and slip: computed per sample
        self._err = [
            (
                z(),
                src[f"d_{c}"],
                np.asarray(m, dtype=float),
                src[f"{r}_ref_rate"],
                src[f"delta_hat_{c}"],
            )
            for c, r, m in (("v", "v", m_v), ("w", "omega", m_w))
        ]
        self.pos2 = z() if traj else None  # x_e^2 + y_e^2: the position error squared
        self._xy = (src["x_e"], src["y_e"]) if traj else None
        self.encoders = encoders
        self._slip = []
        if encoders is not None:
            half_r, r_over_2R = encoders
            self._slip = [
                (z(), src["v_body"], half_r, np.add),
                (z(), src["omega_body"], r_over_2R, np.subtract),
            ]
            self._wheels = (src["wheel_speed_r"], src["wheel_speed_l"])
        # sums of squares: (signal, block sum, sum before the steady-state window, in it)
        sq = [
            ("de_v", src["de_v"]),
            ("de_w", src["de_w"]),
            ("err_v", self._err[0][0]),
            ("err_w", self._err[1][0]),
        ]
        sq += [(f"slip_{c}", a) for c, (a, *_) in zip("vw", self._slip, strict=False)]
        self._sq = [(name, x, z(), z(), z(), False) for name, x in sq]
        if traj:  # already squared (no hypot per sample)
            self._sq.append(("pos", self.pos2, z(), z(), z(), True))
        # largest magnitudes: over the whole run (and, in the final window, over it)
        run_peaks = [("tau_r", src["tau_r"]), ("tau_l", src["tau_l"])]
        # the aware controller's eq. 22 demand (wmr.control.anti_windup): its peaks, and what the
        # saturated fraction compares with the applied torque (else the command)
        self.demand = "tau_r_demand" in src
        if self.demand:
            run_peaks += [(k, src[k]) for k in ("tau_r_demand", "tau_l_demand")]
        dem = ("tau_r_demand", "tau_l_demand") if self.demand else ("tau_r", "tau_l")
        fin_peaks = [
            ("de_v", src["de_v"]),
            ("de_w", src["de_w"]),
            ("e_v", src["e_v"]),
            ("e_w", src["e_w"]),
        ]
        if traj:
            run_peaks.append(("theta_e", src["theta_e"]))
            fin_peaks.append(("theta_e", src["theta_e"]))
        self._run_peaks = [(name, x, z()) for name, x in run_peaks]
        self._fin_peaks = [(name, x, z()) for name, x in fin_peaks]
        self._tau = (src[dem[0]], src[dem[1]], src["tau_r_applied"], src["tau_l_applied"])
        self.saturated = z()
        self.last_pos = z()
        self._in_block = 0

    def add(self, j: int) -> None:
        """Accumulate record ``j`` (the arrays' current values)."""
        mul, add, t = np.multiply, np.add, self._t
        for err, d, m, rate, dh in self._err:
            mul(m, rate, out=err)
            add(d, err, out=err)
            np.subtract(err, dh, out=err)
        if self.traj:
            xe, ye = self._xy
            np.multiply(xe, xe, out=self.pos2)
            np.multiply(ye, ye, out=t)
            add(self.pos2, t, out=self.pos2)
            if j == self.n - 1:  # the last sample, as wmr.analysis.metrics takes it
                np.hypot(xe, ye, out=self.last_pos)
        if self._slip:
            wr, wl = self._wheels
            for slip, body, k, op in self._slip:
                op(wr, wl, out=slip)
                mul(k, slip, out=slip)
                np.subtract(body, slip, out=slip)
        for _, x, block, _, _, squared in self._sq:
            if squared:
                add(block, x, out=block)
            else:
                mul(x, x, out=t)
                add(block, t, out=block)
        self._in_block += 1
        if self._in_block == BLOCK or j == self.ss - 1 or j == self.n - 1:
            self._close_block(j)
        for _, x, peak in self._run_peaks:
            np.abs(x, out=t)
            np.maximum(peak, t, out=peak)
        if j >= self.fin:
            for _, x, peak in self._fin_peaks:
                np.abs(x, out=t)
                np.maximum(peak, t, out=peak)
        tr, tl, ar, al = self._tau
        np.not_equal(tr, ar, out=self._b1)
        np.not_equal(tl, al, out=self._b2)
        np.logical_or(self._b1, self._b2, out=self._b1)
        add(self.saturated, self._b1, out=self.saturated)

    def _close_block(self, j: int) -> None:
        """Add the block's sums to the window they belong to (a block never straddles the
        steady-state window's start)."""
        for _, _, block, before, steady, _ in self._sq:
            add_to = steady if j >= self.ss else before
            np.add(add_to, block, out=add_to)
            block.fill(0.0)
        self._in_block = 0

    def result(self, i: int) -> dict:
        """Run i's metrics, named and ordered as :func:`wmr.analysis.metrics.compute` names them."""
        n, n_ss = self.n, self.n - self.ss
        sums = {
            name: (before[i] + steady[i], steady[i]) for name, _, _, before, steady, _ in self._sq
        }
        rms = lambda name, k, count: float(np.sqrt(sums[name][k] / count))  # noqa: E731
        run = {name: float(p[i]) for name, _, p in self._run_peaks}
        fin = {name: float(p[i]) for name, _, p in self._fin_peaks}
        out = {}
        for ch in ("v", "w"):
            out[f"rms_de_{ch}"] = rms(f"de_{ch}", 0, n)
            out[f"ss_rms_de_{ch}"] = rms(f"de_{ch}", 1, n_ss)
            out[f"final_abs_de_{ch}"] = fin[f"de_{ch}"]
            out[f"final_abs_e_{ch}"] = fin[f"e_{ch}"]
            out[f"rms_dob_error_{ch}"] = rms(f"err_{ch}", 0, n)
            out[f"ss_rms_dob_error_{ch}"] = rms(f"err_{ch}", 1, n_ss)
        for side in ("r", "l"):
            out[f"max_abs_tau_{side}"] = run[f"tau_{side}"]
        if self.traj:
            out["final_pos_error"] = float(self.last_pos[i])
            out["rms_pos_error"] = rms("pos", 0, n)
            out["ss_rms_pos_error"] = rms("pos", 1, n_ss)
            out["final_abs_theta_e"] = fin["theta_e"]
            out["max_abs_theta_e"] = run["theta_e"]
        for side in ("r", "l"):  # |clip(tau, lo, hi)| peaks at the clipped peak
            peak = run[f"tau_{side}"]
            out[f"max_abs_tau_{side}_applied"] = float(min(peak, max(-self.lo[i], self.hi[i])))
        if self.demand:
            for side in ("r", "l"):
                out[f"max_abs_tau_{side}_demand"] = run[f"tau_{side}_demand"]
        out["saturated_fraction"] = float(self.saturated[i] / n)
        if self.encoders is not None:
            out["rms_slip_v"] = rms("slip_v", 0, n)
            out["rms_slip_w"] = rms("slip_w", 0, n)
        return out


class Recorder:
    """The kept runs' samples: ``sources`` maps each trace signal to the array of N holding
    it at the current step (``"t"``: the time passed to :meth:`record`); the samples of the
    runs ``keep`` go through chunk buffers into one ``(kept runs, samples)`` array per signal."""

    def __init__(self, sources: dict, n_rec: int, keep):
        self.names = tuple(sources)
        self.keep = np.asarray(keep, dtype=np.intp)
        k = len(self.keep)
        self.chunk = c = max(1, min(n_rec, CHUNK_ELEMENTS // max(k, 1)))
        self._sources = [(sources[name], np.empty((c, k))) for name in self.names if name != "t"]
        self._rows = [[buf[i] for i in range(c)] for _, buf in self._sources]
        self._t = np.empty(c)
        self._store = {name: np.empty((k, n_rec)) for name in self.names}
        self._j0 = 0  # record index of the chunk's first row
        self._i = 0  # rows filled

    def record(self, t: float) -> None:
        """Copy the kept runs' current sample (time ``t`` [s])."""
        i = self._i
        self._t[i] = t
        keep = self.keep
        for (src, _), rows in zip(self._sources, self._rows, strict=True):
            np.take(src, keep, out=rows[i])
        self._i = i + 1
        if self._i == self.chunk:
            self.flush()

    def flush(self) -> None:
        """Move the filled rows into the traces (at a chunk's end and at the run's end)."""
        m, j0 = self._i, self._j0
        if m == 0:
            return
        self._store["t"][:, j0 : j0 + m] = self._t[:m]
        for name, (_, buf) in zip((k for k in self.names if k != "t"), self._sources, strict=True):
            self._store[name][:, j0 : j0 + m] = buf[:m].T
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

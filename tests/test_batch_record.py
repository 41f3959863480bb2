"""wmr.batch.record: the metrics accumulated sample by sample (OnlineMetrics) are
wmr.analysis.metrics.compute of the run's trace, every run of a batch its own (runs with different
data, limits and encoder constants side by side); the sums of squares are the documented
blocks of BLOCK samples, split at the steady-state window (reproduced here bit for bit); the
kept runs' samples come through the chunk buffers unchanged (Recorder); a kept run's derived
signals are the closed forms of its single run (assemble)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from wmr.analysis import metrics
from wmr.batch import record
from wmr.batch.record import BLOCK, OnlineMetrics, Recorder, assemble, windows
from wmr.trace import Trace

N = 3  # runs side by side
N_REC = 1501  # samples: blocks of 256 close at 255, 511, 767, 1023 and 1199 (ss - 1), then
# at 1455 and 1500 (the last)
LO = np.array([-3.0, -1.0, -math.inf])  # asymmetric limits, the third run unlimited
HI = np.array([2.0, 4.0, math.inf])


@pytest.mark.parametrize("n", [1, 2, 5, 19, 20, 21, 100, 601, 60001])
def test_windows_are_the_metrics_final_20_and_5_percent(n):
    # wmr.analysis.metrics' windows: the last max(1, ceil(f n)) samples
    assert windows(n) == (n - max(1, math.ceil(0.2 * n)), n - max(1, math.ceil(0.05 * n)))


def _limits(n_rec: int):
    """The asymmetric limits; on a run too short to reach +-5 on both sides, symmetric ones (the
    batch's own: a torque source's range is +-its limit, which max_abs_tau_*_applied uses)."""
    return (LO, HI) if n_rec > 2 else (-HI, HI)


def _signals(traj: bool, encoders: bool, demand: bool, rng, n_rec: int = N_REC) -> dict:
    """(N_REC, N) samples of every signal OnlineMetrics reads, different per run; the torque
    commands reach +-5 N m (past every finite limit on both sides; the left one also alone);
    each final-window peak sits at the window's first sample, with a larger value before."""
    s = {}
    names = ["x", "d_v", "d_w", "v_ref_rate", "omega_ref_rate", "delta_hat_v", "delta_hat_w"]
    names += ["de_v", "de_w", "e_v", "e_w"]
    if traj:
        names += ["x_e", "y_e", "theta_e"]
    if encoders:
        names += ["v_body", "omega_body", "wheel_speed_r", "wheel_speed_l"]
    for k in names:
        s[k] = rng.normal(size=(n_rec, N)) * (1.0 + np.arange(N))
    _, fin = windows(n_rec)
    for k in ("de_v", "de_w", "e_v", "e_w") + (("theta_e",) if traj else ()):
        if fin > 0:
            s[k][fin - 1, :] = 100.0
        s[k][fin, :] = -50.0 - np.arange(N)
    key = "tau_{}_demand" if demand else "tau_{}"
    for side in "rl":
        cmd = rng.uniform(-1.0, 1.0, size=(n_rec, N))
        cmd[0, :] = 5.0
        cmd[-1, :] = -5.0
        if side == "l":
            cmd[n_rec // 2, :] = -5.0
        s[key.format(side)] = cmd
        if demand:  # the aware controller's command: its demand, limited on some samples
            s[f"tau_{side}"] = np.clip(cmd, -4.5, 4.5)
        s[f"tau_{side}_applied"] = np.clip(s[f"tau_{side}"], *_limits(n_rec))
    return s


def _blocked(sq: np.ndarray, ss: int) -> tuple[np.ndarray, np.ndarray]:
    """Per run: (sum before the steady window, sum in it), as the documented blocks of BLOCK
    samples (each summed in sample order, a block closing at ss - 1 and at the end)."""
    before, steady = np.zeros(N), np.zeros(N)
    block, count = np.zeros(N), 0
    for j, row in enumerate(sq):
        block = block + row
        count += 1
        if count == BLOCK or j == ss - 1 or j == len(sq) - 1:
            if j >= ss:
                steady = steady + block
            else:
                before = before + block
            block, count = np.zeros(N), 0
    return before, steady


def _trace(s: dict, i: int, m_v, m_w, enc) -> Trace:
    sig = {"t": np.arange(len(s["x"])) * 1e-3}
    sig.update({k: v[:, i].copy() for k, v in s.items()})
    sig["delta_v"] = sig["d_v"] + m_v[i] * sig["v_ref_rate"]
    sig["delta_w"] = sig["d_w"] + m_w[i] * sig["omega_ref_rate"]
    if enc is not None:
        wr, wl = sig["wheel_speed_r"], sig["wheel_speed_l"]
        sig["slip_v"] = sig["v_body"] - enc[0][i] * (wr + wl)
        sig["slip_w"] = sig["omega_body"] - enc[1][i] * (wr - wl)
    return Trace(sig)


@pytest.mark.parametrize(
    "traj, encoders, demand, n_rec",
    [
        (False, False, False, N_REC),
        (True, True, True, N_REC),
        (True, False, False, N_REC),
        (False, True, True, N_REC),
        (True, True, True, 5),  # the steady and the final window: the last sample
        (True, True, True, 1),  # one sample: both windows are the run
    ],
)
def test_online_metrics_are_the_metrics_of_each_runs_trace(traj, encoders, demand, n_rec):
    rng = np.random.default_rng(7)
    s = _signals(traj, encoders, demand, rng, n_rec)
    m_v, m_w = [9.0, 7.5, 11.0], [0.4, 0.55, 0.3]
    enc = (np.array([0.05, 0.06, 0.07]), np.array([0.2, 0.25, 0.3])) if encoders else None
    src = {k: np.zeros(N) for k in s}
    om = OnlineMetrics(src, n_rec, m_v, m_w, *_limits(n_rec), traj, enc)
    for j in range(n_rec):
        for k, a in src.items():  # the arrays are updated in place, as the loop does
            a[:] = s[k][j]
        om.add(j)
    ss, _ = windows(n_rec)
    sq = {
        "de_v": s["de_v"] ** 2,
        "de_w": s["de_w"] ** 2,
        "dob_error_v": (s["d_v"] + np.array(m_v) * s["v_ref_rate"] - s["delta_hat_v"]) ** 2,
        "dob_error_w": (s["d_w"] + np.array(m_w) * s["omega_ref_rate"] - s["delta_hat_w"]) ** 2,
    }
    if traj:
        sq["pos_error"] = s["x_e"] * s["x_e"] + s["y_e"] * s["y_e"]
    if encoders:
        wr, wl = s["wheel_speed_r"], s["wheel_speed_l"]
        sq["slip_v"] = (s["v_body"] - enc[0] * (wr + wl)) ** 2
        sq["slip_w"] = (s["omega_body"] - enc[1] * (wr - wl)) ** 2
    sums = {k: _blocked(v, ss) for k, v in sq.items()}
    for i in range(N):
        got = om.result(i)
        want = metrics.compute(_trace(s, i, m_v, m_w, enc))
        assert list(got) == list(want)
        assert want["saturated_fraction"] > 0.0 or i == 2  # the limits bind (but unlimited)
        for k, v in want.items():
            name = k.removeprefix("ss_").removeprefix("rms_")
            if k.startswith(("rms_", "ss_rms_")):
                # the documented block sums, bit for bit; NumPy's pairwise mean differs from
                # them in the last bits only (measured < 1e-15 relative; 1e-13 allowed)
                before, steady = sums[name]
                total, count = (steady, n_rec - ss) if k.startswith("ss_") else (None, n_rec)
                total = before + steady if total is None else total
                assert got[k] == float(np.sqrt(total[i] / count)), (k, i)
                assert got[k] == pytest.approx(v, rel=1e-13), (k, i)
            else:  # peaks, the last sample, counts: the same floats, exactly
                assert got[k] == v, (k, i)


def test_the_last_position_error_is_the_last_samples():
    """An x_e, y_e that only the last sample has: final_pos_error is its hypot."""
    rng = np.random.default_rng(3)
    s = _signals(True, False, False, rng)
    for k in ("x_e", "y_e"):
        s[k][:-1] = 0.0
    s["x_e"][-1], s["y_e"][-1] = [3.0, 5.0, 8.0], [4.0, 12.0, 15.0]
    src = {k: np.zeros(N) for k in s}
    om = OnlineMetrics(src, N_REC, [9.0] * N, [0.4] * N, LO, HI, True)
    for j in range(N_REC):
        for k, a in src.items():
            a[:] = s[k][j]
        om.add(j)
    assert [om.result(i)["final_pos_error"] for i in range(N)] == [5.0, 13.0, 17.0]


def _record(sources: dict, data: dict, keep, n_rec: int) -> Recorder:
    rec = Recorder(sources, n_rec, keep)
    for j in range(n_rec):
        for k, a in sources.items():
            if a is not None:
                a[:] = data[k][j]
        rec.record(0.25 * j)
    rec.flush()
    rec.flush()  # nothing left: a second flush changes nothing
    return rec


@pytest.mark.parametrize("chunk_elements, n_rec", [(8, 9), (8, 8), (6, 10), (1 << 18, 9)])
def test_recorder_keeps_the_kept_runs_samples_through_the_chunks(
    monkeypatch, chunk_elements, n_rec
):
    """Chunks of CHUNK_ELEMENTS // kept runs rows: full chunks, a last partial one (one row, or
    none), one chunk for the whole run: each kept run's samples, in order, bit for bit."""
    monkeypatch.setattr(record, "CHUNK_ELEMENTS", chunk_elements)
    rng = np.random.default_rng(1)
    n = 4
    names = ("x", "tau_r", "e_v")
    data = {k: rng.normal(size=(n_rec, n)) for k in names}
    sources = {"t": None, **{k: np.zeros(n) for k in names}}
    keep = [1, 3]
    rec = _record(sources, data, keep, n_rec)
    assert rec.names == ("t", *names)
    assert rec.chunk == min(n_rec, chunk_elements // len(keep))
    for i in keep:
        got = rec.trace_signals(i)
        assert tuple(got) == ("t", *names)
        assert np.array_equal(got["t"], 0.25 * np.arange(n_rec))
        for k in names:
            assert np.array_equal(got[k], data[k][:, i]), (k, i)


def test_recorder_chunk_is_bounded_by_chunk_elements():
    """A chunk holds at most CHUNK_ELEMENTS samples x kept runs (at least one row), never more
    rows than the run records."""
    src = {"t": None, "x": np.zeros(2000)}
    assert record.CHUNK_ELEMENTS == 1 << 18
    assert Recorder(src, 60001, range(1)).chunk == 60001
    assert Recorder(src, 60001, range(5)).chunk == (1 << 18) // 5
    assert Recorder(src, 10**6, range(1)).chunk == 1 << 18
    assert Recorder(src, 10**6, range(1000)).chunk == (1 << 18) // 1000


def test_more_kept_runs_than_chunk_elements_record_one_row_at_a_time(monkeypatch):
    monkeypatch.setattr(record, "CHUNK_ELEMENTS", 4)
    x = np.arange(6.0)
    rec = Recorder({"t": None, "x": x}, 3, range(6))
    assert rec.chunk == 1  # at least one row
    for j in range(3):
        rec.record(0.5 * j)
        x += 10.0
    got = rec.trace_signals(4)
    assert np.array_equal(got["t"], [0.0, 0.5, 1.0]) and np.array_equal(got["x"], [4, 14, 24])


def test_a_recorder_keeping_no_run_records_nothing():
    x = np.arange(3.0)
    rec = Recorder({"t": None, "x": x}, 4, ())
    assert rec.chunk == 4  # bounded by the run's samples (CHUNK_ELEMENTS rows for no run)
    for j in range(4):
        rec.record(0.1 * j)
    rec.flush()
    assert rec.names == ("t", "x") and len(rec.keep) == 0


class _Robot:
    m_v, m_w = 9.5, 0.45


def test_assemble_derives_encoder_odometry_slip_and_delta():
    rng = np.random.default_rng(5)
    keys = ["t", "v_body", "omega_body", "wheel_speed_r", "wheel_speed_l"]
    keys += ["d_v", "d_w", "v_ref_rate", "omega_ref_rate"]
    sig = {k: rng.normal(size=50) for k in keys}
    meta = {"scenario": "a"}
    tr = assemble(sig, _Robot, meta, (0.05, 0.2))
    assert tr.meta is meta
    assert tr.names == (*keys, "v_enc", "omega_enc", "slip_v", "slip_w", "delta_v", "delta_w")
    wr, wl = sig["wheel_speed_r"], sig["wheel_speed_l"]
    assert np.array_equal(tr["v_enc"], 0.05 * (wr + wl))
    assert np.array_equal(tr["omega_enc"], 0.2 * (wr - wl))
    assert np.array_equal(tr["slip_v"], sig["v_body"] - 0.05 * (wr + wl))
    assert np.array_equal(tr["slip_w"], sig["omega_body"] - 0.2 * (wr - wl))
    assert np.array_equal(tr["delta_v"], sig["d_v"] + 9.5 * sig["v_ref_rate"])
    assert np.array_equal(tr["delta_w"], sig["d_w"] + 0.45 * sig["omega_ref_rate"])
    assert all(tr[k] is sig[k] for k in keys)  # the recorded signals, as they are
    plain = assemble({k: sig[k] for k in keys[:1] + keys[5:]}, _Robot, meta)
    assert plain.names == ("t", *keys[5:], "delta_v", "delta_w")

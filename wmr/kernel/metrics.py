"""A run's metrics accumulated as it goes, compiled: :func:`wmr.analysis.metrics.compute`'s
sums of squares (in blocks of :data:`BLOCK` samples, each block added to the window it is in:
the run before the steady-state window, or in it), largest magnitudes, the saturated samples
and the last position error, per run in a column of the array ``mt``. The blocks are those of
the NumPy accumulator the batch used before (relative differences from ``compute``'s pairwise
sums of order 1e-15)."""

from __future__ import annotations

import numpy as np

from wmr.kernel.controller import (
    S_DE_V,
    S_DE_W,
    S_DH_V,
    S_DH_W,
    S_E_V,
    S_E_W,
    S_RATE_V,
    S_RATE_W,
    S_T_L,
    S_T_R,
)
from wmr.kernel.jit import njit

#: Samples summed per block before the block joins its window's total (bounds the rounding).
BLOCK = 256
SQUARED = ("de_v", "de_w", "err_v", "err_w", "pos")  # the sums of squares, in row order
M_BLOCK, M_BEFORE, M_STEADY = 0, 5, 10  # five rows each, in SQUARED's order
M_TAU_R, M_TAU_L, M_DEM_R, M_DEM_L, M_THETA_E = 15, 16, 17, 18, 19  # peaks over the run
M_FINAL = 20  # peaks over the final window: de_v, de_w, e_v, e_w, theta_e
M_SATURATED, M_LAST_XE, M_LAST_YE, M_IN_BLOCK = 25, 26, 27, 28
N_M = 29


@njit(inline="always")
def _peak(mt, row: int, i: int, x: float) -> None:
    a = abs(x)
    if a > mt[row, i] or a != a:  # np.maximum: NaN wins
        mt[row, i] = a


@njit(inline="always")
def add(
    mt,
    i,
    j,
    n_rec,
    ss,
    fin,
    traj,
    m_v,
    m_w,
    d_v,
    d_w,
    s,
    tau_r,
    tau_l,
    ta_r,
    ta_l,
    x_e,
    y_e,
    th_e,
    demand,
):
    """Accumulate record ``j`` of run ``i`` (of ``n_rec``; the steady-state window starts at
    ``ss``, the final one at ``fin``); ``m_v, m_w``: the nominal inertias (``delta = d + m
    v_d'``); ``demand``: compare the aware controller's demand with the applied torque."""
    de_v = s[S_DE_V, i]
    de_w = s[S_DE_W, i]
    err_v = d_v + m_v * s[S_RATE_V, i] - s[S_DH_V, i]
    err_w = d_w + m_w * s[S_RATE_W, i] - s[S_DH_W, i]
    mt[M_BLOCK, i] += de_v * de_v
    mt[M_BLOCK + 1, i] += de_w * de_w
    mt[M_BLOCK + 2, i] += err_v * err_v
    mt[M_BLOCK + 3, i] += err_w * err_w
    if traj:
        mt[M_BLOCK + 4, i] += x_e * x_e + y_e * y_e
        if j == n_rec - 1:
            mt[M_LAST_XE, i] = x_e
            mt[M_LAST_YE, i] = y_e
    mt[M_IN_BLOCK, i] += 1.0
    if mt[M_IN_BLOCK, i] == BLOCK or j == ss - 1 or j == n_rec - 1:
        into = M_STEADY if j >= ss else M_BEFORE
        for r in range(5):
            mt[into + r, i] += mt[M_BLOCK + r, i]
            mt[M_BLOCK + r, i] = 0.0
        mt[M_IN_BLOCK, i] = 0.0
    _peak(mt, M_TAU_R, i, tau_r)
    _peak(mt, M_TAU_L, i, tau_l)
    if demand:
        _peak(mt, M_DEM_R, i, s[S_T_R, i])
        _peak(mt, M_DEM_L, i, s[S_T_L, i])
    if traj:
        _peak(mt, M_THETA_E, i, th_e)
    if j >= fin:
        _peak(mt, M_FINAL, i, de_v)
        _peak(mt, M_FINAL + 1, i, de_w)
        _peak(mt, M_FINAL + 2, i, s[S_E_V, i])
        _peak(mt, M_FINAL + 3, i, s[S_E_W, i])
        if traj:
            _peak(mt, M_FINAL + 4, i, th_e)
    if demand:
        if s[S_T_R, i] != ta_r or s[S_T_L, i] != ta_l:
            mt[M_SATURATED, i] += 1.0
    elif tau_r != ta_r or tau_l != ta_l:
        mt[M_SATURATED, i] += 1.0


def result(mt: np.ndarray, i: int, n: int, ss: int, traj: bool, demand: bool, lo, hi) -> dict:
    """Run ``i``'s metrics, named and ordered as :func:`wmr.analysis.metrics.compute` names
    them (``n`` records, the steady-state window from ``ss``; ``lo, hi``: its torque limits)."""
    col = mt[:, i]
    n_ss = n - ss

    def rms(row: int, steady: bool) -> float:
        total = col[M_STEADY + row] if steady else col[M_BEFORE + row] + col[M_STEADY + row]
        return float(np.sqrt(total / (n_ss if steady else n)))

    out = {}
    for ch, r, f in (("v", 0, M_FINAL), ("w", 1, M_FINAL + 1)):
        out[f"rms_de_{ch}"] = rms(r, False)
        out[f"ss_rms_de_{ch}"] = rms(r, True)
        out[f"final_abs_de_{ch}"] = float(col[f])
        out[f"final_abs_e_{ch}"] = float(col[f + 2])
        out[f"rms_dob_error_{ch}"] = rms(r + 2, False)
        out[f"ss_rms_dob_error_{ch}"] = rms(r + 2, True)
    out["max_abs_tau_r"] = float(col[M_TAU_R])
    out["max_abs_tau_l"] = float(col[M_TAU_L])
    if traj:
        out["final_pos_error"] = float(np.hypot(col[M_LAST_XE], col[M_LAST_YE]))
        out["rms_pos_error"] = rms(4, False)
        out["ss_rms_pos_error"] = rms(4, True)
        out["final_abs_theta_e"] = float(col[M_FINAL + 4])
        out["max_abs_theta_e"] = float(col[M_THETA_E])
    for side, row in (("r", M_TAU_R), ("l", M_TAU_L)):  # |clip(tau)| peaks at the clipped peak
        out[f"max_abs_tau_{side}_applied"] = float(min(col[row], max(-lo, hi)))
    if demand:
        out["max_abs_tau_r_demand"] = float(col[M_DEM_R])
        out["max_abs_tau_l_demand"] = float(col[M_DEM_L])
    out["saturated_fraction"] = float(col[M_SATURATED] / n)
    return out


def results(mt: np.ndarray, n: int, ss: int, traj: bool, demand: bool, lo, hi) -> list[dict]:
    """:func:`result` of every run (the columns of ``mt``; ``lo, hi`` arrays of the runs'
    limits) at once, on arrays: the same operations on the same floats, so the same values
    (Python floats), without the non-finite ones (:func:`wmr.trace.result.finite_metrics`)."""
    n_ss = n - ss
    lo = np.asarray(lo, dtype=float)
    hi = np.asarray(hi, dtype=float)

    def rms(row: int, steady: bool) -> np.ndarray:
        total = mt[M_STEADY + row] if steady else mt[M_BEFORE + row] + mt[M_STEADY + row]
        return np.sqrt(total / (n_ss if steady else n))

    out = {}
    for ch, r, f in (("v", 0, M_FINAL), ("w", 1, M_FINAL + 1)):
        out[f"rms_de_{ch}"] = rms(r, False)
        out[f"ss_rms_de_{ch}"] = rms(r, True)
        out[f"final_abs_de_{ch}"] = mt[f]
        out[f"final_abs_e_{ch}"] = mt[f + 2]
        out[f"rms_dob_error_{ch}"] = rms(r + 2, False)
        out[f"ss_rms_dob_error_{ch}"] = rms(r + 2, True)
    out["max_abs_tau_r"] = mt[M_TAU_R]
    out["max_abs_tau_l"] = mt[M_TAU_L]
    if traj:
        out["final_pos_error"] = np.hypot(mt[M_LAST_XE], mt[M_LAST_YE])
        out["rms_pos_error"] = rms(4, False)
        out["ss_rms_pos_error"] = rms(4, True)
        out["final_abs_theta_e"] = mt[M_FINAL + 4]
        out["max_abs_theta_e"] = mt[M_THETA_E]
    cap = np.where(hi > -lo, hi, -lo)  # max(-lo, hi), as result() takes it
    for side, row in (("r", M_TAU_R), ("l", M_TAU_L)):  # min(peak, cap), NaN kept
        out[f"max_abs_tau_{side}_applied"] = np.where(cap < mt[row], cap, mt[row])
    if demand:
        out["max_abs_tau_r_demand"] = mt[M_DEM_R]
        out["max_abs_tau_l_demand"] = mt[M_DEM_L]
    out["saturated_fraction"] = mt[M_SATURATED] / n
    keys = list(out)
    table = np.array([out[k] for k in keys], dtype=float)  # keys x runs
    finite = np.isfinite(table).all(axis=0)
    rows = table.T.tolist()
    return [
        dict(zip(keys, row, strict=True))
        if ok
        else {k: v for k, v in zip(keys, row, strict=True) if np.isfinite(v)}
        for row, ok in zip(rows, finite.tolist(), strict=True)
    ]

"""Scalar metrics of a :class:`~wmr.trace.Trace` (``metrics.json``).

Definitions (also in README "Reproducing the paper"):

* ``rms_*``: root mean square over the whole recorded run, transient included. ``de_*`` are
  the velocity errors the controller saw (with measurement noise when ``[noise]`` is set).
* ``ss_rms_*``: the same over the final 20 % of the run (steady state).
* ``final_abs_*``: the largest absolute value over the final 5 % of the run: the envelope of
  the residual error, robust to where a ripple happens to be at the last sample.
* ``rms_dob_error_*``: RMS of ``delta - delta_hat``, the observer's estimation error (runs
  of a controller that estimates delta: the paper's). Every metric is computed from the
  signals a run has, and left out where they are missing (a plug-in controller in trajectory
  mode has no velocity command: its runs are scored on the pose and the torques).
* ``max_abs_tau_*`` is the torque commanded (what the controller sent), ``max_abs_tau_*_applied``
  what the motors applied (both plants share the actuator: the command clipped to the torque
  limit, or to a DC motor's speed-dependent range), ``max_abs_tau_*_demand`` eq. 22's torque
  before the saturation-aware controller's own limit (its runs only). ``saturated_fraction``:
  the share of samples where a motor delivered less than eq. 22 demanded (the demand, where
  recorded, else the command, against the applied torque).
* MuJoCo runs add ``rms_slip_*``.
"""

from __future__ import annotations

import math

import numpy as np

from wmr.trace import Trace


def _start(n: int, fraction: float) -> int:
    # the last ceil(fraction n) samples, at least one; never before the first
    return max(0, n - max(1, math.ceil(fraction * n)))


def windows(n: int) -> tuple[int, int]:
    """Start indices of the steady-state window (the final 20 %) and the final window (5 %)
    of a trace of ``n`` samples: each the last ``ceil(fraction n)`` samples, at least one."""
    return _start(n, 0.20), _start(n, 0.05)


def _rms(a: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.square(a))))


def compute(trace: Trace) -> dict[str, float]:
    """All metrics of ``trace`` as plain floats."""
    ss0, fin0 = windows(len(trace))
    ss, fin = slice(ss0, None), slice(fin0, None)
    out: dict[str, float] = {}
    for ch in ("v", "w"):
        # a run of any controller in velocity mode has de, e (wmr.loop derives them); the
        # observer's error exists where a controller estimates delta (the paper's)
        if f"de_{ch}" in trace:
            de = trace[f"de_{ch}"]
            out[f"rms_de_{ch}"] = _rms(de)
            out[f"ss_rms_de_{ch}"] = _rms(de[ss])
            out[f"final_abs_de_{ch}"] = float(np.max(np.abs(de[fin])))
        if f"e_{ch}" in trace:
            out[f"final_abs_e_{ch}"] = float(np.max(np.abs(trace[f"e_{ch}"][fin])))
        if f"delta_{ch}" in trace and f"delta_hat_{ch}" in trace:
            err = trace[f"delta_{ch}"] - trace[f"delta_hat_{ch}"]
            out[f"rms_dob_error_{ch}"] = _rms(err)
            out[f"ss_rms_dob_error_{ch}"] = _rms(err[ss])
    for side in ("r", "l"):
        out[f"max_abs_tau_{side}"] = float(np.max(np.abs(trace[f"tau_{side}"])))
    if "x_e" in trace:
        pos = np.hypot(trace["x_e"], trace["y_e"])
        out["final_pos_error"] = float(pos[-1])  # the last sample: position error settles
        out["rms_pos_error"] = _rms(pos)
        out["ss_rms_pos_error"] = _rms(pos[ss])
        out["final_abs_theta_e"] = float(np.max(np.abs(trace["theta_e"][fin])))
        out["max_abs_theta_e"] = float(np.max(np.abs(trace["theta_e"])))
    if "tau_r_applied" in trace:  # what the motors applied (both plants)
        for side in ("r", "l"):
            out[f"max_abs_tau_{side}_applied"] = float(np.max(np.abs(trace[f"tau_{side}_applied"])))
        demand = {}
        for side in ("r", "l"):
            key = f"tau_{side}_demand"
            demand[side] = trace[key] if key in trace else trace[f"tau_{side}"]
            if key in trace:
                out[f"max_abs_{key}"] = float(np.max(np.abs(trace[key])))
        clipped = (demand["r"] != trace["tau_r_applied"]) | (demand["l"] != trace["tau_l_applied"])
        out["saturated_fraction"] = float(np.mean(clipped))
    for name in ("slip_v", "slip_w"):
        if name in trace:
            out[f"rms_{name}"] = _rms(trace[name])
    return out

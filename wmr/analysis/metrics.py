"""Scalar metrics of a :class:`~wmr.trace.Trace` (``metrics.json``).

Definitions (also in docs/paper.md "Reproducing the paper"):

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

Beside these numbers, metrics.json holds two records of whether the controller could work
(:func:`checks`): ``predicted``, the sampled loop's stability from its gains before the run
(:mod:`wmr.analysis.stability`, kept in the trace's metadata), and ``command_saturation``
(:func:`command_saturation`): how far past the actuator's limit the controller asked for
torque. A command is *flagged* when on more than :data:`FLAG_FRACTION` of the samples some
wheel's exceeds :data:`FLAG_RATIO` times the limit.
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


#: A command is "orders of magnitude" past the limit at ``FLAG_RATIO`` times it, and flagged when
#: that holds on more than ``FLAG_FRACTION`` of the samples ("for most of the run", literally).
#: Measured on the ideal plant with the robot's 1.5 N m motors: a loop that works asks for a few
#: times the limit at most, and briefly (every preset: <= 1.54x, the paper's with these motors
#: included; the saturation study's aware variants from rest: up to 9.6x at 2.5 m/s, on no
#: sample beyond 10x), while a loop that cannot work asks for far more nearly all the time:
#: kp = 1e9 ~1e9x on 99.95 % of the samples, and eq. 22 winding up under saturation (the
#: study's anti_windup = "none" at v_r >= 1 m/s) ~3e4x on 97-99.8 %. The fraction separates the
#: two by a wide gap (0 against > 0.96); the ratio keeps a short or mild overload unflagged.
FLAG_RATIO = 10.0
FLAG_FRACTION = 0.5


def command_saturation(trace: Trace) -> dict | None:
    """How far the controller's torque went past the actuator's limit, from the trace's
    torques and the limit at rest its metadata records (``torque_limit``, [[lo, hi]] per wheel
    [N m]; for a DC motor its stall torque). None when there is no limit (an unlimited torque
    source: nothing to exceed).

    Compared is what the controller asked for: eq. 22's ``tau_*_demand`` where the
    saturation-aware controller records it (its command is already fitted into the range),
    else the command ``tau_r``, ``tau_l``. Per sample and wheel, ``ratio = tau / hi`` for
    ``tau > 0`` and ``tau / lo`` for ``tau < 0``. Returns ``limit`` (``hi`` [N m]),
    ``compared`` (``"demand"`` or ``"command"``), ``fraction_over_10x`` (the larger of the two
    wheels' share of samples with ``ratio > FLAG_RATIO``; with ``record_every > 1`` a uniform
    subsample of the steps), ``max_ratio`` and ``flagged`` (``fraction_over_10x >
    FLAG_FRACTION``)."""
    limits = trace.meta.get("torque_limit")
    if not limits or len(trace) == 0:
        return None
    demand = "tau_r_demand" in trace and "tau_l_demand" in trace
    if not demand and not ("tau_r" in trace and "tau_l" in trace):
        return None  # a partial trace whose torques were not finite: dropped from it
    fraction = max_ratio = 0.0
    for (lo, hi), side in zip(limits, ("r", "l"), strict=True):
        tau = trace[f"tau_{side}_demand" if demand else f"tau_{side}"]
        ratio = np.where(tau > 0.0, tau / hi, tau / lo)  # lo < 0 < hi: both ratios >= 0
        fraction = max(fraction, float(np.mean(ratio > FLAG_RATIO)))
        max_ratio = max(max_ratio, float(np.max(ratio)))
    return {
        "limit": float(limits[0][1]),
        "compared": "demand" if demand else "command",
        "fraction_over_10x": fraction,
        "max_ratio": max_ratio,
        "flagged": fraction > FLAG_FRACTION,
    }


def checks(trace: Trace) -> dict:
    """metrics.json's records of whether the controller could work: ``predicted`` (the
    metadata's, :mod:`wmr.analysis.stability`; absent for a controller or observer that cannot be
    analysed) and ``command_saturation`` (absent without a torque limit)."""
    out = {}
    if "predicted" in trace.meta:
        out["predicted"] = trace.meta["predicted"]
    sat = command_saturation(trace)
    if sat is not None:
        out["command_saturation"] = sat
    return out

"""The scores of one run of the suite, from its trace (docs/evaluate.md "Scores").

Over the N recorded samples ``k`` of the run (the whole run, transient included), with the
pose error of eq. 32 ``(x_e, y_e, theta_e)`` [m, m, rad], the position error
``p_k = hypot(x_e, y_e)`` [m] and the applied wheel torques ``tau_r, tau_l`` [N m]:

* ``rms_pos_error = sqrt(mean(p^2))``, ``max_pos_error = max(p)`` [m];
* ``rms_heading_error = sqrt(mean(theta_e^2))``, ``max_heading_error = max|theta_e|`` [rad];
* ``final_pos_error = p_{N-1}`` [m] (:func:`wmr.analysis.metrics.compute`'s);
* ``effort = sum_k (tau_r^2 + tau_l^2) dt_rec`` [N^2 m^2 s], the integral of the squared
  torques by the rectangle rule (``dt_rec`` = record_every x control_dt; the torque is held
  over each step, so this is exact on the recorded samples), and ``mean_abs_tau =
  mean(|tau_r| + |tau_l|) / 2`` [N m];
* ``at_limit_fraction``: the share of samples where a motor delivered less than the
  controller asked (:func:`wmr.analysis.metrics.compute`'s ``saturated_fraction``: the demand, or
  the command, against the applied torque): the time at the torque limit.

A run *fails* when it diverged (its cause, e.g. ``tipped over (tilt 61.2 deg > 60 deg)``),
when a plug-in failed, or when the robot left the arena (``|x| > floor_size[0]`` or
``|y| > floor_size[1]`` [m] at some sample, as :mod:`wmr.envs` ends an episode): ``status``
says which and ``failure`` names the cause. A failed run's scores are those of the part that
ran (its finite partial trace) and ``failed_at`` [s] when it failed; it ranks below every
run that completed.
"""

from __future__ import annotations

import math

import numpy as np

from wmr.analysis import metrics
from wmr.trace import Trace

#: The scores, in the table's order.
SCORES = (
    "rms_pos_error",
    "max_pos_error",
    "rms_heading_error",
    "max_heading_error",
    "final_pos_error",
    "effort",
    "mean_abs_tau",
    "at_limit_fraction",
)
#: Row statuses: completed, or the three ways of failing.
STATUSES = ("completed", "diverged", "left-arena", "failed")


def left_arena(trace: Trace, floor_size: tuple[float, float]) -> float | None:
    """The first time [s] the robot's point P is off the floor (``|x| > floor_size[0]`` or
    ``|y| > floor_size[1]`` [m]), or None."""
    out = (np.abs(trace["x"]) > floor_size[0]) | (np.abs(trace["y"]) > floor_size[1])
    if not out.any():
        return None
    return float(trace["t"][int(np.argmax(out))])


def scores(trace: Trace, record_dt: float) -> dict[str, float]:
    """The scores of ``trace`` (module docstring); ``record_dt``: its sample period [s]."""
    with np.errstate(all="ignore"):
        m = metrics.compute(trace)
        p = np.hypot(trace["x_e"], trace["y_e"])
        th = trace["theta_e"]
        tr, tl = trace["tau_r_applied"], trace["tau_l_applied"]
        out = {
            "rms_pos_error": m["rms_pos_error"],
            "max_pos_error": float(np.max(p)),
            "rms_heading_error": float(np.sqrt(np.mean(np.square(th)))),
            "max_heading_error": m["max_abs_theta_e"],
            "final_pos_error": m["final_pos_error"],
            "effort": float(np.sum(np.square(tr) + np.square(tl)) * record_dt),
            "mean_abs_tau": float(np.mean(np.abs(tr) + np.abs(tl)) / 2.0),
            "at_limit_fraction": m["saturated_fraction"],
        }
    return {k: float(v) for k, v in out.items()}


def row(status: str, error: str | None, trace: Trace | None, sc) -> dict:
    """The scores and failure columns of one run: its batch ``status`` and ``error`` line
    (:class:`wmr.batch.BatchResult`), its (partial) trace and its scenario ``sc``."""
    out: dict = {k: math.nan for k in SCORES}
    out.update(status=status, failure="", failed_at=math.nan)
    if status != "completed":
        out["failure"] = error or status
    if trace is None or len(trace) == 0:
        return out
    out.update(scores(trace, sc.control_dt * sc.record_every))
    if status == "diverged":
        out["failed_at"] = float(trace["t"][-1])
    elif status == "completed":
        t = left_arena(trace, sc.arena.floor_size)
        if t is not None:
            out.update(status="left-arena", failure=f"left the arena at t = {t:.6g} s", failed_at=t)
    return out

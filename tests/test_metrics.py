"""wmr.analysis.metrics: each metric against its definition (the module docstring) on synthetic
traces whose values are known in closed form: the windows' exact lengths (ceil, at least one
sample), which signals each metric needs, and what it is left out without."""

from __future__ import annotations

import math

import numpy as np
import pytest

from wmr.analysis import metrics
from wmr.trace import Trace


def _trace(n: int, **signals) -> Trace:
    base = {"t": np.arange(n) * 1e-3, "tau_r": np.zeros(n), "tau_l": np.zeros(n)}
    base.update({k: np.asarray(v, dtype=float) for k, v in signals.items()})
    return Trace(base)


def _rms(values) -> float:
    return math.sqrt(sum(v * v for v in values) / len(values))


@pytest.mark.parametrize(
    "n, ss, fin",
    [(1, 0, 0), (2, 1, 1), (3, 2, 2), (20, 16, 19), (21, 16, 19), (100, 80, 95), (101, 80, 95)],
)
def test_windows_are_the_last_ceil_of_20_and_5_percent_at_least_one(n, ss, fin):
    # 101 samples: ceil(20.2) = 21 and ceil(5.05) = 6 (a rounded-down window would be 20 and 5)
    assert metrics.windows(n) == (ss, fin)


@pytest.mark.parametrize("n", [1, 3, 100, 101])
def test_velocity_error_metrics_over_the_whole_run_and_the_two_windows(n):
    # a descending ramp n-1, ..., 0: the largest value of each window is its first sample, so
    # a window one sample too long or too short changes final_abs_*; the omega channel is the
    # negated, halved ramp (one channel must not be read for the other)
    ramp = np.arange(n)[::-1].astype(float)
    got = metrics.compute(_trace(n, de_v=ramp, de_w=-0.5 * ramp, e_v=2.0 * ramp, e_w=ramp))
    ss, fin = metrics.windows(n)
    for ch, scale in (("v", 1.0), ("w", 0.5)):
        vals = [scale * v for v in ramp]
        # 1e-13: numpy's pairwise sqrt(mean(square)) and this Python sum round apart by at most
        # ~ n eps (n <= 101 adds of exact integer squares, then a sqrt): 2e-14
        assert got[f"rms_de_{ch}"] == pytest.approx(_rms(vals), rel=1e-13)
        assert got[f"ss_rms_de_{ch}"] == pytest.approx(_rms(vals[ss:]), rel=1e-13)
        assert got[f"final_abs_de_{ch}"] == scale * (n - 1 - fin)  # |.| of the window's first
    assert got["final_abs_e_v"] == 2.0 * (n - 1 - fin)
    assert got["final_abs_e_w"] == n - 1 - fin
    assert "rms_dob_error_v" not in got and "final_pos_error" not in got


def test_the_observer_error_needs_both_delta_and_its_estimate():
    n = 100
    delta = np.full(n, 3.0)
    hat = np.concatenate([np.zeros(80), np.full(20, 2.0)])  # converges in the last 20 %
    got = metrics.compute(_trace(n, delta_v=delta, delta_hat_v=hat, delta_hat_w=hat))
    # err = 3 on 80 samples, 1 on the last 20: rms sqrt((80 9 + 20) / 100), steady state 1
    # 1e-15: the mean 7.4 of exact squares is one rounded division, then one sqrt
    assert got["rms_dob_error_v"] == pytest.approx(math.sqrt(7.4), rel=1e-15)
    assert got["ss_rms_dob_error_v"] == 1.0
    # omega has an estimate but no delta (a run without the true disturbance): left out
    assert "rms_dob_error_w" not in got and "ss_rms_dob_error_w" not in got
    only_delta = metrics.compute(_trace(n, delta_w=delta))
    assert not any(k.startswith("rms_dob_error") for k in only_delta)


def test_torque_metrics_commanded_applied_demanded_and_the_saturated_share():
    n = 10
    tau_r = np.array([0.5, -2.0, 1.0, 0.0, 0.3, 0.2, 0.1, 0.0, 0.0, 0.0])
    tau_l = np.array([0.0, 0.4, -3.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.2])
    applied_r = np.clip(tau_r, -1.5, 1.5)  # clips sample 1 on the right
    applied_l = np.clip(tau_l, -1.5, 1.5)  # clips sample 2 on the left
    tr = _trace(n, tau_r_applied=applied_r, tau_l_applied=applied_l)
    tr.signals["tau_r"], tr.signals["tau_l"] = tau_r, tau_l
    got = metrics.compute(tr)
    assert (got["max_abs_tau_r"], got["max_abs_tau_l"]) == (2.0, 3.0)
    assert (got["max_abs_tau_r_applied"], got["max_abs_tau_l_applied"]) == (1.5, 1.5)
    assert got["saturated_fraction"] == 0.2  # 2 of 10 samples, one per wheel
    assert "max_abs_tau_r_demand" not in got
    # with a recorded demand (the saturation-aware controller), the demand against the applied
    demand_r = tau_r.copy()
    demand_r[5] = 4.0  # the right wheel's demand differs from the applied at one more sample
    tr.signals["tau_r_demand"] = demand_r
    got = metrics.compute(tr)
    assert got["max_abs_tau_r_demand"] == 4.0 and "max_abs_tau_l_demand" not in got
    assert got["saturated_fraction"] == 0.3
    # without applied torques (a trace of another source), none of the applied metrics
    bare = metrics.compute(_trace(n))
    assert "saturated_fraction" not in bare and "max_abs_tau_r_applied" not in bare


def test_pose_metrics_of_a_trajectory_run():
    n = 20
    x_e = np.linspace(3.0, 0.0, n)
    y_e = np.linspace(4.0, 0.0, n)  # |pos| = 5 (1 - k / 19): a 3-4-5 triangle shrinking
    theta_e = np.linspace(-1.0, 0.0, n)
    got = metrics.compute(_trace(n, x_e=x_e, y_e=y_e, theta_e=theta_e))
    pos = np.hypot(x_e, y_e)
    ss, fin = metrics.windows(n)  # 16 and 19
    assert got["final_pos_error"] == pos[-1] == 0.0
    # 1e-14: as above, numpy's pairwise sum against Python's of 20 (or 4) rounded squares
    assert got["rms_pos_error"] == pytest.approx(_rms(list(pos)), rel=1e-14)
    assert got["ss_rms_pos_error"] == pytest.approx(_rms(list(pos[ss:])), rel=1e-14)
    assert got["final_abs_theta_e"] == abs(theta_e[fin]) and got["max_abs_theta_e"] == 1.0


def test_slip_metrics_of_mujoco_runs_only():
    n = 4
    got = metrics.compute(_trace(n, slip_v=[3.0, -3.0, 3.0, -3.0], slip_w=[0.0, 0.0, 0.0, 2.0]))
    assert (got["rms_slip_v"], got["rms_slip_w"]) == (3.0, 1.0)
    assert "rms_slip_v" not in metrics.compute(_trace(n))

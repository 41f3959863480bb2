"""The controller protocol changed nothing: every golden case (each preset and study scenario
on both plants, and variants through the loop's other paths) gives the signals of the loop it
replaced (tests/golden/, written from the code at 585625d; see tests/golden_cases.py).

Before the shared actuator (issue 9) the ideal plant had no torque limit and the MuJoCo plant
clipped at robot.xml's 1.5 N m. Run with exactly those actuators, the new loop must reproduce
every golden trace. With the scenarios' own actuators, every case whose limit never binds must
give the same trace as with the old actuators, bit for bit: both runs are made here, by one
build on one machine, where bit-identity holds by construction.

Across machines the golden traces are compared with a tolerance, not bit for bit: another CPU's
kernels (``scipy.linalg.expm`` in the ESO's discretization, vectorized libm, MuJoCo's own) may
round the last bits differently, and a closed loop carries such differences on. The tolerance
(``RTOL``) is relative to each signal's scale and was set from the measured response of every
case to a one-ulp change of the observer's gains and matrices (the size of a different
rounding), with three orders of magnitude of margin.
"""

from __future__ import annotations

from dataclasses import replace
from functools import cache

import numpy as np
import pytest
from golden_cases import (
    ARRAYS,
    DIVERGES_NOW,
    OLD_ACTUATOR,
    STRIDE,
    as_before,
    cases,
    kept,
    key,
    old_signals,
    run_case,
)

from wmr.errors import DivergedError

CASES = cases()
# A signal's scale: its largest magnitude in the golden trace, and never less than one SI unit of
# its quantity (1 m, 1 rad, 1 m/s, 1 N m, ...): a signal that is physically zero (omega on a
# straight line, y of a straight run: 1e-19) holds only round-off, whose relative change is
# meaningless.
UNIT_FLOOR = 1.0
# Measured on this code (AMD EPYC, 2026-12-22): a one-ulp change of the observer's gains and of
# the ESO's matrix exponential moves every case's signals by at most 8e-11 of their scale,
# except where the robot slides down the ramp on MuJoCo (the wheels spin free on the slope
# from t = 3.7 s and amplify any difference): 1.9e-6 (paper-ramp) and 2.3e-6 (tuned-ramp).
# The tolerance is 1,000 times the worst response (10^3 such roundings added up, or a last-bit
# difference amplified 10^3 times more than the one measured) on the rest and 50 times it on the
# slides; a change of the loop itself moves the signals by 1e-6 of their scale or more
# (test_the_tolerance_catches_a_change_of_ten_ppm).
RTOL = 1e-7
RTOL_CHAOTIC = {"paper-ramp/mujoco": 1e-4, "tuned-ramp/mujoco": 1e-4}


@cache
def _golden() -> dict[str, np.ndarray]:
    with np.load(ARRAYS) as z:
        return {name: z[name] for name in z.files}


@cache
def _old_run(case: str):
    """The case run with the actuators and eq. 22 of the code that wrote the golden traces
    (cached: two tests compare against it)."""
    sc, plant = CASES[case]
    return run_case(as_before(sc, plant), plant)


def _deviations(case: str, trace) -> dict[str, float]:
    """Each signal's largest deviation from the golden trace, relative to its scale."""
    gold = _golden()
    out = {}
    for k in old_signals(trace):
        ref = gold[key(case, k)]
        got = kept(np.asarray(trace[k], dtype=np.float64))
        assert got.shape == ref.shape, (k, got.shape, ref.shape)
        scale = max(float(np.max(np.abs(ref))), UNIT_FLOOR)
        out[k] = float(np.max(np.abs(got - ref))) / scale
    return out


def _mismatches(case: str, trace) -> dict[str, float]:
    rtol = RTOL_CHAOTIC.get(case, RTOL)
    return {k: d for k, d in _deviations(case, trace).items() if not d <= rtol}


@pytest.mark.parametrize("case", sorted(CASES))
def test_old_actuators_reproduce_the_old_loop(case):
    sc, plant = CASES[case]
    sc = as_before(sc, plant)
    if case in DIVERGES_NOW:
        t_min, cause = DIVERGES_NOW[case]
        with pytest.raises(DivergedError, match=cause) as info:
            run_case(sc, plant)
        assert info.value.time > t_min
        return
    trace = _old_run(case)
    assert _mismatches(case, trace) == {}
    # no run ever jumps (MuJoCo's autoreset would put the robot back at the origin): P moves
    # at most 20 m/s x the sample period (the fastest case, the paper's ramp, slides at < 9 m/s)
    step = np.hypot(np.diff(trace["x"]), np.diff(trace["y"]))
    assert np.max(step) <= 20.0 * sc.control_dt * sc.record_every


@pytest.mark.parametrize("case", sorted(CASES))
def test_a_limit_that_never_binds_changes_nothing(case):
    """With the scenario's own torque source (presets: unlimited for the paper's, 1.5 N m for
    the tuned and study ones) and eq. 22 as the paper writes it: bit for bit the run with the
    old actuators wherever the applied torque equals the commanded one and the old limit would
    not have clipped either (both runs made here: one build, one machine). (The
    saturation-aware controller against eq. 22 while nothing clips: tests/
    test_saturation.py.)"""
    sc, plant = CASES[case]
    if sc.actuator.kind != "torque":
        pytest.skip(f"a {sc.actuator.kind!r} actuator is not a torque source: other dynamics")
    sc = replace(sc, controller=replace(sc.controller, anti_windup="none"))
    try:
        trace = run_case(sc, plant)
    except DivergedError:
        pytest.skip("diverges with its own actuator (tested in test_actuators)")
    binds = not (
        np.array_equal(trace["tau_r"], trace["tau_r_applied"])
        and np.array_equal(trace["tau_l"], trace["tau_l_applied"])
    )
    # ... and where the old limit would not have clipped these commands either
    old_binds = (
        max(np.max(np.abs(trace["tau_r"])), np.max(np.abs(trace["tau_l"])))
        > OLD_ACTUATOR[plant].torque_limit
    )
    if (binds or old_binds) and sc.actuator != OLD_ACTUATOR[plant]:
        # a new limit that binds, or an old one that did: different on purpose (the old
        # semantics: test_old_actuators_reproduce_the_old_loop_bit_for_bit)
        pytest.skip("the actuator changed on purpose, and a limit binds")
    old = _old_run(case)
    assert [k for k in old_signals(old) if not np.array_equal(trace[k], old[k])] == []


def test_the_arrays_hold_every_case_and_signal():
    """traces.npz has exactly the completing cases' old signals, at the stated stride."""
    names = set(_golden())
    expected = {
        key(case, k)
        for case, tr in ((c, _old_run(c)) for c in CASES if c not in DIVERGES_NOW)
        for k in old_signals(tr)
    }
    assert names == expected
    sc, _ = CASES["paper-velocity/ideal"]
    n = round(sc.duration / sc.control_dt) + 1  # samples of a full 6 s trace at 1 kHz
    assert _golden()[key("paper-velocity/ideal", "t")].shape == (len(range(0, n, STRIDE)) + 1,)


@pytest.mark.parametrize(
    "case, change",
    [
        # the observer's bandwidth, ten parts per million: the estimate and every torque move
        (
            "tuned-circle/ideal",
            lambda sc: replace(
                sc,
                observer=replace(
                    sc.observer, gamma=tuple(g * (1 + 1e-5) for g in sc.observer.gamma)
                ),
            ),
        ),
        # the tracking law's gains, on the contact plant
        (
            "tuned-circle/mujoco",
            lambda sc: replace(
                sc,
                tracking=replace(sc.tracking, rho=tuple(r * (1 + 1e-5) for r in sc.tracking.rho)),
            ),
        ),
    ],
)
def test_the_tolerance_catches_a_change_of_ten_ppm(case, change):
    """The comparison can fail: a 10-ppm change of one gain moves some signal past 10 RTOL."""
    sc, plant = CASES[case]
    trace = run_case(change(as_before(sc, plant)), plant)
    assert max(_deviations(case, trace).values()) > 10 * RTOL


def test_the_cases_cover_every_loop_path():
    """The golden cases take every path through the loop: both plants, both modes, every
    observer, both laws, noise, record_every > 1, payload events, encoder velocities."""
    scs = [sc for sc, _ in CASES.values()]
    assert {p for _, p in CASES.values()} == {"ideal", "mujoco"}
    assert {sc.mode for sc in scs} == {"velocity", "trajectory"}
    assert {sc.observer.kind for sc in scs} == {"dob", "none", "tde", "eso"}
    assert {sc.tracking.law for sc in scs if sc.mode == "trajectory"} == {"paper", "kanayama"}
    assert any(sc.noise.active for sc in scs) and any(sc.record_every > 1 for sc in scs)
    assert any(sc.events for sc in scs)
    assert {sc.mujoco.velocity_source for sc in scs} == {"body", "encoders"}

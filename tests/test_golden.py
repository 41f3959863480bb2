"""The controller protocol changed nothing: every golden case (each preset and study scenario
on both plants, and variants through the loop's other paths) gives bit-identical signals to
the loop it replaced (tests/golden/traces.json, written by the code at 585625d).

Before the shared actuator (issue 9) the ideal plant had no torque limit and the MuJoCo plant
clipped at robot.xml's 1.5 N m. Run with exactly those actuators, the new loop must reproduce
every hash. With the scenarios' own actuators, every case whose limit never binds must too.
"""

from __future__ import annotations

import json
import math
from dataclasses import replace

import numpy as np
import pytest
from golden_cases import GOLDEN, cases, old_signals, run_case, signal_hash

from wmr.actuators import ActuatorSpec
from wmr.errors import DivergedError

GOLD = json.loads(GOLDEN.read_text())
CASES = cases()
# The actuator each plant had before the shared actuator existed.
OLD_ACTUATOR = {
    "ideal": ActuatorSpec(torque_limit=math.inf),
    "mujoco": ActuatorSpec(torque_limit=1.5),
}
# The wheels spinning at ~6,000 rad/s launch the robot at the end of the patch; it tips over
# at t = 3.877 s. The old loop ran on through the flip; the new one stops there (diverged).
# Its first 3.8 s are the golden case "study-low-friction-3.8s/mujoco".
DIVERGES_NOW = {"study-low-friction/mujoco": (3.8, "tipped over")}


def _as_before(sc, plant: str):
    """``sc`` with what the code before the change had: each plant's old actuator, and eq. 22
    as the paper writes it (the presets may since run the saturation-aware controller)."""
    return replace(
        sc, actuator=OLD_ACTUATOR[plant], controller=replace(sc.controller, anti_windup="none")
    )


def _mismatches(case: str, trace) -> list[str]:
    gold = GOLD[case]
    assert set(old_signals(trace)) == set(gold)
    return [k for k, h in gold.items() if signal_hash(trace[k]) != h]


@pytest.mark.parametrize("case", sorted(CASES))
def test_old_actuators_reproduce_the_old_loop_bit_for_bit(case):
    sc, plant = CASES[case]
    sc = _as_before(sc, plant)
    if case in DIVERGES_NOW:
        t_min, cause = DIVERGES_NOW[case]
        with pytest.raises(DivergedError, match=cause) as info:
            run_case(sc, plant)
        assert info.value.time > t_min
        return
    trace = run_case(sc, plant)
    assert _mismatches(case, trace) == []
    # no run ever jumps (MuJoCo's autoreset would put the robot back at the origin): P moves
    # at most 20 m/s x the sample period (the fastest case, the paper's ramp, slides at < 9 m/s)
    step = np.hypot(np.diff(trace["x"]), np.diff(trace["y"]))
    assert np.max(step) <= 20.0 * sc.control_dt * sc.record_every


@pytest.mark.parametrize("case", sorted(CASES))
def test_a_limit_that_never_binds_changes_nothing(case):
    """With the scenario's own torque source (presets: unlimited for the paper's, 1.5 N m for
    the tuned and study ones) and eq. 22 as the paper writes it: identical wherever the
    applied torque equals the commanded one and the old limit would not have clipped either.
    (The saturation-aware controller against eq. 22 while nothing clips: tests/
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
    assert _mismatches(case, trace) == []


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

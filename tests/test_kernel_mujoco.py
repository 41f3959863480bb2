"""The compiled loop on MuJoCo (wmr.kernel.mujoco_loop, wmr.kernel.mujoco_plant: each run's
MjData stepped through MuJoCo's own C functions from the kernel) is the Python loop on
MujocoPlant bit for bit: the same C calls in the same order, the same controller arithmetic.
Every signal, a rerun, a divergence (the same step, line and partial trace), batched equal to
single at any thread count, and the exact yaw unwrapping it uses in place of
``math.remainder``."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from wmr import batch, loop
from wmr.control.paper_controller import make_controller
from wmr.errors import DivergedError
from wmr.kernel import mujoco_plant as KMP
from wmr.kernel.mujoco_runs import MujocoRuns
from wmr.plants import make_plant
from wmr.scenario import MeasurementNoise, PayloadEvent, presets
from wmr.scenario import disturbances as D
from wmr.scenario.params import ControllerParams
from wmr.scenario.types import MujocoOptions

VEL = presets.get("paper-velocity").with_duration(0.6)
CIRCLE = presets.get("tuned-circle").with_duration(0.6)


def _python(sc):
    """The Python loop's run of ``sc`` on MuJoCo (compiled=False), or its DivergedError."""
    try:
        return loop.run(sc, "mujoco", progress=False, compiled=False)
    except DivergedError as exc:
        return exc


def _cases():
    yield "paper-velocity", VEL
    yield "circle-kanayama", replace(CIRCLE, tracking=replace(CIRCLE.tracking, law="kanayama"))
    yield (
        "aware-encoders-substeps",
        replace(
            CIRCLE,
            controller=ControllerParams(anti_windup="conditional", allocation="per-wheel"),
            mujoco=MujocoOptions(velocity_source="encoders", timestep=0.0005),
        ),
    )
    yield (
        "noise-events-every-3",
        replace(
            VEL,
            noise=MeasurementNoise(v=0.01, omega=0.02, seed=4),
            record_every=3,
            events=(PayloadEvent(time=0.2, mass=2.0), PayloadEvent(time=0.2, mass=-1.0)),
        ),
    )
    yield (
        "eso-mixed-disturbance",
        replace(
            VEL,
            observer=replace(VEL.observer, kind="eso"),
            disturbances=(*VEL.disturbances, D.Step("v", 0.7, time=0.1), D.Ramp("omega", 0.3)),
        ),
    )
    yield "undisturbed", replace(CIRCLE, disturbances=())


@pytest.mark.parametrize("sc", [sc for _, sc in _cases()], ids=[n for n, _ in _cases()])
def test_the_compiled_mujoco_run_is_the_python_loop_bit_for_bit(sc):
    plant = make_plant("mujoco", sc)
    assert loop._compiled(sc, plant, make_controller(sc, sc.nominal.of(plant.robot)))
    want = _python(sc)
    assert not isinstance(want, DivergedError)
    for _ in range(2):  # and a rerun
        got = loop.run(sc, "mujoco", progress=False)
        assert got.names == want.names
        assert [k for k in want.names if not np.array_equal(got[k], want[k])] == []
        assert got.meta == want.meta


def _divergences():
    # a push of 1e5 N: the speed envelope, after the step that crossed it
    yield "envelope", replace(VEL, disturbances=(D.Step("v", -1e5, time=0.05),)), "envelope"
    # an unlimited motor and a gain of 1e12 on the start's 2 m/s error: an input MuJoCo
    # would zero, refused after step 0 is recorded, before it is stepped
    yield (
        "input",
        replace(
            VEL,
            actuator=replace(VEL.actuator, torque_limit=math.inf),
            gains=replace(VEL.gains, kd=(1e12, 1e12)),
        ),
        "beyond MuJoCo's",
    )
    # a gain of 1e307 and a push of 1e4 N: the speed error's torque overflows once the error
    # passes 18 m/s (the clipped motors cannot hold the robot)
    yield (
        "torque",
        replace(
            VEL,
            gains=replace(VEL.gains, kd=(1e307, 3.5)),
            actuator=replace(VEL.actuator, torque_limit=5.0),
            disturbances=(D.Step("v", -1e4, time=0.05),),
        ),
        "non-finite wheel torque",
    )


@pytest.mark.parametrize(
    ("sc", "cause"), [c[1:] for c in _divergences()], ids=[c[0] for c in _divergences()]
)
def test_a_divergence_is_the_python_loop_s_step_line_and_partial_trace(sc, cause):
    want = _python(sc)
    assert isinstance(want, DivergedError)
    with pytest.raises(DivergedError) as got:
        loop.run(sc, "mujoco", progress=False)
    a = got.value
    assert (a.step, a.time, a.cause) == (want.step, want.time, want.cause)
    assert cause in a.cause and a.trace is not None  # each path, with a sample recorded
    assert a.trace.names == want.trace.names
    assert [k for k in want.trace.names if not np.array_equal(a.trace[k], want.trace[k])] == []


def test_a_plant_run_twice_with_payload_events_runs_alike():
    """The compiled loop applies a run's payload events itself: the plant it ran on, reset
    for the next run, has its own mass back (a reused plant once started the next run heavy)."""
    sc = replace(VEL, events=(PayloadEvent(time=0.2, mass=3.0),))
    plant = make_plant("mujoco", sc)
    mass0 = float(plant.model.body_mass[plant._chassis])
    a = loop.run(sc, plant, progress=False)
    b = loop.run(sc, plant, progress=False)
    want = _python(sc)
    assert [k for k in want.names if not np.array_equal(a[k], want[k])] == []
    assert [k for k in want.names if not np.array_equal(b[k], want[k])] == []
    plant.reset((0.0, 0.0, 0.0), 0.0, 0.0)
    assert float(plant.model.body_mass[plant._chassis]) == mass0


def test_runs_sharing_one_model_on_two_threads_are_their_single_runs():
    """Runs of one robot and actuator without events share one model (each its own data),
    stepped on two threads: each is its single run bit for bit."""
    from wmr.batch.robots import mujoco_plants

    runs = [
        replace(
            VEL,
            name=f"s{i}",
            disturbances=(replace(VEL.disturbances[0], phase_deg=30.0 * i), *VEL.disturbances[1:]),
        )
        for i in range(4)
    ]
    plants, _ = mujoco_plants(runs)
    assert len({id(p.model) for p in plants}) == 1
    res = batch.run(runs, "mujoco", keep_traces="all", nthread=2)
    for i, sc in enumerate(runs):
        single = loop.run(sc, "mujoco", progress=False)
        assert [k for k in single.names if not np.array_equal(res.traces[i][k], single[k])] == []


def test_a_mujoco_warning_between_calls_ends_the_run_at_the_call_s_end():
    """The warning counters are read after each call, as the Python loop polls them after
    each chunk: a warning counted during steps 100..249 ends the run at step 250, with the
    plant's line (the counter is set by hand: no scene here makes MuJoCo warn)."""
    import mujoco

    sc = VEL
    plant = make_plant("mujoco", sc)
    runs = MujocoRuns([sc], [plant], [sc.nominal.of(plant.robot)], keep=(0,))
    runs.reset(np.zeros((3, 1)), np.zeros((2, 1)))
    runs.advance(0, 100)
    assert runs.status[0] == -1
    plant.data.warning[int(mujoco.mjtWarning.mjWARN_BADQACC)].number = 1
    runs.advance(100, 250)
    exc, j = runs.error(0)
    assert runs.status[0] == 250 and exc.step == 250 and j == 249 // sc.record_every
    assert "mjWARN_BADQACC" in exc.cause


def _batch_runs():
    """Runs of one structure whose robots differ (a patched mass), with their own payload
    events and disturbance phases, and one whose payload its plant refuses."""
    out = []
    for i in range(4):
        out.append(
            replace(
                VEL,
                name=f"b{i}",
                robot=replace(VEL.robot, target_m_v=9.0 + 0.5 * i),
                disturbances=(
                    replace(VEL.disturbances[0], phase_deg=40.0 * i),
                    *VEL.disturbances[1:],
                ),
                events=(PayloadEvent(time=0.1 * (i + 1), mass=1.0 + i),),
            )
        )
    out.append(replace(VEL, name="refused", events=(PayloadEvent(time=0.1, mass=-1e3),)))
    return out


def test_batched_mujoco_runs_are_their_single_runs_bit_for_bit_at_any_thread_count():
    runs = _batch_runs()
    results = [batch.run(runs, "mujoco", keep_traces="all", nthread=t) for t in (1, 2)]
    for res in results:
        assert res.status[:4] == ["completed"] * 4 and res.status[4] == "failed"
        assert "event.mass" in res.error[4]
    for i in range(4):
        single = loop.run(runs[i], "mujoco", progress=False)
        for res in results:
            tr = res.traces[i]
            assert set(tr.names) == set(single.names)
            assert [k for k in single.names if not np.array_equal(tr[k], single[k])] == []
    assert results[0].metrics[:4] == results[1].metrics[:4]


def test_the_metrics_of_unkept_runs_are_their_traces_metrics():
    """The online metrics (no trace kept) against the kept trace's: the same samples summed
    in another order, so to round-off (rtol 1e-9: sums of a few hundred squares)."""
    runs = _batch_runs()[:3]
    lean = batch.run(runs, "mujoco")
    full = batch.run(runs, "mujoco", keep_traces="all")
    for a, b in zip(lean.metrics, full.metrics, strict=True):
        assert a.keys() == b.keys()
        for k in a:
            assert a[k] == pytest.approx(b[k], rel=1e-9, abs=1e-15), k


@given(st.floats(-2.0 * math.pi, 2.0 * math.pi))
def test_unwrap_is_math_remainder_over_two_pi_exactly(a):
    assert KMP.unwrap(a) == math.remainder(a, 2.0 * math.pi)


@pytest.mark.parametrize("a", [math.pi, -math.pi, 2.0 * math.pi, -2.0 * math.pi, 0.0, -0.0])
def test_unwrap_at_the_ties_and_ends(a):
    got, want = KMP.unwrap(a), math.remainder(a, 2.0 * math.pi)
    assert got == want and math.copysign(1.0, got) == math.copysign(1.0, want)


def test_without_the_library_the_python_loop_runs(monkeypatch):
    """Where MuJoCo's library file is not found beside the bindings, the run is the Python
    loop's (the same trace: nothing else changes)."""
    from wmr.kernel import mujoco_runs

    want = loop.run(VEL, "mujoco", progress=False)
    monkeypatch.setattr(mujoco_runs, "available", lambda: False)
    plant = make_plant("mujoco", VEL)
    assert not loop._compiled(VEL, plant, make_controller(VEL, VEL.nominal.of(plant.robot)))
    got = loop.run(VEL, "mujoco", progress=False)
    assert [k for k in want.names if not np.array_equal(got[k], want[k])] == []


def test_the_loops_across_runs_are_compiled_parallel():
    """A ``prange`` in a function compiled without ``parallel=True`` is a plain ``range``: the
    runs go one after the other on one thread and every result stays the same, so only this
    declaration shows it (the MuJoCo loop once ran so, unseen by the bit-for-bit tests)."""
    from wmr.kernel import loop as KL
    from wmr.kernel import mujoco_loop as KML
    from wmr.kernel import mujoco_plant as KMP
    from wmr.kernel import plant as KP

    for f in (KL._runs, KP.step_all, KML.run, KMP.step_all):
        assert f.targetoptions.get("parallel") is True, f.py_func.__qualname__

"""Many runs at once (issue 10, wmr.batch): each batched run is its single run (wmr.loop.run),
on the ideal plant bit for bit (velocity mode) or to the last bit of NumPy's arctan (trajectory
mode), on MuJoCo bit for bit, for mixes of every number a batch may vary; a diverging run is
recorded as its single run diverges and the others finish; scenarios of different structure
are refused with a one-line ConfigError naming the field."""

from __future__ import annotations

import math
import textwrap
from dataclasses import replace

import numpy as np
import pytest

from wmr import batch, loop
from wmr.analysis import metrics
from wmr.batch.robots import RobotModels, fields_differing
from wmr.errors import ConfigError, DivergedError
from wmr.model import ArenaSpec, Incline, compile_scene
from wmr.scenario import MeasurementNoise, MujocoOptions, PayloadEvent, presets
from wmr.scenario import disturbances as D
from wmr.scenario.params import ObserverParams

EPS = np.finfo(float).eps


def _velocity_mix(kind: str, duration: float = 2.0) -> list:
    """Four velocity-mode runs of one structure that differ in every number a batch may vary:
    gains, observer bandwidths, references, initial speeds, disturbance amplitudes,
    frequencies, phases and switching times (a step with and one without an end), noise
    levels and seeds, payload event times and masses, the robot's mass and the torque limit."""
    base = presets.get("paper-velocity").with_duration(duration)
    out = []
    for i in range(4):
        out.append(
            replace(
                base,
                name=f"mix{i}",
                gains=replace(base.gains, kp=(3.5 + i, 3.5 - 0.5 * i), kd=(0.6 + 0.1 * i, 0.6)),
                observer=ObserverParams(
                    kind=kind, gamma=(4.0 + 3 * i, 8.0), eso_bandwidth=(30.0 + 5 * i, 40.0)
                ),
                reference=replace(base.reference, v=1.0 + 0.25 * i, omega_rate=0.05 * i),
                initial=replace(base.initial, v=0.1 * i),
                disturbances=(
                    D.Sinusoid("v", 0.1 * (i + 1), 5.0 + i, 30.0 * i),
                    D.Step(
                        "omega", 0.05 * (i + 1), time=0.5 + 0.25 * i, end=None if i % 2 else 1.5
                    ),
                    D.Sinusoid("omega", 0.15, 10.0, 90.0),
                ),
                noise=MeasurementNoise(v=0.002 * (i + 1), omega=0.001, seed=i),
                events=(PayloadEvent(time=0.3 + 0.2 * i, mass=1.0 + i),),
                robot=replace(base.robot, target_m_v=9.0 - 0.5 * i),
                actuator=replace(base.actuator, torque_limit=1.0 + 0.5 * i),
            )
        )
    return out


def _trajectory_mix(law: str, duration: float = 2.0) -> list:
    """Four trajectory-mode runs: gains rho, reference circles, initial pose errors differ."""
    base = presets.get("paper-circle").with_duration(duration)
    return [
        replace(
            base,
            name=f"traj{i}",
            tracking=replace(base.tracking, law=law, rho=(1.0 + 0.2 * i, 1.0, 0.8)),
            reference=replace(base.reference, v=2.0 - 0.2 * i, omega=1.0 - 0.3 * i),
            initial=replace(base.initial, pose_error=(2.0 - 0.5 * i, 1.0, 0.5 - 0.2 * i)),
        )
        for i in range(4)
    ]


def _assert_same_metrics(got: dict, single_trace, rel: float) -> None:
    want = metrics.compute(single_trace)
    assert list(got) == list(want)
    for k, v in want.items():
        assert got[k] == pytest.approx(v, rel=rel, abs=1e-300), k


@pytest.mark.parametrize("kind", ["dob", "none", "tde", "eso"])
def test_ideal_batched_velocity_runs_are_their_single_runs_bit_for_bit(kind):
    runs = _velocity_mix(kind)
    kept = batch.run(runs, "ideal", keep_traces="all")
    lean = batch.run(runs, "ideal")  # metrics only, accumulated sample by sample
    assert kept.status == lean.status == ["completed"] * 4 and kept.engine == "vectorized"
    assert kept.error == [None] * 4 and lean.traces == {}
    for i, sc in enumerate(runs):
        single = loop.run(sc, "ideal")
        # the same operations in the same order on the same floats (sin, cos, fmod: the C
        # library's in both): equal, bit for bit, with the same names and metadata
        assert kept.traces[i].equal(single)
        assert kept.traces[i].meta == single.meta
        assert kept.metrics[i] == metrics.compute(single)
        # metrics without the trace: the sums in another order (blocks of 256 samples against
        # NumPy's pairwise sum): measured <= 4e-16 relative, 1e-12 leaves room for long runs
        _assert_same_metrics(lean.metrics[i], single, rel=1e-12)


@pytest.mark.parametrize("law", ["paper", "kanayama"])
def test_ideal_batched_trajectory_runs_equal_their_single_runs_to_1e_12(law):
    runs = _trajectory_mix(law)
    res = batch.run(runs, "ideal", keep_traces="all")
    lean = batch.run(runs, "ideal")
    for i, sc in enumerate(runs):
        single = loop.run(sc, "ideal")
        _assert_trajectory_close(res.traces[i], single, law)
        _assert_same_metrics(lean.metrics[i], single, rel=1e-12)


def _assert_trajectory_close(got, single, law: str) -> None:
    """A batched trajectory-mode run on the ideal plant against its single run."""
    dt = single.meta["control_dt"]
    assert got.names == single.names and got.meta == single.meta
    if law == "kanayama":  # cos and sin only: bit for bit
        assert got.equal(single)
    for k in single.names:
        a, b = got[k], single[k]
        scale = float(np.max(np.abs(b)))
        if k in ("v_ref_rate", "omega_ref_rate", "delta_v", "delta_w"):
            # NumPy's arctan (in eq. 34-35) may differ from the C library's in the last
            # bit of v_c; the backward difference divides that by dt: 2 ulp of the
            # command per dt (times m for delta = d + m v_c'), 4 ulp allowed
            ref = "v_ref" if k in ("v_ref_rate", "delta_v") else "omega_ref"
            tol = 4 * EPS * float(np.max(np.abs(single[ref]))) / dt
            if k.startswith("delta"):
                tol *= single.meta["m_v" if ref == "v_ref" else "m_w"]
            assert np.max(np.abs(a - b)) <= tol, k
        else:  # everything else: to 1e-12 of the signal's scale (measured <= 5e-15)
            assert np.max(np.abs(a - b)) <= 1e-12 * scale, k


def test_mujoco_batched_runs_are_their_single_runs_bit_for_bit():
    """Per-robot mass, friction and torque limit, payload events, per-run disturbances and
    gains: MuJoCo's batch steps each simulation as one MjData would be (documented bit-
    identical), the wrench, sensors and controller are the single plant's operations, and the
    C library's atan2/atan are used: each run is its single run, bit for bit."""
    base = presets.get("paper-velocity").with_duration(0.6)
    runs = []
    for i, (mass, friction) in enumerate([(9.0, 1.0), (10.5, 1.0), (9.0, 0.4), (8.0, 0.7)]):
        runs.append(
            replace(
                base,
                name=f"mj{i}",
                gains=replace(base.gains, kp=(3.5 + i, 3.5)),
                robot=replace(base.robot, target_m_v=mass, wheel_friction=friction),
                actuator=replace(base.actuator, torque_limit=0.5 + 0.4 * i),
                disturbances=(
                    D.Sinusoid("v", 0.3 * (i + 1), 20.0, 15.0 * i),
                    D.Step("omega", 0.1, time=0.2 + 0.05 * i),
                ),
                events=(PayloadEvent(time=0.3 + 0.05 * i, mass=1.5 + i),),
            )
        )
    circle = presets.get("paper-circle").with_duration(0.6)
    runs_c = [
        replace(
            circle,
            name=f"mjc{i}",
            initial=replace(circle.initial, pose_error=(1.0 + 0.5 * i, 0.5, 0.3)),
            robot=replace(circle.robot, wheel_friction=0.6 + 0.2 * i),
        )
        for i in range(2)
    ]
    for group in (runs, runs_c):
        res = batch.run(group, "mujoco", keep_traces="all", nthread=2)
        lean = batch.run(group, "mujoco", nthread=2)
        assert res.status == ["completed"] * len(group)
        for i, sc in enumerate(group):
            single = loop.run(sc, "mujoco")
            assert res.traces[i].equal(single), i
            assert res.traces[i].meta == single.meta
            _assert_same_metrics(lean.metrics[i], single, rel=1e-12)  # as on the ideal plant


@pytest.mark.parametrize(
    "options", [MujocoOptions(timestep=0.0005), MujocoOptions(velocity_source="encoders")]
)
def test_mujoco_substeps_and_encoder_odometry_in_a_batch_are_the_single_plant_s(options):
    """Two physics steps per control step (the wrench rewritten each substep), and the
    controller fed wheel odometry: still each single run, bit for bit."""
    base = replace(presets.get("paper-velocity").with_duration(0.3), mujoco=options)
    runs = [
        replace(base, name=f"o{i}", gains=replace(base.gains, kp=(3.5 + i, 3.5))) for i in range(2)
    ]
    res = batch.run(runs, "mujoco", keep_traces="all", nthread=2)
    for i, sc in enumerate(runs):
        assert res.traces[i].equal(loop.run(sc, "mujoco"))


def test_a_patched_robot_model_is_the_compiled_one():
    """Robots that differ only in mass or friction are patched, not compiled: the patch of a
    later spec provides exactly the fields, with the values, its compiled model differs in."""
    base = presets.get("paper-velocity").robot
    models = RobotModels(compile_scene, base)
    first = models.variant(replace(base, target_m_v=10.0, wheel_friction=0.5))
    assert models.compiled == 2  # the first of its set: compiled, the patch checked
    later = replace(base, target_m_v=8.25, wheel_friction=0.3)
    got = models.variant(later)
    assert models.compiled == 2 and got.model is None  # patched
    compiled = compile_scene(later)
    assert sorted(got.fields) == fields_differing(models.base, compiled) == sorted(first.fields)
    for name, values in got.fields.items():
        assert np.array_equal(values, getattr(compiled, name)), name
    from wmr.model import reduced_inertia

    assert got.robot == reduced_inertia(compiled)


def test_a_diverging_run_is_recorded_and_the_others_finish():
    # kp = kd = 1e9 on unlimited motors: kd dt / m >> 2, the sampled loop multiplies e' by
    # ~(1 - kd dt / m) per step and leaves the ideal plant's envelope within a few steps
    base = presets.get("paper-velocity").with_duration(1.0)
    unlimited = replace(base.actuator, torque_limit=math.inf)
    runs = [
        replace(base, name="ok0"),
        replace(
            base,
            name="wild",
            gains=replace(base.gains, kp=(1e9, 1e9), kd=(1e9, 1e9)),
            actuator=unlimited,
        ),
        replace(base, name="ok2", gains=replace(base.gains, kp=(6.0, 2.0))),
    ]
    res = batch.run(runs, "ideal", keep_traces="all")
    assert res.engine == "vectorized"
    assert res.status == ["completed", "diverged", "completed"]
    with pytest.raises(DivergedError) as info:
        loop.run(runs[1], "ideal")
    assert res.error[1] == str(info.value) and res.error[1].startswith("diverged at t = ")
    partial = info.value.trace
    assert res.traces[1].equal(partial)
    assert res.metrics[1] == {k: v for k, v in metrics.compute(partial).items() if math.isfinite(v)}
    assert all(math.isfinite(v) for m in res.metrics for v in m.values())
    for i in (0, 2):  # the others, unaffected
        assert res.traces[i].equal(loop.run(runs[i], "ideal"))


@pytest.mark.parametrize("plant", ["ideal", "mujoco"])
def test_a_run_its_single_plant_refuses_fails_and_the_others_finish(plant):
    # removing 20 kg from a 9 kg robot: the single plant refuses it (event.mass)
    base = presets.get("paper-velocity").with_duration(0.3)
    runs = [
        replace(base, name=f"e{i}", events=(PayloadEvent(time=0.1, mass=m),))
        for i, m in enumerate((1.0, -20.0, 2.0))
    ]
    res = batch.run(runs, plant, nthread=1)
    assert res.engine == "vectorized" and res.status == ["completed", "failed", "completed"]
    assert res.error[1].startswith("event.mass: ") and res.metrics[1] == {}
    _assert_same_metrics(res.metrics[2], loop.run(runs[2], plant), rel=1e-12)


def test_a_run_pushed_off_the_mujoco_envelope_is_recorded_and_the_others_finish():
    # 1e5 N on ~9 kg: 100 m/s (the envelope) ~9 ms after the push at 0.2 s
    base = presets.get("paper-velocity").with_duration(0.4)
    runs = [
        replace(
            base,
            name=name,
            disturbances=(*base.disturbances, D.Step(channel="v", amplitude=push, time=0.2)),
        )
        for name, push in (("calm", 0.0), ("pushed", -1e5), ("calm2", -1.0))
    ]
    res = batch.run(runs, "mujoco", keep_traces=[1, 2], nthread=2)
    assert res.engine == "vectorized"
    assert res.status == ["completed", "diverged", "completed"]
    with pytest.raises(DivergedError) as info:
        loop.run(runs[1], "mujoco")
    assert res.error[1] == str(info.value)
    assert 0.2 < info.value.time <= 0.22
    assert res.traces[1].equal(info.value.trace)
    assert sorted(res.traces) == [1, 2] and res.traces[2].equal(loop.run(runs[2], "mujoco"))
    _assert_same_metrics(res.metrics[0], loop.run(runs[0], "mujoco"), rel=1e-12)


PLUGIN = textwrap.dedent('''
    from wmr.control.observers import NoObserver

    class Zero(NoObserver):
        """The built-in "none", as a plug-in (it has no vectorized form)."""

    class Boom(NoObserver):
        """Raises at its call ``fail_at`` + 1."""
        def __init__(self, m, dt, fail_at):
            super().__init__(m, dt)
            self.calls, self.fail_at = 0, fail_at
        def step(self, tau, de_prev, de):
            self.calls += 1
            if self.calls > self.fail_at:
                raise RuntimeError("boom")
            return 0.0
''')


def test_a_plug_in_runs_per_run_inside_the_batch(tmp_path):
    (tmp_path / "batchplug.py").write_text(PLUGIN)
    base = replace(presets.get("paper-velocity").with_duration(0.5), plugin_path=(str(tmp_path),))
    runs = [
        replace(
            base,
            name=f"p{i}",
            observer=ObserverParams(kind="batchplug:Zero"),
            gains=replace(base.gains, kp=(2.0 + i, 3.0)),
        )
        for i in range(2)
    ]
    res = batch.run(runs, "ideal", keep_traces="all")
    assert res.engine == "per-run" and res.status == ["completed"] * 2
    builtin = batch.run(
        [replace(sc, observer=ObserverParams(kind="none")) for sc in runs],
        "ideal",
        keep_traces="all",
    )
    assert builtin.engine == "vectorized"
    for i in range(2):  # the plug-in is "none": same numbers, other metadata
        assert res.traces[i].meta["controller"]["observer"] == "batchplug:Zero"
        for k in res.traces[i].names:
            assert np.array_equal(res.traces[i][k], builtin.traces[i][k]), k
    boom = batch.run(
        [
            replace(runs[0], observer=ObserverParams(kind="batchplug:Boom", params={"fail_at": f}))
            for f in (40, 10**6)
        ],
        "ideal",
    )
    assert boom.status[0] == "failed" and "boom" in boom.error[0] and "\n" not in boom.error[0]
    assert boom.metrics[0] == {} and boom.status[1] == "completed"


@pytest.mark.parametrize(
    "change, field",
    [
        (lambda sc: replace(sc, observer=replace(sc.observer, kind="eso")), "observer.kind"),
        (lambda sc: sc.with_duration(1.5), "duration"),
        (lambda sc: replace(sc, record_every=2), "record_every"),
        (lambda sc: replace(sc, disturbances=sc.disturbances[:1]), "disturbance"),
        (lambda sc: replace(sc, events=(PayloadEvent(time=0.5, mass=1.0),)), "event"),
        (lambda sc: replace(sc, noise=MeasurementNoise(v=0.01)), "noise"),
        (lambda sc: presets.get("paper-circle").with_duration(1.0), "mode"),
    ],
)
def test_incompatible_scenarios_are_a_one_line_error_naming_the_field(change, field):
    a = presets.get("paper-velocity").with_duration(1.0)
    b = replace(change(a), name="other")
    with pytest.raises(ConfigError) as info:
        batch.compatible([a, a, b])
    msg = str(info.value)
    assert msg.startswith(f"{field}: runs 0 ('paper-velocity') and 2 ('other')") and "\n" not in msg
    with pytest.raises(ConfigError, match=f"^{field}: "):
        batch.run([a, b], "ideal")
    assert batch.group([a, b, a, b]) == [[0, 2], [1, 3]]


def test_mujoco_structure_covers_the_scene_and_group_splits_by_size():
    a = presets.get("paper-velocity").with_duration(1.0)
    ramp = replace(a, name="ramp", arena=ArenaSpec(incline=Incline()))
    batch.compatible([a, ramp], plant="ideal")  # the arena is MuJoCo's only
    with pytest.raises(ConfigError, match="^arena: "):
        batch.compatible([a, ramp], plant="mujoco")
    with pytest.raises(ConfigError, match="^arena: "):
        batch.compatible([a, ramp])  # default: on either plant
    loaded = replace(a, name="loaded", robot=replace(a.robot, payload_mass=2.0))
    with pytest.raises(ConfigError, match=r"^robot\.payload_mass: "):
        batch.run([a, loaded], "mujoco")
    assert batch.group([a] * 5, max_size=2) == [[0, 1], [2, 3], [4]]
    assert batch.group([a, ramp, a], plant="ideal") == [[0, 1, 2]]


@pytest.mark.parametrize(
    "keep, expected", [("none", []), ("all", [0, 1, 2]), (2, [0, 1]), ([2, 0], [0, 2]), (0, [])]
)
def test_keep_traces_selects_the_runs_whose_traces_come_back(keep, expected):
    base = presets.get("paper-velocity").with_duration(0.2)
    runs = [
        replace(base, name=f"k{i}", gains=replace(base.gains, kp=(1.0 + i, 1.0))) for i in range(3)
    ]
    calls = []
    res = batch.run(runs, "ideal", keep_traces=keep, progress=lambda *a: calls.append(a))
    assert sorted(res.traces) == expected
    # progress in run-steps, up to all of them (3 runs x 200 steps)
    assert calls and calls[-1] == (600, 600) and all(t == 600 for _, t in calls)
    for i in expected:
        assert res.traces[i].equal(loop.run(runs[i], "ideal"))


@pytest.mark.parametrize("keep", ["some", True, -1, [0, 0], [5], [0.5], None])
def test_bad_keep_traces_is_a_one_line_error(keep):
    sc = presets.get("paper-velocity").with_duration(0.2)
    with pytest.raises(ConfigError, match="^keep_traces: "):
        batch.run([sc, sc], "ideal", keep_traces=keep)


def test_the_readme_batch_example_runs_as_written(capsys):
    """docs/many-runs.md "Batched runs": its example (shortened to 0.3 s) prints a completed
    line per run, and the kept trace is run 0's single run."""
    import re
    from pathlib import Path

    text = (Path(__file__).resolve().parents[1] / "docs" / "many-runs.md").read_text()
    section = text[text.index("## Batched runs") :]
    section = section[: section.index("\n## ", 1)]
    code = re.findall(r"```python\n(.*?)```", section, re.S)[0]
    assert "with_duration(10.0)" in code
    ns: dict = {}
    exec(
        compile(
            code.replace("with_duration(10.0)", "with_duration(0.3)"), "docs/many-runs.md", "exec"
        ),
        ns,
    )
    lines = capsys.readouterr().out.splitlines()
    assert [ln.split()[:2] for ln in lines] == [
        [f"gamma-{g}", "completed"] for g in (2.0, 5.0, 10.0, 20.0)
    ]
    res = ns["res"]
    assert sorted(res.traces) == [0] and res.traces[0].equal(loop.run(ns["runs"][0], "mujoco"))


# --- the saturation-aware controller (wmr.control.anti_windup) in the batch -----------------------

AWARE = ["conditional", "back-calculation"]


def _aware(sc, anti_windup: str, allocation: str, limit: float):
    return replace(
        sc,
        controller=replace(sc.controller, anti_windup=anti_windup, allocation=allocation),
        actuator=replace(sc.actuator, torque_limit=limit),
    )


def _limited(trace) -> np.ndarray:
    """Samples on which the aware controller's fit changed eq. 22's demand."""
    return (trace["tau_r_demand"] != trace["tau_r"]) | (trace["tau_l_demand"] != trace["tau_l"])


def _check_binding(single, binds: bool, limit: float) -> None:
    """The limit binds (the fit changes the demand on >= 10 % of the samples and the command
    reaches the limit exactly) or never does; the command is never past it."""
    lim = _limited(single)
    peak = max(float(np.max(np.abs(single["tau_r"]))), float(np.max(np.abs(single["tau_l"]))))
    assert peak <= limit
    if binds:
        assert lim.mean() >= 0.1 and peak == limit
    else:
        assert not lim.any()


@pytest.mark.parametrize("anti_windup", AWARE)
def test_ideal_batched_aware_velocity_runs_are_their_single_runs_bit_for_bit(anti_windup):
    """Both allocations, limits that bind (0.3, 0.5 N m: eq. 22 asks ~1-2 N m) and that do not
    (50, 80 N m), in one batch: each run is its single run bit for bit (the branches of
    wmr.control.anti_windup selected per run on the same floats); an unbinding run is also the
    ``"none"`` run bit for bit, on every signal the two share."""
    limits = (0.3, 0.5, 50.0, 80.0)
    runs = [
        _aware(sc, anti_windup, ("scale", "per-wheel")[i % 2], limits[i])
        for i, sc in enumerate(_velocity_mix("dob"))
    ]
    kept = batch.run(runs, "ideal", keep_traces="all")
    lean = batch.run(runs, "ideal")
    assert kept.engine == lean.engine == "vectorized" and kept.status == ["completed"] * 4
    none = batch.run(
        [replace(sc, controller=presets.get("paper-velocity").controller) for sc in runs[2:]],
        "ideal",
        keep_traces="all",
    )
    for i, sc in enumerate(runs):
        single = loop.run(sc, "ideal")
        assert kept.traces[i].equal(single), i
        assert kept.traces[i].meta == single.meta
        assert kept.metrics[i] == metrics.compute(single)
        _assert_same_metrics(lean.metrics[i], single, rel=1e-12)  # as for "none" above
        _check_binding(single, binds=limits[i] < 1.0, limit=limits[i])
        if limits[i] > 1.0:
            other = none.traces[i - 2]
            for k in other.names:
                assert np.array_equal(single[k], other[k]), k
    if anti_windup == "conditional":  # the integral is held on some limited steps
        single = kept.traces[0]
        held = (np.diff(single["e_v"]) == 0.0) & _limited(single)[:-1]
        assert held.sum() >= 100


@pytest.mark.parametrize("law", ["paper", "kanayama"])
@pytest.mark.parametrize("anti_windup", AWARE)
def test_ideal_batched_aware_trajectory_runs_equal_their_single_runs(anti_windup, law):
    """tuned-circle from rest with 0.5 N m motors (clipping from the start) and with 50 N m
    (never), both allocations: as close as the "none" trajectory runs (the same tolerances, for
    the same reason: NumPy's arctan; bit for bit with Kanayama's law)."""
    base = presets.get("tuned-circle").with_duration(2.0)
    base = replace(
        base,
        tracking=replace(base.tracking, law=law),
        initial=replace(base.initial, v=0.0, omega=0.0),
    )
    cases = [(0.5, "scale"), (0.5, "per-wheel"), (50.0, "scale"), (50.0, "per-wheel")]
    runs = [
        replace(_aware(base, anti_windup, al, lim), name=f"aw{i}")
        for i, (lim, al) in enumerate(cases)
    ]
    res = batch.run(runs, "ideal", keep_traces="all")
    lean = batch.run(runs, "ideal")
    assert res.engine == "vectorized" and res.status == ["completed"] * 4
    for i, sc in enumerate(runs):
        single = loop.run(sc, "ideal")
        _check_binding(single, binds=cases[i][0] < 1.0, limit=cases[i][0])
        _assert_trajectory_close(res.traces[i], single, law)
        _assert_same_metrics(lean.metrics[i], single, rel=1e-12)


@pytest.mark.parametrize("anti_windup", AWARE)
def test_mujoco_batched_aware_runs_are_their_single_runs_bit_for_bit(anti_windup):
    """tuned-circle from rest on MuJoCo, 0.5 N m motors (both allocations, two floor
    frictions) and 50 N m: the aware controller's operations are a single run's and the C
    library's arctan is used, as for "none": bit for bit."""
    base = presets.get("tuned-circle").with_duration(0.6)
    base = replace(base, initial=replace(base.initial, v=0.0, omega=0.0))
    cases = [(0.5, "scale", 1.0), (0.5, "per-wheel", 0.7), (50.0, "scale", 1.0)]
    runs = [
        replace(
            _aware(base, anti_windup, al, lim),
            name=f"mjaw{i}",
            robot=replace(base.robot, wheel_friction=fr),
        )
        for i, (lim, al, fr) in enumerate(cases)
    ]
    res = batch.run(runs, "mujoco", keep_traces="all", nthread=2)
    lean = batch.run(runs, "mujoco", nthread=2)
    assert res.engine == "vectorized" and res.status == ["completed"] * 3
    for i, sc in enumerate(runs):
        single = loop.run(sc, "mujoco")
        _check_binding(single, binds=cases[i][0] < 1.0, limit=cases[i][0])
        assert res.traces[i].equal(single), i
        assert res.traces[i].meta == single.meta
        _assert_same_metrics(lean.metrics[i], single, rel=1e-12)


def test_the_aware_controller_on_a_dc_motor_runs_per_run():
    """A DC motor's range moves with the wheel speed: not the compiled loop's, the per-run
    fallback (its single run exactly); the torque source's aware runs are compiled."""
    from wmr.kernel.pack import compiled

    sc = presets.get("study-low-friction").with_duration(0.2)
    assert sc.actuator.kind == "dc" and sc.controller.anti_windup == "back-calculation"
    torque = replace(sc, actuator=replace(sc.actuator, kind="torque"))
    assert not compiled(sc) and compiled(torque)
    res = batch.run([sc], "ideal", keep_traces="all")
    assert res.engine == "per-run" and res.traces[0].equal(loop.run(sc, "ideal"))

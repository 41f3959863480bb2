"""wmr.batch.driver (wmr.batch.run): runs with different parameters stepped together, each its
single run (wmr.loop.run): kept traces bit for bit (velocity mode, and on MuJoCo) or to 1e-12
(trajectory mode on the ideal plant: NumPy's arctan), every run's metrics wmr.analysis.metrics of
its single run's trace; diverged and failed runs recorded as their single runs end, the others
unaffected; the per-run path (a plug-in, a DC motor) its single runs; results in the order
given; progress in run-steps; bad arguments a one-line ConfigError naming the field."""

from __future__ import annotations

import math
import textwrap
import time
from dataclasses import replace

import numpy as np
import pytest

from wmr import batch, loop
from wmr.analysis import metrics
from wmr.errors import ConfigError, DivergedError
from wmr.scenario import MeasurementNoise, PayloadEvent, presets
from wmr.scenario import disturbances as D
from wmr.scenario.params import ObserverParams

EPS = np.finfo(float).eps
VEL = presets.get("paper-velocity").with_duration(0.3)


def _same_metrics(got: dict, single_trace, exact: bool = False) -> None:
    with np.errstate(all="ignore"):  # a diverged run's partial trace may overflow a square
        want = {k: v for k, v in metrics.compute(single_trace).items() if math.isfinite(v)}
    assert list(got) == list(want)
    if exact:
        assert got == want
    for k, v in want.items():
        # accumulated sample by sample: the sums in blocks of 256 against NumPy's pairwise
        # sum (measured <= 4e-16 relative in test_batch; 1e-12 as documented)
        assert got[k] == pytest.approx(v, rel=1e-12, abs=1e-300), k


def _velocity_runs() -> list:
    """Three runs differing in gains, observer bandwidths, references, initial speeds,
    disturbances, noise levels and seeds, payload events, robot mass and torque limits (one
    binding in both directions, one loose, one unlimited); 300 steps: the noise is drawn in
    two blocks of 250."""
    out = []
    for i, limit in enumerate((0.03, 2.0, math.inf)):
        out.append(
            replace(
                VEL,
                name=f"v{i}",
                gains=replace(VEL.gains, kp=(3.5 + i, 3.5 - 0.5 * i), kd=(0.6 + 0.1 * i, 0.6)),
                observer=ObserverParams(kind="dob", gamma=(4.0 + 3 * i, 8.0 - i)),
                reference=replace(VEL.reference, v=0.5 * i, omega=0.5 * i, omega_rate=0.05 * i),
                initial=replace(VEL.initial, v=0.1 * i, omega=-0.05 * i),
                disturbances=(
                    D.Sinusoid("v", (8.0, 0.2, 0.3)[i], 5.0 + i, 30.0 * i),
                    D.Step("omega", 0.05 * (i + 1), time=0.1 + 0.05 * i),
                ),
                noise=MeasurementNoise(v=0.002 * (i + 1), omega=0.001 * (3 - i), seed=i + 4),
                events=(PayloadEvent(time=0.1 + 0.05 * i, mass=1.0 + i),),
                robot=replace(VEL.robot, target_m_v=9.0 - 0.5 * i),
                actuator=replace(VEL.actuator, torque_limit=limit),
            )
        )
    return out


def test_a_mixed_velocity_batch_is_its_single_runs_in_order():
    runs = _velocity_runs()
    calls = []
    t0 = time.perf_counter()
    res = batch.run(runs, "ideal", keep_traces=[2, 0], progress=lambda *a: calls.append(a))
    elapsed = time.perf_counter() - t0
    assert res.scenarios == tuple(runs) and len(res) == 3
    assert (res.plant, res.engine) == ("ideal", "vectorized")
    assert 0.0 < res.wall_s <= elapsed  # the batch's own wall time, within the call's
    assert res.status == ["completed"] * 3 and res.error == [None] * 3
    assert sorted(res.traces) == [0, 2]
    assert calls == [(900, 900)]  # 3 runs x 300 steps, one chunk
    singles = [loop.run(sc, "ideal") for sc in runs]
    # run 0's limit binds, on either wheel in either direction (at rest, pushed at 5 Hz by 8 N)
    for side in "rl":
        tau, applied = singles[0][f"tau_{side}"], singles[0][f"tau_{side}_applied"]
        assert tau.min() < applied.min() == -0.03 and tau.max() > applied.max() == 0.03
    for i in (0, 2):
        # the same operations in the same order on the same floats: bit for bit
        assert res.traces[i].equal(singles[i]), i
        assert res.traces[i].meta == singles[i].meta, i
        assert res.metrics[i] == metrics.compute(singles[i])
    assert "torque_limit" not in res.traces[2].meta
    _same_metrics(res.metrics[1], singles[1])  # not kept: accumulated online
    lean = batch.run(runs[::-1], "ideal", progress=False)
    assert lean.traces == {} and lean.status == ["completed"] * 3
    for i in range(3):  # in the order given
        _same_metrics(lean.metrics[i], singles[2 - i])


def test_a_trajectory_batch_equals_its_single_runs_to_1e_12():
    base = presets.get("paper-circle").with_duration(0.3)
    runs = [
        replace(
            base,
            name=f"c{i}",
            tracking=replace(base.tracking, rho=(1.0 + 0.3 * i, 1.0 - 0.2 * i, 0.8)),
            reference=replace(base.reference, v=2.0 - 0.4 * i, omega=1.0 - 0.3 * i),
            initial=replace(base.initial, pose_error=(2.0 - 0.5 * i, 1.0 + i, 0.5 - 0.4 * i)),
            actuator=replace(base.actuator, torque_limit=(0.5, 50.0)[i]),
        )
        for i in range(2)
    ]
    res = batch.run(runs, "ideal", keep_traces=[1])
    assert res.status == ["completed"] * 2 and sorted(res.traces) == [1]
    singles = [loop.run(sc, "ideal") for sc in runs]
    got, single = res.traces[1], singles[1]
    assert got.names == single.names and got.meta == single.meta
    dt = single.meta["control_dt"]
    for k in single.names:
        diff = float(np.max(np.abs(got[k] - single[k])))
        if k in ("v_ref_rate", "omega_ref_rate", "delta_v", "delta_w"):
            # NumPy's arctan may differ from the C library's in the last bit of the command;
            # the backward difference divides that by dt (times m for delta): 4 ulp per dt
            ref = "v_ref" if k in ("v_ref_rate", "delta_v") else "omega_ref"
            tol = 4 * EPS * float(np.max(np.abs(single[ref]))) / dt
            tol *= single.meta["m_v" if ref == "v_ref" else "m_w"] if k[0] == "d" else 1.0
            assert diff <= tol, k
        else:  # to 1e-12 of the signal's scale (measured <= 5e-15 in test_batch)
            assert diff <= 1e-12 * float(np.max(np.abs(single[k]))), k
    want = metrics.compute(singles[0])
    assert list(res.metrics[0]) == list(want) and "final_pos_error" in want
    for k, v in want.items():  # the last bits of arctan, then summed: 1e-12 relative
        assert res.metrics[0][k] == pytest.approx(v, rel=1e-12, abs=1e-12), k


def _wild(sc, gain: float):
    """Gains kp = kd = ``gain`` on unlimited motors: 1e9 leaves the ideal plant's envelope
    within a few steps (kd dt / m >> 2); 1e308 overflows the torque at the first step."""
    return replace(
        sc,
        name=f"wild{gain:g}",
        gains=replace(sc.gains, kp=(gain, gain), kd=(gain, gain)),
        actuator=replace(sc.actuator, torque_limit=math.inf),
    )


def _one_wheel_overflow(sc, side: str):
    """At step 0 eq. 22 gives tau_v = kd_v e_v = 1e308 and tau_w / R = +-1e308 (kd_w e_w, e_w =
    +-1): tau_r = (r/2)(tau_v + tau_w/R) overflows and tau_l is 0 (side "r"), or the reverse;
    on 1 N m motors, which clip the command to a finite torque: only the finite check sees it."""
    r_big = loop.run(VEL.with_duration(0.001), "ideal").meta["R"]
    omega = 1.0 if side == "r" else -1.0
    e_v = sc.reference.v - sc.initial.v
    return replace(
        sc,
        name=f"overflow_{side}",
        reference=replace(sc.reference, omega=omega),
        gains=replace(sc.gains, kp=(1.0, 1.0), kd=(1e308 / e_v, 1e308 * r_big)),
        actuator=replace(sc.actuator, torque_limit=1.0),  # the clip would hide the overflow
    )


def _late_overflow(sc):
    """kd_v = 1e308 on 1 N m motors: the torque is clipped, the ramp's error grows, and the
    command overflows at t = 0.086 s (the clip would hide it: only the finite check sees it)."""
    return replace(
        sc,
        name="late",
        gains=replace(sc.gains, kp=(1.0, 1.0), kd=(1e308, 1.0)),
        reference=replace(sc.reference, v=0.1, v_rate=20.0),
        actuator=replace(sc.actuator, torque_limit=1.0),
    )


def test_diverged_and_failed_runs_end_as_their_single_runs_and_the_others_finish():
    base = VEL.with_duration(0.2)
    refused = replace(base, name="refused", events=(PayloadEvent(time=0.1, mass=-20.0),))
    runs = [
        replace(base, name="ok0", events=(PayloadEvent(time=0.1, mass=1.0),)),
        replace(_wild(base, 1e308), events=(PayloadEvent(time=0.1, mass=2.0),)),
        replace(_wild(base, 1e9), events=(PayloadEvent(time=0.15, mass=0.5),)),
        refused,  # its single plant refuses the event (event.mass): failed from the start
        replace(
            base,
            name="ok4",
            gains=replace(base.gains, kp=(6.0, 2.0)),
            events=(PayloadEvent(time=0.05, mass=3.0),),
        ),
        replace(_one_wheel_overflow(base, "r"), events=(PayloadEvent(time=0.1, mass=1.0),)),
        replace(_one_wheel_overflow(base, "l"), events=(PayloadEvent(time=0.1, mass=1.0),)),
        replace(_late_overflow(base), events=(PayloadEvent(time=0.1, mass=1.0),)),
    ]
    calls = []
    res = batch.run(runs, "ideal", keep_traces="all", progress=lambda *a: calls.append(a))
    assert res.engine == "vectorized" and calls == [(1600, 1600)]  # the others ran to the end
    assert (
        res.status
        == ["completed", "diverged", "diverged", "failed", "completed"] + ["diverged"] * 3
    )
    for i in (1, 2, 5, 6, 7):
        with pytest.raises(DivergedError) as info:
            loop.run(runs[i], "ideal")
        assert res.error[i] == str(info.value)
        partial = info.value.trace
        if partial is None:  # non-finite torque at t = 0: nothing recorded
            assert i not in res.traces and res.metrics[i] == {}
        else:
            assert res.traces[i].equal(partial)
            _same_metrics(res.metrics[i], partial, exact=True)
    assert "non-finite" in res.error[1] and "envelope" in res.error[2]
    assert res.error[5].endswith("torque (inf, 0.0) from the controller")
    assert res.error[6].endswith("torque (0.0, inf) from the controller")
    assert res.error[7].startswith("diverged at t = 0.086 s: non-finite")
    assert res.error[3].startswith("event.mass: ") and res.metrics[3] == {}
    assert 3 not in res.traces and sorted(res.traces) == [0, 2, 4, 7]
    lean = batch.run(runs, "ideal")
    assert lean.status == res.status and lean.error == res.error and lean.traces == {}
    assert lean.metrics[2] == res.metrics[2]
    for i in (0, 4):  # the others, unaffected
        single = loop.run(runs[i], "ideal")
        assert res.traces[i].equal(single)
        _same_metrics(lean.metrics[i], single)


@pytest.mark.parametrize("how", ["gains", "push", "overflow"])
def test_a_batch_whose_runs_all_diverge_ends_early_with_each_runs_single_error(how):
    """All runs diverge (at different steps): the loop ends there, before any progress
    report; each run's error, partial trace and metrics are its single run's. "push": 1e12 N
    leaves the envelope at 0.05 s and 0.07 s, the controllers staying finite; "overflow": a
    non-finite torque at step 0 and at 0.086 s."""
    base = VEL.with_duration(0.2)
    if how == "gains":
        other = replace(base, reference=replace(base.reference, v=2.0))
        runs = [_wild(base, 1e9), _wild(other, 1e8)]
    elif how == "push":
        runs = [
            replace(base, name=f"push{i}", disturbances=(D.Step("v", 1e12, time=0.05 + 0.02 * i),))
            for i in range(2)
        ]
    else:
        runs = [_one_wheel_overflow(base, "l"), _late_overflow(base)]
    calls = []
    res = batch.run(runs, "ideal", keep_traces=[1], progress=lambda *a: calls.append(a))
    assert res.status == ["diverged"] * 2 and sorted(res.traces) == [1]
    for i, sc in enumerate(runs):
        with pytest.raises(DivergedError) as info:
            loop.run(sc, "ideal")
        assert res.error[i] == str(info.value)
        if info.value.trace is not None:
            _same_metrics(res.metrics[i], info.value.trace, exact=True)
    assert res.traces[1].equal(info.value.trace)
    assert calls == []  # ended before the first chunk's report


PLUGIN = textwrap.dedent('''
    from wmr.control.observers import NoObserver

    class Zero(NoObserver):
        """The built-in "none", as a plug-in (it has no vectorized form)."""
''')


def test_a_plug_in_batch_runs_per_run_each_its_single_run(tmp_path):
    (tmp_path / "driverplug.py").write_text(PLUGIN)
    base = replace(VEL.with_duration(0.2), plugin_path=(str(tmp_path),))
    runs = [
        replace(
            base,
            name=f"p{i}",
            noise=MeasurementNoise(),
            observer=ObserverParams(kind="driverplug:Zero"),
            gains=replace(base.gains, kp=(2.0 + i, 3.0)),
            events=(),
        )
        for i in range(2)
    ]
    runs.append(_wild(runs[0], 1e9))
    calls = []
    res = batch.run(runs, "ideal", keep_traces=[1, 2], progress=lambda *a: calls.append(a))
    assert (res.engine, res.plant) == ("per-run", "ideal") and res.scenarios == tuple(runs)
    assert res.status == ["completed", "completed", "diverged"] and res.wall_s > 0.0
    assert calls == [(200, 600), (400, 600), (600, 600)]  # after each run
    assert sorted(res.traces) == [1, 2] and res.error[:2] == [None, None]
    for i in (0, 1):
        single = loop.run(runs[i], "ideal")
        assert res.metrics[i] == metrics.compute(single)
    assert res.traces[1].equal(loop.run(runs[1], "ideal"))
    with pytest.raises(DivergedError) as info:
        loop.run(runs[2], "ideal")
    assert res.error[2] == str(info.value) and res.traces[2].equal(info.value.trace)


def test_a_dc_motor_batch_runs_per_run_each_its_single_run():
    sc = presets.get("study-low-friction").with_duration(0.2)
    assert sc.actuator.kind == "dc"
    runs = [replace(sc, name=f"dc{i}", gains=replace(sc.gains, kp=(3.0 + i, 3.0))) for i in (0, 1)]
    res = batch.run(runs, "ideal", keep_traces=1, progress=False)
    assert res.engine == "per-run" and res.status == ["completed"] * 2 and sorted(res.traces) == [0]
    singles = [loop.run(r, "ideal") for r in runs]
    assert res.traces[0].equal(singles[0])
    assert res.metrics == [metrics.compute(s) for s in singles]


@pytest.mark.parametrize(
    "nthread, shown", [(0, "0"), (True, "True"), (2.0, "2.0"), ("2", "'2'"), (-1, "-1")]
)
def test_bad_nthread_is_a_one_line_error(nthread, shown):
    with pytest.raises(ConfigError) as info:
        batch.run([VEL], "ideal", nthread=nthread)
    assert str(info.value) == f"nthread: expected an integer >= 1 or None, got {shown}"


def test_bad_plant_keep_and_structure_are_refused_before_running():
    with pytest.raises(ConfigError, match="^plant: "):
        batch.run([VEL], "gazebo")
    with pytest.raises(ConfigError, match="^keep_traces: "):
        batch.run([VEL, VEL], "ideal", keep_traces=[3])
    with pytest.raises(ConfigError, match="^duration: "):
        batch.run([VEL, VEL.with_duration(0.2)], "ideal")


def test_the_default_plant_is_ideal_and_the_structure_is_checked_for_the_plant_given():
    """The arena is MuJoCo's only: runs on different arenas share an ideal batch, not a MuJoCo
    one (ConfigError naming arena); without a plant, the batch is on the ideal plant."""
    from wmr.model import ArenaSpec, Incline

    a = VEL.with_duration(0.05)
    ramp = replace(a, name="ramp", arena=ArenaSpec(incline=Incline()))
    res = batch.run([a, ramp])
    assert res.plant == "ideal" and res.status == ["completed"] * 2
    _same_metrics(res.metrics[1], loop.run(ramp, "ideal"))
    with pytest.raises(ConfigError, match="^arena: "):
        batch.run([a, ramp], "mujoco")


def test_an_empty_batch_is_an_empty_result():
    res = batch.run(iter([]), "mujoco", keep_traces="all", nthread=1)
    assert res.scenarios == () and res.status == res.error == res.metrics == []
    assert (res.traces, res.plant, res.engine, res.wall_s) == ({}, "mujoco", "vectorized", 0.0)


class _Bar:
    """A stand-in for tqdm's bar: its arguments, the updates and the close."""

    made: list = []

    def __init__(self, **kwargs):
        self.kwargs, self.n, self.closed = kwargs, 0, False
        _Bar.made.append(self)

    def update(self, k):
        self.n += k

    def close(self):
        self.closed = True


def test_progress_true_updates_a_tqdm_bar_to_all_run_steps_and_closes_it(monkeypatch, capsys):
    import tqdm

    sc = VEL.with_duration(0.1)
    monkeypatch.setattr(tqdm, "tqdm", _Bar)
    _Bar.made = []
    res = batch.run([sc, replace(sc, name="b")], "ideal", progress=True)
    (bar,) = _Bar.made
    assert bar.kwargs == {
        "total": 200,
        "desc": "batch",
        "unit": "step",
        "unit_scale": True,
        "leave": False,
    }
    assert bar.n == 200 and bar.closed
    _same_metrics(res.metrics[1], loop.run(sc, "ideal"))
    batch.run([sc], "ideal", progress=None)  # stderr is not a terminal here: no bar
    batch.run([sc], "ideal", progress=False)
    assert len(_Bar.made) == 1 and capsys.readouterr().err == ""
    monkeypatch.setattr("sys.stderr.isatty", lambda: True)
    batch.run([sc], "ideal", progress=None)  # a terminal, but a small batch: no bar
    assert len(_Bar.made) == 1


def test_progress_none_shows_a_bar_on_a_terminal_from_a_million_run_steps(monkeypatch):
    import sys

    import tqdm

    from wmr.batch import driver

    monkeypatch.setattr(tqdm, "tqdm", _Bar)
    monkeypatch.setattr(sys, "stderr", type("Tty", (), {"isatty": lambda self: True})())
    _Bar.made = []
    assert driver._progress(None, 999_999) == (None, None)
    report, bar = driver._progress(None, 1_000_000)
    assert bar is _Bar.made[0] and bar.kwargs["total"] == 1_000_000
    report(300, 1_000_000)
    report(1000, 1_000_000)
    assert bar.n == 1000  # moved to the run-steps done
    f = print
    assert driver._progress(f, 10) == (f, None)


@pytest.mark.parametrize("steps", [1999, 2000])
def test_progress_comes_every_2000_control_steps_of_every_run(steps):
    """Reports after each chunk of 2000 control steps (of samples 0..steps): 1999 steps are
    one chunk; 2000 steps are two, the second holding only the last sample."""
    sc = presets.get("paper-velocity").with_duration(steps / 1000)
    runs = [sc, replace(sc, name="b", gains=replace(sc.gains, kp=(2.0, 3.0)))]
    calls = []
    res = batch.run(runs, "ideal", keep_traces=[1], progress=lambda *a: calls.append(a))
    assert sc.steps == steps
    assert calls == ([(3998, 3998)] if steps == 1999 else [(4000, 4000), (4000, 4000)])
    assert res.traces[1].equal(loop.run(runs[1], "ideal"))
    _same_metrics(res.metrics[0], loop.run(runs[0], "ideal"))


@pytest.mark.parametrize("plant", ["ideal", "mujoco"])
def test_noise_drawn_a_step_at_a_time_is_each_runs_single_sequence(monkeypatch, plant):
    """NOISE_ELEMENTS bounds a block of pre-drawn noise (steps x runs): with room for one
    step of 3 runs, each run's generator is drawn one step at a time (the loop called once per
    step), still exactly its single run's sequence (bit for bit)."""
    from wmr.kernel import runs as KR

    monkeypatch.setattr(KR, "NOISE_ELEMENTS", 5)
    calls = []
    draw = KR.Runs._draw
    monkeypatch.setattr(
        KR.Runs, "_draw", lambda self, k0, k1: (calls.append(k1 - k0), draw(self, k0, k1))
    )
    runs = [replace(sc, disturbances=sc.disturbances[:1]) for sc in _velocity_runs()]
    runs = [replace(sc, events=()).with_duration(0.02) for sc in runs]
    res = batch.run(runs, plant, keep_traces="all")
    assert set(calls) == {1} and len(calls) == runs[0].steps + 1
    for i, sc in enumerate(runs):
        assert res.traces[i].equal(loop.run(sc, plant)), i


def _atan_witness(c: float, k: float) -> float | None:
    """An x at which ``c + k atan(x)`` differs with NumPy's arctan from the C library's in the
    last bit (as test_batch_control finds them), None where the two agree on all tried."""
    x = np.random.default_rng(0).normal(0.0, 1.0, 20000)
    c_lib = np.array([math.atan(v) for v in x.tolist()])
    diff = np.flatnonzero(c + k * np.arctan(x) != c + k * c_lib)
    return float(x[diff[0]]) if diff.size else None


def test_mujoco_trajectory_runs_are_their_single_runs_bit_for_bit():
    """On MuJoCo the C library's arctan is used: bit for bit, also in trajectory mode and at a
    pose error where NumPy's arctan differs in the last bit (the ideal plant's batch uses
    NumPy's there, documented to 1e-12); the unkept run's metrics (slip included) are its
    single run's."""
    pytest.importorskip("mujoco")
    base = presets.get("paper-circle").with_duration(0.1)
    k1 = base.tracking.rho[0] * (2.0 / math.pi)
    x = _atan_witness(base.reference.v, k1)
    x = 1.5 if x is None else x  # (this platform's two arctans agree: a plain bit-for-bit check)
    runs = [
        replace(
            base,
            name=f"m{i}",
            initial=replace(base.initial, pose_error=((1.0, x)[i], (0.5, 0.0)[i], (0.3, 0.0)[i])),
            robot=replace(base.robot, wheel_friction=0.6 + 0.3 * i),
        )
        for i in range(2)
    ]
    res = batch.run(runs, "mujoco", keep_traces=[1], nthread=1)
    assert (res.plant, res.engine, res.status) == ("mujoco", "vectorized", ["completed"] * 2)
    singles = [loop.run(sc, "mujoco") for sc in runs]
    assert res.traces[1].equal(singles[1]) and res.traces[1].meta == singles[1].meta
    # at step 0 (th_e = 0): v_c = v_r + k1 atan(x_e), the C library's on MuJoCo, NumPy's on
    # the ideal plant
    assert res.traces[1]["v_ref"][0] == base.reference.v + k1 * math.atan(x)
    ideal = batch.run(runs, "ideal", keep_traces=[1])
    assert ideal.traces[1]["v_ref"][0] == base.reference.v + k1 * np.arctan(x)
    assert "rms_slip_v" in res.metrics[0]
    _same_metrics(res.metrics[0], singles[0])


def test_a_mujoco_run_whose_command_passes_mujocos_limit_is_its_single_runs_divergence():
    """MuJoCo zeroes a control beyond mjMAXVAL (1e10) with a warning and carries on; the batch
    finds the warning when it polls the plant (after the chunk) and reruns the run alone, which
    stops at that step as its single run does; the other run completes, unaffected. The left
    wheel's command: tau_l = (r/2)(tau_v - tau_w/R) = 5.2e10 N m at step 0, tau_r = 0."""
    pytest.importorskip("mujoco")
    base = VEL.with_duration(0.05)
    r_big = loop.run(base.with_duration(0.001), "ideal").meta["R"]
    wild = replace(
        _wild(replace(base, reference=replace(base.reference, omega=-1.0)), 1.0),
        gains=replace(
            base.gains, kp=(1.0, 1.0), kd=(1e12 / (base.reference.v - base.initial.v), 1e12 * r_big)
        ),
    )
    runs = [base, wild]
    res = batch.run(runs, "mujoco", keep_traces="all", nthread=1)
    assert res.status == ["completed", "diverged"]
    with pytest.raises(DivergedError) as info:
        loop.run(wild, "mujoco")
    assert res.error[1] == str(info.value) and "beyond MuJoCo's 1e+10" in res.error[1]
    assert res.traces[0].equal(loop.run(base, "mujoco"))


def test_a_command_overflowing_on_one_wheel_at_the_last_step_is_a_divergence():
    """The finite check is all that sees a non-finite command at the last step (no plant step
    follows) on motors that clip it: kd_v = 1e308 against a 20 m/s^2 ramp on 1 N m motors,
    tau_w / R = +-0.6e308: tau_r (omega_r = 1) or tau_l (omega_r = -1) alone overflows at
    t = 0.046 s, the run's end; both runs diverge there as their single runs, the third
    completes."""
    base = VEL.with_duration(0.046)
    r_big = loop.run(base.with_duration(0.001), "ideal").meta["R"]
    runs = [base] + [
        replace(
            base,
            name=f"last{om:+g}",
            gains=replace(base.gains, kp=(1.0, 1.0), kd=(1e308, 0.6e308 * r_big)),
            reference=replace(base.reference, v=0.1, v_rate=20.0, omega=om),
            actuator=replace(base.actuator, torque_limit=1.0),
        )
        for om in (1.0, -1.0)
    ]
    res = batch.run(runs, "ideal", keep_traces="all")
    assert res.status == ["completed", "diverged", "diverged"]
    for i in (1, 2):
        with pytest.raises(DivergedError) as info:
            loop.run(runs[i], "ideal")
        assert res.error[i] == str(info.value)
        assert res.error[i].startswith("diverged at t = 0.046 s: non-finite wheel torque (")
        assert ("(inf, " in res.error[i]) == (i == 1) and (", inf)" in res.error[i]) == (i == 2)
        assert res.traces[i].equal(info.value.trace) and len(info.value.trace) == 46
    assert res.traces[0].equal(loop.run(base, "ideal"))

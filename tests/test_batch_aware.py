"""The vectorized saturation-aware controller (wmr.batch.aware): each run of an AwareBatch is
its single aware PaperController (wmr.control.anti_windup.build) bit for bit, command, demand and
every signal, for runs that differ in gains (both branches of the bleed gain), limits (that
bind and that do not), allocation (scale and per-wheel in one batch) and robots, fed the same
random measurements, with applied torques that equal the last command or (a slipping wheel)
do not; the limited flag is the demand outside the range; make_batch_controller's choice."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from wmr.api import Measurement
from wmr.batch import aware as BA
from wmr.batch.control import PaperBatch
from wmr.batch.measure import BatchMeasurement
from wmr.control.anti_windup import DEMAND_SIGNALS
from wmr.control.paper_controller import SIGNALS, PaperController
from wmr.scenario import presets
from wmr.scenario.params import ObserverParams, RobotParams

ROBOTS = [  # every nominal number different per run
    RobotParams(m_v=9.0, m_w=5.0, r=0.052, R=0.153),
    RobotParams(m_v=10.5, m_w=4.0, r=0.06, R=0.14),
    RobotParams(m_v=7.25, m_w=6.5, r=0.045, R=0.17),
    RobotParams(m_v=8.0, m_w=5.5, r=0.05, R=0.16),
]
# per run: torque limit [N m] and allocation; the random inputs below ask for ~1-15 N m: 3, 5
# and 8 N m bind on some steps and not on others, 1000 never
CASES = [(3.0, "scale"), (5.0, "per-wheel"), (8.0, "scale"), (1000.0, "per-wheel")]


def _runs(anti_windup: str, mode: str = "velocity", cases=CASES) -> list:
    base = presets.get("paper-velocity" if mode == "velocity" else "paper-circle")
    out = []
    for i, (limit, allocation) in enumerate(cases):
        # run 1: kd < kp dt, back-calculation's T_t = dt branch (bleed gain 1 / (kp dt))
        kd = (0.6 + 0.2 * i, 0.9 - 0.1 * i) if i != 1 else (0.002, 0.9)
        out.append(
            replace(
                base,
                name=f"a{i}",
                gains=replace(base.gains, kp=(3.5 + i, 2.0 - 0.4 * i), kd=kd),
                observer=ObserverParams(kind="dob", gamma=(4.0 + 3 * i, 9.0 - i)),
                reference=replace(base.reference, v=1.0 + 0.25 * i, omega=0.5 - 0.3 * i),
                tracking=replace(base.tracking, rho=(1.0 + 0.3 * i, 0.8 + 0.5 * i, 1.2 - 0.2 * i)),
                controller=replace(base.controller, anti_windup=anti_windup, allocation=allocation),
                actuator=replace(base.actuator, kind="torque", torque_limit=limit),
            )
        )
    return out


def _inputs(k: int, n: int, mode: str, seed: int) -> list:
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(k):
        step = {"v": rng.normal(1.0, 0.5, n), "omega": rng.normal(0.0, 0.5, n)}
        if mode == "velocity":
            step["v_ref"] = rng.normal(1.0, 0.2, n)
            step["omega_ref"] = rng.normal(0.3, 0.2, n)
        else:
            step.update((k, rng.normal(0.0, 1.0, n)) for k in ("x_e", "y_e", "theta_e"))
        out.append(step)
    return out


def _slip(j: int, n: int) -> np.ndarray:
    """Per run and wheel (2, n), the fraction of its last command the wheel applied at step
    j (1: all of it): every 4th step one run's right wheel delivers half, every 4th step
    (another phase) one run's left wheel, in turn."""
    f = np.ones((2, n))
    if j % 4 == 3:
        f[0, j % n] = 0.5
    if j % 4 == 1:
        f[1, (j + 1) % n] = 0.5
    return f


def _drive(runs, inputs, episodes: int = 2, robots=ROBOTS):
    """An AwareBatch of ``runs`` and each run's single aware controller, fed ``inputs`` and
    the applied torques (the last command, clipped to the run's limit, times :func:`_slip`);
    every step: command, every signal and ``limited`` of run i are its single run's, bit for
    bit. Returns the batch and the fraction of steps limited per run."""
    n = len(runs)
    robots = robots[:n]
    mode, dt = runs[0].mode, runs[0].control_dt
    acts = [sc.actuator.build() for sc in runs]
    m = BatchMeasurement(n, dt=dt, robots=robots, mode=mode, actuators=acts)
    if mode == "trajectory":
        m.v_r[:] = [sc.reference.v for sc in runs]
        m.omega_r[:] = [sc.reference.omega for sc in runs]
    else:
        m.v_ref_rate[:] = [0.1 * (i + 1) for i in range(n)]
        m.omega_ref_rate[:] = [-0.2 * (i + 1) for i in range(n)]
    batch = BA.make_batch_controller(runs, robots, m, exact=True)
    assert type(batch) is BA.AwareBatch and batch.signals == SIGNALS + DEMAND_SIGNALS
    limits = np.array([sc.actuator.torque_limit for sc in runs])
    limited = np.zeros(n)
    for _ in range(episodes):
        singles, records, ms = [], [], []
        for i, (sc, robot) in enumerate(zip(runs, robots, strict=True)):
            c = PaperController(sc, robot)
            arrays = {name: np.zeros(1) for name in c.signals}
            c.bind(arrays)
            one = Measurement(dt=dt, robot=robot, mode=mode, actuator=acts[i])
            for name in ("v_r", "omega_r", "v_ref_rate", "omega_ref_rate"):
                if getattr(m, name) is not None:
                    setattr(one, name, float(getattr(m, name)[i]))
            c.reset(one)
            singles.append(c)
            records.append(arrays)
            ms.append(one)
        batch.reset(m)
        assert not batch.limited.any()
        cmd = np.zeros((2, n))
        for j, values in enumerate(inputs):
            applied = np.clip(cmd, -limits, limits) * _slip(j, n)
            values = {**values, "tau_r_applied": applied[0], "tau_l_applied": applied[1]}
            for name, arr in values.items():
                getattr(m, name)[:] = arr
            tau_r, tau_l = batch.compute(m)
            for i, c in enumerate(singles):
                for name, arr in values.items():
                    setattr(ms[i], name, float(arr[i]))
                want = c.compute(ms[i])
                assert (float(tau_r[i]), float(tau_l[i])) == want, (j, i)
                c.record(0)
                for name in c.signals:
                    assert batch.arrays[name][i] == records[i][name][0], (name, j, i)
                t_r, t_l = records[i]["tau_r_demand"][0], records[i]["tau_l_demand"][0]
                outside = max(abs(t_r), abs(t_l)) > limits[i]
                assert batch.limited[i] == outside, (j, i)
                limited[i] += outside
            # a mask of the runs the fit changed (bool: usable to index the runs)
            assert np.arange(n)[batch.limited].tolist() == [
                i for i in range(n) if max(abs(batch.t_r[i]), abs(batch.t_l[i])) > limits[i]
            ]
            cmd = np.array([tau_r, tau_l])
    return batch, limited / (episodes * len(inputs))


@pytest.mark.parametrize("anti_windup", ["conditional", "back-calculation"])
@pytest.mark.parametrize("mode", ["velocity", "trajectory"])
def test_each_run_is_its_single_aware_controller_bit_for_bit(anti_windup, mode):
    runs = _runs(anti_windup, mode)
    _, frac = _drive(runs, _inputs(24, len(runs), mode, seed=11))
    # the limits bind on some steps of the limited runs and not on others (both branches)
    assert all(0.1 < f < 1.0 for f in frac[:3]) or all(f > 0.1 for f in frac[:2]), frac
    assert frac[3] == 0.0


def test_a_batch_of_one_run_and_of_one_allocation():
    # and scale runs with limits of at most 1 N m (always limited here)
    small = [(0.5, "scale"), (1.0, "scale"), (3.0, "per-wheel")]
    for cases in ([CASES[0]], [(3.0, "per-wheel"), (4.0, "per-wheel")], CASES[:2], small):
        runs = _runs("back-calculation", cases=cases)
        _drive(runs, _inputs(12, len(runs), "velocity", seed=12), episodes=1)


def test_make_batch_controller_picks_the_paper_batch_for_none():
    runs = _runs("conditional")
    plain = [replace(sc, controller=presets.get("paper-velocity").controller) for sc in runs]
    m = BatchMeasurement(4, dt=runs[0].control_dt, robots=ROBOTS, mode="velocity")
    assert type(BA.make_batch_controller(plain, ROBOTS, m)) is PaperBatch
    assert type(BA.make_batch_controller(runs, ROBOTS, m)) is BA.AwareBatch


def _atan_witness(c: float, k: float) -> float | None:
    """An x at which ``c + k atan(x)`` differs with NumPy's arctan from the C library's, None
    if none among these (this platform's two agree)."""
    x = np.random.default_rng(0).normal(0.0, 1.0, 20000)
    c_lib = np.array([math.atan(v) for v in x.tolist()])
    diff = np.flatnonzero(c + k * np.arctan(x) != c + k * c_lib)
    return float(x[diff[0]]) if diff.size else None


@pytest.mark.parametrize("anti_windup", ["none", "conditional"])
def test_exact_selects_the_c_library_s_arctan_default_numpy_s(anti_windup):
    """make_batch_controller and AwareBatch pass ``exact`` on to the law (default False:
    NumPy's arctan), seen at a pose error where NumPy's last bit differs."""
    runs = _runs("conditional", "trajectory")[:2]
    if anti_windup == "none":
        runs = [replace(sc, controller=presets.get("paper-circle").controller) for sc in runs]
    k1 = runs[1].tracking.rho[0] * (2.0 / math.pi)
    x = _atan_witness(runs[1].reference.v, k1)
    if x is None:
        pytest.skip("NumPy's arctan equals the C library's at every x tried here")
    m = BatchMeasurement(2, dt=runs[0].control_dt, robots=ROBOTS[:2], mode="trajectory")
    m.v_r[:] = [sc.reference.v for sc in runs]
    m.omega_r[:] = [sc.reference.omega for sc in runs]
    m.x_e[:] = [0.3, x]
    m.y_e[:] = [0.1, 0.4]
    m.theta_e[:] = [0.2, 0.0]  # cos 0 = 1: v_c = v_r + k1 atan(x_e)
    batches = [
        BA.make_batch_controller(runs, ROBOTS[:2], m),
        BA.make_batch_controller(runs, ROBOTS[:2], m, exact=True),
    ]
    if anti_windup != "none":
        batches += [BA.AwareBatch(runs, ROBOTS[:2], m), BA.AwareBatch(runs, ROBOTS[:2], m, True)]
    numpy_v = m.v_r[1] + k1 * np.arctan(x)
    c_v = m.v_r[1] + k1 * math.atan(x)
    assert numpy_v != c_v
    for b, want in zip(batches, [numpy_v, c_v] * 2, strict=False):
        b.reset(m)
        b.compute(m)
        assert b.arrays["v_ref"][1] == want

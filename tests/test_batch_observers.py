"""The vectorized observers (wmr.batch.observers): each run of a batch is its single observer
(wmr.control.observers, built by make_observer) bit for bit, for runs with different inertias and
bandwidths in one batch, on both channels; plus the closed forms of a constant disturbance
and the registry's and the builder's errors."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from wmr.batch import observers as BO
from wmr.control.observers import FirstOrderDOB, fused_step, make_observer
from wmr.errors import ConfigError
from wmr.scenario.params import ObserverParams, RobotParams

DT = 0.01
KINDS = ["dob", "none", "tde", "eso"]

# four robots that differ in both inertias (a mix-up of runs or channels changes the numbers)
ROBOTS = [
    RobotParams(m_v=9.0, m_w=5.0, r=0.052, R=0.153),
    RobotParams(m_v=10.5, m_w=4.0, r=0.052, R=0.153),
    RobotParams(m_v=7.25, m_w=6.5, r=0.052, R=0.153),
    RobotParams(m_v=12.0, m_w=3.0, r=0.052, R=0.153),
]


def _scenarios(kind: str) -> list:
    """Four runs' (observer, plugin_path), the bandwidths different per run and channel."""
    return [
        SimpleNamespace(
            observer=ObserverParams(
                kind=kind, gamma=(4.0 + 3 * i, 9.0 - i), eso_bandwidth=(30.0 + 5 * i, 45.0 - 4 * i)
            ),
            plugin_path=(),
        )
        for i in range(4)
    ]


def _inputs(k: int, n: int, seed: int):
    """Random channel forces and velocity errors, (k + 1, n): every run gets its own."""
    rng = np.random.default_rng(seed)
    return rng.normal(0.0, 2.0, (k + 1, n)), rng.normal(0.0, 0.5, (k + 1, n))


@pytest.mark.parametrize("channel", [0, 1])
@pytest.mark.parametrize("kind", KINDS)
def test_each_run_is_its_single_observer_bit_for_bit(kind, channel):
    """reset at e'(0), then steps with random tau and e': the estimate of run i equals the
    single observer's of run i (same operations, same order: bit for bit), and the reset
    writes the single observer's first estimate, 0, over whatever the output held."""
    scs, n, k = _scenarios(kind), len(ROBOTS), 40
    batch = BO.make_batch_observer(scs, ROBOTS, channel, DT)
    singles = [
        make_observer(sc.observer, channel, r.inertia[channel], DT)
        for sc, r in zip(scs, ROBOTS, strict=True)
    ]
    steps = [fused_step(o) for o in singles]
    tau, de = _inputs(k, n, seed=7 + channel)
    out = np.full(n, np.nan)
    batch.reset(de[0], out)
    for i, o in enumerate(singles):
        o.reset(float(de[0, i]))
        assert out[i] == o.estimate(float(de[0, i])) == 0.0
    for j in range(1, k + 1):
        batch.step(tau[j - 1], de[j - 1], de[j], out)
        want = [
            step(float(tau[j - 1, i]), float(de[j - 1, i]), float(de[j, i]))
            for i, step in enumerate(steps)
        ]
        assert out.tolist() == want, j
    # a second reset restarts every state: the same sequence again gives the same estimates
    first = []
    batch.reset(de[0], out)
    for j in range(1, 4):
        batch.step(tau[j - 1], de[j - 1], de[j], out)
        first.append(out.copy())
    again = BO.make_batch_observer(scs, ROBOTS, channel, DT)
    again.reset(de[0], out)
    for j in range(1, 4):
        again.step(tau[j - 1], de[j - 1], de[j], out)
        assert np.array_equal(out, first[j - 1])


def _constant_disturbance(batch, delta, k):
    """The channel ``m e'' = tau - delta`` with a constant delta per run, held at a constant
    e' = 0.1 by tau = delta (so every step's mean disturbance is delta): the estimates of
    ``batch`` over k steps, (k, n)."""
    n = len(delta)
    de = np.full(n, 0.1)
    out = np.empty(n)
    batch.reset(de, out)
    got = []
    for _ in range(k):
        batch.step(delta, de, de, out)
        got.append(out.copy())
    return np.array(got)


def test_constant_disturbances_are_estimated_by_the_closed_forms():
    """A constant delta, different per run: the DOB's estimate is delta (1 - a^k), a =
    exp(-gamma dt) (delta_hat_{k+1} = a delta_hat_k + (1 - a) dbar_k, dbar = delta); the
    TDE's is delta from the first step on; the ESO's settles on delta (inputs held: its ZOH
    form is exact, and its fixed point is z2 = tau); none's is 0."""
    delta = np.array([0.7, -1.3, 2.1, -0.4])
    k = 300
    steps = np.arange(1, k + 1)[:, None]
    gamma = np.array([4.0 + 3 * i for i in range(4)])

    def run(kind):
        return _constant_disturbance(
            BO.make_batch_observer(_scenarios(kind), ROBOTS, 0, DT), delta, k
        )

    # the xi-form carries g m e' (3.5-15) beside delta_hat: its rounding (~2e-15 a step)
    # decays at a; measured 1.4e-14, 1e-12 allows 70x
    want = delta * (1.0 - np.exp(-gamma * DT) ** steps)
    np.testing.assert_allclose(run("dob"), want, rtol=0, atol=1e-12)
    # tau - (m / dt) (e' - e'_prev) with e' unchanged: delta itself
    assert np.array_equal(run("tde"), np.broadcast_to(delta, (k, 4)))
    eso = run("eso")
    # poles at -30..-45 rad/s: after 3 s the transient is below exp(-90); what remains is
    # rounding (measured 1.4e-14; 1e-12 allows 70x)
    np.testing.assert_allclose(eso[-1], delta, rtol=0, atol=1e-12)
    assert np.all(np.abs(eso[2] - delta) > 1e-2 * np.abs(delta))  # not at once: a low-pass
    assert not run("none").any()


def test_has_batch_form_and_the_registry():
    for kind in KINDS:
        assert BO.has_batch_form(kind)
    assert not BO.has_batch_form("mypkg.obs:Mine") and not BO.has_batch_form("DOB")
    assert BO.BATCH_OBSERVERS.names == ("dob", "none", "tde", "eso")
    with pytest.raises(ConfigError) as info:
        BO.BATCH_OBSERVERS.factory("bogus")
    assert str(info.value) == (
        "observer.kind: 'bogus' is not one of 'dob', 'none', 'tde', 'eso' or "
        "'package.module:ClassName'"
    )


def test_runs_that_share_an_observer_are_built_once_and_a_subclass_is_refused(monkeypatch):
    """Runs with equal observer settings and inertia share one single observer (built once,
    from make_observer with the run's channel, inertia, dt and plugin path); an observer of
    a subclass of the built-in (not a form this module copies) is a TypeError."""
    calls = []
    real = BO.make_observer

    def spy(params, channel, m, dt, path=()):
        calls.append((params.kind, channel, m, dt, path))
        return real(params, channel, m, dt, path)

    monkeypatch.setattr(BO, "make_observer", spy)
    sc = SimpleNamespace(observer=ObserverParams(kind="dob", gamma=(5.0, 7.0)), plugin_path=("p",))
    robots = [ROBOTS[0], ROBOTS[1], ROBOTS[0], ROBOTS[0]]
    batch = BO.make_batch_observer([sc] * 4, robots, 1, DT)
    assert calls == [("dob", 1, 5.0, DT, ("p",)), ("dob", 1, 4.0, DT, ("p",))]
    assert isinstance(batch, BO.DobBatch)
    out = np.empty(4)
    de = np.array([0.1, 0.2, 0.3, 0.4])
    batch.reset(de, out)
    batch.step(np.ones(4), de, de, out)
    want = []
    for i, r in enumerate(robots):
        o = FirstOrderDOB(r.m_w, DT, 7.0)
        o.reset(float(de[i]))
        want.append(o.step(1.0, float(de[i]), float(de[i])))
    assert out.tolist() == want

    class Sub(FirstOrderDOB):
        pass

    monkeypatch.setattr(
        BO, "make_observer", lambda params, channel, m, dt, path=(): Sub(m, dt, 5.0)
    )
    with pytest.raises(TypeError, match=r"^observer\.kind 'dob': unexpected observer class$"):
        BO.make_batch_observer([sc, sc], ROBOTS[:2], 0, DT)


@pytest.mark.parametrize("kind", KINDS)
def test_a_batch_of_one_run_and_mismatched_lengths(kind):
    """One run is a batch too (its single observer); runs and robots of different numbers
    are a programming error, refused (zip(strict=True)), never silently truncated."""
    sc = _scenarios(kind)[2]
    batch = BO.make_batch_observer([sc], [ROBOTS[2]], 0, DT)
    single = make_observer(sc.observer, 0, ROBOTS[2].m_v, DT)
    out = np.empty(1)
    batch.reset(np.array([0.2]), out)
    single.reset(0.2)
    batch.step(np.array([1.5]), np.array([0.2]), np.array([0.25]), out)
    assert out.tolist() == [fused_step(single)(1.5, 0.2, 0.25)]
    with pytest.raises(ValueError, match="zip"):
        BO.make_batch_observer(_scenarios(kind)[:2], ROBOTS[:3], 0, DT)

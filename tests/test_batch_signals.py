"""wmr.batch.signals: the disturbances of N runs on arrays of N.

Each run's ``d, F1, F2`` equal its single run's
(:meth:`wmr.scenario.disturbances.ChannelSignal.eval` of its own specs) bit for bit: the same terms,
summed in the same order with the same operations, for batches whose runs differ in every number a
batch may vary (amplitudes, frequencies, phases, switching times, with and without an end), at times
before, exactly at and after every switching instant; the structure (:func:`layout`) and its words
(:func:`describe`) are checked against what each spec is made of.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from wmr.batch.signals import BatchChannel, batch_channels, channel_terms, describe, layout
from wmr.scenario import disturbances as D
from wmr.scenario import presets
from wmr.scenario.disturbances import ChannelSignal, split_channels

INF = math.inf


def _batch(runs: list[tuple], channel: str = "v") -> BatchChannel:
    """The BatchChannel of ``runs`` (each a tuple of specs) on ``channel``."""
    per_run = [channel_terms(specs, channel) for specs in runs]
    first = split_channels(runs[0])[0 if channel == "v" else 1]
    return BatchChannel(per_run, first)


def _eval(ch: BatchChannel, t: float):
    n = ch.n
    d, f1, f2 = np.full(n, np.nan), np.full(n, np.nan), np.full(n, np.nan)
    ch.eval(t, d, f1, f2)
    return d, f1, f2


def _assert_runs(runs: list[tuple], times, channel: str = "v") -> BatchChannel:
    """Every run's (d, F1, F2) at every time, in the batch, is its single run's, bit for bit
    (``eval`` into arrays, and ``shared``, where it is set, for every run)."""
    ch = _batch(runs, channel)
    singles = [split_channels(specs)[0 if channel == "v" else 1] for specs in runs]
    for t in times:
        d, f1, f2 = _eval(ch, t)
        for i, single in enumerate(singles):
            want = single.eval(t)
            assert (d[i], f1[i], f2[i]) == want, (t, i)
            if ch.shared is not None:
                assert ch.shared.eval(t) == want, (t, i)
    return ch


# --- channel_terms, layout, describe --------------------------------------------------------


def test_channel_terms_are_the_spec_terms_of_that_channel_in_order():
    sin_v = D.Sinusoid("v", 0.5, 2.0, 30.0)
    step_v = D.Step("v", 0.2, time=0.5, end=1.5)
    ramp_w = D.Ramp("omega", 0.3, time=0.25, end=0.75)
    const_v = D.Constant("v", -0.1)
    specs = (sin_v, ramp_w, step_v, const_v)
    w = 2.0 * math.pi * 2.0
    assert channel_terms(specs, "v") == (
        ((0.5, w, math.radians(30.0)),),
        ((0.2, 0.5, 0), (-0.2, 1.5, 0), (-0.1, 0.0, 0)),
    )
    assert channel_terms(specs, "omega") == ((), ((0.3, 0.25, 1), (-0.3, 0.75, 1)))
    # a sinusoid and a constant have no end: nothing is appended for them
    assert channel_terms((sin_v,), "v") == (((0.5, w, math.radians(30.0)),), ())
    assert channel_terms((const_v,), "v") == ((), ((-0.1, 0.0, 0),))
    assert channel_terms((), "v") == ((), ())


@pytest.mark.parametrize("kind", [D.Step, D.Ramp])
def test_a_switched_term_without_an_end_gets_a_switch_off_at_infinity(kind):
    spec = kind("omega", 0.4, time=0.3)
    deg = 0 if kind is D.Step else 1
    assert channel_terms((spec,), "omega") == ((), ((0.4, 0.3, deg), (-0.4, INF, deg)))
    assert channel_terms((spec,), "v") == ((), ())


def test_layout_counts_sines_and_lists_switched_degrees_per_channel():
    specs = (
        D.Random("v", 0.2, components=3),
        D.Step("v", 0.1, time=0.2),
        D.Ramp("v", 0.1, time=0.2, end=0.4),
        D.Sinusoid("omega", 0.15, 10.0, 90.0),
    )
    assert layout(specs) == ((3, (0, 0, 1, 1)), (1, ()))
    assert layout(()) == ((0, ()), (0, ()))
    assert layout((D.Constant("omega", 1.0),)) == ((0, ()), (0, (0,)))


def test_describe_names_each_channel_s_terms_in_words():
    assert describe(((1, (0, 0)), (0, ()))) == "v: 1 sine term, 2 step terms; omega: none"
    assert describe(((2, (1,)), (0, (0, 1, 1)))) == (
        "v: 2 sine terms, 1 ramp term; omega: 1 step term, 2 ramp terms"
    )
    assert describe(((0, ()), (0, ()))) == "v: none; omega: none"


# --- BatchChannel against ChannelSignal, bit for bit ----------------------------------------

TIMES = (0.0, 0.1, 0.25, 0.3, 0.5, 0.75, 1.0, 1.5, 2.0, 3.7)


def test_sinusoids_of_different_frequency_phase_and_amplitude_are_each_run_s():
    runs = [
        (D.Sinusoid("v", 0.1 * (i + 1), 1.0 + 0.7 * i, 30.0 * i), D.Sinusoid("v", 0.3, 5.0))
        for i in range(4)
    ]
    ch = _assert_runs(runs, TIMES)
    assert ch.shared is None and not ch.zero and ch.n == 4


def test_sinusoids_of_one_frequency_and_phase_differing_in_amplitude_are_each_run_s():
    # one frequency and phase: the scalar trig branch, amplitudes per run
    runs = [(D.Sinusoid("v", a, 3.0, 45.0),) for a in (0.5, -0.25, 2.0)]
    ch = _assert_runs(runs, TIMES)
    assert ch.shared is None
    # one phase but frequencies per run, and one frequency but phases per run: the array branch
    _assert_runs([(D.Sinusoid("v", 0.5, f, 45.0),) for f in (3.0, 4.0)], TIMES)
    _assert_runs([(D.Sinusoid("v", 0.5, 3.0, p),) for p in (45.0, 10.0)], TIMES)


def test_sinusoid_antiderivatives_are_the_closed_forms():
    # A sin(w t + p): F1 = -A cos(w t + p) / w, F2 = -A sin(w t + p) / w^2 (exact formulas,
    # evaluated with the same operations: equal floats)
    amps, freqs, phases = (0.5, -1.5), (2.0, 7.0), (0.0, 60.0)
    runs = [(D.Sinusoid("v", a, f, p),) for a, f, p in zip(amps, freqs, phases, strict=True)]
    ch = _batch(runs)
    for t in (0.0, 0.3, 1.1):
        d, f1, f2 = _eval(ch, t)
        for i, (a, f, p) in enumerate(zip(amps, freqs, phases, strict=True)):
            w, phi = 2.0 * math.pi * f, math.radians(p)
            arg = w * t + phi
            assert d[i] == a * math.sin(arg)
            assert f1[i] == -a * math.cos(arg) / w
            assert f2[i] == -a * math.sin(arg) / (w * w)


def test_steps_with_switching_times_per_run_are_each_run_s_at_every_instant():
    runs = [
        (D.Step("v", 0.2, time=0.25, end=0.75), D.Step("v", -0.1, time=1.0)),
        (D.Step("v", -0.4, time=0.5, end=1.5), D.Step("v", 0.3, time=0.3)),
        (D.Step("v", 1.0, time=0.3, end=1.0), D.Step("v", 0.0, time=0.1)),
    ]
    _assert_runs(runs, TIMES)


def test_ramps_with_switching_times_per_run_are_each_run_s_at_every_instant():
    runs = [
        (D.Ramp("v", 0.2, time=0.25, end=0.75), D.Ramp("v", -0.1, time=1.0)),
        (D.Ramp("v", -0.4, time=0.5, end=1.5), D.Ramp("v", 0.3, time=0.3)),
    ]
    _assert_runs(runs, TIMES)


def test_one_switching_time_with_amplitudes_per_run_is_each_run_s():
    # the scalar branch: one t0, amplitudes (or slopes) per run
    for kind in (D.Step, D.Ramp):
        runs = [(kind("omega", a, 0.5, 1.5), D.Constant("omega", a)) for a in (0.2, -0.7)]
        _assert_runs(runs, TIMES, "omega")


def test_step_and_ramp_closed_forms_before_at_and_after_switching():
    # c (t - t0)^deg from t0: a step c has F1 = c tau, F2 = c tau^2 / 2; a ramp c tau has
    # F1 = c tau^2 / 2, F2 = c tau^3 / 6; 0 before t0, and a step is on at t0 itself
    # (tau = t - t0 is exact here; the products in the module's order give these floats)
    for t0s in ((0.5, 0.5), (0.5, 0.25)):  # one switching time, then one per run
        steps = [(D.Step("v", 2.0, time=t0),) for t0 in t0s]
        ramps = [(D.Ramp("v", 3.0, time=t0),) for t0 in t0s]
        for t in (0.0, 0.25, 0.5, 1.5):
            d, f1, f2 = _eval(_batch(steps), t)
            d_r, f1_r, f2_r = _eval(_batch(ramps), t)
            for i, t0 in enumerate(t0s):
                tau = max(t - t0, 0.0)
                on = 2.0 if t >= t0 else 0.0
                assert (d[i], f1[i], f2[i]) == (on, 2.0 * tau, tau * tau), (t, i)
                assert (d_r[i], f1_r[i], f2_r[i]) == (3.0 * tau, 1.5 * tau**2, tau**3 / 2), (t, i)


def test_a_mix_of_every_term_is_each_run_s():
    runs = [
        (
            D.Sinusoid("omega", 0.1 * (i + 1), 5.0 + i, 30.0 * i),
            D.Step("omega", 0.05 * (i + 1), time=0.5 + 0.25 * i, end=None if i % 2 else 1.5),
            D.Sinusoid("omega", 0.15, 10.0, 90.0),
            D.Ramp("omega", 0.2 - 0.1 * i, time=0.25, end=1.0),
            D.Sinusoid("v", 1.0, 1.0),  # another channel: left out
        )
        for i in range(4)
    ]
    ch = _assert_runs(runs, TIMES, "omega")
    assert ch.shared is None


def test_every_run_with_the_same_terms_shares_the_first_run_s_channel_signal():
    specs = (D.Sinusoid("v", 0.3, 4.0, 10.0), D.Step("v", 0.2, time=0.5, end=1.0))
    runs = [specs, specs, tuple(specs)]
    per_run = [channel_terms(s, "v") for s in runs]
    first = ChannelSignal(specs)
    ch = BatchChannel(per_run, first)
    assert ch.shared is first and not ch.zero
    _assert_runs(runs, TIMES)  # eval into arrays gives the same numbers too


@pytest.mark.parametrize(
    "other",
    [
        (D.Sinusoid("v", 0.31, 4.0, 10.0), D.Step("v", 0.2, time=0.5, end=1.0)),  # amplitude
        (D.Sinusoid("v", 0.3, 4.5, 10.0), D.Step("v", 0.2, time=0.5, end=1.0)),  # frequency
        (D.Sinusoid("v", 0.3, 4.0, 11.0), D.Step("v", 0.2, time=0.5, end=1.0)),  # phase
        (D.Sinusoid("v", 0.3, 4.0, 10.0), D.Step("v", 0.25, time=0.5, end=1.0)),  # amplitude
        (D.Sinusoid("v", 0.3, 4.0, 10.0), D.Step("v", 0.2, time=0.6, end=1.0)),  # time
    ],
)
def test_one_number_differing_in_one_run_is_not_shared(other):
    specs = (D.Sinusoid("v", 0.3, 4.0, 10.0), D.Step("v", 0.2, time=0.5, end=1.0))
    for runs in ([specs, other], [other, specs], [specs, specs, other]):
        ch = _assert_runs(runs, TIMES)
        assert ch.shared is None


def test_a_channel_without_terms_is_zero_and_not_shared():
    runs = [(D.Sinusoid("v", 0.3, 4.0),), (D.Sinusoid("v", 0.3, 4.0),)]
    ch = _batch(runs, "omega")
    assert ch.zero and ch.shared is None and ch.n == 2
    d, f1, f2 = _eval(ch, 0.7)
    assert d.tolist() == f1.tolist() == f2.tolist() == [0.0, 0.0]
    assert not _batch(runs, "v").zero
    assert not _batch([(D.Constant("v", 0.0),)] * 2).zero  # a zero term is still a term


def test_eval_overwrites_its_outputs():
    ch = _batch([(D.Step("v", 0.5, time=0.2),), (D.Step("v", 0.25, time=0.4),)])
    d, f1, f2 = np.full(2, 7.0), np.full(2, 7.0), np.full(2, 7.0)
    ch.eval(0.1, d, f1, f2)
    assert d.tolist() == f1.tolist() == f2.tolist() == [0.0, 0.0]


def test_batch_channels_are_the_v_and_omega_channels_of_the_scenarios():
    base = presets.get("paper-velocity")
    scenarios = [
        replace(
            base,
            disturbances=(
                D.Sinusoid("omega", 0.15 * (i + 1), 10.0, 90.0),
                D.Step("v", 0.1, time=0.2 + 0.1 * i),
            ),
        )
        for i in range(3)
    ]
    d_v, d_w = batch_channels(scenarios)
    assert d_v.n == d_w.n == 3
    for t in (0.1, 0.3, 0.45):
        got_v, got_w = _eval(d_v, t), _eval(d_w, t)
        for i, sc in enumerate(scenarios):
            sig_v, sig_w = split_channels(sc.disturbances)
            assert tuple(x[i] for x in got_v) == sig_v.eval(t)
            assert tuple(x[i] for x in got_w) == sig_w.eval(t)
    # the same terms on one channel in every run: the first run's own signal is shared
    same = [replace(sc, disturbances=scenarios[0].disturbances) for sc in scenarios]
    d_v, d_w = batch_channels(same)
    for ch, t in ((d_v, 0.35), (d_w, 0.35)):
        assert ch.shared is not None
        assert ch.shared.eval(t) == tuple(x[0] for x in _eval(ch, t))


def test_a_batch_of_one_run_is_that_run_s():
    specs = (D.Sinusoid("v", 0.3, 4.0, 10.0), D.Ramp("v", 0.2, time=0.5, end=1.0))
    ch = _assert_runs([specs], TIMES)
    assert ch.n == 1 and ch.shared is not None
    sc = replace(presets.get("paper-velocity"), disturbances=specs)
    d_v, d_w = batch_channels([sc])
    assert d_v.shared.eval(0.7) == split_channels(specs)[0].eval(0.7) and d_w.zero


def test_describe_refuses_a_layout_of_other_than_two_channels():
    with pytest.raises(ValueError):
        describe(((1, ()),))
    with pytest.raises(ValueError):
        describe(((1, ()), (0, ()), (0, ())))


def test_eval_allocates_no_array_of_n():
    # the hot path writes into preallocated arrays (``out=``): evaluating 4096 runs allocates
    # well under one float array of them (32 KiB). What it does allocate: the loop's floats
    # and tuples (~100 B each) and NumPy's cast buffer for a step's bool mask into floats
    # (one byte a run: measured 5.3 KB peak in all); half an array (16 KiB) separates the two
    import tracemalloc

    n = 4096
    runs = [
        (
            D.Sinusoid("v", 0.1 + 1e-4 * i, 2.0 + 1e-3 * i, 0.01 * i),
            D.Step("v", 0.2, time=0.5 + 1e-4 * i),
            D.Ramp("v", 0.2, time=0.25 + 1e-4 * i),
        )
        for i in range(n)
    ]
    ch = _batch(runs)
    d, f1, f2 = np.empty(n), np.empty(n), np.empty(n)
    ch.eval(0.1, d, f1, f2)
    tracemalloc.start()
    try:
        for t in (0.3, 0.6):
            ch.eval(t, d, f1, f2)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert peak < 8 * n // 2, peak

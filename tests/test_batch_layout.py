"""wmr.batch.layout: the structure of a run's disturbance (:func:`layout`) and its words
(:func:`describe`), checked against what each spec is made of; each channel's terms
(:func:`channel_terms`) in ChannelSignal's order."""

from __future__ import annotations

import math

import pytest

from wmr.batch.layout import channel_terms, describe, layout
from wmr.scenario import disturbances as D

INF = math.inf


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


def test_describe_refuses_a_layout_of_other_than_two_channels():
    with pytest.raises(ValueError):
        describe(((1, ()),))
    with pytest.raises(ValueError):
        describe(((1, ()), (0, ()), (0, ())))

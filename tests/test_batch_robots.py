"""wmr.batch.robots: the robots of a batch, patched or compiled.

Each :class:`Variant` is its single run's robot: the nominal parameters of its own compiled
model (:func:`wmr.model.reduced_inertia`, as :func:`wmr.plants.nominal_robot` computes them)
and, bit for bit, the values of exactly the model fields its compiled model differs in from
the first run's, for robots with different masses and frictions in one batch. A patch is
used only where the first robot of its set of differing fields showed that it reproduces the
compiler; every other robot is compiled (counted by ``compiled``).
"""

from __future__ import annotations

import copy
import functools
from dataclasses import replace

import mujoco
import numpy as np
import pytest
from mujoco import batch as mjb

from wmr.batch.robots import (
    PATCHED,
    RobotModels,
    Variant,
    differing,
    field_values,
    fields_differing,
    same_model,
)
from wmr.errors import ConfigError
from wmr.model import RobotSpec, compile_scene, reduced_inertia
from wmr.plants import nominal_robot

BASE = RobotSpec()


@functools.cache
def _compiled(spec):
    """The reference: ``spec`` compiled (once per test session; never modified)."""
    return compile_scene(spec)


def _assert_is_compiled(got: Variant, spec, base_model, compiled=None) -> None:
    """``got`` is what compiling ``spec`` gives (``compiled``; default: compile_scene's): its
    nominal robot, and exactly the model fields that differ from the base model, with the
    compiled values, bit for bit."""
    if compiled is None:
        compiled = _compiled(spec)
        assert got.robot == nominal_robot(spec)
    assert got.robot == reduced_inertia(compiled)
    assert sorted(got.fields) == fields_differing(base_model, compiled)
    for name, values in got.fields.items():
        assert np.array_equal(values, field_values(compiled, name)), name


def test_differing_names_the_spec_fields_that_differ_in_field_order():
    other = replace(BASE, wheel_friction=0.5, target_m_v=10.0, wheel_radius=0.06)
    assert differing(BASE, other) == ("wheel_radius", "target_m_v", "wheel_friction")
    assert differing(other, BASE) == ("wheel_radius", "target_m_v", "wheel_friction")
    assert differing(BASE, replace(BASE)) == ()
    assert {"target_m_v", "target_m_w", "wheel_friction"} == PATCHED


def test_field_values_reads_model_and_option_fields_as_mujoco_batch_names_them():
    m = compile_scene(BASE)
    assert field_values(m, "body_mass") is not None
    assert np.array_equal(field_values(m, "body_mass"), m.body_mass)
    assert field_values(m, "opt.timestep") == m.opt.timestep == 0.001
    assert np.array_equal(field_values(m, "opt.gravity"), m.opt.gravity)


def test_fields_differing_lists_exactly_the_batch_fields_that_differ_sorted():
    a = compile_scene(BASE)
    assert fields_differing(a, copy.copy(a)) == []
    b = copy.copy(a)
    b.geom_friction[0, 0] += 0.25
    b.opt.timestep = 0.002
    b.body_mass[1] += 1.0
    assert fields_differing(a, b) == ["body_mass", "geom_friction", "opt.timestep"]
    assert set(fields_differing(a, b)) <= set(mjb.MODEL_FIELDS)


def test_models_of_different_sizes_are_a_one_line_error():
    a = compile_scene(BASE)
    loaded = compile_scene(replace(BASE, payload_mass=1.0))  # one more body
    with pytest.raises(ConfigError) as info:
        fields_differing(a, loaded)
    assert str(info.value) == (
        "robot: the runs' robots compile to models of different sizes; a batch needs one structure"
    )


def test_same_model_compares_every_array_and_every_option():
    a = compile_scene(BASE)
    assert same_model(a, compile_scene(BASE)) and same_model(a, copy.copy(a))
    names = [n for n in dir(a) if not n.startswith("_") and isinstance(getattr(a, n), np.ndarray)]
    assert "body_mass" in names and "tex_data" in names
    b = copy.copy(a)
    b.tex_data[0] = a.tex_data[0] ^ 1  # a texel: not a per-simulation (batch) field
    assert not same_model(a, b) and fields_differing(a, b) == []
    c = copy.copy(a)
    c.opt.impratio = 2.0 * a.opt.impratio
    assert not same_model(a, c)
    d = copy.copy(a)
    d.body_mass[-1] += 1e-12
    assert not same_model(a, d)


def test_the_first_robot_is_known_or_compiled_once():
    robot = nominal_robot(BASE)
    known = RobotModels(compile_scene, BASE, base_robot=robot)
    got = known.variant(BASE)
    assert got == Variant(robot, {}, None) and known.compiled == 0  # nothing compiled
    assert known.variant(replace(BASE)) is got and known.compiled == 0  # cached
    fresh = RobotModels(compile_scene, BASE)
    got = fresh.variant(BASE)
    assert fresh.compiled == 1 and got.fields == {} and got.model is fresh.base
    assert got.robot == robot
    assert fresh.base is fresh.base and fresh.compiled == 1  # compiled once


def test_robots_of_one_patched_set_are_patched_after_the_first_is_compiled():
    models = RobotModels(compile_scene, BASE, base_robot=nominal_robot(BASE))
    specs = [
        replace(BASE, target_m_v=m, wheel_friction=f)
        for m, f in ((10.0, 0.5), (8.25, 0.3), (11.5, 0.9))
    ]
    first = models.variant(specs[0])
    assert models.compiled == 2  # the base, and the first of its set (to check the patch)
    assert first.model is not None and same_model(first.model, _compiled(specs[0]))
    later = [models.variant(s) for s in specs[1:]]
    assert models.compiled == 2 and all(v.model is None for v in later)  # patched
    for spec, got in zip(specs, [first, *later], strict=True):
        _assert_is_compiled(got, spec, models.base)  # (a later patch leaves earlier ones)
    assert models.variant(specs[1]) is later[0] and models.compiled == 2
    # the base model itself is never patched
    assert same_model(models.base, _compiled(BASE))
    assert models.variant(BASE).fields == {}


@pytest.mark.parametrize(
    "change",
    [
        {"target_m_v": 10.5},
        {"target_m_w": 0.7},
        {"wheel_friction": 0.4},
        {"target_m_v": 9.5, "target_m_w": 0.6, "wheel_friction": 0.8},  # every patched field
    ],
)
def test_each_patched_field_is_the_compiled_one(change):
    models = RobotModels(compile_scene, BASE)
    first = replace(BASE, **change)
    later = replace(BASE, **{k: 1.1 * v for k, v in change.items()})
    models.variant(first)
    got = models.variant(later)
    assert models.compiled == 2 and got.model is None
    _assert_is_compiled(got, later, models.base)
    assert got.fields  # the robot does differ from the base


def test_each_set_of_patched_fields_is_checked_on_its_own():
    models = RobotModels(compile_scene, BASE)
    mass = [replace(BASE, target_m_v=m) for m in (9.5, 10.0)]
    friction = [replace(BASE, wheel_friction=f) for f in (0.5, 0.6)]
    both = [replace(BASE, target_m_v=m, wheel_friction=0.5) for m in (9.5, 10.0)]
    counts = []
    for spec in (mass[0], friction[0], mass[1], friction[1], both[0], both[1]):
        got = models.variant(spec)
        counts.append(models.compiled)
        _assert_is_compiled(got, spec, models.base)
    # the base, then the first of each set compiled; the second of each set patched
    assert counts == [2, 3, 3, 3, 4, 4]


def test_a_robot_differing_in_another_field_is_compiled_every_time():
    models = RobotModels(compile_scene, BASE)
    specs = [replace(BASE, wheel_radius=r) for r in (0.06, 0.065)]
    specs.append(replace(BASE, wheel_radius=0.06, target_m_v=10.0))  # partly patchable
    # where no payload is carried its position changes no array of the model, so the patch
    # would reproduce the compiled model: still not a patched field, compiled every time
    specs += [replace(BASE, payload_position=(x, 0.1)) for x in (0.05, 0.07)]
    for k, spec in enumerate(specs):
        got = models.variant(spec)
        assert models.compiled == 2 + k and got.model is not None
        assert same_model(got.model, _compiled(spec))
        _assert_is_compiled(got, spec, models.base)


def test_a_patch_that_misses_what_the_compiler_does_is_not_used():
    def compile_tinted(spec):  # a "compiler" that also derives a colour from the mass
        m = compile_scene(spec)
        m.geom_rgba[0, 0] = spec.target_m_v / 100.0
        return m

    models = RobotModels(compile_tinted, BASE)
    specs = [replace(BASE, target_m_v=m) for m in (10.0, 11.0, 12.0)]
    for k, spec in enumerate(specs):
        got = models.variant(spec)
        # each compiled: the patch (mass and inertia only) is not the compiled model
        assert models.compiled == 2 + k and got.model is not None
        assert same_model(got.model, compile_tinted(spec))
        assert got.robot == reduced_inertia(compile_tinted(spec))
    # friction patches still reproduce this compiler: that set is patched
    f = [replace(BASE, wheel_friction=x) for x in (0.5, 0.6)]
    models.variant(f[0])
    got = models.variant(f[1])
    assert models.compiled == 5 and got.model is None
    _assert_is_compiled(got, f[1], models.base, compile_tinted(f[1]))


def test_a_patched_model_steps_as_the_compiled_one():
    # the patch is a model MuJoCo can step: one step from rest on the floor, bit for bit
    spec = replace(BASE, target_m_v=10.0, wheel_friction=0.6)
    later = replace(BASE, target_m_v=8.5, wheel_friction=0.45)
    models = RobotModels(compile_scene, BASE)
    models.variant(spec)
    got = models.variant(later)
    patched = copy.copy(models.base)
    for name, values in got.fields.items():
        if name.startswith("opt."):
            setattr(patched.opt, name[4:], values)
        else:
            getattr(patched, name)[...] = values
    compiled = _compiled(later)
    states = []
    for m in (patched, compiled):
        d = mujoco.MjData(m)
        mujoco.mj_step(m, d)
        states.append(np.concatenate([d.qpos, d.qvel]))
    assert np.array_equal(states[0], states[1])

"""The compiled models of a batch's robots: one per distinct ``[robot]``, as its single run
compiles it, without compiling every one.

A single run compiles the MJCF of its :class:`~wmr.model.RobotSpec` (~0.1 s): on MuJoCo as its
plant, on the ideal plant for its nominal parameters (:func:`wmr.plants.nominal_robot`). A
sweep over the robot's mass or friction would spend most of its time compiling. A robot that
differs from the batch's first only in :data:`PATCHED` fields is therefore made by *patching*
a copy of the first one's compiled model (the chassis' mass, COM and inertia from the spec's
own mass budget, the tyres' friction) and running ``mj_setConst`` for what MuJoCo derives from
them. Whether a patch reproduces the compiler is checked, not assumed: for each set of patched
fields the first robot with that set is also compiled and every array of the two models
compared; if any differs, the robots with that set are compiled. Any other difference is
compiled.
"""

from __future__ import annotations

import copy
from dataclasses import fields

import mujoco
import numpy as np

from wmr import model as M

#: RobotSpec fields a patch may change (the rest compile).
PATCHED = frozenset({"target_m_v", "target_m_w", "wheel_friction"})


def differing(a, b) -> tuple[str, ...]:
    """Names of the RobotSpec fields in which ``a`` and ``b`` differ."""
    return tuple(f.name for f in fields(a) if getattr(a, f.name) != getattr(b, f.name))


def _patched(base: mujoco.MjModel, spec) -> mujoco.MjModel:
    m = copy.copy(base)
    names = M._names_for(m)
    c = m.body(names.chassis).id
    m.body_mass[c] = spec.chassis_mass
    m.body_ipos[c] = (spec.chassis_com_x, 0.0, 0.0)
    m.body_inertia[c] = spec.chassis_inertia
    for g in (names.wheel_right_geom, names.wheel_left_geom):
        m.geom_friction[m.geom(g).id, 0] = spec.wheel_friction
    mujoco.mj_setConst(m, mujoco.MjData(m))
    return m


def same_model(a: mujoco.MjModel, b: mujoco.MjModel) -> bool:
    """Every array of two models (and every option) equal, bit for bit."""
    for name in dir(a):
        if name.startswith("_"):
            continue
        x = getattr(a, name, None)
        if isinstance(x, np.ndarray) and not np.array_equal(x, getattr(b, name)):
            return False
    for name in dir(a.opt):
        if not name.startswith("_"):
            x = getattr(a.opt, name)
            if not callable(x) and not np.array_equal(np.asarray(x),
                                                      np.asarray(getattr(b.opt, name))):
                return False
    return True


class RobotModels:
    """``model(spec)``: the compiled model of a robot spec, as ``compile(spec)`` gives it, made
    by compiling or by a checked patch of the first spec's model (module docstring)."""

    def __init__(self, compile_fn, base_spec):
        self._compile = compile_fn
        self.base_spec = base_spec
        self.base = compile_fn(base_spec)
        self._models = {base_spec: self.base}
        self._patch_ok: dict[tuple[str, ...], bool] = {}
        self.compiled = 1  # how many compiles (for tests and the docs)

    def _compiled(self, spec) -> mujoco.MjModel:
        self.compiled += 1
        return self._compile(spec)

    def model(self, spec) -> mujoco.MjModel:
        """The model of ``spec`` (shared between equal specs: copy it before editing)."""
        found = self._models.get(spec)
        if found is not None:
            return found
        diff = differing(self.base_spec, spec)
        if not set(diff) <= PATCHED:
            out = self._compiled(spec)
        elif diff not in self._patch_ok:
            out = self._compiled(spec)
            self._patch_ok[diff] = same_model(out, _patched(self.base, spec))
        elif self._patch_ok[diff]:
            out = _patched(self.base, spec)
        else:
            out = self._compiled(spec)
        self._models[spec] = out
        return out

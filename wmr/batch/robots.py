"""The robots of a batch: per distinct ``[robot]``, its nominal parameters and the fields in
which its compiled model differs from the first run's, as its single run compiles it, without
compiling every one.

A single run compiles the MJCF of its :class:`~wmr.model.RobotSpec` (~0.1 s): on MuJoCo as its
plant, on the ideal plant for its nominal parameters (:func:`wmr.plants.nominal_robot`, the
reduced inertias of the compiled model). A sweep over the robot's mass or friction would spend
its time compiling. A robot that differs from the batch's first only in :data:`PATCHED` fields
is therefore made by *patching* the first one's compiled model (the chassis' mass, COM and
inertia from the spec's own mass budget, the tyres' friction) and running ``mj_setConst`` for
what MuJoCo derives from them. That a patch reproduces the compiler is checked, not assumed:
for each set of patched fields the first robot with that set is also compiled and every array
of the two models compared (a mismatch: the robots with that set are compiled); the fields the
compiled one differs in are the fields every later patch of that set provides. Any other
difference is compiled.

From them, each run's plant: :func:`ideal_robots` (the ideal plant's robots) and
:func:`mujoco_plants` (a :class:`~wmr.plants.mujoco.MujocoPlant` per run, runs of one robot and
actuator sharing a model).
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, fields, replace

import mujoco
import numpy as np
from mujoco import batch as mjb

from wmr import model as M
from wmr.errors import ConfigError
from wmr.scenario.params import RobotParams

#: RobotSpec fields a patch may change (the rest compile).
PATCHED = frozenset({"target_m_v", "target_m_w", "wheel_friction"})


def differing(a, b) -> tuple[str, ...]:
    """Names of the RobotSpec fields in which ``a`` and ``b`` differ."""
    return tuple(f.name for f in fields(a) if getattr(a, f.name) != getattr(b, f.name))


def field_values(m: mujoco.MjModel, name: str) -> np.ndarray:
    """Model field ``name`` as ``mujoco.batch`` names it (``opt.<name>`` for options)."""
    return np.asarray(getattr(m.opt, name[4:]) if name.startswith("opt.") else getattr(m, name))


def fields_differing(a: mujoco.MjModel, b: mujoco.MjModel) -> list[str]:
    """The per-simulation model fields (``mujoco.batch.MODEL_FIELDS``) in which b differs."""
    out = []
    for name in sorted(mjb.MODEL_FIELDS):
        x, y = field_values(a, name), field_values(b, name)
        if x.shape != y.shape:
            raise ConfigError(
                "robot: the runs' robots compile to models of different sizes; "
                "a batch needs one structure"
            )
        if not np.array_equal(x, y):
            out.append(name)
    return out


def same_model(a: mujoco.MjModel, b: mujoco.MjModel) -> bool:
    """Every array of two models (and every option) equal, bit for bit."""
    for name in dir(a):
        x = getattr(a, name, None) if not name.startswith("_") else None
        if isinstance(x, np.ndarray) and not np.array_equal(x, getattr(b, name)):
            return False
    return not any(
        not np.array_equal(field_values(a, f"opt.{name}"), field_values(b, f"opt.{name}"))
        for name in dir(a.opt)
        if not name.startswith("_") and not callable(getattr(a.opt, name))
    )


@dataclass
class Variant:
    """One robot of a batch: its nominal ``robot``; ``fields``, the model fields (as
    ``mujoco.batch`` names them) in which its model differs from the first run's, with its
    values; ``model``, its own compiled model (None: the first run's, patched)."""

    robot: RobotParams
    fields: dict
    model: mujoco.MjModel | None


class RobotModels:
    """``variant(spec)``: the :class:`Variant` of a robot spec, its model being what
    ``compile_fn(spec)`` compiles (module docstring). ``compiled``: compiles so far."""

    def __init__(self, compile_fn, base_spec, base_robot=None):
        self._compile = compile_fn
        self.base_spec = base_spec
        self._base = None
        self.compiled = 0
        # base_robot: the first spec's nominal robot if known (then its model is compiled only
        # when another spec needs it)
        self._base_robot = base_robot
        self._variants: dict = {}
        self._provides: dict[tuple[str, ...], list[str] | None] = {}
        self._scratch = None  # a copy of the base model that patches write into

    @property
    def base(self) -> mujoco.MjModel:
        """The first spec's compiled model."""
        if self._base is None:
            self._base = self._compile(self.base_spec)
            self.compiled += 1
        return self._base

    def _patch(self, spec) -> mujoco.MjModel:
        if self._scratch is None:
            self._scratch = (copy.copy(self.base),)
            self._scratch += (mujoco.MjData(self._scratch[0]),)
        m, d = self._scratch
        names = M._names_for(m)
        c = m.body(names.chassis).id
        m.body_mass[c] = spec.chassis_mass
        m.body_ipos[c] = (spec.chassis_com_x, 0.0, 0.0)
        m.body_inertia[c] = spec.chassis_inertia
        for g in (names.wheel_right_geom, names.wheel_left_geom):
            m.geom_friction[m.geom(g).id, 0] = spec.wheel_friction
        mujoco.mj_setConst(m, d)
        return m

    def _from_model(self, m: mujoco.MjModel) -> Variant:
        return Variant(
            M.reduced_inertia(m),
            {f: field_values(m, f).copy() for f in fields_differing(self.base, m)},
            m,
        )

    def variant(self, spec) -> Variant:
        found = self._variants.get(spec)
        if found is not None:
            return found
        if spec == self.base_spec:
            if self._base_robot is not None:
                out = Variant(self._base_robot, {}, None)
            else:
                out = Variant(M.reduced_inertia(self.base), {}, self.base)
            self._variants[spec] = out
            return out
        diff = differing(self.base_spec, spec)
        provides = self._provides.get(diff, ()) if set(diff) <= PATCHED else None
        if provides == ():  # the first of its set: compiled, and the patch checked against it
            self.compiled += 1
            out = self._from_model(self._compile(spec))
            ok = same_model(out.model, self._patch(spec))
            self._provides[diff] = sorted(out.fields) if ok else None
        elif provides is not None:
            m = self._patch(spec)
            out = Variant(
                M.reduced_inertia(m), {f: field_values(m, f).copy() for f in provides}, None
            )
        else:
            self.compiled += 1
            out = self._from_model(self._compile(spec))
        self._variants[spec] = out
        return out


def ideal_robots(scenarios):
    """The runs' ideal plants' robots: each run's nominal robot of its compiled MJCF
    (:func:`wmr.plants.nominal_robot`), a robot differing only in patched fields patched."""
    from wmr.model import compile_scene
    from wmr.plants import nominal_robot

    spec0 = scenarios[0].robot
    models = RobotModels(compile_scene, spec0, base_robot=nominal_robot(spec0))
    return [models.variant(sc.robot).robot for sc in scenarios]


def mujoco_plants(scenarios):
    """Each run's :class:`~wmr.plants.mujoco.MujocoPlant` on its robot's model (the scene of
    the first run without its drawn path, which never collides; a robot differing from the
    first only in patched fields patched: :class:`wmr.batch.robots.RobotModels`), and the runs
    whose payload events their plant refuses (those get a plant without them and are rerun
    alone, for the single run's error). Runs of one robot and actuator share one model (each
    its own data: MuJoCo steps many data on one model, which it only reads); a run with payload
    events, which change its model's mass, gets its own copy (copying a model costs ~4 ms)."""
    from wmr.plants.mujoco import MujocoPlant
    from wmr.plants.scene import arena_for, scene_for

    sc0 = scenarios[0]
    arena = replace(arena_for(sc0), path=None)
    models = RobotModels(lambda spec: scene_for(replace(sc0, robot=spec), arena=arena), sc0.robot)
    templates: dict = {}
    shared: dict = {}
    plants, refused = [], []
    for i, sc in enumerate(scenarios):
        v = models.variant(sc.robot)
        template = templates.get(id(v))
        if template is None:
            template = copy.copy(v.model if v.model is not None else models.base)
            for field, values in v.fields.items():
                target = template.opt if field.startswith("opt.") else template
                name = field[4:] if field.startswith("opt.") else field
                if isinstance(getattr(target, name), np.ndarray):
                    getattr(target, name)[...] = values
                else:
                    setattr(target, name, values.item())
            templates[id(v)] = template
        if sc.events:
            model = copy.copy(template)
        else:
            key = (id(v), sc.actuator)
            model = shared.get(key)
            if model is None:
                model = shared[key] = copy.copy(template)
        args = (model, sc.control_dt, sc.disturbances)
        opts = dict(velocity_source=sc.mujoco.velocity_source, actuator=sc.actuator, robot=v.robot)
        try:
            plants.append(MujocoPlant(*args, events=sc.events, **opts))
        except ConfigError:  # its payload events: the single run says so
            plants.append(MujocoPlant(*args, **opts))
            refused.append(i)
    return plants, np.array(refused, dtype=np.int64)

"""The problem of ``wmr identify --model mjcf`` (:mod:`wmr.identify.mjcf`): the registry of the
identifiable MJCF parameters (:data:`PARAMETERS`) and the start scenario's model they are
written to.

**The model.** The scene of a start scenario (:func:`start_scenario`: ``--scenario``, else the
run's own ``scenario.toml``, else the paper robot with the log's geometry), built as
:func:`wmr.plants.scene.scene_for` builds it for the MuJoCo plant, as an ``mujoco.MjSpec``
without its textures (a checker floor and a skybox: 0.1 s of every compile, no physics).
The parameters (:data:`PARAMETERS`): the chassis body's mass and its principal inertia about
z (yaw), the tyres' sliding friction, and, for a voltage log on a DC motor, MuJoCo's
``dcmotor`` constants (its resistance ``R = R_w k_e / k_t`` and motor constant ``K = k_e``,
:mod:`wmr.plants.mujoco_actuators`). Mass, inertia and friction are ``sysid.Parameter``
modifiers of the spec; the motor constants are written to the compiled model after its
actuators are made the scenario's (as the plant does). Initial guesses: the start scenario's
values times ``1 + perturb``; bounds: a factor :data:`BOUND_FACTOR` either side of the
scenario's value.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

from wmr.errors import ConfigError

#: bounds of every parameter: its start scenario's value divided and multiplied by this (a fit
#: beyond a quarter or four times the scenario's robot is another robot, not an identification)
BOUND_FACTOR = 4.0


# --- the parameters ----------------------------------------------------------------------------


def _names():
    from wmr.model import NAMES

    return NAMES


def _tyres(names) -> tuple[str, str]:
    return (names.wheel_right_geom, names.wheel_left_geom)


def wheel_actuators(model) -> tuple[int, int]:
    n = _names()
    return (model.actuator(n.actuator_right).id, model.actuator(n.actuator_left).id)


def _spec_mass(spec, value: float, base) -> None:
    spec.body(_names().chassis).mass = value


def _spec_yaw(spec, value: float, base) -> None:
    # MuJoCo refuses principal inertias that break the triangle inequality (|iz - iy| <= ix <=
    # iz + iy): robot.xml's chassis has ix = iz (its yaw inertia tuned, iy small), so a yaw
    # inertia iz off the start moves the roll inertia ix with it by the least that keeps the
    # body physical (ix the start's, ``base``'s, otherwise; on a flat floor the roll barely
    # moves). The spec keeps what was written last: every value is computed from ``base``.
    body = spec.body(_names().chassis)
    ix0, iy, _ = base.body_inertia[base.body(_names().chassis).id]
    body.inertia = [min(max(ix0, value - iy), value + iy), iy, value]


def _spec_friction(spec, value: float, base) -> None:
    for g in _tyres(_names()):
        geom = spec.geom(g)
        _, torsion, rolling = geom.friction
        geom.friction = [value, torsion, rolling]


def _model_gain(index: int):
    def write(model, value: float) -> None:
        for a in wheel_actuators(model):
            model.actuator_gainprm[a][index] = value

    return write


@dataclass(frozen=True)
class ParameterDef:
    """One identifiable parameter: its unit, the logs it applies to (``"torque"``: a log of
    applied torques, ``"voltage"``: motor voltages on a DC motor), how to read it from a
    compiled model and how to write it (to the spec before compiling, or to the compiled
    model after its actuators are configured)."""

    name: str
    unit: str
    label: str
    logs: tuple[str, ...]
    read: Callable
    spec_write: Callable | None = None
    model_write: Callable | None = None


def _read_body(attr: str, index: int | None = None):
    def read(model) -> float:
        value = getattr(model, attr)[model.body(_names().chassis).id]
        return float(value if index is None else value[index])

    return read


def _read_friction(model) -> float:
    return float(model.geom_friction[model.geom(_names().wheel_right_geom).id][0])


def _read_gain(index: int):
    def read(model) -> float:
        return float(model.actuator_gainprm[wheel_actuators(model)[0]][index])

    return read


#: name -> definition; the registry the fit, the report and fit.json follow in this order
PARAMETERS = {
    p.name: p
    for p in (
        ParameterDef(
            "chassis_mass",
            "kg",
            "chassis body mass",
            ("torque", "voltage"),
            _read_body("body_mass"),
            spec_write=_spec_mass,
        ),
        ParameterDef(
            "chassis_yaw_inertia",
            "kg m^2",
            "chassis yaw inertia (body_inertia z, about its COM)",
            ("torque", "voltage"),
            _read_body("body_inertia", 2),
            spec_write=_spec_yaw,
        ),
        ParameterDef(
            "tyre_friction",
            "-",
            "tyre sliding friction (geom_friction[0], both tyres)",
            ("torque", "voltage"),
            _read_friction,
            spec_write=_spec_friction,
        ),
        ParameterDef(
            "motor_resistance",
            "Ohm",
            "dcmotor resistance R_w k_e / k_t (actuator_gainprm[0])",
            ("voltage",),
            _read_gain(0),
            model_write=_model_gain(0),
        ),
        ParameterDef(
            "motor_constant",
            "V s/rad",
            "dcmotor motor constant k_e (actuator_gainprm[1])",
            ("voltage",),
            _read_gain(1),
            model_write=_model_gain(1),
        ),
    )
}


# --- the problem ---------------------------------------------------------------------------------


def start_scenario(log, scenario=None):
    """The scenario whose robot the fit starts from: ``scenario`` (``--scenario``), else the
    paper robot with the log's wheel radius and half track on an unlimited torque source (as
    :func:`wmr.identify.replay.replay_scenario`)."""
    from wmr.identify import replay

    return replay.replay_scenario(log, scenario)


def _spec_of(scenario):
    """The MjSpec of ``scenario``'s MuJoCo scene, as the plant builds it, without textures."""
    import mujoco

    from wmr import model as M
    from wmr.plants.scene import arena_for

    root = M.build_scene(scenario.robot, arena_for(scenario))
    spec = mujoco.MjSpec.from_string(root.to_xml_string(), assets=root.get_assets())
    for mat in spec.materials:
        mat.textures = [""] * len(mat.textures)
    for tex in list(spec.textures):
        spec.delete(tex)
    if scenario.mujoco.timestep is not None:
        spec.option.timestep = scenario.mujoco.timestep
    return spec


@dataclass(frozen=True, eq=False)
class Problem:
    """A log's identification problem on a start scenario (built by :func:`problem`)."""

    log: object
    scenario: object
    kind: str  # "torque" or "voltage": what the log's commands are
    spec: object
    actuator: object  # the ActuatorSpec the compiled model's wheels get
    names: tuple[str, ...]
    substeps: int
    nominal: dict  # the start scenario's value of each parameter
    base_model: object = field(repr=False)

    def build(self, params) -> object:
        """sysid's ``BuildModelFn``: the spec with ``params`` applied, compiled, its wheel
        actuators made :attr:`actuator`, the motor constants written."""
        import mujoco
        from mujoco import sysid

        from wmr.plants.mujoco_actuators import configure_wheel_actuators

        model = sysid.apply_param_modifiers(params, self.spec)
        configure_wheel_actuators(model, wheel_actuators(model), self.actuator)
        for name in self.names:
            write = PARAMETERS[name].model_write
            if write is not None:
                write(model, float(params[name].value[0]))
        mujoco.mj_setConst(model, mujoco.MjData(model))
        return model


def problem(log, scenario=None, params: tuple[str, ...] | None = None) -> Problem:
    """Check ``log`` against the start scenario (:func:`start_scenario`) and set up the fit of
    ``params`` (default: every parameter of :data:`PARAMETERS` the log's kind allows);
    ConfigError (one line) for what cannot be fitted."""
    from wmr.actuators import ActuatorSpec

    sc = start_scenario(log, scenario)
    if log.has_torques:
        kind = "torque"
        # the log's torques are what the motors applied: a torque source replays them exactly
        actuator = ActuatorSpec(kind="torque", torque_limit=math.inf)
    else:
        if sc.actuator.kind != "dc":
            raise ConfigError(
                "u_r: a voltage log is fitted on a DC motor; give --scenario with "
                "[actuator] kind = 'dc'"
            )
        kind = "voltage"
        actuator = sc.actuator
    spec = _spec_of(sc)
    allowed = tuple(n for n, p in PARAMETERS.items() if kind in p.logs)
    if params is None:
        names = allowed
    else:
        for n in params:
            if n not in allowed:
                raise ConfigError(
                    f"params: {n!r} is not one of {', '.join(repr(a) for a in allowed)} "
                    f"(the parameters a {kind} log identifies)"
                )
        if not params or len(set(params)) != len(params):
            raise ConfigError(f"params: expected distinct names among {', '.join(allowed)}")
        names = tuple(n for n in allowed if n in params)
    base = spec.compile()
    from wmr.plants.mujoco_actuators import configure_wheel_actuators

    configure_wheel_actuators(base, wheel_actuators(base), actuator)
    h = float(base.opt.timestep)
    ratio = sc.control_dt / h
    substeps = int(round(ratio))
    if substeps < 1 or abs(ratio - substeps) > 1e-9 * max(1.0, ratio):
        raise ConfigError(
            f"time: the log's sample period {sc.control_dt!r} s is not an integer multiple of "
            f"the physics timestep {h!r} s (set mujoco.timestep in --scenario)"
        )
    nominal = {n: PARAMETERS[n].read(base) for n in names}
    return Problem(log, sc, kind, spec, actuator, names, substeps, nominal, base)


def parameters(prob: Problem, perturb: float = 0.0):
    """The ``sysid.ParameterDict``: initial guess ``nominal (1 + perturb)``, bounds a factor
    :data:`BOUND_FACTOR` either side of ``nominal``."""
    from mujoco import sysid

    if not -1.0 + 1.0 / BOUND_FACTOR < perturb < BOUND_FACTOR - 1.0:
        raise ConfigError(
            f"perturb: {perturb!r} puts the initial guess outside the bounds (the scenario's "
            f"value / {BOUND_FACTOR:g} to x {BOUND_FACTOR:g}); take it in "
            f"({-1.0 + 1.0 / BOUND_FACTOR:g}, {BOUND_FACTOR - 1.0:g})"
        )
    pd = sysid.ParameterDict()
    for name in prob.names:
        value = prob.nominal[name]
        if not value > 0.0:
            raise ConfigError(
                f"{name}: the start scenario's value is {value!r}; the fit needs it > 0"
            )
        spec_write = PARAMETERS[name].spec_write
        pd.add(
            sysid.Parameter(
                name,
                value * (1.0 + perturb),
                value / BOUND_FACTOR,
                value * BOUND_FACTOR,
                modifier=None
                if spec_write is None
                else (lambda spec, p, _w=spec_write: _w(spec, float(p.value[0]), prob.base_model)),
            )
        )
    return pd

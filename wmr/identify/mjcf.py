"""``wmr identify --model mjcf``: the robot's MJCF parameters fitted with MuJoCo's own system
identification toolbox, ``mujoco.sysid``.

mujoco 4.0.1 ships the ``mujoco.sysid`` package, but its dependencies (tabulate, plotly,
jinja2, absl-py, pyyaml, colorama) come only with the extra ``mujoco[sysid]``, which wmr's
optional extra ``identify`` brings (``pip install 'wmr[identify]'``). Without them the
package imports as an empty shell (its ``__init__`` swallows the ModuleNotFoundError), so
availability is judged by its optimizer, not by ``import mujoco.sysid``.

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

**The replay.** The log's wheel commands (applied torques as a ``motor``'s ctrl, or a voltage
log's voltages as the ``dcmotor``'s), held over each sample (zero-order hold, as the loop
does: ``substeps`` physics steps per sample), from the log's first state (the plant's reset:
at rest on the floor at the first pose, with the first ``v`` and ``omega``), rolled out by
``sysid.model_residual`` (``mujoco.rollout``).

**The residual** compares, at every sample after the first, what the log holds with what the
rolled-out state gives: the wheel speeds as the log defines them for a run
(:func:`wmr.identify.log.from_trace`: ``(v +- R omega) / r`` from the body's velocity at P, so
a real robot's encoders differ by the tyre creep), the yaw rate about the body's z axis, and
the pose (x, y of P, unwrapped yaw) if logged; each signal divided by its spread over the
log, so that rad/s and metres weigh alike. ``sysid.optimize`` (MuJoCo's bounded
Levenberg-Marquardt, ``mujoco.minimize``) fits it; ``sysid.calculate_intervals`` gives 95 %
intervals from the Jacobian at the optimum, which assume white measurement noise on the
residual: on a noiseless simulated log the residual is round-off (or model error) and the
intervals say only how well the data pin each parameter down, not an uncertainty.
"""

from __future__ import annotations

import contextlib
import importlib
import io
import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from wmr.errors import ConfigError

EXTRA = "identify"
#: bounds of every parameter: its start scenario's value divided and multiplied by this (a fit
#: beyond a quarter or four times the scenario's robot is another robot, not an identification)
BOUND_FACTOR = 4.0
#: at most this many Levenberg-Marquardt iterations (measured: 4-8 from 30 % off)
MAX_ITERS = 50
#: the finite-difference step of the Jacobian, relative to each parameter's value: MuJoCo's
#: constraint solver converges to ~1e-10 relative, so the default 1.5e-8 (absolute) step would
#: difference solver noise; 1e-6 leaves it six orders below the signal (measured)
FD_STEP = 1e-6
LEVEL = 0.95
#: a signal's spread below this floor [its unit] is taken as the floor (a constant signal)
SPREAD_FLOOR = 1e-6
#: a non-finite residual entry (a diverged rollout) is replaced by this (the optimizer keeps
#: away from it instead of stopping on a NaN)
DIVERGED_RESIDUAL = 1e3
#: a parameter whose 1 % change moves the weighted replay by less than this rms (in signal
#: spreads) is not determined by the log: the measured fits move it by 1e-3 to 1e-2 (mass,
#: yaw inertia) or below 1e-6 (the friction of tyres that never slip)
UNDETERMINED = 1e-5


def sysid_missing() -> str | None:
    """Why ``mujoco.sysid`` cannot be used here (the missing module), or None if it can."""
    try:
        importlib.import_module("mujoco.sysid._src.optimize")
    except ImportError as exc:
        return getattr(exc, "name", None) or str(exc)
    return None


def require() -> None:
    """ConfigError (one line, ``model:``) unless ``--model mjcf`` can run here."""
    missing = sysid_missing()
    if missing is not None:
        raise ConfigError(
            f"model: 'mjcf' needs MuJoCo's sysid extra (missing module {missing!r}): "
            f"pip install 'wmr[{EXTRA}]' (mujoco[sysid]); or use --model reduced"
        )


# --- the parameters ----------------------------------------------------------------------------


def _names():
    from wmr.model import NAMES

    return NAMES


def _tyres(names) -> tuple[str, str]:
    return (names.wheel_right_geom, names.wheel_left_geom)


def _wheel_actuators(model) -> tuple[int, int]:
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
        for a in _wheel_actuators(model):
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
        return float(model.actuator_gainprm[_wheel_actuators(model)[0]][index])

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
        configure_wheel_actuators(model, _wheel_actuators(model), self.actuator)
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

    configure_wheel_actuators(base, _wheel_actuators(base), actuator)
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


# --- the rollout and the residual ------------------------------------------------------------


def _signals(log) -> list[tuple[str, str, np.ndarray]]:
    out = [
        ("wheel_speed_r", "rad/s", log.wheel_speed_r),
        ("wheel_speed_l", "rad/s", log.wheel_speed_l),
        ("gyro_z", "rad/s", log.gyro_z),
    ]
    if log.pose is not None:
        out += list(zip(("x", "y", "theta"), ("m", "m", "rad"), log.pose, strict=True))
    return out


class _Replay:
    """The measured trajectory in sysid's terms and the residual of a rollout against it."""

    def __init__(self, prob: Problem):
        import mujoco
        from mujoco import sysid

        from wmr import model as M

        log, base = prob.log, prob.base_model
        self.prob = prob
        names = M._names_for(base)
        j = M._free_joint(base, names)
        self._qadr = int(base.jnt_qposadr[j])
        self._vadr = int(base.jnt_dofadr[j])
        self._nq = base.nq
        robot = M.reduced_inertia(base)
        r, R = robot.r, robot.R
        x0, y0, th0 = (float(p[0]) for p in log.pose) if log.pose is not None else (0.0,) * 3
        v0, w0 = float(log.v[0]), float(log.omega[0])
        self._th0 = th0
        # the plant's reset (wmr.plants.mujoco.MujocoPlant.reset): at rest on the floor
        qpos = M.initial_qpos(base, x0, y0, th0)
        qvel = np.zeros(base.nv)
        qvel[self._vadr : self._vadr + 6] = (v0 * math.cos(th0), v0 * math.sin(th0), 0, 0, 0, w0)
        qvel[base.jnt_dofadr[base.joint(names.wheel_right_joint).id]] = (v0 + w0 * R) / r
        qvel[base.jnt_dofadr[base.joint(names.wheel_left_joint).id]] = (v0 - w0 * R) / r
        initial = sysid.create_initial_state(base, qpos, qvel)
        a, b = (log.tau_r, log.tau_l) if log.has_torques else (log.u_r, log.u_l)
        ctrl = np.zeros((len(log.t), base.nu))
        ar, al = _wheel_actuators(base)
        ctrl[:, ar], ctrl[:, al] = a, b
        s = prob.substeps
        h = float(base.opt.timestep)
        # zero-order hold: sample k's command over its s physics steps; the rollout drops the
        # last row (sysid: no measurement follows it)
        ctrl = np.repeat(ctrl, s, axis=0)
        times = log.t[0] + h * np.arange(len(ctrl))
        control = sysid.TimeSeries(times, ctrl, sysid.TimeSeries.compute_all_control_mapping(base))
        # state row i is after physics step i + 1: sample k (k >= 1) is row k s - 1
        self._rows = s * np.arange(1, len(log.t)) - 1
        sig = _signals(log)
        self.signal_names = [n for n, _, _ in sig]
        self.units = [u for _, u, _ in sig]
        data = np.column_stack([y[1:] for _, _, y in sig])
        self._scale = np.array(
            [max(float(np.sqrt(np.mean((y - y.mean()) ** 2))), SPREAD_FLOOR) for _, _, y in sig]
        )
        self.mapping = {
            n: (sysid.SignalType.CustomObs, np.array([i])) for i, n in enumerate(self.signal_names)
        }
        self.measured = sysid.TimeSeries(log.t[1:], data, self.mapping)
        self.trajectory = sysid.SystemTrajectory(
            model=base, control=control, sensordata=self.measured, initial_state=initial, state=None
        )
        self._r, self._R = log.wheel_radius, log.half_track
        self._mj = mujoco

    def predict(self, state: np.ndarray) -> np.ndarray:
        """The logged signals from a rollout's state rows (time, qpos, qvel, ...)."""
        st = state[self._rows]
        qpos = st[:, 1 : 1 + self._nq]
        qvel = st[:, 1 + self._nq :]
        qa, va = self._qadr, self._vadr
        qw, qx, qy, qz = (qpos[:, qa + 3 + i] for i in range(4))
        # the body's x axis (heading) from its quaternion; v: P's velocity along it (the
        # velocimeter at P); omega: the body-frame yaw rate (the gyro at P)
        hx = 1.0 - 2.0 * (qy * qy + qz * qz)
        hy = 2.0 * (qx * qy + qw * qz)
        hz = 2.0 * (qx * qz - qw * qy)
        v = hx * qvel[:, va] + hy * qvel[:, va + 1] + hz * qvel[:, va + 2]
        w = qvel[:, va + 5]
        cols = [(v + self._R * w) / self._r, (v - self._R * w) / self._r, w]
        if self.prob.log.pose is not None:
            yaw = np.arctan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))
            raw0 = math.remainder(self._th0, 2.0 * math.pi)
            theta = np.unwrap(np.concatenate([[raw0], yaw]))[1:] + (self._th0 - raw0)
            cols += [qpos[:, qa], qpos[:, qa + 1], theta]
        return np.column_stack(cols)

    def modify_residual(self, params, pred, measured, model, return_pred_all, state=None):
        """sysid's ``ModifyResidualFn``: the weighted residual of the rollout ``state``."""
        from mujoco import sysid

        p = self.predict(state)
        res = ((p - self.measured.data) / self._scale).ravel(order="F")
        res = np.where(np.isfinite(res), res, DIVERGED_RESIDUAL)
        ts = sysid.TimeSeries(self.measured.times, p, self.mapping)
        return res, ts, self.measured

    def residual_fn(self, x, params, return_pred_all: bool = False):
        """sysid's residual callable (as :func:`mujoco.sysid.build_residual_fn` returns)."""
        from mujoco import sysid

        res, pred, meas = sysid.model_residual(
            x,
            params,
            self.prob.build,
            self.trajectory,
            modify_residual=self.modify_residual,
            n_threads=1,
            return_pred_all=return_pred_all,
            resample_true=False,
        )
        return [res], pred, meas


# --- the fit ---------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class MjcfFit:
    """The mjcf fit's result (:func:`fit`); dicts by parameter name (:data:`PARAMETERS`).

    Attributes:
        estimate, initial, bounds, half_width: the fitted values, the initial guesses, the
            ``(lower, upper)`` bounds and the 95 % interval half-widths (inf: the data do not
            determine it) [each parameter's unit].
        nominal: the start scenario's values. true: the values of the run's own scenario
            when the fit started from it (None otherwise).
        reduced: the fitted model's reduced inertia (:func:`wmr.model.reduced_inertia`).
        true_reduced: the reduced inertia of the run's robot (None for a CSV log).
        sensitivity: per parameter, the rms change of the weighted residual (in units of the
            signals' spreads) that a 1 % change of it makes at the fit, from the optimizer's
            Jacobian: below :data:`UNDETERMINED` the log does not determine it (the excitation
            does not exercise it: tyre friction in a run that never slips).
        rms: per signal, the rms of the replay minus the log at the start and at the fit
            [the signal's unit]. iterations: of the optimizer.
    """

    name: str
    kind: str
    scenario: str
    perturb: float
    names: tuple[str, ...]
    estimate: dict
    initial: dict
    bounds: dict
    half_width: dict
    nominal: dict
    true: dict | None
    reduced: object
    true_reduced: object | None
    sensitivity: dict
    rms: dict
    units: dict
    iterations: int
    samples: int

    def summary(self) -> dict:
        def num(x):
            return None if not math.isfinite(x) else x

        params = {}
        for n in self.names:
            params[n] = {
                "unit": PARAMETERS[n].unit,
                "estimate": self.estimate[n],
                "initial": self.initial[n],
                "bounds": list(self.bounds[n]),
                "interval_95": [
                    num(self.estimate[n] - self.half_width[n]),
                    num(self.estimate[n] + self.half_width[n]),
                ],
                "scenario": self.nominal[n],
                "sensitivity_1pc": self.sensitivity[n],
                "determined": self.determined(n),
                **({"true": self.true[n]} if self.true is not None else {}),
            }
        red = self.reduced
        return {
            "model": "mjcf",
            "toolbox": "mujoco.sysid",
            "log": self.kind,
            "start_scenario": self.scenario,
            "perturb": self.perturb,
            "level": LEVEL,
            "samples": self.samples,
            "iterations": self.iterations,
            "parameters": params,
            "reduced": {"m_v": red.m_v, "m_w": red.m_w},
            **(
                {
                    "true_reduced": {
                        "m_v": self.true_reduced.m_v,
                        "m_w": self.true_reduced.m_w,
                    }
                }
                if self.true_reduced is not None
                else {}
            ),
            "residual_rms": self.rms,
        }

    def determined(self, name: str) -> bool:
        return self.sensitivity[name] >= UNDETERMINED

    def nominal_toml(self) -> str:
        """The ``[nominal]`` table of the fitted model's reduced inertia."""
        red = self.reduced
        return (
            f"# identified by wmr identify --model mjcf (mujoco.sysid) from {self.name!r}: the\n"
            f"# reduced inertia S^T M S of the fitted MJCF model (wmr.model.reduced_inertia)\n"
            f"[nominal]\nm_v = {red.m_v!r}\nm_w = {red.m_w!r}\n"
        )


def _rms(rep: _Replay, prob: Problem, params) -> dict:
    _, pred, _ = rep.residual_fn(params.as_vector(), params, return_pred_all=True)
    p = pred[0].data
    out = {}
    for i, (n, u) in enumerate(zip(rep.signal_names, rep.units, strict=True)):
        d = p[:, i] - rep.measured.data[:, i]
        out[f"{n} [{u}]"] = float(np.sqrt(np.mean(d * d)))
    return out


def fit(log, scenario=None, perturb: float = 0.0, truth=None, params=None) -> MjcfFit:
    """Fit the MJCF parameters of the start scenario (:func:`start_scenario` of ``scenario``)
    to ``log`` from initial guesses ``perturb`` off (module docstring). ``truth``: the run's
    own scenario when ``log`` is a run's, for the true values (reported when the fit starts
    from it, ``scenario`` None) and the true reduced inertia."""
    from mujoco import sysid

    from wmr import model as M
    from wmr.plants import nominal_robot

    require()
    own = scenario is None and truth is not None
    prob = problem(log, truth if own else scenario, params)
    params = parameters(prob, perturb)
    rep = _Replay(prob)
    before = _rms(rep, prob, params)
    x0 = params.as_vector()
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf), contextlib.redirect_stderr(buf):
        opt, result = sysid.optimize(
            params,
            rep.residual_fn,
            optimizer="mujoco",
            verbose=False,
            max_iters=MAX_ITERS,
            output=buf,
            eps=FD_STEP,
            x_scale=np.abs(x0),
        )
    residuals, _, _ = rep.residual_fn(opt.as_vector(), opt)
    if not np.all(np.isfinite(np.concatenate(residuals))) or np.any(
        np.concatenate(residuals) == DIVERGED_RESIDUAL
    ):
        raise ConfigError(
            "model: the fitted MJCF model's replay of the log diverges; check the start "
            "scenario (--scenario) against the robot that wrote the log"
        )
    jac = np.asarray(result.jac)
    _, half = sysid.calculate_intervals(residuals, jac, alpha=1.0 - LEVEL)
    x = opt.as_vector()
    sens = np.linalg.norm(jac, axis=0) * np.abs(x) * 0.01 / math.sqrt(jac.shape[0])
    after = _rms(rep, prob, opt)
    model = prob.build(opt)
    names = prob.names
    est = {n: float(opt[n].value[0]) for n in names}
    true = None
    if own:
        true = dict(prob.nominal)
    iterations = len(result.extras.get("objective", [])) if hasattr(result, "extras") else 0
    return MjcfFit(
        name=log.name,
        kind=prob.kind,
        scenario=prob.scenario.name
        if scenario is not None
        else "the run's own"
        if own
        else "the paper robot",
        perturb=float(perturb),
        names=names,
        estimate=est,
        initial={n: float(params[n].value[0]) for n in names},
        bounds={n: (float(params[n].min_value[0]), float(params[n].max_value[0])) for n in names},
        half_width={n: float(h) for n, h in zip(names, half, strict=True)},
        nominal=dict(prob.nominal),
        true=true,
        reduced=M.reduced_inertia(model),
        true_reduced=nominal_robot(truth.robot) if truth is not None else None,
        sensitivity={n: float(v) for n, v in zip(names, sens, strict=True)},
        rms={k: {"start": before[k], "fit": after[k]} for k in before},
        units={n: PARAMETERS[n].unit for n in names},
        iterations=iterations,
        samples=len(log.t),
    )


__all__ = ["PARAMETERS", "MjcfFit", "fit", "problem", "require", "start_scenario", "sysid_missing"]

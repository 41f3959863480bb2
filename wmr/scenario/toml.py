"""Scenario TOML <-> :class:`~wmr.scenario.types.Scenario`: the key tables, :func:`from_dict`,
:func:`load`, :func:`to_dict` and :func:`dumps` (schema: :mod:`wmr.scenario`,
docs/scenarios.md "Scenario files"); unknown keys are rejected by name.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import fields
from pathlib import Path

from wmr import _validate as V
from wmr.actuators import ActuatorSpec
from wmr.control.plugins import is_plugin, thaw
from wmr.errors import ConfigError
from wmr.model import ArenaSpec, FrictionPatch, Incline, Obstacle, RobotSpec
from wmr.scenario import disturbances as D
from wmr.scenario.params import (
    BASELINE_KINDS,
    ControllerParams,
    Gains,
    ObserverParams,
    TrackingParams,
    check_anti_windup,
)
from wmr.scenario.references import VelocityReference, make_trajectory, trajectory_keys
from wmr.scenario.sensors import SensorSpec
from wmr.scenario.types import (
    MODES,
    InitialState,
    MeasurementNoise,
    MujocoOptions,
    NominalModel,
    PayloadEvent,
    Scenario,
)

_TOP_KEYS = (
    "name",
    "mode",
    "duration",
    "control_dt",
    "record_every",
    "description",
    "plugin_path",
    "actuator",
    "reference",
    "initial",
    "controller",
    "observer",
    "disturbance",
    "robot",
    "mujoco",
    "arena",
    "noise",
    "nominal",
    "sensors",
    "event",
)
_REF_KEYS = {
    "velocity": ("v", "omega", "v_rate", "omega_rate"),
    "trajectory": ("v", "omega", "pose0"),
}
_INIT_KEYS = {"velocity": ("v", "omega", "pose"), "trajectory": ("v", "omega", "pose_error")}
_CTRL_KEYS = {
    "velocity": ("kind", "kp", "kd", "anti_windup", "allocation", "params"),
    "trajectory": ("kind", "kp", "kd", "rho", "law", "anti_windup", "allocation", "params"),
}
# the keys of the paper's controller, which a baseline or plug-in controller.kind does not take
_PAPER_CTRL_KEYS = ("kp", "kd", "rho", "law", "anti_windup", "allocation")
_OBS_KEYS = ("kind", "gamma", "mu", "nu", "eso_bandwidth", "params")
_ROBOT_KEYS = tuple(f.name for f in fields(RobotSpec))
_ACTUATOR_KEYS = tuple(f.name for f in fields(ActuatorSpec))
# keys that moved: a file written before the move gets the new place in its error
_MOVED = {"robot.torque_limit": "actuator.torque_limit"}
_NOISE_KEYS = tuple(f.name for f in fields(MeasurementNoise))
_NOMINAL_KEYS = tuple(f.name for f in fields(NominalModel))
_SENSOR_KEYS = tuple(f.name for f in fields(SensorSpec))
_EVENT_KEYS = tuple(f.name for f in fields(PayloadEvent))
_MUJOCO_KEYS = tuple(f.name for f in fields(MujocoOptions))
_ARENA_KEYS = ("floor_size", "incline", "low_friction_patch", "obstacle")
_INCLINE_KEYS = tuple(f.name for f in fields(Incline))
_PATCH_KEYS = tuple(f.name for f in fields(FrictionPatch))
_OBSTACLE_KEYS = tuple(f.name for f in fields(Obstacle))


def _arena_from(table: dict) -> ArenaSpec:
    _reject_unknown("arena", table, _ARENA_KEYS)
    kw = {}
    if "floor_size" in table:
        kw["floor_size"] = table["floor_size"]
    if "incline" in table:
        inc = _table(table, "incline", "arena")
        _reject_unknown("arena.incline", inc, _INCLINE_KEYS)
        kw["incline"] = Incline(**inc)
    if "low_friction_patch" in table:
        pt = _table(table, "low_friction_patch", "arena")
        _reject_unknown("arena.low_friction_patch", pt, _PATCH_KEYS)
        missing = [k for k in ("x0", "x1", "y0", "y1") if k not in pt]
        if missing:
            raise ConfigError(f"arena.low_friction_patch.{missing[0]}: required")
        kw["low_friction_patch"] = FrictionPatch(**pt)
    obstacles = table.get("obstacle", [])
    if not isinstance(obstacles, list):
        raise ConfigError("arena.obstacle: expected an array of tables ([[arena.obstacle]])")
    obs = []
    for i, o in enumerate(obstacles):
        if not isinstance(o, dict):
            raise ConfigError(f"arena.obstacle[{i}]: expected a table")
        _reject_unknown(f"arena.obstacle[{i}]", o, _OBSTACLE_KEYS)
        if "x" not in o or "y" not in o:
            raise ConfigError(f"arena.obstacle[{i}].x: x and y are required")
        obs.append(Obstacle(**o))
    kw["obstacles"] = tuple(obs)
    return ArenaSpec(**kw)


def _table(data: dict, key: str, where: str = "") -> dict:
    """``data[key]`` (default: an empty table), which must be a table; ``where``: the dotted
    path of ``data`` for the message (``arena`` -> ``arena.incline: expected a table``)."""
    value = data.get(key, {})
    if not isinstance(value, dict):
        field = f"{where}.{key}" if where else key
        raise ConfigError(f"{field}: expected a table, got {type(value).__name__}")
    return value


def _reject_unknown(where: str, table: dict, allowed) -> None:
    for key in table:
        if key not in allowed:
            prefix = f"{where}." if where else ""
            raise ConfigError(f"{prefix}{key}: unknown key; valid keys: {', '.join(allowed)}")


def _controller_from(ctrl: dict):
    """``[controller]`` -> (ControllerParams, the law's params, Gains or None for a baseline
    or plug-in kind): ``[controller.params]`` belongs to whichever of ``kind`` / ``law`` is a
    plug-in."""
    kind = ctrl.get("kind", "paper")
    params = ctrl.get("params", {})
    if not isinstance(params, dict):
        raise ConfigError(f"controller.params: expected a table, got {type(params).__name__}")
    if is_plugin(kind) or kind in BASELINE_KINDS:
        what = "plug-in controller" if is_plugin(kind) else "baseline"
        for key in _PAPER_CTRL_KEYS:
            if key in ctrl:
                raise ConfigError(
                    f"controller.{key}: the {what} {kind!r} takes its "
                    f"settings from [controller.params], not controller.{key}"
                )
        return ControllerParams(kind=kind, params=params), (), None  # no gains of the paper's
    if "kp" not in ctrl or "kd" not in ctrl:
        raise ConfigError("controller.kp: both controller.kp and controller.kd are required")
    law_params = ()
    if params:
        if not is_plugin(ctrl.get("law")):
            raise ConfigError(
                "controller.params: only for a plug-in controller.kind or "
                "controller.law ('package.module:ClassName')"
            )
        law_params = params
    aw = {k: ctrl[k] for k in ("anti_windup", "allocation") if k in ctrl}
    return (ControllerParams(kind=kind, **aw), law_params, Gains(kp=ctrl["kp"], kd=ctrl["kd"]))


def _plugin_path(value, base_dir: Path | None, uses_plugins: bool) -> tuple[str, ...]:
    """``plugin_path`` (directories relative to the scenario file) as absolute paths; for a
    scenario that names a plug-in, by default the scenario file's own directory."""
    if not isinstance(value, list) or not all(isinstance(p, str) and p.strip() for p in value):
        raise ConfigError(f"plugin_path: expected a list of directory names, got {value!r}")
    if base_dir is None:
        return tuple(str(Path(p).resolve()) for p in value)
    dirs = value or (["."] if uses_plugins else [])
    return tuple(str((base_dir / p).resolve()) for p in dirs)


def from_dict(data: dict, base_dir: Path | None = None) -> Scenario:
    """Build a scenario from parsed TOML, naming the offending field on any error.
    ``base_dir``: the directory of the file it came from (plug-ins are imported from there)."""
    if not isinstance(data, dict):
        raise ConfigError("scenario: expected a table at the top level")
    _reject_unknown("", data, _TOP_KEYS)
    for table, key in (k.split(".") for k in _MOVED):
        if isinstance(data.get(table), dict) and key in data[table]:
            raise ConfigError(f"{table}.{key}: moved to {_MOVED[table + '.' + key]}")
    mode = V.choice("mode", data.get("mode", "velocity"), MODES)
    ref, init, ctrl, obs = (
        _table(data, k) for k in ("reference", "initial", "controller", "observer")
    )
    if mode == "velocity":  # trajectory mode: its keys depend on reference.kind
        _reject_unknown("reference", ref, _REF_KEYS[mode])
    elif isinstance(ref.get("file"), str) and base_dir is not None:
        # a CSV path file named relative to the scenario file, as plugin_path is
        ref = {**ref, "file": str((base_dir / ref["file"]).resolve())}
    params = ctrl.get("params")
    if (
        ctrl.get("kind") == "policy"
        and isinstance(params, dict)
        and isinstance(params.get("file"), str)
        and params["file"]
        and base_dir is not None
    ):  # a policy's model file, named relative to the scenario file too
        model = str((base_dir / params["file"]).resolve())
        ctrl = {**ctrl, "params": {**params, "file": model}}
    _reject_unknown("initial", init, _INIT_KEYS[mode])
    _reject_unknown("controller", ctrl, _CTRL_KEYS[mode])
    _reject_unknown("observer", obs, _OBS_KEYS)
    if is_plugin(obs.get("kind")):  # its settings are its params: nothing is ignored
        for key in _OBS_KEYS:
            if key not in ("kind", "params") and key in obs:
                raise ConfigError(
                    f"observer.{key}: the plug-in observer {obs['kind']!r} takes "
                    f"its settings from [observer.params], not observer.{key}"
                )
    act = _table(data, "actuator")
    _reject_unknown("actuator", act, _ACTUATOR_KEYS)
    robot, mj, arena = (_table(data, k) for k in ("robot", "mujoco", "arena"))
    _reject_unknown("robot", robot, _ROBOT_KEYS)
    _reject_unknown("mujoco", mj, _MUJOCO_KEYS)
    noise = _table(data, "noise")
    _reject_unknown("noise", noise, _NOISE_KEYS)
    nominal = _table(data, "nominal")
    _reject_unknown("nominal", nominal, _NOMINAL_KEYS)
    sensors = _table(data, "sensors")
    _reject_unknown("sensors", sensors, _SENSOR_KEYS)
    events = data.get("event", [])
    if not isinstance(events, list):
        raise ConfigError("event: expected an array of tables ([[event]])")
    for i, ev in enumerate(events):
        if not isinstance(ev, dict):
            raise ConfigError(f"event[{i}]: expected a table")
        _reject_unknown(f"event[{i}]", ev, _EVENT_KEYS)
        for key in ("time", "mass"):
            if key not in ev:
                raise ConfigError(f"event[{i}].{key}: required")
    controller, tracking_params, gains = _controller_from(ctrl)
    check_anti_windup(controller, obs.get("kind", "dob"))
    dist = data.get("disturbance", [])
    if not isinstance(dist, list):
        raise ConfigError("disturbance: expected an array of tables ([[disturbance]])")
    try:
        reference = make_trajectory(ref) if mode == "trajectory" else VelocityReference(**ref)
        tracking = TrackingParams(
            **{k: ctrl[k] for k in ("rho", "law") if k in ctrl}, params=tracking_params
        )
        return Scenario(
            name=data.get("name", "scenario"),
            mode=mode,
            duration=data.get("duration", 20.0),
            control_dt=data.get("control_dt", 0.001),
            record_every=data.get("record_every", 1),
            description=data.get("description", ""),
            reference=reference,
            initial=InitialState(**init),
            gains=gains,
            controller=controller,
            actuator=ActuatorSpec(**act),
            plugin_path=_plugin_path(
                data.get("plugin_path", []),
                base_dir,
                any(is_plugin(k) for k in (obs.get("kind"), ctrl.get("kind"), ctrl.get("law"))),
            ),
            observer=ObserverParams(**obs),
            tracking=tracking,
            disturbances=tuple(D.from_dict(e, f"disturbance[{i}]") for i, e in enumerate(dist)),
            robot=RobotSpec(**robot),
            mujoco=MujocoOptions(**mj),
            arena=_arena_from(arena),
            noise=MeasurementNoise(**noise),
            nominal=NominalModel(**nominal),
            sensors=SensorSpec(**sensors),
            events=tuple(PayloadEvent(**ev) for ev in events),
        )
    except TypeError as exc:  # defensive: a dataclass got a key we did not filter
        raise ConfigError(f"scenario: {exc}") from exc


#: Largest scenario file read [bytes]: a scenario is a few kB; this bounds a mistaken
#: ``/dev/zero`` or a huge file to one line instead of an out-of-memory crash.
MAX_FILE_BYTES = 1 << 24


def load(path: str | Path) -> Scenario:
    """Read a scenario TOML file (UTF-8; a leading byte order mark is accepted and dropped)."""
    path = Path(path)
    shown = V.show(str(path), 160)
    try:
        with open(path, "rb") as f:  # a FIFO or a device is read like a file, up to the limit
            raw = f.read(MAX_FILE_BYTES + 1)
    except (OSError, ValueError) as exc:  # ValueError: a NUL byte in the path
        why = getattr(exc, "strerror", None) or " ".join(str(exc).split())
        raise ConfigError(f"scenario: cannot read {shown}: {why}") from None
    if len(raw) > MAX_FILE_BYTES:
        raise ConfigError(
            f"scenario: {shown} is larger than {MAX_FILE_BYTES >> 20} MiB; not a scenario file"
        )
    try:
        # TOML is UTF-8 by specification; editors on Windows may write a BOM in front of it,
        # which TOML does not allow and tomllib reports as "Invalid statement" at 1:1.
        text = raw.decode("utf-8").removeprefix("\ufeff")
    except UnicodeDecodeError as exc:
        raise ConfigError(
            f"scenario: {path.name} is not UTF-8 text ({exc.reason} at byte {exc.start})"
        ) from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"scenario: {path.name} is not valid TOML: {exc}") from exc
    except ValueError as exc:  # an integer of more than 4300 digits: int() refuses it
        why = " ".join(str(exc).split()).split(";")[0]
        raise ConfigError(
            f"scenario: {path.name} holds an integer too long to read ({why})"
        ) from None
    except RecursionError:
        raise ConfigError(f"scenario: {path.name}: arrays or tables nested too deeply") from None
    return from_dict(data, path.resolve().parent)


def to_dict(s: Scenario) -> dict:
    """The resolved scenario as plain data (inverse of :func:`from_dict`)."""
    ref = (
        trajectory_keys(s.reference)
        if s.mode == "trajectory"
        else {f.name: getattr(s.reference, f.name) for f in fields(s.reference)}
    )
    init = {"v": s.initial.v, "omega": s.initial.omega}
    init["pose_error" if s.mode == "trajectory" else "pose"] = (
        s.initial.pose_error if s.mode == "trajectory" else s.initial.pose
    )
    c = s.controller
    if is_plugin(c.kind) or c.kind in BASELINE_KINDS:
        ctrl = {"kind": c.kind, "params": thaw(c.params)}
    else:
        ctrl = {"kp": s.gains.kp, "kd": s.gains.kd}
        if c.kind != ControllerParams().kind:
            ctrl["kind"] = c.kind
        if c.anti_windup != ControllerParams().anti_windup:
            ctrl["anti_windup"] = c.anti_windup
        if c.allocation != ControllerParams().allocation:
            ctrl["allocation"] = c.allocation
        if s.mode == "trajectory":
            ctrl.update(rho=s.tracking.rho, law=s.tracking.law)
            if s.tracking.params:
                ctrl["params"] = thaw(s.tracking.params)
    if is_plugin(s.observer.kind):
        obs = {"kind": s.observer.kind, "params": thaw(s.observer.params)}
    else:
        obs = {
            f.name: getattr(s.observer, f.name)
            for f in fields(s.observer)
            if getattr(s.observer, f.name) is not None and f.name != "params"
        }
    out = {
        "name": s.name,
        "mode": s.mode,
        "duration": s.duration,
        "control_dt": s.control_dt,
        "record_every": s.record_every,
    }
    if s.description:
        out["description"] = s.description
    if s.plugin_path:
        out["plugin_path"] = list(s.plugin_path)
    out.update(
        reference=ref,
        initial=init,
        controller=ctrl,
        observer=obs,
        disturbance=[D.to_dict(d) for d in s.disturbances],
    )
    out["actuator"] = s.actuator.as_dict()
    out["robot"] = _changed(s.robot, RobotSpec())
    out["mujoco"] = _changed(s.mujoco, MujocoOptions())
    arena = {}
    if s.arena.floor_size != ArenaSpec().floor_size:
        arena["floor_size"] = s.arena.floor_size
    if s.arena.incline is not None:
        arena["incline"] = _changed(s.arena.incline, None)
    if s.arena.low_friction_patch is not None:
        arena["low_friction_patch"] = _changed(s.arena.low_friction_patch, None)
    if s.arena.obstacles:
        arena["obstacle"] = [_changed(o, None) for o in s.arena.obstacles]
    out["arena"] = arena
    out["noise"] = _changed(s.noise, MeasurementNoise())
    out["nominal"] = _changed(s.nominal, NominalModel())
    out["sensors"] = _changed(s.sensors, SensorSpec())
    out["event"] = [_changed(e, None) for e in s.events]
    return out


def _changed(obj, default) -> dict:
    """Fields of a dataclass that differ from ``default`` (all non-None fields if None)."""
    return {
        f.name: getattr(obj, f.name)
        for f in fields(obj)
        if getattr(obj, f.name) is not None
        and (default is None or getattr(obj, f.name) != getattr(default, f.name))
    }


_TOML_ESCAPES = {
    "\\": "\\\\",
    '"': '\\"',
    "\b": "\\b",
    "\t": "\\t",
    "\n": "\\n",
    "\f": "\\f",
    "\r": "\\r",
}


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isinf(v):  # TOML has inf (actuator.torque_limit = inf: unlimited)
            return "inf" if v > 0 else "-inf"
        if not math.isfinite(v):
            raise ConfigError(f"scenario: cannot write non-finite value {v!r}")
        return repr(v)
    if isinstance(v, str):
        return (
            '"'
            + "".join(
                _TOML_ESCAPES.get(c) or (f"\\u{ord(c):04x}" if ord(c) < 0x20 or c == "\x7f" else c)
                for c in v
            )
            + '"'
        )
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise TypeError(f"cannot write {type(v).__name__} to TOML")


def dumps(s: Scenario) -> str:
    """The scenario as TOML text that :func:`load` reads back to an equal scenario."""
    data = to_dict(s)
    lines = []
    for key, value in data.items():
        # top-level scalars and arrays of scalars (plugin_path); tables and arrays of tables
        # ([[disturbance]], [[event]]) follow below
        if not isinstance(value, (dict, list)) or (
            isinstance(value, list)
            and not any(isinstance(v, dict) for v in value)
            and key not in ("disturbance", "event")
        ):
            lines.append(f"{key} = {_toml_value(value)}")
    for key in ("reference", "initial", "controller", "observer", "actuator"):
        lines.append(f"\n[{key}]")
        lines += [
            f"{k} = {_toml_value(v)}" for k, v in data[key].items() if not isinstance(v, dict)
        ]
        for sub, table in data[key].items():
            if isinstance(table, dict):
                lines.append(f"\n[{key}.{sub}]")
                lines += [f"{k} = {_toml_value(v)}" for k, v in table.items()]
    for entry in data["disturbance"]:
        lines.append("\n[[disturbance]]")
        lines += [f"{k} = {_toml_value(v)}" for k, v in entry.items()]
    for key in ("robot", "mujoco", "noise", "nominal", "sensors"):
        if data[key]:
            lines.append(f"\n[{key}]")
            lines += [f"{k} = {_toml_value(v)}" for k, v in data[key].items()]
    arena = data["arena"]
    if arena:
        if "floor_size" in arena:
            lines += ["\n[arena]", f"floor_size = {_toml_value(arena['floor_size'])}"]
        for sub in ("incline", "low_friction_patch"):
            if sub in arena:
                lines.append(f"\n[arena.{sub}]")
                lines += [f"{k} = {_toml_value(v)}" for k, v in arena[sub].items()]
        for o in arena.get("obstacle", []):
            lines.append("\n[[arena.obstacle]]")
            lines += [f"{k} = {_toml_value(v)}" for k, v in o.items()]
    for ev in data["event"]:
        lines.append("\n[[event]]")
        lines += [f"{k} = {_toml_value(v)}" for k, v in ev.items()]
    return "\n".join(lines) + "\n"

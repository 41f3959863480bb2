"""Scenarios: TOML round trip, validation messages that name the field, presets, gain design."""

from __future__ import annotations

import math
import re
import tomllib
from dataclasses import replace

import numpy as np
import pytest

from wmr import scenario as S
from wmr.actuators import ActuatorSpec
from wmr.errors import ConfigError
from wmr.model import ArenaSpec, FrictionPatch, Incline, Obstacle, RobotSpec
from wmr.scenario import disturbances as D
from wmr.scenario import presets
from wmr.scenario.params import PAPER_ROBOT, ControllerParams, Gains, ObserverParams, TrackingParams
from wmr.scenario.references import CircleReference, VelocityReference


def _base(mode="velocity"):
    """A minimal valid TOML table."""
    d = {"name": "t", "mode": mode, "duration": 2.0, "controller": {"kp": 1.0, "kd": 1.0}}
    if mode == "trajectory":
        d["reference"] = {"v": 1.0, "omega": 0.5}
    return d


@pytest.mark.parametrize("name", list(presets.PRESETS))
def test_toml_round_trip_every_preset(name):
    sc = presets.get(name)
    text = S.dumps(sc)
    back = S.from_dict(tomllib.loads(text))
    assert back == sc
    assert S.dumps(back) == text  # and the text is a fixed point


def test_load_reads_a_file(tmp_path):
    p = tmp_path / "s.toml"
    p.write_text(S.dumps(presets.get("paper-circle")))
    assert S.load(p) == presets.get("paper-circle")
    with pytest.raises(ConfigError, match="cannot read"):
        S.load(tmp_path / "missing.toml")
    (tmp_path / "bad.toml").write_text("duration = = 3")
    with pytest.raises(ConfigError, match="bad.toml is not valid TOML"):
        S.load(tmp_path / "bad.toml")


def test_toml_round_trip_control_characters_in_strings():
    sc = replace(presets.get("paper-velocity"), description="line one\r\nline two\x01")
    assert S.from_dict(tomllib.loads(S.dumps(sc))) == sc


# --- unknown keys -----------------------------------------------------------------------------


@pytest.mark.parametrize(
    "mode, table, key",
    [
        ("velocity", None, "speed"),
        ("velocity", "reference", "pose0"),  # a trajectory-mode key in velocity mode
        ("trajectory", "reference", "v_rate"),
        ("velocity", "initial", "pose_error"),
        ("trajectory", "initial", "pose"),
        ("velocity", "controller", "rho"),
        ("trajectory", "controller", "gain"),
        ("velocity", "observer", "bandwidth"),
    ],
)
def test_unknown_key_names_the_key(mode, table, key):
    d = _base(mode)
    if table is None:
        d[key] = 1
        where = key
    else:
        d.setdefault(table, {})[key] = 1
        where = f"{table}.{key}"
    with pytest.raises(ConfigError, match=rf"^{re.escape(where)}: unknown key; valid keys: "):
        S.from_dict(d)


def test_unknown_key_in_disturbance_table():
    d = _base()
    d["disturbance"] = [
        {"kind": "constant", "channel": "v", "amplitude": 1.0},
        {"kind": "step", "channel": "v", "amplitude": 1.0, "stop": 3.0},
    ]
    with pytest.raises(ConfigError, match=r"^disturbance\[1\]\.stop: unknown key for kind 'step'"):
        S.from_dict(d)


# --- wrong types and values -------------------------------------------------------------------


@pytest.mark.parametrize(
    "field, value, message",
    [
        ("duration", "10", "duration: expected a number"),
        ("duration", True, "duration: expected a number"),
        ("duration", math.inf, "duration: must be finite"),
        ("duration", math.nan, "duration: must be finite"),
        ("duration", 0.0, "duration: must be > 0"),
        ("duration", -1.0, "duration: must be > 0"),
        ("control_dt", "fast", "control_dt: expected a number"),
        ("control_dt", math.inf, "control_dt: must be finite"),
        ("control_dt", math.nan, "control_dt: must be finite"),
        ("control_dt", 0.0, "control_dt: must be > 0"),
        ("control_dt", -1e-3, "control_dt: must be > 0"),
        # names both fields: either may be the mistake
        (
            "control_dt",
            5.0,
            "duration: 2.0 s is shorter than one control step (control_dt = 5.0 s)",
        ),
        ("record_every", 1.5, "record_every: expected an integer"),
        ("record_every", 0, "record_every: expected an integer >= 1"),
        ("mode", "flying", "mode: 'flying' is not one of 'velocity', 'trajectory'"),
        ("name", "", "name: expected a non-empty string"),
        ("description", 5, "description: expected a string"),
    ],
)
def test_top_level_type_and_value_errors(field, value, message):
    d = _base()
    d[field] = value
    with pytest.raises(ConfigError, match="^" + re.escape(message)):
        S.from_dict(d)


@pytest.mark.parametrize(
    "table, field, value, message",
    [
        ("reference", "v", "fast", "reference.v: expected a number"),
        ("reference", "omega_rate", math.nan, "reference.omega_rate: must be finite"),
        ("initial", "pose", [1.0, 2.0], "initial.pose: expected three numbers"),
        ("initial", "omega", None, "initial.omega: expected a number"),
        ("controller", "kp", [1.0, "x"], "controller.kp[1]: expected a number"),
        ("controller", "kd", -1.0, "controller.kd[0]: must be >= 0"),
        ("observer", "kind", "kalman", "observer.kind: 'kalman' is not one of 'dob', 'none'"),
        ("observer", "gamma", 0.0, "observer.gamma[0]: must be > 0"),
        (
            "observer",
            "eso_bandwidth",
            [1.0, 2.0, 3.0],
            "observer.eso_bandwidth: expected [v, omega]",
        ),
    ],
)
def test_table_type_errors_name_the_field(table, field, value, message):
    d = _base()
    d.setdefault(table, {})[field] = value
    with pytest.raises(ConfigError, match="^" + re.escape(message)):
        S.from_dict(d)


def test_trajectory_table_errors():
    d = _base("trajectory")
    d["controller"]["rho"] = [1.0, 0.0, 1.0]
    with pytest.raises(ConfigError, match=r"^controller\.rho\[1\]: must be > 0"):
        S.from_dict(d)
    d = _base("trajectory")
    d["controller"]["law"] = "pid"
    with pytest.raises(
        ConfigError, match=r"^controller\.law: 'pid' is not one of 'paper', 'kanayama'"
    ):
        S.from_dict(d)
    d = _base("trajectory")
    d["reference"]["pose0"] = [0.0, 0.0]
    with pytest.raises(ConfigError, match=r"^reference\.pose0: expected \[x, y, theta\]"):
        S.from_dict(d)


def test_missing_gains_and_non_table_sections():
    d = _base()
    del d["controller"]["kd"]
    with pytest.raises(
        ConfigError, match=r"^controller\.kp: both controller\.kp and controller\.kd"
    ):
        S.from_dict(d)
    d = _base()
    d["observer"] = 3
    with pytest.raises(ConfigError, match=r"^observer: expected a table"):
        S.from_dict(d)
    d = _base()
    d["disturbance"] = {"kind": "constant"}
    with pytest.raises(ConfigError, match=r"^disturbance: expected an array of tables"):
        S.from_dict(d)
    with pytest.raises(ConfigError, match="top level"):
        S.from_dict([1])


def test_disturbance_kinds_validated():
    d = _base()
    d["disturbance"] = [{"kind": "gust", "channel": "v"}]
    with pytest.raises(
        ConfigError,
        match=r"^disturbance\[0\]\.kind: 'gust' is not one of "
        r"'sinusoid', 'constant', 'step', 'ramp', 'random'",
    ):
        S.from_dict(d)
    d["disturbance"] = [
        {"kind": "sinusoid", "channel": "yaw", "amplitude": 1.0, "frequency_hz": 1.0}
    ]
    # the message names the table: which of several [[disturbance]] entries is wrong
    with pytest.raises(
        ConfigError, match=r"^disturbance\[0\]\.channel: 'yaw' is not one of 'v', 'omega'"
    ):
        S.from_dict(d)
    d["disturbance"] = [{"kind": "random", "channel": "v"}]
    with pytest.raises(ConfigError, match=r"^disturbance\[0\]: kind 'random' needs rms"):
        S.from_dict(d)


def test_unknown_preset_lists_presets():
    with pytest.raises(
        ConfigError,
        match=r"unknown preset 'paper-square'; presets: "
        r"paper-velocity, paper-ramp, paper-circle, "
        r"tuned-velocity, tuned-ramp, tuned-circle",
    ):
        presets.get("paper-square")


def test_with_duration_revalidates():
    sc = presets.get("paper-velocity")
    assert sc.with_duration(3.0).duration == 3.0 and sc.with_duration(3.0).steps == 3000
    with pytest.raises(ConfigError, match="^duration: must be > 0"):
        sc.with_duration(0.0)
    with pytest.raises(ConfigError, match="^duration: .* shorter than one control step"):
        sc.with_duration(1e-4)


def test_paper_presets_match_design_table():
    pv, pr, pc = (presets.get(n) for n in presets.PAPER_PRESETS)
    for sc in (pv, pr):
        assert sc.gains == Gains(kp=(3.5, 3.5), kd=(0.6, 0.6))
        assert sc.observer.gamma == (8.0, 8.0) and sc.observer.kind == "dob"
        assert sc.initial.v == 0.1 and sc.initial.omega == 0.0
    assert (pv.reference.v, pv.reference.omega) == (2.0, 1.0)
    assert (pr.reference.v_rate, pr.reference.omega_rate) == (1.0, 0.5)
    assert pc.gains == Gains(kp=(1.0, 1.0), kd=(0.6, 0.6)) and pc.observer.gamma == (5.0, 5.0)
    assert pc.initial.pose_error == (2.0, 1.0, 0.5)
    assert (pc.reference.v, pc.reference.omega) == (2.0, 1.0)
    assert pc.tracking == TrackingParams(rho=(1.0, 1.0, 1.0), law="paper")


# --- gain design ------------------------------------------------------------------------------


@pytest.mark.parametrize("wn, zeta", [(1.5, 1.0), ((1.5, 1.0), (0.3, 0.7)), (4.0, (2.0, 0.05))])
def test_from_bandwidth_places_the_poles(wn, zeta):
    g = Gains.from_bandwidth(PAPER_ROBOT.inertia, wn=wn, zeta=zeta)
    wn = (wn, wn) if np.isscalar(wn) else wn
    zeta = (zeta, zeta) if np.isscalar(zeta) else zeta
    for i, m in enumerate(PAPER_ROBOT.inertia):
        poles = np.roots([m, g.kd[i], g.kp[i]])
        # Closed-loop poles of m s^2 + kd s + kp: product wn^2, sum -2 zeta wn; np.roots is
        # accurate to ~1e-15 relative except at the double root (zeta = 1), where a rounding
        # of the discriminant splits it by sqrt(eps) ~ 1e-8 (so compare the symmetric functions).
        assert np.prod(poles).real == pytest.approx(wn[i] ** 2, rel=1e-12)
        assert -np.sum(poles).real == pytest.approx(2 * zeta[i] * wn[i], rel=1e-12)
        if zeta[i] < 1:
            p = poles[0]
            assert abs(p) == pytest.approx(wn[i], rel=1e-12)
            assert -p.real / abs(p) == pytest.approx(zeta[i], rel=1e-12)
        assert g.damping_ratio(PAPER_ROBOT.inertia)[i] == pytest.approx(zeta[i], rel=1e-14)
    # Stated damping of the paper's gains (docs/design.md "The velocity loop and its observer":
    # ~0.05).
    zv, zw = Gains(kp=3.5, kd=0.6).damping_ratio(PAPER_ROBOT.inertia)
    assert zv == pytest.approx(0.6 / (2 * math.sqrt(3.5 * 9.0)), rel=1e-15) and zv < 0.06


def test_param_validation_messages():
    with pytest.raises(ConfigError, match=r"^wn\[0\]: must be > 0"):
        Gains.from_bandwidth(PAPER_ROBOT.inertia, wn=0.0)
    with pytest.raises(ConfigError, match=r"^observer\.mu\[1\]: must be > 0"):
        ObserverParams(mu=(1.0, -1.0))


def test_non_utf8_file_is_a_one_line_config_error(tmp_path):
    path = tmp_path / "binary.toml"
    path.write_bytes(b"\xff\xfe name = 1")
    with pytest.raises(ConfigError, match=r"^scenario: binary.toml is not UTF-8 text"):
        S.load(path)


def test_payload_event_after_the_end_of_the_run_is_rejected():
    d = _base()
    d["event"] = [{"kind": "payload", "time": 100.0, "mass": 1.0}]
    with pytest.raises(
        ConfigError, match=r"^event\[0\]\.time: 100.0 s is after the end of the run"
    ):
        S.from_dict(d)


@pytest.mark.parametrize(
    "table, key, value, message",
    [
        ("noise", "seed", -1, r"^noise\.seed: expected an integer >= 0"),
    ],
)
def test_negative_seeds_are_rejected(table, key, value, message):
    d = _base()
    d[table] = {key: value, "v": 0.01}
    with pytest.raises(ConfigError, match=message):
        S.from_dict(d)
    d = _base()
    d["disturbance"] = [{"kind": "random", "channel": "v", "rms": 1.0, "seed": -3}]
    with pytest.raises(ConfigError, match=r"^disturbance\[0\]\.seed: expected an integer >= 0"):
        S.from_dict(d)


def test_python_api_type_errors_name_the_field():
    sc = presets.get("paper-velocity")
    with pytest.raises(ConfigError, match=r"^event\[0\]: expected a PayloadEvent, got dict"):
        replace(sc, events=({"time": 1.0, "mass": 1.0},))
    with pytest.raises(ConfigError, match=r"^gains: expected a Gains"):
        replace(sc, gains=(1.0, 2.0))


def test_tyre_time_constant_needs_two_physics_steps():
    d = _base()
    d["mujoco"] = {"timestep": 0.0025}
    d["control_dt"] = 0.005
    with pytest.raises(ConfigError, match=r"^mujoco\.timestep: robot\.tyre_timeconst"):
        S.from_dict(d)


# --- the parts of a scenario: what each accepts, stores and rejects ---------------------------


def test_initial_state_stores_float_triples():
    init = S.InitialState(v=1, omega=-2, pose=[1, 2, 3], pose_error=(0, 0.5, -1))
    assert (init.v, init.omega) == (1, -2)
    assert init.pose == (1.0, 2.0, 3.0) and init.pose_error == (0.0, 0.5, -1.0)
    assert all(type(x) is float for x in init.pose + init.pose_error)
    assert type(init.pose) is tuple and hash(init) == hash(
        S.InitialState(v=1, omega=-2, pose=(1.0, 2.0, 3.0), pose_error=(0.0, 0.5, -1.0))
    )


def _msg(make) -> str:
    with pytest.raises(ConfigError) as exc:
        make()
    return str(exc.value)


@pytest.mark.parametrize(
    "make, message",
    [
        (lambda: S.InitialState(v=math.nan), "initial.v: must be finite, got nan"),
        (lambda: S.InitialState(omega="a"), "initial.omega: expected a number, got str 'a'"),
        (
            lambda: S.InitialState(pose=[1.0, 2.0]),
            "initial.pose: expected three numbers [x, y, theta], got [1.0, 2.0]",
        ),
        (
            lambda: S.InitialState(pose_error="abc"),
            "initial.pose_error: expected three numbers [x, y, theta], got 'abc'",
        ),
        (
            lambda: S.InitialState(pose_error=(0.0, 0.0, 0.0, 0.0)),
            "initial.pose_error: expected three numbers [x, y, theta], got (0.0, 0.0, 0.0, 0.0)",
        ),
        (
            lambda: S.InitialState(pose=(0.0, 0.0, math.inf)),
            "initial.pose[2]: must be finite, got inf",
        ),
        (
            lambda: S.InitialState(pose_error=(None, 0.0, 0.0)),
            "initial.pose_error[0]: expected a number, got NoneType None",
        ),
        (lambda: S.MeasurementNoise(v=-0.1), "noise.v: must be >= 0, got -0.1"),
        (lambda: S.MeasurementNoise(omega=math.nan), "noise.omega: must be finite, got nan"),
        (lambda: S.MeasurementNoise(seed=1.5), "noise.seed: expected an integer >= 0, got 1.5"),
        (lambda: S.MeasurementNoise(seed=True), "noise.seed: expected an integer >= 0, got True"),
        (lambda: S.MeasurementNoise(seed=-1), "noise.seed: expected an integer >= 0, got -1"),
        (
            lambda: S.PayloadEvent(time=1.0, mass=1.0, kind="drop"),
            "event.kind: 'drop' is not one of 'payload'",
        ),
        (lambda: S.PayloadEvent(time=-1.0, mass=1.0), "event.time: must be >= 0, got -1.0"),
        (lambda: S.PayloadEvent(time=1.0, mass=math.nan), "event.mass: must be finite, got nan"),
        (
            lambda: S.MujocoOptions(velocity_source="gps"),
            "mujoco.velocity_source: 'gps' is not one of 'body', 'encoders'",
        ),
        (lambda: S.MujocoOptions(timestep=0.0), "mujoco.timestep: must be > 0, got 0.0"),
    ],
)
def test_part_validation_message(make, message):
    assert _msg(make) == message


def test_part_boundaries_that_are_accepted():
    assert S.MeasurementNoise(v=0.0, omega=0.0, seed=0) == S.MeasurementNoise()
    assert S.PayloadEvent(time=0.0, mass=-2.0).mass == -2.0  # at t = 0; negative: removed
    assert S.MujocoOptions(timestep=None).timestep is None
    assert S.MujocoOptions(velocity_source="encoders", timestep=0.002).timestep == 0.002


# --- Scenario validation (the Python API: the same checks as the TOML path) -------------------

PV = replace(presets.get("paper-velocity"), duration=20.0)  # control_dt 1 ms


@pytest.mark.parametrize(
    "changes, message",
    [
        ({"name": "   "}, "name: expected a non-empty string, got '   '"),
        ({"name": 5}, "name: expected a non-empty string, got 5"),
        ({"mode": "flying"}, "mode: 'flying' is not one of 'velocity', 'trajectory'"),
        ({"duration": -1.0}, "duration: must be > 0, got -1.0"),
        ({"control_dt": 0.0}, "control_dt: must be > 0, got 0.0"),
        (
            {"control_dt": 20.5},
            "duration: 20.0 s is shorter than one control step (control_dt = 20.5 s)",
        ),
        ({"record_every": True}, "record_every: expected an integer >= 1, got True"),
        ({"record_every": 2.0}, "record_every: expected an integer >= 1, got 2.0"),
        ({"record_every": 0}, "record_every: expected an integer >= 1, got 0"),
        ({"description": 5}, "description: expected a string, got int"),
        (
            {"duration": 20000.0},
            "duration: 20000.0 s at control_dt=0.001 s records 20,000,001 "
            "samples per signal (limit 20,000,000); raise record_every",
        ),
        (
            {"duration": 1e10},
            "duration: 10000000000.0 s at control_dt=0.001 s records 1e+13 "
            "samples per signal (limit 20,000,000); raise record_every",
        ),
        # the count is written out below 10^12 records, in float notation from 10^12 on
        (
            {"duration": 1e11, "control_dt": 1.0},
            "duration: 100000000000.0 s at control_dt=1.0 s "
            "records 100,000,000,001 samples per signal (limit 20,000,000); raise record_every",
        ),
        (
            {"duration": 999999999999.0, "control_dt": 1.0},
            "duration: 999999999999.0 s at "
            "control_dt=1.0 s records 1e+12 samples per signal (limit 20,000,000); "
            "raise record_every",
        ),
        (
            {"duration": 2e12, "control_dt": 1.0},
            "duration: 2000000000000.0 s at control_dt=1.0 s "
            "records 2e+12 samples per signal (limit 20,000,000); raise record_every",
        ),
        (
            {"mode": "trajectory"},
            "reference: mode 'trajectory' needs a trajectory reference "
            "(kind circle, lemniscate, sine, spline, csv: "
            "wmr.scenario.references, wmr.scenario.paths)",
        ),
        ({"reference": CircleReference()}, "reference: mode 'velocity' needs a VelocityReference"),
        (
            {"disturbances": (D.Constant(channel="v", amplitude=1.0), "wind")},
            "disturbance[1]: expected a disturbance spec (sinusoid, constant, step, ramp, random), "
            "got str",
        ),
        (
            {"events": (S.PayloadEvent(time=1.0, mass=1.0), S.PayloadEvent(time=20.5, mass=1.0))},
            "event[1].time: 20.5 s is after the end of the run (duration = 20.0 s)",
        ),
        (
            {"mujoco": S.MujocoOptions(timestep=0.0025), "control_dt": 0.005},
            "mujoco.timestep: robot.tyre_timeconst = 0.004 s needs a timestep <= 0.002 s "
            "(MuJoCo: >= 2 steps)",
        ),
        (
            {"mujoco": S.MujocoOptions(timestep=0.002)},
            "mujoco.timestep: control_dt=0.001 s must be an integer multiple of it, got 0.002 s",
        ),
        (
            {"mujoco": S.MujocoOptions(timestep=0.001), "control_dt": 0.0025},
            "mujoco.timestep: control_dt=0.0025 s must be an integer multiple of it, got 0.001 s",
        ),
    ],
)
def test_scenario_validation_message(changes, message):
    assert _msg(lambda: replace(PV, **changes)) == message


@pytest.mark.parametrize(
    "field, cls",
    [
        ("gains", "Gains"),
        ("observer", "ObserverParams"),
        ("tracking", "TrackingParams"),
        ("initial", "InitialState"),
        ("robot", "RobotSpec"),
        ("mujoco", "MujocoOptions"),
        ("arena", "ArenaSpec"),
        ("noise", "MeasurementNoise"),
        ("controller", "ControllerParams"),
        ("actuator", "ActuatorSpec"),
    ],
)
def test_scenario_parts_are_type_checked(field, cls):
    assert _msg(lambda: replace(PV, **{field: 1})) == f"{field}: expected a {cls}, got int"


def test_scenario_boundaries_that_are_accepted():
    # One control step exactly; the largest trace; an event at the very end of the run.
    assert replace(PV, control_dt=20.0).steps == 1
    assert replace(PV, duration=19999.999).steps == 19_999_999  # 20,000,000 records: the limit
    assert replace(PV, duration=20000.0, record_every=2).steps == 20_000_000
    assert replace(PV, events=(S.PayloadEvent(time=20.0, mass=1.0),)).events[0].time == 20.0
    # The tyre needs two physics steps: 0.002 s is the largest step for tyre_timeconst 4 ms.
    sc = replace(PV, mujoco=S.MujocoOptions(timestep=0.002), control_dt=0.004)
    assert sc.mujoco.timestep == 0.002
    # control_dt equal to the physics step, and multiples off by float rounding only
    # (0.003 / 0.001 = 3.0000000000000004; 0.1 / 0.001000000000005 = 100 - 5e-10, within the
    # documented 1e-9 relative tolerance).
    for dt, ts in ((0.001, 0.001), (0.003, 0.001), (0.1, 0.001000000000005)):
        assert replace(PV, mujoco=S.MujocoOptions(timestep=ts), control_dt=dt).control_dt == dt


def test_scenario_normalizes_sequences_and_orders_events():
    dist = [D.Constant(channel="v", amplitude=1.0)]
    late, early = S.PayloadEvent(time=1.5, mass=1.0), S.PayloadEvent(time=0.5, mass=-1.0)
    sc = replace(PV, disturbances=dist, events=[late, early])
    assert sc.disturbances == tuple(dist) and type(sc.disturbances) is tuple
    assert sc.events == (early, late)  # sorted by time: the plants apply them in order
    hash(sc)  # a frozen scenario of tuples is hashable


def test_with_duration_message():
    assert _msg(lambda: PV.with_duration(-2.0)) == "duration: must be > 0, got -2.0"
    assert PV.with_duration(3.5).steps == 3500 and PV.with_duration(3.5).name == PV.name


# --- from_dict: every key read into its field, the defaults, every table checked --------------


def test_from_dict_defaults():
    assert S.from_dict({"controller": {"kp": 1.0, "kd": 2.0}}) == S.Scenario(
        name="scenario",
        mode="velocity",
        duration=20.0,
        control_dt=0.001,
        record_every=1,
        description="",
        reference=VelocityReference(),
        gains=Gains(kp=1.0, kd=2.0),
    )


FULL = {
    "name": "full",
    "mode": "trajectory",
    "duration": 3.0,
    "control_dt": 0.002,
    "record_every": 3,
    "description": "every table",
    "reference": {"v": 1.5, "omega": -0.5, "pose0": [1.0, 2.0, 0.3]},
    "initial": {"v": 0.2, "omega": 0.1, "pose_error": [0.5, -0.5, 0.1]},
    "controller": {"kp": [2.0, 3.0], "kd": [0.5, 0.7], "rho": [1.0, 2.0, 3.0], "law": "kanayama"},
    "observer": {
        "kind": "eso",
        "gamma": [6.0, 7.0],
        "mu": [1.0, 2.0],
        "nu": [0.5, 0.6],
        "eso_bandwidth": [30.0, 35.0],
    },
    "actuator": {"torque_limit": 2.5},
    "disturbance": [
        {"kind": "step", "channel": "v", "amplitude": 0.5, "time": 1.0},
        {"kind": "sinusoid", "channel": "omega", "amplitude": 0.1, "frequency_hz": 2.0},
    ],
    "robot": {"wheel_mass": 0.3},
    "mujoco": {"velocity_source": "encoders", "timestep": 0.001},
    "arena": {
        "floor_size": [8.0, 6.0],
        "incline": {"angle_deg": 5.0},
        "low_friction_patch": {"x0": 1.0, "x1": 2.0, "y0": -1.0, "y1": 1.0, "mu": 0.2},
        "obstacle": [{"x": 3.0, "y": 1.0}, {"x": -2.0, "y": 0.5, "yaw_deg": 30.0}],
    },
    "noise": {"v": 0.01, "omega": 0.02, "seed": 4},
    "event": [{"time": 2.0, "mass": 1.0}, {"time": 1.0, "mass": 0.5, "kind": "payload"}],
}


def _full_scenario():
    return S.Scenario(
        name="full",
        mode="trajectory",
        duration=3.0,
        control_dt=0.002,
        record_every=3,
        description="every table",
        reference=CircleReference(v=1.5, omega=-0.5, pose0=(1.0, 2.0, 0.3)),
        initial=S.InitialState(v=0.2, omega=0.1, pose_error=(0.5, -0.5, 0.1)),
        gains=Gains(kp=(2.0, 3.0), kd=(0.5, 0.7)),
        tracking=TrackingParams(rho=(1.0, 2.0, 3.0), law="kanayama"),
        observer=ObserverParams(
            kind="eso", gamma=(6.0, 7.0), mu=(1.0, 2.0), nu=(0.5, 0.6), eso_bandwidth=(30.0, 35.0)
        ),
        actuator=ActuatorSpec(torque_limit=2.5),
        disturbances=(
            D.Step(channel="v", amplitude=0.5, time=1.0),
            D.Sinusoid(channel="omega", amplitude=0.1, frequency_hz=2.0),
        ),
        robot=RobotSpec(wheel_mass=0.3),
        mujoco=S.MujocoOptions(velocity_source="encoders", timestep=0.001),
        arena=ArenaSpec(
            floor_size=(8.0, 6.0),
            incline=Incline(angle_deg=5.0),
            low_friction_patch=FrictionPatch(x0=1.0, x1=2.0, y0=-1.0, y1=1.0, mu=0.2),
            obstacles=(Obstacle(x=3.0, y=1.0), Obstacle(x=-2.0, y=0.5, yaw_deg=30.0)),
        ),
        noise=S.MeasurementNoise(v=0.01, omega=0.02, seed=4),
        events=(S.PayloadEvent(time=1.0, mass=0.5), S.PayloadEvent(time=2.0, mass=1.0)),
    )


def test_from_dict_reads_every_table_into_its_field():
    assert S.from_dict(FULL) == _full_scenario()


def test_full_scenario_round_trips_through_toml():
    sc = _full_scenario()
    text = S.dumps(sc)
    assert S.from_dict(tomllib.loads(text)) == sc
    assert S.dumps(S.from_dict(tomllib.loads(text))) == text


def _from(**changes) -> str:
    d = _base()
    for key, value in changes.items():
        d[key] = value
    return _msg(lambda: S.from_dict(d))


def _keys(cls) -> str:
    from dataclasses import fields

    return ", ".join(f.name for f in fields(cls))


@pytest.mark.parametrize(
    "changes, message",
    [
        ({"robot": {"wheel": 1.0}}, f"robot.wheel: unknown key; valid keys: {_keys(RobotSpec)}"),
        ({"observer": 3}, "observer: expected a table, got int"),
        ({"noise": [0.1]}, "noise: expected a table, got list"),
        ({"mujoco": {"dt": 1.0}}, "mujoco.dt: unknown key; valid keys: velocity_source, timestep"),
        ({"noise": {"std": 1.0}}, "noise.std: unknown key; valid keys: v, omega, seed"),
        (
            {"actuator": {"gain": 1.0}},
            f"actuator.gain: unknown key; valid keys: {_keys(ActuatorSpec)}",
        ),
        ({"robot": {"torque_limit": 2.0}}, "robot.torque_limit: moved to actuator.torque_limit"),
        (
            {"observer": {"kind": "dob", "bw": 1.0}},
            "observer.bw: unknown key; valid keys: kind, gamma, mu, nu, eso_bandwidth, params",
        ),
        (
            {"arena": {"size": 1.0}},
            "arena.size: unknown key; valid keys: floor_size, incline, low_friction_patch, "
            "obstacle",
        ),
        (
            {"arena": {"incline": {"steep": 1.0}}},
            f"arena.incline.steep: unknown key; valid keys: {_keys(Incline)}",
        ),
        (
            {"arena": {"low_friction_patch": {"x0": 0.0, "x1": 1.0, "y0": 0.0, "y1": 1.0, "g": 1}}},
            f"arena.low_friction_patch.g: unknown key; valid keys: {_keys(FrictionPatch)}",
        ),
        (
            {"arena": {"low_friction_patch": {"x0": 0.0, "y0": 0.0}}},
            "arena.low_friction_patch.x1: required",
        ),
        (
            {"arena": {"low_friction_patch": {"x0": 0.0, "x1": 1.0, "y0": 0.0}}},
            "arena.low_friction_patch.y1: required",
        ),
        (
            {"arena": {"obstacle": {"x": 1.0}}},
            "arena.obstacle: expected an array of tables ([[arena.obstacle]])",
        ),
        ({"arena": {"obstacle": [{"x": 1.0, "y": 1.0}, 3]}}, "arena.obstacle[1]: expected a table"),
        (
            {"arena": {"obstacle": [{"x": 1.0, "y": 1.0, "z": 1.0}]}},
            f"arena.obstacle[0].z: unknown key; valid keys: {_keys(Obstacle)}",
        ),
        ({"arena": {"obstacle": [{"x": 1.0}]}}, "arena.obstacle[0].x: x and y are required"),
        ({"arena": {"obstacle": [{"y": 1.0}]}}, "arena.obstacle[0].x: x and y are required"),
        ({"event": {"time": 1.0}}, "event: expected an array of tables ([[event]])"),
        ({"event": [3]}, "event[0]: expected a table"),
        (
            {"event": [{"time": 1.0, "mass": 1.0}, {"time": 1.0, "mass": 1.0, "size": 2}]},
            "event[1].size: unknown key; valid keys: time, mass, kind",
        ),
        ({"event": [{"mass": 1.0}]}, "event[0].time: required"),
        ({"event": [{"time": 1.0}]}, "event[0].mass: required"),
        (
            {"controller": {"kd": 1.0}},
            "controller.kp: both controller.kp and controller.kd are required",
        ),
        (
            {"controller": {"kp": 1.0}},
            "controller.kp: both controller.kp and controller.kd are required",
        ),
        (
            {"controller": {"kp": 1.0, "kd": 1.0, "params": [1]}},
            "controller.params: expected a table, got list",
        ),
        (
            {"controller": {"kp": 1.0, "kd": 1.0, "params": {"a": 1}}},
            "controller.params: only for a plug-in controller.kind or controller.law "
            "('package.module:ClassName')",
        ),
        (
            {"controller": {"kind": "pkg.mod:Ctrl", "kp": 1.0}},
            "controller.kp: the plug-in controller 'pkg.mod:Ctrl' takes its settings from "
            "[controller.params], not controller.kp",
        ),
        (
            {"controller": {"kind": "pkg.mod:Ctrl", "anti_windup": "none"}},
            "controller.anti_windup: the plug-in controller 'pkg.mod:Ctrl' takes its settings from "
            "[controller.params], not controller.anti_windup",
        ),
        (
            {"plugin_path": "plugins"},
            "plugin_path: expected a list of directory names, got 'plugins'",
        ),
        (
            {"plugin_path": ["a", " "]},
            "plugin_path: expected a list of directory names, got ['a', ' ']",
        ),
        ({"plugin_path": [1]}, "plugin_path: expected a list of directory names, got [1]"),
    ],
)
def test_from_dict_table_message(changes, message):
    assert _from(**changes) == message


def test_trajectory_only_plugin_law_params():
    d = _base("trajectory")
    d["controller"].update(law="pkg.laws:MyLaw", params={"k": 2.0})
    sc = S.from_dict(d)
    assert sc.tracking.law == "pkg.laws:MyLaw" and sc.tracking.params == (("k", 2.0),)
    assert sc.controller == ControllerParams()  # the controller is still the paper's
    assert sc.gains == Gains(kp=1.0, kd=1.0)


def test_plugin_controller_takes_no_gains():
    d = {"name": "p", "controller": {"kind": "pkg.mod:Ctrl", "params": {"gain": 3}}}
    sc = S.from_dict(d)
    assert sc.controller == ControllerParams(kind="pkg.mod:Ctrl", params={"gain": 3})
    assert sc.gains is None  # the paper's gains are not this controller's: not held


@pytest.mark.parametrize("kind", ["pkg.mod:Ctrl", "lqr"])
def test_paper_settings_belong_to_the_paper_controller_only(kind):
    """Python side of the TOML rule (controller.kp, rho, law, anti_windup refused for a
    baseline or plug-in kind): such a scenario needs no gains, and is refused gains, a tracking
    law or an anti-windup it would not use; the paper's controller is refused no gains."""
    base = S.from_dict({"name": "p", "controller": {"kind": kind}})
    what = "baseline" if kind == "lqr" else "plug-in controller"
    with pytest.raises(ConfigError) as e:
        replace(base, gains=Gains(kp=1.0, kd=1.0))
    assert str(e.value) == (
        f"controller.kp: the {what} {kind!r} takes its settings from [controller.params], "
        f"not the paper's gains (leave gains None)"
    )
    with pytest.raises(ConfigError) as e:
        replace(base, tracking=TrackingParams(rho=(2.0, 1.0, 1.0)))
    assert str(e.value) == (
        f"controller.law: the {what} {kind!r} has no tracking law of the paper's "
        f"(controller.rho, controller.law); leave tracking at its default"
    )
    with pytest.raises(ConfigError) as e:
        ControllerParams(kind=kind, anti_windup="conditional")
    assert str(e.value) == (
        f"controller.anti_windup: only for the paper's controller, not for controller.kind "
        f"{kind!r}, got 'conditional'"
    )
    with pytest.raises(ConfigError) as e:
        replace(base, controller=ControllerParams())
    assert str(e.value) == (
        "controller.kp: the paper's controller needs its gains (controller.kp and controller.kd)"
    )


@pytest.mark.parametrize(
    "table, key", [("observer", "kind"), ("controller", "kind"), ("controller", "law")]
)
def test_plugin_path_defaults_to_the_scenario_directory(tmp_path, table, key):
    d = _base("trajectory")
    d.setdefault(table, {})[key] = "pkg.mod:Thing"
    if (table, key) == ("controller", "kind"):
        d["controller"] = {"kind": "pkg.mod:Thing"}
    p = tmp_path / "s.toml"
    p.write_text(S.dumps(S.from_dict(d)), encoding="utf-8")  # no plugin_path written
    assert S.load(p).plugin_path == (str(tmp_path.resolve()),)


def test_plugin_path_is_resolved_against_its_base(tmp_path, monkeypatch):
    d = _base()
    d["plugin_path"] = ["plugins", "../common"]
    # without a file (Python API): relative to the working directory
    monkeypatch.chdir(tmp_path)
    assert S.from_dict(d).plugin_path == (
        str((tmp_path / "plugins").resolve()),
        str((tmp_path / "../common").resolve()),
    )
    # from a file: relative to the file's directory
    sub = tmp_path / "sub"
    sub.mkdir()
    (sub / "s.toml").write_text(_toml_with(d), encoding="utf-8")
    assert S.load(sub / "s.toml").plugin_path == (str(sub / "plugins"), str(tmp_path / "common"))
    # no plug-in and no path: nothing
    (sub / "plain.toml").write_text(S.dumps(S.from_dict(_base())), encoding="utf-8")
    assert S.load(sub / "plain.toml").plugin_path == ()


def _toml_with(d: dict) -> str:
    """``d`` (a _base() table plus plugin_path) as TOML text, written by hand."""
    paths = ", ".join(f'"{p}"' for p in d["plugin_path"])
    return (
        f'name = "t"\nmode = "velocity"\nduration = 2.0\nplugin_path = [{paths}]\n'
        f"[controller]\nkp = 1.0\nkd = 1.0\n"
    )


# --- load: the file itself --------------------------------------------------------------------


def test_load_messages_name_the_file(tmp_path):
    missing = tmp_path / "missing.toml"
    assert (
        _msg(lambda: S.load(missing))
        == f"scenario: cannot read {str(missing)!r}: No such file or directory"
    )
    assert (
        _msg(lambda: S.load(tmp_path)) == f"scenario: cannot read {str(tmp_path)!r}: Is a directory"
    )
    nul = str(tmp_path / "a\x00b.toml")
    assert _msg(lambda: S.load(nul)) == f"scenario: cannot read {nul!r}: embedded null byte"
    # a long path is cut to 160 characters of its repr
    long = tmp_path / ("x" * 200 + ".toml")
    assert (
        _msg(lambda: S.load(long))
        == f"scenario: cannot read {repr(str(long))[:157]}...: No such file or directory"
    )
    (tmp_path / "bin.toml").write_bytes(b"name = 1\n\xff")
    assert (
        _msg(lambda: S.load(tmp_path / "bin.toml"))
        == "scenario: bin.toml is not UTF-8 text (invalid start byte at byte 9)"
    )


def test_load_size_limit(tmp_path):
    """16 MiB is read; one byte more is refused before parsing."""
    at_limit = tmp_path / "limit.toml"
    at_limit.write_bytes(b"#" * (S.MAX_FILE_BYTES - 1) + b"\n")  # one long comment
    # read and parsed: it fails only for what it lacks
    assert (
        _msg(lambda: S.load(at_limit))
        == "controller.kp: both controller.kp and controller.kd are required"
    )
    over = tmp_path / "over.toml"
    over.write_bytes(b"#" * S.MAX_FILE_BYTES + b"\n")
    assert (
        _msg(lambda: S.load(over))
        == f"scenario: {str(over)!r} is larger than 16 MiB; not a scenario file"
    )


def test_load_accepts_a_byte_order_mark(tmp_path):
    p = tmp_path / "bom.toml"
    p.write_bytes("\ufeff".encode() + S.dumps(PV).encode())
    assert S.load(p) == PV


def test_load_unreadable_toml_values(tmp_path):
    big = tmp_path / "big.toml"
    big.write_text("name = 1" + "0" * 5000 + "\n", encoding="utf-8")
    msg = _msg(lambda: S.load(big))
    # Python's own words up to its first ";" (the rest advises sys.set_int_max_str_digits)
    assert msg.startswith(
        "scenario: big.toml holds an integer too long to read (Exceeds the "
        "limit (4300 digits) for integer string conversion"
    )
    assert msg.endswith("value has 5001 digits)")
    deep = tmp_path / "deep.toml"
    deep.write_text("a = " + "[" * 3000 + "]" * 3000 + "\n", encoding="utf-8")
    assert _msg(lambda: S.load(deep)) == "scenario: deep.toml: arrays or tables nested too deeply"
    bad = tmp_path / "bad.toml"
    bad.write_text("duration = = 3", encoding="utf-8")
    assert _msg(lambda: S.load(bad)).startswith("scenario: bad.toml is not valid TOML: ")


# --- to_dict / dumps: the TOML written -------------------------------------------------------


def test_to_dict_of_a_plugin_scenario():
    d = _base("trajectory")
    d["controller"] = {"kind": "pkg.mod:Ctrl", "params": {"gain": 3, "on": True}}
    d["observer"] = {"kind": "pkg.obs:Obs", "params": {"tau": 0.5}}
    out = S.to_dict(S.from_dict(d))
    assert out["controller"] == {"kind": "pkg.mod:Ctrl", "params": {"gain": 3, "on": True}}
    # a plug-in observer's settings are its params: the built-in DOB's fields are not written
    assert out["observer"] == {"kind": "pkg.obs:Obs", "params": {"tau": 0.5}}
    d = _base("trajectory")
    d["controller"].update(law="pkg.laws:Law", params={"k": 2.0})
    assert S.to_dict(S.from_dict(d))["controller"] == {
        "kp": (1.0, 1.0),
        "kd": (1.0, 1.0),
        "rho": (1.0, 1.0, 1.0),
        "law": "pkg.laws:Law",
        "params": {"k": 2.0},
    }


def test_to_dict_of_a_plain_scenario():
    out = S.to_dict(S.from_dict(_base()))
    assert out["controller"] == {"kp": (1.0, 1.0), "kd": (1.0, 1.0)}  # defaults left out
    assert out["initial"] == {"v": 0.0, "omega": 0.0, "pose": (0.0, 0.0, 0.0)}
    assert out["observer"] == {"kind": "dob", "gamma": (8.0, 8.0), "eso_bandwidth": (40.0, 40.0)}
    assert (out["robot"], out["mujoco"], out["arena"], out["noise"], out["event"]) == (
        {},
        {},
        {},
        {},
        [],
    )
    assert "description" not in out and "plugin_path" not in out
    traj = S.to_dict(S.from_dict(_base("trajectory")))
    assert traj["initial"] == {"v": 0.0, "omega": 0.0, "pose_error": (0.0, 0.0, 0.0)}


def test_dumps_writes_toml_scalars(tmp_path):
    d = _base("trajectory")
    d["description"] = 'tab\there "quoted" back\\slash \x7f'
    d["observer"] = {
        "kind": "pkg.obs:Obs",
        "params": {
            "on": True,
            "off": False,
            "n": 3,
            "x": -1.5,
            "s": "a\nb",
            "v": [1, 2.5],
            "big": math.inf,
            "small": -math.inf,
        },
    }
    sc = S.from_dict(d)
    text = S.dumps(sc)
    assert 'description = "tab\\there \\"quoted\\" back\\\\slash \\u007f"' in text
    assert "\n[observer.params]\n" in text
    for line in (
        "on = true",
        "off = false",
        "n = 3",
        "x = -1.5",
        's = "a\\nb"',
        "v = [1, 2.5]",
        "big = inf",
        "small = -inf",
    ):
        assert "\n" + line + "\n" in text
    assert S.from_dict(tomllib.loads(text)) == sc
    d["observer"]["params"] = {"x": math.nan}  # refused when read, not when written
    assert _msg(lambda: S.from_dict(d)) == "observer.params.x: must be a number, got nan"


def test_dumps_sections_of_the_full_scenario():
    text = S.dumps(_full_scenario())
    sections = text.split("\n\n")
    assert sections[0] == (
        'name = "full"\nmode = "trajectory"\nduration = 3.0\n'
        'control_dt = 0.002\nrecord_every = 3\ndescription = "every table"'
    )
    for block in (
        "[reference]\nv = 1.5\nomega = -0.5\npose0 = [1.0, 2.0, 0.3]",
        "[initial]\nv = 0.2\nomega = 0.1\npose_error = [0.5, -0.5, 0.1]",
        '[controller]\nkp = [2.0, 3.0]\nkd = [0.5, 0.7]\nrho = [1.0, 2.0, 3.0]\nlaw = "kanayama"',
        '[[disturbance]]\nkind = "step"\nchannel = "v"\namplitude = 0.5\ntime = 1.0',
        "[robot]\nwheel_mass = 0.3",
        '[mujoco]\nvelocity_source = "encoders"\ntimestep = 0.001',
        "[noise]\nv = 0.01\nomega = 0.02\nseed = 4",
        "[arena]\nfloor_size = [8.0, 6.0]",
        "[[arena.obstacle]]\nx = 3.0\ny = 1.0\nsize = [0.1, 0.1, 0.1]\nyaw_deg = 0.0",
        "[arena.low_friction_patch]\nx0 = 1.0\nx1 = 2.0\ny0 = -1.0\ny1 = 1.0\nmu = 0.2",
        '[[event]]\ntime = 1.0\nmass = 0.5\nkind = "payload"',
    ):
        assert block in sections
    assert any(s.startswith("[arena.incline]\nangle_deg = 5.0\n") for s in sections)
    assert any(s.startswith("[actuator]\n") for s in sections)
    assert text.endswith("\n") and not text.endswith("\n\n")


def test_from_dict_top_level_must_be_a_table():
    assert _msg(lambda: S.from_dict([1])) == "scenario: expected a table at the top level"


def test_to_dict_writes_the_pose_of_the_mode():
    sc = replace(PV, initial=S.InitialState(pose=(1.0, 2.0, 0.5), pose_error=(9.0, 9.0, 9.0)))
    assert S.to_dict(sc)["initial"] == {"v": 0.0, "omega": 0.0, "pose": (1.0, 2.0, 0.5)}
    tc = replace(
        presets.get("paper-circle"),
        initial=S.InitialState(pose=(9.0, 9.0, 9.0), pose_error=(2.0, 1.0, 0.5)),
    )
    assert S.to_dict(tc)["initial"] == {"v": 0.0, "omega": 0.0, "pose_error": (2.0, 1.0, 0.5)}


def test_plugin_path_in_to_dict(tmp_path):
    sc = replace(PV, plugin_path=(str(tmp_path / "a"), str(tmp_path / "b")))
    assert S.to_dict(sc)["plugin_path"] == [str(tmp_path / "a"), str(tmp_path / "b")]


def test_plugin_path_round_trips_through_toml(tmp_path):
    sc = replace(PV, plugin_path=(str(tmp_path / "a"), str(tmp_path / "b")))
    p = tmp_path / "s.toml"
    p.write_text(S.dumps(sc), encoding="utf-8")
    assert S.load(p) == sc  # absolute directories stay as they are


def test_arena_without_obstacles_round_trips():
    sc = replace(PV, arena=ArenaSpec(floor_size=(5.0, 4.0)))
    assert S.to_dict(sc)["arena"] == {"floor_size": (5.0, 4.0)}
    assert S.from_dict(tomllib.loads(S.dumps(sc))) == sc


def test_controller_anti_windup_is_read_and_written():
    from wmr.scenario.params import ANTI_WINDUP

    other = [a for a in ANTI_WINDUP if a != "none"]
    if not other:
        pytest.skip("'none' is the only anti-windup choice: nothing to tell apart")
    d = _base()
    d["controller"]["anti_windup"] = other[0]
    sc = S.from_dict(d)
    assert sc.controller.anti_windup == other[0]
    assert S.to_dict(sc)["controller"]["anti_windup"] == other[0]
    assert "anti_windup" not in S.to_dict(S.from_dict(_base()))["controller"]  # the default
    assert S.from_dict(tomllib.loads(S.dumps(sc))) == sc


def test_controller_allocation_is_read_and_written():
    d = _base()
    d["controller"].update(anti_windup="conditional", allocation="per-wheel")
    sc = S.from_dict(d)
    assert (sc.controller.anti_windup, sc.controller.allocation) == ("conditional", "per-wheel")
    out = S.to_dict(sc)["controller"]
    assert (out["anti_windup"], out["allocation"]) == ("conditional", "per-wheel")
    assert "allocation" not in S.to_dict(S.from_dict(_base()))["controller"]  # the default
    assert S.from_dict(tomllib.loads(S.dumps(sc))) == sc


def test_anti_windup_with_a_plugin_observer_is_refused_by_from_dict():
    d = _base()
    d["controller"]["anti_windup"] = "conditional"
    assert S.from_dict(d).observer.kind == "dob"  # the default observer has its variant
    d["observer"] = {"kind": "pkg.obs:Obs"}
    assert _msg(lambda: S.from_dict(d)) == (
        "controller.anti_windup: 'conditional' has no variant for the plug-in observer "
        "'pkg.obs:Obs'; use anti_windup = 'none' or a built-in observer ('dob', 'none', "
        "'tde', 'eso')"
    )


@pytest.mark.parametrize("key", ["gamma", "mu", "nu", "eso_bandwidth"])
def test_a_plugin_observer_refuses_the_builtin_keys(key):
    """They would be silently ignored (the plug-in takes [observer.params])."""
    d = _base()
    d["observer"] = {"kind": "pkg.obs:Obs", key: [9.0, 9.0]}
    with pytest.raises(
        ConfigError,
        match=f"^observer.{key}: the plug-in observer 'pkg.obs:Obs' takes its settings from",
    ):
        S.from_dict(d)


@pytest.mark.parametrize(
    "params,field",
    [
        ({"a": float("nan")}, "observer.params.a"),
        ({"a": {"b": 1}}, "observer.params.a"),
        ({"a": [1.0, float("nan")]}, "observer.params.a[1]"),
        ({"a": [[1.0]]}, "observer.params.a[0]"),
    ],
)
def test_plugin_params_are_one_flat_table_of_numbers(params, field):
    d = _base()
    d["observer"] = {"kind": "pkg.obs:Obs", "params": params}
    with pytest.raises(ConfigError, match=f"^{re.escape(field)}: "):
        S.from_dict(d)


def test_dumps_writes_no_empty_table_arrays():
    """No disturbances, no events: no [[disturbance]] or [[event]] tables, and no empty
    `disturbance = []` / `event = []` lines among the top-level keys either."""
    text = S.dumps(S.from_dict(_base()))
    assert text.split("\n\n")[0] == (
        'name = "t"\nmode = "velocity"\nduration = 2.0\ncontrol_dt = 0.001\nrecord_every = 1'
    )
    assert "disturbance" not in text and "event" not in text


@pytest.mark.parametrize("sub", ["incline", "low_friction_patch"])
def test_an_arena_subtable_that_is_not_a_table_names_its_full_path(sub):
    d = _base()
    d["arena"] = {sub: 3}
    with pytest.raises(ConfigError, match=f"^arena.{sub}: expected a table, got int$"):
        S.from_dict(d)

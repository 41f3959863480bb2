"""Scenarios: TOML round trip, validation messages that name the field, presets, gain design."""

from __future__ import annotations

import math
import re
import tomllib
from dataclasses import replace

import numpy as np
import pytest

from wmr import presets
from wmr import scenario as S
from wmr.errors import ConfigError
from wmr.params import PAPER_ROBOT, Gains, ObserverParams, TrackingParams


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

@pytest.mark.parametrize("mode, table, key", [
    ("velocity", None, "speed"),
    ("velocity", "reference", "pose0"),  # a trajectory-mode key in velocity mode
    ("trajectory", "reference", "v_rate"),
    ("velocity", "initial", "pose_error"),
    ("trajectory", "initial", "pose"),
    ("velocity", "controller", "rho"),
    ("trajectory", "controller", "gain"),
    ("velocity", "observer", "bandwidth"),
])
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
    d["disturbance"] = [{"kind": "constant", "channel": "v", "amplitude": 1.0},
                        {"kind": "step", "channel": "v", "amplitude": 1.0, "stop": 3.0}]
    with pytest.raises(ConfigError, match=r"^disturbance\[1\]\.stop: unknown key for kind 'step'"):
        S.from_dict(d)


# --- wrong types and values -------------------------------------------------------------------

@pytest.mark.parametrize("field, value, message", [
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
    ("control_dt", 5.0, "duration: 2.0 s is shorter than one control step (control_dt = 5.0 s)"),
    ("record_every", 1.5, "record_every: expected an integer"),
    ("record_every", 0, "record_every: expected an integer >= 1"),
    ("mode", "flying", "mode: 'flying' is not one of 'velocity', 'trajectory'"),
    ("name", "", "name: expected a non-empty string"),
    ("description", 5, "description: expected a string"),
])
def test_top_level_type_and_value_errors(field, value, message):
    d = _base()
    d[field] = value
    with pytest.raises(ConfigError, match="^" + re.escape(message)):
        S.from_dict(d)


@pytest.mark.parametrize("table, field, value, message", [
    ("reference", "v", "fast", "reference.v: expected a number"),
    ("reference", "omega_rate", math.nan, "reference.omega_rate: must be finite"),
    ("initial", "pose", [1.0, 2.0], "initial.pose: expected three numbers"),
    ("initial", "omega", None, "initial.omega: expected a number"),
    ("controller", "kp", [1.0, "x"], "controller.kp[1]: expected a number"),
    ("controller", "kd", -1.0, "controller.kd[0]: must be >= 0"),
    ("observer", "kind", "kalman", "observer.kind: 'kalman' is not one of 'dob', 'none'"),
    ("observer", "gamma", 0.0, "observer.gamma[0]: must be > 0"),
    ("observer", "eso_bandwidth", [1.0, 2.0, 3.0], "observer.eso_bandwidth: expected [v, omega]"),
])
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
    with pytest.raises(ConfigError, match=r"^controller\.law: 'pid' is not one of 'paper', 'kanayama'"):
        S.from_dict(d)
    d = _base("trajectory")
    d["reference"]["pose0"] = [0.0, 0.0]
    with pytest.raises(ConfigError, match=r"^reference\.pose0: expected \[x, y, theta\]"):
        S.from_dict(d)


def test_missing_gains_and_non_table_sections():
    d = _base()
    del d["controller"]["kd"]
    with pytest.raises(ConfigError, match=r"^controller\.kp: both controller\.kp and controller\.kd"):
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
    with pytest.raises(ConfigError, match=r"^disturbance\[0\]\.kind: 'gust' is not one of "
                                          r"'sinusoid', 'constant', 'step', 'ramp', 'random'"):
        S.from_dict(d)
    d["disturbance"] = [{"kind": "sinusoid", "channel": "yaw", "amplitude": 1.0,
                         "frequency_hz": 1.0}]
    # the message names the table: which of several [[disturbance]] entries is wrong
    with pytest.raises(ConfigError,
                       match=r"^disturbance\[0\]\.channel: 'yaw' is not one of 'v', 'omega'"):
        S.from_dict(d)
    d["disturbance"] = [{"kind": "random", "channel": "v"}]
    with pytest.raises(ConfigError, match=r"^disturbance\[0\]: kind 'random' needs rms"):
        S.from_dict(d)


def test_unknown_preset_lists_presets():
    with pytest.raises(ConfigError, match=r"unknown preset 'paper-square'; presets: "
                                          r"paper-velocity, paper-ramp, paper-circle, "
                                          r"tuned-velocity, tuned-ramp, tuned-circle"):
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
    # Stated damping of the paper's gains (DESIGN.md section 3: ~0.05).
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
    with pytest.raises(ConfigError, match=r"^event\[0\]\.time: 100.0 s is after the end of the run"):
        S.from_dict(d)


@pytest.mark.parametrize("table, key, value, message", [
    ("noise", "seed", -1, r"^noise\.seed: expected an integer >= 0"),
])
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

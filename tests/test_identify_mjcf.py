"""wmr identify --model mjcf: MuJoCo's own system identification (mujoco.sysid) of the MJCF
robot from a MuJoCo identify-chirp run. Skipped without the extra (pip install -e
'.[identify]') unless WMR_REQUIRE_SYSID is set, which makes it a failure (CI)."""

from __future__ import annotations

import json
import os
import tomllib
from dataclasses import replace

import pytest

from wmr import cli, loop
from wmr.errors import ConfigError
from wmr.identify import log as L
from wmr.identify import mjcf, mjcf_model, mjcf_replay
from wmr.identify.excitation import excitation_scenario
from wmr.model import RobotSpec
from wmr.plants import nominal_robot

pytestmark = pytest.mark.skipif(
    mjcf.sysid_missing() is not None and not os.environ.get("WMR_REQUIRE_SYSID"),
    reason="mujoco.sysid's dependencies missing (pip install -e '.[identify]'); "
    "WMR_REQUIRE_SYSID makes this a failure",
)

DURATION = 1.0  # [s] of chirp: 1001 samples, ~3 s per fit on one core
MASS_YAW = ("chassis_mass", "chassis_yaw_inertia")


def _chirp(payload: float = 0.0):
    return excitation_scenario(
        "identify-chirp", "chirp", duration=DURATION, robot=RobotSpec(payload_mass=payload)
    )


@pytest.fixture(scope="module")
def logs():
    return {p: (L.from_trace(loop.run(_chirp(p), "mujoco")), _chirp(p)) for p in (0.0, 2.0)}


def test_the_replay_reproduces_the_run(logs):
    """At the run's own parameters the rollout is the plant's trace: the same model, state
    and held torques (measured rms 8e-15 rad/s on the wheel speeds, the log's own rounding of
    (v +- R omega) / r; a sample off by one physics step would be ~1e-3 rad/s)."""
    log, sc = logs[0.0]
    prob = mjcf_model.problem(log, sc)
    rep = mjcf_replay.Replay(prob)
    rms = mjcf._rms(rep, prob, mjcf_model.parameters(prob, 0.0))
    assert list(rms) == [
        "wheel_speed_r [rad/s]",
        "wheel_speed_l [rad/s]",
        "gyro_z [rad/s]",
        "x [m]",
        "y [m]",
        "theta [rad]",
    ]
    for name, value in rms.items():
        assert value < 1e-12, name


def test_mass_and_yaw_inertia_recovered_from_30_percent_off(logs):
    """The log is the MJCF model's own rollout, so the truth is a zero of the residual: from
    30 % high the fit returns the chassis' mass and yaw inertia to the optimizer's gtol
    (measured: 2e-14 and 1.4e-13 relative; 1e-9 leaves the finite-difference path room),
    and the fitted model's reduced inertia is nominal_robot()'s (the brief's 1 %, measured
    2e-14). The tyre friction of a chirp that never slips is not determined (a 1 % change
    moves the replay by 3e-11 of its spread, against 1e-2 for the mass) and is said to be."""
    log, sc = logs[0.0]
    f = mjcf.fit(log, perturb=0.3, truth=sc)
    assert f.names == ("chassis_mass", "chassis_yaw_inertia", "tyre_friction")
    assert f.initial["chassis_mass"] == pytest.approx(1.3 * 8.15, rel=1e-15)
    assert f.true == f.nominal
    for n in MASS_YAW:
        assert f.estimate[n] == pytest.approx(f.true[n], rel=1e-9), n
        assert f.determined(n) and f.sensitivity[n] > 1e-3, n
    assert not f.determined("tyre_friction")
    assert f.half_width["tyre_friction"] == float("inf")
    true = nominal_robot()
    assert f.reduced.m_v == pytest.approx(true.m_v, rel=0.01)
    assert f.reduced.m_w == pytest.approx(true.m_w, rel=0.01)
    assert f.reduced.m_v == pytest.approx(true.m_v, rel=1e-9)  # and in fact to round-off
    assert f.summary()["parameters"]["tyre_friction"]["interval_95"] == [None, None]


def test_a_payloads_added_mass(logs):
    """The 2 kg payload run fitted from the unloaded robot: the chassis takes the payload's
    mass (measured +2.0003 kg: the payload is its own welded body, a sphere, which the
    chassis' mass and yaw inertia absorb only nearly; 1e-3 relative covers it) and the fitted
    model's reduced inertia is the loaded robot's within 1 % (measured 3e-5 on m_v, 2e-5 on
    m_w)."""
    log, _ = logs[2.0]
    f = mjcf.fit(log, _chirp(0.0), perturb=0.3, params=MASS_YAW, truth=_chirp(2.0))
    assert f.true is None  # started from another robot: no "true" chassis values
    assert f.estimate["chassis_mass"] - f.nominal["chassis_mass"] == pytest.approx(2.0, rel=1e-3)
    loaded = nominal_robot(RobotSpec(payload_mass=2.0))
    assert f.true_reduced == loaded
    assert f.reduced.m_v == pytest.approx(loaded.m_v, rel=0.01)
    assert f.reduced.m_w == pytest.approx(loaded.m_w, rel=0.01)


def test_bad_mjcf_input_is_one_line(logs):
    log, sc = logs[0.0]
    volts = replace(log, tau_r=None, tau_l=None, u_r=log.tau_r, u_l=log.tau_l)
    with pytest.raises(ConfigError) as e:
        mjcf_model.problem(volts, sc)
    assert str(e.value) == (
        "u_r: a voltage log is fitted on a DC motor; give --scenario with [actuator] kind = 'dc'"
    )
    with pytest.raises(ConfigError) as e:
        mjcf_model.problem(log, sc, ("motor_constant",))
    assert str(e.value) == (
        "params: 'motor_constant' is not one of 'chassis_mass', 'chassis_yaw_inertia', "
        "'tyre_friction' (the parameters a torque log identifies)"
    )
    with pytest.raises(ConfigError) as e:
        mjcf_model.parameters(mjcf_model.problem(log, sc), 3.0)
    assert str(e.value) == (
        "perturb: 3.0 puts the initial guess outside the bounds (the scenario's value / 4 to "
        "x 4); take it in (-0.75, 3)"
    )


def test_cli_mjcf_writes_its_report_beside_the_reduced_one(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    args = ["run", "identify-chirp", "--plant", "mujoco", "--duration", "0.5"]
    assert cli.main([*args, "--out", "run", "--no-figures"]) == 0
    capsys.readouterr()
    # bad input: one line, exit 2, nothing written
    bad = ["identify", "run", "--model", "mjcf", "--out", "id", "--no-figures"]
    assert cli.main([*bad, "--params", "wheel_mass"]) == 2
    assert capsys.readouterr().err == (
        "wmr: error: params: 'wheel_mass' is not one of 'chassis_mass', 'chassis_yaw_inertia', "
        "'tyre_friction' (the parameters a torque log identifies)\n"
    )
    assert not (tmp_path / "id").exists()
    assert cli.main([*bad, "--params", "chassis_mass", "--perturb", "0.3"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[2] == "mjcf chassis_mass = 8.15 kg"
    assert out[3] == "mjcf reduced inertia: m_v = 9, m_w = 5"
    assert sorted(p.name for p in (tmp_path / "id").iterdir()) == [
        "fit.json",
        "log.csv",
        "nominal.toml",
        "report.md",
    ]
    record = json.loads((tmp_path / "id" / "fit.json").read_text())
    assert record["model"] == "reduced" and record["mjcf"]["model"] == "mjcf"
    p = record["mjcf"]["parameters"]["chassis_mass"]
    assert p["initial"] == pytest.approx(1.3 * 8.15, rel=1e-15) and p["true"] == 8.15
    assert p["estimate"] == pytest.approx(8.15, rel=1e-9)  # as above
    report = (tmp_path / "id" / "report.md").read_text()
    assert report.startswith("# Identification of identify-chirp (reduced model)")
    assert "## MuJoCo's system identification (mjcf, `mujoco.sysid`)" in report
    nominal = tomllib.loads((tmp_path / "id" / "nominal.toml").read_text())["nominal"]
    assert nominal["m_v"] == pytest.approx(9.0, rel=1e-9)
    assert nominal["m_w"] == pytest.approx(5.0, rel=1e-9)


def test_dc_motor_constants_from_a_voltage_log():
    """A DC-motor run's log in voltages (the driver's u = tau / c + k_e G w at each sample's
    measured wheel speed, the voltage MuJoCo's dcmotor held): from 30 % off, the fit returns
    the dcmotor's resistance R_w k_e / k_t = 1 Ohm and motor constant k_e = 0.025 V s/rad
    with the chassis mass (measured: 1.5e-13 relative at worst; 1e-9 as above)."""
    import numpy as np

    from wmr.actuators import ActuatorSpec

    sc = replace(excitation_scenario("x", "chirp", duration=0.5), actuator=ActuatorSpec(kind="dc"))
    tr = loop.run(sc, "mujoco")
    lg = L.from_trace(tr)
    a = sc.actuator
    c = a.gear_ratio * a.torque_constant / a.resistance
    ke_g = a.back_emf_constant * a.gear_ratio
    volts = replace(
        lg,
        tau_r=None,
        tau_l=None,
        u_r=lg.tau_r / c + ke_g * np.asarray(tr["wheel_speed_r"]),
        u_l=lg.tau_l / c + ke_g * np.asarray(tr["wheel_speed_l"]),
    )
    names = ("chassis_mass", "motor_resistance", "motor_constant")
    f = mjcf.fit(volts, sc, 0.3, params=names)
    assert f.kind == "voltage" and f.names == names
    want = {"chassis_mass": 8.15, "motor_resistance": 1.0, "motor_constant": 0.025}
    for n, value in want.items():
        assert f.nominal[n] == pytest.approx(value, rel=1e-15), n
        assert f.estimate[n] == pytest.approx(value, rel=1e-9), n

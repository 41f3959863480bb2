"""Hostile case 5 of issue 20: a DC motor stiffer than the MuJoCo plant's physics step resolves.

The shortest time constant of the actuated dynamics is the wheel's own back-EMF constant
``J_w R_w / (k_t k_e G^2)`` (3.76 ms for the default motor); MuJoCo's step must span at most
one of it (:func:`wmr.plants.resolution.check_resolved`), and below 1 us no step does. The issue's
two motors (R_w = 1e-3 Ohm: 3.76 us; G = 1e3: 0.54 us) are refused before anything is
written, on a single run, a comparison, a batch and a sweep; the ideal plant, exact, runs them.
"""

from __future__ import annotations

import math
from dataclasses import replace

import mujoco
import numpy as np
import pytest

from wmr import batch, cli, loop, scenario
from wmr.actuators import ActuatorSpec
from wmr.errors import EXIT_BAD_INPUT, ConfigError
from wmr.model import RobotSpec
from wmr.plants.mujoco import MujocoPlant, dcmotor_xml
from wmr.plants.resolution import check_resolved
from wmr.scenario import presets
from wmr.scenario.types import MujocoOptions

BASE = presets.get("paper-velocity").with_duration(0.2)
J_W = RobotSpec().wheel_spin_inertia  # 0.25 kg x 0.052^2 / 2 = 3.38e-4 kg m^2
R_STIFF = ActuatorSpec(kind="dc", resistance=1e-3)
G_STIFF = ActuatorSpec(kind="dc", gear_ratio=1e3)

R_LINE = (
    "wmr: error: actuator.resistance: the DC motor's back-EMF time constant on the wheel, "
    "J_w R_w / (k_t k_e G^2) = 3.76e-06 s, is shorter than MuJoCo's physics step of 0.001 s, "
    "which cannot resolve it (the ideal plant integrates it exactly); set mujoco.timestep to "
    "control_dt / 267 = 3.745318352059925e-06 s or less, or raise actuator.resistance\n"
)
G_LINE = (
    "wmr: error: actuator.gear_ratio: the DC motor's back-EMF time constant on the wheel, "
    "J_w R_w / (k_t k_e G^2) = 5.41e-07 s, is below the 1e-06 s that the MuJoCo plant "
    "resolves at any timestep (its tyre contacts then part from rolling; the ideal plant "
    "integrates it exactly); lower actuator.gear_ratio\n"
)


def _toml(tmp_path, spec, name="s.toml", **kw):
    path = tmp_path / name
    path.write_text(scenario.dumps(replace(BASE, actuator=spec, **kw)))
    return path


@pytest.mark.parametrize(
    ("spec", "line"), [(R_STIFF, R_LINE), (G_STIFF, G_LINE)], ids=["resistance", "gear"]
)
@pytest.mark.parametrize("command", ["run", "compare"])
def test_the_issues_stiff_motors_are_refused_before_anything_is_written(
    tmp_path, capsys, spec, line, command
):
    path = _toml(tmp_path, spec)
    out = tmp_path / "out"
    argv = [command, str(path), "--out", str(out)]
    if command == "run":  # compare runs both plants and has no figures option
        argv += ["--plant", "mujoco", "--no-figures"]
    assert cli.main(argv) == EXIT_BAD_INPUT
    cap = capsys.readouterr()
    assert cap.err == line
    assert not out.exists()  # nothing written, not even an empty directory
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.toml"]


def test_a_sweep_into_the_stiff_motor_is_refused_before_anything_runs(tmp_path, capsys):
    """The check a batch makes of every run (wmr.batch.compatible): a sweep refuses the value
    up front instead of recording the run as failed."""
    path = _toml(tmp_path, ActuatorSpec(kind="dc"))
    out = tmp_path / "sweep"
    argv = ["sweep", str(path), "--grid", "actuator.resistance=1,1e-3", "--plant", "mujoco"]
    rc = cli.main([*argv, "--out", str(out), "--workers", "1", "--no-figures"])
    assert rc == EXIT_BAD_INPUT
    assert capsys.readouterr().err == R_LINE
    assert not out.exists()
    with pytest.raises(ConfigError, match="^actuator.resistance: .* control_dt / 267 "):
        batch.run([replace(BASE, actuator=R_STIFF)], "mujoco")


def test_the_wheel_time_constant_is_the_motor_equations_closed_form():
    """tau = J_w R_w / (k_t k_e G^2) by hand, and MuJoCo's own dcmotor on a lone wheel of J_w
    with the voltage held: from rest the speed reaches (1 - 1/e) of u / (k_e G) after tau."""
    spec = ActuatorSpec(kind="dc", torque_constant=0.03, back_emf_constant=0.02)
    by_hand = J_W * 1.0 / (0.03 * 0.02 * 12.0**2)  # R_w = 1 Ohm, G = 12
    assert spec.wheel_time_constant(J_W) == pytest.approx(by_hand, rel=1e-15)
    assert R_STIFF.wheel_time_constant(J_W) == pytest.approx(3.38e-4 * 1e-3 / 0.09, rel=1e-14)
    h = 1e-6
    xml = (
        f'<mujoco><option timestep="{h}" integrator="implicitfast" gravity="0 0 0"/>'
        '<worldbody><body><joint name="j" type="hinge" axis="0 1 0"/>'
        f'<inertial pos="0 0 0" mass="1" diaginertia="{J_W} {J_W} {J_W}"/></body></worldbody>'
        f"<actuator>{dcmotor_xml(spec)}</actuator></mujoco>"
    )
    m = mujoco.MjModel.from_xml_string(xml)
    d = mujoco.MjData(m)
    assert m.dof_M0[0] == J_W  # the inertia the plant reads its check from
    d.ctrl[0] = 6.0
    n = round(by_hand / h)
    for _ in range(n):
        mujoco.mj_step(m, d)
    w_inf = 6.0 / spec.emf_gain
    expect = w_inf * -math.expm1(-n * h / by_hand)
    # backward Euler (the implicit damping): relative error ~ h / (2 tau) = 1.1e-4 after tau
    assert d.qvel[0] == pytest.approx(expect, rel=2e-4)


def test_the_plant_built_from_parts_checks_the_models_own_wheels_and_step():
    """check_resolved reads the compiled wheel's dof_M0 and opt.timestep: the same motor runs
    on a model stepped finely enough, and the bound is one step per time constant."""
    tau = R_STIFF.wheel_time_constant(J_W)
    check_resolved(R_STIFF, J_W, 1e-3, tau)  # exactly one step: resolved
    with pytest.raises(ConfigError, match=r"^actuator.resistance: .* step of 3.7\d*e-06 s"):
        check_resolved(R_STIFF, J_W, 1e-3, math.nextafter(tau, 1.0))
    check_resolved(ActuatorSpec(), J_W, 1e-3, 1.0)  # the torque source: no time constant


def test_just_inside_the_bound_runs_and_the_plants_agree():
    """R_w = 0.3 Ohm: tau = 1.13 ms, one 1 ms step per time constant. Measured final-speed
    disagreement 0.18 % (the default motor's is 0.055 %: contact creep); 1 % is the plants'
    agreement the DC tests ask elsewhere (tests/test_actuators.py). Just outside, 0.26 Ohm
    (0.976 ms), is refused."""
    inside = ActuatorSpec(kind="dc", resistance=0.3)
    assert inside.wheel_time_constant(J_W) > 1e-3
    sc = replace(BASE, actuator=inside)
    v_ideal = loop.run(sc, "ideal")["v"][-1]
    v_mujoco = loop.run(sc, "mujoco")["v"][-1]
    assert abs(v_mujoco / v_ideal - 1.0) < 0.01
    outside = replace(sc, actuator=ActuatorSpec(kind="dc", resistance=0.26))
    with pytest.raises(ConfigError, match=r"^actuator.resistance: .* = 0.000976 s, .* / 2 = "):
        MujocoPlant.from_scenario(outside)


def test_the_suggested_timestep_resolves_the_issues_resistance():
    """The refusal's mujoco.timestep (control_dt / 267) runs, and the plants agree: measured
    0.69 % (first order in the step: 2.2 % at control_dt / 74, 0.09 % at 1 us)."""
    sc = replace(BASE, actuator=R_STIFF, mujoco=MujocoOptions(timestep=1e-3 / 267))
    v_ideal = loop.run(sc, "ideal")["v"][-1]
    v_mujoco = loop.run(sc, "mujoco")["v"][-1]
    assert abs(v_mujoco / v_ideal - 1.0) < 0.01


@pytest.mark.parametrize("spec", [R_STIFF, G_STIFF], ids=["resistance", "gear"])
def test_the_ideal_plant_runs_the_stiff_motors_exactly(spec):
    """The exact step resolves any time constant: every sample finite, and after the first
    step (from the initial 0.1 m/s, 1.92 rad/s, above the gear's 0.96 rad/s no-load speed)
    the wheels stay within the full voltage's no-load speed: the 0.1 N disturbance and the
    turn push a wheel past it by d / b-small amounts only (measured 3.8e-5 relative at the
    gear, where the controller asks for more than the motor gives; 1e-3 allowed)."""
    tr = loop.run(replace(BASE, actuator=spec), "ideal")
    assert all(np.all(np.isfinite(tr[k])) for k in tr.names)
    w_r = (tr["v"] + 0.153 * tr["omega"]) / 0.052
    assert np.max(np.abs(w_r[1:])) < spec.no_load_speed * (1.0 + 1e-3)


def test_the_ideal_plant_past_expm_and_past_the_float_range():
    """R_w = 1e-100 Ohm (a h ~ 7e97, where expm's scaling is NaN) runs finite on the phi
    recursion; 1e-200 Ohm (tau 1e-201 s) is refused, not a NaN 'divergence'."""
    tr = loop.run(replace(BASE, actuator=ActuatorSpec(kind="dc", resistance=1e-100)), "ideal")
    assert np.all(np.isfinite(tr["v"]))
    with pytest.raises(ConfigError) as info:
        loop.run(replace(BASE, actuator=ActuatorSpec(kind="dc", resistance=1e-200)), "ideal")
    assert str(info.value) == (
        "actuator.resistance: the DC motor's back-EMF time constant tau_v = 1.35e-201 s is "
        "beyond what the ideal plant's exact step computes in floats (1e-150 s to finite)"
    )

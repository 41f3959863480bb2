"""The saturation-aware paper controller (``[controller] anti_windup``), the saturation study and
what ``wmr compare`` reports of the actuator (issue 9).

The aggressive circle of these tests: the paper's circle (v_r = 2 m/s, omega_r = 1 rad/s,
E_p(0) = [2, 1, 0.5], from rest) with tuned-style gains of wn = 4 rad/s, critically damped, and
the DOB at gamma = 20 rad/s, on the robot's 1.5 N m motors, shared by both plants. Eq. 22 as it
is (anti_windup = "none") winds up and fails on both plants (measured before the aware
variants existed, and recorded here); the aware variants converge.
"""

from __future__ import annotations

import json
import math
from dataclasses import replace

import numpy as np
import pytest

from wmr import cli, loop, scenario
from wmr.actuators import DC_MOTOR, ActuatorSpec
from wmr.analysis import compare, metrics
from wmr.control.observers import FirstOrderDOB
from wmr.control.paper_controller import make_controller
from wmr.errors import ConfigError, DivergedError
from wmr.plants import nominal_robot
from wmr.scenario import presets
from wmr.scenario.params import PAPER_ROBOT, ControllerParams, Gains, ObserverParams
from wmr.studies import saturation as S

LIMIT = 1.5  # [N m] the robot's motors
DT = 0.001
MOTORS = ActuatorSpec(torque_limit=LIMIT)


def aggressive(
    anti_windup: str = "back-calculation",
    duration: float = 20.0,
    actuator: ActuatorSpec = MOTORS,
    allocation: str = "scale",
):
    pc = presets.get("paper-circle")
    return replace(
        pc,
        name="aggressive-circle",
        duration=duration,
        gains=Gains.from_bandwidth(PAPER_ROBOT.inertia, 4.0, 1.0),
        observer=ObserverParams(kind="dob", gamma=(20.0, 20.0)),
        actuator=actuator,
        controller=ControllerParams(anti_windup=anti_windup, allocation=allocation),
    )


def _clipped_time(trace) -> float:
    return metrics.compute(trace)["saturated_fraction"] * (len(trace) - 1) * DT


# --- the aggressive circle ----------------------------------------------------------------------


def test_aggressive_circle_converges_with_back_calculation_on_both_plants():
    """The motors clip for ~1.8 s (>= 1 s required); MuJoCo ends under 5 mm (measured 0.78
    mm), the ideal plant too (0.86 mm), and the two plants, sharing the actuator, end within
    1 cm of each other (measured 0.7 mm)."""
    sc = aggressive("back-calculation")
    tr = {p: loop.run(sc, p) for p in ("ideal", "mujoco")}
    for p, t in tr.items():
        assert _clipped_time(t) >= 1.0, p
        assert math.hypot(t["x_e"][-1], t["y_e"][-1]) < 5e-3, p
        assert np.max(np.abs(t["tau_r"])) <= LIMIT and np.max(np.abs(t["tau_l"])) <= LIMIT
    end = math.hypot(
        tr["mujoco"]["x"][-1] - tr["ideal"]["x"][-1], tr["mujoco"]["y"][-1] - tr["ideal"]["y"][-1]
    )
    assert end < 0.01


def test_aggressive_circle_fails_with_eq_22_as_it_is():
    """anti_windup = "none", the failure of today: the observer fed the commanded torque
    integrates the PD error while the motors clip; the command winds up beyond 1e3 N m. On
    MuJoCo the wheels spin up and the robot tips over (measured at 3.7 s); on the ideal plant
    with the same motors it ends far off the circle (measured 168 m)."""
    sc = aggressive("none")
    with pytest.raises(DivergedError, match="tipped over") as info:
        loop.run(sc, "mujoco")
    assert info.value.time < 10.0
    assert np.max(np.abs(info.value.trace["tau_r"])) > 100.0
    tr = loop.run(sc, "ideal")
    assert math.hypot(tr["x_e"][-1], tr["y_e"][-1]) > 1.0
    assert np.max(np.abs(tr["tau_r"])) > 1e3
    assert metrics.compute(tr)["saturated_fraction"] > 0.5  # clipped most of the run


# --- what the aware controller does -------------------------------------------------------------


class SpyDOB(FirstOrderDOB):
    """The DOB, recording the torque each update is fed."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.fed = []

    def step(self, tau, de_prev, de):
        self.fed.append(tau)
        return super().step(tau, de_prev, de)


def _spied_run(sc, plant):
    robot = nominal_robot(sc.robot)
    ctl = make_controller(sc, robot)
    ctl.observers = tuple(
        SpyDOB(m, sc.control_dt, g) for m, g in zip(robot.inertia, sc.observer.gamma, strict=True)
    )
    tr = loop.run(sc, plant, controller=ctl)
    return tr, [np.array(o.fed) for o in ctl.observers]


@pytest.mark.parametrize(
    "plant, actuator", [("ideal", ActuatorSpec(torque_limit=LIMIT)), ("mujoco", DC_MOTOR)]
)
def test_aware_observer_input_is_the_applied_torque(plant, actuator):
    """The update of step k is fed the channel forces applied over step k (the trace's
    applied wheel torques mapped to channels), limited or not; eq. 22 as it is feeds the
    demand (the commanded channel force) instead, which is what winds it up."""
    sc = aggressive("back-calculation", duration=3.0, actuator=actuator)
    tr, (fed_v, fed_w) = _spied_run(sc, plant)
    r, R = PAPER_ROBOT.r, PAPER_ROBOT.R
    app_v = (tr["tau_r_applied"] + tr["tau_l_applied"]) / r
    app_w = (tr["tau_r_applied"] - tr["tau_l_applied"]) * R / r
    n = len(fed_v)
    assert n == len(tr) - 1  # one update per step taken
    # forces of ~60 N and ~20 N m: 1e-12 relative is the rounding of the two mappings
    assert np.allclose(fed_v, app_v[:n], rtol=1e-12, atol=1e-12)
    assert np.allclose(fed_w, app_w[:n], rtol=1e-12, atol=1e-12)
    limited = (tr["tau_r_demand"] != tr["tau_r"]) | (tr["tau_l_demand"] != tr["tau_l"])
    assert np.count_nonzero(limited) > 300  # it did clip, for > 0.3 s
    assert np.array_equal(fed_v[~limited[:n]], tr["tau_v"][:n][~limited[:n]])  # exact: "none"'s
    # eq. 22 as it is: fed the demand, also while clipped
    tr0, (fed0_v, _) = _spied_run(replace(sc, controller=ControllerParams()), plant)
    assert np.array_equal(fed0_v, tr0["tau_v"][:n])
    app0_v = ((tr0["tau_r_applied"] + tr0["tau_l_applied"]) / r)[:n]
    clipped = (tr0["tau_r"] != tr0["tau_r_applied"]) | (tr0["tau_l"] != tr0["tau_l_applied"])
    assert np.max(np.abs(fed0_v - app0_v)[clipped[:n]]) > 10.0  # tens of N more than applied


@pytest.mark.parametrize("name", ["tuned-circle", "tuned-velocity"])
@pytest.mark.parametrize("plant", ["ideal", "mujoco"])
def test_an_unbinding_limit_makes_the_aware_variants_eq_22_bit_for_bit(name, plant):
    """The tuned presets run back-calculation; where no wheel is ever limited (both stay below
    1.3 N m) every variant gives the trace of anti_windup = "none" bit for bit."""
    sc = presets.get(name).with_duration(5.0)
    assert sc.controller.anti_windup == "back-calculation"
    ref = loop.run(replace(sc, controller=ControllerParams()), plant)
    for aw in ("conditional", "back-calculation"):
        for alloc in ("scale", "per-wheel"):
            tr = loop.run(
                replace(sc, controller=ControllerParams(anti_windup=aw, allocation=alloc)), plant
            )
            assert all(np.array_equal(tr[k], ref[k]) for k in ref.names), (aw, alloc)
            assert np.array_equal(tr["tau_r_demand"], tr["tau_r"])


@pytest.mark.parametrize("plant", ["ideal", "mujoco"])
def test_aware_commands_stay_in_the_dc_range_at_the_measured_speed(plant):
    """With the DC motor the range shrinks with speed: the controller asks torque_range(w)
    at the measured wheel speeds, so the driver has nothing left to clip (applied = commanded
    exactly) though eq. 22 demanded more."""
    sc = aggressive("back-calculation", duration=4.0, actuator=DC_MOTOR)
    tr = loop.run(sc, plant)
    assert np.array_equal(tr["tau_r"], tr["tau_r_applied"])
    assert np.array_equal(tr["tau_l"], tr["tau_l_applied"])
    assert np.max(np.abs(tr["tau_r_demand"])) > 2 * LIMIT
    if plant == "mujoco":  # the speeds the controller saw are recorded: check the range
        act = DC_MOTOR.build()
        for k in range(0, len(tr), 3):
            for side in ("r", "l"):
                lo, hi = act.torque_range(tr[f"wheel_speed_{side}"][k])
                assert lo <= tr[f"tau_{side}"][k] <= hi


@pytest.mark.parametrize("allocation", ["scale", "per-wheel"])
def test_allocation(allocation):
    """scale: both wheels by one factor (the ratio of the demands kept, the larger at the
    limit); per-wheel: each wheel clipped on its own."""
    tr = loop.run(aggressive("back-calculation", 3.0, allocation=allocation), "ideal")
    dem = np.array([tr["tau_r_demand"], tr["tau_l_demand"]])
    cmd = np.array([tr["tau_r"], tr["tau_l"]])
    lim = np.any(dem != cmd, axis=0)
    assert np.count_nonzero(lim) > 300
    if allocation == "scale":
        s = cmd[:, lim] / dem[:, lim]
        assert np.allclose(s[0], s[1], rtol=1e-12, atol=0.0)
        assert np.all((s > 0) & (s < 1))
        assert np.allclose(np.max(np.abs(cmd[:, lim]), axis=0), LIMIT, rtol=1e-12)
    else:
        assert np.array_equal(cmd, np.clip(dem, -LIMIT, LIMIT))


@pytest.mark.parametrize("variant", ["back-calculation", "conditional"])
def test_integral_rule_on_limited_steps(variant):
    """Recomputed from the trace, per channel: the trapezoid increment of e on free steps;
    on limited steps back-calculation adds dt (tau - tau_a) / kd (T_t = kd / kp), conditional
    drops the increment when it would push the demand further past the limit."""
    sc = aggressive(variant, 3.0)
    tr = loop.run(sc, "ideal")
    r, R = PAPER_ROBOT.r, PAPER_ROBOT.R
    lim = ((tr["tau_r_demand"] != tr["tau_r"]) | (tr["tau_l_demand"] != tr["tau_l"]))[:-1]
    applied = {
        "v": (tr["tau_r_applied"] + tr["tau_l_applied"]) / r,
        "w": (tr["tau_r_applied"] - tr["tau_l_applied"]) * R / r,
    }
    for i, ch in enumerate(("v", "w")):
        e, de, tau = tr[f"e_{ch}"], tr[f"de_{ch}"], tr[f"tau_{ch}"]
        inc = 0.5 * DT * (de[:-1] + de[1:])
        got = np.diff(e)
        x = (tau - applied[ch])[:-1]
        if variant == "back-calculation":  # T_t = kd / kp: the bleed gain is 1 / kd
            want = inc + np.where(lim, DT * x / sc.gains.kd[i], 0.0)
        else:
            want = np.where(lim & (x * inc < 0.0), 0.0, inc)
        # e of ~1: the rounding of the running sum
        assert np.max(np.abs(got - want)) < 1e-12, ch
        assert np.count_nonzero(lim & (x != 0)) > 100


def test_the_anti_windup_keys_round_trip_through_toml(tmp_path):
    for aw, alloc in (
        ("conditional", "per-wheel"),
        ("back-calculation", "scale"),
        ("none", "scale"),
    ):
        sc = aggressive(aw, 1.0, allocation=alloc)
        path = tmp_path / f"{aw}.toml"
        path.write_text(scenario.dumps(sc))
        assert scenario.load(path) == replace(sc, plugin_path=())


TOML = """\
name = "aw"
mode = "velocity"
duration = 1.0
[reference]
v = 1.0
[controller]
kp = [5.76, 1.8]
"""


@pytest.mark.parametrize(
    "extra, field",
    [
        (
            'kd = [10.08, 4.2]\nanti_windup = "back-calculation"\n[observer]\nkind = "mymod:Obs"',
            "controller.anti_windup",
        ),
        ('kd = [10.08, 4.2]\nanti_windup = "yes"', "controller.anti_windup"),
        ('kd = [10.08, 4.2]\nallocation = "per-wheel"', "controller.allocation"),
        (
            'kd = [10.08, 4.2]\nanti_windup = "conditional"\nallocation = "both"',
            "controller.allocation",
        ),
    ],
)
def test_bad_anti_windup_is_one_line_exit_2_nothing_written(tmp_path, capsys, extra, field):
    path = tmp_path / "bad.toml"
    path.write_text(TOML + extra + "\n")
    out = tmp_path / "out"
    rc = cli.main(["run", str(path), "--out", str(out)])
    err = capsys.readouterr().err
    assert rc == 2
    assert err.count("\n") == 1 and err.startswith(f"wmr: error: {field}: "), err
    assert not out.exists() and not list(tmp_path.glob(".*"))


def test_anti_windup_with_a_plugin_observer_is_refused_in_python_too():
    sc = replace(aggressive(), observer=ObserverParams(kind="mymod:Obs"))
    with pytest.raises(ConfigError, match="^controller.anti_windup: .*plug-in observer"):
        make_controller(sc, PAPER_ROBOT)


def test_presets_and_studies_run_the_aware_controller_paper_presets_eq_22():
    for name in presets.PAPER_PRESETS:
        sc = presets.get(name)
        assert sc.controller.anti_windup == "none" and sc.actuator == presets.PAPER_ACTUATOR
    for name in presets.TUNED_PRESETS:
        sc = presets.get(name)
        assert sc.controller.anti_windup == "back-calculation"
        assert sc.actuator == ActuatorSpec(torque_limit=LIMIT)
    for name, sc in presets.catalog().items():
        if name.startswith("study-"):
            assert sc.controller.anti_windup == "back-calculation", name
            assert sc.actuator == (
                DC_MOTOR if name == "study-low-friction" else ActuatorSpec(torque_limit=LIMIT)
            ), name


# --- wmr compare and the saturation study -------------------------------------------------------


def test_compare_states_the_actuator_and_keeps_the_torques_apart(tmp_path):
    sc = aggressive("back-calculation", 2.0, actuator=DC_MOTOR)
    c = compare.compare(sc)
    files = compare.write(tmp_path, c)
    assert "report.md" in files
    report = (tmp_path / "report.md").read_text()
    assert "**Actuator** (the same on both plants): a geared DC motor" in report
    assert "no-load wheel speed 80 rad/s" in report and 'anti_windup = "back-calculation"' in report
    data = json.loads((tmp_path / "comparison.json").read_text())
    assert data["actuator"] == DC_MOTOR.build().metadata() == c.traces["mujoco"].meta["actuator"]
    assert data["controller"]["anti_windup"] == "back-calculation"
    for p in ("ideal", "mujoco"):
        m = data[p]
        # demanded by eq. 22, commanded (fitted into the range), applied: three numbers
        assert m["max_abs_tau_r_demand"] > 2 * LIMIT
        assert m["max_abs_tau_r"] == m["max_abs_tau_r_applied"] <= LIMIT
        assert 0.1 < m["saturated_fraction"] < 1.0
    assert "| max_abs_tau_r_applied | N m |" in report


def test_saturation_study_quick(tmp_path, capsys):
    """``wmr study saturation --quick``: at 0.1 m/s nothing clips and every variant gives the
    same run; at 1 m/s eq. 22 as it is winds up (> 1 m off), back-calculation converges. The
    JSON holds the CSV's rows; the paper presets' peak torques are their runs'."""
    out = tmp_path / "sat"
    rc = cli.main(["study", "saturation", "--quick", "--out", str(out)])
    assert rc == 0, capsys.readouterr().err
    for f in ("saturation.csv", "saturation.json", "saturation.png", "summary.md"):
        assert (out / f).stat().st_size > 200, f
    data = json.loads((out / "saturation.json").read_text())
    rows = {(r["anti_windup"], r["v_r"]): r for r in data["rows"]}
    slow_none, slow_aw = rows[("none", 0.1)], rows[("back-calculation", 0.1)]
    assert slow_none["saturated_time"] == 0.0 and slow_none["peak_demand"] < LIMIT
    assert slow_none["final_pos_error"] == slow_aw["final_pos_error"]
    fast_none, fast_aw = rows[("none", 1.0)], rows[("back-calculation", 1.0)]
    assert fast_none["final_pos_error"] > 1.0 and fast_none["peak_demand"] > 1e3
    assert fast_aw["final_pos_error"] < 1e-2 and fast_aw["peak_demand"] < 10.0
    assert fast_aw["saturated_time"] > 0.3
    assert data["clip_onset"] == 1.0
    import csv

    with open(out / "saturation.csv") as fh:
        csv_rows = list(csv.DictReader(fh))
    assert [float(r["final_pos_error"]) for r in csv_rows] == pytest.approx(
        [r["final_pos_error"] for r in data["rows"]], rel=0, abs=0
    )
    paper = {p["preset"]: p for p in data["paper_presets"]}
    tr = loop.run(presets.get("paper-velocity").with_duration(5.0), "ideal")
    assert paper["paper-velocity"]["peak_tau"] == float(
        np.max(np.maximum(np.abs(tr["tau_r"]), np.abs(tr["tau_l"])))
    )
    assert paper["paper-velocity"]["time_over_limit"] == 0.0
    summary = (out / "summary.md").read_text()
    assert (
        "![saturation](saturation.png)" in summary
        and "## Where the paper's presets clip" in summary
    )


def test_saturation_scenario_is_the_documented_circle():
    sc = S.saturation_scenario(1.5, "conditional", "per-wheel")
    assert sc.reference.v == 1.5 and sc.reference.omega == 0.75  # radius 2 m
    assert (sc.initial.v, sc.initial.omega, sc.initial.pose_error) == (0.0, 0.0, (0.0,) * 3)
    assert sc.gains.kp == pytest.approx((9.0 * 16.0, 5.0 * 16.0))  # m wn^2
    assert sc.gains.kd == pytest.approx((2 * 4.0 * 9.0, 2 * 4.0 * 5.0))  # 2 zeta wn m
    assert sc.controller == ControllerParams("paper", (), "conditional", "per-wheel")


def test_scale_allocation_leaves_a_range_that_excludes_zero_out_of_the_factor():
    """A wheel past the DC motor's no-load speed can only brake (its range [-3, -0.5] N m
    excludes zero): no common factor reaches it, so it is clipped alone and the other wheel
    keeps its torque (a factor of 0 would have taken it too). Ranges that include zero: the
    common factor keeps the (tau_v, tau_w) direction, the most limited wheel at its bound."""
    from wmr.control.anti_windup import fit

    assert fit(1.0, 1.0, -3.0, -0.5, -1.5, 1.5, scale=True) == (-0.5, 1.0)
    assert fit(1.0, 1.0, -3.0, -0.5, -1.5, 1.5, scale=False) == (-0.5, 1.0)
    t_r, t_l = fit(3.0, 1.5, -1.5, 1.5, -1.5, 1.5, scale=True)
    assert (t_r, t_l) == (1.5, 0.75)  # factor 0.5 on both: the direction kept exactly
    assert fit(3.0, 1.5, -1.5, 1.5, -1.5, 1.5, scale=False) == (1.5, 1.5)
    assert fit(0.5, -0.25, -1.5, 1.5, -1.5, 1.5, scale=True) == (0.5, -0.25)  # within: as is

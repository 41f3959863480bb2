"""`wmr compare` and wmr.analysis.compare: outputs, JSON = report, and the plants' agreement.

The agreement tolerances come from the contact model, not from observed numbers: the ideal
model is rigid rolling, MuJoCo's soft tyre contact creeps (slip_v = body - encoder speed), and
creep moves momentum between the wheels' spin and the body.
"""

from __future__ import annotations

import json
import math
from dataclasses import replace

import numpy as np
import pytest

from wmr import cli, loop
from wmr.analysis import compare as C
from wmr.analysis import metrics
from wmr.analysis import responses as A
from wmr.model import RobotSpec
from wmr.outputs.report import fmt
from wmr.scenario import presets
from wmr.scenario.disturbances import Constant
from wmr.trace import Trace


def _run(capsys, *argv):
    rc = cli.main([str(a) for a in argv])
    cap = capsys.readouterr()
    return rc, cap.out, cap.err


def _table(md: str, header: str) -> dict[str, list[str]]:
    """Rows of the markdown table whose header starts with ``| header |``: first cell -> rest."""
    lines = md.splitlines()
    start = next(i for i, ln in enumerate(lines) if ln.startswith(f"| {header} |"))
    rows = {}
    for line in lines[start + 2 :]:
        if not line.startswith("|"):
            break
        cells = [c.strip() for c in line.strip("|").split("|")]
        rows[cells[0]] = cells[1:]
    return rows


def test_compare_cli_writes_everything_and_json_matches_report(tmp_path, capsys):
    out = tmp_path / "cmp"
    rc, stdout, err = _run(capsys, "compare", "tuned-circle", "--duration", "1.5", "--out", out)
    assert rc == 0, err
    assert "max_abs_dv" in stdout
    files = {p.name for p in out.iterdir()}
    assert {
        "report.md",
        "comparison.json",
        "scenario.toml",
        "trace-ideal.npz",
        "trace-mujoco.npz",
        "velocities.png",
        "velocity_errors.png",
        "torques.png",
        "observer.png",
        "path.png",
        "difference.png",
        "position_errors.png",
    } <= files
    data = json.loads((out / "comparison.json").read_text())
    assert set(data) >= {"ideal", "mujoco", "difference"}
    # The JSON holds the metrics of the saved traces, exactly (JSON float repr round-trips
    # float64, npz stores the arrays verbatim): recomputing them from trace-{plant}.npz must
    # give the same numbers bit for bit, and the pointwise differences are those of the traces.
    traces = {p: Trace.load(out / f"trace-{p}.npz") for p in C.PLANTS}
    for p in C.PLANTS:
        recomputed = metrics.compute(traces[p])
        assert recomputed.items() <= data[p].items(), p
    ti, tm = traces["ideal"], traces["mujoco"]
    diff = data["difference"]
    assert diff["max_abs_dv"] == float(np.max(np.abs(tm["v"] - ti["v"])))
    assert diff["max_abs_domega"] == float(np.max(np.abs(tm["omega"] - ti["omega"])))
    assert diff["max_pos_diff"] == float(np.max(np.hypot(tm["x"] - ti["x"], tm["y"] - ti["y"])))
    assert diff["max_abs_dv"] > 0.0  # two different plants: a zero would mean one trace twice
    md = (out / "report.md").read_text()
    # The report prints every metric with wmr.outputs.report.fmt (4 significant digits) from the
    # same numbers the JSON holds at full precision: formatting the JSON value must give the cell
    # exactly.
    table = _table(md, "metric")
    keys = set(data["ideal"]) | set(data["mujoco"])
    assert set(table) == keys
    for key, (_unit, ideal, mujoco, diff) in table.items():
        assert ideal == (fmt(data["ideal"][key]) if key in data["ideal"] else "")
        assert mujoco == (fmt(data["mujoco"][key]) if key in data["mujoco"] else "")
        assert diff == (fmt(data["difference"][key]) if key in data["difference"] else "")
    for key, (_unit, value) in _table(md, "plant difference").items():
        assert value == fmt(data["difference"][key])
    assert "effective" in md and "tau_k - m (e'_{k+1} - e'_k) / dt" in md
    # trajectory mode: position metrics on both plants
    assert "final_pos_error" in data["ideal"] and "final_pos_error" in data["mujoco"]


def test_compare_cli_refuses_bad_input_and_writes_nothing(tmp_path, capsys):
    out = tmp_path / "busy"
    out.mkdir()
    (out / "keep.txt").write_text("x")
    rc, _, err = _run(capsys, "compare", "tuned-velocity", "--duration", "0.5", "--out", out)
    assert rc == 2 and err.startswith("wmr: error: out:") and err.count("\n") == 1
    assert [p.name for p in out.iterdir()] == ["keep.txt"]
    rc, _, err = _run(capsys, "compare", "no-such", "--out", tmp_path / "x")
    assert rc == 2 and "study-incline" in err and err.count("\n") == 1
    rc, _, err = _run(
        capsys, "compare", "tuned-velocity", "--duration", "-1", "--out", tmp_path / "y"
    )
    assert rc == 2 and "duration" in err
    assert not (tmp_path / "x").exists() and not (tmp_path / "y").exists()


def test_undisturbed_plants_agree_within_the_tyre_creep():
    """No disturbance, tuned-velocity (v 0.1 -> 2 m/s, omega 0 -> 1 rad/s at up to 1.2 N m).

    v: while the tyres creep (slip_v up to ~3 cm/s in the 1.2 N m start), the wheels spin
    faster than the body rolls: their spin inertia 2 J_w / r^2 = 0.25 kg takes momentum
    ``0.25 kg * slip`` the rigid ideal model gives the body. So |dv| <= (2 J_w / r^2) max|slip_v|
    / m_v, plus the loop's reaction to it; bound: twice that (~1.7e-3 m/s).
    omega: the plants' yaw rates can differ by no more than the yaw creep itself
    (slip_w = gyro - encoder yaw rate) that the ideal model does not have.
    """
    sc = replace(presets.get("tuned-velocity"), disturbances=()).with_duration(10.0)
    c = C.compare(sc)
    mj = c.traces["mujoco"]
    spec = RobotSpec()
    wheel_mass = 2.0 * spec.wheel_spin_inertia / spec.wheel_radius**2
    bound_v = 2.0 * wheel_mass * np.max(np.abs(mj["slip_v"])) / mj.meta["m_v"]
    assert c.difference["max_abs_dv"] < bound_v
    assert c.difference["max_abs_domega"] < np.max(np.abs(mj["slip_w"]))
    # and absolutely small against the 2 m/s and 1 rad/s being tracked: < 0.1 %
    assert c.difference["max_abs_dv"] < 2e-3 and c.difference["max_abs_domega"] < 1e-3
    assert mj.meta["mujoco_warnings"] == {}


def test_effective_disturbance_is_the_step_mean_of_delta_on_the_ideal_plant():
    """On the ideal plant dbar_k = tau_k - m (e'_{k+1} - e'_k)/dt is exactly the mean of delta
    over the step: a constant d_v = 3 N plus the ramp's m v_d' = 9 * 0.5 N. Tolerance 1e-8 N:
    float rounding of m (de'/dt) with de' ~ 1e-3 and dt = 1e-3 (relative 1e-13 of ~10 N / dt)."""
    sc = replace(
        presets.get("tuned-ramp"), disturbances=(Constant(channel="v", amplitude=3.0),)
    ).with_duration(2.0)
    tr = loop.run(sc, "ideal")
    eff = A.effective_disturbance(tr)
    expect = 3.0 + tr.meta["m_v"] * sc.reference.v_rate
    assert np.max(np.abs(eff["v"][:-1] - expect)) < 1e-8
    assert np.max(np.abs(eff["omega"][:-1] - tr.meta["m_w"] * sc.reference.omega_rate)) < 1e-8


def test_incline_dob_settles_at_the_gravity_pull():
    """On the straight part of the 10 deg slope the DOB's estimate is m g sin(alpha), m the
    robot's total mass (8.75 kg: the wheels' spin inertia in m_v = 9 kg resists acceleration,
    not gravity, and the speed is constant in steady state). Window: P more than 0.5 m past
    the foot fillet (the DOB settles in ~5/gamma = 0.25 s, i.e. 0.25 m at 1 m/s, after the
    rear caster, 0.12 m behind P, has left the fillet) and 0.3 m before the crest fillet (the
    front caster, 0.12 m ahead, must not reach it). 5 %: the issue's requirement; measured
    agreement is ~1e-4 (the estimate's ripple from the contact averages out over > 2 s)."""
    sc = presets.get("study-incline")
    tr = loop.run(sc, "mujoco")
    inc = sc.arena.incline
    x = tr["x"]
    on_slope = (x > inc.start + inc.tangent + 0.5) & (x < inc.crest_x - inc.tangent - 0.3)
    assert on_slope.sum() > 2000  # > 2 s at 1 m/s
    pull = RobotSpec().total_mass * 9.81 * math.sin(inc.alpha)
    assert np.mean(tr["delta_hat_v"][on_slope]) == pytest.approx(pull, rel=0.05)
    eff = A.effective_disturbance(tr)
    assert np.mean(eff["v"][on_slope]) == pytest.approx(pull, rel=0.05)
    # Tight: the contact's ripple in the estimate averages out over the > 2.8 s window and the
    # steady climb needs no inertial force (measured 7.9e-5 for delta_hat, 7.5e-5 for dbar);
    # 1e-3.
    assert np.mean(tr["delta_hat_v"][on_slope]) == pytest.approx(pull, rel=1e-3)
    assert np.mean(eff["v"][on_slope]) == pytest.approx(pull, rel=1e-3)
    assert tr.meta["mujoco_warnings"] == {}


@pytest.mark.parametrize("kind", ["dob", "none", "tde", "eso"])
@pytest.mark.parametrize("law", ["paper", "kanayama"])
def test_compare_runs_every_baseline(kind, law):
    """Every observer kind and tracking law runs on both plants through compare: finite
    metrics, and the plants stay together (tuned-circle from a small pose error, 2 s: a position
    difference above 5 cm would mean one plant lost the reference; creep alone gives mm).

    The small initial error keeps every wheel torque below the 1.5 N m motor limit: from the
    preset's E_p(0) = [2, 1, 0.5] the Kanayama law commands 2.6 N m, MuJoCo clips it and the
    ideal plant (no torque limit) does not, so without an observer the plants part by ~18 cm.
    """
    from wmr.scenario import InitialState
    from wmr.scenario.params import TrackingParams

    base = presets.get("tuned-circle")
    sc = replace(
        base,
        observer=replace(base.observer, kind=kind),
        initial=InitialState(v=2.0, omega=1.0, pose_error=(0.2, 0.1, 0.05)),
        tracking=TrackingParams(rho=base.tracking.rho, law=law),
    ).with_duration(2.0)
    c = C.compare(sc)
    assert c.metrics["ideal"]["max_abs_tau_r"] < 1.5 and c.metrics["ideal"]["max_abs_tau_l"] < 1.5
    for p in C.PLANTS:
        assert all(math.isfinite(v) for v in c.metrics[p].values()), (p, c.metrics[p])
    assert c.difference["max_pos_diff"] < 0.05
    # Tight: tyre creep alone, ~4e-3 m/s laterally in the 1 rad/s turn over 2 s, partly
    # corrected by the tracking law (measured at most 3.6e-3 m, over all 8 cases); 1 cm.
    assert c.difference["max_pos_diff"] < 0.01


def test_torque_figure_shows_commanded_applied_and_the_motor_limit():
    """A command beyond the 1.5 N m limit: the figure labels the controller's torque as
    commanded, draws what the motors applied (clipped) and the limit lines at +-1.5 N m from
    trace.meta["torque_limit"]; a trace without a limit (ideal plant) has no limit lines."""
    from wmr import plots

    t = np.linspace(0.0, 1.0, 101)
    cmd = 3.0 * np.sin(2 * np.pi * t)
    mj = Trace(
        {
            "t": t,
            "tau_r": cmd,
            "tau_l": -cmd,
            "tau_r_applied": np.clip(cmd, -1.5, 1.5),
            "tau_l_applied": np.clip(-cmd, -1.5, 1.5),
        },
        {"scenario": "s", "torque_limit": [[-1.5, 1.5], [-1.5, 1.5]]},
    )
    ideal = Trace({"t": t, "tau_r": cmd, "tau_l": -cmd}, {"scenario": "s"})
    fig = plots.torques([("ideal", ideal), ("mujoco", mj)])
    for ax in fig.axes:
        labels = [line.get_label() for line in ax.get_lines()]
        side = "r" if "right" in ax.get_ylabel() else "l"
        assert f"tau_{side} commanded (ideal)" in labels
        assert f"tau_{side} commanded (mujoco)" in labels
        assert f"tau_{side} applied (mujoco)" in labels
        assert f"tau_{side} applied (ideal)" not in labels  # the ideal plant has no motor limit
        levels = sorted(
            line.get_ydata()[0] for line in ax.get_lines() if line.get_linestyle() == ":"
        )
        assert levels == [-1.5, 1.5]
        applied = next(
            line for line in ax.get_lines() if line.get_label() == f"tau_{side} applied (mujoco)"
        )
        assert np.max(np.abs(applied.get_ydata())) == 1.5
    fig = plots.torques(ideal)
    assert not [line for ax in fig.axes for line in ax.get_lines() if line.get_linestyle() == ":"]

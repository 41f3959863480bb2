"""The controller's model is not the robot (issue 16, item 1): ``[nominal]``.

Both plants simulate the true robot; the built-in controller, its observer and every plug-in
(``Measurement.robot``) get the nominal one. Checked here: the table's validation and TOML
round trip; an unset table changes nothing (the same object, so every trace stays bit for bit:
also tests/test_golden.py); on the ideal plant with a mismatch, the sampled loop converges at
first order in dt to an independent continuous-time model of the true plant driven by the
nominal-model controller (wmr.analysis.continuous); a batch with a different nominal model per run
equals its single runs bit for bit; plug-ins see the nominal model; the metadata says it.
"""

from __future__ import annotations

import json
import math
import tomllib
from dataclasses import replace

import numpy as np
import pytest

from wmr import api, cli, loop, scenario
from wmr.analysis.continuous import solve
from wmr.batch import run as batch_run
from wmr.errors import EXIT_BAD_INPUT, ConfigError
from wmr.plants import nominal_robot
from wmr.scenario import NominalModel, presets

TRUE = nominal_robot()
# 30 % heavy on v, 30 % light on omega, a 5 % larger wheel and a 5 % narrower track
MISMATCH = NominalModel(
    m_v=1.3 * TRUE.m_v,
    m_w=0.7 * TRUE.m_w,
    wheel_radius=1.05 * TRUE.r,
    half_track=0.95 * TRUE.R,
)


def test_an_unset_table_is_the_robot_itself():
    assert not NominalModel().active
    assert NominalModel().of(TRUE) is TRUE  # the same object: nothing the loop computes moves
    believed = MISMATCH.of(TRUE)
    assert (believed.m_v, believed.m_w, believed.r, believed.R) == (
        1.3 * TRUE.m_v,
        0.7 * TRUE.m_w,
        1.05 * TRUE.r,
        0.95 * TRUE.R,
    )
    assert believed.d == TRUE.d  # not a nominal field: the robot's own
    # one field set: the others are the robot's
    only = NominalModel(m_v=12.0).of(TRUE)
    assert (only.m_v, only.m_w, only.r, only.R) == (12.0, TRUE.m_w, TRUE.r, TRUE.R)


@pytest.mark.parametrize(
    "field, value, message",
    [
        ("m_v", 0.0, "nominal.m_v: must be > 0, got 0.0"),
        ("m_w", -5.0, "nominal.m_w: must be > 0, got -5.0"),
        ("wheel_radius", math.inf, "nominal.wheel_radius: must be finite, got inf"),
        ("half_track", math.nan, "nominal.half_track: must be finite, got nan"),
    ],
)
def test_bad_values_name_the_field(field, value, message):
    with pytest.raises(ConfigError) as info:
        NominalModel(**{field: value})
    assert str(info.value) == message


def test_the_cli_refuses_a_bad_nominal_mass_and_writes_nothing(tmp_path, capsys):
    text = scenario.dumps(presets.get("paper-velocity").with_duration(0.01))
    path = tmp_path / "bad.toml"
    path.write_text(text + "\n[nominal]\nm_v = -9.0\n")
    out = tmp_path / "out"
    rc = cli.main(["run", str(path), "--out", str(out), "--no-figures"])
    err = capsys.readouterr().err
    assert rc == EXIT_BAD_INPUT
    assert err == "wmr: error: nominal.m_v: must be > 0, got -9.0\n"
    assert not out.exists()


def test_an_unknown_nominal_key_is_refused():
    data = scenario.to_dict(presets.get("paper-velocity"))
    data["nominal"] = {"mass": 9.0}
    with pytest.raises(ConfigError) as info:
        scenario.from_dict(data)
    assert str(info.value) == (
        "nominal.mass: unknown key; valid keys: m_v, m_w, wheel_radius, half_track"
    )


def test_toml_round_trip():
    sc = replace(presets.get("tuned-circle"), nominal=NominalModel(m_v=11.7, half_track=0.15))
    text = scenario.dumps(sc)
    assert "\n[nominal]\nm_v = 11.7\nhalf_track = 0.15\n" in text
    assert scenario.from_dict(tomllib.loads(text)) == sc
    # an unset table is not written
    assert "[nominal]" not in scenario.dumps(presets.get("tuned-circle"))


# --- the ideal plant with a mismatch against the continuous-time model --------------------

T_COMPARE = 6.0  # [s]: the paper presets' transients and several disturbance periods
STRIDE_T = 0.05  # [s]: compare every 50 ms
COMPARED = ("v", "omega", "x", "y", "theta", "e_v", "e_w")


def _mismatched(name: str):
    return replace(presets.get(name).with_duration(T_COMPARE), nominal=MISMATCH)


@pytest.fixture(scope="module")
def references():
    """solve_ivp of the true plant driven by the nominal-model controller (rtol = atol =
    1e-10: error ~1e-9, negligible against the sampled loop's O(dt) = 1e-3)."""
    t_eval = np.arange(0.0, T_COMPARE + 1e-9, STRIDE_T)
    return {
        name: solve(_mismatched(name), TRUE, t_eval=t_eval)
        for name in ("paper-velocity", "paper-circle")
    }


def _errors(name: str, dt: float, ref) -> dict[str, float]:
    tr = loop.run(replace(_mismatched(name), control_dt=dt), "ideal", progress=False)
    stride = int(round(STRIDE_T / dt))
    assert np.allclose(tr["t"][::stride], ref["t"], rtol=0, atol=1e-12)
    return {k: float(np.max(np.abs(tr[k][::stride] - ref[k]))) for k in COMPARED}


@pytest.mark.parametrize("name", ["paper-velocity", "paper-circle"])
def test_a_mismatch_on_the_ideal_plant_is_the_true_plant_under_the_nominal_controller(
    name, references
):
    ref = references[name]
    errs = [_errors(name, dt, ref) for dt in (2e-3, 1e-3, 5e-4)]
    dt = 1e-3
    matched = solve(presets.get(name).with_duration(T_COMPARE), TRUE, t_eval=ref["t"])
    for k in COMPARED:
        # O(dt), as without a mismatch (tests/test_loop.py: the ZOH is a dt/2 delay of the
        # force, amplified by the lightly damped loops): tolerance 10 dt
        assert errs[1][k] <= 10.0 * dt, (k, errs[1][k])
        # first-order convergence: halving dt halves the error, up to the next order's
        # O(dt) relative residual (~0.5 %): (1.9, 2.1)
        for coarse, fine in ((errs[0], errs[1]), (errs[1], errs[2])):
            assert 1.9 < coarse[k] / fine[k] < 2.1, (k, coarse[k], fine[k])
    # the mismatch matters: the matched loop is far from the mismatched reference in some
    # signal (more than 10x the tolerance), so ignoring [nominal] would fail the check above
    assert max(np.max(np.abs(matched[k] - ref[k])) for k in COMPARED) > 100.0 * dt


# --- plug-ins, batches, metadata ---------------------------------------------------------


class _Spy(api.Controller):
    """Zero torques; remembers the robot its measurement carries."""

    def reset(self, measurement):
        self.robot = measurement.robot

    def compute(self, measurement):
        assert measurement.robot is self.robot
        return 0.0, 0.0


@pytest.mark.parametrize("plant", ["ideal", "mujoco"])
def test_a_plugin_sees_the_nominal_model(plant):
    sc = replace(presets.get("paper-velocity").with_duration(0.01), nominal=MISMATCH)
    spy = _Spy()
    tr = loop.run(sc, plant, controller=spy, progress=False)
    assert spy.robot == MISMATCH.of(TRUE)
    # the metadata: the true robot, and what the controller believed
    assert (tr.meta["m_v"], tr.meta["m_w"]) == (TRUE.m_v, TRUE.m_w)
    assert tr.meta["nominal"] == {
        "m_v": 1.3 * TRUE.m_v,
        "m_w": 0.7 * TRUE.m_w,
        "r": 1.05 * TRUE.r,
        "R": 0.95 * TRUE.R,
    }
    json.dumps(tr.meta)  # serializable as metrics.json stores it


def test_no_nominal_table_no_nominal_metadata():
    tr = loop.run(presets.get("paper-velocity").with_duration(0.01), "ideal", progress=False)
    assert "nominal" not in tr.meta


@pytest.mark.parametrize("plant", ["ideal", "mujoco"])
def test_a_batch_of_different_nominal_models_equals_its_single_runs(plant):
    base = presets.get("tuned-circle").with_duration(0.3)
    scs = [
        base,
        replace(base, nominal=NominalModel(m_v=0.5 * TRUE.m_v)),
        replace(base, nominal=MISMATCH),
    ]
    res = batch_run(scs, plant, keep_traces="all")
    assert res.status == ["completed"] * 3
    for i, sc in enumerate(scs):
        single = loop.run(sc, plant, progress=False)
        assert res.traces[i].equal(single), i
    # and the nominal model changed the runs (a batch that ignored it would equal run 0)
    assert not res.traces[1].equal(res.traces[0])
    assert not res.traces[2].equal(res.traces[0])


def test_a_sweep_over_the_nominal_mass_runs_each_believed_mass(tmp_path, capsys):
    """``--grid nominal.m_v=...`` on a scenario without a [nominal] table: each row is the
    single run with that nominal mass (metrics to 1e-12 relative: the batch is bit for bit
    but for the order of the metric sums, ~1e-16 x log(runs))."""
    import pyarrow.parquet as pq

    from wmr.analysis import metrics

    out = tmp_path / "out"
    masses = (0.5 * TRUE.m_v, 2.0 * TRUE.m_v)
    rc = cli.main(
        [
            "sweep",
            "tuned-velocity",
            "--duration",
            "0.5",
            "--workers",
            "1",
            "--no-figures",
            "--grid",
            f"nominal.m_v={masses[0]!r},{masses[1]!r}",
            "--out",
            str(out),
        ]
    )
    assert (rc, capsys.readouterr().err) == (0, "")
    rows = pq.read_table(out / "results.parquet").to_pylist()
    assert [r["nominal.m_v"] for r in rows] == list(masses)
    base = presets.get("tuned-velocity").with_duration(0.5)
    for row, mass in zip(rows, masses, strict=True):
        want = metrics.compute(
            loop.run(replace(base, nominal=NominalModel(m_v=mass)), "ideal", progress=False)
        )
        assert math.isclose(row["rms_de_v"], want["rms_de_v"], rel_tol=1e-12)
    assert rows[0]["rms_de_v"] != rows[1]["rms_de_v"]  # the believed mass matters


def test_the_predicted_spectral_radius_of_a_mismatched_loop_is_its_growth_per_step():
    """[nominal] with a wrong m_v and a wrong wheel radius (the controller's wheel-torque map
    then delivers r_n / r of the force it commands): the prediction the run records
    (metadata "predicted", wmr.analysis.stability with the nominal and the true robot) is the growth
    per step of the velocity error just past the sampled loop's stability bound, on the ideal
    plant through the scenario alone. Tolerance 1e-12 relative, as tests/test_stability.py
    justifies it (the dominant mode alone is left by step M; rounding adds ~eps per step)."""
    from scipy.optimize import brentq

    from wmr.actuators import ActuatorSpec
    from wmr.analysis import stability
    from wmr.scenario import InitialState, Scenario
    from wmr.scenario.params import Gains, ObserverParams
    from wmr.scenario.references import VelocityReference

    dt, n, m = 1e-3, 3000, 1500
    nominal = NominalModel(m_v=0.8 * TRUE.m_v, wheel_radius=1.1 * TRUE.r)
    kp = TRUE.m_v / dt**2  # the slow PD root near 0, away from the bound (as in test_stability)

    def scenario(kd):
        return Scenario(
            name="bound",
            mode="velocity",
            duration=n * dt,
            reference=VelocityReference(v=0.0, omega=0.0),
            gains=Gains(kp=(kp, 5.76), kd=(kd, 4.2)),
            observer=ObserverParams(kind="dob", gamma=(20.0, 20.0)),
            initial=InitialState(v=0.01, omega=0.01),
            actuator=ActuatorSpec(torque_limit=math.inf),
            nominal=nominal,
        )

    def rho(kd):
        return stability.predict(scenario(kd), nominal.of(TRUE), TRUE).spectral_radius[0]

    # the derivative gain the sample rate takes (~2 m / dt), bracketed by a scan
    kd_star = brentq(lambda k: rho(k) - 1.0, 1.8 * TRUE.m_v / dt, 1.9 * TRUE.m_v / dt)
    kd = 1.001 * kd_star
    tr = loop.run(scenario(kd), "ideal", progress=False)
    predicted = tr.meta["predicted"]
    assert predicted["verdict"]["v"] == "unstable"
    assert predicted["spectral_radius"]["v"] == rho(kd)
    de = tr["de_v"]
    assert (abs(de[n]) / abs(de[m])) ** (1.0 / (n - m)) == pytest.approx(rho(kd), rel=1e-12)
    # the wheel radius matters: without its gain in the prediction the radius is off
    matched_r = replace(nominal, wheel_radius=None)
    assert stability.predict(scenario(kd), matched_r.of(TRUE), TRUE).spectral_radius[0] < 1.0


def test_wmr_run_warns_of_a_loop_the_nominal_model_makes_unstable(tmp_path, capsys):
    """The time-delay estimator on a nominal m_v 2.5x the robot's: its sampled loop is
    unstable above nominal/true ~ 2 (tests/test_mismatch_study.py), so `wmr run` warns before
    the run, from the controller's model and the robot's, while the matched run says nothing."""
    from wmr.scenario.params import ObserverParams

    base = replace(
        presets.get("tuned-velocity").with_duration(0.01), observer=ObserverParams(kind="tde")
    )
    lines = {}
    for label, sc in (
        ("matched", base),
        ("heavy", replace(base, nominal=NominalModel(m_v=2.5 * TRUE.m_v))),
    ):
        path = tmp_path / f"{label}.toml"
        path.write_text(scenario.dumps(sc))
        rc = cli.main(["run", str(path), "--out", str(tmp_path / label), "--no-figures"])
        assert rc == 0
        lines[label] = [ln for ln in capsys.readouterr().err.splitlines() if "warning" in ln]
    assert lines["matched"] == []
    (warning,) = lines["heavy"]
    assert warning.startswith("wmr: warning: controller: sampled loop unstable on the v channel")
    assert "omega" not in warning  # the yaw channel's model is the robot's

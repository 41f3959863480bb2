"""wmr identify --model reduced, the excitation scenarios, wmr replay and the closed loop of
examples/identification/identify_mass.py (issue 16, items 4-5)."""

from __future__ import annotations

import importlib.util
import tomllib
from pathlib import Path

import numpy as np
import pytest

from wmr import cli, loop
from wmr import scenario as S
from wmr.errors import PluginError
from wmr.identify import log as L
from wmr.identify import reduced, replay
from wmr.identify.excitation import EXCITATION_SCENARIOS, excitation_scenario
from wmr.model import RobotSpec
from wmr.plants import nominal_robot
from wmr.scenario import MeasurementNoise

ROOT = Path(__file__).resolve().parents[1]
TRUE = nominal_robot()


def _fit(sc, plant="ideal", friction="both"):
    return reduced.fit(L.from_trace(loop.run(sc, plant)), friction)


@pytest.mark.parametrize("signal", ["chirp", "prbs"])
@pytest.mark.parametrize("friction", ["none", "both"])
def test_ideal_plant_recovers_the_inertias_to_round_off(signal, friction):
    """The ideal plant's ZOH step is v_{k+1} = v_k + tau_v dt / m_v exactly (no friction, no
    disturbance): the summed identity is consistent to round-off, and least squares returns
    m_v, m_w to the data's rounding (measured: <= 3e-15 relative; 1e-12 leaves the columns'
    conditioning, ~1e3, room), the friction terms at round-off (measured <= 1e-12)."""
    f = _fit(excitation_scenario("x", signal, duration=2.0), friction=friction)
    assert f.m_v == pytest.approx(TRUE.m_v, rel=1e-12, abs=0)
    assert f.m_w == pytest.approx(TRUE.m_w, rel=1e-12, abs=0)
    for ch in (f.v, f.omega):
        for k in set(ch.names) - {"m"}:
            assert abs(ch.estimate[k]) < 1e-10, (ch.channel, k)


def test_intervals_cover_the_truth_over_seeds():
    """Measurement noise 0.01 m/s and 0.01 rad/s (white, seeded), 40 seeds of a 2 s chirp,
    every friction term fitted: each 95 % interval is a Bernoulli(0.95) trial, so the count
    that covers the truth is Binomial(40, 0.95): P(count <= 32) = 1.3e-4 and the band 33..40
    fails a correct method with probability 7e-4 (scipy.stats.binom.cdf(32, 40, 0.95)); a
    method whose intervals were half as wide (nominal 68 %) would cover ~27 of 40. Measured
    (seeds 0-39): 38 for m_v, 40 for m_w."""
    cover = {"v": 0, "omega": 0}
    widths = []
    for seed in range(40):
        noise = MeasurementNoise(v=0.01, omega=0.01, seed=seed)
        f = _fit(excitation_scenario("x", "chirp", duration=2.0, noise=noise))
        cover["v"] += f.v.covers("m", TRUE.m_v)
        cover["omega"] += f.omega.covers("m", TRUE.m_w)
        widths.append(np.diff(f.v.interval["m"])[0])
        assert abs(f.v.lag1) < 0.2  # white residual: the assumptions hold (|lag1| ~ 1/sqrt(n))
    assert 33 <= cover["v"] <= 40 and 33 <= cover["omega"] <= 40, cover
    assert 0.0 < np.mean(widths) < 0.1  # informative: +-0.5 % of 9 kg at this noise


@pytest.fixture(scope="module")
def mujoco_fits():
    out = {}
    for payload in (0.0, 2.0):
        sc = excitation_scenario("x", "chirp", duration=4.0, robot=RobotSpec(payload_mass=payload))
        out[payload] = _fit(sc, "mujoco")
    return out


def test_mujoco_inertias_within_one_percent(mujoco_fits):
    """Contact physics: the tyre creep and the caster are not in the reduced model (the
    residual is correlated, lag-1 ~ 1), but the inertias come within 1 % of the compiled
    model's reduced inertia (measured: +0.15 % m_v, +0.32 % m_w)."""
    f = mujoco_fits[0.0]
    assert f.m_v == pytest.approx(TRUE.m_v, rel=0.01)
    assert f.m_w == pytest.approx(TRUE.m_w, rel=0.01)
    assert f.v.lag1 > 0.9  # and the report says the intervals do not hold there


def test_mujoco_recovers_a_payloads_added_mass(mujoco_fits):
    """A 2 kg payload at P adds 2 kg to m_v and its own small inertia (0.002 kg m^2) to m_w:
    the difference of the two fits is 2 kg within 1 % (measured 2.0034 kg: the contact
    model's bias cancels in the difference)."""
    added = mujoco_fits[2.0].m_v - mujoco_fits[0.0].m_v
    assert added == pytest.approx(2.0, rel=0.01)
    assert mujoco_fits[2.0].m_v == pytest.approx(
        nominal_robot(RobotSpec(payload_mass=2.0)).m_v, rel=0.01
    )


def test_excitation_stays_within_the_motors_and_the_arena():
    """Open loop, within the 1.5 N m motors (the applied torques are the commands), bounded:
    measured |v| <= 0.76 m/s and 1.3 m of travel over the 10 s chirp."""
    for name, sc in EXCITATION_SCENARIOS.items():
        tr = loop.run(sc, "ideal")
        assert np.array_equal(tr["tau_r"], tr["tau_r_applied"]), name
        assert np.abs(tr["tau_r"]).max() <= 1.2, name
        assert np.abs(tr["v"]).max() < 1.0 and np.ptp(tr["x"]) < 2.0, name


def test_excitation_over_the_motor_limit_is_refused():
    sc = excitation_scenario("x", "chirp", duration=0.1, params={"forward": 1.0, "turn": 0.8})
    with pytest.raises(
        PluginError, match=r"forward \+ turn = 1.8 N m exceeds the actuator's limit of 1.5 N m"
    ):
        loop.run(sc, "ideal")


def test_replay_of_an_ideal_run_on_the_ideal_plant_reproduces_it():
    """The same torques on the same plant from the same state: the only difference is the
    initial v, read back from the wheel speeds r (w_r + w_l) / 2 (a few ulps), which the open
    loop carries unchanged; measured: 1.1e-16 m/s, pose and yaw rate bit-identical."""
    tr = loop.run(excitation_scenario("x", "prbs", duration=1.0), "ideal")
    _, res = replay.replay(L.from_trace(tr), "ideal")
    for name, r in res.items():
        assert r["max_abs"] <= 1e-15, name


def test_cli_identify_writes_a_nominal_table_a_scenario_takes(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert (
        cli.main(["run", "identify-chirp", "--duration", "1", "--out", "run", "--no-figures"]) == 0
    )
    capsys.readouterr()
    assert cli.main(["identify", "run", "--out", "id", "--no-figures"]) == 0
    out = capsys.readouterr().out
    assert out.startswith("m_v = 9  (95 %: [9, 9])\nm_w = 5  (95 %: [5, 5])\n")
    assert sorted(p.name for p in (tmp_path / "id").iterdir()) == [
        "fit.json",
        "log.csv",
        "nominal.toml",
        "report.md",
    ]
    nominal = tomllib.loads((tmp_path / "id" / "nominal.toml").read_text())["nominal"]
    assert nominal["m_v"] == pytest.approx(9.0, rel=1e-12)
    # pasted into the run's own scenario, the table is that scenario's [nominal]
    run_toml = (tmp_path / "run" / "scenario.toml").read_text()
    (tmp_path / "s.toml").write_text(
        run_toml + "\n" + (tmp_path / "id" / "nominal.toml").read_text()
    )
    assert S.load(tmp_path / "s.toml").nominal.m_v == nominal["m_v"]
    # the same fit from the exported log as from the run directory
    assert cli.main(["identify", "id/log.csv", "--out", "id2", "--no-figures"]) == 0
    assert (tmp_path / "id2" / "fit.json").read_text().replace("id/log.csv", "run") == (
        tmp_path / "id" / "fit.json"
    ).read_text()
    # the output is not overwritten without --force
    assert cli.main(["identify", "run", "--out", "id", "--no-figures"]) == 2


def test_mjcf_without_the_extra_is_one_line(tmp_path, monkeypatch, capsys):
    from wmr.identify import mjcf

    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(mjcf, "sysid_missing", lambda: "tabulate")
    assert cli.main(["identify", "whatever", "--model", "mjcf"]) == 2
    assert capsys.readouterr().err == (
        "wmr: error: model: 'mjcf' needs MuJoCo's sysid extra (missing module 'tabulate'): "
        "pip install 'wmr[identify]' (mujoco[sysid]); or use --model reduced\n"
    )
    assert cli.main(["identify", "whatever", "--model", "sysid"]) == 2
    assert capsys.readouterr().err == "wmr: error: model: 'sysid' is not one of 'reduced', 'mjcf'\n"
    assert list(tmp_path.iterdir()) == []


def _example():
    path = ROOT / "examples" / "identification" / "identify_mass.py"
    spec = importlib.util.spec_from_file_location("identify_mass", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.mark.parametrize("plant", ["ideal", "mujoco"])
def test_the_identified_nominal_brings_the_tracking_back(plant):
    """A 30 % m_v error moves the tracking run off the correctly modelled one by ~1e-2 m (rms
    pose-error difference, 3 s of tuned-circle); the identified [nominal] brings it back: to
    round-off on the ideal plant (identified m_v exact), within the MuJoCo fit's +0.15 % on
    contact physics (measured 2e-4 m vs 1e-2 m: at least 10 times closer)."""
    res = _example().close_the_loop(plant, excitation=2.0, duration=3.0)
    rows = res["rows"]
    assert rows["wrong"]["deviation"] > 1e-3
    if plant == "ideal":
        assert rows["identified"]["deviation"] < 1e-12
    else:
        assert rows["identified"]["deviation"] < rows["wrong"]["deviation"] / 10

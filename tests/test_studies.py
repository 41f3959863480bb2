"""Rejection and noise studies: the sinusoid fit, measured rejection vs the analytic curves,
DOB vs no observer on both plants, the noise amplification of TDE, the study CLI."""

from __future__ import annotations

import json
import math
from dataclasses import replace

import numpy as np
import pytest

from wmr import cli, loop, studies
from wmr.analysis import responses as A
from wmr.plants import nominal_robot
from wmr.scenario import presets
from wmr.scenario.presets import TUNED_GAINS


def test_fit_sinusoid_recovers_amplitude_phase_offset_over_integer_periods():
    """Over an integer number of periods on a uniform grid, sin/cos/1 are orthogonal to every
    other harmonic of the window, so a 3rd harmonic and a constant do not leak: the fit is
    exact to float rounding (1e-9). White noise of rms 0.1 over n = 4000 samples leaves an
    amplitude error of ~0.1 sqrt(2/n) = 2e-3: bound 1e-2 (5 sigma)."""
    t = np.arange(0.0, 10.0 + 1e-12, 1e-3)
    f = 2.0
    y = 0.7 * np.sin(2 * math.pi * f * t + 0.4) + 0.3 * np.sin(2 * math.pi * 3 * f * t) + 1.5
    fit = A.fit_sinusoid(t, y, f, periods=8)
    assert fit["amplitude"] == pytest.approx(0.7, abs=1e-9)
    assert fit["phase"] == pytest.approx(0.4, abs=1e-9)
    assert fit["offset"] == pytest.approx(1.5, abs=1e-9)
    assert fit["n"] == 4000
    noisy = y + np.random.default_rng(0).normal(0.0, 0.1, len(t))
    assert A.fit_sinusoid(t, noisy, f, periods=8)["amplitude"] == pytest.approx(0.7, abs=1e-2)
    with pytest.raises(ValueError, match="period"):
        A.fit_window(t, 0.05)  # 20 s period in a 10 s record


def test_dob_continuous_curve_is_the_documented_error_amplitude():
    """|1 - G| of the continuous DOB, G = gamma / (s + gamma): w / sqrt(w^2 + gamma^2)."""
    s = np.array([0.1, 1.0, 10.0, 50.0])
    c = A.continuous_response("dob", s, 9.0, 1.0, 1.0, gamma=20.0)
    w = 2 * math.pi * s
    # two evaluations of the same closed form (complex abs vs hypot): rounding only, 1e-12
    np.testing.assert_allclose(c["estimation"], w / np.hypot(w, 20.0), rtol=1e-12, atol=0)


@pytest.fixture(scope="module")
def dob_sweep():
    cfg = replace(
        studies.RejectionConfig(),
        observers=("dob",),
        plants=("ideal",),
        frequencies=tuple(np.logspace(math.log10(0.05), math.log10(50.0), 7)),
    )
    return studies.rejection_study(cfg)


def test_dob_rejection_on_the_ideal_plant_follows_the_analytic_curve(dob_sweep):
    """Measured steady ripple |e'|/A and estimation error |dbar - delta_hat|/A of the DOB on the
    ideal plant, 0.05-50 Hz, both channels: within 5 % of the continuous curves (the sampled
    loop adds ~1 % at dt = 1 ms: one step of delay against 1/gamma = 50 steps), and within
    0.5 % of the exact sampled-loop response (left: the start transient, decayed to e^{-0.42 *
    15} < 2e-3 below 1 Hz, and the fit's leakage of its slow decay above)."""
    assert len(dob_sweep) == 14
    for r in dob_sweep:
        assert r["ripple"] == pytest.approx(r["ripple_continuous"], rel=0.05), r
        assert r["estimation"] == pytest.approx(r["estimation_continuous"], rel=0.05), r
        assert r["ripple"] == pytest.approx(r["ripple_discrete"], rel=0.005), r
        assert r["estimation"] == pytest.approx(r["estimation_discrete"], rel=0.005), r
        # Tight. Estimation: dbar - delta_hat is the DOB's own filter of dbar (exact step mean
        # on the ideal plant), independent of the loop's slow transient; its own transient
        # e^{-gamma t} is e^{-160} after 8 s: rounding only (measured 5.6e-15); 1e-9.
        assert r["estimation"] == pytest.approx(r["estimation_discrete"], rel=1e-9), r
        # Ripple: e' carries the loop's start transient, < 2e-3 of it left (see above) and
        # mostly absorbed by the fit's constant (measured 2.45e-4 at worst); 1e-3.
        assert r["ripple"] == pytest.approx(r["ripple_discrete"], rel=1e-3), r


def test_dob_rejection_on_mujoco_follows_the_analytic_curve():
    """Three frequencies across the band (0.2, 2, 20 Hz) on the MuJoCo plant: the DOB's ripple
    within 5 % of the continuous curve (the issue's band; the sampled loop alone accounts for
    ~1 %, measured 0.96-1.2 %), and within 0.5 % of the exact sampled-loop response (tyre creep
    at these small torques, < 0.35 N m per wheel; measured 1.5e-3 at worst)."""
    cfg = replace(
        studies.RejectionConfig(),
        frequencies=(0.2, 2.0, 20.0),
        plants=("mujoco",),
        observers=("dob",),
        transient_low=12.0,
    )
    rows = studies.rejection_study(cfg)
    assert len(rows) == 6
    for r in rows:
        assert r["ripple"] == pytest.approx(r["ripple_continuous"], rel=0.05), r
        assert r["ripple"] == pytest.approx(r["ripple_discrete"], rel=0.005), r
        assert r["max_abs_tau_wheel"] < 0.5, r  # no clipping, no slip


@pytest.mark.parametrize("plant", ["ideal", "mujoco"])
def test_dob_reduces_slow_ripple_tenfold_against_no_observer(plant):
    """0.2 Hz, 5 N on v and 1 N m on omega, gamma = 20 (passed explicitly, not inherited from
    the config's defaults): analytically the DOB leaves
    |1 - G| = w / sqrt(w^2 + gamma^2) = 0.063 of the PD loop's ripple (16x); the issue asks for
    >= 10x on both plants (MuJoCo adds only tyre creep, ~1e-4 relative at this torque)."""
    f, gamma = 0.2, 20.0
    cfg = replace(
        studies.RejectionConfig(),
        frequencies=(f,),
        plants=(plant,),
        observers=("dob", "none"),
        transient_low=12.0,
        amplitude_v=5.0,
        amplitude_w=1.0,
        gamma=gamma,
    )
    rows = studies.rejection_study(cfg)
    w = 2 * math.pi * f
    for ch in ("v", "omega"):
        dob = next(r for r in rows if r["observer"] == "dob" and r["channel"] == ch)
        none = next(r for r in rows if r["observer"] == "none" and r["channel"] == ch)
        assert dob["ripple"] * 10.0 <= none["ripple"], (ch, dob["ripple"], none["ripple"])
        # The ratio is 1 / |1 - G| = sqrt(w^2 + gamma^2) / w = 15.95 for the continuous loop;
        # the sampled DOB's extra half-step lag lowers it by ~gamma dt / 2 = 1 % (measured
        # 15.79 on both plants and channels); 2 %.
        ratio = none["ripple"] / dob["ripple"]
        assert ratio == pytest.approx(math.hypot(w, gamma) / w, rel=0.02), ch
        # Against the exact sampled-loop ratio: transient residue and (MuJoCo) tyre creep only
        # (measured 1.4e-5 ideal, 6.6e-5 MuJoCo); 1e-3.
        assert ratio == pytest.approx(none["ripple_discrete"] / dob["ripple_discrete"], rel=1e-3), (
            ch
        )
        # no saturation and no slip in this experiment: wheel torque far below 1.5 N m
        assert dob["max_abs_tau_wheel"] < 0.5 and none["max_abs_tau_wheel"] < 0.5


def test_eso_has_a_type_one_estimate():
    """wmr's ESO estimates (e', delta) from e': G = wo^2/(s + wo)^2, whose error at low
    frequency is 2 s/wo (not (s/wo)^2 as for (2 wo s + wo^2)/(s + wo)^2). At 0.5 Hz and
    wo = 40 the two differ by 2 wo / w = 25x; the sampled-exact response sits within 2 % of
    the former (one step of delay against 2/wo = 50 steps)."""
    robot = nominal_robot()
    f = 0.5
    d = A.discrete_response(
        "eso", f, robot.m_v, TUNED_GAINS.kp[0], TUNED_GAINS.kd[0], eso_bandwidth=40.0
    )
    c = A.continuous_response(
        "eso", f, robot.m_v, TUNED_GAINS.kp[0], TUNED_GAINS.kd[0], eso_bandwidth=40.0
    )
    w = 2 * math.pi * f
    assert d["estimation"][0] == pytest.approx(c["estimation"], rel=0.02)
    assert d["estimation"][0] > 10 * (w / 40.0) ** 2
    # and the simulated ESO agrees with it (ideal plant, 0.5 Hz)
    cfg = replace(
        studies.RejectionConfig(),
        frequencies=(f,),
        plants=("ideal",),
        observers=("eso",),
        transient_low=12.0,
    )
    row = studies.rejection_study(cfg)[0]
    assert row["estimation"] == pytest.approx(row["estimation_discrete"], rel=0.005)


def test_noise_study_shows_tde_noise_amplification():
    """White noise on the measured v: TDE's estimate differentiates it, gain ~ sqrt(2) m/dt
    (12.7e3 N per m/s at m = 9, dt = 1 ms); the DOB's is ~ gamma m (180). Against the sampled
    loop's predicted response: the rms of a white signal over 5000 samples scatters by
    ~1/sqrt(2 * 5000) = 1 %, but the DOB's and ESO's outputs are low-passed (correlation time
    ~2/wo = 50 ms: ~100 independent samples in 5 s, scatter ~7 %): bound 15 % (2 sigma). The
    ratio TDE / DOB must exceed 20 (it is ~70 on both channels)."""
    rows = studies.noise_study(replace(studies.QUICK_NOISE, duration=6.0, settle=1.0))
    by = {(r["observer"], r["channel"]): r for r in rows}
    for ch in ("v", "omega"):
        for kind in ("dob", "tde", "eso", "none"):
            r = by[(kind, ch)]
            assert r["rms_tau"] == pytest.approx(r["rms_tau_predicted"], rel=0.15), r
            if kind != "none":
                assert r["rms_estimation_error"] == pytest.approx(
                    r["rms_estimation_error_predicted"], rel=0.15
                ), r
        assert by[("tde", ch)]["rms_tau"] > 20 * by[("dob", ch)]["rms_tau"]
    m = nominal_robot().m_v
    assert by[("tde", "v")]["tau_noise_gain"] == pytest.approx(math.sqrt(2) * m / 1e-3, rel=0.1)


def test_study_scenarios_run_on_mujoco_without_warnings():
    """Every named study scenario runs on MuJoCo (short) with no MuJoCo warning; the payload's
    inertia shows up in the DOB estimate as ~mass * v_d' = 4 kg * 0.25 m/s^2 = 1 N (10 %: the
    estimate's lag and tyre creep) on both plants."""
    for name, sc in studies.STUDY_SCENARIOS.items():
        if name == "study-payload":
            continue
        tr = loop.run(sc.with_duration(min(sc.duration, 3.0)), "mujoco")
        assert tr.meta["mujoco_warnings"] == {}, name
    sc = presets.get("study-payload")
    for plant in ("ideal", "mujoco"):
        tr = loop.run(sc, plant)
        t = tr["t"]
        before = np.mean(tr["delta_hat_v"][(t > 3.0) & (t < 4.0)])
        after = np.mean(tr["delta_hat_v"][(t > 8.0) & (t < 10.0)])
        assert after - before == pytest.approx(4.0 * 0.25, rel=0.10), plant
        # Tight: the payload's force is 4 kg x v' with v' = v_d' + e''; the PD loop's recovery
        # from the set-down (wn 0.8 rad/s) still has e'' ~ -3e-4 m/s^2 at 8-10 s, i.e. 4 e''
        # = -1.35e-3 N (computed from the ideal trace; measured deficit 0.14 % on both
        # plants); 1 %.
        assert after - before == pytest.approx(4.0 * 0.25, rel=0.01), plant


def test_study_cli_quick_writes_figures_data_and_summary(tmp_path, capsys):
    out = tmp_path / "rej"
    rc = cli.main(["study", "rejection", "--quick", "--out", str(out)])
    cap = capsys.readouterr()
    assert rc == 0, cap.err
    files = {p.name for p in out.iterdir()}
    assert {
        "rejection.csv",
        "rejection.json",
        "rejection.png",
        "rejection_ratio.png",
        "noise.csv",
        "noise.json",
        "noise.png",
        "summary.md",
        "rejection_sensors.csv",
        "rejection_sensors.json",
        "noise_sensors.csv",
        "noise_sensors.json",
        "noise_sensors.png",
    } <= files
    data = json.loads((out / "rejection.json").read_text())
    # 3 frequencies x 4 observers x 2 channels on the ideal plant
    assert len(data["rows"]) == 24 and {r["plant"] for r in data["rows"]} == {"ideal"}
    # the sensor axes (--quick: 5 Hz): 4 observers x (3 delays + 3 encoders) x 2 channels
    assert len(json.loads((out / "rejection_sensors.json").read_text())["rows"]) == 48
    # noise: 4 observers x (3 delays x 2 channels + 3 encoders x the v channel)
    assert len(json.loads((out / "noise_sensors.json").read_text())["rows"]) == 36
    assert "With sensors" in (out / "summary.md").read_text()
    assert "dob / none" in (out / "summary.md").read_text()
    rc = cli.main(["study", "nope", "--out", str(tmp_path / "n")])
    err = capsys.readouterr().err
    assert rc == 2 and "rejection" in err and not (tmp_path / "n").exists()


def test_rejection_figure_draws_dense_analytic_curves_and_a_legend_outside():
    """The analytic lines are evaluated on 200 log-spaced frequencies (not only at the measured
    ones, joined by straight lines) spanning the band; the continuous ones are the closed
    forms |s (1 - G) / (m s^2 + kd s + kp)| and |1 - G|, G written out here independently of
    wmr (dob gamma / (s + gamma), eso wo^2 / (s + wo)^2, none 0, tde the previous step's mean
    e^{-s dt/2} (1 - e^{-s dt}) / (s dt)). The legend sits below the axes (a figure legend),
    not over the DOB-vs-none region."""
    from wmr import plots
    from wmr.scenario.presets import TUNED_OBSERVER

    cfg = studies.QUICK_REJECTION
    curves = studies.analytic_curves(cfg)
    robot = nominal_robot()
    dt = 1e-3
    for kind in cfg.observers:
        for i, ch in enumerate(("v", "omega")):
            c = curves[kind][ch]
            f = c["frequency_hz"]
            assert len(f) == 200 and np.all(np.diff(np.log(f)) > 0)
            # logspace between the band's ends: its ends are those of the band up to rounding
            assert f[0] == pytest.approx(min(cfg.frequencies), rel=1e-12)
            assert f[-1] == pytest.approx(max(cfg.frequencies), rel=1e-12)
            np.testing.assert_allclose(np.diff(np.log(f)), np.log(f[-1] / f[0]) / 199, rtol=1e-9)
            s = 2j * math.pi * f
            wo = TUNED_OBSERVER.eso_bandwidth[i]
            g = {
                "dob": cfg.gamma / (s + cfg.gamma),
                "eso": wo**2 / (s + wo) ** 2,
                "none": 0.0 * s,
                "tde": np.exp(-s * dt / 2) * (1 - np.exp(-s * dt)) / (s * dt),
            }[kind]
            m, kp, kd = robot.inertia[i], TUNED_GAINS.kp[i], TUNED_GAINS.kd[i]
            # the same closed forms evaluated twice: rounding only (~1e-15 relative); 1e-12
            np.testing.assert_allclose(
                c["continuous"]["ripple"],
                np.abs(s * (1 - g) / (m * s * s + kd * s + kp)),
                rtol=1e-12,
                err_msg=kind,
            )
            np.testing.assert_allclose(
                c["continuous"]["estimation"], np.abs(1 - g), rtol=1e-12, err_msg=kind
            )
            # the sampled loop departs from the continuous one by its half-step lag, relative
            # gamma dt / 2 or wo dt / 2 <= 2 % here (measured ratios 0.996-1.019 over every
            # curve); 5 %, the band
            for key in ("ripple", "estimation"):
                ratio = c["discrete"][key] / c["continuous"][key]
                np.testing.assert_allclose(ratio, 1.0, rtol=0.05, err_msg=f"{kind} {ch} {key}")
    rows = [
        {
            "observer": k,
            "channel": ch,
            "plant": "ideal",
            "frequency_hz": f,
            "ripple": 1e-3,
            "estimation": 0.5,
        }
        for k in cfg.observers
        for ch in ("v", "omega")
        for f in cfg.frequencies
    ]
    fig = plots.rejection(rows, curves)
    assert len(fig.legends) == 1 and all(ax.get_legend() is None for ax in fig.axes)
    analytic = [line for line in fig.axes[0].get_lines() if line.get_label() == "dob analytic"]
    assert len(analytic) == 1 and len(analytic[0].get_xdata()) == 200


def test_noise_figure_marks_the_missing_estimate_instead_of_a_fake_bar():
    """``none`` has no estimate: its estimation-error bars are not drawn (NaN, not a clamped
    1e-9) and the panel says n/a; its torque bars are drawn."""
    from wmr import plots

    rows = [
        {
            "observer": k,
            "plant": "ideal",
            "channel": ch,
            "rms_tau": 0.1,
            "rms_estimation_error": 0.0 if k == "none" else 0.05,
        }
        for k in ("dob", "none")
        for ch in ("v", "omega")
    ]
    fig = plots.noise_bars(rows)
    tau_ax, est_ax = fig.axes[:2]

    def heights(ax):
        return [p.get_height() for p in ax.patches]

    assert all(h == 0.1 for h in heights(tau_ax))
    est = heights(est_ax)  # bars per group: dob, none
    assert est[0] == 0.05 and math.isnan(est[1]) and est[2] == 0.05 and math.isnan(est[3])
    assert [t.get_text() for t in est_ax.texts] == ["n/a\n(no estimate)"]
    assert not tau_ax.texts


def test_study_summary_is_identical_across_reruns(tmp_path, capsys):
    """summary.md holds no wall time (printed on stdout only): a rerun writes the same bytes."""
    a, b = tmp_path / "a", tmp_path / "b"
    assert cli.main(["study", "noise", "--quick", "--out", str(a)]) == 0
    assert cli.main(["study", "noise", "--quick", "--out", str(b)]) == 0
    out = capsys.readouterr().out
    assert " s in all" in out  # the timing went to stdout
    text = (a / "summary.md").read_text()
    assert "wall" not in text.lower()
    assert (a / "summary.md").read_bytes() == (b / "summary.md").read_bytes()

"""The model-mismatch study (wmr.studies.mismatch, ``wmr study mismatch``): its runs against
the sampled closed loop's prediction (true plant, nominal-model observer, eq. 22 at dt;
wmr.studies.mismatch_model) and its report (wmr.studies.mismatch_report)."""

from __future__ import annotations

import csv
import json
import math
from dataclasses import replace

import numpy as np
import pytest

from wmr import batch, cli
from wmr.analysis.stability import predict
from wmr.scenario import presets
from wmr.studies import mismatch as M
from wmr.studies import mismatch_model as MM
from wmr.studies import mismatch_report as MR
from wmr.studies.scenarios import OBSERVERS

# Short runs for the ripple check: the fit window is the last 1 s of 2 s (20 periods at
# 20 Hz, 10 at 10 Hz) after the start transient; the trend fit absorbs the transient's tail.
SHORT = replace(M.MismatchConfig(), steady_window=1.0)
RIPPLE_RATIOS = (0.5, 1.26)  # each side of 1; at these no motor clips (asserted)


@pytest.fixture(scope="module")
def ripple_runs():
    """Per observer, one batch on the ideal plant: both channels at RIPPLE_RATIOS with the
    paper's disturbance; ``[(scenario, channel, trace)]``."""
    out = {}
    for kind in OBSERVERS:
        cases = [(ch, q) for ch in MM.CHANNELS for q in RIPPLE_RATIOS]
        runs = [M.mismatch_scenario(kind, ch, q, "paper", duration=2.0) for ch, q in cases]
        res = batch.run(runs, "ideal", keep_traces="all", progress=False)
        assert res.status == ["completed"] * len(runs)
        out[kind] = [
            (sc, ch, res.traces[j]) for j, (sc, (ch, _)) in enumerate(zip(runs, cases, strict=True))
        ]
    return out


@pytest.mark.parametrize("kind", OBSERVERS)
def test_ideal_plant_is_the_predicted_sampled_loop(ripple_runs, kind):
    """The ideal plant's e' is the linear loop ``s+ = Phi s + b_d dbar`` iterated from the
    run's initial state, sample for sample: the derivation of the disturbance column and of
    the observers' initial states. 1e-12 [m/s, rad/s]: both compute the same affine recursion
    in a different operation order, |e'| <= 1.9, measured differences <= 4e-14."""
    for sc, ch, tr in ripple_runs[kind]:
        assert M._clipped_time(tr, sc.control_dt) == 0.0  # the loop is linear throughout
        de = tr[ch] - tr[f"{ch}_ref"]
        np.testing.assert_allclose(de, MM.predicted_errors(sc, ch), rtol=0, atol=1e-12)


@pytest.mark.parametrize("kind", OBSERVERS)
def test_measured_ripple_on_the_ideal_plant_is_the_predicted_frequency_response(ripple_runs, kind):
    """The measured amplitude of e' at the disturbance frequency equals the frequency response
    of the sampled loop (disturbance step-mean to e' at z = e^{jw dt}) to 1e-6 relative: the
    plant is the linear loop (above; measured differences <= 4e-14) on ripples of >= 5e-6,
    i.e. <= 1e-8 relative, and the transient's tail leaks at most 3.7e-7 relative into the
    fit over this window (measured on the linear loop itself); what is left is the
    prediction's error."""
    for sc, ch, tr in ripple_runs[kind]:
        _, f, _ = MM.channel_disturbance(sc, ch)
        band = SHORT.settle_band * 1.9
        meas = M.measure(tr["t"], tr[ch] - tr[f"{ch}_ref"], f, SHORT, band)
        pred = MM.predicted_ripple(sc, ch)
        assert pred > 5e-6
        assert meas["ripple"] == pytest.approx(pred, rel=1e-6), (sc.name, meas["ripple"], pred)


def test_mismatch_changes_the_ripple_and_none_is_indifferent_to_the_model(ripple_runs):
    """The prediction depends on the nominal model through the observer only: without one
    the ripple is the same at every ratio (the gains scale with m_n, but at 10-20 Hz the
    inertia dominates: 0.1 N / (m_v w) ~ 8.8e-5 m/s), with the TDE it is not (it scales with
    the model error: the estimate's residual is (1 - q) of the disturbance at low q)."""

    def ripple(kind, ch, q):
        return MM.predicted_ripple(M.mismatch_scenario(kind, ch, q, "paper"), ch)

    assert ripple("none", "v", 0.5) == pytest.approx(ripple("none", "v", 2.0), rel=2e-3)
    assert ripple("tde", "v", 0.5) > 1.9 * ripple("tde", "v", 1.0)


def test_fast_spectral_radius_is_the_scenarios_prediction():
    """The boundary search's direct ``_rho`` is wmr.analysis.stability.predict of the study's own
    scenario (same matrix: exactly equal), and the base preset's step is the module's."""
    true = MM.true_robot()
    assert presets.get(MM.BASE_PRESET).control_dt == MM._DT
    for kind in OBSERVERS:
        for i, ch in enumerate(MM.CHANNELS):
            for q in (0.3, 1.0, 1.99, 2.5):
                sc = M.mismatch_scenario(kind, ch, q, "off")
                rho = predict(sc, sc.nominal.of(true), true).spectral_radius[i]
                assert MM._rho(kind, ch, q, true) == rho


def test_tde_boundary_is_where_rho_crosses_one_and_brackets_the_divergence():
    """The TDE's predicted boundary (~ q = 2: its one-step estimate feeds back (q - 1) of the
    last torque) has rho = 1 there (brentq to 1e-12 in log q; rho's slope is ~1 per unit q,
    so 1e-9 is loose), and on the ideal plant with an unlimited torque source the run 1 %
    below it completes while the run 1 % above diverges, growing per step as predicted
    (rho 1.02: 1.5 s is 1500 steps, e^30), within 1e-3 (the envelope fit over blocks of 20
    steps; the unstable mode dominates the second half of the partial trace)."""
    cfg = replace(
        M.MismatchConfig(),
        observers=("tde",),
        channels=("v",),
        plants=("ideal",),
        boundary_offsets=(-0.01, 0.01),
        boundary_duration=1.5,
    )
    (b,) = MM.predicted_boundaries("tde", "v", cfg)
    assert 1.99 < b < 2.0
    assert MM._rho("tde", "v", b, MM.true_robot()) == pytest.approx(1.0, abs=1e-9)
    rows = M.boundary_study(cfg)
    assert [(r["ratio"] < b, r["status"]) for r in rows] == [
        (True, "completed"),
        (False, "diverged"),
    ]
    assert rows[1]["growth_measured"] == pytest.approx(rows[1]["spectral_radius"], abs=1e-3)
    assert rows[1]["spectral_radius"] > 1.01
    (summary,) = MR.boundary_summary(rows)
    assert summary["brackets"]
    assert summary["last_completed"] < b < summary["first_diverged"]


def _signals(tr) -> dict:
    return {k: tr[k] for k in tr.names}


@pytest.mark.parametrize(
    ("kind", "channel", "disturbance"),
    [("dob", "v", "paper"), ("tde", "omega", "paper"), ("eso", "v", "off")],
)
def test_ratio_one_runs_are_the_plain_preset(kind, channel, disturbance):
    """At q = 1 a study run is the tuned-velocity preset with the observer kind swapped (and
    without the disturbance for "off": zero-amplitude sinusoids add exact zeros), bit for
    bit: the nominal model set to the truth, the gains scaled by 1.0."""
    base = presets.get(MM.BASE_PRESET)
    plain = replace(base, observer=replace(base.observer, kind=kind))
    if disturbance == "off":
        plain = replace(plain, disturbances=())
    plain = plain.with_duration(0.5)
    study = M.mismatch_scenario(kind, channel, 1.0, disturbance, duration=0.5)
    a = batch.run([study], "ideal", keep_traces="all", progress=False).traces[0]
    b = batch.run([plain], "ideal", keep_traces="all", progress=False).traces[0]
    sa, sb = _signals(a), _signals(b)
    assert sa.keys() == sb.keys()
    for k in sa:
        assert np.array_equal(sa[k], sb[k]), k


def test_quick_study_writes_its_files(tmp_path, capsys):
    out = tmp_path / "mm"
    rc = cli.main(["study", "mismatch", "--quick", "--out", str(out)])
    cap = capsys.readouterr()
    assert rc == 0, cap.err
    files = [
        "results.csv",
        "boundary.csv",
        "results.json",
        "mismatch.png",
        "boundary.png",
        "report.md",
    ]
    assert sorted(p.name for p in out.iterdir()) == sorted(files)
    assert f"wrote {out}/: {', '.join(files)}" in cap.out
    cfg = M.QUICK_MISMATCH
    with open(out / "results.csv") as fh:
        rows = list(csv.DictReader(fh))
    n = len(cfg.observers) * len(cfg.channels) * len(cfg.ratios) * len(cfg.disturbances)
    assert len(rows) == n
    assert {r["plant"] for r in rows} == {"ideal"}
    data = json.loads((out / "results.json").read_text())
    assert len(data["rows"]) == n
    # the TDE's boundary is in the quick search range and its runs bracket it
    (tde_v,) = [b for b in data["boundary"] if (b["observer"], b["channel"]) == ("tde", "v")]
    assert tde_v["last_completed"] < tde_v["boundary_pred"] < tde_v["first_diverged"]
    report = (out / "report.md").read_text()
    assert "## Where the DOB earns its keep" in report
    assert "## Stability boundary" in report
    # the prediction agrees with the ideal plant where it applies (stable, nothing clipped)
    assert data["agreement"]["runs"] > 0 and data["agreement"]["steady_error"] < 1e-9


def test_unknown_plant_is_one_line_exit_2_nothing_written(tmp_path, capsys):
    out = tmp_path / "x"
    rc = cli.main(["study", "mismatch", "--plants", "marsrover", "--out", str(out)])
    err = capsys.readouterr().err
    assert rc == 2
    assert err == "wmr: error: plant: 'marsrover' is not one of 'ideal', 'mujoco'\n"
    assert not out.exists()
    rc = cli.main(["study", "nope", "--out", str(out)])
    err = capsys.readouterr().err
    assert rc == 2 and not out.exists()
    assert err == (
        "wmr: error: study: 'nope' is not one of 'rejection', 'noise', 'saturation', 'mismatch'\n"
    )


def test_measure_settling_and_steady_error():
    """The measurement on a made-up e': settling is the first sample after the last one
    outside the band, NaN when the last sample is outside; steady error the mean |e'| of the
    window (exact arithmetic on these values)."""
    cfg = replace(M.MismatchConfig(), steady_window=0.5)
    t = np.arange(11) * 0.1
    de = np.array([1.0, 0.5, 0.2, 0.05, 0.2, 0.01, -0.01, 0.0, 0.01, -0.01, 0.0])
    m = M.measure(t, de, 5.0, cfg, band=0.1)
    assert m["settling_time"] == pytest.approx(0.5)
    assert m["steady_error"] == pytest.approx(np.mean(np.abs(de[5:])))
    de[-1] = 0.2
    assert math.isnan(M.measure(t, de, 5.0, cfg, band=0.1)["settling_time"])


def _boundary_row(ratio: float, status: str) -> dict:
    """A boundary run's row (wmr.studies.mismatch.boundary_study's keys) at an upper
    boundary q = 2 of the TDE on v."""
    return {
        "plant": "ideal",
        "observer": "tde",
        "channel": "v",
        "boundary_pred": 2.0,
        "offset": ratio / 2.0 - 1.0,
        "ratio": ratio,
        "spectral_radius": 1.01,
        "status": status,
        "error": "",
        "growth_measured": math.nan,
        "duration": 1.0,
    }


def test_report_says_when_no_boundary_run_completed():
    """Every boundary run diverged (a boundary predicted too high): the report says "no run
    completed" in the paragraph and "none" in the table, never a ratio of "nan"."""
    brows = [_boundary_row(1.98, "diverged"), _boundary_row(2.02, "diverged")]
    (b,) = MR.boundary_summary(brows)
    assert math.isnan(b["last_completed"]) and b["first_diverged"] == 1.98
    assert not b["brackets"]
    assert MR.keep_paragraph([], [b], M.QUICK_MISMATCH) == [
        "- tde on v (ideal): unstable above q = 2 (predicted); measured: no run completed, "
        "diverged at 1.98."
    ]
    lines = MR.mismatch_summary([], brows, M.QUICK_MISMATCH)
    assert "| ideal | tde | v | 2 | upper | none | 1.98 | no |" in lines
    assert not any("completed at nan" in line for line in lines)
    # and when one completed and none diverged, both are said as before
    brows = [_boundary_row(1.98, "completed"), _boundary_row(2.02, "completed")]
    assert MR.keep_paragraph([], MR.boundary_summary(brows), M.QUICK_MISMATCH) == [
        "- tde on v (ideal): unstable above q = 2 (predicted); measured: completed at 2.02, "
        f"no run diverged within {M.QUICK_MISMATCH.boundary_duration:g} s."
    ]

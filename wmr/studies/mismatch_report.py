"""The report of the mismatch study (:mod:`wmr.studies.mismatch`): results.csv, boundary.csv,
results.json, the figures (:mod:`wmr.plots.mismatch`) and report.md (:func:`write_mismatch`),
the boundary summary and the agreement of the ideal plant with the prediction
(:mod:`wmr.studies.mismatch_model`), and the command that runs the study and writes them
(:func:`run_command`: the study never imports its report). Apart from that command nothing
here runs a simulation: it reads the study's rows (and evaluates the predicted spectral radius
for the boundary figure).
"""

from __future__ import annotations

import json
import math
from dataclasses import replace
from pathlib import Path

import numpy as np

from wmr.outputs.report import json_clean, md_table
from wmr.studies.mismatch import (
    QUICK_MISMATCH,
    MismatchConfig,
    boundary_study,
    mismatch_study,
)
from wmr.studies.mismatch_model import BASE_PRESET, _rho, true_robot
from wmr.studies.writers import _cfg_dict, _g, write_rows

_UNIT = {"v": "m/s", "omega": "rad/s"}


def boundary_summary(brows: list[dict]) -> list[dict]:
    """Per (plant, observer, channel, predicted boundary): the largest completed ratio below
    and the first diverged ratio above the boundary, among its runs."""
    out = []
    keys = list(dict.fromkeys((r["plant"], r["observer"], r["channel"]) for r in brows))
    for plant, kind, ch in keys:
        sel = [r for r in brows if (r["plant"], r["observer"], r["channel"]) == (plant, kind, ch)]
        if not plant:
            out.append({"plant": "", "observer": kind, "channel": ch, "boundary_pred": math.nan})
            continue
        for b in dict.fromkeys(r["boundary_pred"] for r in sel):
            runs = sorted((r for r in sel if r["boundary_pred"] == b), key=lambda r: r["ratio"])
            # the unstable side: above an upper boundary, below a lower one
            upper = b > 1.0
            unstable = [r for r in runs if (r["ratio"] > b) == upper]
            stable = [r for r in runs if (r["ratio"] > b) != upper]
            div = [r["ratio"] for r in runs if r["status"] == "diverged"]
            ok = [r["ratio"] for r in runs if r["status"] == "completed"]
            first_div = (min(div) if upper else max(div)) if div else math.nan
            last_ok = (max(ok) if upper else min(ok)) if ok else math.nan
            out.append(
                {
                    "plant": plant,
                    "observer": kind,
                    "channel": ch,
                    "boundary_pred": b,
                    "side": "upper" if upper else "lower",
                    "last_completed": last_ok,
                    "first_diverged": first_div,
                    "brackets": bool(
                        all(r["status"] == "completed" for r in stable)
                        and all(r["status"] == "diverged" for r in unstable)
                    ),
                }
            )
    return out


# --- outputs --------------------------------------------------------------------------------


MISMATCH_TEXT = """\
The `{preset}` preset (v_d = 2 m/s, omega_d = 1 rad/s from v = 0.1 m/s, the robot's 1.5 N m
motors, the saturation-aware controller, dt = 1 ms, {duration:g} s) with one channel's nominal
inertia m_n = q m_true (`[nominal]`, q = nominal/true; the other channel's is the truth), each
observer (DOB and TDE at gamma = {gamma:g} rad/s, ESO at {wo:g} rad/s), the paper's disturbance
(d_v = 0.1 sin(40 pi t) N, d_w = 0.15 cos(20 pi t) N m) on or off. The controller is designed
on what it believes: the tuned gains (wn = 0.8 / 0.6 rad/s, zeta = 0.7) on m_n, its observer
on m_n; at q = 1 each run is the preset. Measured on the varied channel's e' = v - v_d (or
omega - omega_d): steady error = mean |e'| over the last {window:g} s; ripple = the amplitude
at the disturbance's frequency (20 Hz on v, 10 Hz on omega; least squares over an integer
number of periods beside a degree-8 Legendre trend); settling = when |e'| last leaves a band of
{band:g} x the initial error (0.038 m/s, 0.02 rad/s). Predicted ("pred"): the channel's
sampled closed loop (true plant, nominal-model observer and eq. 22 at dt; `wmr.analysis.stability`),
its spectral radius rho, its frequency response from the disturbance's step-mean to e' at the
disturbance frequency (ripple), and the same loop iterated from the run's initial state
(steady error, settling): module `wmr.studies.mismatch_model`. The prediction holds while no
torque limit binds ("clipped": the time the motors clipped).
"""


def _ratio_cell(q: float) -> str:
    return f"{q:.3g}"


def _row_table(rows: list[dict], plant: str, channel: str, disturbance: str) -> list[str]:
    head = [
        "observer",
        "q",
        "rho",
        "steady err",
        "pred",
        "ripple",
        "pred",
        "settling [s]",
        "pred",
        "clipped [s]",
        "status",
    ]
    sel = [
        r
        for r in rows
        if (r["plant"], r["channel"], r["disturbance"]) == (plant, channel, disturbance)
    ]
    table = [
        [
            r["observer"],
            _ratio_cell(r["ratio"]),
            f"{r['spectral_radius']:.6f}",
            _g(r["steady_error"]),
            _g(r["steady_error_pred"]),
            _g(r["ripple"]),
            _g(r["ripple_pred"]),
            _g(r["settling_time"]),
            _g(r["settling_time_pred"]),
            _g(r["clipped_time"]),
            r["status"],
        ]
        for r in sel
    ]
    return md_table(head, table)


def _bracket_cell(q: float) -> str:
    # NaN: no boundary run had that status ("nan" would read as a ratio)
    return f"{q:.6g}" if math.isfinite(q) else "none"


def _rel(a: float, b: float) -> float:
    return abs(a / b - 1.0) if b != 0.0 and math.isfinite(a) and math.isfinite(b) else math.nan


def _dev(x: float) -> str:
    """A deviation for the prose: "not measured" where no run had one (never "nan")."""
    return f"{x:.2e}" if math.isfinite(x) else "not measured (no run had one)"


def agreement(rows: list[dict]) -> dict:
    """Largest relative deviation of the ideal plant's measurement from the prediction, over
    the runs whose loop is stable and whose motors did not clip: ripple (paper disturbance),
    steady error (both), settling time (both); and how many runs it covers."""
    sel = [
        r
        for r in rows
        if r["plant"] == "ideal"
        and r["status"] == "completed"
        and r["clipped_time"] == 0.0
        and r["spectral_radius"] < 1.0
    ]

    def worst(key, pred, subset):
        vals = [_rel(r[key], r[pred]) for r in subset]
        vals = [v for v in vals if math.isfinite(v)]
        return max(vals) if vals else math.nan

    on = [r for r in sel if r["disturbance"] == "paper"]
    return {
        "runs": len(sel),
        "ripple": worst("ripple", "ripple_pred", on),
        "steady_error": worst("steady_error", "steady_error_pred", sel),
        "settling_time": worst("settling_time", "settling_time_pred", sel),
    }


def _span(vals: list[float]) -> str:
    vals = [v for v in vals if math.isfinite(v)]
    if not vals:
        return "n/a"
    lo, hi = min(vals), max(vals)
    return _g(lo) if _g(lo) == _g(hi) else f"{_g(lo)} to {_g(hi)}"


def keep_paragraph(rows: list[dict], bsum: list[dict], cfg: MismatchConfig) -> list[str]:
    """The "where the DOB earns its keep" paragraph: sentences generated from the rows and
    the boundary summary (no number typed in)."""
    lines = []
    for plant in dict.fromkeys(r["plant"] for r in rows):
        for ch in cfg.channels:

            def pick(kind, dist, rows=rows, plant=plant, ch=ch):
                return {
                    r["ratio"]: r
                    for r in rows
                    if (r["plant"], r["observer"], r["channel"], r["disturbance"])
                    == (plant, kind, ch, dist)
                }

            dob, none = pick("dob", "paper"), pick("none", "paper")
            if not dob or not none:
                continue
            qs = sorted(set(dob) & set(none))
            settle_d = [dob[q]["settling_time"] for q in qs]
            settle_n = [none[q]["settling_time"] for q in qs]
            rip = [dob[q]["ripple"] / none[q]["ripple"] for q in qs if none[q]["ripple"] > 0]
            steady = [
                dob[q]["steady_error"] / none[q]["steady_error"]
                for q in qs
                if none[q]["steady_error"] > 0
            ]
            lo, hi = _ratio_cell(min(qs)), _ratio_cell(max(qs))
            lines.append(
                f"- {plant}, {ch} channel, q = {lo} to {hi}, paper disturbance: settling "
                f"{_span(settle_d)} s with the DOB against {_span(settle_n)} s without an "
                f"observer; DOB/none ripple {_span(rip)}, steady error {_span(steady)}."
            )
            for kind in ("tde", "eso"):
                other = pick(kind, "paper")
                if not other:
                    continue
                bad = [q for q in qs if q in other and other[q]["spectral_radius"] >= 1.0]
                rr = [
                    other[q]["ripple"] / none[q]["ripple"]
                    for q in qs
                    if q in other and none[q]["ripple"] > 0
                ]
                lines.append(
                    f"  {kind.upper()}/none ripple {_span(rr)}"
                    + (
                        f"; predicted unstable at q = {', '.join(_ratio_cell(q) for q in bad)}"
                        if bad
                        else ""
                    )
                    + "."
                )
    for b in bsum:
        if not b["plant"]:
            lines.append(
                f"- {b['observer']} on {b['channel']}: no stability boundary for q in "
                f"[{cfg.boundary_search[0]:g}, {cfg.boundary_search[1]:g}]."
            )
        else:
            lines.append(
                f"- {b['observer']} on {b['channel']} ({b['plant']}): unstable "
                f"{'above' if b['side'] == 'upper' else 'below'} q = {b['boundary_pred']:.6g} "
                f"(predicted); measured: "
                + (
                    f"completed at {b['last_completed']:.6g}, "
                    if math.isfinite(b["last_completed"])
                    else "no run completed, "
                )
                + (
                    f"diverged at {b['first_diverged']:.6g}."
                    if math.isfinite(b["first_diverged"])
                    else f"no run diverged within {cfg.boundary_duration:g} s."
                )
            )
    return lines


def mismatch_summary(rows: list[dict], brows: list[dict], cfg: MismatchConfig) -> list[str]:
    lines = []
    for plant in dict.fromkeys(r["plant"] for r in rows):
        for ch in cfg.channels:
            for d in cfg.disturbances:
                lines += [
                    f"### {plant} plant, m_{'v' if ch == 'v' else 'w'} mismatch, disturbance "
                    f"{d} (e' in {_UNIT[ch]})",
                    "",
                    *_row_table(rows, plant, ch, d),
                    "",
                ]
    agree = agreement(rows)
    if agree["runs"]:
        lines += [
            "### Measured / predicted on the ideal plant",
            "",
            f"Over the {agree['runs']} stable runs whose motors did not clip, the largest "
            f"relative deviation: ripple {_dev(agree['ripple'])}, steady error "
            f"{_dev(agree['steady_error'])}, settling time {_dev(agree['settling_time'])}.",
            "",
        ]
    bsum = boundary_summary(brows)
    lines += ["## Stability boundary", ""]
    lines += md_table(
        [
            "plant",
            "observer",
            "channel",
            "predicted q",
            "side",
            "completed at",
            "diverged at",
            "status brackets it",
        ],
        [
            [
                b["plant"] or "-",
                b["observer"],
                b["channel"],
                f"{b['boundary_pred']:.6g}" if math.isfinite(b["boundary_pred"]) else "none",
                b.get("side", ""),
                _bracket_cell(b["last_completed"]) if b["plant"] else "",
                _bracket_cell(b["first_diverged"]) if b["plant"] else "",
                ("yes" if b["brackets"] else "no") if b["plant"] else "",
            ]
            for b in bsum
        ],
    )
    runs = [r for r in brows if r["plant"]]
    if runs:
        lines += [
            "",
            "Boundary runs (unlimited torque, no disturbance): predicted spectral radius beside "
            "the measured growth of |e'| per step (its envelope over the run's second half: it "
            "measures rho where the unstable mode dominates, rho - 1 >> the designed poles' "
            "decay of ~5e-4 per step; elsewhere it is the start transient's). A run that has "
            "not diverged within its duration may still be unstable: rho - 1 = 2e-4 needs "
            "~70 s to grow e^14.",
            "",
            *md_table(
                ["plant", "observer", "channel", "q", "rho", "growth measured", "status"],
                [
                    [
                        r["plant"],
                        r["observer"],
                        r["channel"],
                        f"{r['ratio']:.6g}",
                        f"{r['spectral_radius']:.6f}",
                        f"{r['growth_measured']:.6f}",
                        r["status"],
                    ]
                    for r in runs
                ],
            ),
        ]
    lines += ["", "## Where the DOB earns its keep", "", *keep_paragraph(rows, bsum, cfg), ""]
    return lines


def write_mismatch(out: Path, rows: list[dict], brows: list[dict], cfg: MismatchConfig):
    """results.csv, boundary.csv, results.json, the figures and report.md into ``out``; the
    file names written (nothing depends on the machine or the time)."""
    from wmr.plots import mismatch as P
    from wmr.plots import save
    from wmr.scenario import presets

    write_rows(out / "results.csv", rows)
    write_rows(out / "boundary.csv", brows)
    bsum = boundary_summary(brows)
    (out / "results.json").write_text(
        json.dumps(
            {
                "config": json_clean(_cfg_dict(cfg)),
                "agreement": json_clean(agreement(rows)),
                "boundary": json_clean(bsum),
                "rows": json_clean(rows),
                "boundary_runs": json_clean(brows),
            },
            indent=1,
        )
        + "\n"
    )
    save(P.mismatch_errors(rows), out / "mismatch.png")
    save(P.mismatch_boundary(cfg, bsum, _rho_curves(cfg)), out / "boundary.png")
    base = presets.get(BASE_PRESET)
    text = MISMATCH_TEXT.format(
        preset=BASE_PRESET,
        duration=cfg.duration,
        gamma=base.observer.gamma[0],
        wo=base.observer.eso_bandwidth[0],
        window=cfg.steady_window,
        band=cfg.settle_band,
    )
    lines = [
        "# wmr study mismatch",
        "",
        text,
        "![mismatch](mismatch.png)",
        "",
        "![boundary](boundary.png)",
        "",
        "## Results",
        "",
        *mismatch_summary(rows, brows, cfg),
    ]
    (out / "report.md").write_text("\n".join(lines) + "\n")
    return [
        "results.csv",
        "boundary.csv",
        "results.json",
        "mismatch.png",
        "boundary.png",
        "report.md",
    ]


def _rho_curves(cfg: MismatchConfig, n: int = 121) -> dict:
    """``{(observer, channel): (ratios, rho)}`` on a log grid of ``boundary_search``."""
    true = true_robot()
    q = np.geomspace(*cfg.boundary_search, n)
    return {
        (kind, ch): (q, np.array([_rho(kind, ch, float(x), true) for x in q]))
        for kind in cfg.observers
        for ch in cfg.channels
    }


def run_command(out: Path, plants, quick: bool, progress=None) -> list[str]:
    """``wmr study mismatch``: the study (``--quick``: :data:`QUICK_MISMATCH`) and its
    stability boundary on ``plants``, written into ``out``; the file names."""
    cfg = replace(QUICK_MISMATCH if quick else MismatchConfig(), plants=tuple(plants))
    rows = mismatch_study(cfg, progress=progress)
    brows = boundary_study(cfg, progress=progress)
    return write_mismatch(out, rows, brows, cfg)

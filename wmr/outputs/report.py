"""Run outputs on disk: one run's directory, safe output directories, the reproduce report.

A run directory holds::

    trace.npz       Trace.save (signals + metadata)
    metrics.json    {"scenario", "plant", "mode", "status", <wmr.analysis.metrics.compute(trace)>};
                    no wall time, so reruns compare equal byte for byte. "status" is "completed",
                    or "diverged" with "diverged_at" [s], "diverged_step" and "cause"
                    (metrics of the finite partial trace). A metric that is not finite is
                    left out and named in "undefined": never a silent null. Then whether the
                    controller could work (wmr.analysis.metrics.checks): "predicted" (the sampled
                    loop's stability, wmr.analysis.stability) and "command_saturation".
    scenario.toml   wmr.scenario.dumps of the resolved scenario (overrides applied)
    *.png           wmr.plots.run_figures

Outputs are written into a hidden temporary directory beside the target and renamed into place
only when complete (:class:`OutputDir`), so bad input or a crash leaves nothing half-written.
"""

from __future__ import annotations

import json
import math

# tests patch report.os / report.tempfile: the calls are in wmr.outputs.outdir
import os  # noqa: F401
import tempfile  # noqa: F401
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from wmr.analysis import metrics as M
from wmr.errors import ConfigError, one_line  # noqa: F401  (one_line: re-exported)
from wmr.outputs.outdir import COMMITTED, OutputDir, check_output, stale_partials  # noqa: F401
from wmr.outputs.pathnames import default_out, display_path, is_fs_error, safe_name  # noqa: F401
from wmr.trace import Trace

if TYPE_CHECKING:
    from wmr import scenario as S

# wmr.scenario (and through it mujoco) is imported where it is used, not here: the CLI and
# wmr.render import this module before they have checked that MUJOCO_GL works.

# Columns of the reproduce report's metrics table (trajectory-only ones blank in velocity mode).
REPORT_COLUMNS = (
    "rms_de_v",
    "rms_de_w",
    "final_abs_de_v",
    "final_abs_de_w",
    "max_abs_tau_r",
    "max_abs_tau_l",
    "rms_dob_error_v",
    "rms_dob_error_w",
    "final_pos_error",
    "rms_pos_error",
    "final_abs_theta_e",
)
COLUMN_UNITS = {
    "rms_de_v": "m/s",
    "rms_de_w": "rad/s",
    "final_abs_de_v": "m/s",
    "final_abs_de_w": "rad/s",
    "max_abs_tau_r": "N m",
    "max_abs_tau_l": "N m",
    "rms_dob_error_v": "N",
    "rms_dob_error_w": "N m",
    "final_pos_error": "m",
    "rms_pos_error": "m",
    "final_abs_theta_e": "rad",
}


# --- inputs shared by the commands ---------------------------------------------------------


def resolve_scenario(spec: str | Path) -> S.Scenario:
    """A named scenario (:func:`wmr.scenario.presets.catalog`: the presets and the study scenarios)
    or the path of a TOML file -> Scenario; ConfigError listing the names otherwise."""
    from wmr import scenario as S
    from wmr.scenario import presets

    named = presets.catalog()
    spec = str(spec)
    if spec in named:
        return named[spec]
    if spec.endswith(".toml") or "/" in spec or Path(spec).exists():
        return S.load(spec)
    raise ConfigError(
        f"scenario: unknown preset {spec!r}; presets: {', '.join(named)} "
        f"(or give the path of a .toml file)"
    )


def parse_positive(text: str | None, name: str = "duration") -> float | None:
    """A command-line number that must be finite and > 0 (``--duration``,
    ``--duration-scale``); None stays None."""
    from wmr import _validate as V

    if text is None:
        return None
    try:
        value = float(text)
    except (TypeError, ValueError):
        raise ConfigError(f"{name}: expected a number, got {text!r}") from None
    return V.positive(name, value)


# --- output directories (wmr.outputs.outdir) ------------------------------------------------------
# check_output, OutputDir, safe_name, default_out, display_path, stale_partials live in
# wmr.outputs.outdir and are re-exported here, where the commands have always found them.

# --- one run ----------------------------------------------------------------------------------


@dataclass
class RunResult:
    """One finished run: where it was written and its metrics record."""

    scenario: S.Scenario
    plant: str
    trace: Trace
    record: dict
    directory: Path  # final location, relative to the report directory for reproduce
    figures: list[str] = field(default_factory=list)
    video: str | None = None  # file name of the run's video in its directory, if filmed

    @property
    def label(self) -> str:
        return f"{self.scenario.name}-{self.plant}"


def json_clean(obj):
    """``obj`` (dicts, lists, tuples, numbers) with every non-finite float replaced by None, so
    that ``json.dumps`` writes valid JSON (``null``) for a diverged or undefined number."""
    if isinstance(obj, dict):
        return {k: json_clean(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [json_clean(v) for v in obj]
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


def metrics_record(scenario: S.Scenario, plant: str, trace: Trace | None, diverged=None) -> dict:
    """The content of metrics.json: identification, status, then
    :func:`wmr.analysis.metrics.compute`.

    ``diverged``: the run's :class:`~wmr.errors.DivergedError` (its time, step and cause are
    recorded; ``trace`` is then the partial trace, or None when no sample was good). Metrics
    that are not finite (undefined on a short trace, or overflowing) are left out and their
    names listed under ``"undefined"``, so no NaN ever reaches the file as a silent null.
    """
    rec: dict = {
        "scenario": scenario.name,
        "plant": plant,
        "mode": scenario.mode,
        "status": "completed" if diverged is None else "diverged",
    }
    if diverged is not None:
        rec.update(diverged_at=diverged.time, diverged_step=diverged.step, cause=diverged.cause)
    if trace is None or len(trace) == 0:
        return rec
    with np.errstate(all="ignore"):  # an overflowing metric is left out, not a warning line
        values = M.compute(trace)
    undefined = [k for k, v in values.items() if not math.isfinite(v)]
    rec.update((k, v) for k, v in values.items() if math.isfinite(v))
    if undefined:
        rec["undefined"] = undefined
    with np.errstate(all="ignore"):
        rec.update(M.checks(trace))  # predicted, command_saturation: could the loop work?
    return rec


def write_run(
    directory: Path,
    scenario: S.Scenario,
    plant: str,
    trace: Trace | None,
    figures: bool = True,
    diverged=None,
    trace_name: str = "trace.npz",
) -> tuple[dict, list[str]]:
    """Write one run's files into the existing ``directory``: ``trace_name`` (unless there
    is no trace), ``metrics.json`` (:func:`metrics_record`), ``scenario.toml`` and, with
    ``figures``, the run's figures; return (metrics record, figure file names). The one writer
    of metrics.json, for completed and diverged runs (``diverged``: the DivergedError)."""
    from wmr import plots
    from wmr import scenario as S

    if trace is not None:
        trace.save(directory / trace_name)
    record = metrics_record(scenario, plant, trace, diverged)
    # allow_nan=False: a non-finite number here is a bug, never written as NaN or null
    (directory / "metrics.json").write_text(json.dumps(record, indent=2, allow_nan=False) + "\n")
    (directory / "scenario.toml").write_text(S.dumps(scenario))
    names = []
    if figures and trace is not None and len(trace) >= 2:
        with np.errstate(all="ignore"):
            for stem, fig in plots.run_figures(trace).items():
                plots.save(fig, directory / f"{stem}.png")
                names.append(f"{stem}.png")
    return record, names


# --- reproduce report -------------------------------------------------------------------------


def fmt(value, digits: int = 4) -> str:
    """Number format of every report and summary: ``digits`` significant digits; ``n/a`` for
    None and non-finite values (the JSON files keep full precision)."""
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "n/a"
    return f"{value:.{digits}g}"


def md_table(head: list[str], rows: list[list[str]]) -> list[str]:
    """A Markdown table: header ``head``, then ``rows`` (lists of cell strings)."""
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    lines += ["| " + " | ".join(cells) + " |" for cells in rows]
    return lines


def metrics_table(runs: list[RunResult]) -> list[str]:
    """Markdown table, one row per run (linked to its directory; a diverged run says where),
    columns :data:`REPORT_COLUMNS` (blank where the metric does not apply or is undefined)."""
    head = ["run", "plant", "duration [s]"] + [f"{c} [{COLUMN_UNITS[c]}]" for c in REPORT_COLUMNS]
    rows = [
        [
            f"[{r.scenario.name}]({r.directory.as_posix()}/)"
            + (
                f" (diverged at t = {r.record['diverged_at']:.6g} s)"
                if r.record.get("status") == "diverged"
                else ""
            ),
            r.plant,
            f"{r.scenario.duration:g}",
        ]
        + [fmt(r.record[c]) if c in r.record else "" for c in REPORT_COLUMNS]
        for r in runs
    ]
    return md_table(head, rows)


def write_report(
    path: Path, runs: list[RunResult], paper_figures: dict[str, str], notes: list[str] = ()
) -> None:
    """``report.md``: the metrics table, the paper figures and links to every run's files.

    ``paper_figures`` maps a figure file name (relative to the report) to its caption.
    """
    plants = list(dict.fromkeys(r.plant for r in runs))
    lines = [
        "# wmr reproduce",
        "",
        'Paper: "Motion Control and Trajectory Tracking Control for a Mobile Robot Via '
        'Disturbance Observer" (Sections 4.2 and 5.3). Presets and the choices the paper leaves '
        "open (durations, 1 kHz control, integrator, rho) are described in docs/scenarios.md.",
        "",
        f"Plants: {', '.join(plants)}. Runs: {len(runs)}.",
        "",
    ]
    if notes:
        lines += [f"- {n}" for n in notes] + [""]
    lines += [
        "## Metrics",
        "",
        "Definitions in `wmr.analysis.metrics`: rms over the whole run (transient included); "
        "final_abs = largest |value| over the final 5 % of the run; dob_error = delta - delta_hat; "
        "pos_error = hypot(x_e, y_e); final_abs_theta_e at the last sample. Position metrics "
        "apply to trajectory runs only.",
        "",
        *metrics_table(runs),
        "",
        "## Paper figures",
        "",
    ]
    for fname, caption in paper_figures.items():
        lines += [f"### {caption}", "", f"![{caption}]({fname})", ""]
    lines += ["## Runs", ""]
    for r in runs:
        d = r.directory.as_posix()
        files = ["trace.npz", "metrics.json", "scenario.toml", *r.figures]
        if r.video:
            files.append(r.video)
        links = ", ".join(f"[{f}]({d}/{f})" for f in files)
        lines.append(f"- **{r.label}** ({r.scenario.mode}, {r.scenario.duration:g} s): {links}")
    path.write_text("\n".join(lines) + "\n")

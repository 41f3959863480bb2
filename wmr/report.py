"""Run outputs on disk: one run's directory, safe output directories, the reproduce report.

A run directory holds::

    trace.npz       Trace.save (signals + metadata)
    metrics.json    {"scenario", "plant", "mode", <wmr.metrics.compute(trace)>}; no wall time,
                    so reruns compare equal byte for byte
    scenario.toml   wmr.scenario.dumps of the resolved scenario (overrides applied)
    *.png           wmr.plots.run_figures

Outputs are written into a hidden temporary directory beside the target and renamed into place
only when complete (:class:`OutputDir`), so bad input or a crash leaves nothing half-written.
"""

from __future__ import annotations

import json
import math
import os
import shutil
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

from wmr import metrics as M
from wmr import scenario as S
from wmr.errors import ConfigError, OutputExistsError
from wmr.trace import Trace

# Columns of the reproduce report's metrics table (trajectory-only ones blank in velocity mode).
REPORT_COLUMNS = (
    "rms_de_v", "rms_de_w", "final_abs_de_v", "final_abs_de_w", "max_abs_tau_r",
    "max_abs_tau_l", "rms_dob_error_v", "rms_dob_error_w", "final_pos_error", "rms_pos_error",
    "final_abs_theta_e",
)
COLUMN_UNITS = {
    "rms_de_v": "m/s", "rms_de_w": "rad/s", "final_abs_de_v": "m/s", "final_abs_de_w": "rad/s",
    "max_abs_tau_r": "N m", "max_abs_tau_l": "N m", "rms_dob_error_v": "N",
    "rms_dob_error_w": "N m", "final_pos_error": "m", "rms_pos_error": "m",
    "final_abs_theta_e": "rad",
}


# --- output directories -----------------------------------------------------------------------

def check_output(out: str | Path, force: bool) -> Path:
    """Validate the output directory ``out`` without touching the disk; return it as a Path.

    Raises OutputExistsError if it exists, is non-empty and ``force`` is false; ConfigError if
    it is a file, or if replacing it would delete the current or home directory.
    """
    out = Path(out)
    if out.exists() or out.is_symlink():
        if not out.is_dir() or out.is_symlink():
            raise ConfigError(f"out: {str(out)!r} exists and is not a directory")
        if any(out.iterdir()):
            if not force:
                raise OutputExistsError(f"out: {str(out)!r} exists and is not empty; "
                                        f"pass --force to overwrite it")
            resolved = out.resolve()
            for keep in (Path.cwd().resolve(), Path.home().resolve()):
                if resolved == keep or resolved in keep.parents:
                    raise ConfigError(f"out: refusing to replace {str(out)!r}: it contains "
                                      f"{str(keep)!r}")
    return out


class OutputDir:
    """Context manager: yields a fresh temporary directory beside ``target``; on a clean exit it
    replaces ``target`` with it, on any exception it deletes it (and any parent directories it
    had to create), leaving the disk as it was. Call :func:`check_output` first."""

    def __init__(self, target: str | Path):
        self.target = Path(target)
        self.tmp: Path | None = None
        self._made: list[Path] = []

    def __enter__(self) -> Path:
        parent = self.target.absolute().parent
        missing = []
        p = parent
        while not p.exists():
            missing.append(p)
            p = p.parent
        parent.mkdir(parents=True, exist_ok=True)
        self._made = missing  # deepest first
        self.tmp = Path(tempfile.mkdtemp(prefix=f".{self.target.name}.partial-", dir=parent))
        return self.tmp

    def __exit__(self, exc_type, exc, tb) -> None:
        assert self.tmp is not None
        if exc_type is not None:
            shutil.rmtree(self.tmp, ignore_errors=True)
            for p in self._made:
                try:
                    p.rmdir()
                except OSError:
                    break
            return
        os.chmod(self.tmp, 0o777 & ~_umask())  # mkdtemp makes it 0700
        old = None
        if self.target.exists():
            old = Path(tempfile.mkdtemp(prefix=f".{self.target.name}.old-",
                                        dir=self.tmp.parent))
            os.replace(self.target, old / "x")
        os.replace(self.tmp, self.target)
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def safe_name(name: str) -> str:
    """``name`` usable as one path component (scenario names come from user files)."""
    out = "".join(c if c.isalnum() or c in "-_." else "_" for c in name).strip(".")
    return out or "scenario"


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

    @property
    def label(self) -> str:
        return f"{self.scenario.name}-{self.plant}"


def metrics_record(scenario: S.Scenario, plant: str, trace: Trace) -> dict:
    """The content of metrics.json: identification, then :func:`wmr.metrics.compute`.

    Non-finite metrics (a diverged run) are written as ``null`` so the file stays valid JSON.
    """
    rec: dict = {"scenario": scenario.name, "plant": plant, "mode": scenario.mode}
    for key, value in M.compute(trace).items():
        rec[key] = value if math.isfinite(value) else None
    return rec


def write_run(directory: Path, scenario: S.Scenario, plant: str, trace: Trace,
              figures: bool = True) -> tuple[dict, list[str]]:
    """Write one run's files into the existing ``directory``; return (metrics record, figure
    file names)."""
    from wmr import plots

    trace.save(directory / "trace.npz")
    record = metrics_record(scenario, plant, trace)
    (directory / "metrics.json").write_text(json.dumps(record, indent=2) + "\n")
    (directory / "scenario.toml").write_text(S.dumps(scenario))
    names = []
    if figures:
        for stem, fig in plots.run_figures(trace).items():
            plots.save(fig, directory / f"{stem}.png")
            names.append(f"{stem}.png")
    return record, names


# --- reproduce report -------------------------------------------------------------------------

def _fmt(value) -> str:
    if value is None:
        return "n/a"
    return f"{value:.4g}"


def metrics_table(runs: list[RunResult], link: bool = True) -> list[str]:
    """Markdown table, one row per run, columns :data:`REPORT_COLUMNS` (blank where the metric
    does not apply, ``n/a`` where it is not finite)."""
    head = ["run", "plant", "duration [s]"] + [f"{c} [{COLUMN_UNITS[c]}]" for c in REPORT_COLUMNS]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in runs:
        name = f"[{r.scenario.name}]({r.directory.as_posix()}/)" if link else r.scenario.name
        cells = [name, r.plant, f"{r.scenario.duration:g}"]
        cells += [_fmt(r.record[c]) if c in r.record else "" for c in REPORT_COLUMNS]
        lines.append("| " + " | ".join(cells) + " |")
    return lines


def write_report(path: Path, runs: list[RunResult], paper_figures: dict[str, str],
                 notes: list[str] = ()) -> None:
    """``report.md``: the metrics table, the paper figures and links to every run's files.

    ``paper_figures`` maps a figure file name (relative to the report) to its caption.
    """
    plants = list(dict.fromkeys(r.plant for r in runs))
    lines = [
        "# wmr reproduce",
        "",
        'Paper: "Motion Control and Trajectory Tracking Control for a Mobile Robot Via '
        'Disturbance Observer" (Sections 4.2 and 5.3). Presets and the choices the paper leaves '
        "open (durations, 1 kHz control, integrator, rho) are described in DESIGN.md and the "
        "README.",
        "",
        f"Plants: {', '.join(plants)}. Runs: {len(runs)}.",
    ]
    lines += [f"{n}" for n in notes]
    lines += [
        "",
        "## Metrics",
        "",
        "Definitions in `wmr.metrics`: rms over the whole run (transient included); final_abs = "
        "largest |value| over the final 5 % of the run; dob_error = delta - delta_hat; "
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
        links = ", ".join(f"[{f}]({d}/{f})" for f in files)
        lines.append(f"- **{r.label}** ({r.scenario.mode}, {r.scenario.duration:g} s): {links}")
    path.write_text("\n".join(lines) + "\n")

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
from typing import TYPE_CHECKING

from wmr import metrics as M
from wmr.errors import ConfigError, OutputExistsError
from wmr.trace import Trace

if TYPE_CHECKING:
    from wmr import scenario as S

# wmr.scenario (and through it mujoco) is imported where it is used, not here: the CLI and
# wmr.render import this module before they have checked that MUJOCO_GL works.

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


# --- inputs shared by the commands ---------------------------------------------------------

def one_line(text: object, limit: int | None = None) -> str:
    """``text`` with its whitespace runs (newlines too) collapsed to single spaces, cut to
    ``limit`` characters (with ``...``) if given: the CLI's error messages are one line."""
    s = " ".join(str(text).split())
    return s if limit is None or len(s) <= limit else s[:limit - 3] + "..."


def resolve_scenario(spec: str | Path) -> S.Scenario:
    """A named scenario (:func:`wmr.presets.catalog`: the presets and the study scenarios) or
    the path of a TOML file -> Scenario; ConfigError listing the names otherwise."""
    from wmr import presets
    from wmr import scenario as S

    named = presets.catalog()
    spec = str(spec)
    if spec in named:
        return named[spec]
    if spec.endswith(".toml") or "/" in spec or Path(spec).exists():
        return S.load(spec)
    raise ConfigError(f"scenario: unknown preset {spec!r}; presets: {', '.join(named)} "
                      f"(or give the path of a .toml file)")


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


# --- output directories -----------------------------------------------------------------------

def check_output(out: str | Path, force: bool) -> Path:
    """Validate the output directory ``out``; return it as an absolute, normalized Path.

    Nothing is left on disk (whether the directory can be created is probed with a temporary
    directory, removed at once). Raises OutputExistsError if ``out`` exists, is non-empty and
    ``force`` is false; ConfigError if ``out`` is empty, a file or a symbolic link, the current
    directory or one of its parents, the home directory (with ``force``), or cannot be created.
    """
    if not str(out).strip():
        raise ConfigError("out: must not be empty (give a directory)")
    shown = str(out)
    out = Path(os.path.abspath(out))  # absolute, "a/../b" -> "b" (no stray "a" is created)
    resolved = out.resolve()
    cwd = Path.cwd().resolve()
    if resolved == cwd or resolved in cwd.parents:
        raise ConfigError(f"out: {shown!r} must not be the current directory or one of its "
                          f"parents (give a new or empty subdirectory)")
    if out.is_symlink():
        raise ConfigError(f"out: {shown!r} is a symbolic link (give the real path)")
    if out.exists():
        if not out.is_dir():
            raise ConfigError(f"out: {shown!r} exists and is not a directory")
        if any(out.iterdir()):
            if not force:
                raise OutputExistsError(f"out: {shown!r} exists and is not empty; "
                                        f"pass --force to overwrite it")
            home = Path.home().resolve()
            if resolved == home or resolved in home.parents:
                raise ConfigError(f"out: refusing to replace {shown!r}: it contains "
                                  f"{str(home)!r}")
        where = out.parent  # the temporary directory is made beside out
    else:
        where = out.parent
        while not where.exists() and not where.is_symlink():
            where = where.parent
    if not where.is_dir():
        raise ConfigError(f"out: cannot create {shown!r}: {str(where)!r} is not a directory")
    try:  # os.access says yes to root on /proc and friends: try it
        os.rmdir(tempfile.mkdtemp(prefix=".wmr-probe-", dir=where))
    except OSError as exc:
        raise ConfigError(f"out: cannot create {shown!r} in {str(where)!r}: "
                          f"{exc.strerror or exc}") from None
    return out


def display_path(path: Path) -> str:
    """``path`` as printed: relative to the current directory when inside it, else absolute."""
    path = Path(os.path.abspath(path))
    try:
        return str(path.relative_to(Path.cwd()))
    except ValueError:
        return str(path)


class OutputDir:
    """Context manager: yields a fresh temporary directory beside ``target``; on a clean exit it
    replaces ``target`` with it, on any exception it deletes it (and any parent directories it
    had to create), leaving the disk as it was. Call :func:`check_output` first. Failures of
    the file system itself (creating the directory, renaming it into place) are ConfigError,
    with the disk restored."""

    def __init__(self, target: str | Path):
        self.target = Path(os.path.abspath(target))
        self.tmp: Path | None = None
        self._made: list[Path] = []

    def __enter__(self) -> Path:
        parent = self.target.parent
        missing = []
        p = parent
        while not p.exists():
            missing.append(p)
            p = p.parent
        self._made = missing  # deepest first
        try:
            parent.mkdir(parents=True, exist_ok=True)
            self.tmp = Path(tempfile.mkdtemp(prefix=f".{self.target.name}.partial-",
                                             dir=parent))
        except OSError as exc:
            self._remove_made()
            raise ConfigError(f"out: cannot create {str(self.target)!r}: "
                              f"{exc.strerror or exc}") from None
        return self.tmp

    def _remove_made(self) -> None:
        for p in self._made:
            try:
                p.rmdir()
            except OSError:
                break

    def __exit__(self, exc_type, exc, tb) -> None:
        assert self.tmp is not None
        if exc_type is not None:
            shutil.rmtree(self.tmp, ignore_errors=True)
            self._remove_made()
            return
        old = None
        try:
            os.chmod(self.tmp, 0o777 & ~_umask())  # mkdtemp makes it 0700
            if self.target.exists():
                old = Path(tempfile.mkdtemp(prefix=f".{self.target.name}.old-",
                                            dir=self.tmp.parent))
                os.replace(self.target, old / "x")
            os.replace(self.tmp, self.target)
        except OSError as exc:
            kept = ""
            if old is not None and (old / "x").exists() and not self.target.exists():
                try:
                    os.replace(old / "x", self.target)  # put the previous output back
                except OSError:
                    kept = f"; the previous output is in {str(old / 'x')!r}"
            shutil.rmtree(self.tmp, ignore_errors=True)
            if old is not None and not kept:
                shutil.rmtree(old, ignore_errors=True)
            self._remove_made()
            raise ConfigError(f"out: cannot write {str(self.target)!r}: "
                              f"{exc.strerror or exc}{kept}") from None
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


def metrics_record(scenario: S.Scenario, plant: str, trace: Trace) -> dict:
    """The content of metrics.json: identification, then :func:`wmr.metrics.compute`.

    Non-finite metrics (a diverged run) are written as ``null`` so the file stays valid JSON.
    """
    rec: dict = {"scenario": scenario.name, "plant": plant, "mode": scenario.mode}
    rec.update(json_clean(M.compute(trace)))
    return rec


def write_run(directory: Path, scenario: S.Scenario, plant: str, trace: Trace,
              figures: bool = True) -> tuple[dict, list[str]]:
    """Write one run's files into the existing ``directory``; return (metrics record, figure
    file names)."""
    from wmr import plots
    from wmr import scenario as S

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
    """Markdown table, one row per run (linked to its directory), columns
    :data:`REPORT_COLUMNS` (blank where the metric does not apply, ``n/a`` where it is not
    finite)."""
    head = ["run", "plant", "duration [s]"] + [f"{c} [{COLUMN_UNITS[c]}]" for c in REPORT_COLUMNS]
    rows = [[f"[{r.scenario.name}]({r.directory.as_posix()}/)", r.plant,
             f"{r.scenario.duration:g}"]
            + [fmt(r.record[c]) if c in r.record else "" for c in REPORT_COLUMNS] for r in runs]
    return md_table(head, rows)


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
        "open (durations, 1 kHz control, integrator, rho) are described in the README.",
        "",
        f"Plants: {', '.join(plants)}. Runs: {len(runs)}.",
        "",
    ]
    if notes:
        lines += [f"- {n}" for n in notes] + [""]
    lines += [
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
        if r.video:
            files.append(r.video)
        links = ", ".join(f"[{f}]({d}/{f})" for f in files)
        lines.append(f"- **{r.label}** ({r.scenario.mode}, {r.scenario.duration:g} s): {links}")
    path.write_text("\n".join(lines) + "\n")

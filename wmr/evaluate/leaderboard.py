"""The leaderboard: the rows of every (task, plant, controller) ranked, an overview per
controller, written as Markdown, CSV, Parquet and JSON.

**Rank.** Within each (task, plant), the runs that completed rank by ``rms_pos_error``
(ascending; ties share the lower rank), then every failed run, all at the rank after the last
completed one. **Overview**, per controller: ``mean_rank`` over the (task, plant) rows it
ran, ``wins`` (rank 1), ``failures``, and ``mean_rms_pos_error`` / ``mean_rms_heading_error``
over its completed rows only (a controller that fails the hard tasks is not credited for
them: read the two columns together). Sorted by mean rank, then name.

Nothing here depends on the machine or the clock: the files of two runs of the same suite
and controllers are equal byte for byte (wall times go to the terminal only).
"""

from __future__ import annotations

import csv
import json
import math
from collections.abc import Sequence
from pathlib import Path

from wmr.evaluate.score import SCORES

KEYS = ("task", "plant", "controller")
COLUMNS = KEYS + ("rank", "status") + SCORES + ("failed_at", "failure")
OVERVIEW = (
    "controller",
    "mean_rank",
    "wins",
    "runs",
    "failures",
    "mean_rms_pos_error",
    "mean_rms_heading_error",
)
#: Units of the columns (the Markdown tables' headers).
UNITS = {
    "rms_pos_error": "m",
    "max_pos_error": "m",
    "rms_heading_error": "rad",
    "max_heading_error": "rad",
    "final_pos_error": "m",
    "effort": "N^2 m^2 s",
    "mean_abs_tau": "N m",
    "at_limit_fraction": "-",
    "failed_at": "s",
    "mean_rms_pos_error": "m",
    "mean_rms_heading_error": "rad",
}


def rank(rows: Sequence[dict]) -> list[dict]:
    """``rows`` with their ``rank`` (module docstring), in the same order."""
    out = [dict(r) for r in rows]
    groups: dict[tuple, list[dict]] = {}
    for r in out:
        groups.setdefault((r["task"], r["plant"]), []).append(r)
    for group in groups.values():
        done = sorted((r for r in group if r["status"] == "completed"), key=_rms)
        for r in group:
            if r["status"] == "completed":
                r["rank"] = 1 + sum(_rms(o) < _rms(r) for o in done)
            else:
                r["rank"] = len(done) + 1
    return [{c: r[c] for c in COLUMNS} for r in out]


def _rms(r: dict) -> float:
    return r["rms_pos_error"]


def _mean(values) -> float:
    values = list(values)
    return math.fsum(values) / len(values) if values else math.nan


def overview(rows: Sequence[dict]) -> list[dict]:
    """One row per controller (module docstring), best first."""
    names = list(dict.fromkeys(r["controller"] for r in rows))
    out = []
    for name in names:
        mine = [r for r in rows if r["controller"] == name]
        done = [r for r in mine if r["status"] == "completed"]
        out.append(
            {
                "controller": name,
                "mean_rank": _mean(r["rank"] for r in mine),
                "wins": sum(r["rank"] == 1 for r in mine),
                "runs": len(mine),
                "failures": len(mine) - len(done),
                "mean_rms_pos_error": _mean(r["rms_pos_error"] for r in done),
                "mean_rms_heading_error": _mean(r["rms_heading_error"] for r in done),
            }
        )
    return sorted(out, key=lambda o: (o["mean_rank"], o["controller"]))


def _cell(value, digits: int = 4) -> str:
    if isinstance(value, float):
        return "n/a" if not math.isfinite(value) else f"{value:.{digits}g}"
    return str(value).replace("|", "\\|")


def _head(col: str) -> str:
    return f"{col} [{UNITS[col]}]" if col in UNITS else col


def markdown_table(rows: Sequence[dict], columns: Sequence[str]) -> list[str]:
    from wmr.outputs.report import md_table

    return md_table([_head(c) for c in columns], [[_cell(r[c]) for c in columns] for r in rows])


def markdown(rows: Sequence[dict], summary: Sequence[dict], header: dict) -> str:
    """leaderboard.md: the header lines, the overview, the full table."""
    lines = [
        f"Suite `{header['suite']}` version {header['suite_version']}"
        + (f" (--quick: every duration x {header['scale']:g})" if header["scale"] != 1 else "")
        + f", digest `{header['digest'][:12]}`: {header['tasks']} tasks, "
        f"{len(rows)} runs of {len(summary)} controllers on {', '.join(header['plants'])}.",
        "",
        "Overview (rank within each task and plant by rms_pos_error, failures last):",
        "",
        *markdown_table(summary, OVERVIEW),
        "",
        "Every run:",
        "",
        *markdown_table(rows, [c for c in COLUMNS if c != "failed_at"]),
    ]
    return "\n".join(lines) + "\n"


def _csv_value(v) -> str:
    if isinstance(v, float):
        return "" if not math.isfinite(v) else repr(v)  # repr: the float exactly
    return str(v)


def write_csv(path: Path, rows: Sequence[dict], columns: Sequence[str]) -> None:
    with open(path, "w", newline="", encoding="utf-8") as f:
        w = csv.writer(f, lineterminator="\n")
        w.writerow(columns)
        for r in rows:
            w.writerow([_csv_value(r[c]) for c in columns])


def write_parquet(path: Path, rows: Sequence[dict], header: dict) -> None:
    import pyarrow as pa
    import pyarrow.parquet as pq

    types = {"rank": pa.int64()}
    cols = {}
    for c in COLUMNS:
        values = [r[c] for r in rows]
        if c in types:
            cols[c] = pa.array(values, types[c])
        elif c in KEYS or c in ("status", "failure"):
            cols[c] = pa.array(values, pa.string())
        else:  # a failed run's missing score: a null, the row's status and failure say why
            cols[c] = pa.array([v if math.isfinite(v) else None for v in values], pa.float64())
    meta = {"wmr_evaluate": json.dumps(header, sort_keys=True)}
    pq.write_table(pa.table(cols).replace_schema_metadata(meta), path)


def _json_clean(v):
    return None if isinstance(v, float) and not math.isfinite(v) else v


def write(directory: Path, rows: Sequence[dict], header: dict) -> tuple[list[dict], list[str]]:
    """Rank ``rows`` and write leaderboard.md, .csv, .parquet, .json and overview.csv into
    ``directory``; returns the overview and the file names."""
    ranked = rank(rows)
    summary = overview(ranked)
    (directory / "leaderboard.md").write_text(markdown(ranked, summary, header), encoding="utf-8")
    write_csv(directory / "leaderboard.csv", ranked, COLUMNS)
    write_csv(directory / "overview.csv", summary, OVERVIEW)
    write_parquet(directory / "leaderboard.parquet", ranked, header)
    record = {
        **header,
        "overview": [{k: _json_clean(v) for k, v in o.items()} for o in summary],
        "rows": [{k: _json_clean(v) for k, v in r.items()} for r in ranked],
    }
    (directory / "leaderboard.json").write_text(
        json.dumps(record, indent=1, sort_keys=True) + "\n", encoding="utf-8"
    )
    names = ["leaderboard.md", "leaderboard.csv", "overview.csv", "leaderboard.parquet"]
    return summary, names + ["leaderboard.json"]

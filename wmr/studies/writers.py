"""Output helpers shared by the studies: rows as CSV, configs as JSON-ready dicts, the summary
number format."""

from __future__ import annotations

import csv
from pathlib import Path

from wmr.outputs.report import fmt


def write_rows(path: Path, rows: list[dict]) -> None:
    """``rows`` as CSV (floats with repr: they read back exactly)."""
    with open(path, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        for r in rows:
            w.writerow(
                {
                    k: ("" if v is None else repr(v) if isinstance(v, float) else v)
                    for k, v in r.items()
                }
            )


def _g(x) -> str:
    """Summary number format: 3 significant digits."""
    return fmt(x, 3)


def _cfg_dict(cfg) -> dict:
    from dataclasses import asdict

    d = asdict(cfg)
    return {k: (list(v) if isinstance(v, tuple) else v) for k, v in d.items()}

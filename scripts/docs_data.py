#!/usr/bin/env python
"""Regenerate the measured numbers the documentation prints, into docs/data/*.json.

    python scripts/docs_data.py reproduce [--from DIR]   # docs/data/reproduce.json
    python scripts/docs_data.py studies DIR_REJECTION DIR_SATURATION   # docs/data/studies.json

``reproduce`` runs ``wmr reproduce --no-video`` (both plants; or reads the output
directory ``--from DIR`` of such a run) and keeps every run's metrics.json and, per preset,
the largest difference between the two plants' traces
(:func:`wmr.analysis.compare.plant_difference`, what ``wmr compare`` reports). ``studies``
reads the outputs of ``wmr study rejection`` and ``wmr study saturation`` (full, not
``--quick``) and keeps the figures the pages quote. Each file names the machine, the date, the
versions and the command that produced it; the pages show its numbers through the
``{wmr-num}`` role and the ``{wmr-reproduce}`` directive (docs/_ext), and
tests/test_docs_numbers.py checks them. Speeds are not here: they are ``wmr bench --json
docs/data/bench.json``'s.
"""

from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "docs" / "data"


def _header(command: str) -> dict:
    from wmr.bench.command import machine  # the machine as wmr bench --json names it

    return {"machine": machine(), "command": command}


def reproduce(source: Path | None) -> dict:
    """docs/data/reproduce.json's content from a ``wmr reproduce`` output directory (run here
    into a temporary one when ``source`` is None)."""
    from wmr.analysis.compare import plant_difference
    from wmr.scenario import presets
    from wmr.trace import Trace

    command = "wmr reproduce --no-video"
    with tempfile.TemporaryDirectory() as tmp:
        if source is None:
            source = Path(tmp) / "reproduce"
            subprocess.run(
                [sys.executable, "-m", "wmr.cli", "reproduce", "--no-video", "--out", str(source)],
                check=True,
            )
        data = {**_header(command), "runs": {}, "plants": {}}
        for preset in (*presets.PAPER_PRESETS, *presets.TUNED_PRESETS):
            runs, traces = {}, {}
            for plant in ("ideal", "mujoco"):
                run_dir = source / f"{preset}-{plant}"
                record = json.loads((run_dir / "metrics.json").read_text(encoding="utf-8"))
                record.pop("predicted", None)  # the model's verdict, not a measurement
                runs[plant] = record
                if record["status"] == "completed":
                    traces[plant] = Trace.load(run_dir / "trace.npz")
            data["runs"][preset] = runs
            if len(traces) == 2:
                data["plants"][preset] = plant_difference(traces["ideal"], traces["mujoco"])
    return data


def _finite(x):
    """A number for the JSON: NaN (no such time, a diverged run's error) as null."""
    return None if isinstance(x, float) and math.isnan(x) else x


#: a run of the saturation study that ends farther than this off its 2 m circle has failed
#: (wound up), as one that diverged has [m]
FAR_OFF = 1.0


def _saturation(study: dict) -> dict:
    """From ``wmr study saturation``'s saturation.json: the clip onset; per plant and variant
    (``ANTI_WINDUP_ALLOCATION``) the largest final position error of the runs that completed,
    the longest clipped time, the largest peak demand and wheel speed, the lowest speed at
    which a run failed (diverged, or ended over FAR_OFF off; null: none did) and the ranges of
    the failed runs' final error, peak demand and divergence time; eq. 22's peak demand per
    speed; and the paper presets' time above the motors' limit."""
    out: dict = {"clip_onset_v_r": _finite(study["clip_onset"])}
    groups: dict = {}
    for r in study["rows"]:
        groups.setdefault(r["plant"], {}).setdefault(
            f"{r['anti_windup']}_{r['allocation']}", []
        ).append(r)
    for plant, variants in groups.items():
        p = out.setdefault(plant, {})
        for name, rows in variants.items():
            done = [r for r in rows if not r["cause"]]
            failed = [r for r in rows if r["cause"] or r["final_pos_error"] > FAR_OFF]
            off = [r["final_pos_error"] for r in failed if not r["cause"]]
            died = [r["diverged_at"] for r in failed if r["cause"]]
            p[name] = {
                "max_final_pos_error": max((r["final_pos_error"] for r in done), default=None),
                "max_saturated_time": max(r["saturated_time"] for r in rows),
                "max_peak_demand": max(r["peak_demand"] for r in rows),
                "max_wheel_speed": max(r["max_wheel_speed"] for r in rows),
                "first_failed_v_r": min((r["v_r"] for r in failed), default=None),
                "failed_final_pos_error_min": min(off, default=None),
                "failed_final_pos_error_max": max(off, default=None),
                "failed_peak_demand_min": min((r["peak_demand"] for r in failed), default=None),
                "failed_peak_demand_max": max((r["peak_demand"] for r in failed), default=None),
                "diverged_at_min": min(died, default=None),
                "diverged_at_max": max(died, default=None),
                "peak_demand": {_hz(r["v_r"]): r["peak_demand"] for r in rows},
            }
    out["paper_presets"] = {
        q["preset"]: {
            k: _finite(q[k]) for k in ("peak_tau", "time_over_limit", "first_over", "last_over")
        }
        for q in study["paper_presets"]
    }
    return out


def _hz(f: float) -> str:
    """A frequency (or a speed) as a key of the JSON: 3 significant digits, the point an
    underscore (the role's key path is dotted): 0.05 Hz -> ``0_05``, 15.81 Hz -> ``15_8``."""
    return f"{f:.3g}".replace(".", "_")


def _rel(a: float, b: float) -> float:
    return abs(a / b - 1.0)


def _rejection(rows: list[dict], noise: list[dict]) -> dict:
    """Per plant: each observer's ripple over no observer's per frequency (v channel), the
    DOB's largest relative deviation from its continuous and sampled-loop curves (both
    channels, ripple and estimation), the plants' largest relative difference of the DOB's
    ripple; and the noise study's channel-torque noise gains (v channel)."""
    out: dict = {}
    by = {(r["plant"], r["observer"], r["channel"], r["frequency_hz"]): r for r in rows}
    for (plant, obs, ch, f), r in by.items():
        p = out.setdefault(plant, {})
        if ch == "v" and obs != "none":
            p.setdefault(f"{obs}_over_none_v", {})[_hz(f)] = (
                r["ripple"] / by[(plant, "none", "v", f)]["ripple"]
            )
        if obs == "dob":
            for key, ref in (("continuous", "_continuous"), ("sampled", "_discrete")):
                dev = max(_rel(r[q], r[q + ref]) for q in ("ripple", "estimation"))
                name = f"dob_max_deviation_{key}"
                p[name] = max(p.get(name, 0.0), dev)
    if "mujoco" in out:
        out["dob_max_plant_difference"] = max(
            _rel(r["ripple"], by[("ideal", "dob", r["channel"], r["frequency_hz"])]["ripple"])
            for (plant, obs, _, _), r in by.items()
            if plant == "mujoco" and obs == "dob"
        )
    for r in noise:
        p = out.setdefault(r["plant"], {})
        if r["channel"] == "v":
            p.setdefault("noise_gain_v", {})[r["observer"]] = r["tau_noise_gain"]
        name = "noise_max_deviation_sampled"
        p[name] = max(p.get(name, 0.0), _rel(r["rms_tau"], r["rms_tau_predicted"]))
    return out


def studies(rejection: Path, saturation: Path | None) -> dict:
    """docs/data/studies.json's content from the output directories of ``wmr study
    rejection`` (which runs the noise study too) and ``wmr study saturation``."""

    def rows(path: Path) -> list[dict]:
        return json.loads(path.read_text(encoding="utf-8"))["rows"]

    data = {
        **_header("wmr study rejection; wmr study saturation; python scripts/docs_data.py studies")
    }
    data["rejection"] = _rejection(
        rows(rejection / "rejection.json"), rows(rejection / "noise.json")
    )
    if saturation is not None:
        study = json.loads((saturation / "saturation.json").read_text(encoding="utf-8"))
        data["saturation"] = _saturation(study)
    return data


def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="what", required=True)
    rep = sub.add_parser("reproduce")
    rep.add_argument("--from", dest="source", type=Path, default=None)
    st = sub.add_parser("studies")
    st.add_argument("rejection", type=Path)
    st.add_argument("saturation", type=Path, nargs="?")
    args = parser.parse_args(argv)
    if args.what == "reproduce":
        name, data = "reproduce.json", reproduce(args.source)
    else:
        name, data = "studies.json", studies(args.rejection, args.saturation)
    text = json.dumps(data, indent=1, allow_nan=False) + "\n"
    (DATA / name).write_text(text, encoding="utf-8")
    print(f"wrote docs/data/{name}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))

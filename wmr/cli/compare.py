"""``wmr compare`` (wmr.analysis.compare) and ``wmr study`` (wmr.studies)."""

from __future__ import annotations

import sys
import time
from pathlib import Path

from wmr import _validate as V
from wmr.cli.inputs import _make_plant, _parse_plants, output_dir, scenario_and_out
from wmr.cli.parser import PROG
from wmr.cli.run import _say_diverged
from wmr.errors import DivergedError


def cmd_compare(args) -> int:
    from wmr import loop
    from wmr.analysis import compare as C
    from wmr.outputs import report as R

    sc, out = scenario_and_out(args, "compare")
    plants = {kind: _make_plant(kind, sc) for kind in C.PLANTS}  # both, before any output

    t0 = time.perf_counter()
    traces, diverged = {}, None
    with R.OutputDir(out, force=args.force) as tmp:
        try:
            for kind in C.PLANTS:  # as C.compare, but a divergence keeps what was run
                try:
                    traces[kind] = loop.run(sc, plants.pop(kind), progress=False)  # closes it
                except DivergedError as exc:
                    diverged = (kind, exc)
                    break
        finally:
            for plant in plants.values():  # not run: a plant before it diverged
                plant.close()
        if diverged is None:
            comparison = C.from_traces(sc, traces)
            files = C.write(tmp, comparison)
        else:  # no comparison: the finished trace(s) and the diverged run's partial one
            kind, exc = diverged
            for done, trace in traces.items():
                trace.save(tmp / f"trace-{done}.npz")
            R.write_run(tmp, sc, kind, exc.trace, diverged=exc, trace_name=f"trace-{kind}.npz")
    wall = time.perf_counter() - t0
    if diverged is not None:
        _say_diverged(out, f"{sc.name} [{diverged[0]}]", diverged[1])
        raise diverged[1]
    d = comparison.difference
    print(f"{sc.name}: ideal vs mujoco, {sc.duration:g} s simulated each, {wall:.2f} s wall")
    print(
        f"  max_abs_dv = {R.fmt(d['max_abs_dv'])} m/s, max_abs_domega = "
        f"{R.fmt(d['max_abs_domega'])} rad/s, max_pos_diff = {R.fmt(d['max_pos_diff'])} m"
    )
    print(f"wrote {R.display_path(out)}/: {', '.join(files)}")
    return 0


STUDIES = ("rejection", "noise", "saturation", "mismatch")


def cmd_study(args) -> int:
    from dataclasses import replace

    from wmr import studies as S
    from wmr.outputs import report as R

    V.choice("study", args.name, STUDIES)
    out = output_dir(args.out, Path("results") / f"study-{args.name}", args.force)
    if args.plants is not None:
        plants, notes = _parse_plants(args.plants)
    elif args.quick:
        plants, notes = ["ideal"], []
    else:
        plants, notes = _parse_plants(None)
    for note in notes:
        print(f"{PROG}: {note}", file=sys.stderr)

    def say(msg: str) -> None:
        print(f"  {msg}", flush=True)

    ncfg = replace(S.QUICK_NOISE if args.quick else S.NoiseConfig(), plants=tuple(plants))
    axes = S.sensors.QUICK_AXES if args.quick else S.sensors.SensorAxes()
    wall = {}
    t0 = time.perf_counter()
    with R.OutputDir(out, force=args.force) as tmp:
        if args.name == "rejection":
            cfg = replace(
                S.QUICK_REJECTION if args.quick else S.RejectionConfig(), plants=tuple(plants)
            )
            rows = S.rejection_study(cfg, progress=say)
            sensor_rows = S.sensors.rejection_sensor_study(cfg, axes, progress=say)
            wall["rejection"] = time.perf_counter() - t0
            noise_rows = S.noise_study(ncfg, progress=say)
            noise_sensor_rows = S.sensors.noise_sensor_study(ncfg, axes, progress=say)
            wall["noise"] = time.perf_counter() - t0 - wall["rejection"]
            files = S.write_rejection(
                tmp, rows, cfg, noise_rows, ncfg, sensor_rows, noise_sensor_rows, axes
            )
        elif args.name == "saturation":  # wmr.studies.saturation
            files = S.saturation.run_command(tmp, plants, args.quick, progress=say)
            wall["saturation"] = time.perf_counter() - t0
        elif args.name == "mismatch":  # wmr.studies.mismatch, its report and command
            files = S.mismatch_report.run_command(tmp, plants, args.quick, progress=say)
            wall["mismatch"] = time.perf_counter() - t0
        else:
            rows = S.noise_study(ncfg, progress=say)
            noise_sensor_rows = S.sensors.noise_sensor_study(ncfg, axes, progress=say)
            wall["noise"] = time.perf_counter() - t0
            files = S.write_noise(tmp, rows, ncfg, sensor_rows=noise_sensor_rows, axes=axes)
    # wall times on stdout only: summary.md stays identical across reruns
    print(
        f"study {args.name}: {', '.join(plants)}; "
        + ", ".join(f"{k} {v:.1f} s" for k, v in wall.items())
        + f", {time.perf_counter() - t0:.1f} s in all; "
        f"wrote {R.display_path(out)}/: {', '.join(files)}"
    )
    return 0

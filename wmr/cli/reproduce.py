"""``wmr reproduce``: the paper and tuned presets on each plant, the paper figures and the
report."""

from __future__ import annotations

import sys
import time
from pathlib import Path

from wmr.cli.inputs import _make_plant, _parse_plants, output_dir
from wmr.cli.parser import PROG
from wmr.errors import DivergedError

REPRODUCE_VIDEOS = ("paper-circle", "tuned-circle")


def cmd_reproduce(args) -> int:
    from wmr import loop, plots
    from wmr.outputs import report as R
    from wmr.scenario import presets

    scale = R.parse_positive(args.duration_scale, "duration-scale")
    names = list(presets.PAPER_PRESETS) + list(presets.TUNED_PRESETS)
    scenarios = [presets.get(n) for n in names]
    if scale is not None and scale != 1.0:
        scenarios = [s.with_duration(s.duration * scale) for s in scenarios]
    out = output_dir(args.out, "results/reproduce", args.force)
    plants, notes = _parse_plants(args.plants)
    if scale is not None and scale != 1.0:
        notes.append(f"Durations scaled by {scale:g} from the presets' (--duration-scale).")
    videos = [] if args.no_video or "mujoco" not in plants else list(REPRODUCE_VIDEOS)
    if videos:
        from wmr import render
        from wmr.errors import BackendError

        try:
            render.check_backend()
        except BackendError as exc:  # the main job still runs; only the videos are skipped
            notes.append(f"Videos skipped: {exc}")
            videos = []
    for note in notes:
        print(f"{PROG}: {note}", file=sys.stderr)

    t0 = time.perf_counter()
    results: list[R.RunResult] = []
    diverged: list[tuple[str, DivergedError]] = []  # (run label, error), recorded per run
    with R.OutputDir(out, force=args.force) as tmp:
        for sc in scenarios:
            for kind in plants:
                plant = _make_plant(kind, sc)
                try:
                    trace, exc = loop.run(sc, plant), None  # closes the plant
                except DivergedError as err:
                    trace, exc = err.trace, err
                    diverged.append((f"{sc.name} [{kind}]", err))
                rel = Path(R.safe_name(f"{sc.name}-{kind}"))
                (tmp / rel).mkdir()
                record, figs = R.write_run(tmp / rel, sc, kind, trace, diverged=exc)
                if trace is not None:
                    results.append(R.RunResult(sc, kind, trace, record, rel, figs))
                print(
                    f"  {sc.name:<15} {kind:<7} "
                    + (f"DIVERGED at t = {exc.time:.6g} s: {exc.cause}; " if exc else "")
                    + f"rms_de_v = {R.fmt(record.get('rms_de_v'))}, "
                    f"rms_de_w = {R.fmt(record.get('rms_de_w'))}"
                    + (
                        f", final_pos_error = {R.fmt(record['final_pos_error'])}"
                        if "final_pos_error" in record
                        else ""
                    ),
                    flush=True,
                )
        notes += [
            f"{label} diverged at t = {exc.time:.6g} s: {exc.cause} (its row: the "
            f"partial trace up to there)"
            for label, exc in diverged
        ]
        for r in results:
            sc = r.scenario
            if r.record["status"] != "completed":
                continue  # no video of a run that diverged
            if sc.name in videos and r.plant == "mujoco":  # a separate, filmed run
                rel = r.directory / "video.mp4"
                dur = min(sc.duration, render.DEFAULT_DURATION)
                render.render_to_file(sc, tmp / rel, duration=dur)
                r.video = "video.mp4"
                notes.append(
                    f"Video of {sc.name} on the MuJoCo plant (first {dur:g} s, "
                    f"tracking camera): [{rel}]({rel})"
                )
                print(f"  {sc.name:<15} mujoco  video: {rel}", flush=True)
        by_preset: dict[str, list] = {}
        for r in results:
            by_preset.setdefault(r.scenario.name, []).append((r.plant, r.trace))
        captions = {}
        for stem, fig in plots.paper_figures(by_preset).items():
            plots.save(fig, tmp / f"{stem}.png")
            preset, caption, _ = plots.PAPER_FIGURES[stem]
            captions[f"{stem}.png"] = f"{caption} ({preset})"
        R.write_report(tmp / "report.md", results, captions, notes)
    wall = time.perf_counter() - t0
    print(
        f"reproduce: {len(results)} runs on {', '.join(plants)} in {wall:.1f} s; "
        f"wrote {R.display_path(out)}/report.md and {len(captions)} paper figures"
        + (f"; {len(diverged)} diverged" if diverged else "")
    )
    # A diverged run is one of the results (paper-ramp on MuJoCo tips over with the paper's
    # unlimited torques): it is in the report and was named above; the report is complete.
    for label, exc in diverged:
        print(
            f"{PROG}: note: {label} diverged at t = {exc.time:.6g} s: {exc.cause} (in the report)",
            file=sys.stderr,
        )
    return 0

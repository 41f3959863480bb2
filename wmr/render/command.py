"""``wmr render``: its arguments (:func:`add_render_arguments`, definitions only: no GL import)
and the command (:func:`cli_render`)."""

from __future__ import annotations

import argparse
import time

from wmr.render.backend import check_backend, ffmpeg_path, import_mujoco
from wmr.render.options import (
    DEFAULT_DURATION,
    DEFAULT_FPS,
    DEFAULT_HEIGHT,
    DEFAULT_WIDTH,
    RenderOptions,
)
from wmr.render.video import render_to_file


def add_render_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``wmr render`` (values are validated by :func:`cli_render`)."""
    parser.add_argument(
        "scenario",
        metavar="SCENARIO",
        help="preset or study scenario (see `wmr scenarios`) or path to a TOML file",
    )
    parser.add_argument(
        "--out", metavar="DIR", help="output directory (default: results/<scenario>-render)"
    )
    parser.add_argument(
        "--width",
        default=str(DEFAULT_WIDTH),
        metavar="PX",
        help=f"frame width, even (default {DEFAULT_WIDTH})",
    )
    parser.add_argument(
        "--height",
        default=str(DEFAULT_HEIGHT),
        metavar="PX",
        help=f"frame height, even (default {DEFAULT_HEIGHT})",
    )
    parser.add_argument(
        "--fps",
        default=str(DEFAULT_FPS),
        metavar="N",
        help=f"frames per second (default {DEFAULT_FPS})",
    )
    parser.add_argument(
        "--camera",
        default="track",
        metavar="CAM",
        help="track (follows the robot, default) or top (top-down)",
    )
    parser.add_argument(
        "--quality",
        default="fast",
        metavar="Q",
        help="fast (default: no shadows or reflections) or pretty",
    )
    parser.add_argument(
        "--duration",
        metavar="S",
        help=f"render duration [s] (default: {DEFAULT_DURATION:g} s, at most the scenario's)",
    )
    parser.add_argument("--force", action="store_true", help="replace a non-empty --out")


def cli_render(args) -> int:
    """``wmr render``: validate everything, then write DIR/video.mp4, trace.npz and
    scenario.toml atomically (a temporary directory renamed into place). A run that diverges
    writes its partial trace and metrics.json (``"status": "diverged"``) instead of the
    video, and raises the DivergedError (exit status 3)."""
    import_mujoco()  # first: with a broken MUJOCO_GL even the scenario modules fail to import
    from wmr import scenario as S
    from wmr.errors import DivergedError
    from wmr.outputs import report as R

    sc = R.resolve_scenario(args.scenario)
    duration = R.parse_positive(args.duration, "duration")
    if duration is None:
        duration = min(DEFAULT_DURATION, sc.duration)
    opts = RenderOptions(
        width=args.width,
        height=args.height,
        fps=args.fps,
        camera=args.camera,
        quality=args.quality,
        duration=duration,
    )
    sc = opts.for_scenario(sc)
    default = R.default_out(sc.name, "render")
    out = R.check_output(default if args.out is None else args.out, args.force)
    ffmpeg_path()
    check_backend()
    from wmr.cli.run import warn_unstable

    warn_unstable(sc)

    t0 = time.perf_counter()
    diverged = None
    with R.OutputDir(out, force=args.force) as tmp:
        try:
            trace = render_to_file(
                sc,
                tmp / "video.mp4",
                width=opts.width,
                height=opts.height,
                fps=opts.fps,
                camera=opts.camera,
                quality=opts.quality,
            )
        except DivergedError as exc:
            diverged = exc
            (tmp / "video.mp4").unlink(missing_ok=True)  # the aborted, unfinalized stream
            R.write_run(tmp, sc, "mujoco", exc.trace, figures=False, diverged=exc)
        else:
            trace.save(tmp / "trace.npz")
            (tmp / "scenario.toml").write_text(S.dumps(sc))
    wall = time.perf_counter() - t0
    if diverged is not None:
        print(
            f"{sc.name} [mujoco]: diverged at t = {diverged.time:.6g} s (step "
            f"{diverged.step}), {wall:.1f} s wall; wrote {R.display_path(out)}/: trace.npz, "
            f"metrics.json (status diverged), scenario.toml; no video"
        )
        raise diverged
    meta = trace.meta["render"]
    print(
        f"{sc.name} [mujoco]: {sc.duration:g} s rendered, {meta['frames']} frames "
        f"{opts.width}x{opts.height} at {opts.fps} fps ({opts.camera}, {opts.quality}), "
        f"{wall:.1f} s wall"
    )
    print(f"wrote {R.display_path(out)}/: video.mp4, trace.npz, scenario.toml")
    return 0

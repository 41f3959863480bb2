"""Render a scenario: :func:`render_run` (frames in memory) and :func:`render_to_file` (an MP4
streamed to ffmpeg). The scenario runs through :func:`wmr.loop.run` on a filmed MuJoCo plant;
the trace is bit-identical to the trace of a run without rendering."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from wmr.errors import ConfigError
from wmr.render.backend import import_mujoco
from wmr.render.film import _Film, _filmed_plant_class
from wmr.render.options import (
    DEFAULT_FPS,
    DEFAULT_HEIGHT,
    DEFAULT_WIDTH,
    RenderOptions,
    frame_schedule,
)
from wmr.render.sinks import _MemorySink, _WriterSink


def _as_scenario(scenario):
    from wmr.outputs.report import resolve_scenario

    return resolve_scenario(scenario) if isinstance(scenario, (str, Path)) else scenario


def _default_arena(plant_options: dict, scenario) -> None:
    """The arena of the scenario as given (not shortened to the render's duration), so that
    the path markers and the top camera show the whole reference lap. Visual only: the path
    markers never collide, so the physics is that of the shortened scenario's own arena."""
    if "arena" not in plant_options:
        from wmr.plants.scene import arena_for

        plant_options["arena"] = arena_for(scenario)


def _run(scenario, opts: RenderOptions, sink_factory, progress, plant_options):
    """Run ``scenario`` (already with the render's duration) while filming it."""
    from wmr import loop

    mujoco = import_mujoco()
    plant = _filmed_plant_class().from_scenario(scenario, **plant_options)
    steps, times, exact = frame_schedule(scenario, opts.fps)
    sink = sink_factory(len(steps))
    film = None
    ok = False
    try:
        film = _Film(mujoco, scenario, plant, opts, sink, progress, steps)
        plant.film = film
        plant.frame_callback = film.on_step
        trace = loop.run(scenario, plant, progress=False)
        film.finish(trace)
        ok = True
    finally:
        plant.film = None
        plant.frame_callback = None
        if film is not None:
            film.close()
        if isinstance(sink, _WriterSink):
            sink.close(ok)
    trace.meta["render"] = {
        "fps": opts.fps,
        "frames": len(times),
        "width": opts.width,
        "height": opts.height,
        "camera": opts.camera,
        "quality": opts.quality,
        "frame_times_exact": exact,
        "max_frame_lag_s": float(np.max(times - np.arange(len(times)) / opts.fps)),
        "mujoco_gl": os.environ.get("MUJOCO_GL", ""),
    }
    return trace, sink


def render_run(
    scenario,
    *,
    width: int = DEFAULT_WIDTH,
    height: int = DEFAULT_HEIGHT,
    fps: int = DEFAULT_FPS,
    camera: str = "track",
    quality: str = "fast",
    duration: float | None = None,
    progress: bool | None = None,
    hud: bool = True,
    **plant_options,
):
    """Run ``scenario`` on the MuJoCo plant and film it.

    Returns ``(trace, frames)``: the run's :class:`~wmr.trace.Trace` (bit-identical to a run
    without rendering; ``trace.meta["render"]`` describes the video) and the frames as one
    (N, height, width, 3) uint8 array, N = ceil(duration * fps). ``duration`` [s]: None renders
    the scenario's whole duration. ``progress``: a tqdm bar of frames (default: on a terminal).
    ``plant_options``: MujocoPlant.from_scenario's (velocity_source, arena).
    """
    import_mujoco()  # first: with a broken MUJOCO_GL even the scenario modules fail to import
    scenario = _as_scenario(scenario)
    opts = RenderOptions(width, height, fps, camera, quality, duration, hud)
    sc = opts.for_scenario(scenario)
    _default_arena(plant_options, scenario)
    trace, sink = _run(
        sc, opts, lambda n: _MemorySink(n, opts.height, opts.width), progress, plant_options
    )
    return trace, sink.frames


def render_to_file(scenario, out_path: str | Path, *, progress: bool | None = None, **options):
    """Render ``scenario`` to the MP4 ``out_path``, streaming frames to ffmpeg (constant
    memory); return the trace. ``options``: as :func:`render_run`. The file appears only when
    complete (written as ``<stem>.part.mp4`` first)."""
    import_mujoco()
    scenario = _as_scenario(scenario)
    plant_options = {k: options.pop(k) for k in ("velocity_source", "arena") if k in options}
    opts = RenderOptions(**options)
    sc = opts.for_scenario(scenario)
    _default_arena(plant_options, scenario)
    out_path = Path(out_path)
    if out_path.suffix.lower() != ".mp4":
        raise ConfigError(f"out: expected a .mp4 file, got {str(out_path)!r}")
    part = out_path.with_name(out_path.stem + ".part.mp4")
    try:
        trace, _ = _run(
            sc,
            opts,
            lambda n: _WriterSink(part, opts.height, opts.width, opts.fps),
            progress,
            plant_options,
        )
        os.replace(part, out_path)
    finally:
        if part.exists():
            part.unlink()
    return trace

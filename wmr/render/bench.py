"""The renderer's benchmark (:mod:`wmr.bench`): frame rates, HUD cost, video wall time."""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np

from wmr.render.backend import import_mujoco
from wmr.render.film import _Film, _filmed_plant_class
from wmr.render.options import DEFAULT_DURATION, QUALITIES, RenderOptions
from wmr.render.sinks import _MemorySink
from wmr.render.video import render_to_file


def benchmark(repeat: int = 3) -> dict:
    """Frame rates at 640x480 (fast, pretty; update_scene + overlay geoms + render, best of
    ``repeat`` x 60 frames on a paper-circle scene stepped for 3 s), the HUD's cost per
    frame, and the wall time of ``paper-circle`` rendered to a file for DEFAULT_DURATION s."""
    import tempfile

    from wmr import loop
    from wmr.scenario import presets

    mujoco = import_mujoco()
    base = presets.get("paper-circle")
    out: dict = {}
    sc = base.with_duration(3.0)
    opts = {q: RenderOptions(quality=q, duration=3.0) for q in QUALITIES}
    plant = _filmed_plant_class().from_scenario(sc)
    trace = loop.run(sc, plant, progress=False)  # the plant stays at t = 3 s
    k = sc.steps
    for q in QUALITIES:
        film = _Film(mujoco, sc, plant, opts[q], _MemorySink(1, 480, 640), progress=False)
        film.arrays = trace.signals
        buf = np.empty((480, 640, 3), np.uint8)
        r = film.renderer
        best = math.inf
        for _ in range(max(1, repeat)):
            t0 = time.perf_counter()
            for _ in range(60):
                r.update_scene(plant.data, film.camera, film.option)
                film._decorate(plant, k)
                r.render(out=buf)
            best = min(best, time.perf_counter() - t0)
        out[f"render_fps_{q}_640x480"] = 60 / best
        if q == "fast":
            t0 = time.perf_counter()
            for _ in range(60):
                film.pending = (0, k - 1, buf)
                film.emitted = 0
                film._finalize(trace.signals)
            out["render_hud_ms_per_frame"] = (time.perf_counter() - t0) / 60 * 1e3
        film.close()
    out["render_fps_target_fast"] = 100.0
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        render_to_file(
            base,
            Path(tmp) / "video.mp4",
            duration=min(DEFAULT_DURATION, base.duration),
            progress=False,
        )
        out["render_paper_circle_20s_video_wall_s"] = time.perf_counter() - t0
    out["render_video_wall_target_s"] = 15.0
    return out

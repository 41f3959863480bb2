"""Off-screen video of a MuJoCo run (MuJoCo ``Renderer``, H.264 MP4 through mediapy).

    trace, frames = render_run(scenario, camera="top")        # notebook: frames in memory
    trace = render_to_file(scenario, "video.mp4", fps=30)     # streamed to ffmpeg
    python -m wmr.render paper-circle --duration 5            # = ``wmr render ...``

``scenario`` is a Scenario, or a name or TOML path as on the command line
(:func:`wmr.outputs.report.resolve_scenario`: presets and study scenarios).

The scenario runs through :func:`wmr.loop.run` on the MuJoCo plant; frames are captured from
the plant's ``frame_callback`` with ONE reused ``mujoco.Renderer`` drawing a render-only copy
of the compiled model (quality settings and marker geometry are changed on the copy, never on
the model the physics steps). Rendering reads the simulation and never writes it: the trace is
bit-identical to the trace of a run without rendering.

One concept per module, all re-exported here:

- :mod:`wmr.render.options`: :class:`RenderOptions`, the quality presets, :func:`frame_schedule`
  (which control steps the frames show);
- :mod:`wmr.render.backend`: the OpenGL backend (:func:`import_mujoco`, :func:`check_backend`)
  and :func:`ffmpeg_path`;
- :mod:`wmr.render.sinks`: where frames go (memory, or streamed to ffmpeg);
- :mod:`wmr.render.film`: capture in the plant's callback and the scene's decorations (trail,
  reference, disturbance wrench, HUD);
- :mod:`wmr.render.video`: :func:`render_run`, :func:`render_to_file`;
- :mod:`wmr.render.command`: ``wmr render`` (:func:`add_render_arguments`, :func:`cli_render`);
- :mod:`wmr.render.bench`: :func:`benchmark`;
- ``wmr/render/__main__.py``: ``python -m wmr.render``.

Importing this package does not import mujoco (the command line imports it before it has
checked ``MUJOCO_GL``); :func:`import_mujoco` does, with a one-line error for a bad backend.
"""

# ``_X as _X``: private helpers re-exported on purpose, reachable as ``wmr.render._X`` as before
# the split (the tests use some of them).
from wmr.render.backend import (
    backend_error,
    check_backend,
    ffmpeg_path,
    import_mujoco,
)
from wmr.render.bench import benchmark
from wmr.render.command import add_render_arguments, cli_render
from wmr.render.film import (
    FORCE_ARROW_M,
    NOMINAL_PATH_SEGMENTS,
    PATH_GEOMS,
    TORQUE_ARC_RAD,
    TORQUE_ARC_RADIUS,
    TRAIL_SECONDS,
    TRAIL_SEGMENTS,
)
from wmr.render.film import _Film as _Film
from wmr.render.film import _filmed_plant_class as _filmed_plant_class
from wmr.render.film import _nominal_path as _nominal_path
from wmr.render.options import (
    BACKENDS,
    CAMERAS,
    DEFAULT_DURATION,
    DEFAULT_FPS,
    DEFAULT_HEIGHT,
    DEFAULT_WIDTH,
    MAX_SIZE,
    QUALITIES,
    QUALITY,
    RenderOptions,
    frame_schedule,
)
from wmr.render.sinks import ENCODER, MAX_IN_MEMORY_BYTES
from wmr.render.sinks import _MemorySink as _MemorySink
from wmr.render.sinks import _WriterSink as _WriterSink
from wmr.render.video import _as_scenario as _as_scenario
from wmr.render.video import _default_arena as _default_arena
from wmr.render.video import _run as _run
from wmr.render.video import render_run, render_to_file

__all__ = [
    "BACKENDS",
    "CAMERAS",
    "DEFAULT_DURATION",
    "DEFAULT_FPS",
    "DEFAULT_HEIGHT",
    "DEFAULT_WIDTH",
    "ENCODER",
    "FORCE_ARROW_M",
    "MAX_IN_MEMORY_BYTES",
    "MAX_SIZE",
    "NOMINAL_PATH_SEGMENTS",
    "PATH_GEOMS",
    "QUALITIES",
    "QUALITY",
    "TORQUE_ARC_RAD",
    "TORQUE_ARC_RADIUS",
    "TRAIL_SECONDS",
    "TRAIL_SEGMENTS",
    "RenderOptions",
    "add_render_arguments",
    "backend_error",
    "benchmark",
    "check_backend",
    "cli_render",
    "ffmpeg_path",
    "frame_schedule",
    "import_mujoco",
    "render_run",
    "render_to_file",
]

"""The OpenGL backend (one reused ``mujoco.Renderer`` per film) and ffmpeg.

Backends: ``MUJOCO_GL`` (``wmr`` sets ``egl`` by default; ``osmesa`` and ``glfw`` are respected).
When none works, :class:`~wmr.errors.BackendError` says so in one line; the warnings backends
print while they are probed (GLFW without a display) are silenced.

mujoco is imported only inside these functions (:func:`import_mujoco`), never when this module
is: the command line imports ``wmr.render`` before it has checked ``MUJOCO_GL``.
"""

from __future__ import annotations

import os
import shutil
import sys
import warnings

from wmr.errors import BackendError, ConfigError, one_line


def backend_error(reason: object) -> BackendError:
    """The one-line error for a machine where off-screen rendering cannot start."""
    gl = os.environ.get("MUJOCO_GL", "")
    used = gl
    ctx = sys.modules.get("mujoco.rendering.classic.gl_context")
    if ctx is not None and getattr(ctx, "_MUJOCO_GL", gl) != gl.lower().strip():
        # mujoco was imported before MUJOCO_GL was set (e.g. before `import wmr`)
        used = f"{ctx._MUJOCO_GL} (read when mujoco was imported; now {gl!r})"
        gl = ctx._MUJOCO_GL
    return BackendError(
        f"MUJOCO_GL: no usable OpenGL backend ({used!r}: {one_line(reason, 160)}); set "
        f"MUJOCO_GL to one of egl (Debian packages libegl1 libegl-mesa0), osmesa (libosmesa6) "
        f"or glfw (a display and libglfw3) before mujoco is first imported"
    )


def import_mujoco():
    """Import mujoco and the MuJoCo plant; a backend failure at import -> BackendError."""
    try:
        with warnings.catch_warnings():  # GLFW's "no display" warnings while it is probed
            warnings.simplefilter("ignore")
            import mujoco

            import wmr.plants.mujoco  # noqa: F401  (dm_control probes the backend on import)
    except ModuleNotFoundError as exc:
        if exc.name and exc.name.split(".")[0] in ("mujoco", "dm_control"):
            raise ConfigError(
                f"render: needs the MuJoCo plant ({exc.name} is not installed: "
                f"pip install mujoco dm-control)"
            ) from None
        raise
    except (RuntimeError, ImportError, AttributeError, OSError) as exc:
        # An invalid MUJOCO_GL (RuntimeError), or a backend library that does not load.
        raise backend_error(f"{type(exc).__name__}: {exc}") from None
    return mujoco


def _renderer(mujoco, model, width: int, height: int):
    try:
        with warnings.catch_warnings():  # GLFWError warnings before the error itself
            warnings.simplefilter("ignore")
            return mujoco.Renderer(model, height=height, width=width)
    except Exception as exc:  # FatalError, ImportError, RuntimeError, ... from the GL backend
        raise backend_error(f"{type(exc).__name__}: {exc}") from None


def check_backend() -> None:
    """Raise BackendError unless an off-screen OpenGL context can be created here."""
    mujoco = import_mujoco()
    model = mujoco.MjModel.from_xml_string("<mujoco/>")
    _renderer(mujoco, model, 16, 16).close()


def ffmpeg_path() -> str:
    """ffmpeg on PATH, else the binary imageio-ffmpeg ships; set it as mediapy's encoder."""
    path = shutil.which("ffmpeg")
    if path is None:
        try:
            import imageio_ffmpeg

            path = imageio_ffmpeg.get_ffmpeg_exe()
        except Exception as exc:  # ImportError, or its binary is missing
            raise ConfigError(
                f"video: no ffmpeg found (not on PATH, and imageio-ffmpeg: "
                f"{one_line(exc, 160)}); pip install imageio-ffmpeg"
            ) from None
    import mediapy

    mediapy.set_ffmpeg(path)
    return path

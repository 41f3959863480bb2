"""Off-screen video of a MuJoCo run (MuJoCo ``Renderer``, H.264 MP4 through mediapy).

    trace, frames = render_run(scenario, camera="top")        # notebook: frames in memory
    trace = render_to_file(scenario, "video.mp4", fps=30)     # streamed to ffmpeg
    python -m wmr.render paper-circle --duration 5            # = ``wmr render ...``

``scenario`` is a Scenario, or a name or TOML path as on the command line
(:func:`wmr.report.resolve_scenario`: presets and study scenarios).

The scenario runs through :func:`wmr.loop.run` on the MuJoCo plant; frames are captured from
the plant's ``frame_callback`` with ONE reused ``mujoco.Renderer`` drawing a render-only copy
of the compiled model (quality settings and marker geometry are changed on the copy, never on
the model the physics steps). Rendering reads the simulation and never writes it: the trace is
bit-identical to the trace of a run without rendering.

Frame times (exact, integer arithmetic on control-step indices). With control period
``dt = p/q`` (a rational, e.g. 1/1000) frame ``i`` is the state after control step
``k_i = ceil(i q / (fps p))``, the first step at or after ``i / fps``; when ``dt`` divides
``1 / fps`` (e.g. 1 kHz control, 25 or 50 fps) that is exactly ``t = i / fps``, otherwise
(30 fps) the frame lags ``i / fps`` by less than one control step; :func:`frame_schedule`
returns the steps and their times ``k_i * dt`` (the plant's own ``t``). Frame 0 is the state
right after reset (t = 0). A render of duration ``T`` has ``ceil(T * fps)`` frames (exactly
``T * fps`` when that is an integer), at times in ``[0, T)``: the video lasts ``T``.

What the picture shows:

* the robot (the scene's MJCF geometry) and the reference: the arena's red path markers
  (one lap, trajectory mode), a green arrow at the reference robot's pose (eq. 31), and in
  velocity mode the dashed path the reference velocities would trace from the initial pose;
* the robot's trail: its recorded positions of the last :data:`TRAIL_SECONDS` s (cyan, at most
  :data:`TRAIL_SEGMENTS` segments);
* the disturbance wrench on the chassis: an orange arrow along the applied force
  ``-d_v * heading`` whose length is ``FORCE_ARROW_M * |d_v| / max|d_v|`` (the maximum over
  the run's control steps; the HUD prints the scale), and a magenta arc about the vertical for the
  applied torque ``-d_w`` sweeping ``TORQUE_ARC_RAD * |d_w| / max|d_w|`` in its sense;
* a HUD (:mod:`wmr.hud`) with time, ``e'_v``, ``e'_w``, ``|pos err|`` and ``theta_e``
  (trajectory), ``d_v``, ``d_w``, taken from the recorded trace at the frame's step, and a live
  error plot.

Cameras: ``track`` (the scene's ``trackcom`` camera: follows the robot's centre of mass without
rotating with it, so it is smooth) and ``top`` (fixed, framing the reference path).
Quality: ``fast`` (no shadows, reflections, skybox or antialiasing; coarse tessellation) and
``pretty`` (shadows with a 1024 shadow map, floor reflections, skybox; no multisampling: on
a CPU rasterizer it costs 2.4x to 3.5x the frame time).

Backends: ``MUJOCO_GL`` (``wmr`` sets ``egl`` by default; ``osmesa`` and ``glfw`` are respected).
When none works, :class:`~wmr.errors.BackendError` says so in one line; the warnings backends
print while they are probed (GLFW without a display) are silenced.
"""

from __future__ import annotations

import argparse
import copy
import math
import os
import shutil
import sys
import time
import warnings
from dataclasses import dataclass
from fractions import Fraction
from pathlib import Path

import numpy as np

from wmr import _validate as V
from wmr.errors import BackendError, ConfigError
from wmr.report import one_line

#: Render duration [s] of ``wmr render`` without ``--duration`` (capped at the scenario's).
DEFAULT_DURATION = 20.0
DEFAULT_WIDTH = 640
DEFAULT_HEIGHT = 480
DEFAULT_FPS = 30
CAMERAS = ("track", "top")
QUALITIES = ("fast", "pretty")
BACKENDS = ("egl", "osmesa", "glfw")
MAX_SIZE = 4096  # [px] per side
#: Frames kept in memory by :func:`render_run` at most (bytes); render_to_file streams.
MAX_IN_MEMORY_BYTES = 4 * 2 ** 30

#: H.264 settings: mediapy's default quality (qp 20 at 640x480) with x264's veryfast preset,
#: which halves the encoding time of the default (medium) preset on this machine.
ENCODER = {"qp": 20, "ffmpeg_args": ["-preset", "veryfast"]}

TRAIL_SECONDS = 5.0  # [s] of trail behind the robot
TRAIL_SEGMENTS = 40  # at most, whatever the run's record rate (each geom costs)
PATH_GEOMS = 48  # the arena's path markers drawn at most (see _Film._path_to_boxes)
FORCE_ARROW_M = 0.4  # [m] arrow length of the largest |d_v| of the video
TORQUE_ARC_RAD = 1.5 * math.pi  # [rad] arc sweep of the largest |d_w| of the video
TORQUE_ARC_RADIUS = 0.3  # [m]
NOMINAL_PATH_SEGMENTS = 60

_RGBA_TRAIL = (0.1, 0.85, 1.0, 1.0)
_RGBA_REFERENCE = (0.2, 0.9, 0.3, 1.0)
_RGBA_NOMINAL = (0.95, 0.2, 0.2, 0.8)  # the arena's path marker colour
_RGBA_FORCE = (1.0, 0.55, 0.0, 1.0)
_RGBA_TORQUE = (0.9, 0.25, 0.9, 1.0)

# Quality presets, applied to the render-only model copy and the renderer's scene flags.
# numslices / numstacks set the tessellation of MuJoCo's built-in meshes (wheels, casters,
# capsules): on a CPU rasterizer (llvmpipe) vertex work dominates, and the defaults (28 / 16)
# cost ~4x the frame time of 12 / 4 for no visible difference at 640x480.
# Measured on llvmpipe (2 shared cores, 640x480): the textured floor's fragments are most of a
# fast frame (~11 of ~16 ms); multisampling (offsamples 2 / 4) multiplies the pretty frame time
# by ~2.4 / ~3.5, so pretty has none; shadowsize 2048 costs ~25 % more than 1024. The skybox
# (~2.5 ms) is off in fast: the cameras look down at the floor and barely see it.
# The floor plane is drawn as a grid of quads at its third size (0.05 m: 400 x 400 quads on
# the 20 m floor); the grid only refines per-vertex lighting, and a 2 m grid looks the same
# under a directional light while a frame gets ~2.5x faster (measured: 38 -> 100 fps without
# path markers).
QUALITY = {
    "fast": dict(shadow=False, reflection=False, skybox=False, shadowsize=256, offsamples=0,
                 numslices=12, numstacks=4, floor_grid=2.0),
    "pretty": dict(shadow=True, reflection=True, skybox=True, shadowsize=1024, offsamples=0,
                   numslices=20, numstacks=8, floor_grid=0.5),
}


# --- options ----------------------------------------------------------------------------------

def _int(name: str, value, lo: int, hi: int) -> int:
    if isinstance(value, str):
        try:
            value = int(value.strip())
        except ValueError:
            raise ConfigError(f"{name}: expected an integer, got {value!r}") from None
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise ConfigError(f"{name}: expected an integer, got {value!r}")
    if not lo <= value <= hi:
        raise ConfigError(f"{name}: expected an integer in [{lo}, {hi}], got {value!r}")
    return int(value)


@dataclass(frozen=True)
class RenderOptions:
    """Validated video options.

    Attributes:
        width, height: Frame size [px]; even (H.264 with 4:2:0 chroma), 16 to 4096.
        fps: Frames per second (an integer, at most the control rate ``1 / control_dt``).
        camera: ``track`` or ``top``.
        quality: ``fast`` or ``pretty``.
        duration: Render duration [s]; None: the scenario's.
        hud: Burn the heads-up display into the frames.
    """

    width: int = DEFAULT_WIDTH
    height: int = DEFAULT_HEIGHT
    fps: int = DEFAULT_FPS
    camera: str = "track"
    quality: str = "fast"
    duration: float | None = None
    hud: bool = True

    def __post_init__(self) -> None:
        for name in ("width", "height"):
            value = _int(name, getattr(self, name), 16, MAX_SIZE)
            if value % 2:
                raise ConfigError(f"{name}: must be even (H.264, 4:2:0 chroma), got {value}")
            object.__setattr__(self, name, value)
        object.__setattr__(self, "fps", _int("fps", self.fps, 1, 1000))
        V.choice("camera", self.camera, CAMERAS)
        V.choice("quality", self.quality, QUALITIES)
        if self.duration is not None:
            object.__setattr__(self, "duration", V.positive("duration", self.duration))

    def for_scenario(self, scenario):
        """``scenario`` with this render's duration; checks fps against the control rate."""
        sc = scenario if self.duration is None else scenario.with_duration(self.duration)
        dt = _rational_dt(sc.control_dt)
        if self.fps * dt > 1:
            raise ConfigError(f"fps: {self.fps} exceeds the control rate 1/control_dt = "
                              f"{float(1 / dt):g} Hz")
        return sc


def _rational_dt(control_dt: float) -> Fraction:
    """``control_dt`` as the short fraction it was written as (0.001 -> 1/1000)."""
    return Fraction(control_dt).limit_denominator(10 ** 9)


def frame_schedule(scenario, fps: int) -> tuple[np.ndarray, np.ndarray, bool]:
    """Frames of a render of ``scenario``: ``(steps, times, exact)``.

    ``steps[i] = ceil(i / (fps dt))`` is the control step whose state frame ``i`` shows (the
    first at or after ``i / fps``), ``times[i] = steps[i] * control_dt`` [s] its simulation
    time (as the plant computes it), ``exact`` whether ``dt`` divides ``1 / fps`` (then
    ``times[i]`` is ``i / fps``). There are ``ceil(T fps)`` frames for the run's length
    ``T = steps * dt`` (frames at times in ``[0, T)``).
    """
    dt = _rational_dt(scenario.control_dt)
    p, q = dt.numerator, dt.denominator  # dt = p / q
    n = scenario.steps
    count = -(-(n * fps * p) // q)  # ceil(n dt fps): i / fps < n dt
    i = np.arange(count, dtype=np.int64)
    steps = -((-i * q) // (fps * p))  # ceil(i q / (fps p)), exact integers
    exact = q % (fps * p) == 0
    return steps, steps * scenario.control_dt, bool(exact)


# --- backend ----------------------------------------------------------------------------------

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
        f"or glfw (a display and libglfw3) before mujoco is first imported")


def import_mujoco():
    """Import mujoco and the MuJoCo plant; a backend failure at import -> BackendError."""
    try:
        with warnings.catch_warnings():  # GLFW's "no display" warnings while it is probed
            warnings.simplefilter("ignore")
            import mujoco

            import wmr.plants.mujoco  # noqa: F401  (dm_control probes the backend on import)
    except ModuleNotFoundError as exc:
        if exc.name and exc.name.split(".")[0] in ("mujoco", "dm_control"):
            raise ConfigError(f"render: needs the MuJoCo plant ({exc.name} is not installed: "
                              f"pip install mujoco dm-control)") from None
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


# --- ffmpeg / video files ---------------------------------------------------------------------

def ffmpeg_path() -> str:
    """ffmpeg on PATH, else the binary imageio-ffmpeg ships; set it as mediapy's encoder."""
    path = shutil.which("ffmpeg")
    if path is None:
        try:
            import imageio_ffmpeg

            path = imageio_ffmpeg.get_ffmpeg_exe()
        except Exception as exc:  # ImportError, or its binary is missing
            raise ConfigError(f"video: no ffmpeg found (not on PATH, and imageio-ffmpeg: "
                              f"{one_line(exc, 160)}); pip install imageio-ffmpeg") from None
    import mediapy

    mediapy.set_ffmpeg(path)
    return path


class _MemorySink:
    """Frames kept in one preallocated (N, H, W, 3) array; each is rendered in place."""

    def __init__(self, count: int, height: int, width: int):
        nbytes = count * height * width * 3
        if nbytes > MAX_IN_MEMORY_BYTES:
            raise ConfigError(f"duration: {count} frames of {width}x{height} need "
                              f"{nbytes / 2 ** 30:.1f} GiB in memory (limit "
                              f"{MAX_IN_MEMORY_BYTES / 2 ** 30:.0f} GiB); shorten the render, "
                              f"lower the resolution or use render_to_file (streams)")
        self.frames = np.empty((count, height, width, 3), np.uint8)

    def buffer(self, i: int) -> np.ndarray:
        return self.frames[i]

    def emit(self, i: int, frame: np.ndarray) -> None:
        pass

    def close(self) -> None:
        pass


class _WriterSink:
    """Frames streamed to ffmpeg (mediapy.VideoWriter), one reused buffer."""

    def __init__(self, path: Path, height: int, width: int, fps: int):
        import mediapy

        ffmpeg_path()
        self._buf = np.empty((height, width, 3), np.uint8)
        self._writer = mediapy.VideoWriter(path, (height, width), fps=fps, codec="h264",
                                           **ENCODER)
        self._writer.__enter__()

    def buffer(self, i: int) -> np.ndarray:
        return self._buf

    def emit(self, i: int, frame: np.ndarray) -> None:
        self._writer.add_image(frame)

    def close(self, ok: bool = True) -> None:
        if ok:
            self._writer.__exit__(None, None, None)
        else:
            try:
                self._writer.__exit__(RuntimeError, RuntimeError("aborted"), None)
            except Exception:
                pass


# --- the film: capture in the plant's callback ------------------------------------------------

_PLANT_CLASS = None


def _filmed_plant_class():
    """A MujocoPlant that tells its film about the trace arrays (the HUD reads the recorded
    values); frames come through ``frame_callback``, which MujocoPlant calls after reset
    (frame 0 at t = 0) and after every step. Nothing about the simulation changes."""
    global _PLANT_CLASS
    if _PLANT_CLASS is None:
        from wmr.plants.mujoco import MujocoPlant

        class FilmedPlant(MujocoPlant):
            film = None

            def bind(self, arrays) -> None:
                super().bind(arrays)
                if self.film is not None:
                    self.film.arrays = arrays

        _PLANT_CLASS = FilmedPlant
    return _PLANT_CLASS


def _nominal_path(sc, duration: float):
    """Velocity mode: xy points [m] the reference velocities trace from the initial pose
    (exact arc integration of the unicycle over 10 ms steps), at most one lap."""
    from wmr.loop import initial_pose

    x, y, th = initial_pose(sc)
    h = 0.01
    n = int(math.ceil(duration / h))
    pts = [(x, y)]
    turned = 0.0
    for k in range(n):
        v0, w0, _, _ = sc.reference.at((k + 0.5) * h)
        dth = w0 * h
        if abs(dth) < 1e-9:
            x += v0 * h * math.cos(th)
            y += v0 * h * math.sin(th)
        else:
            x += v0 / w0 * (math.sin(th + dth) - math.sin(th))
            y -= v0 / w0 * (math.cos(th + dth) - math.cos(th))
        th += dth
        turned += abs(dth)
        pts.append((x, y))
        if turned >= 2 * math.pi:
            break
    stride = max(1, math.ceil((len(pts) - 1) / NOMINAL_PATH_SEGMENTS))
    out = pts[::stride]
    if out[-1] != pts[-1]:
        out.append(pts[-1])
    return out


class _Film:
    """Captures the frames of one run. Hooked to the plant: ``on_step`` after reset and after
    every control step; ``finish`` after the loop."""

    def __init__(self, mujoco, sc, plant, opts: RenderOptions, sink, progress, steps=None):
        self.mj = mujoco
        self.sc = sc
        self.opts = opts
        self.sink = sink
        self.plant = plant
        # steps: frame_schedule(sc, opts.fps)[0], if the caller has it
        self.steps = frame_schedule(sc, opts.fps)[0] if steps is None else steps
        self._steps = self.steps.tolist()
        self.count = len(self._steps)
        self.next = 0  # next frame index to capture
        self.pending = None  # (i, k, buffer) captured, HUD not yet drawn
        self.emitted = 0
        self.arrays = None
        self.every = sc.record_every
        self.dt = sc.control_dt
        self.inv_dt = 1.0 / sc.control_dt
        self.trajectory = sc.mode == "trajectory"

        # Render-only copy of the compiled model: quality and marker geometry change here.
        m = copy.deepcopy(plant.model)
        q = QUALITY[opts.quality]
        m.vis.global_.offwidth = max(int(m.vis.global_.offwidth), opts.width)
        m.vis.global_.offheight = max(int(m.vis.global_.offheight), opts.height)
        m.vis.quality.shadowsize = q["shadowsize"]
        m.vis.quality.offsamples = q["offsamples"]
        m.vis.quality.numslices = q["numslices"]
        m.vis.quality.numstacks = q["numstacks"]
        for g in range(m.ngeom):  # rendering grid of planes only; collision ignores it
            if m.geom_type[g] == mujoco.mjtGeom.mjGEOM_PLANE:
                m.geom_size[g][2] = max(float(m.geom_size[g][2]), q["floor_grid"])
        self._path_to_boxes(m)
        self.model = m
        self.renderer = _renderer(mujoco, m, opts.width, opts.height)
        F = mujoco.mjtRndFlag
        flags = self.renderer.scene.flags
        flags[F.mjRND_SHADOW] = q["shadow"]
        flags[F.mjRND_REFLECTION] = q["reflection"]
        flags[F.mjRND_SKYBOX] = q["skybox"]
        cam = mujoco.MjvCamera()
        cam.type = mujoco.mjtCamera.mjCAMERA_FIXED
        cam.fixedcamid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_CAMERA, opts.camera)
        if cam.fixedcamid < 0:
            raise ConfigError(f"camera: the scene has no camera {opts.camera!r}")
        self.camera = cam
        self.option = mujoco.MjvOption()

        # Overlay scales from the disturbance over the video's frames.
        from wmr.disturbances import split_channels

        sig_v, sig_w = split_channels(sc.disturbances)
        # Sampled at the control steps (at most 100k samples), not at the frames: frames can
        # alias a sinusoid (the paper's 20 Hz d_v is zero at every frame of a 10 fps video).
        n = sc.steps
        stride = max(1, n // 100_000)
        ts = [k * sc.control_dt for k in range(0, n + 1, stride)]
        self.dv_max = max((abs(sig_v.value(t)) for t in ts), default=0.0)
        self.dw_max = max((abs(sig_w.value(t)) for t in ts), default=0.0)
        self.dv_max = self.dv_max if self.dv_max > 1e-12 else 0.0
        self.dw_max = self.dw_max if self.dw_max > 1e-12 else 0.0
        self.nominal = None if self.trajectory else _nominal_path(sc, sc.duration)
        self._eye = np.eye(3).ravel()
        self._zero3 = np.zeros(3)
        self._a = np.zeros(3)
        self._b = np.zeros(3)
        self._rgba = {k: np.array(v, np.float32) for k, v in (
            ("trail", _RGBA_TRAIL), ("ref", _RGBA_REFERENCE), ("nominal", _RGBA_NOMINAL),
            ("force", _RGBA_FORCE), ("torque", _RGBA_TORQUE))}

        self.hud = None
        if opts.hud:
            from wmr.hud import Hud

            parts = []
            if self.dv_max > 0:
                parts.append(f"arrow {FORCE_ARROW_M:g} m = {self.dv_max:.3g} N")
            if self.dw_max > 0:
                parts.append(f"arc {math.degrees(TORQUE_ARC_RAD):.0f} deg = {self.dw_max:.3g} N m")
            self.hud = Hud(opts.width, opts.height,
                           f"{sc.name}  [mujoco, {opts.camera}, {opts.quality}]",
                           self.trajectory, self.count / opts.fps,
                           legend=("scale: " + ", ".join(parts)) if parts else "")
        self.bar = None
        if progress is None:
            progress = sys.stderr.isatty()
        if progress:
            from tqdm import tqdm

            self.bar = tqdm(total=self.count, desc=f"render {sc.name}", unit="frame",
                            leave=False)

    def _path_to_boxes(self, m) -> None:
        """Draw the arena's path capsules as thin boxes, and at most ~PATH_GEOMS of them.

        On a CPU rasterizer every drawn geom costs tens of microseconds and a capsule hundreds
        of triangles: the path's 126 capsules took more time than the rest of the frame. Of each
        run of ``f`` consecutive segments the middle one is kept, as a box ``f`` times as long
        (its pose comes from the physics data, so only type, size and group can change here);
        the others move to the hidden group 5. On the paper circle (126 segments of 0.1 m,
        f = 3) the long boxes' ends stray ~6 mm from the arc: invisible at 2 cm width.
        """
        mj = self.mj
        ids = [g for g in range(m.ngeom)
               if (mj.mj_id2name(m, mj.mjtObj.mjOBJ_GEOM, g) or "").startswith("path_")
               and m.geom_type[g] == mj.mjtGeom.mjGEOM_CAPSULE]
        f = max(1, math.ceil(len(ids) / PATH_GEOMS))
        f += 1 - f % 2  # odd: the kept box is centred on its run
        for n, g in enumerate(ids):
            if n % f != f // 2 and not (n == len(ids) - 1 and n % f < f // 2):
                m.geom_group[g] = 5
                continue
            r, half = float(m.geom_size[g, 0]), float(m.geom_size[g, 1])
            m.geom_type[g] = mj.mjtGeom.mjGEOM_BOX
            m.geom_size[g] = (r, r, f * half + r)
            m.geom_rbound[g] = math.sqrt(2 * r * r + (f * half + r) ** 2)

    # -- hooks -----------------------------------------------------------------------------------

    def on_step(self, plant) -> None:
        k = int(round(plant.t * self.inv_dt))
        if self.pending is not None and k > self.pending[1]:
            self._finalize()
        if self.next < self.count and k == self._steps[self.next]:
            self._capture(plant, k)

    def _capture(self, plant, k: int) -> None:
        i = self.next
        buf = self.sink.buffer(i)
        r = self.renderer
        r.update_scene(plant.data, self.camera, self.option)
        self._decorate(plant, k)
        r.render(out=buf)
        self.pending = (i, k, buf)
        self.next += 1

    def _finalize(self, arrays=None) -> None:
        i, k, buf = self.pending
        self.pending = None
        arrays = self.arrays if arrays is None else arrays
        if self.hud is not None and arrays is not None:
            j = k // self.every
            a = arrays
            values = {"t": k * self.dt, "de_v": a["de_v"][j], "de_w": a["de_w"][j],
                      "d_v": a["d_v"][j], "d_w": a["d_w"][j], "v": a["v"][j],
                      "omega": a["omega"][j]}
            # plot history: at most ~2 points per panel pixel
            stride = max(1, (j + 1) // 400)
            t_hist = a["t"][:j + 1:stride]
            if self.trajectory:
                xe, ye = a["x_e"][j], a["y_e"][j]
                values["pos_err"] = math.hypot(xe, ye)
                values["theta_e"] = a["theta_e"][j]
                curves = (np.hypot(a["x_e"][:j + 1:stride], a["y_e"][:j + 1:stride]),)
                names = (("|pos err|", "m"),)
            else:
                curves = (a["de_v"][:j + 1:stride], a["de_w"][:j + 1:stride])
                names = (("e'_v", "m/s"), ("e'_w", "rad/s"))
            self.hud.draw(buf, values, t_hist, curves, names)
        self.sink.emit(i, buf)
        self.emitted += 1
        if self.bar is not None:
            self.bar.update(1)

    def finish(self, trace) -> None:
        if self.pending is not None:
            self._finalize(trace.signals)
        if self.emitted != self.count:
            raise RuntimeError(f"render: captured {self.emitted} of {self.count} frames")

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()
        self.renderer.close()

    # -- user geoms ------------------------------------------------------------------------------

    def _decorate(self, plant, k: int) -> None:
        mj = self.mj
        scn = self.renderer.scene
        G = mj.mjtGeom
        a, b = self._a, self._b
        rgba = self._rgba
        room = scn.maxgeom - scn.ngeom

        def segment(kind, width, p0, p1, colour) -> bool:
            nonlocal room
            if room <= 0:
                return False
            g = scn.geoms[scn.ngeom]
            mj.mjv_initGeom(g, kind, self._zero3, self._zero3, self._eye, colour)
            a[:] = p0
            b[:] = p1
            mj.mjv_connector(g, kind, width, a, b)
            scn.ngeom += 1
            room -= 1
            return True

        # Trail: recorded positions of the last TRAIL_SECONDS, then the robot's current one.
        arrays = self.arrays
        if arrays is not None and k > 0:
            j_last = (k - 1) // self.every
            span = int(TRAIL_SECONDS / (self.dt * self.every))
            j0 = max(0, j_last - span)
            stride = max(1, -(-(j_last - j0) // TRAIL_SEGMENTS))
            xs = arrays["x"][j0:j_last + 1:stride].tolist() + [plant.x]
            ys = arrays["y"][j0:j_last + 1:stride].tolist() + [plant.y]
            z = 0.016
            for n in range(len(xs) - 1):
                if xs[n] != xs[n + 1] or ys[n] != ys[n + 1]:
                    segment(G.mjGEOM_CAPSULE, 0.012, (xs[n], ys[n], z),
                            (xs[n + 1], ys[n + 1], z), rgba["trail"])

        t = k * self.dt
        if self.trajectory:  # reference robot of eq. 31: a green arrow at its pose
            xr, yr, thr = self.sc.reference.pose(t)
            segment(G.mjGEOM_ARROW, 0.03, (xr, yr, 0.03),
                    (xr + 0.3 * math.cos(thr), yr + 0.3 * math.sin(thr), 0.03), rgba["ref"])
        elif self.nominal:
            pts = self.nominal
            for n in range(0, len(pts) - 1, 2):  # dashed
                segment(G.mjGEOM_CAPSULE, 0.01, (*pts[n], 0.004), (*pts[n + 1], 0.004),
                        rgba["nominal"])

        # Disturbance wrench applied on the chassis: force -d_v heading, torque -d_w z.
        zc = plant.z + 0.12
        c, s = math.cos(plant.theta), math.sin(plant.theta)
        if self.dv_max > 0 and plant.d_v != 0.0:
            f = -plant.d_v / self.dv_max * FORCE_ARROW_M
            if abs(f) > 1e-3:
                segment(G.mjGEOM_ARROW, 0.025, (plant.x, plant.y, zc),
                        (plant.x + f * c, plant.y + f * s, zc), rgba["force"])
        if self.dw_max > 0 and plant.d_w != 0.0:
            sweep = -plant.d_w / self.dw_max * TORQUE_ARC_RAD
            if abs(sweep) > 0.02:
                n_seg = max(2, int(abs(sweep) / 0.6) + 1)
                rad = TORQUE_ARC_RADIUS
                phi0 = plant.theta + math.pi  # the arc starts behind the robot
                prev = (plant.x + rad * math.cos(phi0), plant.y + rad * math.sin(phi0), zc)
                for n in range(1, n_seg + 1):
                    phi = phi0 + sweep * n / n_seg
                    cur = (plant.x + rad * math.cos(phi), plant.y + rad * math.sin(phi), zc)
                    segment(G.mjGEOM_ARROW if n == n_seg else G.mjGEOM_CAPSULE,
                            0.02 if n == n_seg else 0.008, prev, cur, rgba["torque"])
                    prev = cur


def _as_scenario(scenario):
    from wmr.report import resolve_scenario

    return resolve_scenario(scenario) if isinstance(scenario, (str, Path)) else scenario


def _default_arena(plant_options: dict, scenario) -> None:
    """The arena of the scenario as given (not shortened to the render's duration), so that
    the path markers and the top camera show the whole reference lap. Visual only: the path
    markers never collide, so the physics is that of the shortened scenario's own arena."""
    if "arena" not in plant_options:
        from wmr.plants.scene import arena_for

        plant_options["arena"] = arena_for(scenario)


# --- public API -------------------------------------------------------------------------------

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
        "fps": opts.fps, "frames": len(times), "width": opts.width, "height": opts.height,
        "camera": opts.camera, "quality": opts.quality, "frame_times_exact": exact,
        "max_frame_lag_s": float(np.max(times - np.arange(len(times)) / opts.fps)),
        "mujoco_gl": os.environ.get("MUJOCO_GL", ""),
    }
    return trace, sink


def render_run(scenario, *, width: int = DEFAULT_WIDTH, height: int = DEFAULT_HEIGHT,
               fps: int = DEFAULT_FPS, camera: str = "track", quality: str = "fast",
               duration: float | None = None, progress: bool | None = None, hud: bool = True,
               **plant_options):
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
    trace, sink = _run(sc, opts, lambda n: _MemorySink(n, opts.height, opts.width), progress,
                       plant_options)
    return trace, sink.frames


def render_to_file(scenario, out_path: str | Path, *, progress: bool | None = None,
                   **options):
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
        trace, _ = _run(sc, opts, lambda n: _WriterSink(part, opts.height, opts.width, opts.fps),
                        progress, plant_options)
        os.replace(part, out_path)
    finally:
        if part.exists():
            part.unlink()
    return trace


# --- CLI --------------------------------------------------------------------------------------

def add_render_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``wmr render`` (values are validated by :func:`cli_render`)."""
    parser.add_argument("scenario", metavar="SCENARIO",
                        help="preset or study scenario (see `wmr scenarios`) or path to a "
                             "TOML file")
    parser.add_argument("--out", metavar="DIR",
                        help="output directory (default: results/<scenario>-render)")
    parser.add_argument("--width", default=str(DEFAULT_WIDTH), metavar="PX",
                        help=f"frame width, even (default {DEFAULT_WIDTH})")
    parser.add_argument("--height", default=str(DEFAULT_HEIGHT), metavar="PX",
                        help=f"frame height, even (default {DEFAULT_HEIGHT})")
    parser.add_argument("--fps", default=str(DEFAULT_FPS), metavar="N",
                        help=f"frames per second (default {DEFAULT_FPS})")
    parser.add_argument("--camera", default="track", metavar="CAM",
                        help="track (follows the robot, default) or top (top-down)")
    parser.add_argument("--quality", default="fast", metavar="Q",
                        help="fast (default: no shadows or reflections) or pretty")
    parser.add_argument("--duration", metavar="S",
                        help=f"render duration [s] (default: {DEFAULT_DURATION:g} s, at most "
                             f"the scenario's)")
    parser.add_argument("--force", action="store_true", help="replace a non-empty --out")


def cli_render(args) -> int:
    """``wmr render``: validate everything, then write DIR/video.mp4, trace.npz and
    scenario.toml atomically (a temporary directory renamed into place)."""
    import_mujoco()  # first: with a broken MUJOCO_GL even the scenario modules fail to import
    from wmr import report as R
    from wmr import scenario as S

    sc = R.resolve_scenario(args.scenario)
    duration = R.parse_positive(args.duration, "duration")
    if duration is None:
        duration = min(DEFAULT_DURATION, sc.duration)
    opts = RenderOptions(width=args.width, height=args.height, fps=args.fps,
                         camera=args.camera, quality=args.quality, duration=duration)
    sc = opts.for_scenario(sc)
    default = Path("results") / R.safe_name(f"{sc.name}-render")
    out = R.check_output(default if args.out is None else args.out, args.force)
    ffmpeg_path()
    check_backend()

    t0 = time.perf_counter()
    with R.OutputDir(out) as tmp:
        trace = render_to_file(sc, tmp / "video.mp4", width=opts.width, height=opts.height,
                               fps=opts.fps, camera=opts.camera, quality=opts.quality)
        trace.save(tmp / "trace.npz")
        (tmp / "scenario.toml").write_text(S.dumps(sc))
    wall = time.perf_counter() - t0
    meta = trace.meta["render"]
    print(f"{sc.name} [mujoco]: {sc.duration:g} s rendered, {meta['frames']} frames "
          f"{opts.width}x{opts.height} at {opts.fps} fps ({opts.camera}, {opts.quality}), "
          f"{wall:.1f} s wall")
    print(f"wrote {R.display_path(out)}/: video.mp4, trace.npz, scenario.toml")
    return 0


# --- benchmark --------------------------------------------------------------------------------

def benchmark(repeat: int = 3) -> dict:
    """Frame rates at 640x480 (fast, pretty; update_scene + overlay geoms + render, best of
    ``repeat`` x 60 frames on a paper-circle scene stepped for 3 s), the HUD's cost per
    frame, and the wall time of ``paper-circle`` rendered to a file for DEFAULT_DURATION s."""
    import tempfile

    from wmr import loop, presets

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
        render_to_file(base, Path(tmp) / "video.mp4", duration=min(DEFAULT_DURATION,
                                                                   base.duration),
                       progress=False)
        out["render_paper_circle_20s_video_wall_s"] = time.perf_counter() - t0
    out["render_video_wall_target_s"] = 15.0
    return out


def main(argv: list[str] | None = None) -> int:
    """``python -m wmr.render ARGS``: exactly ``wmr render ARGS``."""
    from wmr import cli

    return cli.main(["render", *(sys.argv[1:] if argv is None else argv)])


if __name__ == "__main__":
    sys.exit(main())

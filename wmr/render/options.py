"""Video options (:class:`RenderOptions`, the quality presets) and the frame schedule.

Frame times (exact, integer arithmetic on control-step indices). With control period
``dt = p/q`` (a rational, e.g. 1/1000) frame ``i`` is the state after control step
``k_i = ceil(i q / (fps p))``, the first step at or after ``i / fps``; when ``dt`` divides
``1 / fps`` (e.g. 1 kHz control, 25 or 50 fps) that is exactly ``t = i / fps``, otherwise
(30 fps) the frame lags ``i / fps`` by less than one control step; :func:`frame_schedule`
returns the steps and their times ``k_i * dt`` (the plant's own ``t``). Frame 0 is the state
right after reset (t = 0). A render of duration ``T`` has ``ceil(T * fps)`` frames (exactly
``T * fps`` when that is an integer), at times in ``[0, T)``: the video lasts ``T``.
"""

from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction

import numpy as np

from wmr import _validate as V
from wmr.errors import ConfigError

#: Render duration [s] of ``wmr render`` without ``--duration`` (capped at the scenario's).
DEFAULT_DURATION = 20.0
DEFAULT_WIDTH = 640
DEFAULT_HEIGHT = 480
DEFAULT_FPS = 30
CAMERAS = ("track", "top")
QUALITIES = ("fast", "pretty")
BACKENDS = ("egl", "osmesa", "glfw")
MAX_SIZE = 4096  # [px] per side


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
    "fast": dict(
        shadow=False,
        reflection=False,
        skybox=False,
        shadowsize=256,
        offsamples=0,
        numslices=12,
        numstacks=4,
        floor_grid=2.0,
    ),
    "pretty": dict(
        shadow=True,
        reflection=True,
        skybox=True,
        shadowsize=1024,
        offsamples=0,
        numslices=20,
        numstacks=8,
        floor_grid=0.5,
    ),
}


def _int(name: str, value, lo: int, hi: int) -> int:
    if isinstance(value, str):
        try:
            value = int(value.strip())
        except ValueError:
            raise ConfigError(f"{name}: expected an integer, got {V.show(value)}") from None
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise ConfigError(f"{name}: expected an integer, got {V.show(value)}")
    if not lo <= value <= hi:
        raise ConfigError(f"{name}: expected an integer in [{lo}, {hi}], got {V.show(value)}")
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
            raise ConfigError(
                f"fps: {self.fps} exceeds the control rate 1/control_dt = {float(1 / dt):g} Hz"
            )
        return sc


def _rational_dt(control_dt: float) -> Fraction:
    """``control_dt`` as the short fraction it was written as (0.001 -> 1/1000)."""
    return Fraction(control_dt).limit_denominator(10**9)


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

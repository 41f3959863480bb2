"""Where the frames go: one preallocated array in memory (:class:`_MemorySink`) or an H.264
MP4 streamed to ffmpeg (:class:`_WriterSink`). A sink hands out the buffer frame ``i`` is
rendered into (``buffer``) and takes it back once the HUD is drawn (``emit``)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from wmr.errors import ConfigError
from wmr.render.backend import ffmpeg_path

#: Frames kept in memory by :func:`render_run` at most (bytes); render_to_file streams.
MAX_IN_MEMORY_BYTES = 4 * 2**30

#: H.264 settings: mediapy's default quality (qp 20 at 640x480) with x264's veryfast preset,
#: which halves the encoding time of the default (medium) preset on this machine.
ENCODER = {"qp": 20, "ffmpeg_args": ["-preset", "veryfast"]}


class _MemorySink:
    """Frames kept in one preallocated (N, H, W, 3) array; each is rendered in place."""

    def __init__(self, count: int, height: int, width: int):
        nbytes = count * height * width * 3
        if nbytes > MAX_IN_MEMORY_BYTES:
            raise ConfigError(
                f"duration: {count} frames of {width}x{height} need "
                f"{nbytes / 2**30:.1f} GiB in memory (limit "
                f"{MAX_IN_MEMORY_BYTES / 2**30:.0f} GiB); shorten the render, "
                f"lower the resolution or use render_to_file (streams)"
            )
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
        self._writer = mediapy.VideoWriter(path, (height, width), fps=fps, codec="h264", **ENCODER)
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

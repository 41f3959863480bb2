"""Heads-up display burned into video frames: a text box and a small live error plot.

Drawn with Pillow on two small regions of the frame only (never the whole image), in place,
so a frame costs well under a millisecond. Values come from the recorded trace, so what the
video shows is exactly what ``trace.npz`` holds.

Layout (a ``W x H`` frame):

* top left: a darkened box with the scenario, time and the key errors (see :meth:`Hud.lines`);
* bottom right: a plot panel of the headline error over the video so far, autoscaled to the
  largest value seen so far (its scale is printed in the panel): ``|pos err|`` [m] in
  trajectory mode, ``e'_v`` [m/s] and ``e'_w`` [rad/s] in velocity mode.
"""

from __future__ import annotations

import math

import numpy as np

_FONT_FILES = ("DejaVuSansMono.ttf", "/usr/share/fonts/truetype/dejavu/DejaVuSansMono.ttf",
               "LiberationMono-Regular.ttf")

#: Colours of the plot's curves (RGB).
CURVE_COLOURS = ((255, 90, 70), (90, 170, 255))


def _font(size: int):
    from PIL import ImageFont

    for name in _FONT_FILES:
        try:
            return ImageFont.truetype(name, size)
        except OSError:
            continue
    try:
        return ImageFont.load_default(size=size)  # Pillow >= 10.1 (FreeType)
    except TypeError:  # pragma: no cover - very old Pillow
        return ImageFont.load_default()


def _darken(region: np.ndarray) -> None:
    """Darken ``region`` in place to ~40 % (integer math, no float temporaries)."""
    np.right_shift(region, 1, out=region)
    region -= region >> 2


class Hud:
    """Draws the HUD onto frames of one video.

    Args:
        width, height: Frame size [px].
        title: First line (scenario, plant, camera).
        trajectory: Trajectory mode (pose errors exist) or velocity mode.
        duration: Video length [s] (the plot's time axis).
        legend: Extra line describing the overlay scales (arrows), or "".
    """

    def __init__(self, width: int, height: int, title: str, trajectory: bool, duration: float,
                 legend: str = ""):
        self.trajectory = trajectory
        self.title = title
        self.legend = legend
        self.duration = float(duration)
        scale = max(0.6, min(2.0, height / 480.0))
        self.font = _font(max(9, int(round(13 * scale))))
        self.small = _font(max(8, int(round(11 * scale))))
        self.line_h = int(round(16 * scale))
        self.pad = int(round(6 * scale))
        n_lines = 5 + (1 if legend else 0)
        self.box = (0, 0, min(width, int(round(460 * scale))),
                    min(height, self.pad * 2 + self.line_h * n_lines))
        pw, ph = min(width // 3, int(round(220 * scale))), min(height // 4, int(round(90 * scale)))
        self.panel = (width - pw - self.pad, height - ph - self.pad, width - self.pad,
                      height - self.pad)
        self._ymax = 0.0

    def lines(self, v: dict) -> list[str]:
        """The text lines for the values ``v`` (keys: t, de_v, de_w, d_v, d_w and in
        trajectory mode pos_err, theta_e)."""
        out = [self.title, f"t = {v['t']:6.2f} s",
               f"e'_v = {v['de_v']:+8.4f} m/s   e'_w = {v['de_w']:+8.4f} rad/s"]
        if self.trajectory:
            out.append(f"|pos err| = {v['pos_err']:7.4f} m   theta_e = {v['theta_e']:+7.4f} rad")
        else:
            out.append(f"v = {v['v']:+7.3f} m/s   omega = {v['omega']:+7.3f} rad/s")
        out.append(f"d_v = {v['d_v']:+7.3f} N   d_w = {v['d_w']:+7.3f} N m")
        if self.legend:
            out.append(self.legend)
        return out

    def draw(self, frame: np.ndarray, values: dict, t_hist: np.ndarray,
             curves: tuple[np.ndarray, ...], label: str) -> None:
        """Burn the HUD into ``frame`` (H, W, 3 uint8, in place).

        ``t_hist`` [s] and ``curves`` (one or two arrays) are the plot's history up to now.
        """
        from PIL import Image, ImageDraw

        x0, y0, x1, y1 = self.box
        region = frame[y0:y1, x0:x1]
        _darken(region)
        img = Image.fromarray(region)
        draw = ImageDraw.Draw(img)
        y = self.pad
        for i, text in enumerate(self.lines(values)):
            draw.text((self.pad, y), text, fill=(255, 255, 255) if i else (255, 220, 120),
                      font=self.font if i else self.small)
            y += self.line_h
        region[...] = np.asarray(img)
        self._plot(frame, t_hist, curves, label)

    def _plot(self, frame, t_hist, curves, label) -> None:
        from PIL import Image, ImageDraw

        x0, y0, x1, y1 = self.panel
        if x1 - x0 < 20 or y1 - y0 < 20:
            return
        region = frame[y0:y1, x0:x1]
        _darken(region)
        img = Image.fromarray(region)
        draw = ImageDraw.Draw(img)
        w, h = x1 - x0, y1 - y0
        top = self.line_h
        ymax = self._ymax
        for c in curves:
            if len(c):
                m = float(np.max(np.abs(c)))
                if math.isfinite(m):
                    ymax = max(ymax, m)
        self._ymax = ymax
        signed = not self.trajectory
        scale = ymax if ymax > 0 else 1.0
        # axes: zero line
        zero = (top + h - 2) // 2 + 1 if signed else h - 2
        draw.line([(2, zero), (w - 3, zero)], fill=(150, 150, 150))
        if len(t_hist) >= 2:
            xs = 2 + (w - 5) * np.clip(t_hist / self.duration, 0.0, 1.0)
            span = (zero - top) if signed else (h - 2 - top)
            for c, colour in zip(curves, CURVE_COLOURS):
                ys = zero - span * np.clip(c / scale, -1.0, 1.0)
                draw.line(list(zip(xs.tolist(), ys.tolist())), fill=colour, width=1)
        draw.text((3, 1), f"{label}  max {ymax:.3g}", fill=(230, 230, 230), font=self.small)
        region[...] = np.asarray(img)

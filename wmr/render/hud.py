"""Heads-up display burned into video frames: a text box and a small live error plot.

Drawn with Pillow on two small regions of the frame only (never the whole image), in place,
so a frame costs well under a millisecond. Values come from the recorded trace, so what the
video shows is exactly what ``trace.npz`` holds.

Layout (a ``W x H`` frame):

* top left: a darkened box with the scenario, time and the key errors (see :meth:`Hud.lines`),
  wrapped to the frame's width;
* bottom right: a plot panel of the headline error over the video so far, autoscaled to the
  largest value seen so far (its scale is printed in the panel): ``|pos err|`` [m] in
  trajectory mode, ``e'_v`` [m/s] (red) and ``e'_w`` [rad/s] (blue) in velocity mode, each
  named in its colour.
"""

from __future__ import annotations

import math

import numpy as np

_FONT_FILES = (
    "DejaVuSansMono.ttf",
    "/usr/share/fonts/truetype/dejavu/DejaVuSansMono.ttf",
    "LiberationMono-Regular.ttf",
)

#: Colours of the plot's curves (RGB).
# One colour per plotted curve; a panel plots one or two curves, so the zips with the names
# and curves stop at the shorter (strict=False).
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

    Sizes scale with ``min(width / 640, height / 480)`` (bounded to [0.5, 2]); every text is
    measured (``font.getlength``) and wrapped at its ``"   "`` / ``", "`` separators when it
    does not fit the frame, or cut with ``~`` as a last resort; at small sizes the last lines
    (scale legend first) are dropped so that the text box covers at most half the frame. The
    plot panel labels its curves in their colours and abbreviates (units first) to fit.

    Args:
        width, height: Frame size [px].
        title: First line (scenario, plant, camera).
        trajectory: Trajectory mode (pose errors exist) or velocity mode.
        duration: Video length [s] (the plot's time axis).
        legend: Extra line describing the overlay scales (arrows), or "".
    """

    def __init__(
        self,
        width: int,
        height: int,
        title: str,
        trajectory: bool,
        duration: float,
        legend: str = "",
    ):
        self.width, self.height = width, height
        self.trajectory = trajectory
        self.title = title
        self.legend = legend
        self.duration = float(duration)
        scale = max(0.5, min(2.0, width / 640.0, height / 480.0))
        self.font = _font(max(8, int(round(13 * scale))))
        self.small = _font(max(7, int(round(11 * scale))))
        self.line_h = max(9, int(round(16 * scale)))
        self.pad = max(3, int(round(6 * scale)))
        self._box_w = self._box_h = 0  # grow-only: the box does not flicker between frames
        pw = min(max(int(0.4 * width), 60), int(round(240 * scale)), width - 2 * self.pad)
        ph = min(max(height // 4, 40), int(round(90 * scale)), height - 2 * self.pad)
        self.panel = (
            width - pw - self.pad,
            height - ph - self.pad,
            width - self.pad,
            height - self.pad,
        )
        self._ymax = 0.0

    def lines(self, v: dict) -> list[str]:
        """The text lines for the values ``v`` (keys: t, d_v, d_w, optional de_v, de_w, and
        in trajectory mode pos_err, theta_e, else v, omega), before wrapping."""
        out = [self.title, f"t = {v['t']:6.2f} s"]
        if "de_v" in v:  # a controller with a velocity command (the paper's), or velocity mode
            out.append(f"e'_v = {v['de_v']:+8.4f} m/s   e'_w = {v['de_w']:+8.4f} rad/s")
        if self.trajectory:
            out.append(f"|pos err| = {v['pos_err']:7.4f} m   theta_e = {v['theta_e']:+7.4f} rad")
        else:
            out.append(f"v = {v['v']:+7.3f} m/s   omega = {v['omega']:+7.3f} rad/s")
        out.append(f"d_v = {v['d_v']:+7.3f} N   d_w = {v['d_w']:+7.3f} N m")
        if self.legend:
            out.append(self.legend)
        return out

    def layout(self, v: dict) -> list[tuple[str, object]]:
        """``[(text, font), ...]``: :meth:`lines` wrapped to the frame's width, as drawn."""
        room = self.width - 2 * self.pad
        max_lines = max(2, (self.height // 2 - 2 * self.pad) // self.line_h)
        out: list[tuple[str, object]] = []
        for i, text in enumerate(self.lines(v)):
            font = self.small if i == 0 else self.font
            wrapped = [(w, font) for w in _wrap(text, font, room)]
            if len(out) + len(wrapped) > max_lines:
                if not out:  # a tiny frame: as much of the title as fits
                    out = wrapped[:max_lines]
                break
            out += wrapped
        return out

    def draw(
        self,
        frame: np.ndarray,
        values: dict,
        t_hist: np.ndarray,
        curves: tuple[np.ndarray, ...],
        names: tuple[tuple[str, str], ...],
    ) -> None:
        """Burn the HUD into ``frame`` (H, W, 3 uint8, in place).

        ``t_hist`` [s] and ``curves`` (one or two arrays) are the plot's history up to now;
        ``names``: ``(name, unit)`` of each curve (the panel's label, in the curve's colour).
        """
        from PIL import Image, ImageDraw

        rows = self.layout(values)
        width = max(f.getlength(t) for t, f in rows) if rows else 0
        self._box_w = min(self.width, max(self._box_w, int(math.ceil(width)) + 2 * self.pad))
        self._box_h = min(self.height, max(self._box_h, 2 * self.pad + self.line_h * len(rows)))
        region = frame[0 : self._box_h, 0 : self._box_w]
        _darken(region)
        img = Image.fromarray(region)
        draw = ImageDraw.Draw(img)
        y = self.pad
        for i, (text, font) in enumerate(rows):
            draw.text(
                (self.pad, y),
                text,
                fill=(255, 220, 120) if font is self.small and i == 0 else (255, 255, 255),
                font=font,
            )
            y += self.line_h
        region[...] = np.asarray(img)
        self._plot(frame, t_hist, curves, names)

    def plot_label(self, names, ymax: float, room: float) -> list[tuple[str, tuple]]:
        """The panel's label as ``[(text, colour), ...]``: curve names in their colours, then
        the scale; the longest variant that fits ``room`` px (units, then "max", dropped)."""
        grey = (230, 230, 230)
        variants = []
        for with_units in (True, False):
            parts = [
                (f"{n} [{u}]" if with_units and u else n, c)
                for (n, u), c in zip(names, CURVE_COLOURS, strict=False)
            ]
            for scale in (f"  max {ymax:.3g}", f" {ymax:.2g}"):
                variants.append(_spaced(parts) + [(scale, grey)])
        variants.append(_spaced([(n, c) for (n, _), c in zip(names, CURVE_COLOURS, strict=False)]))
        for parts in variants:
            if sum(self.small.getlength(t) for t, _ in parts) <= room:
                return parts
        return [(_cut(t, self.small, room), c) for t, c in variants[-1][:1]]

    def _plot(self, frame, t_hist, curves, names) -> None:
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
            for c, colour in zip(curves, CURVE_COLOURS, strict=False):
                ys = zero - span * np.clip(c / scale, -1.0, 1.0)
                draw.line(list(zip(xs.tolist(), ys.tolist(), strict=True)), fill=colour, width=1)
        x = 3.0
        for text, colour in self.plot_label(names, ymax, w - 6):
            draw.text((x, 1), text, fill=colour, font=self.small)
            x += self.small.getlength(text)
        region[...] = np.asarray(img)


def _spaced(parts: list[tuple[str, tuple]]) -> list[tuple[str, tuple]]:
    """``parts`` with a space between consecutive entries."""
    out = []
    for i, (t, c) in enumerate(parts):
        out.append((t if i == 0 else " " + t, c))
    return out


def _cut(text: str, font, room: float) -> str:
    """``text`` cut to fit ``room`` px, ending in ``~`` when cut."""
    if font.getlength(text) <= room:
        return text
    while text and font.getlength(text + "~") > room:
        text = text[:-1]
    return text + "~" if text else ""


def _wrap(text: str, font, room: float) -> list[str]:
    """``text`` as lines of at most ``room`` px: split at ``"   "`` (between quantities) or
    ``", "`` (between legend items), packed greedily, continuation lines indented; a piece
    that alone is too wide is cut (:func:`_cut`)."""
    if font.getlength(text) <= room:
        return [text]
    sep = "   " if "   " in text else ", " if ", " in text else None
    if sep is None:
        return [_cut(text, font, room)]
    lines: list[str] = []
    for piece in text.split(sep):
        if lines and font.getlength(lines[-1] + sep + piece) <= room:
            lines[-1] += sep + piece
        else:
            lines.append(("  " if lines else "") + piece)
    return [_cut(ln, font, room) for ln in lines]

#!/usr/bin/env python
"""Regenerate the figures the README and docs/ show (scripts/figures/*.png).

    python scripts/readme_figures.py

Runs ``wmr reproduce`` (both plants, no videos), the rejection study and ``wmr compare
tuned-circle`` in a temporary directory, copies a few of their figures here, and adds one
rendered frame of the tuned circle. About two minutes on a 2-core machine.
"""

from __future__ import annotations

import shutil
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent / "figures"
PICKS = {  # source (relative to the temporary directory) -> the name there
    "reproduce/fig2_velocities.png": "fig2_velocities.png",
    "reproduce/fig4_velocity.png": "fig4_velocity.png",
    "reproduce/fig6_position_errors.png": "fig6_position_errors.png",
    "reproduce/fig8_torques.png": "fig8_torques.png",
    "rejection/rejection.png": "rejection.png",
    "rejection/noise.png": "noise.png",
    "compare/path.png": "compare_tuned_circle_path.png",
}


def main() -> int:
    from PIL import Image

    from wmr import cli, render

    HERE.mkdir(exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        for argv in (
            ["reproduce", "--no-video", "--out", str(tmp / "reproduce")],
            ["study", "rejection", "--out", str(tmp / "rejection")],
            ["compare", "tuned-circle", "--out", str(tmp / "compare")],
        ):
            if cli.main(argv) != 0:
                return 1
        for src, dst in PICKS.items():
            shutil.copyfile(tmp / src, HERE / dst)
    _, frames = render.render_run("tuned-circle", duration=2.7, fps=30, progress=False)
    Image.fromarray(frames[-1]).save(HERE / "render_tuned_circle.png")
    print(f"wrote {len(PICKS) + 1} figures to {HERE}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Where the MJCF files live: ``models/`` at the repository root (``robot.xml``, ``scene.xml``)."""

from __future__ import annotations

from pathlib import Path

# parents[2]: wmr/model/paths.py -> the repository root, the same directory as before the split
# (when this was ``Path(wmr/model.py).parent.parent``).
MODELS_DIR = Path(__file__).resolve().parents[2] / "models"
ROBOT_XML = MODELS_DIR / "robot.xml"
SCENE_XML = MODELS_DIR / "scene.xml"

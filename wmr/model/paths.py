"""Where the MJCF files live: the resource package ``wmr.assets`` (``robot.xml``,
``scene.xml``, ``README.md``).

``models/`` at the repository root is the source. The build backend maps it into the package
as ``wmr.assets`` (pyproject.toml: ``[tool.setuptools] package-dir``), so a wheel carries it as
``wmr/assets/`` and :func:`importlib.resources.files` finds it there. Where that import fails,
the checkout's ``models/`` beside the package is used, which is the very directory the mapping
names: in an editable install (setuptools' editable finder cannot import a subpackage without
``__init__.py`` that ``package-dir`` maps elsewhere, pypa/setuptools#4943) and in a source
tree that is merely on ``sys.path``. MuJoCo reads the files by path (``scene.xml`` includes
``robot.xml`` by a relative name), so these are real directories, never a zip.
"""

from __future__ import annotations

import importlib.resources
from pathlib import Path


def _models_dir() -> Path:
    try:
        robot = importlib.resources.files("wmr.assets").joinpath("robot.xml")
    except ModuleNotFoundError:  # editable install or bare source tree: see the docstring
        robot = None
    if isinstance(robot, Path) and robot.is_file():
        return robot.parent
    # parents[2]: wmr/model/paths.py -> the repository root
    return Path(__file__).resolve().parents[2] / "models"


MODELS_DIR = _models_dir()
ROBOT_XML = MODELS_DIR / "robot.xml"
SCENE_XML = MODELS_DIR / "scene.xml"

"""The wheel carries the MJCF models and runs from anywhere (issue 11, item 8).

``models/`` stays the source; the build backend maps it into the package as the resource
package ``wmr.assets`` and :mod:`wmr.model.paths` finds it through ``importlib.resources``.
The wheel test builds a wheel from a copy of the source, installs it into a fresh virtual
environment (without the system site: a ``.pth`` file lends it the running environment's
site-packages, so numpy and mujoco come from where the tests run; *wmr* comes from the wheel,
which the test checks) and runs a 1 s MuJoCo scenario from a directory outside the repository,
whose trace must be bit-identical to the same run from the source tree. About 15 s here, most
of it pip.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import sysconfig
import tomllib
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
MJCF = ("robot.xml", "scene.xml", "README.md")


def _packages_on_disk() -> set[str]:
    """Every regular package under wmr/ (a directory with an __init__.py)."""
    return {
        ".".join(p.parent.relative_to(ROOT).parts)
        for p in (ROOT / "wmr").rglob("__init__.py")
        if "__pycache__" not in p.parts
    }


def test_package_list_matches_the_source_tree_and_maps_models():
    """pyproject.toml lists the packages (wmr.assets cannot be found by a finder); a subpackage
    missing from the list would be missing from the wheel."""
    cfg = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    assert set(cfg["packages"]) == _packages_on_disk() | {"wmr.assets"}
    assert cfg["package-dir"] == {"wmr.assets": "models"}
    assert {"*.xml", "README.md"} <= set(cfg["package-data"]["wmr.assets"])


def _copy_source(dest: Path) -> Path:
    """The files a build needs, copied, so that the build's build/ and *.egg-info stay out of
    the working tree."""
    ignore = shutil.ignore_patterns("__pycache__", "*.pyc")
    for name in ("wmr", "models"):
        shutil.copytree(ROOT / name, dest / name, ignore=ignore)
    for name in ("pyproject.toml", "README.md"):
        shutil.copy2(ROOT / name, dest / name)
    return dest


#: The wheel's first run of the compiled loop (the ideal plant's) compiles its kernels: numba
#: caches them by the source's location, so the wheel's copy cannot use the checkout's. A cold
#: first run took about 40 s on the idle 2-core development machine (wmr bench's
#: startup_cold_run_s, docs/compiled-loop.md), more with the rest of the suite beside it; 600 s
#: leaves room for a slower, busier machine.
COMPILE_TIMEOUT = 600


def _run(*cmd, cwd: Path, timeout: float = 120) -> subprocess.CompletedProcess:
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME")}
    proc = subprocess.run(
        [str(c) for c in cmd], cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout
    )
    assert proc.returncode == 0, f"{cmd}: {proc.stdout[-2000:]}\n{proc.stderr[-2000:]}"
    return proc


def _venv(path: Path) -> Path:
    """A fresh virtual environment that sees the running environment's packages (numpy,
    mujoco, ...) but not its wmr.

    Not ``--system-site-packages``: from inside a virtual environment that lends the *base*
    interpreter's site-packages, not the running environment's, so the test passed only where
    the dependencies sat in the system Python. A ``.pth`` file in the new environment's
    site-packages appends the running environment's site directories to ``sys.path``; the
    ``.pth`` files *inside* those directories are not processed (only a site directory's own
    are), so the running environment's editable install of wmr (a ``.pth`` hook) stays out,
    while plain installed packages are found.
    """
    subprocess.run([sys.executable, "-m", "venv", str(path)], check=True, timeout=120)
    python = path / "bin" / "python"
    where = "import sysconfig; print(sysconfig.get_path('purelib'))"
    new_site = Path(_run(python, "-c", where, cwd=path).stdout.strip())
    ours = {sysconfig.get_path("purelib"), sysconfig.get_path("platlib")}
    (new_site / "_wmr_test_running_env.pth").write_text("\n".join(sorted(ours)) + "\n")
    return python


WHERE = (
    "import wmr, wmr.model.paths as p; print(wmr.__file__); print(p.MODELS_DIR); "
    "print(p.ROBOT_XML.is_file() and p.SCENE_XML.is_file())"
)


@pytest.mark.slow
def test_wheel_carries_the_models_and_runs_outside_the_repository(tmp_path):
    src = _copy_source(tmp_path / "src")
    _run(
        sys.executable,
        "-m",
        "pip",
        "wheel",
        "--no-deps",
        "-q",
        "-w",
        tmp_path / "dist",
        src,
        cwd=tmp_path,
    )
    (wheel,) = (tmp_path / "dist").glob("wmr-*.whl")
    with zipfile.ZipFile(wheel) as z:  # the files themselves, byte for byte the source's
        for name in MJCF:
            assert z.read(f"wmr/assets/{name}") == (ROOT / "models" / name).read_bytes(), name
        assert not [n for n in z.namelist() if n.startswith("models/")]  # no top-level models

    python = _venv(tmp_path / "venv")
    _run(python, "-m", "pip", "install", "--no-deps", "-q", wheel, cwd=tmp_path)
    outside = tmp_path / "elsewhere"
    outside.mkdir()
    lines = _run(python, "-c", WHERE, cwd=outside).stdout.split()
    site = tmp_path / "venv" / "lib"
    # wmr and its models come from the wheel in the venv, not from the source tree
    assert Path(lines[0]).is_relative_to(site) and Path(lines[1]).is_relative_to(site), lines
    assert lines[2] == "True"

    wmr = tmp_path / "venv" / "bin" / "wmr"
    # on the ideal plant (whose robot is the installed MJCF's, compiled by MuJoCo): the three
    # commands below then share one compile of the kernels into the install's cache, the
    # test's longest step (a MuJoCo run would compile the MuJoCo kernels as well, ~30 s more)
    _run(
        wmr,
        "run",
        "paper-velocity",
        "--plant",
        "ideal",
        "--duration",
        "1",
        "--no-figures",
        "--out",
        "run",
        cwd=outside,
        timeout=COMPILE_TIMEOUT,
    )
    from wmr import loop
    from wmr.scenario import presets
    from wmr.trace import Trace

    # the other commands need nothing of the checkout either: the catalogue, and the evaluation
    # suite (one quick task, in this process) whose table names the task and the controller
    assert "tuned-circle" in _run(wmr, "scenarios", cwd=outside).stdout
    _run(
        wmr,
        "evaluate",
        "paper-dob",
        "--tasks",
        "circle",
        "--plants",
        "ideal",
        "--quick",
        "--workers",
        "1",
        "--no-figures",
        "--out",
        "ev",
        cwd=outside,
        timeout=COMPILE_TIMEOUT,
    )
    rows = (outside / "ev" / "leaderboard.csv").read_text().splitlines()
    assert len(rows) == 2 and "circle" in rows[1] and "paper-dob" in rows[1], rows
    # the benchmark ships in the wheel too (wmr.bench, not a script of the checkout)
    _run(
        wmr,
        "bench",
        "--only",
        "ideal",
        "--repeat",
        "1",
        "--json",
        "b.json",
        cwd=outside,
        timeout=COMPILE_TIMEOUT,
    )
    bench = json.loads((outside / "b.json").read_text())
    assert bench["ideal_paper_velocity_steps_per_s"] > 0 and "cpu" in bench["machine"]
    installed = Trace.load(outside / "run" / "trace.npz")
    here = loop.run(presets.get("paper-velocity").with_duration(1.0), "ideal", progress=False)
    assert len(installed) == 1001
    # the same MJCF, the same code: the installed run is bit-identical to the source tree's
    assert installed.names == here.names and installed.equal(here)


@pytest.mark.slow
def test_editable_install_uses_the_checkout_models(tmp_path):
    """``pip install -e`` into a fresh venv, run from another directory: the models are the
    checkout's models/ itself (the directory that package-dir maps to wmr.assets), not a
    copy."""
    src = _copy_source(tmp_path / "src")
    python = _venv(tmp_path / "venv")
    _run(python, "-m", "pip", "install", "--no-deps", "-q", "-e", src, cwd=tmp_path)
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    lines = _run(python, "-c", WHERE, cwd=elsewhere).stdout.split()
    assert Path(lines[0]) == src / "wmr" / "__init__.py"
    assert Path(lines[1]) == src / "models" and lines[2] == "True"


@pytest.mark.parametrize("name", MJCF)
def test_the_package_resolves_the_repository_models(name):
    """In this checkout (editable install or source tree) the models are models/ itself."""
    from wmr.model import paths

    assert paths.MODELS_DIR.resolve() == (ROOT / "models").resolve()
    assert (paths.MODELS_DIR / name).is_file()

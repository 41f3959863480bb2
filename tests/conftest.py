"""Shared test configuration: a reproducible hypothesis profile and the MUJOCO_GL guard."""

from __future__ import annotations

import os
import sys

# Headless as `import wmr` makes it, before any test module imports mujoco itself (MuJoCo reads
# MUJOCO_GL once, on import): else a test file that imports mujoco before wmr, collected first,
# would leave the renderer without a backend for every later test.
os.environ.setdefault("MUJOCO_GL", "egl")
# Under mutmut (scripts/mutation.py) the tests run in workers forked from a process that has
# already drawn frames: llvmpipe's rasterizer threads do not survive a fork, so a frame drawn
# in a worker would wait on them forever (a false "timeout"). Single-threaded llvmpipe draws
# the same pixels without threads; set here, before anything imports mujoco (its EGL display
# reads it then).
if "mutmut" in sys.modules:
    os.environ.setdefault("LP_NUM_THREADS", "0")

import pytest  # noqa: E402  (after the environment above)
from hypothesis import settings  # noqa: E402

# Reproducible property tests: the same examples on every run and machine (derandomize), no
# example database carried between runs, and no per-example deadline (the shared CI cores make
# wall time meaningless; the suite has no timed tests).
settings.register_profile("wmr", derandomize=True, deadline=None, database=None)
settings.load_profile("wmr")


@pytest.fixture(autouse=True)
def _restore_mujoco_gl(monkeypatch):
    """``cli.main`` (via ``import wmr``) sets MUJOCO_GL=egl if unset, and some tests set it on
    purpose: monkeypatch restores the variable after every test (in-process calls)."""
    monkeypatch.setenv("MUJOCO_GL", os.environ.get("MUJOCO_GL", "egl"))

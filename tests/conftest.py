"""Shared test configuration: a reproducible hypothesis profile and the MUJOCO_GL guard."""

from __future__ import annotations

import os

import pytest
from hypothesis import settings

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

"""The compiler of :mod:`wmr.kernel`: numba's ``@njit`` with IEEE semantics.

* ``fastmath`` off: no reassociation, no contraction into FMA, NaN and inf kept, so every
  ``+ - * /`` is the one Python does on floats, in the same order (bit for bit);
* ``math.sin``, ``cos``, ``atan``, ``atan2``, ``exp`` are the C library's, as Python's ``math``
  (the kernel tests hold its results bit for bit; ``math.hypot`` is not, so no kernel uses it);
* ``cache=True``: the machine code is written to :data:`CACHE_DIR`, where ``NUMBA_CACHE_DIR``
  says or else under the user's cache (``~/.cache/wmr/numba-<tag>``), never beside the source,
  so a read-only install caches too. Numba keys a cached function on its own file only, not
  on the files it calls, so :data:`CACHE_TAG` (a hash of every kernel source) is part of the
  directory when wmr chooses it: an edited kernel never runs a stale caller.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

import numba

_HERE = Path(__file__).resolve().parent
#: A hash of the kernels' sources: the cache directory's name (module docstring).
CACHE_TAG = hashlib.sha256(
    b"".join(p.read_bytes() for p in sorted(_HERE.glob("*.py"))) + numba.__version__.encode()
).hexdigest()[:16]


def _cache_dir() -> str | None:
    """Where the kernels' machine code is cached: ``NUMBA_CACHE_DIR`` if set (numba uses it
    as it is), else a writable ``wmr-<tag>`` directory under the user's cache, else None (no
    cache: every process compiles, ~10 s)."""
    if os.environ.get("NUMBA_CACHE_DIR"):
        return os.environ["NUMBA_CACHE_DIR"]
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    path = os.path.join(base, "wmr", f"numba-{CACHE_TAG}")
    try:
        os.makedirs(path, exist_ok=True)
    except OSError:
        return None
    return path if os.access(path, os.W_OK) else None


CACHE_DIR = _cache_dir()


def njit(fn=None, *, inline: str = "never", parallel: bool = False):
    """``numba.njit(fn)`` with the kernels' settings: no fastmath, cached in :data:`CACHE_DIR`
    (numba's cache locator reads ``numba.config.CACHE_DIR`` when a function is decorated: it
    is set for the decoration only, and numba's global setting is put back)."""
    if fn is None:
        return lambda f: njit(f, inline=inline, parallel=parallel)
    opts = {"fastmath": False, "error_model": "numpy", "inline": inline}
    if parallel:  # the runs of a batch on numba's threads (independent columns)
        opts["parallel"] = True
    if CACHE_DIR is None:
        return numba.njit(cache=False, **opts)(fn)
    old = numba.config.CACHE_DIR
    numba.config.CACHE_DIR = CACHE_DIR
    try:
        return numba.njit(cache=True, **opts)(fn)
    finally:
        numba.config.CACHE_DIR = old

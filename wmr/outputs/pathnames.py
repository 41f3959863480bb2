"""Names of a command's outputs and the file-system faults reported as bad input: a path as
printed, a scenario name made one safe path component, a command's default output directory."""

from __future__ import annotations

import errno
import hashlib
import os
from pathlib import Path

# Longest default directory name (bytes): long scenario names are cut and given a hash.
SAFE_NAME_MAX = 100
# File-system faults that are the user's environment, not a bug: reported as ConfigError.
FS_ERRNOS = frozenset(
    getattr(errno, n)
    for n in ("ENOSPC", "EDQUOT", "EROFS", "EFBIG", "EIO", "EACCES", "EPERM", "ENAMETOOLONG")
    if hasattr(errno, n)
)


def is_fs_error(exc: BaseException) -> bool:
    """True for an OSError that is a file-system fault (:data:`FS_ERRNOS`)."""
    return isinstance(exc, OSError) and exc.errno in FS_ERRNOS


def display_path(path: Path) -> str:
    """``path`` as printed: relative to the current directory when inside it, else absolute."""
    path = Path(os.path.abspath(path))
    try:
        return str(path.relative_to(Path.cwd()))
    except ValueError:
        return str(path)


def safe_name(name: str, limit: int = SAFE_NAME_MAX) -> str:
    """``name`` usable as one path component (scenario names come from user files): other
    characters become ``_``; a name longer than ``limit`` bytes (UTF-8) is cut and ends in
    ``-`` and 10 hex digits of its SHA-256, so that it stays unique and deterministic."""
    out = "".join(c if c.isalnum() or c in "-_." else "_" for c in name).strip(".")
    out = out or "scenario"
    if len(out.encode()) > limit:
        digest = hashlib.sha256(name.encode("utf-8", "surrogatepass")).hexdigest()[:10]
        head = out.encode()[: limit - len(digest) - 1].decode("utf-8", "ignore").rstrip(".")
        out = f"{head}-{digest}"
    return out


def default_out(name: str, suffix: str) -> Path:
    """The default output directory of a command: ``results/<safe name>-<suffix>``."""
    return Path("results") / f"{safe_name(name)}-{suffix}"

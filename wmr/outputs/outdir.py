"""Output directories: checked before a run, written beside the target, claimed atomically.

A command writes into a hidden temporary directory ``.NAME.partial-XXXXXXXX`` beside its
target ``NAME`` (:class:`OutputDir`) and renames it into place only when it is complete:

* **Without --force the rename is the claim.** ``rename(2)`` onto a directory that is not
  empty fails, so of two runs into one new ``--out`` exactly one succeeds and the other gets
  the ``--force`` message, however they interleave (a check followed by a rename would let
  both "succeed", one silently replacing the other).
* **With --force** the previous output is first moved aside into ``.NAME.old-XXXXXXXX/`` and
  deleted only once the new one is in place; a failure puts it back.
* **Killed runs.** Every partial and old directory is locked (``flock``) by the process that
  made it for as long as that process lives; one that nobody holds was left by a run that was
  killed (SIGKILL, a power cut): :func:`stale_partials`. The next run into that place names
  them in its error, and ``--force`` removes them after its own output is in place.
* **Signals.** Creating, cleaning up and committing run inside
  :func:`wmr.outputs.interrupts.deferred`: SIGINT, SIGTERM or SIGHUP cannot stop them half-way.
* **File-system faults** (no space, quota, read-only, name too long, I/O error), at any point,
  are a one-line ConfigError naming the path (exit status 2), with the disk as it was.
"""

from __future__ import annotations

import errno
import os
import shutil
import tempfile
from pathlib import Path

from wmr import _validate as V
from wmr.errors import ConfigError, OutputExistsError
from wmr.outputs import interrupts
from wmr.outputs.pathnames import display_path, is_fs_error

try:
    import fcntl
except ImportError:  # Windows: no flock; every partial directory counts as held (never stale)
    fcntl = None

PARTIAL = ".partial-"
OLD = ".old-"
# Bytes the temporary names add to the target's name: "." + ".partial-" + 8 random characters.
TEMP_OVERHEAD = 1 + max(len(PARTIAL), len(OLD)) + 8
# Room kept below PATH_MAX for the files written inside the output directory.
FILE_ROOM = 64
#: Targets committed by this process, in order (the CLI says what was written when a signal
#: arrives after a commit).
COMMITTED: list[Path] = []


def _q(path: str | Path) -> str:
    """A path quoted for a message (abbreviated beyond 160 characters)."""
    return V.show(str(path), 160)


# --- stale partial directories ----------------------------------------------------------------


def _temp_prefixes(target: Path) -> tuple[str, str]:
    return f".{target.name}{PARTIAL}", f".{target.name}{OLD}"


def _lock(path: Path) -> int | None:
    """An fd of directory ``path`` holding its exclusive flock; None if another process holds
    it, or the directory cannot be opened or locked (never judged stale then)."""
    if fcntl is None:
        return None
    try:
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0))
    except OSError:
        return None
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:  # held (EWOULDBLOCK), or no locks on this file system (ENOLCK, ...)
        os.close(fd)
        return None
    return fd


def _stale(target: Path) -> list[tuple[Path, int]]:
    """(path, locked fd) of every unheld ``.NAME.partial-*`` / ``.NAME.old-*`` beside target."""
    prefixes = _temp_prefixes(target)
    try:
        entries = sorted(
            e.name
            for e in os.scandir(target.parent)
            if e.name.startswith(prefixes) and e.is_dir(follow_symlinks=False)
        )
    except OSError:
        return []
    out = []
    for name in entries:
        fd = _lock(target.parent / name)
        if fd is not None:
            out.append((target.parent / name, fd))
    return out


def stale_partials(target: str | Path) -> list[Path]:
    """The temporary directories beside ``target`` that a killed run left behind (nobody holds
    their lock). Changes nothing on disk."""
    found = _stale(Path(os.path.abspath(target)))
    for _, fd in found:
        os.close(fd)
    return [p for p, _ in found]


def _remove_stale(target: Path) -> None:
    for path, fd in _stale(target):  # removed while locked: no other run can take it meanwhile
        try:
            shutil.rmtree(path, ignore_errors=True)
        finally:
            os.close(fd)


def _describe(paths: list[Path], target: Path) -> str:
    parts = []
    for p in paths:
        keeps = p.name.startswith(f".{target.name}{OLD}") and (p / target.name).exists()
        parts.append(_q(display_path(p)) + (" (holds the previous output)" if keeps else ""))
    return ", ".join(parts)


# --- checking ---------------------------------------------------------------------------------


def _limits(where: Path) -> tuple[int, int]:
    """(NAME_MAX, PATH_MAX) in bytes of the file system holding ``where``."""

    def conf(key: str, default: int) -> int:
        try:
            value = os.pathconf(where, key)
        except (OSError, ValueError, AttributeError):
            return default
        return value if value and value > 0 else default

    return conf("PC_NAME_MAX", 255), conf("PC_PATH_MAX", 4096)


def _check_names(out: Path, where: Path) -> None:
    """Every component of ``out`` below the existing ``where`` fits NAME_MAX, and out's own
    name leaves room for the temporary names beside it."""
    name_max = _limits(where)[0]
    for part in out.relative_to(where).parts:
        n = len(os.fsencode(part))
        if n > name_max:
            raise ConfigError(
                f"out: the name {V.show(part)} is {n} bytes long; the file system allows {name_max}"
            )
    n = len(os.fsencode(out.name))
    if n + TEMP_OVERHEAD > name_max:
        raise ConfigError(
            f"out: the name {V.show(out.name)} is {n} bytes long; at most "
            f"{name_max - TEMP_OVERHEAD} fit (the output is written into "
            f"'.NAME{PARTIAL}XXXXXXXX' beside it first)"
        )


def check_output(out: str | Path, force: bool) -> Path:
    """Validate the output directory ``out``; return it as an absolute, normalized Path.

    Nothing is changed on disk (whether the directory can be created is probed with a
    temporary directory, removed at once). Raises OutputExistsError if ``out`` exists and is
    not empty, or if killed runs left temporary directories beside it
    (:func:`stale_partials`), and ``force`` is false; ConfigError if ``out`` is empty, a file
    or a symbolic link, the current directory or one of its parents, the home directory (with
    ``force``), has a name the file system cannot hold, or cannot be created.
    """
    text = str(out)
    if not text.strip():
        raise ConfigError("out: must not be empty (give a directory)")
    shown = _q(text)
    if "\0" in text:
        raise ConfigError(f"out: {shown} contains a NUL character")
    out = Path(os.path.abspath(out))  # absolute, "a/../b" -> "b" (no stray "a" is created)
    name_max, path_max = _limits(Path(out.anchor))
    if len(os.fsencode(str(out))) + TEMP_OVERHEAD + FILE_ROOM > path_max:  # before any stat
        raise ConfigError(
            f"out: {shown} is {len(os.fsencode(str(out)))} bytes long; at most "
            f"{path_max - TEMP_OVERHEAD - FILE_ROOM} fit (PATH_MAX {path_max})"
        )
    for part in out.parts[1:]:  # before any stat too, which would fail on such a name
        if len(os.fsencode(part)) > name_max:
            raise ConfigError(
                f"out: the name {V.show(part)} is {len(os.fsencode(part))} bytes "
                f"long; the file system allows {name_max}"
            )
    try:
        return _check_output(out, shown, force)
    except OutputExistsError:  # a FileExistsError, hence an OSError: not a file-system fault
        raise
    except OSError as exc:  # a component too long, a loop of links, a directory we may not list
        raise ConfigError(f"out: cannot use {shown}: {exc.strerror or exc}") from None


def _check_output(out: Path, shown: str, force: bool) -> Path:
    try:
        resolved = out.resolve()
    except RuntimeError as exc:  # a symbolic-link loop (Python < 3.13)
        raise ConfigError(f"out: cannot resolve {shown}: {exc}") from None
    cwd = Path.cwd().resolve()
    if resolved == cwd or resolved in cwd.parents:
        raise ConfigError(
            f"out: {shown} must not be the current directory or one of its "
            f"parents (give a new or empty subdirectory)"
        )
    if out.is_symlink():
        raise ConfigError(f"out: {shown} is a symbolic link (give the real path)")
    nonempty = False
    if out.exists():
        if not out.is_dir():
            raise ConfigError(f"out: {shown} exists and is not a directory")
        nonempty = any(out.iterdir())
        if nonempty and force:
            home = Path.home().resolve()
            if resolved == home or resolved in home.parents:
                raise ConfigError(f"out: refusing to replace {shown}: it contains {str(home)!r}")
        where = out.parent  # the temporary directory is made beside out
    else:
        where = out.parent
        while not where.exists() and not where.is_symlink():
            where = where.parent
    if not where.is_dir():
        raise ConfigError(f"out: cannot create {shown}: {str(where)!r} is not a directory")
    _check_names(out, where if not out.exists() else out.parent)
    try:  # os.access says yes to root on /proc and friends: try it
        os.rmdir(tempfile.mkdtemp(prefix=".wmr-probe-", dir=where))
    except OSError as exc:
        raise ConfigError(
            f"out: cannot create {shown} in {str(where)!r}: {exc.strerror or exc}"
        ) from None
    stale = stale_partials(out)
    if not force and (nonempty or stale):
        left = ""
        if stale:
            many = len(stale) > 1
            left = (
                f"{'runs that were' if many else 'a run that was'} killed left "
                f"{_describe(stale, out)} beside it"
            )
            fix = "remove them" if many else "remove it"
        if nonempty and stale:
            msg = (
                f"{shown} exists and is not empty, and {left}; pass --force to overwrite it "
                f"and {fix}"
            )
        elif nonempty:
            msg = f"{shown} exists and is not empty; pass --force to overwrite it"
        else:
            msg = f"{shown}: {left}; pass --force to {fix}"
        raise OutputExistsError(f"out: {msg}")
    return out


# --- writing ----------------------------------------------------------------------------------


def _make_locked_dir(parent: Path, prefix: str) -> tuple[Path, int | None]:
    """A new directory ``parent/prefixXXXXXXXX`` and an fd holding its flock (None where the
    file system has no locks). If a concurrent run, scanning for stale directories, grabbed
    the lock in the instant between mkdir and flock, that directory is dropped and another
    made."""
    for _ in range(8):
        path = Path(tempfile.mkdtemp(prefix=prefix, dir=parent))
        if fcntl is None:
            return path, None
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0))
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            return path, fd
        except BlockingIOError:
            os.close(fd)
            try:
                path.rmdir()
            except OSError:
                pass
        except OSError:  # no flock here (ENOLCK): an unlocked directory still works
            return path, fd
    raise ConfigError(
        f"out: cannot create a temporary directory in {_q(parent)}: its lock is taken"
    )


def _close(fd: int | None) -> None:
    if fd is not None:
        try:
            os.close(fd)
        except OSError:
            pass


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


class OutputDir:
    """Context manager: yields a fresh temporary directory beside ``target``; on a clean exit
    renames it into place (see the module docstring: without ``force`` a ``target`` that
    another process filled meanwhile is not replaced, OutputExistsError), on any exception
    deletes it (and any parent directories it had to create), leaving the disk as it was. Call
    :func:`check_output` first. Failures of the file system itself (creating the directory,
    writing into it, renaming it into place) are ConfigError naming the path."""

    def __init__(self, target: str | Path, force: bool = False):
        self.target = Path(os.path.abspath(target))
        self.force = bool(force)
        self.tmp: Path | None = None
        self._fd: int | None = None
        self._made: list[Path] = []

    def __enter__(self) -> Path:
        try:
            with interrupts.deferred():
                self._create()
        except BaseException:  # also a signal held during _create, raised as it ended
            with interrupts.deferred():
                self._discard()
            raise
        return self.tmp

    def _create(self) -> None:
        parent = self.target.parent
        p = parent
        while not p.exists():
            self._made.append(p)  # deepest first
            p = p.parent
        try:
            parent.mkdir(parents=True, exist_ok=True)
            self.tmp, self._fd = _make_locked_dir(parent, _temp_prefixes(self.target)[0])
        except OSError as exc:
            raise ConfigError(
                f"out: cannot create {_q(self.target)}: {exc.strerror or exc}"
            ) from None

    def _discard(self) -> None:
        if self.tmp is not None:
            shutil.rmtree(self.tmp, ignore_errors=True)
            self.tmp = None
        _close(self._fd)
        self._fd = None
        for p in self._made:
            try:
                p.rmdir()
            except OSError:
                break
        self._made = []

    def __exit__(self, exc_type, exc, tb) -> None:
        assert self.tmp is not None
        if exc_type is not None:
            where = self._where(exc) if is_fs_error(exc) else None
            with interrupts.deferred():
                self._discard()
            if where is not None:
                raise ConfigError(f"out: cannot write {where}: {exc.strerror or exc}") from None
            return
        with interrupts.deferred():
            self._commit()

    def _where(self, exc: OSError) -> str:
        """The file that ``exc`` names, as it would have been called in the target."""
        name = os.fsdecode(exc.filename) if exc.filename is not None else ""
        tmp = str(self.tmp)
        if name == tmp or name.startswith(tmp + os.sep):
            return _q(str(self.target) + name[len(tmp) :])
        return _q(name or self.target)

    def _commit(self) -> None:
        target = self.target
        moved: list[tuple[Path, int | None]] = []  # previous outputs moved aside (--force)
        try:
            os.chmod(self.tmp, 0o777 & ~_umask())  # mkdtemp makes it 0700
            for attempt in range(3):
                if self.force and (target.exists() or target.is_symlink()):
                    old, fd = _make_locked_dir(target.parent, _temp_prefixes(target)[1])
                    moved.append((old, fd))
                    os.replace(target, old / target.name)
                try:
                    os.replace(self.tmp, target)  # fails on a non-empty directory
                    break
                except OSError as exc:
                    if self.force and attempt < 2 and exc.errno in (errno.ENOTEMPTY, errno.EEXIST):
                        continue  # a run without --force got in between: set it aside too
                    raise
        except OSError as exc:
            kept = ""
            if moved and not target.exists():
                first = moved[0][0] / target.name  # the output that was there before
                try:
                    os.replace(first, target)
                except OSError:
                    kept = f"; the previous output is in {_q(first)}"
            for i, (old, fd) in enumerate(moved):
                if not (kept and i == 0):
                    shutil.rmtree(old, ignore_errors=True)
                _close(fd)
            self._discard()
            if exc.errno in (errno.ENOTEMPTY, errno.EEXIST) and not self.force:
                raise OutputExistsError(
                    f"out: {_q(display_path(target))} exists and is not "
                    f"empty (another run wrote it meanwhile); pass --force "
                    f"to overwrite it"
                ) from None
            raise ConfigError(
                f"out: cannot write {_q(target)}: {exc.strerror or exc}{kept}"
            ) from None
        _close(self._fd)
        self._fd, self.tmp, self._made = None, None, []
        COMMITTED.append(target)
        for old, fd in moved:
            shutil.rmtree(old, ignore_errors=True)
            _close(fd)
        if self.force:
            _remove_stale(target)

"""Registries of observers, tracking laws and controllers: built-ins and user plug-ins alike.

A scenario names a component by a built-in name (``observer.kind = "dob"``) or by
``"package.module:ClassName"``; both resolve through one :class:`Registry` per seam, so a
user class is found, checked and built exactly as a built-in is. Plug-in modules are imported
from the scenario's ``plugin_path`` (by default the directory of its TOML file) and, when not
found there, from ``sys.path`` (installed packages; a script's or notebook's directory).

A plug-in that cannot be imported, does not fit its protocol or rejects its parameters is a
:class:`~wmr.errors.PluginError` naming the field, the plug-in and what is wrong, raised when
the controller is built (before the first step). During a run, an observer or tracking-law
plug-in that raises or returns anything but finite numbers is one too (:class:`Checked`); the
loop checks a controller's torques itself (:mod:`wmr.loop`), with the same test of what a
number is (:func:`real`). Those value checks live in :mod:`wmr.control.plugin_values` and are
importable from here as well (:data:`FAULTS`, :data:`RETURNS`, :class:`Checked`,
:func:`real`, :func:`numbers`).

"Raises" means any of :data:`FAULTS`: an exception, or ``sys.exit()`` (a SystemExit, which
is no Exception: uncaught, it would end ``wmr`` with the plug-in's exit code and no word).
"""

from __future__ import annotations

import importlib
import importlib.machinery
import inspect
import os
import re
import sys
from collections.abc import Callable, Iterable, Mapping
from pathlib import Path

# the value checks of plug-in calls (wmr.control.plugin_values); FAULTS, RETURNS, Checked, real and
# numbers are documented names of this module too (wmr.loop imports FAULTS from here)
from wmr.control.plugin_values import (  # noqa: F401  (re-exported: real, numbers)
    FAULTS,
    RETURNS,
    Checked,
    fault_line,
    numbers,
    real,
)
from wmr.errors import ConfigError, PluginError

#: ``package.module:ClassName`` (the class may be nested: ``module:Outer.Inner``).
PLUGIN_SPEC = re.compile(r"^[A-Za-z_]\w*(\.[A-Za-z_]\w*)*:[A-Za-z_]\w*(\.[A-Za-z_]\w*)*$")


def is_plugin(spec: object) -> bool:
    """Whether ``spec`` has the form ``"package.module:ClassName"``."""
    return isinstance(spec, str) and PLUGIN_SPEC.fullmatch(spec) is not None  # ($: "\n" too)


def freeze(value):
    """``value`` (TOML scalars, lists, tables) as hashable, immutable data: lists -> tuples,
    tables -> tuples of ``(key, value)`` pairs sorted by key."""
    if isinstance(value, Mapping):
        return tuple(sorted((str(k), freeze(v)) for k, v in value.items()))
    if isinstance(value, (list, tuple)):
        return tuple(freeze(v) for v in value)
    return value


def thaw(value):
    """The inverse of :func:`freeze` for a params table: ``((k, v), ...)`` -> dict (nested
    tuples of pairs stay tuples: plug-in params are flat tables of numbers and lists)."""
    return {k: v for k, v in value}


def channel_params(params: Mapping, channel: int) -> dict:
    """``params`` for channel ``channel`` (0 = v, 1 = omega): a two-element list or tuple
    ``[v, omega]`` is split; every other value passes as it is."""
    return {
        k: (v[channel] if isinstance(v, (list, tuple)) and len(v) == 2 else v)
        for k, v in params.items()
    }


#: Plug-in modules this module imported from a plugin_path directory: top-level name -> (file,
#: :func:`_stamp`). Only these are ever re-imported (edited, or another directory's module of
#: the same name); a module that came from sys.path is never replaced.
_LOADED: dict[str, tuple[str, dict[str, int]]] = {}


def _origin(spec) -> str | None:
    """The file (or package directory) a module spec loads from."""
    if spec is None:
        return None
    if spec.submodule_search_locations and not spec.origin:  # a namespace package
        return str(list(spec.submodule_search_locations)[0])
    return spec.origin


def _mtime(path: str | None) -> int:
    try:
        return os.stat(path).st_mtime_ns if path else 0
    except OSError:
        return 0


def _modules_of(top: str) -> list[str]:
    """The names in sys.modules of ``top`` and its submodules."""
    return [n for n in list(sys.modules) if n == top or n.startswith(top + ".")]


def _stamp(top: str) -> dict[str, int]:
    """Each imported module of ``top`` (a package's submodules too) -> its file's modification
    time [ns]: an edit of any of their files changes it."""
    return {n: _mtime(_origin(getattr(sys.modules[n], "__spec__", None))) for n in _modules_of(top)}


def _unchanged(top: str, stamp: dict[str, int]) -> bool:
    """Every module of ``stamp`` still imported, from an unedited file. A submodule imported
    since (by the plug-in's own code, after it was loaded) is no edit."""
    now = _stamp(top)
    return all(now.get(n) == t for n, t in stamp.items())


def _forget(top: str) -> None:
    for name in _modules_of(top):
        del sys.modules[name]


def _import(module: str, path: Iterable[str]):
    """Import ``module``: from the directories ``path`` (a scenario's ``plugin_path``) when its
    top-level package is there, else from ``sys.path``.

    The scenario's own directories come first, so that a plug-in beside its TOML is the one
    that runs even if an installed module has the same name, and a module of the same name in
    another scenario's directory (or an edited file) is imported anew rather than served from
    the cache. A clash with an already imported module of sys.path (``signal.py`` beside the
    TOML) is a PluginError-worthy ImportError, not a silent substitution.
    """
    top = module.partition(".")[0]
    dirs = [str(Path(p).resolve()) for p in path]
    spec = importlib.machinery.PathFinder.find_spec(top, dirs) if dirs else None
    if spec is None:
        return importlib.import_module(module)  # sys.path: installed packages, a script's dir
    origin = _origin(spec)
    cached = sys.modules.get(top)
    if cached is not None:
        had = _origin(getattr(cached, "__spec__", None)) or getattr(cached, "__file__", None)
        if top not in _LOADED and had == origin:
            return importlib.import_module(module)  # the very file, not ours: never replaced
        ours = _LOADED.get(top)
        if had == origin and ours and ours[0] == origin and _unchanged(top, ours[1]):
            obj = importlib.import_module(module)
            _LOADED[top] = (origin, _stamp(top))  # with a submodule imported just now
            return obj
        if top not in _LOADED and had != origin:
            raise ImportError(
                f"a module {top!r} is already imported from {had or 'built-in'}; rename {origin}"
            )
        _forget(top)  # ours, and edited since or from another directory: import it anew
    importlib.invalidate_caches()  # a file written since the directory was last listed
    sys.path[:0] = dirs  # during the import: the plug-in's own imports of its siblings
    try:
        obj = importlib.import_module(module)
    finally:
        for p in dirs:
            try:
                sys.path.remove(p)
            except ValueError:
                pass
    _LOADED[top] = (origin, _stamp(top))
    return obj


def load_object(spec: str, where: str, path: Iterable[str] = ()):
    """Import ``"package.module:Name"`` -> the object, searching the directories ``path``
    first, then sys.path (:func:`_import`)."""
    module, _, qual = spec.partition(":")
    path = tuple(path)
    searched = (
        f"searched {', '.join(map(repr, path))} and sys.path" if path else "searched sys.path"
    )
    try:
        obj = _import(module, path)
    except ModuleNotFoundError as exc:
        if exc.name is not None and (module == exc.name or module.startswith(exc.name + ".")):
            raise PluginError(
                f"{where}: {spec!r}: no module named {exc.name!r} ({searched})"
            ) from None
        # the plug-in module itself imports something that is missing
        raise PluginError(f"{where}: {spec!r}: importing {module!r} failed: {exc}") from None
    except FAULTS as exc:  # the module raised (or exited) while being imported, or a clash
        raise PluginError(
            f"{where}: {spec!r}: importing {module!r} raised {type(exc).__name__}: "
            f"{fault_line(exc)}"
        ) from None
    for part in qual.split("."):
        try:
            obj = getattr(obj, part)
        except AttributeError:
            found = getattr(obj, "__file__", None)
            raise PluginError(
                f"{where}: {spec!r}: {module!r}"
                f"{f' ({found})' if found else ''} has no attribute "
                f"{part!r}"
            ) from None
    return obj


def check_methods(obj, methods: Mapping[str, int], where: str, label: str) -> None:
    """``obj`` (a class or instance) has callable ``methods`` accepting the given number of
    positional arguments (besides self); PluginError naming the first misfit otherwise."""
    for name, nargs in methods.items():
        fn = getattr(obj, name, None)
        if fn is None or not callable(fn):
            raise PluginError(
                f"{where}: {label} has no method {name}() (the protocol needs "
                f"{', '.join(f'{m}()' for m in methods)})"
            )
        try:
            sig = inspect.signature(fn)
        except (TypeError, ValueError):  # a builtin without a signature: trust it
            continue
        params = list(sig.parameters.values())
        if isinstance(obj, type) and not isinstance(
            inspect.getattr_static(obj, name), (staticmethod, classmethod)
        ):
            params = params[1:]  # self
        try:
            inspect.Signature(params).bind(*range(nargs))
        except TypeError:
            raise PluginError(
                f"{where}: {label}: {name}{sig} does not accept {nargs} "
                f"positional argument{'s' if nargs != 1 else ''} (the protocol "
                f"calls {name}() with {nargs})"
            ) from None


class Registry:
    """Named factories of one seam (``field`` is the scenario field that selects them).

    ``factory(**kwargs)`` builds the component; ``methods`` is the protocol a built component
    must satisfy (method name -> positional argument count), checked for plug-ins; ``returns``
    (default: :data:`RETURNS` of the field) what its methods must return: a plug-in of such a
    seam is built wrapped in :class:`Checked`.
    """

    def __init__(
        self, field: str, methods: Mapping[str, int], returns: Mapping[str, int] | None = None
    ):
        self.field = field
        self.methods = dict(methods)
        self.returns = dict(RETURNS.get(field, {}) if returns is None else returns)
        self._builtins: dict[str, Callable] = {}

    def register(self, name: str, factory: Callable | None = None):
        """Register ``factory`` under ``name``; usable as a decorator."""

        def add(f):
            if name in self._builtins:
                raise ValueError(f"{self.field}: {name!r} is registered twice")
            self._builtins[name] = f
            return f

        return add if factory is None else add(factory)

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(self._builtins)

    def choices(self) -> str:
        return ", ".join(repr(n) for n in self._builtins) + " or 'package.module:ClassName'"

    def check_spec(self, spec: object) -> str:
        """``spec`` is a built-in name or a plug-in path (not imported); ConfigError otherwise."""
        if isinstance(spec, str) and (spec in self._builtins or is_plugin(spec)):
            return spec
        raise ConfigError(f"{self.field}: {spec!r} is not one of {self.choices()}")

    def factory(self, spec: str, path: Iterable[str] = ()) -> Callable:
        """The factory of ``spec``: a built-in, or the imported plug-in class."""
        self.check_spec(spec)
        if spec in self._builtins:
            return self._builtins[spec]
        obj = load_object(spec, self.field, path)
        if not callable(obj):
            raise PluginError(f"{self.field}: {spec!r} is a {type(obj).__name__}, not a class")
        if isinstance(obj, type):
            if inspect.isabstract(obj):
                missing = ", ".join(f"{m}()" for m in sorted(obj.__abstractmethods__))
                raise PluginError(
                    f"{self.field}: {spec!r} does not implement {missing} "
                    f"(abstract in its base class)"
                )
            check_methods(obj, self.methods, self.field, repr(spec))
        return obj

    def build(self, spec: str, kwargs: Mapping, path: Iterable[str] = (), label: str = ""):
        """Build ``spec`` with ``kwargs``; a plug-in that rejects them, or whose instance
        misses the protocol, is a PluginError naming it. A plug-in of a seam with
        :attr:`returns` comes wrapped in :class:`Checked`."""
        make = self.factory(spec, path)
        if spec in self._builtins:
            return make(**kwargs)
        try:
            obj = make(**kwargs)
        except ConfigError as exc:
            raise PluginError(
                f"{self.field}: {spec!r}{label} rejects its params: {fault_line(exc)}"
            ) from None
        except FAULTS as exc:  # sys.exit() in __init__ too
            raise PluginError(
                f"{self.field}: {spec!r}{label} rejects its params "
                f"{dict(kwargs)!r}: {type(exc).__name__}: {fault_line(exc)}"
            ) from None
        check_methods(obj, self.methods, self.field, repr(spec))
        if self.returns:
            return Checked(obj, self.returns, f"{self.field}: {spec!r}{label}")
        return obj

"""Registries of observers, tracking laws and controllers: built-ins and user plug-ins alike.

A scenario names a component by a built-in name (``observer.kind = "dob"``) or by
``"package.module:ClassName"``; both resolve through one :class:`Registry` per seam, so a
user class is found, checked and built exactly as a built-in is. Plug-in modules are imported
from ``sys.path``, the current directory and the scenario's ``plugin_path`` (by default the
directory of its TOML file).

A plug-in that cannot be imported, does not fit its protocol or rejects its parameters is a
:class:`~wmr.errors.PluginError` naming the field and what is wrong, raised when the scenario
is built (before anything is written).
"""

from __future__ import annotations

import importlib
import inspect
import re
import sys
from collections.abc import Callable, Iterable, Mapping

from wmr.errors import ConfigError, PluginError

#: ``package.module:ClassName`` (the class may be nested: ``module:Outer.Inner``).
PLUGIN_SPEC = re.compile(r"^[A-Za-z_]\w*(\.[A-Za-z_]\w*)*:[A-Za-z_]\w*(\.[A-Za-z_]\w*)*$")


def is_plugin(spec: object) -> bool:
    """Whether ``spec`` has the form ``"package.module:ClassName"``."""
    return isinstance(spec, str) and PLUGIN_SPEC.match(spec) is not None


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
    return {k: (v[channel] if isinstance(v, (list, tuple)) and len(v) == 2 else v)
            for k, v in params.items()}


def _import(module: str, path: Iterable[str]):
    try:
        return importlib.import_module(module)
    except ModuleNotFoundError as exc:
        if exc.name is None or not (module == exc.name or module.startswith(exc.name + ".")):
            raise  # the plug-in itself imports something missing: reported by the caller
    extra = [p for p in path if p not in sys.path]
    if not extra:
        return importlib.import_module(module)
    sys.path[:0] = extra
    try:
        return importlib.import_module(module)
    finally:
        for p in extra:
            try:
                sys.path.remove(p)
            except ValueError:
                pass


def load_object(spec: str, where: str, path: Iterable[str] = ()):
    """Import ``"package.module:Name"`` -> the object, searching ``path`` after sys.path."""
    module, _, qual = spec.partition(":")
    search = [".", *path]
    try:
        obj = _import(module, search)
    except ModuleNotFoundError as exc:
        raise PluginError(f"{where}: {spec!r}: cannot import module {module!r} "
                          f"({exc}; searched sys.path, the current directory"
                          f"{' and ' + ', '.join(map(repr, path)) if path else ''})") from None
    except Exception as exc:  # the plug-in module raised while being imported
        raise PluginError(f"{where}: {spec!r}: importing {module!r} raised "
                          f"{type(exc).__name__}: {exc}") from None
    for part in qual.split("."):
        try:
            obj = getattr(obj, part)
        except AttributeError:
            raise PluginError(f"{where}: {spec!r}: module {module!r} has no attribute "
                              f"{qual!r}") from None
    return obj


def check_methods(obj, methods: Mapping[str, int], where: str, label: str) -> None:
    """``obj`` (a class or instance) has callable ``methods`` accepting the given number of
    positional arguments (besides self); PluginError naming the first misfit otherwise."""
    for name, nargs in methods.items():
        fn = getattr(obj, name, None)
        if fn is None or not callable(fn):
            raise PluginError(f"{where}: {label} has no method {name}() (the protocol needs "
                              f"{', '.join(f'{m}()' for m in methods)})")
        try:
            sig = inspect.signature(fn)
        except (TypeError, ValueError):  # a builtin without a signature: trust it
            continue
        params = list(sig.parameters.values())
        if isinstance(obj, type) and not isinstance(inspect.getattr_static(obj, name),
                                                   (staticmethod, classmethod)):
            params = params[1:]  # self
        try:
            inspect.Signature(params).bind(*range(nargs))
        except TypeError:
            raise PluginError(f"{where}: {label}.{name}{sig} does not accept {nargs} "
                              f"positional argument{'s' if nargs != 1 else ''}") from None


class Registry:
    """Named factories of one seam (``field`` is the scenario field that selects them).

    ``factory(**kwargs)`` builds the component; ``methods`` is the protocol a built component
    must satisfy (method name -> positional argument count), checked for plug-ins.
    """

    def __init__(self, field: str, methods: Mapping[str, int]):
        self.field = field
        self.methods = dict(methods)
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
            check_methods(obj, self.methods, self.field, repr(spec))
        return obj

    def build(self, spec: str, kwargs: Mapping, path: Iterable[str] = (), label: str = ""):
        """Build ``spec`` with ``kwargs``; a plug-in that rejects them, or whose instance
        misses the protocol, is a PluginError naming it."""
        make = self.factory(spec, path)
        if spec in self._builtins:
            return make(**kwargs)
        try:
            obj = make(**kwargs)
        except ConfigError as exc:
            raise PluginError(f"{self.field}: {spec!r}{label} rejects its params: {exc}") from None
        except Exception as exc:
            raise PluginError(f"{self.field}: {spec!r}{label} rejects its params "
                              f"{dict(kwargs)!r}: {type(exc).__name__}: {exc}") from None
        check_methods(obj, self.methods, self.field, repr(spec))
        return obj

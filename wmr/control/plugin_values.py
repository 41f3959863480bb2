"""What a plug-in's calls may do: the faults that end one (:data:`FAULTS`), the one test of what
a plug-in may return as a number (:func:`real`, :func:`numbers`), and the checked wrapper of a
plug-in instance (:class:`Checked`) that turns a fault or a return that is not finite numbers
into a :class:`~wmr.errors.PluginError` naming the field, the plug-in and the method.

The registries (:mod:`wmr.control.plugins`) build plug-ins wrapped in :class:`Checked`; the loop
checks a controller's torques itself (:mod:`wmr.loop`, :mod:`wmr.control.checks`), with the same
test of what a number is. Nothing here imports :mod:`wmr.control.plugins` (which imports this).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from itertools import islice
from numbers import Real

from wmr._validate import show
from wmr.errors import PluginError, WmrError, one_line

#: What a call of user code may raise that ends it as a PluginError: any exception, and
#: SystemExit (``sys.exit()`` in a plug-in is a fault of the plug-in, not the end of wmr).
#: Not KeyboardInterrupt: Ctrl-C and the signals of :mod:`wmr.outputs.interrupts` (an Interrupted is
#: one) must reach the command's interrupt handling, whichever code was running. Not
#: GeneratorExit: it is Python's protocol for closing a generator, not a failure nor a request
#: to exit; the loop is itself a generator (:func:`wmr.loop.steps`) that the environments and
#: :func:`wmr.loop.run` close, and a handler that turned GeneratorExit into a PluginError would
#: break that closing wherever a ``yield`` came inside it. No ordinary call of a plug-in lets
#: one out (a generator's close() consumes it); only a deliberate ``raise GeneratorExit``.
FAULTS = (Exception, SystemExit)


def what(exc: BaseException) -> str:
    """What ``exc`` says, for a message: its str(), but a SystemExit as the call that raised
    it, ``sys.exit(3)`` (its str() is the bare exit code, ``3``, or nothing for ``sys.exit()``;
    the code quoted as :func:`shown` quotes a return)."""
    if isinstance(exc, SystemExit):
        return "sys.exit()" if exc.code is None else f"sys.exit({shown(exc.code)})"
    return str(exc)


def fault_line(exc: BaseException) -> str:
    """``exc``'s message (:func:`what`) on one line (an error line must not break), at most
    300 chars."""
    return one_line(what(exc), 300)


def shown(value: object) -> str:
    """``value`` as a message quotes what a plug-in returned: its repr, cut to 100 characters
    (a list of a million floats is no error line); an integer too long for repr() by name."""
    try:
        return show(value, 100)
    except ValueError:  # repr() of a container holding an int of > 4300 digits
        return f"a {type(value).__name__}"


#: What a plug-in's methods must return, per seam (method -> how many finite numbers); the
#: calls of a plug-in built by a registry of such a seam are checked (:class:`Checked`).
#: ``controller.kind`` is not here: the loop checks a controller's torques itself.
RETURNS: dict[str, dict[str, int]] = {
    "observer.kind": {"reset": 0, "estimate": 1, "update": 0, "step": 1},
    "controller.law": {"__call__": 2},
}


#: The types found to be real numbers (:func:`real`). Testing a value against the
#: numbers.Real ABC costs ~1 us (measured: 15 times an isinstance of float), a set lookup of
#: its type a fraction of that; and a type once registered with an ABC cannot be unregistered,
#: so a type found real stays real.
_REAL_TYPES: set[type] = {float, int}
#: Containers whose items a pair unpacks into but that hold no pair of numbers: text and
#: bytes (``b"ab"`` would unpack into 97, 98), mappings (their keys) and unordered sets.
_NOT_PAIRS = (str, bytes, bytearray, memoryview, dict, set, frozenset)


def real(value) -> float:
    """``value`` as a Python float if it is a real number, TypeError otherwise: the one test of
    what a plug-in may return as a number (a controller's torques, an observer's estimate, a
    tracking law's commands). Numbers: what :class:`numbers.Real` admits (int, float,
    Fraction, numpy's integer and floating scalars). Not numbers: a bool or ``numpy.bool_`` (a
    comparison's result, not a value: ``True`` is no torque), strings and bytes however they
    read (``"0.25"``: float() would parse it), None, complex numbers (numpy's too, even with a
    zero imaginary part), arrays of any shape (a 0-d one too: one rule for every return, the
    controller's torques have always been held to it). OverflowError: an integer beyond the
    float range. Two identity or set tests for a float or a known type (the per-step path)."""
    t = type(value)
    if t is float:
        return value
    if t in _REAL_TYPES:
        return float(value)
    if isinstance(value, Real) and not isinstance(value, bool):
        _REAL_TYPES.add(t)
        return float(value)
    raise TypeError(f"{t.__name__} is not a real number")


def numbers(out, n: int):
    """``out`` as ``n`` real numbers (:func:`real`): for n = 1 one float, else a tuple of
    floats from a sequence of exactly ``n`` (a tuple, a list, a 1-d array; never text, bytes,
    a mapping or a set). TypeError, ValueError or OverflowError for anything else; an endless
    iterator is refused after ``n + 1`` items, not read forever."""
    if n == 1:
        return real(out)
    t = type(out)
    if t is not tuple and t is not list and isinstance(out, _NOT_PAIRS):  # tuple: one test
        raise TypeError(f"{t.__name__} is not {n} numbers")
    if n == 2:  # the per-step case (torques, a law's commands): unpacking reads 3 items at most
        a, b = out
        return real(a), real(b)
    values = tuple(islice(out, n + 1))
    if len(values) != n:
        raise ValueError(f"{len(values)} values, not {n}")
    return tuple(map(real, values))


def _finite(out, n: int, where: str, name: str):
    """``out`` as ``n`` finite floats (one float for n = 1), or PluginError saying what it is."""
    try:
        values = numbers(out, n)
    except (TypeError, ValueError, OverflowError):
        want = "a number" if n == 1 else f"{n} numbers"
        raise PluginError(f"{where}: {name}() returned {shown(out)}; expected {want}") from None
    # x - x == 0.0 is False for NaN and +-inf only: cheaper than math.isfinite (a call)
    if n == 1:
        finite = values - values == 0.0
    elif n == 2:  # a law's commands, once per step: no generator
        a, b = values
        finite = a - a == 0.0 and b - b == 0.0
    else:
        finite = all(math.isfinite(v) for v in values)
    if not finite:
        raise PluginError(f"{where}: {name}() returned a non-finite value {shown(out)}")
    return values


def _guard(fn: Callable, n: int, where: str, name: str) -> Callable:
    def call(*args):
        try:
            out = fn(*args)
        except WmrError:
            raise
        except FAULTS as exc:
            raise PluginError(
                f"{where}: {name}() raised {type(exc).__name__}: {fault_line(exc)}"
            ) from exc
        return _finite(out, n, where, name) if n else out

    return call


class Checked:
    """A plug-in instance whose protocol calls are checked: an exception it raises, or a
    return that is not ``n`` finite numbers (:data:`RETURNS`), becomes a PluginError naming
    the field, the plug-in and the method, so that nothing it computes can reach the plant as
    a NaN. Other attributes are the plug-in's (read through). Costs one Python call per
    checked method call (the built-ins are never wrapped)."""

    def __init__(self, obj, returns: Mapping[str, int], where: str):
        self.__dict__["wrapped"] = obj
        for name, n in returns.items():
            fn = getattr(obj, name, None)
            if fn is not None:  # optional methods (Observer.step) stay absent when absent
                self.__dict__[name] = _guard(fn, n, where, name)

    def __getattr__(self, name):
        return getattr(self.__dict__["wrapped"], name)

    def __call__(self, *args):
        return self.__dict__["__call__"](*args)

    def __repr__(self) -> str:
        return f"Checked({self.__dict__['wrapped']!r})"

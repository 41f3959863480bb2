"""The texts of a sweep's values: grid lists (``--grid KEY=V1,V2,...``) and distributions
(``--sample KEY=DIST``).

Values are TOML literals (``10``, ``2.5e-3``, ``inf``, ``"dob"``, ``[1.0, 2.0]``); a bare word
(``dob``) is a string. ``inf`` and ``-inf`` are values wherever the field takes them (its own
validation decides: ``actuator.torque_limit = inf`` is unlimited, ``controller.kp = inf`` is
refused with the gains' message), in a list and in ``choice(...)`` alike; ``nan`` is never a
value. The generators and the distributions of reals take finite bounds only (an interval to
infinity has no spacing and no uniform draw). A grid is a comma-separated list of values, or
one generator:

* ``linspace(a, b, n)``: n evenly spaced reals from a to b (both included);
* ``geomspace(a, b, n)``: n reals from a to b (both > 0) evenly spaced on a log scale.

Distributions (each draw independent; reals are float64 from numpy's PCG64 generator):

* ``uniform(a, b)``: real, uniform on [a, b), a < b;
* ``normal(mu, sigma)``: real, Gaussian with mean mu and standard deviation sigma > 0;
* ``loguniform(a, b)``: real, log(x) uniform on [log a, log b), 0 < a < b;
* ``int_uniform(a, b)``: integer, uniform on a, a+1, ..., b (both included), a <= b;
* ``choice(v1, v2, ...)``: one of the values, each with probability 1/k (any type).
"""

from __future__ import annotations

import math
import re
import tomllib
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from wmr import _validate as V
from wmr.errors import ConfigError
from wmr.scenario import _toml_value  # the scenario writer's TOML literals (inf, escapes)

_CALL = re.compile(r"^\s*([A-Za-z_]\w*)\s*\((.*)\)\s*$", re.S)
_BARE = re.compile(r"^[A-Za-z_][\w.:+-]*$")  # a bare word: a string (dob, paper, mod:Class)
MAX_GRID_VALUES = 100_000


def toml_value(value) -> str:
    """``value`` (a number, bool, string or list of them) as a TOML literal that
    :func:`literal` reads back to an equal value."""
    return _toml_value(value)


def split_top(text: str) -> list[str]:
    """``text`` split at the commas outside brackets, parentheses and quotes."""
    parts, depth, quote, start = [], 0, None, 0
    for i, c in enumerate(text):
        if quote:
            if c == quote and text[i - 1] != "\\":
                quote = None
        elif c in "\"'":
            quote = c
        elif c in "[(":
            depth += 1
        elif c in "])":
            depth -= 1
        elif c == "," and depth == 0:
            parts.append(text[start:i])
            start = i + 1
    parts.append(text[start:])
    return [p.strip() for p in parts]


def literal(text: str, field: str):
    """One value: a TOML literal, or a bare word as a string; ConfigError naming ``field``."""
    text = text.strip()
    if not text:
        raise ConfigError(f"{field}: an empty value (values are separated by commas)")
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except (tomllib.TOMLDecodeError, ValueError, RecursionError):
        if _BARE.match(text):
            return text
        raise ConfigError(
            f"{field}: cannot read {V.show(text)} as a value (a number, true/"
            f"false, a string, or a list such as [1.0, 2.0])"
        ) from None


def _numbers(args: list, field: str, what: str) -> list[float]:
    for a in args:
        if isinstance(a, bool) or not isinstance(a, (int, float)) or not math.isfinite(a):
            raise ConfigError(f"{field}: {what} takes finite numbers, got {V.show(a)}")
    return [float(a) for a in args]


def _call(text: str, field: str):
    """``name(arg, ...)`` -> (name, [values]); None if ``text`` is not a call."""
    m = _CALL.match(text)
    if m is None:
        return None
    inner = m.group(2).strip()
    args = [literal(a, field) for a in split_top(inner)] if inner else []
    return m.group(1), args


def _linspace(args, field):
    return _grid_gen(args, field, "linspace", np.linspace)


def _geomspace(args, field):
    a = _numbers(args[:2], field, "geomspace(a, b, n)")
    if len(a) == 2 and (a[0] <= 0 or a[1] <= 0):
        raise ConfigError(f"{field}: geomspace(a, b, n) needs a > 0 and b > 0")
    return _grid_gen(args, field, "geomspace", np.geomspace)


def _grid_gen(args, field, name, fn):
    if len(args) != 3:
        raise ConfigError(f"{field}: {name}(a, b, n) takes three numbers, got {len(args)}")
    a, b = _numbers(args[:2], field, f"{name}(a, b, n)")
    n = args[2]
    if isinstance(n, bool) or not isinstance(n, int) or not 2 <= n <= MAX_GRID_VALUES:
        raise ConfigError(
            f"{field}: {name}(a, b, n) needs an integer n in 2...{MAX_GRID_VALUES}, got {V.show(n)}"
        )
    return [float(x) for x in fn(a, b, n)]


#: Grid generators by name.
GENERATORS = {"linspace": _linspace, "geomspace": _geomspace}


def parse_values(text: str, field: str) -> tuple:
    """``--grid`` values: ``V1,V2,...`` or one generator (:data:`GENERATORS`)."""
    call = _call(text, field)
    if call is not None and call[0] in GENERATORS:
        values = GENERATORS[call[0]](call[1], field)
    else:
        values = [literal(p, field) for p in split_top(text)]
    if len(values) > MAX_GRID_VALUES:
        raise ConfigError(f"{field}: {len(values)} values; at most {MAX_GRID_VALUES}")
    return tuple(values)


# --- distributions ----------------------------------------------------------------------------


@dataclass(frozen=True)
class Distribution:
    """A distribution of one field's values. ``kind``: what it draws, ``"real"``,
    ``"integer"`` or ``"any"`` (:meth:`fits`)."""

    args: tuple
    name: ClassVar[str] = ""
    kind: ClassVar[str] = "real"
    signature: ClassVar[str] = ""

    def draw(self, rng: np.random.Generator, n: int) -> list:
        """``n`` independent draws as Python scalars."""
        raise NotImplementedError

    def probes(self) -> tuple:
        """Values at the edges of the support that the field must accept (checked before
        drawing; empty for an unbounded support)."""
        return ()

    def fits(self, field_kind: str) -> bool:
        """Whether the draws fit a field of ``field_kind`` (:func:`wmr.sweep.keys.kind_of`)."""
        if self.kind == "any":
            return True
        if self.kind == "integer":
            return field_kind in ("integer", "real", "list", "unset")
        return field_kind in ("real", "list", "unset")

    @property
    def text(self) -> str:
        """The canonical text, read back by :func:`parse_distribution` to an equal one."""
        return f"{self.name}({', '.join(toml_value(a) for a in self.args)})"


def _check_arity(cls, args, field):
    n = cls.signature.count(",") + 1
    if len(args) != n:
        raise ConfigError(
            f"{field}: {cls.name}{cls.signature} takes {n} arguments, got {len(args)}"
        )


@dataclass(frozen=True)
class Uniform(Distribution):
    name: ClassVar[str] = "uniform"
    signature: ClassVar[str] = "(a, b)"

    @classmethod
    def make(cls, args, field):
        _check_arity(cls, args, field)
        a, b = _numbers(args, field, "uniform(a, b)")
        if not a < b:
            raise ConfigError(f"{field}: uniform(a, b) needs a < b, got a = {a!r}, b = {b!r}")
        return cls((a, b))

    def draw(self, rng, n):
        return rng.uniform(*self.args, size=n).tolist()

    def probes(self):
        return self.args


@dataclass(frozen=True)
class Normal(Distribution):
    name: ClassVar[str] = "normal"
    signature: ClassVar[str] = "(mu, sigma)"

    @classmethod
    def make(cls, args, field):
        _check_arity(cls, args, field)
        mu, sigma = _numbers(args, field, "normal(mu, sigma)")
        if not sigma > 0:
            raise ConfigError(f"{field}: normal(mu, sigma) needs sigma > 0, got {sigma!r}")
        return cls((mu, sigma))

    def draw(self, rng, n):
        return rng.normal(*self.args, size=n).tolist()

    def probes(self):
        # the mean and mu +- 8 sigma (beyond them lies a fraction 1e-15 of the draws): a
        # normal that reaches values the field refuses (a negative mass) is refused up front,
        # whatever --samples and --seed, not when one unlucky draw happens
        mu, sigma = self.args
        return (mu, mu - 8.0 * sigma, mu + 8.0 * sigma)


@dataclass(frozen=True)
class LogUniform(Distribution):
    name: ClassVar[str] = "loguniform"
    signature: ClassVar[str] = "(a, b)"

    @classmethod
    def make(cls, args, field):
        _check_arity(cls, args, field)
        a, b = _numbers(args, field, "loguniform(a, b)")
        if not 0 < a < b:
            raise ConfigError(
                f"{field}: loguniform(a, b) needs 0 < a < b, got a = {a!r}, b = {b!r}"
            )
        return cls((a, b))

    def draw(self, rng, n):
        a, b = self.args
        # exp(log a) can round just below a: clipped, so a draw never leaves [a, b]
        return np.clip(np.exp(rng.uniform(math.log(a), math.log(b), size=n)), a, b).tolist()

    def probes(self):
        return self.args


@dataclass(frozen=True)
class IntUniform(Distribution):
    name: ClassVar[str] = "int_uniform"
    kind: ClassVar[str] = "integer"
    signature: ClassVar[str] = "(a, b)"

    @classmethod
    def make(cls, args, field):
        _check_arity(cls, args, field)
        for a in args:
            if isinstance(a, bool) or not isinstance(a, int) or abs(a) >= 2**63:
                raise ConfigError(
                    f"{field}: int_uniform(a, b) takes integers (|x| < 2**63), got {V.show(a)}"
                )
        a, b = args
        if not a <= b:
            raise ConfigError(f"{field}: int_uniform(a, b) needs a <= b, got a = {a}, b = {b}")
        return cls((a, b))

    def draw(self, rng, n):
        return rng.integers(self.args[0], self.args[1], size=n, endpoint=True).tolist()

    def probes(self):
        return self.args


@dataclass(frozen=True)
class Choice(Distribution):
    name: ClassVar[str] = "choice"
    kind: ClassVar[str] = "any"
    signature: ClassVar[str] = "(v1, v2, ...)"

    @classmethod
    def make(cls, args, field):
        if not args:
            raise ConfigError(f"{field}: choice(v1, v2, ...) needs at least one value")
        return cls(tuple(args))

    def draw(self, rng, n):
        return [self.args[i] for i in rng.integers(0, len(self.args), size=n).tolist()]

    def probes(self):
        return self.args


#: The distributions by name (``--sample KEY=NAME(...)``).
DISTRIBUTIONS: dict[str, type[Distribution]] = {
    cls.name: cls for cls in (Uniform, Normal, LogUniform, IntUniform, Choice)
}


def parse_distribution(text: str, field: str) -> Distribution:
    """``NAME(args)`` -> the Distribution; ConfigError naming ``field`` and the valid forms."""
    call = _call(text, field)
    forms = ", ".join(c.name + c.signature for c in DISTRIBUTIONS.values())
    if call is None:
        raise ConfigError(f"{field}: expected a distribution, got {V.show(text)}; one of {forms}")
    name, args = call
    if name not in DISTRIBUTIONS:
        raise ConfigError(f"{field}: unknown distribution {name!r}; one of {forms}")
    return DISTRIBUTIONS[name].make(args, field)

"""Disturbance signals ``d_v(t)`` [N] and ``d_w(t)`` [N m] acting on the reduced dynamics.

Sign convention (eqs. 12-13): ``m_v v' = tau_v - d_v``, so a positive ``d_v`` brakes. On the
MuJoCo plant the same signal is the wrench ``-d_v`` along the heading and ``-d_w`` about z.

Every term is a frozen, validated dataclass that also knows its first and second
antiderivatives, so the ideal plant integrates it exactly between control steps instead of
holding it (a 20 Hz sinusoid changes a lot within one 1 ms step). Terms on one channel add.
"""

from __future__ import annotations

import math
from dataclasses import MISSING, dataclass, field

import numpy as np

from wmr import _validate as V
from wmr.errors import ConfigError
from wmr.scenario.params import CHANNELS

KINDS = ("sinusoid", "constant", "step", "ramp", "random")
MAX_COMPONENTS = 1024
# Below this the antiderivative F2 = -A sin / w^2 (> 1e7 A) loses the per-step increment to
# rounding; use a constant or a ramp for slower drifts.
MIN_FREQUENCY_HZ = 1e-4


def _channel(value: object) -> str:
    return V.choice("disturbance.channel", value, CHANNELS)


@dataclass(frozen=True)
class Sinusoid:
    """``amplitude * sin(2 pi frequency_hz t + phase)`` (the paper's d_w = 0.15 cos(20 pi t)
    is ``amplitude=0.15, frequency_hz=10, phase_deg=90``)."""

    channel: str
    amplitude: float  # [N] or [N m]
    frequency_hz: float  # [Hz]
    phase_deg: float = 0.0  # [deg]
    kind: str = field(default="sinusoid", init=False)

    def __post_init__(self) -> None:
        _channel(self.channel)
        V.finite("disturbance.amplitude", self.amplitude)
        if V.positive("disturbance.frequency_hz", self.frequency_hz) < MIN_FREQUENCY_HZ:
            raise ConfigError(
                f"disturbance.frequency_hz: must be >= {MIN_FREQUENCY_HZ} Hz (use a "
                f"constant or ramp for slower drifts), got {self.frequency_hz!r}"
            )
        V.finite("disturbance.phase_deg", self.phase_deg)

    def terms(self):
        w = 2.0 * math.pi * self.frequency_hz
        return [("sin", float(self.amplitude), w, math.radians(self.phase_deg))]


@dataclass(frozen=True)
class Constant:
    """A constant ``amplitude`` from t = 0 (e.g. rolling resistance, a steady push)."""

    channel: str
    amplitude: float
    kind: str = field(default="constant", init=False)

    def __post_init__(self) -> None:
        _channel(self.channel)
        V.finite("disturbance.amplitude", self.amplitude)

    def terms(self):
        return [("poly", float(self.amplitude), 0.0, 0)]


def _check_window(time: float, end: float | None) -> None:
    """A switch-on ``time`` >= 0 [s] and an optional later switch-off ``end`` [s]."""
    V.nonnegative("disturbance.time", time)
    if end is not None and V.finite("disturbance.end", end) <= time:
        raise ConfigError(f"disturbance.end: must be after time={time}, got {end}")


def _switched(c: float, time: float, end: float | None, degree: int):
    """Polynomial terms ``c (t - time)^degree`` from ``time``, cancelled from ``end`` on (for a
    ramp the cancelling term holds the value reached at ``end``)."""
    out = [("poly", c, float(time), degree)]
    if end is not None:
        out.append(("poly", -c, float(end), degree))
    return out


@dataclass(frozen=True)
class Step:
    """``amplitude`` switched on at ``time`` [s] (and off at ``end`` [s] if given)."""

    channel: str
    amplitude: float
    time: float = 0.0
    end: float | None = None
    kind: str = field(default="step", init=False)

    def __post_init__(self) -> None:
        _channel(self.channel)
        V.finite("disturbance.amplitude", self.amplitude)
        _check_window(self.time, self.end)

    def terms(self):
        return _switched(float(self.amplitude), self.time, self.end, 0)


@dataclass(frozen=True)
class Ramp:
    """``slope * (t - time)`` for ``t >= time`` [N/s or N m/s], held at its value after ``end``."""

    channel: str
    slope: float
    time: float = 0.0
    end: float | None = None
    kind: str = field(default="ramp", init=False)

    def __post_init__(self) -> None:
        _channel(self.channel)
        V.finite("disturbance.slope", self.slope)
        _check_window(self.time, self.end)

    def terms(self):
        return _switched(float(self.slope), self.time, self.end, 1)


@dataclass(frozen=True)
class Random:
    """Band-limited random disturbance, seeded: a multisine of ``components`` equally spaced
    frequencies in [f_min_hz, f_max_hz] with random phases, scaled to the requested ``rms``.

    A multisine has a flat spectrum over its band, is exactly reproducible from its seed and,
    being a sum of sinusoids, is integrated exactly by the ideal plant.
    """

    channel: str
    rms: float
    f_min_hz: float = 0.1
    f_max_hz: float = 5.0
    seed: int = 0
    components: int = 32
    kind: str = field(default="random", init=False)

    def __post_init__(self) -> None:
        _channel(self.channel)
        V.nonnegative("disturbance.rms", self.rms)
        lo = V.positive("disturbance.f_min_hz", self.f_min_hz)
        if lo < MIN_FREQUENCY_HZ:
            raise ConfigError(f"disturbance.f_min_hz: must be >= {MIN_FREQUENCY_HZ} Hz, got {lo!r}")
        hi = V.positive("disturbance.f_max_hz", self.f_max_hz)
        if hi < lo or (hi == lo and self.components != 1):
            raise ConfigError(
                f"disturbance.f_max_hz: must be > f_min_hz={lo} (or equal with "
                f"components = 1: equal frequencies add coherently), got {hi}"
            )
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise ConfigError(f"disturbance.seed: expected an integer >= 0, got {self.seed!r}")
        if (
            isinstance(self.components, bool)
            or not isinstance(self.components, int)
            or not 1 <= self.components <= MAX_COMPONENTS
        ):
            # each component costs two trig calls per control step on the hot path
            raise ConfigError(
                f"disturbance.components: expected an integer in 1..{MAX_COMPONENTS}, "
                f"got {self.components!r}"
            )

    def terms(self):
        n = self.components
        freqs = np.linspace(self.f_min_hz, self.f_max_hz, n)
        phases = np.random.default_rng(self.seed).uniform(0.0, 2.0 * math.pi, n)
        amp = self.rms * math.sqrt(2.0 / n)  # each sinusoid carries rms^2 / n of the power
        return [
            ("sin", amp, 2.0 * math.pi * float(f), float(p))
            for f, p in zip(freqs, phases, strict=True)
        ]


SPECS = {"sinusoid": Sinusoid, "constant": Constant, "step": Step, "ramp": Ramp, "random": Random}
Disturbance = Sinusoid | Constant | Step | Ramp | Random
SPECS_TUPLE = (Sinusoid, Constant, Step, Ramp, Random)


class ChannelSignal:
    """The sum of all disturbance terms on one channel, with exact antiderivatives.

    ``eval(t)`` returns ``(d, F1, F2)``: the value and a first and second antiderivative
    (``F1' = d``, ``F2' = F1``), the latter two defined up to constants that cancel in the
    differences the ideal plant takes. Scalar float math only: this is on the hot path.
    """

    __slots__ = ("_sin", "_poly", "_single", "zero")

    def __init__(self, specs=()):
        self._sin = []  # (A, w, phi)
        self._poly = []  # (c, t0, degree): c (t - t0)^degree for t >= t0
        for spec in specs:
            for kind, a, b, c in spec.terms():
                if kind == "sin":
                    self._sin.append((a, b, c))
                else:
                    self._poly.append((a, b, c))
        self.zero = not self._sin and not self._poly
        self._single = self._sin[0] if len(self._sin) == 1 and not self._poly else None

    def value(self, t: float) -> float:
        """``d(t)`` [N] or [N m]."""
        if self._single is not None:  # the common case: one sinusoid (the paper's)
            a, w, phi = self._single
            return a * math.sin(w * t + phi)
        out = 0.0
        for a, w, phi in self._sin:
            out += a * math.sin(w * t + phi)
        for c, t0, deg in self._poly:
            if t >= t0:
                out += c if deg == 0 else c * (t - t0)
        return out

    def eval(self, t: float):
        """``(d(t), F1(t), F2(t))``."""
        if self._single is not None:  # one sinusoid: the paper's case, on the hot path
            a, w, phi = self._single
            arg = w * t + phi
            sn = math.sin(arg)
            return a * sn, -a * math.cos(arg) / w, -a * sn / (w * w)
        d = f1 = f2 = 0.0
        for a, w, phi in self._sin:
            arg = w * t + phi
            s = math.sin(arg)
            d += a * s
            f1 -= a * math.cos(arg) / w
            f2 -= a * s / (w * w)
        for c, t0, deg in self._poly:
            if t > t0:
                tau = t - t0
                if deg == 0:
                    d += c
                    f1 += c * tau
                    f2 += 0.5 * c * tau * tau
                else:
                    d += c * tau
                    f1 += 0.5 * c * tau * tau
                    f2 += c * tau * tau * tau / 6.0
            elif t == t0 and deg == 0:
                d += c  # a step is on at its switching instant
        return d, f1, f2


def first_integrals(sig_v: ChannelSignal, sig_w: ChannelSignal):
    """One function of both channels, ``t -> (d_v(t), F1_v(t), d_w(t), F1_w(t))`` (values
    and first antiderivatives, as :meth:`ChannelSignal.eval` computes them): the MuJoCo plant's
    per-physics-step wrench needs just these. Specialized for one sinusoid per channel (the
    paper's disturbance): one call instead of two, no second antiderivative."""
    sv, sw = sig_v._single, sig_w._single
    if sv is not None and sw is not None:
        av, wv, pv = sv
        aw, ww, pw = sw
        sin, cos = math.sin, math.cos

        def both(t: float):
            x = wv * t + pv
            y = ww * t + pw
            return av * sin(x), -av * cos(x) / wv, aw * sin(y), -aw * cos(y) / ww

        return both
    ev, ew = sig_v.eval, sig_w.eval

    def general(t: float):
        d_v, f_v, _ = ev(t)
        d_w, f_w, _ = ew(t)
        return d_v, f_v, d_w, f_w

    return general


def split_channels(specs) -> tuple[ChannelSignal, ChannelSignal]:
    """Group disturbance specs into ``(d_v, d_w)`` channel signals."""
    return (
        ChannelSignal([s for s in specs if s.channel == "v"]),
        ChannelSignal([s for s in specs if s.channel == "omega"]),
    )


def from_dict(entry: dict, where: str = "disturbance") -> Disturbance:
    """Build a disturbance spec from a TOML table, rejecting unknown keys by name."""
    if not isinstance(entry, dict):
        raise ConfigError(f"{where}: expected a table, got {entry!r}")
    entry = dict(entry)
    kind = V.choice(f"{where}.kind", entry.pop("kind", None), KINDS)
    cls = SPECS[kind]
    allowed = [f for f in cls.__dataclass_fields__ if f != "kind"]
    for key in entry:
        if key not in allowed:
            raise ConfigError(
                f"{where}.{key}: unknown key for kind {kind!r}; valid keys: {', '.join(allowed)}"
            )
    try:
        return cls(**entry)
    except ConfigError as exc:  # name the table: "disturbance[1].amplitude: ..."
        msg = str(exc)
        if msg.startswith("disturbance.") and where != "disturbance":
            msg = where + msg[len("disturbance") :]
        raise ConfigError(msg) from None
    except TypeError as exc:  # a required field is missing
        fields = cls.__dataclass_fields__
        missing = [f for f in allowed if f not in entry and fields[f].default is MISSING]
        raise ConfigError(f"{where}: kind {kind!r} needs {', '.join(missing)}") from exc


def to_dict(spec: Disturbance) -> dict:
    out = {"kind": spec.kind}
    for name in spec.__dataclass_fields__:
        if name != "kind" and getattr(spec, name) is not None:
            out[name] = getattr(spec, name)
    return out

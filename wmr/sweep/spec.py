"""A sweep, as given on the command line and as written to ``sweep.toml``.

A :class:`SweepSpec` is a base scenario, grid axes (``--grid KEY=V1,V2,...``: every
combination), sample axes (``--sample KEY=DIST``: ``samples`` seeded draws of each), a seed,
a plant, a batch size and which traces to keep. It holds everything that decides the
results, so ``sweep.toml`` (:func:`dumps`) reproduces the sweep exactly: ``wmr sweep
sweep.toml`` runs it again. How it runs (local processes, Dask) is not part of it.

``sweep.toml``::

    [sweep]
    format = 1
    plant = "ideal"
    runs = 8                      # grid points x samples (checked when read)
    samples = 2                   # 0: a grid only
    seed = 0
    batch_size = 4                # runs per task (the batching is part of the arithmetic)
    keep_traces = "none"          # "none" | "all" | N (N runs spread over the run order)
    [[sweep.grid]]
    key = "controller.kp"
    values = [1.0, 2.0]
    [[sweep.sample]]
    key = "robot.wheel_friction"
    distribution = "uniform(0.5, 1.0)"
    [scenario]                    # the base scenario inline (duration applied), as
    name = "paper-velocity"       # `wmr scenarios --show` writes it, under [scenario]
    ...
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from pathlib import Path

from wmr import __version__
from wmr import _validate as V
from wmr import scenario as S
from wmr.errors import ConfigError
from wmr.sweep import keys as K
from wmr.sweep.distributions import Distribution, parse_distribution, parse_values, toml_value

FORMAT = 1
#: Most runs one sweep expands to (every run's scenario is built and checked up front).
MAX_RUNS = 100_000
KEEP_CHOICES = ("none", "all")


@dataclass(frozen=True)
class GridAxis:
    """``--grid KEY=V1,V2,...``: the field at ``path`` takes each of ``values`` in turn."""

    key: str
    path: tuple
    kind: str  # wmr.sweep.keys.kind_of
    values: tuple

    @property
    def field(self) -> str:
        return f"grid.{self.key}"


@dataclass(frozen=True)
class SampleAxis:
    """``--sample KEY=DIST``: the field at ``path`` takes independent draws of ``dist``."""

    key: str
    path: tuple
    kind: str
    dist: Distribution

    @property
    def field(self) -> str:
        return f"sample.{self.key}"


@dataclass(frozen=True)
class SweepSpec:
    """Everything that decides a sweep's results (module docstring)."""

    scenario: S.Scenario
    grid: tuple[GridAxis, ...] = ()
    sample: tuple[SampleAxis, ...] = ()
    samples: int = 0
    seed: int = 0
    plant: str = "ideal"
    batch_size: int = 1
    keep_traces: str | int = "none"
    base: dict = field(default=None, compare=False, repr=False)  # keys.full_dict(scenario)

    def __post_init__(self) -> None:
        if self.base is None:
            object.__setattr__(self, "base", K.full_dict(self.scenario))
        seen = set()
        for axis in (*self.grid, *self.sample):
            if axis.key in seen:
                raise ConfigError(f"{axis.field}: the key is given twice")
            seen.add(axis.key)
        for a in self.axes:  # controller.kp and controller.kp.0 would overwrite each other
            for b in seen:
                if b.startswith(a.key + "."):
                    raise ConfigError(f"{a.field}: overlaps {b} (sweep one or the other)")
        for name in ("samples", "seed", "batch_size"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < 0:
                raise ConfigError(f"{name}: expected an integer >= 0, got {V.show(v)}")
        if self.sample and self.samples < 1:
            raise ConfigError("samples: --sample needs --samples N (N >= 1 draws)")
        if self.samples and not self.sample:
            raise ConfigError("samples: --samples needs at least one --sample KEY=DIST")
        if self.batch_size < 1:
            raise ConfigError(f"batch_size: expected an integer >= 1, got {self.batch_size}")
        keep = self.keep_traces
        if not (
            keep in KEEP_CHOICES
            or (isinstance(keep, int) and not isinstance(keep, bool) and keep >= 1)
        ):
            raise ConfigError(
                f"keep_traces: expected none, all or a number of runs >= 1, got {V.show(keep)}"
            )
        if self.runs > MAX_RUNS:
            raise ConfigError(
                f"grid: the sweep expands to {self.runs:,} runs; at most "
                f"{MAX_RUNS:,} (split it into several sweeps)"
            )

    @property
    def points(self) -> int:
        """Grid points (1 without a grid)."""
        return math.prod(len(a.values) for a in self.grid)

    @property
    def runs(self) -> int:
        return self.points * max(1, self.samples)

    @property
    def axes(self) -> tuple:
        return (*self.grid, *self.sample)


# --- from the command line ----------------------------------------------------------------


def _split(text: str, option: str) -> tuple[str, str]:
    if "=" not in text:
        raise ConfigError(f"{option}: expected KEY=..., got {V.show(text)}")
    key, _, rest = text.partition("=")
    return key.strip(), rest


def grid_axis(text: str, base: dict, known: dict) -> GridAxis:
    """``KEY=V1,V2,...`` -> GridAxis, each value checked against the field's type."""
    key, rest = _split(text, "grid")
    path = K.resolve(key, known, "grid")
    kind = K.kind_of(base, path)
    axis_field = f"grid.{key}"
    values = tuple(K.coerce(v, kind, axis_field) for v in parse_values(rest, axis_field))
    if len(set(map(toml_value, values))) != len(values):
        raise ConfigError(f"{axis_field}: a value is given twice")
    return GridAxis(key, path, kind, values)


def sample_axis(text: str, base: dict, known: dict) -> SampleAxis:
    """``KEY=DIST`` -> SampleAxis; ConfigError when the distribution does not fit the field
    (its type; its range is checked by :func:`wmr.sweep.expand.check`)."""
    key, rest = _split(text, "sample")
    path = K.resolve(key, known, "sample")
    kind = K.kind_of(base, path)
    axis_field = f"sample.{key}"
    dist = parse_distribution(rest, axis_field)
    if not dist.fits(kind):
        takes = {
            "integer": "an integer (use int_uniform(a, b) or choice(...))",
            "string": "a string (use choice(...))",
            "bool": "true or false (use choice(true, false))",
        }.get(kind, kind)
        raise ConfigError(
            f"{axis_field}: {dist.text} draws {dist.kind} numbers; the field takes {takes}"
        )
    for v in dist.probes() if dist.kind == "any" else ():
        K.coerce(v, kind, axis_field)
    return SampleAxis(key, path, kind, dist)


def parse_keep(text) -> str | int:
    """``--keep-traces`` none | all | N."""
    if isinstance(text, int) and not isinstance(text, bool):
        return text
    t = str(text).strip()
    if t in KEEP_CHOICES:
        return t
    if re.fullmatch(r"\d+", t) and int(t) >= 1:
        return int(t)
    raise ConfigError(f"keep_traces: expected none, all or a number of runs >= 1, got {V.show(t)}")


def build(
    scenario: S.Scenario,
    grid: list[str] = (),
    sample: list[str] = (),
    *,
    samples: int = 0,
    seed: int = 0,
    plant: str = "ideal",
    batch_size: int = 1,
    keep_traces="none",
) -> SweepSpec:
    """The spec of the command line's ``--grid`` / ``--sample`` texts (the caller replaces
    ``batch_size`` by :func:`wmr.sweep.expand.auto_batch_size` once it knows the workers)."""
    base = K.full_dict(scenario)
    known = K.leaves(base)
    g = tuple(grid_axis(t, base, known) for t in grid)
    s = tuple(sample_axis(t, base, known) for t in sample)
    return SweepSpec(
        scenario, g, s, samples, seed, plant, batch_size, parse_keep(keep_traces), base
    )


# --- sweep.toml -----------------------------------------------------------------------------


def _scenario_toml(sc: S.Scenario) -> list[str]:
    """``wmr.scenario.dumps(sc)`` with every table moved under ``[scenario]``."""
    out = ["[scenario]"]
    for line in S.dumps(sc).splitlines():  # each line: "key = value", "[t]", "[[t]]" or ""
        if line.startswith("[["):
            line = "[[scenario." + line[2:]
        elif line.startswith("["):
            line = "[scenario." + line[1:]
        out.append(line)
    return out


def dumps(spec: SweepSpec) -> str:
    """``sweep.toml`` (module docstring): :func:`loads` reads it back to an equal spec."""
    grid = " x ".join(str(len(a.values)) for a in spec.grid)
    what = ", ".join(
        filter(
            None,
            [f"grid {grid}" if grid else "", f"{spec.samples} samples" if spec.samples else ""],
        )
    )
    lines = [
        f"# wmr sweep: {spec.runs} runs of {spec.scenario.name!r} on the {spec.plant} "
        f"plant ({what or 'one run'}); written by wmr {__version__}.",
        "# Run it again: wmr sweep sweep.toml --out DIR",
        "",
        "[sweep]",
        f"format = {FORMAT}",
        f"plant = {toml_value(spec.plant)}",
        f"runs = {spec.runs}",
        f"samples = {spec.samples}",
        f"seed = {spec.seed}",
        f"batch_size = {spec.batch_size}",
        f"keep_traces = {toml_value(spec.keep_traces)}",
    ]
    for a in spec.grid:
        lines += [
            "",
            "[[sweep.grid]]",
            f"key = {toml_value(a.key)}",
            f"values = {toml_value(list(a.values))}",
        ]
    for a in spec.sample:
        lines += [
            "",
            "[[sweep.sample]]",
            f"key = {toml_value(a.key)}",
            f"distribution = {toml_value(a.dist.text)}",
        ]
    text = "\n".join(lines + [""] + _scenario_toml(spec.scenario)) + "\n"
    return text


def _reject(where: str, table: dict, allowed) -> None:
    for key in table:
        if key not in allowed:
            raise ConfigError(
                f"{where + '.' if where else ''}{key}: unknown key; valid keys: "
                f"{', '.join(allowed)}"
            )


_SWEEP_KEYS = (
    "format",
    "plant",
    "runs",
    "samples",
    "seed",
    "batch_size",
    "keep_traces",
    "grid",
    "sample",
)


def loads(data: dict, base_dir: Path | None = None) -> SweepSpec:
    """The spec of a parsed ``sweep.toml`` (tables ``sweep`` and ``scenario``)."""
    _reject("", data, ("sweep", "scenario"))
    sw = data.get("sweep")
    if not isinstance(sw, dict) or not isinstance(data.get("scenario"), dict):
        raise ConfigError("sweep: a sweep file needs the tables [sweep] and [scenario]")
    _reject("sweep", sw, _SWEEP_KEYS)
    if sw.get("format") != FORMAT:
        raise ConfigError(f"sweep.format: expected {FORMAT}, got {V.show(sw.get('format'))}")
    sc = S.from_dict(data["scenario"], base_dir)
    base = K.full_dict(sc)
    known = K.leaves(base)

    def entries(name: str, fields_: tuple) -> list[dict]:
        items = sw.get(name, [])
        if not isinstance(items, list) or not all(isinstance(e, dict) for e in items):
            raise ConfigError(f"sweep.{name}: expected an array of tables ([[sweep.{name}]])")
        for e in items:
            _reject(f"sweep.{name}", e, fields_)
            for f in fields_:
                if f not in e:
                    raise ConfigError(f"sweep.{name}.{f}: required")
        return items

    grid = []
    for e in entries("grid", ("key", "values")):
        if not isinstance(e["values"], list) or not e["values"]:
            raise ConfigError(f"sweep.grid.values: expected a non-empty array for {e['key']}")
        K.refuse_nan(e["values"], f"grid.{e['key']}")  # TOML reads nan; no text writes it back
        text = ", ".join(toml_value(v) for v in e["values"])
        grid.append(grid_axis(f"{e['key']}={text}", base, known))
    sample = [
        sample_axis(f"{e['key']}={e['distribution']}", base, known)
        for e in entries("sample", ("key", "distribution"))
    ]
    spec = SweepSpec(
        sc,
        tuple(grid),
        tuple(sample),
        sw.get("samples", 0),
        sw.get("seed", 0),
        sw.get("plant", "ideal"),
        sw.get("batch_size", 1),
        parse_keep(sw.get("keep_traces", "none")),
        base,
    )
    if "runs" in sw and sw["runs"] != spec.runs:
        raise ConfigError(
            f"sweep.runs: {V.show(sw['runs'])} does not match the grid and "
            f"samples, which give {spec.runs}"
        )
    return spec


def is_sweep_file(text: str) -> dict | None:
    """The parsed TOML of a sweep file (a file with a ``[sweep]`` table), else None."""
    import tomllib

    try:
        data = tomllib.loads(text.removeprefix("\ufeff"))
    except (tomllib.TOMLDecodeError, ValueError, RecursionError):
        return None
    return data if isinstance(data.get("sweep"), dict) else None

"""A sweep's runs: the grid's combinations times the seeded draws, each a validated scenario,
and their batches.

Run order: the grid points in row-major order (the first ``--grid`` varies slowest), and
within each point the draws 0 ... samples-1; run ``i`` is point ``i // samples``, draw
``i % samples``. Every grid point uses the same draws (common random numbers: a difference
between two grid values is not blurred by different draws).

Draws: sample axis ``k`` draws from ``numpy.random.Generator(PCG64(SeedSequence(seed).spawn(K)
[k]))``, ``samples`` values at once, so the draws depend on the seed, the axis' position and
its distribution only: adding a ``--sample`` after the others leaves their draws unchanged.

Every run's scenario is built and validated before anything runs (:func:`expand`), and every
value an axis can take is first checked alone against the base scenario (:func:`check`), so
a bad value is one error naming its axis, and no sweep stops half-way on bad input.
"""

from __future__ import annotations

import copy
import itertools
import math
from dataclasses import dataclass

import numpy as np

from wmr import scenario as S
from wmr.errors import ConfigError, one_line
from wmr.sweep import keys as K
from wmr.sweep.distributions import toml_value
from wmr.sweep.spec import SampleAxis, SweepSpec

#: Tasks per worker that the automatic batch size aims at: a batch is one compiled loop over
#: time whose cost per call is mostly fixed (packing the runs, the Python between its calls),
#: so few big batches run fastest; two per worker keep a worker from idling behind a slow one.
TASKS_PER_WORKER = 2
#: Largest automatic batch per plant. Ideal: the batch keeps a few dozen floats per run (its
#: traces only for the kept runs), and beyond a few thousand runs a step is memory-bound.
#: MuJoCo: each run is its own plant and ``mjData`` (~3 ms to build), and a few hundred runs
#: fill two cores.
MAX_BATCH = {"ideal": 4096, "mujoco": 256}


@dataclass(frozen=True)
class Run:
    """One run of a sweep: its place, the axis values (in ``spec.axes`` order) and its
    scenario."""

    index: int
    point: int
    sample: int
    values: tuple
    scenario: S.Scenario


def auto_batch_size(runs: int, plant: str, workers: int) -> int:
    """Runs per task: ``ceil(runs / (TASKS_PER_WORKER * workers))``, at most
    ``MAX_BATCH[plant]``.

    The result is written into the spec (``sweep.toml``): the batched loop sums each run's
    metrics chunk by chunk, with chunks sized by the batch, so the batch size is part of the
    arithmetic (to 1e-16 relative). The same spec gives bit-identical results on any
    executor; ``--resume`` keeps the batch size of the sweep it finishes.

    docs/design.md "Many runs" asks for tasks of at least ~100 ms, so that a scheduler's ~0.2 ms
    per task is negligible: with two tasks per worker each task is a quarter of a 2-worker
    sweep's compute, so only a sweep of less than ~0.4 s of compute in all has shorter
    tasks, where the scheduling cost is no concern either.
    """
    tasks = TASKS_PER_WORKER * max(1, workers)
    return max(1, min(math.ceil(runs / tasks), MAX_BATCH.get(plant, 256)))


def draws(spec: SweepSpec) -> list[list]:
    """The values of each sample axis, ``spec.samples`` each (module docstring), as the
    field takes them."""
    if not spec.sample:
        return []
    children = np.random.SeedSequence(spec.seed).spawn(len(spec.sample))
    out = []
    for axis, child in zip(spec.sample, children, strict=True):
        rng = np.random.Generator(np.random.PCG64(child))
        out.append([K.coerce(v, axis.kind, axis.field) for v in axis.dist.draw(rng, spec.samples)])
    return out


def _apply(base: dict, spec: SweepSpec, values) -> S.Scenario:
    data = copy.deepcopy(base)
    for axis, v in zip(spec.axes, values, strict=True):
        K.assign(data, axis.path, v)
    return K.to_scenario(data)


def _alone(spec: SweepSpec, axis, value) -> str | None:
    """The scenario's complaint about ``axis`` = ``value`` on the base scenario, or None."""
    data = copy.deepcopy(spec.base)
    K.assign(data, axis.path, value)
    try:
        K.to_scenario(data)
    except ConfigError as exc:
        return one_line(exc)
    return None


def _shown(value) -> str:
    text = toml_value(value)
    return text if len(text) <= 60 else text[:57] + "..."


def check(spec: SweepSpec) -> None:
    """Every grid value and the edges of every distribution (``Distribution.probes``),
    each alone on the base scenario: ConfigError naming the axis otherwise."""
    for axis in spec.axes:
        sample = isinstance(axis, SampleAxis)
        for v in axis.dist.probes() if sample else axis.values:
            v = K.coerce(v, axis.kind, axis.field)
            why = _alone(spec, axis, v)
            if why is not None:
                what = (
                    f"{axis.dist.text} reaches {_shown(v)}, which"
                    if sample
                    else f"the value {_shown(v)}"
                )
                raise ConfigError(f"{axis.field}: {what} the scenario refuses: {why}")


def expand(spec: SweepSpec) -> list[Run]:
    """All runs of ``spec`` (module docstring), every scenario validated: ConfigError naming
    the axis and the run otherwise."""
    check(spec)
    sampled = draws(spec)
    points = list(itertools.product(*(a.values for a in spec.grid)))
    n = max(1, spec.samples)
    runs = []
    for p, point in enumerate(points):
        for s in range(n):
            values = (*point, *(d[s] for d in sampled))
            try:
                sc = _apply(spec.base, spec, values)
            except ConfigError as exc:
                raise _blame(spec, p * n + s, values, exc) from None
            runs.append(Run(p * n + s, p, s, values, sc))
    return runs


def _blame(spec: SweepSpec, index: int, values, exc: ConfigError) -> ConfigError:
    """The error of run ``index``, naming the axis whose value alone is refused if one is."""
    for axis, v in zip(spec.axes, values, strict=True):
        why = _alone(spec, axis, v)
        if why is not None:
            what = f"{axis.dist.text} drew" if isinstance(axis, SampleAxis) else "the value"
            return ConfigError(
                f"{axis.field}: {what} {_shown(v)} (run {index}), which the scenario refuses: {why}"
            )
    given = ", ".join(f"{a.key} = {_shown(v)}" for a, v in zip(spec.axes, values, strict=True))
    return ConfigError(f"grid: run {index} ({given}) is refused by the scenario: {one_line(exc)}")


@dataclass(frozen=True)
class Batch:
    """One task: runs ``indices`` (of one compatible group), in run order."""

    id: int
    indices: tuple[int, ...]


def plan(spec: SweepSpec, runs: list[Run], batching) -> list[Batch]:
    """The runs cut into batches of at most ``spec.batch_size``, each within one group of
    ``batching.group`` (runs of one structure), each checked by ``batching.compatible``."""
    scenarios = [r.scenario for r in runs]
    batches = []
    for group in batching.group(scenarios, spec.plant):
        group = sorted(group)
        for start in range(0, len(group), spec.batch_size):
            chunk = tuple(group[start : start + spec.batch_size])
            batching.compatible([scenarios[i] for i in chunk], spec.plant)
            batches.append(Batch(len(batches), chunk))
    covered = sorted(i for b in batches for i in b.indices)
    if covered != list(range(len(runs))):  # group() must place every run exactly once
        raise AssertionError("wmr.batch.group did not partition the runs")
    return batches

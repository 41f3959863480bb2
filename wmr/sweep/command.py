"""The ``wmr sweep`` command: arguments, validation, run, summary.

    wmr sweep SCENARIO [--duration S] [--grid KEY=V1,V2,...]... [--sample KEY=DIST]...
              [--samples N] [--seed S] [--plant ideal|mujoco] [--out DIR]
              [--keep-traces none|all|N] [--batch-size N] [--workers N]
              [--scheduler ADDRESS | --dask] [--resume] [--force] [--no-figures]
    wmr sweep DIR/sweep.toml [--out DIR] [--workers N | --scheduler ADDRESS | --dask]
              [--resume] [--force]

Everything is checked before anything is written, in this order: the arguments, the keys and
values (every run's scenario is built and validated), the plant, the output directory and
any resume state, then the executor is started (a scheduler that cannot be reached is an
error here). Exit status 0 when the sweep finished, whatever its runs' status (each row says
it); 2 for bad input; 128 + signal number when interrupted (the finished batches are kept for
``--resume``).
"""

from __future__ import annotations

import argparse
from dataclasses import replace
from pathlib import Path

from wmr.errors import ConfigError
from wmr.sweep import executors

#: The options that define the sweep (a sweep file holds them all).
SPEC_OPTIONS = (
    "duration",
    "grid",
    "sample",
    "samples",
    "seed",
    "plant",
    "keep_traces",
    "batch_size",
)


def add_arguments(p: argparse.ArgumentParser) -> None:
    """The arguments of ``wmr sweep`` (definitions only: nothing heavy is imported)."""
    p.add_argument(
        "scenario",
        metavar="SCENARIO",
        help="preset name, TOML scenario file, or the sweep.toml of an earlier sweep "
        "(runs it again exactly)",
    )
    p.add_argument("--duration", metavar="S", help="override the duration [s] (finite, > 0)")
    p.add_argument(
        "--grid",
        action="append",
        default=[],
        metavar="KEY=V1,V2,...",
        help="a grid axis: scenario field KEY by its dotted TOML path (controller.kp, "
        "controller.kp.0, observer.gamma, disturbance.0.frequency_hz, "
        "robot.wheel_friction, ...) takes each value; or linspace(a, b, n), "
        "geomspace(a, b, n). Repeat for a product grid",
    )
    p.add_argument(
        "--sample",
        action="append",
        default=[],
        metavar="KEY=DIST",
        help="a Monte Carlo axis: KEY drawn from uniform(a, b), normal(mu, sigma), "
        "loguniform(a, b), int_uniform(a, b) or choice(v1, v2, ...)",
    )
    p.add_argument("--samples", metavar="N", help="draws per grid point (with --sample)")
    p.add_argument("--seed", metavar="S", help="seed of the draws (integer >= 0, default 0)")
    p.add_argument("--plant", metavar="PLANT", help="ideal (default) or mujoco")
    p.add_argument(
        "--out", metavar="DIR", help="output directory (default: results/<scenario>-sweep)"
    )
    p.add_argument(
        "--keep-traces",
        metavar="none|all|N",
        help="also write the traces of no run (default), all runs, or N runs spread "
        "over the sweep, to DIR/traces/",
    )
    p.add_argument(
        "--batch-size",
        metavar="N",
        help="runs per task (default: two tasks per worker, at most 4096 runs on "
        "the ideal plant, 256 on MuJoCo); part of the results' arithmetic, so "
        "sweep.toml records it",
    )
    executors.add_arguments(p, "the batches")
    p.add_argument("--no-figures", action="store_true", help="write the table only, no PNGs")
    p.add_argument(
        "--resume",
        action="store_true",
        help="finish an interrupted sweep into --out (same arguments): only the "
        "batches not done yet run",
    )
    p.add_argument(
        "--force",
        action="store_true",
        help="replace a non-empty --out, or start an interrupted sweep over",
    )


def _int(text, name: str, low: int) -> int | None:
    if text is None:
        return None
    try:
        value = int(str(text).strip())
    except ValueError:
        raise ConfigError(f"{name}: expected an integer >= {low}, got {text!r}") from None
    if value < low:
        raise ConfigError(f"{name}: expected an integer >= {low}, got {value}")
    return value


def _spec(args):
    """The SweepSpec of the arguments (or of a sweep file) and whether it came from a file."""
    from wmr import _validate as V
    from wmr.outputs import report as Rp
    from wmr.plants import PLANTS
    from wmr.sweep import spec as Sp

    path = Path(args.scenario)
    if args.scenario.endswith(".toml") and path.is_file():
        try:
            data = Sp.is_sweep_file(path.read_text(encoding="utf-8", errors="replace"))
        except OSError:
            data = None
        if data is not None:
            given = [o for o in SPEC_OPTIONS if getattr(args, o) not in (None, [])]
            if given:
                raise ConfigError(
                    f"{given[0].replace('_', '-')}: {args.scenario} is a sweep "
                    f"file, which holds the whole sweep; give a scenario to "
                    f"sweep it differently"
                )
            return Sp.loads(data, path.resolve().parent), True
    sc = Rp.resolve_scenario(args.scenario)
    duration = Rp.parse_positive(args.duration, "duration")
    if duration is not None:
        sc = sc.with_duration(duration)
    plant = V.choice("plant", args.plant or "ideal", PLANTS)
    return Sp.build(
        sc,
        args.grid,
        args.sample,
        samples=_int(args.samples, "samples", 1) or 0,
        seed=_int(args.seed, "seed", 0) or 0,
        plant=plant,
        batch_size=_int(args.batch_size, "batch-size", 1) or 1,
        keep_traces=args.keep_traces or "none",
    ), False


def _plant_available(kind: str) -> None:
    if kind == "mujoco":
        try:
            import wmr.plants.mujoco  # noqa: F401
        except ImportError as exc:
            raise ConfigError(f"plant: 'mujoco' is not available: {exc}") from None


def cmd_sweep(args) -> int:
    """``wmr sweep`` (module docstring)."""
    from wmr.outputs import report as Rp
    from wmr.sweep import expand
    from wmr.sweep import results as R
    from wmr.sweep import spec as Sp
    from wmr.sweep.runner import run_sweep
    from wmr.sweep.worker import batching

    workers = executors.check_workers(args.workers)  # an argument: checked first
    spec, from_file = _spec(args)
    _plant_available(spec.plant)
    runs = expand.expand(spec)
    default = Rp.default_out(spec.scenario.name, "sweep")
    out = Rp.check_output(default if args.out is None else args.out, args.force)
    R.State(out).check(args.resume, args.force)  # before a cluster is started for nothing
    executor = executors.make(workers, args.scheduler, args.dask)
    try:
        if not from_file and args.batch_size is None:  # sized for the workers (or as resumed)
            size = (
                R.State(out).recorded_batch_size() if args.resume else None
            ) or expand.auto_batch_size(len(runs), spec.plant, executor.workers)
            spec = replace(spec, batch_size=size)
        batches = expand.plan(spec, runs, batching())
        text = Sp.dumps(spec)
        state = R.State(out, text)
        state.check(args.resume, args.force)
    except BaseException:
        executor.close(cancel=True)
        raise
    summary = run_sweep(
        spec,
        text,
        runs,
        batches,
        out,
        executor,
        state,
        resume=args.resume,
        force=args.force,
        figures=not args.no_figures,
    )
    s = summary.status
    ran = summary.runs - summary.resumed_runs
    rate = ran / summary.run_wall if summary.run_wall > 0 else 0.0
    print(
        f"sweep {spec.scenario.name} [{spec.plant}]: {summary.runs} runs "
        f"({s['completed']} completed, {s['diverged']} diverged, {s['failed']} failed) in "
        f"{summary.batches} batches on {summary.executor}"
        + (f", {summary.resumed_runs} done before (--resume)" if summary.resumed_runs else "")
        + f"; {summary.wall:.1f} s wall ({ran} runs in {summary.run_wall:.1f} s: "
        f"{rate:.3g} runs/s)"
    )
    print(f"wrote {Rp.display_path(out)}/: {', '.join(summary.files)}")
    return 0

"""``wmr scenarios``, ``wmr bench`` (scripts/benchmark.py), ``wmr sweep`` (wmr.sweep) and
``wmr evaluate`` (wmr.evaluate)."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

from wmr.errors import ConfigError


def cmd_scenarios(args) -> int:
    from wmr import presets, scenario

    if args.show is not None:
        sys.stdout.write(scenario.dumps(presets.get(args.show)))
        return 0
    named = presets.catalog()
    width = max(len(n) for n in named)
    for name, sc in named.items():
        print(f"{name:<{width}}  {sc.mode:<10}  {sc.duration:>5g} s  {sc.description}")
    return 0


def _benchmark_script() -> Path | None:
    # wmr/cli/tools.py -> the repository root (the scripts/ beside wmr/)
    here = Path(__file__).resolve().parents[2] / "scripts" / "benchmark.py"
    cwd = Path.cwd() / "scripts" / "benchmark.py"
    for p in (here, cwd):
        if p.is_file():
            return p
    return None


def cmd_bench(args, find_script=_benchmark_script) -> int:
    """``find_script``: where scripts/benchmark.py is (:mod:`wmr.cli` passes its own
    ``_benchmark_script``, read at call time)."""
    script = find_script()
    if script is None:
        raise ConfigError(
            "bench: scripts/benchmark.py not found (it ships with the source "
            "checkout; run wmr bench from the repository)"
        )
    spec = importlib.util.spec_from_file_location("wmr_benchmark_script", script)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    main = getattr(module, "main", None)
    if main is None:
        raise ConfigError(f"bench: {script} has no main()")
    return int(main(list(args.bench_args)) or 0)


def cmd_sweep(args) -> int:
    from wmr.sweep.command import cmd_sweep as sweep

    return sweep(args)


def cmd_evaluate(args) -> int:
    from wmr.evaluate.command import cmd_evaluate as evaluate

    return evaluate(args)

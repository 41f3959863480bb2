"""``wmr scenarios``, ``wmr bench`` (:mod:`wmr.bench`), ``wmr sweep`` (:mod:`wmr.sweep`) and
``wmr evaluate`` (:mod:`wmr.evaluate`)."""

from __future__ import annotations

import sys


def cmd_scenarios(args) -> int:
    from wmr import scenario
    from wmr.scenario import presets

    if args.show is not None:
        sys.stdout.write(scenario.dumps(presets.get(args.show)))
        return 0
    named = presets.catalog()
    width = max(len(n) for n in named)
    for name, sc in named.items():
        print(f"{name:<{width}}  {sc.mode:<10}  {sc.duration:>5g} s  {sc.description}")
    return 0


def cmd_bench(args) -> int:
    """``wmr bench ARGS``: :func:`wmr.bench.command.main` (in the package, so that it runs from
    an installed wheel as from the checkout)."""
    from wmr.bench.command import main

    return int(main(list(args.bench_args)) or 0)


def cmd_sweep(args) -> int:
    from wmr.sweep.command import cmd_sweep as sweep

    return sweep(args)


def cmd_evaluate(args) -> int:
    from wmr.evaluate.command import cmd_evaluate as evaluate

    return evaluate(args)

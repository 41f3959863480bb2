"""The ``wmr evaluate`` command: arguments, validation, the runs, the leaderboard.

    wmr evaluate [CONTROLLER ...] [--suite NAME] [--tasks PATTERNS] [--plants ideal,mujoco]
                 [--quick] [--out DIR] [--force] [--workers N | --scheduler ADDRESS | --dask]
                 [--no-figures]

Everything is checked before anything runs or is written, in this order: ``--workers``, the
controllers (each one's controller is built once for the first task: a plug-in that cannot
be imported or rejects its parameters is one line), the suite and tasks, the plants, the
output directory; then the executor is started. Exit status 0 when the leaderboard is
written, whatever its runs' status (each row says it); 2 for bad input.
"""

from __future__ import annotations

import argparse
import sys
import time

from wmr.errors import PROG, ConfigError
from wmr.sweep import executors

DEFAULT_OUT = "results/evaluate"


def add_arguments(p: argparse.ArgumentParser) -> None:
    """The arguments of ``wmr evaluate`` (definitions only: nothing heavy is imported)."""
    p.add_argument(
        "controllers",
        nargs="*",
        metavar="CONTROLLER",
        help="a built-in (paper-dob, paper-no-dob, lqr, smc, adrc, mpc; default: all of "
        "them), a plug-in package.module:ClassName or file.py:ClassName, or a scenario "
        ".toml whose controller to score",
    )
    p.add_argument("--suite", default="standard", metavar="NAME", help="the suite (standard)")
    p.add_argument(
        "--tasks",
        metavar="PATTERNS",
        help="comma-separated task names or glob patterns (default: every task)",
    )
    p.add_argument(
        "--plants",
        metavar="LIST",
        help="comma-separated plants (default: ideal, plus mujoco if available)",
    )
    p.add_argument(
        "--quick",
        action="store_true",
        help="every duration x 0.1 (checks and tests, not a benchmark)",
    )
    p.add_argument("--out", metavar="DIR", help=f"output directory (default: {DEFAULT_OUT})")
    p.add_argument("--force", action="store_true", help="replace a non-empty --out")
    executors.add_arguments(p, "the suite")
    p.add_argument("--no-figures", action="store_true", help="write the tables only, no PNGs")
    p.add_argument(
        "--videos",
        action="store_true",
        help="also film the best and the worst MuJoCo run (videos/best.mp4, worst.mp4; "
        "off-screen MuJoCo rendering, MUJOCO_GL=egl without a display)",
    )


def _progress(total: int):
    from tqdm import tqdm

    bar = tqdm(total=total, desc="evaluate", unit="run", leave=False, disable=None)
    failed = 0

    def step(row: dict) -> None:
        nonlocal failed
        failed += row["status"] != "completed"
        bar.set_postfix_str(f"{failed} failed", refresh=False)
        bar.update(1)

    return step, bar


def _header(suite, tasks, plants, contestants, scale) -> dict:
    from wmr.evaluate import suite as S

    return {
        "suite": suite,
        "suite_version": S.SUITE_VERSION,
        "digest": S.digest(tasks),
        "scale": scale,
        "tasks": len(tasks),
        "task_names": [t.name for t in tasks],
        "plants": list(plants),
        "controllers": {c.name: c.spec for c in contestants},
    }


def cmd_evaluate(args) -> int:
    """``wmr evaluate`` (module docstring)."""
    from wmr.cli.inputs import _parse_plants, output_dir
    from wmr.evaluate import contestants as C
    from wmr.evaluate import suite as S
    from wmr.evaluate.runner import evaluate, plan
    from wmr.outputs import report as R
    from wmr.outputs.outdir import OutputDir

    workers = executors.check_workers(args.workers)
    contestants = C.resolve_all(args.controllers)
    tasks = S.select(args.suite, args.tasks)
    plants, notes = _parse_plants(args.plants)
    tasks = tuple(t for t in tasks if any(p in t.plants for p in plants))
    if not tasks:
        raise ConfigError(
            f"tasks: none of the selected tasks runs on {', '.join(plants)} "
            f"(slope and slippery are MuJoCo only)"
        )
    scale = S.QUICK_SCALE if args.quick else 1.0
    runs = plan(tasks, plants, contestants, scale)
    for c in contestants:  # each controller built once: bad plug-ins are one line, now
        C.check(c, next(r.scenario for r in runs if r.controller == c.name))
    if args.videos:
        if "mujoco" not in plants:
            raise ConfigError("videos: the films are of MuJoCo runs; add mujoco to --plants")
        from wmr.render.backend import check_backend

        check_backend()  # before the runs: a missing GL backend is one line, nothing written
    out = output_dir(args.out, DEFAULT_OUT, args.force)
    for note in notes:
        print(f"{PROG}: {note}", file=sys.stderr)
    header = _header(args.suite, tasks, plants, contestants, scale)

    t0 = time.perf_counter()
    executor = executors.make(workers, args.scheduler, args.dask)
    step, bar = _progress(len(runs))
    try:
        with executor:
            rows, run_wall = evaluate(runs, executor, step)
    finally:
        bar.close()
    from wmr.evaluate import leaderboard as L

    with OutputDir(out, force=args.force) as tmp:
        summary, files = L.write(tmp, rows, header)
        (tmp / "tasks.md").write_text(S.markdown(tasks, scale), encoding="utf-8")
        files.append("tasks.md")
        if not args.no_figures:
            files += _figures(tmp, L.rank(rows), runs)
        if args.videos:
            files += _videos(tmp, L.rank(rows), runs)
    wall = time.perf_counter() - t0
    failed = sum(r["status"] != "completed" for r in rows)
    print(
        f"evaluate {args.suite} v{S.SUITE_VERSION}{' (--quick)' if args.quick else ''}: "
        f"{len(tasks)} tasks x {len(contestants)} controllers = {len(runs)} runs on "
        f"{executor.description} ({len(runs) - failed} completed, {failed} failed); "
        f"runs {run_wall:.1f} s, {wall:.1f} s in all"
    )
    for o in summary:
        print(
            f"  {o['controller']:<16} mean rank {o['mean_rank']:.2f}, {o['wins']} wins, "
            f"{o['failures']} failures, mean rms position error "
            f"{R.fmt(o['mean_rms_pos_error'])} m"
        )
    print(
        f"wrote {R.display_path(out)}/: {', '.join(files[:6])}"
        + (f" and {len(files) - 6} figures and videos" if len(files) > 6 else "")
    )
    return 0


def _figures(tmp, ranked, runs) -> list[str]:
    """The per-task figures, the overview and the best and worst runs' paths (rerun here
    with their traces: every run is deterministic)."""
    from wmr.evaluate import figures as F
    from wmr.evaluate.runner import simulate
    from wmr.plots import run as P
    from wmr.plots.style import save

    (tmp / "figures").mkdir()
    names = []
    for task in dict.fromkeys(r["task"] for r in ranked):
        save(F.task_bars(task, ranked), tmp / "figures" / f"task-{task}.png")
        names.append(f"figures/task-{task}.png")
    save(F.overview(ranked), tmp / "figures" / "overview.png")
    names.append("figures/overview.png")
    index = {(r.task, r.plant, r.controller): r for r in runs}
    for which, row in F.best_and_worst(ranked).items():
        run = index[(row["task"], row["plant"], row["controller"])]
        _, trace = simulate(run, keep=True)
        if trace is None or len(trace) == 0:
            continue
        label = f"{row['controller']} on {row['task']} [{row['plant']}]"
        fig = P.path([(label, trace)])
        fig.suptitle(
            f"{which} run: {label}, "
            + (
                f"rms position error {row['rms_pos_error']:.3g} m"
                if row["status"] == "completed"
                else row["failure"]
            ),
            fontsize="medium",
        )
        save(fig, tmp / "figures" / f"path-{which}.png")
        names.append(f"figures/path-{which}.png")
    return names


def _videos(tmp, ranked, runs) -> list[str]:
    """videos/best.mp4 and videos/worst.mp4: the best and worst MuJoCo runs
    (:func:`wmr.evaluate.figures.best_and_worst` among them) filmed from above, each rerun
    through the filmed single-run loop (its trace is the run's; a failed run is filmed up to
    the last frame before it failed)."""
    from wmr.errors import DivergedError
    from wmr.evaluate import figures as F
    from wmr.render.video import render_to_file

    (tmp / "videos").mkdir()
    index = {(r.task, r.plant, r.controller): r for r in runs}
    names = []
    for which, row in F.best_and_worst([r for r in ranked if r["plant"] == "mujoco"]).items():
        sc = index[(row["task"], row["plant"], row["controller"])].scenario
        duration = sc.duration if row["status"] == "completed" else row["failed_at"]
        if not duration > 0:  # failed before its first step (NaN or 0): nothing to film
            continue
        try:
            render_to_file(
                sc, tmp / "videos" / f"{which}.mp4", duration=duration, camera="top", progress=False
            )
        except DivergedError:  # the frame before the failure still diverged: no film
            continue
        names.append(f"videos/{which}.mp4")
    return names

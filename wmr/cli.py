"""The ``wmr`` command.

    wmr run SCENARIO [--plant ideal|mujoco] [--duration S] [--out DIR] [--force]
                     [--no-figures] [--video]
    wmr render SCENARIO [--out DIR] [--width PX] [--height PX] [--fps N] [--camera track|top]
                        [--quality fast|pretty] [--duration S] [--force]
    wmr reproduce [--plants ideal,mujoco] [--out DIR] [--force] [--duration-scale F]
                  [--no-video]
    wmr scenarios [--show NAME]
    wmr compare SCENARIO [--out DIR] [--duration S] [--force]
    wmr study rejection|noise [--out DIR] [--plants ideal,mujoco] [--quick] [--force]
    wmr bench [--only ideal,mujoco,render] [--repeat N] [--json FILE]

SCENARIO is a named scenario (``wmr scenarios``: the presets and the study scenarios) or the
path of a TOML file, resolved by :func:`wmr.report.resolve_scenario` for every command.

Exit status (:mod:`wmr.errors`):

* 0 (``EXIT_OK``): success.
* 2 (``EXIT_BAD_INPUT``): bad input, or a file-system fault (no space, read-only, a name too
  long): one line ``wmr: error: <field>: ...`` on stderr naming the field or the path, no
  traceback, nothing written. Also an output directory that exists (or that another run filled
  meanwhile) without ``--force``.
* 3 (``EXIT_DIVERGED``): the run diverged. One line ``wmr: error: diverged at t = ... s:
  <cause>``; the output directory is written all the same, with the partial trace up to the
  last good step (``trace.npz``) and ``metrics.json`` holding ``"status": "diverged"``,
  ``"diverged_at"`` [s], ``"cause"`` and the metrics of that finite partial trace.
  ``wmr reproduce`` is a report of many runs: a run that diverges is one of its results (its
  row and a note name it), and the command exits 0 once the report is written.
* 128 + signal number when stopped by a signal: 130 for SIGINT (Ctrl-C), 143 for SIGTERM
  (``kill``, ``timeout``, container stops), 129 for SIGHUP. The three are handled alike
  (:mod:`wmr.interrupts`): the partial output is removed, a second signal cannot interrupt
  that cleanup, and nothing is left behind.

Every input, including the scenario with its overrides applied and the output directory, is
validated before anything is written; the output appears only when complete, claimed
atomically (:class:`wmr.outdir.OutputDir`: of two runs into one new ``--out`` exactly one
succeeds).
"""

from __future__ import annotations

import argparse
import importlib
import importlib.util
import os
import sys
import time
from pathlib import Path

from wmr import __version__, interrupts
from wmr import _validate as V
from wmr.errors import (
    EXIT_BAD_INPUT,
    EXIT_DIVERGED,
    EXIT_INTERRUPTED,
    EXIT_OK,
    ConfigError,
    DivergedError,
    WmrError,
)
from wmr.errors import one_line

PROG = "wmr"


class Parser(argparse.ArgumentParser):
    """argparse with wmr's one-line error format: ``wmr: error: <message> (see '<prog>
    --help')``, exit 2 (the usage is in --help, not repeated on every error)."""

    def error(self, message: str):  # noqa: D401
        self.exit(2, f"{PROG}: error: {one_line(message)} (see '{self.prog} --help')\n")


# --- input resolution (no side effects) -------------------------------------------------------

def _plant_available(kind: str, strict: bool = True) -> None:
    """Raise ConfigError if plant ``kind`` is unknown or cannot be imported here.

    ``strict``: only an ImportError means "not available" (any other failure while importing
    is a bug and propagates); otherwise any exception does (default plant detection).
    """
    from wmr.plants import PLANTS

    V.choice("plant", kind, PLANTS)
    if kind == "mujoco":
        try:
            importlib.import_module("wmr.plants.mujoco")
        except ImportError as exc:
            raise ConfigError(f"plant: 'mujoco' is not available: {one_line(exc)}") from None
        except Exception as exc:
            if strict:
                raise
            raise ConfigError(f"plant: 'mujoco' is not available: {type(exc).__name__}: "
                              f"{one_line(exc)}") from None


def _make_plant(kind: str, scenario):
    """Build the plant before any output exists, so its failures are input errors."""
    from wmr.plants import make_plant

    _plant_available(kind)
    try:
        return make_plant(kind, scenario)
    except ImportError as exc:
        raise ConfigError(f"plant: {kind!r} is not available: {exc}") from None


def output_dir(out: str | None, default: str | Path, force: bool) -> Path:
    """``--out`` (``default`` when not given; an empty ``--out ""`` is an error), checked by
    :func:`wmr.report.check_output`: an absolute path. No side effects."""
    from wmr import report as R

    return R.check_output(default if out is None else out, force)


def scenario_and_out(args, suffix: str):
    """``SCENARIO`` with ``--duration`` applied, and the checked output directory (default
    ``results/<scenario>-<suffix>``). No side effects."""
    from wmr import report as R

    sc = R.resolve_scenario(args.scenario)
    duration = R.parse_positive(args.duration, "duration")
    if duration is not None:
        sc = sc.with_duration(duration)
    return sc, output_dir(args.out, R.default_out(sc.name, suffix), args.force)


# --- commands ---------------------------------------------------------------------------------

def cmd_run(args) -> int:
    from wmr import loop
    from wmr import report as R
    from wmr.plants import PLANTS

    V.choice("plant", args.plant, PLANTS)  # before the default --out, which is named after it
    sc, out = scenario_and_out(args, args.plant)
    if args.video:
        if args.plant != "mujoco":
            raise ConfigError(f"video: --video renders the MuJoCo plant; got --plant {args.plant} "
                              "(use --plant mujoco)")
        from wmr import render

        _plant_available("mujoco")
        render.RenderOptions(duration=sc.duration).for_scenario(sc)  # fps vs control rate
        render.ffmpeg_path()
        render.check_backend()  # before anything is written; render_to_file builds the plant
        plant = None
    else:
        plant = _make_plant(args.plant, sc)

    t0 = time.perf_counter()
    diverged = None
    with R.OutputDir(out, force=args.force) as tmp:
        try:
            if args.video:  # one simulation, filmed: the trace is bit-identical to an unfilmed run
                trace = render.render_to_file(sc, tmp / "video.mp4", duration=sc.duration)
            else:
                trace = loop.run(sc, plant)  # closes the plant
        except DivergedError as exc:  # the partial trace is a result too: written, then exit 3
            trace, diverged = exc.trace, exc
            (tmp / "video.mp4").unlink(missing_ok=True)  # --video: the aborted stream
        record, figures = R.write_run(tmp, sc, args.plant, trace, figures=not args.no_figures,
                                      diverged=diverged)
    wall = time.perf_counter() - t0
    if diverged is not None:
        _say_diverged(out, f"{sc.name} [{args.plant}]", diverged)
        raise diverged
    print(f"{sc.name} [{args.plant}]: {sc.duration:g} s simulated, {sc.steps} steps, "
          f"{wall:.2f} s wall")
    keys = ["rms_de_v", "rms_de_w", "final_abs_de_v", "final_abs_de_w"]
    if sc.mode == "trajectory":
        keys += ["final_pos_error", "final_abs_theta_e"]
    print("  " + ", ".join(f"{k} = {R.fmt(record.get(k))}" for k in keys))
    print(f"wrote {R.display_path(out)}/: trace.npz, metrics.json, scenario.toml"
          + (f", {len(figures)} figures" if figures else "")
          + (", video.mp4" if args.video else ""))
    return 0


def _say_diverged(out: Path, label: str, exc: DivergedError) -> None:
    """The stdout summary of a diverged run; the error line itself comes from main()."""
    from wmr import report as R

    n = 0 if exc.trace is None else len(exc.trace)
    print(f"{label}: diverged at t = {exc.time:.6g} s (step {exc.step}); {n} good samples "
          f"kept; wrote {R.display_path(out)}/ (metrics.json: status diverged)")


def cmd_render(args) -> int:
    from wmr import render

    return render.cli_render(args)


def _parse_plants(text: str | None) -> tuple[list[str], list[str]]:
    """``--plants`` -> (plants, notes). Default: ideal, plus mujoco if it imports."""
    notes = []
    if text is None:
        plants = ["ideal"]
        try:
            _plant_available("mujoco", strict=False)
            plants.append("mujoco")
        except ConfigError as exc:
            why = str(exc).removeprefix("plant: 'mujoco' is not available: ")
            notes.append(f"MuJoCo plant skipped ({why}); running the ideal plant only.")
        return plants, notes
    plants = [p.strip() for p in text.split(",") if p.strip()]
    if not plants:
        raise ConfigError("plants: expected a comma-separated list such as 'ideal,mujoco'")
    if len(set(plants)) != len(plants):
        raise ConfigError(f"plants: {text!r} names a plant twice")
    for p in plants:
        _plant_available(p)
    return plants, notes


REPRODUCE_VIDEOS = ("paper-circle", "tuned-circle")


def cmd_reproduce(args) -> int:
    from wmr import loop, plots, presets
    from wmr import report as R

    scale = R.parse_positive(args.duration_scale, "duration-scale")
    names = list(presets.PAPER_PRESETS) + list(presets.TUNED_PRESETS)
    scenarios = [presets.get(n) for n in names]
    if scale is not None and scale != 1.0:
        scenarios = [s.with_duration(s.duration * scale) for s in scenarios]
    out = output_dir(args.out, "results/reproduce", args.force)
    plants, notes = _parse_plants(args.plants)
    if scale is not None and scale != 1.0:
        notes.append(f"Durations scaled by {scale:g} from the presets' (--duration-scale).")
    videos = [] if args.no_video or "mujoco" not in plants else list(REPRODUCE_VIDEOS)
    if videos:
        from wmr import render
        from wmr.errors import BackendError

        try:
            render.check_backend()
        except BackendError as exc:  # the main job still runs; only the videos are skipped
            notes.append(f"Videos skipped: {exc}")
            videos = []
    for note in notes:
        print(f"{PROG}: {note}", file=sys.stderr)

    t0 = time.perf_counter()
    results: list[R.RunResult] = []
    diverged: list[tuple[str, DivergedError]] = []  # (run label, error), recorded per run
    with R.OutputDir(out, force=args.force) as tmp:
        for sc in scenarios:
            for kind in plants:
                plant = _make_plant(kind, sc)
                try:
                    trace, exc = loop.run(sc, plant), None  # closes the plant
                except DivergedError as err:
                    trace, exc = err.trace, err
                    diverged.append((f"{sc.name} [{kind}]", err))
                rel = Path(R.safe_name(f"{sc.name}-{kind}"))
                (tmp / rel).mkdir()
                record, figs = R.write_run(tmp / rel, sc, kind, trace, diverged=exc)
                if trace is not None:
                    results.append(R.RunResult(sc, kind, trace, record, rel, figs))
                print(f"  {sc.name:<15} {kind:<7} "
                      + (f"DIVERGED at t = {exc.time:.6g} s: {exc.cause}; " if exc else "")
                      + f"rms_de_v = {R.fmt(record.get('rms_de_v'))}, "
                      f"rms_de_w = {R.fmt(record.get('rms_de_w'))}"
                      + (f", final_pos_error = {R.fmt(record['final_pos_error'])}"
                         if "final_pos_error" in record else ""), flush=True)
        notes += [f"{label} diverged at t = {exc.time:.6g} s: {exc.cause} (its row: the "
                  f"partial trace up to there)" for label, exc in diverged]
        for r in results:
            sc = r.scenario
            if r.record["status"] != "completed":
                continue  # no video of a run that diverged
            if sc.name in videos and r.plant == "mujoco":  # a separate, filmed run
                rel = r.directory / "video.mp4"
                dur = min(sc.duration, render.DEFAULT_DURATION)
                render.render_to_file(sc, tmp / rel, duration=dur)
                r.video = "video.mp4"
                notes.append(f"Video of {sc.name} on the MuJoCo plant (first {dur:g} s, "
                             f"tracking camera): [{rel}]({rel})")
                print(f"  {sc.name:<15} mujoco  video: {rel}", flush=True)
        by_preset: dict[str, list] = {}
        for r in results:
            by_preset.setdefault(r.scenario.name, []).append((r.plant, r.trace))
        captions = {}
        for stem, fig in plots.paper_figures(by_preset).items():
            plots.save(fig, tmp / f"{stem}.png")
            preset, caption, _ = plots.PAPER_FIGURES[stem]
            captions[f"{stem}.png"] = f"{caption} ({preset})"
        R.write_report(tmp / "report.md", results, captions, notes)
    wall = time.perf_counter() - t0
    print(f"reproduce: {len(results)} runs on {', '.join(plants)} in {wall:.1f} s; "
          f"wrote {R.display_path(out)}/report.md and {len(captions)} paper figures"
          + (f"; {len(diverged)} diverged" if diverged else ""))
    # A diverged run is one of the results (paper-ramp on MuJoCo tips over with the paper's
    # unlimited torques): it is in the report and was named above; the report is complete.
    for label, exc in diverged:
        print(f"{PROG}: note: {label} diverged at t = {exc.time:.6g} s: {exc.cause} (in the "
              f"report)", file=sys.stderr)
    return 0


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


# --- compare and study (wmr.compare, wmr.studies) ---------------------------------------------

def cmd_compare(args) -> int:
    from wmr import compare as C
    from wmr import loop
    from wmr import report as R

    sc, out = scenario_and_out(args, "compare")
    plants = {kind: _make_plant(kind, sc) for kind in C.PLANTS}  # both, before any output

    t0 = time.perf_counter()
    traces, diverged = {}, None
    with R.OutputDir(out, force=args.force) as tmp:
        try:
            for kind in C.PLANTS:  # as C.compare, but a divergence keeps what was run
                try:
                    traces[kind] = loop.run(sc, plants.pop(kind), progress=False)  # closes it
                except DivergedError as exc:
                    diverged = (kind, exc)
                    break
        finally:
            for plant in plants.values():  # not run: a plant before it diverged
                plant.close()
        if diverged is None:
            comparison = C.from_traces(sc, traces)
            files = C.write(tmp, comparison)
        else:  # no comparison: the finished trace(s) and the diverged run's partial one
            kind, exc = diverged
            for done, trace in traces.items():
                trace.save(tmp / f"trace-{done}.npz")
            R.write_run(tmp, sc, kind, exc.trace, diverged=exc, trace_name=f"trace-{kind}.npz")
    wall = time.perf_counter() - t0
    if diverged is not None:
        _say_diverged(out, f"{sc.name} [{diverged[0]}]", diverged[1])
        raise diverged[1]
    d = comparison.difference
    print(f"{sc.name}: ideal vs mujoco, {sc.duration:g} s simulated each, {wall:.2f} s wall")
    print(f"  max_abs_dv = {R.fmt(d['max_abs_dv'])} m/s, max_abs_domega = "
          f"{R.fmt(d['max_abs_domega'])} rad/s, max_pos_diff = {R.fmt(d['max_pos_diff'])} m")
    print(f"wrote {R.display_path(out)}/: {', '.join(files)}")
    return 0


STUDIES = ("rejection", "noise", "saturation")


def cmd_study(args) -> int:
    from dataclasses import replace

    from wmr import report as R
    from wmr import studies as S

    V.choice("study", args.name, STUDIES)
    out = output_dir(args.out, Path("results") / f"study-{args.name}", args.force)
    if args.plants is not None:
        plants, notes = _parse_plants(args.plants)
    elif args.quick:
        plants, notes = ["ideal"], []
    else:
        plants, notes = _parse_plants(None)
    for note in notes:
        print(f"{PROG}: {note}", file=sys.stderr)
    def say(msg: str) -> None:
        print(f"  {msg}", flush=True)

    ncfg = replace(S.QUICK_NOISE if args.quick else S.NoiseConfig(), plants=tuple(plants))
    wall = {}
    t0 = time.perf_counter()
    with R.OutputDir(out, force=args.force) as tmp:
        if args.name == "rejection":
            cfg = replace(S.QUICK_REJECTION if args.quick else S.RejectionConfig(),
                          plants=tuple(plants))
            rows = S.rejection_study(cfg, progress=say)
            wall["rejection"] = time.perf_counter() - t0
            noise_rows = S.noise_study(ncfg, progress=say)
            wall["noise"] = time.perf_counter() - t0 - wall["rejection"]
            files = S.write_rejection(tmp, rows, cfg, noise_rows, ncfg)
        elif args.name == "saturation":  # wmr.studies.saturation
            files = S.saturation.run_command(tmp, plants, args.quick, progress=say)
            wall["saturation"] = time.perf_counter() - t0
        else:
            rows = S.noise_study(ncfg, progress=say)
            wall["noise"] = time.perf_counter() - t0
            files = S.write_noise(tmp, rows, ncfg)
    # wall times on stdout only: summary.md stays identical across reruns
    print(f"study {args.name}: {', '.join(plants)}; "
          + ", ".join(f"{k} {v:.1f} s" for k, v in wall.items())
          + f", {time.perf_counter() - t0:.1f} s in all; "
          f"wrote {R.display_path(out)}/: {', '.join(files)}")
    return 0


def _benchmark_script() -> Path | None:
    here = Path(__file__).resolve().parents[1] / "scripts" / "benchmark.py"
    cwd = Path.cwd() / "scripts" / "benchmark.py"
    for p in (here, cwd):
        if p.is_file():
            return p
    return None


def cmd_bench(args) -> int:
    script = _benchmark_script()
    if script is None:
        raise ConfigError("bench: scripts/benchmark.py not found (it ships with the source "
                          "checkout; run wmr bench from the repository)")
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


# --- parser -----------------------------------------------------------------------------------

def build_parser() -> argparse.ArgumentParser:
    p = Parser(prog=PROG, description="Disturbance-observer control of a differential-drive "
                                       "mobile robot: runs, paper reproduction, figures.")
    p.add_argument("--version", action="version", version=f"{PROG} {__version__}")
    sub = p.add_subparsers(dest="command", metavar="COMMAND", parser_class=Parser)
    sub.required = True

    r = sub.add_parser("run", help="run one scenario (preset or TOML file)",
                       description="Run one scenario and write trace.npz, metrics.json, "
                                   "scenario.toml and figures to --out.")
    r.add_argument("scenario", metavar="SCENARIO",
                   help="preset name (see `wmr scenarios`) or path to a TOML file")
    r.add_argument("--plant", default="ideal", metavar="PLANT",
                   help="ideal (default) or mujoco")
    r.add_argument("--duration", metavar="S", help="override the duration [s] (finite, > 0)")
    r.add_argument("--out", metavar="DIR", help="output directory "
                                                "(default: results/<scenario>-<plant>)")
    r.add_argument("--force", action="store_true", help="replace a non-empty --out")
    r.add_argument("--no-figures", action="store_true", help="write data only, no PNGs")
    r.add_argument("--video", action="store_true",
                   help="also write video.mp4 of the whole run (MuJoCo plant; 640x480, 30 fps, "
                        "track camera; use `wmr render` for options)")
    r.set_defaults(func=cmd_run)

    v = sub.add_parser("render", help="off-screen video of a MuJoCo run (MP4)",
                       description="Run a scenario on the MuJoCo plant and write DIR/video.mp4 "
                                   "(H.264), trace.npz and scenario.toml.")
    from wmr.render import (
        add_render_arguments,  # argument definitions only: no GL import
    )

    add_render_arguments(v)
    v.set_defaults(func=cmd_render)

    q = sub.add_parser("reproduce", help="run the paper and tuned presets; figures and report",
                       description="Run the paper presets (Figs 2-8) and the tuned presets on "
                                   "each plant; write DIR/<preset>-<plant>/, the paper figures "
                                   "and DIR/report.md.")
    q.add_argument("--out", default="results/reproduce", metavar="DIR",
                   help="output directory (default: results/reproduce)")
    q.add_argument("--force", action="store_true", help="replace a non-empty --out")
    q.add_argument("--plants", metavar="LIST",
                   help="comma-separated plants (default: ideal, plus mujoco if available)")
    q.add_argument("--duration-scale", metavar="F",
                   help="multiply every preset's duration by F > 0 (quick looks, tests)")
    q.add_argument("--no-video", action="store_true",
                   help="skip the MuJoCo videos of paper-circle and tuned-circle")
    q.set_defaults(func=cmd_reproduce)

    s = sub.add_parser("scenarios", help="list the presets",
                       description="List the presets with their one-line descriptions.")
    s.add_argument("--show", metavar="NAME", help="print preset NAME as scenario TOML")
    s.set_defaults(func=cmd_scenarios)

    c = sub.add_parser("compare", help="run one scenario on both plants and compare them",
                       description="Run SCENARIO on the ideal and the MuJoCo plant; write "
                                   "report.md, comparison.json, overlaid figures and both traces "
                                   "to --out.")
    c.add_argument("scenario", metavar="SCENARIO",
                   help="preset name, study scenario (study-incline, ...) or TOML file")
    c.add_argument("--duration", metavar="S", help="override the duration [s] (finite, > 0)")
    c.add_argument("--out", metavar="DIR",
                   help="output directory (default: results/<scenario>-compare)")
    c.add_argument("--force", action="store_true", help="replace a non-empty --out")
    c.set_defaults(func=cmd_compare)

    st = sub.add_parser("study", help="disturbance-rejection or measurement-noise study",
                        description="rejection: sweep the disturbance frequency for each "
                                    "observer (dob, none, tde, eso) on each plant, against the "
                                    "analytic curves (also runs the noise study); noise: seeded "
                                    "measurement noise per observer. Writes CSV/JSON, PNG figures "
                                    "and summary.md to --out.")
    st.add_argument("name", metavar="STUDY", help="rejection, noise or saturation")
    st.add_argument("--out", metavar="DIR",
                    help="output directory (default: results/study-<STUDY>)")
    st.add_argument("--plants", metavar="LIST",
                    help="comma-separated plants (default: ideal, plus mujoco if available; "
                         "--quick: ideal)")
    st.add_argument("--quick", action="store_true",
                    help="three frequencies, short runs (checks and tests)")
    st.add_argument("--force", action="store_true", help="replace a non-empty --out")
    st.set_defaults(func=cmd_study)

    b = sub.add_parser("bench", help="run scripts/benchmark.py (source checkout only)",
                       description="Run the benchmark script scripts/benchmark.py; remaining "
                                   "arguments are passed to it (`wmr bench --help`).")
    b.add_argument("bench_args", nargs=argparse.REMAINDER, metavar="ARGS")
    b.set_defaults(func=cmd_bench)

    from wmr.sweep.command import add_arguments as add_sweep_arguments  # definitions only

    w = sub.add_parser("sweep", help="grid sweeps and Monte Carlo of one scenario, in batches",
                       description="Run SCENARIO with fields varied over a grid (--grid) and/or "
                                   "random draws (--sample), in batches on local processes or a "
                                   "Dask cluster; write results.parquet, results.csv, sweep.toml "
                                   "and summary figures to --out.")
    add_sweep_arguments(w)
    w.set_defaults(func=cmd_sweep)
    p.commands = sub.choices  # name -> subparser (for errors that point to its --help)
    return p


def _stdout_closed() -> bool:
    """Whether standard output's reader has gone (a flush raises BrokenPipeError)."""
    try:
        sys.stdout.flush()
    except BrokenPipeError:
        return True
    except (OSError, ValueError):
        return False
    return False


def main(argv: list[str] | None = None) -> int:
    """Run the ``wmr`` command with ``argv`` (default ``sys.argv[1:]``); return the exit code
    (module docstring). SIGINT, SIGTERM and SIGHUP are handled for the whole call
    (:func:`wmr.interrupts.handled`). (``import wmr`` has set ``MUJOCO_GL=egl`` unless the
    caller chose a backend.)"""
    from wmr import report as R

    committed = len(R.COMMITTED)
    with interrupts.handled():
        try:
            return _main(argv)
        except interrupts.Interrupted as exc:
            done = R.COMMITTED[committed:]  # a signal that came while the output was renamed
            wrote = (f"; {', '.join(R.display_path(p) + '/' for p in done)} had been written "
                     f"completely" if done else "; nothing written")
            print(f"{PROG}: interrupted by {exc.name}{wrote}", file=sys.stderr)
            return exc.exit_code
        except KeyboardInterrupt:  # outside the main thread: Python's default SIGINT
            print(f"{PROG}: interrupted; nothing written", file=sys.stderr)
            return EXIT_INTERRUPTED


def _main(argv: list[str] | None) -> int:
    parser = build_parser()
    argv = sys.argv[1:] if argv is None else list(argv)
    try:
        if argv[:1] == ["bench"]:  # everything after `bench` belongs to the script, --help too
            args = argparse.Namespace(func=cmd_bench, bench_args=argv[1:])
        else:
            args, extra = parser.parse_known_args(argv)
            if extra:  # reported by the command's parser: "see 'wmr run --help'"
                parser.commands[args.command].error(
                    f"unrecognized arguments: {' '.join(extra)}")
    except SystemExit as exc:  # usage errors (2), --help / --version (0)
        return exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 2)
    try:
        if args.func is not cmd_bench:
            # Every command builds the MJCF (the ideal plant's parameters come from it): import
            # MuJoCo first so that an unusable MUJOCO_GL is one line, not a traceback.
            from wmr.render import import_mujoco

            import_mujoco()
        return args.func(args)
    except DivergedError as exc:  # the partial result has been written (exit 3, not 2)
        print(f"{PROG}: error: {one_line(exc)}", file=sys.stderr)
        return EXIT_DIVERGED
    except WmrError as exc:
        print(f"{PROG}: error: {one_line(exc)}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except MemoryError as exc:  # e.g. a duration / record_every whose trace cannot be allocated
        print(f"{PROG}: error: out of memory ({one_line(exc)}); shorten duration or raise "
              f"record_every", file=sys.stderr)
        return EXIT_BAD_INPUT
    except BrokenPipeError as exc:
        if not _stdout_closed():  # e.g. ffmpeg died while a video was written: an error
            print(f"{PROG}: error: {one_line(exc)}", file=sys.stderr)
            return EXIT_BAD_INPUT
        # `wmr scenarios | head`: the reader went away; nothing more to say
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return EXIT_OK
    except OSError as exc:
        from wmr import report as R

        if not R.is_fs_error(exc):  # anything else is a bug: its traceback is wanted
            raise
        # a file-system fault outside an output directory (a --json file, a cache): one line
        where = (f" {V.show(R.display_path(os.fsdecode(exc.filename)), 160)}"
                 if exc.filename else "")
        print(f"{PROG}: error: cannot write{where}: {exc.strerror or exc}", file=sys.stderr)
        return EXIT_BAD_INPUT


if __name__ == "__main__":
    sys.exit(main())

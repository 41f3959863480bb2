"""The ``wmr`` command line: its argparse definitions and one-line usage errors."""

from __future__ import annotations

import argparse

from wmr import __version__
from wmr.errors import PROG, one_line


class Parser(argparse.ArgumentParser):
    """argparse with wmr's one-line error format: ``wmr: error: <message> (see '<prog>
    --help')``, exit 2 (the usage is in --help, not repeated on every error)."""

    def error(self, message: str):  # noqa: D401
        """``message`` as one line on stderr, then exit status 2 (argparse's usage errors)."""
        self.exit(2, f"{PROG}: error: {one_line(message)} (see '{self.prog} --help')\n")


def build_parser(commands) -> argparse.ArgumentParser:
    """The parser of every subcommand. ``commands``: the namespace (:mod:`wmr.cli`) whose
    ``cmd_<name>`` functions the subcommands call, read each time a parser is built."""
    p = Parser(
        prog=PROG,
        description="Disturbance-observer control of a differential-drive "
        "mobile robot: runs, paper reproduction, figures.",
    )
    p.add_argument("--version", action="version", version=f"{PROG} {__version__}")
    sub = p.add_subparsers(dest="command", metavar="COMMAND", parser_class=Parser)
    sub.required = True

    r = sub.add_parser(
        "run",
        help="run one scenario (preset or TOML file)",
        description="Run one scenario and write trace.npz, metrics.json, "
        "scenario.toml and figures to --out.",
    )
    r.add_argument(
        "scenario",
        metavar="SCENARIO",
        help="preset name (see `wmr scenarios`) or path to a TOML file",
    )
    r.add_argument("--plant", default="ideal", metavar="PLANT", help="ideal (default) or mujoco")
    r.add_argument("--duration", metavar="S", help="override the duration [s] (finite, > 0)")
    r.add_argument(
        "--out", metavar="DIR", help="output directory (default: results/<scenario>-<plant>)"
    )
    r.add_argument("--force", action="store_true", help="replace a non-empty --out")
    r.add_argument("--no-figures", action="store_true", help="write data only, no PNGs")
    r.add_argument(
        "--video",
        action="store_true",
        help="also write video.mp4 of the whole run (MuJoCo plant; 640x480, 30 fps, "
        "track camera; use `wmr render` for options)",
    )
    r.set_defaults(func=commands.cmd_run)

    v = sub.add_parser(
        "render",
        help="off-screen video of a MuJoCo run (MP4)",
        description="Run a scenario on the MuJoCo plant and write DIR/video.mp4 "
        "(H.264), trace.npz and scenario.toml.",
    )
    from wmr.render import (
        add_render_arguments,  # argument definitions only: no GL import
    )

    add_render_arguments(v)
    v.set_defaults(func=commands.cmd_render)

    q = sub.add_parser(
        "reproduce",
        help="run the paper and tuned presets; figures and report",
        description="Run the paper presets (Figs 2-8) and the tuned presets on "
        "each plant; write DIR/<preset>-<plant>/, the paper figures "
        "and DIR/report.md.",
    )
    q.add_argument(
        "--out",
        default="results/reproduce",
        metavar="DIR",
        help="output directory (default: results/reproduce)",
    )
    q.add_argument("--force", action="store_true", help="replace a non-empty --out")
    q.add_argument(
        "--plants",
        metavar="LIST",
        help="comma-separated plants (default: ideal, plus mujoco if available)",
    )
    q.add_argument(
        "--duration-scale",
        metavar="F",
        help="multiply every preset's duration by F > 0 (quick looks, tests)",
    )
    q.add_argument(
        "--no-video",
        action="store_true",
        help="skip the MuJoCo videos of paper-circle and tuned-circle",
    )
    q.set_defaults(func=commands.cmd_reproduce)

    s = sub.add_parser(
        "scenarios",
        help="list the presets",
        description="List the presets with their one-line descriptions.",
    )
    s.add_argument("--show", metavar="NAME", help="print preset NAME as scenario TOML")
    s.set_defaults(func=commands.cmd_scenarios)

    c = sub.add_parser(
        "compare",
        help="run one scenario on both plants and compare them",
        description="Run SCENARIO on the ideal and the MuJoCo plant; write "
        "report.md, comparison.json, overlaid figures and both traces "
        "to --out.",
    )
    c.add_argument(
        "scenario",
        metavar="SCENARIO",
        help="preset name, study scenario (study-incline, ...) or TOML file",
    )
    c.add_argument("--duration", metavar="S", help="override the duration [s] (finite, > 0)")
    c.add_argument(
        "--out", metavar="DIR", help="output directory (default: results/<scenario>-compare)"
    )
    c.add_argument("--force", action="store_true", help="replace a non-empty --out")
    c.set_defaults(func=commands.cmd_compare)

    st = sub.add_parser(
        "study",
        help="disturbance-rejection, measurement-noise, saturation or model-mismatch study",
        description="rejection: sweep the disturbance frequency for each "
        "observer (dob, none, tde, eso) on each plant, against the "
        "analytic curves (also runs the noise study); noise: seeded "
        "measurement noise per observer; saturation: motor limits and "
        "anti-windup; mismatch: a wrong nominal inertia per observer against the sampled "
        "loop's prediction (writes report.md). Writes CSV/JSON, PNG figures "
        "and summary.md to --out.",
    )
    st.add_argument("name", metavar="STUDY", help="rejection, noise, saturation or mismatch")
    st.add_argument(
        "--out", metavar="DIR", help="output directory (default: results/study-<STUDY>)"
    )
    st.add_argument(
        "--plants",
        metavar="LIST",
        help="comma-separated plants (default: ideal, plus mujoco if available; --quick: ideal)",
    )
    st.add_argument(
        "--quick", action="store_true", help="a coarse grid, short runs (checks and tests)"
    )
    st.add_argument("--force", action="store_true", help="replace a non-empty --out")
    st.set_defaults(func=commands.cmd_study)

    b = sub.add_parser(
        "bench",
        help="measure the speed of the closed loop (wmr.bench)",
        description="Measure the speed of the closed loop (wmr.bench); remaining "
        "arguments are passed to it (`wmr bench --help`).",
    )
    b.add_argument("bench_args", nargs=argparse.REMAINDER, metavar="ARGS")
    b.set_defaults(func=commands.cmd_bench)

    from wmr.sweep.command import add_arguments as add_sweep_arguments  # definitions only

    w = sub.add_parser(
        "sweep",
        help="grid sweeps and Monte Carlo of one scenario, in batches",
        description="Run SCENARIO with fields varied over a grid (--grid) and/or "
        "random draws (--sample), in batches on local processes or a "
        "Dask cluster; write results.parquet, results.csv, sweep.toml "
        "and summary figures to --out.",
    )
    add_sweep_arguments(w)
    w.set_defaults(func=commands.cmd_sweep)

    from wmr.evaluate.command import add_arguments as add_evaluate_arguments  # definitions

    e = sub.add_parser(
        "evaluate",
        help="score controllers on the versioned benchmark suite; a leaderboard",
        description="Run every CONTROLLER on the tasks of the suite (each reference on "
        "both plants, under the paper's disturbance, and the conditions: steps, a payload "
        "drop, a slope, a slippery patch, noise, a sensor delay, a model mismatch); write "
        "leaderboard.md/.csv/.parquet/.json, overview.csv and figures to --out.",
    )
    add_evaluate_arguments(e)
    e.set_defaults(func=commands.cmd_evaluate)

    from wmr.cli.identify import add_arguments as add_identify_arguments  # definitions only

    add_identify_arguments(sub, commands)  # identify, replay
    p.commands = sub.choices  # name -> subparser (for errors that point to its --help)
    return p

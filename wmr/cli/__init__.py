"""The ``wmr`` command.

::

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
    wmr identify RUN_DIR|LOG.csv [--model reduced|mjcf] [--friction TERMS] [--out DIR]
                 [--force] [--no-figures]
    wmr replay LOG.csv [--plant ideal|mujoco] [--scenario SCENARIO] [--out DIR] [--force]
    wmr evaluate [CONTROLLER ...] [--suite NAME] [--tasks PATTERNS] [--plants ideal,mujoco]
                 [--quick] [--out DIR] [--force] [--workers N | --scheduler ADDRESS | --dask]

SCENARIO is a named scenario (``wmr scenarios``: the presets and the study scenarios) or the
path of a TOML file, resolved by :func:`wmr.outputs.report.resolve_scenario` for every command.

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
  (:mod:`wmr.outputs.interrupts`): the partial output is removed, a second signal cannot interrupt
  that cleanup, and nothing is left behind.

Every input, including the scenario with its overrides applied and the output directory, is
validated before anything is written; the output appears only when complete, claimed
atomically (:class:`wmr.outputs.outdir.OutputDir`: of two runs into one new ``--out`` exactly one
succeeds).

Modules: :mod:`wmr.cli.parser` (argparse definitions), :mod:`wmr.cli.inputs` (plant, scenario
and output resolution), the commands (:mod:`wmr.cli.run`: run, render; :mod:`wmr.cli.reproduce`;
:mod:`wmr.cli.compare`: compare, study; :mod:`wmr.cli.tools`: scenarios, bench, sweep, evaluate) and
:mod:`wmr.cli.entry` (``main``: error handling, exit codes). This module puts them together:
the parser and ``main`` take the subcommands' functions from here, when they run.
"""

from __future__ import annotations

import sys

from wmr.cli import entry as _entry
from wmr.cli import parser as _parser
from wmr.cli.compare import STUDIES, cmd_compare, cmd_study
from wmr.cli.entry import _stdout_closed  # noqa: F401
from wmr.cli.identify import cmd_identify, cmd_replay
from wmr.cli.inputs import (  # noqa: F401
    _make_plant,
    _parse_plants,
    _plant_available,
    output_dir,
    scenario_and_out,
)
from wmr.cli.parser import PROG, Parser
from wmr.cli.reproduce import REPRODUCE_VIDEOS, cmd_reproduce
from wmr.cli.run import _say_diverged, cmd_render, cmd_run  # noqa: F401
from wmr.cli.tools import cmd_bench, cmd_evaluate, cmd_scenarios, cmd_sweep

__all__ = [
    "PROG",
    "REPRODUCE_VIDEOS",
    "STUDIES",
    "Parser",
    "build_parser",
    "cmd_bench",
    "cmd_compare",
    "cmd_evaluate",
    "cmd_identify",
    "cmd_render",
    "cmd_replay",
    "cmd_reproduce",
    "cmd_run",
    "cmd_scenarios",
    "cmd_study",
    "cmd_sweep",
    "main",
    "output_dir",
    "scenario_and_out",
]


def build_parser():
    """The ``wmr`` parser; its subcommands call this module's ``cmd_<name>`` functions."""
    return _parser.build_parser(sys.modules[__name__])


def main(argv: list[str] | None = None) -> int:
    """Run the ``wmr`` command with ``argv`` (default ``sys.argv[1:]``); return the exit code
    (module docstring; :func:`wmr.cli.entry.main`)."""
    return _entry.main(argv, sys.modules[__name__])

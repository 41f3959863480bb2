"""``main()``: one call of the ``wmr`` command, its error handling and exit codes (the exit
status list of :mod:`wmr.cli`)."""

from __future__ import annotations

import argparse
import os
import sys

from wmr import _validate as V
from wmr.cli.parser import PROG, build_parser
from wmr.errors import (
    EXIT_BAD_INPUT,
    EXIT_DIVERGED,
    EXIT_INTERRUPTED,
    EXIT_OK,
    DivergedError,
    WmrError,
    one_line,
)
from wmr.outputs import interrupts


def _stdout_closed() -> bool:
    """Whether standard output's reader has gone (a flush raises BrokenPipeError)."""
    try:
        sys.stdout.flush()
    except BrokenPipeError:
        return True
    except (OSError, ValueError):
        return False
    return False


def main(argv: list[str] | None, commands) -> int:
    """Run the ``wmr`` command with ``argv`` (default ``sys.argv[1:]``); return the exit code
    (module docstring). SIGINT, SIGTERM and SIGHUP are handled for the whole call
    (:func:`wmr.outputs.interrupts.handled`). (``import wmr`` has set ``MUJOCO_GL=egl`` unless the
    caller chose a backend.) ``commands``: the namespace (:mod:`wmr.cli`) the subcommands'
    functions are read from."""
    from wmr.outputs import report as R

    committed = len(R.COMMITTED)
    with interrupts.handled():
        try:
            return _main(argv, commands)
        except interrupts.Interrupted as exc:
            done = R.COMMITTED[committed:]  # a signal that came while the output was renamed
            wrote = (
                f"; {', '.join(R.display_path(p) + '/' for p in done)} had been written completely"
                if done
                else "; nothing written"
            )
            print(f"{PROG}: interrupted by {exc.name}{wrote}", file=sys.stderr)
            return exc.exit_code
        except KeyboardInterrupt:  # outside the main thread: Python's default SIGINT
            print(f"{PROG}: interrupted; nothing written", file=sys.stderr)
            return EXIT_INTERRUPTED


def _main(argv: list[str] | None, commands) -> int:
    parser = build_parser(commands)
    argv = sys.argv[1:] if argv is None else list(argv)
    try:
        if argv[:1] == ["bench"]:  # everything after `bench` belongs to the script, --help too
            args = argparse.Namespace(func=commands.cmd_bench, bench_args=argv[1:])
        else:
            args, extra = parser.parse_known_args(argv)
            if extra:  # reported by the command's parser: "see 'wmr run --help'"
                parser.commands[args.command].error(f"unrecognized arguments: {' '.join(extra)}")
    except SystemExit as exc:  # usage errors (2), --help / --version (0)
        return exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 2)
    try:
        if args.func is not commands.cmd_bench:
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
        print(
            f"{PROG}: error: out of memory ({one_line(exc)}); shorten duration or raise "
            f"record_every",
            file=sys.stderr,
        )
        return EXIT_BAD_INPUT
    except BrokenPipeError as exc:
        if not _stdout_closed():  # e.g. ffmpeg died while a video was written: an error
            print(f"{PROG}: error: {one_line(exc)}", file=sys.stderr)
            return EXIT_BAD_INPUT
        # `wmr scenarios | head`: the reader went away; nothing more to say
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return EXIT_OK
    except OSError as exc:
        from wmr.outputs import report as R

        if not R.is_fs_error(exc):  # anything else is a bug: its traceback is wanted
            raise
        # a file-system fault outside an output directory (a --json file, a cache): one line
        where = f" {V.show(R.display_path(os.fsdecode(exc.filename)), 160)}" if exc.filename else ""
        print(f"{PROG}: error: cannot write{where}: {exc.strerror or exc}", file=sys.stderr)
        return EXIT_BAD_INPUT

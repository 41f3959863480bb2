"""Error hierarchy of wmr.

Every error a user can cause by bad input is a :class:`WmrError`. The CLI prints its message on
one line and exits with status 2; messages name the offending field and, where there is a finite
set, the valid choices. A run that diverges is not bad input: :class:`DivergedError` carries the
partial trace, and the CLI exits with :data:`EXIT_DIVERGED`.
"""

from __future__ import annotations

#: The command's name, which starts every line it prints (``wmr: error: ...``, ``wmr: note``).
PROG = "wmr"

#: Exit status of the ``wmr`` command: success, bad input, a diverged run, interrupted (SIGINT).
EXIT_OK = 0
EXIT_BAD_INPUT = 2
EXIT_DIVERGED = 3
EXIT_INTERRUPTED = 130


def one_line(text: object, limit: int | None = None) -> str:
    """``text`` (a message or an exception) with its whitespace runs, newlines too, collapsed
    to single spaces and cut to ``limit`` characters (with ``...``) if given: every error line
    wmr prints is one line."""
    s = " ".join(str(text).split())
    return s if limit is None or len(s) <= limit else s[: limit - 3] + "..."


class WmrError(Exception):
    """Base class of every error wmr raises on purpose."""


class ConfigError(WmrError, ValueError):
    """A parameter, scenario field or file is invalid. The message names the field."""


class BackendError(WmrError, RuntimeError):
    """No usable OpenGL backend for off-screen rendering."""


class OutputExistsError(WmrError, FileExistsError):
    """The output directory holds results; pass ``--force`` to overwrite them."""


class PluginError(ConfigError):
    """A user controller or observer (``"package.module:Class"``) cannot be imported, does not
    fit the protocol, rejects its parameters, or misbehaves during a run (raises, returns a
    non-finite or wrongly shaped torque). The message names the field, the plug-in and, during
    a run, the time step."""


class DivergedError(WmrError, ArithmeticError):
    """The run left the set of meaningful states and was stopped at the first bad step.

    Attributes:
        time: Simulation time of the first bad step [s].
        step: Its control step index.
        cause: What went wrong, in words (``"non-finite v"``, ``"MuJoCo warning
            mjWARN_BADQACC"``, ``"speed 131.2 m/s outside the +-100 m/s envelope"``, ...).
        trace: The partial :class:`~wmr.trace.Trace`, every sample finite, ending at the last
            good step (None where no sample was good).
    """

    def __init__(self, time: float, step: int, cause: str, trace=None):
        self.time = float(time)
        self.step = int(step)
        self.cause = str(cause)
        self.trace = trace
        super().__init__(f"diverged at t = {self.time:.6g} s: {self.cause}")

"""SIGINT, SIGTERM and SIGHUP as one exception, and sections that a signal cannot cut in half.

The ``wmr`` command (:func:`wmr.cli.main`) installs :func:`handled` for its whole run:

* the first of these signals raises :class:`Interrupted` (a ``KeyboardInterrupt``) in the main
  thread, so ``with`` blocks unwind and the output directory's cleanup runs; the command exits
  with ``128 + signum`` (130 for SIGINT, 143 for SIGTERM, 129 for SIGHUP, the shell's
  convention);
* every later signal is ignored: a double Ctrl-C, or ``timeout -s INT`` signalling a process
  group twice, must not interrupt the cleanup that the first one started;
* inside :func:`deferred` (creating, removing and renaming output directories) a signal is
  held and raised when the section ends, so that section always completes.

All of this is Python-level state, not the signal mask: Python runs signal handlers in the main
thread whichever thread the kernel delivered the signal to (MuJoCo's and Mesa's worker threads
included), so blocking the signal in the main thread would not hold it. Without :func:`handled`
(the Python API) signals behave as Python's defaults and :func:`deferred` does nothing.
"""

from __future__ import annotations

import signal
import threading
from collections.abc import Iterator
from contextlib import contextmanager

#: The signals that stop a command cleanly (SIGHUP does not exist on Windows).
SIGNALS = tuple(getattr(signal, n) for n in ("SIGINT", "SIGTERM", "SIGHUP") if hasattr(signal, n))


class Interrupted(KeyboardInterrupt):
    """The command was stopped by ``signum``; :attr:`exit_code` is ``128 + signum``."""

    def __init__(self, signum: int):
        self.signum = int(signum)
        super().__init__(self.name)

    @property
    def name(self) -> str:
        try:
            return signal.Signals(self.signum).name
        except ValueError:
            return f"signal {self.signum}"

    @property
    def exit_code(self) -> int:
        return 128 + self.signum


class _State:
    raised = False  # the first signal has been raised: ignore the rest
    depth = 0  # nesting of deferred() sections
    pending: int | None = None  # a signal that came inside a deferred() section


_state = _State()


def _on_signal(signum, frame) -> None:
    if _state.raised:
        return  # the first signal is being handled: its cleanup must run to the end
    if _state.depth > 0:
        _state.pending = _state.pending or signum
        return
    _state.raised = True
    raise Interrupted(signum)


@contextmanager
def deferred() -> Iterator[None]:
    """A section that a signal cannot stop half-way: a signal that arrives inside it is raised
    as :class:`Interrupted` when the (outermost) section ends. Without :func:`handled`
    installed, a plain pass-through."""
    _state.depth += 1
    try:
        yield
    finally:
        _state.depth -= 1
        if _state.depth == 0 and _state.pending is not None and not _state.raised:
            signum, _state.pending = _state.pending, None
            _state.raised = True
            raise Interrupted(signum)


@contextmanager
def handled() -> Iterator[None]:
    """Install the handlers of :data:`SIGNALS` for the body and restore the previous ones after
    it (signals that arrive after the first one are dropped). A signal that was ignored when
    the command started stays ignored (``nohup wmr ...`` keeps running when the terminal
    closes). Outside the main thread (where Python cannot install handlers) a plain
    pass-through."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    _state.raised, _state.depth, _state.pending = False, 0, None
    previous = {
        s: signal.signal(s, _on_signal)
        for s in SIGNALS
        if signal.getsignal(s) is not signal.SIG_IGN
    }
    try:
        yield
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)
        _state.raised, _state.depth, _state.pending = False, 0, None

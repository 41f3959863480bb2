"""A hostile but fair peer against ``wmr sweep --scheduler`` and ``--workers`` (issue 20,
cases 2, 3 and 8).

The peers are sockets of this process on 127.0.0.1 (an ephemeral port), each served by one
thread that stops within 0.1 s of the test's end: one accepts and stays silent (a stopped
scheduler's backlog, a service that waits for its client to speak first), one answers with a
Dask frame header that announces 2**62 bytes (garbage as Dask reads it: a length prefix it
tries to allocate), one answers a frame too short for its own header. Every case asserts the
exit status, the exact line, no traceback, the time it took and an untouched disk; after a
failed connection no Dask client is left open (its ``__del__`` at exit waited 6 s and printed
a traceback).
"""

from __future__ import annotations

import gc
import importlib.util
import os
import socket
import struct
import subprocess
import sys
import threading
import time
from contextlib import contextmanager
from pathlib import Path

import pytest

from wmr import _validate as V
from wmr.cli import main
from wmr.errors import ConfigError, one_line
from wmr.sweep import executors as E

HAVE_DASK = importlib.util.find_spec("distributed") is not None
needs_dask = pytest.mark.skipif(
    not HAVE_DASK and not os.environ.get("WMR_REQUIRE_DASK"),
    reason="dask.distributed not installed (pip install -e "
    "'.[cluster]'); WMR_REQUIRE_DASK makes this a failure",
)
BASE = ["paper-velocity", "--duration", "0.3", "--no-figures"]
ROOT = Path(__file__).resolve().parents[1]  # this checkout (its wmr, not an installed one)

# How long a sweep call is waited for before the test fails: the calls here end within
# CONNECT_TIMEOUT of starting the executor, after the command's checks and imports (1-6 s
# measured on the shared, loaded 2-core box); the fault fixed was a wait without end.
JOIN = 60.0


@contextmanager
def peer(answer: bytes | None):
    """A TCP server on 127.0.0.1 that accepts every connection and sends it ``answer`` (None:
    nothing), then holds it open, reading and dropping what comes; yields its address."""
    srv = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    srv.bind(("127.0.0.1", 0))
    srv.listen(8)
    srv.settimeout(0.1)  # the accept loop looks at `stop` ten times a second
    stop = threading.Event()
    conns: list[socket.socket] = []

    def serve():
        while not stop.is_set():
            try:
                c, _ = srv.accept()
            except TimeoutError:
                continue
            except OSError:
                return
            conns.append(c)
            if answer is not None:
                c.sendall(answer)

    t = threading.Thread(target=serve, daemon=True)
    t.start()
    try:
        yield f"tcp://127.0.0.1:{srv.getsockname()[1]}"
    finally:
        stop.set()
        t.join(5)
        for c in conns:
            c.close()
        srv.close()
        assert not t.is_alive()


# a Dask message starts with its length, 8 bytes in the machine's order (distributed.comm.tcp);
# 2**62 bytes (4 EiB) is more than any address space: the allocation fails at once
HUGE = struct.pack("Q", 2**62)
# a frame of 1 byte, where the frame's own header needs 8: struct.error
SHORT = struct.pack("Q", 1) + b"\0"


def sweep(tmp_path: Path, *args: str) -> int | None:
    """``wmr sweep`` in a thread, waited for JOIN seconds at most: a regression to
    the endless wait is a failure, not a hung suite (the peer's end then closes the connection,
    which ends the client's read). The code is None when it did not return in time."""
    result: list[int] = []
    th = threading.Thread(
        target=lambda: result.append(main(["sweep", *BASE, *args, "--out", str(tmp_path / "out")])),
        daemon=True,
    )
    th.start()
    th.join(JOIN)
    return result[0] if result else None


@pytest.fixture
def finalized(monkeypatch) -> list[str]:
    """The status of each Dask client as its ``__del__`` runs (a spy around it)."""
    import distributed

    seen: list[str] = []
    original = distributed.Client.__del__

    def spy(self):
        seen.append(self.status)
        original(self)

    monkeypatch.setattr(distributed.Client, "__del__", spy)
    return seen


def no_client_left(finalized: list[str]) -> None:
    """No Dask client of this process is left to its ``__del__``: those finalized were closed
    already, those alive are closed, and collecting them raises nothing. (Before, a client
    whose start failed stayed "connecting", and its ``__del__`` at the interpreter's exit
    waited 6 s for the stopped loop, then printed a traceback; in a live process that close
    succeeds, so what is checked here is the status it was left in.)"""
    import distributed

    unraisable: list = []
    hook, sys.unraisablehook = sys.unraisablehook, unraisable.append
    try:
        gc.collect()
    finally:
        sys.unraisablehook = hook
    assert unraisable == []
    assert set(finalized) <= {"closed"}, finalized
    alive = {c.status for c in gc.get_objects() if isinstance(c, distributed.Client)}
    assert alive <= {"closed"}, alive
    assert finalized or alive  # the check saw the client (a spy that never ran checks nothing)


def allocation_error(n: int) -> str:
    """The MemoryError text of Dask's allocation of an ``n``-byte frame, from Dask's own
    allocator (so the line below is exact whatever NumPy's wording)."""
    from distributed.protocol.utils import host_array

    try:
        host_array(n)
    except MemoryError as exc:
        return f"{type(exc).__name__}: {one_line(exc, 160)}"
    raise AssertionError(f"{n} bytes were allocated")


@pytest.fixture
def make_walls(monkeypatch) -> list[float]:
    """The wall times [s] of the command's ``executors.make`` calls (the executor's start:
    for --scheduler, the connection), distributed imported beforehand (not timed)."""
    import distributed  # noqa: F401

    walls: list[float] = []
    make = E.make

    def timed(*args, **kwargs):
        t = time.perf_counter()
        try:
            return make(*args, **kwargs)
        finally:
            walls.append(time.perf_counter() - t)

    monkeypatch.setattr(E, "make", timed)
    return walls


@needs_dask
def test_a_silent_peer_is_one_line_within_the_connect_timeout(
    tmp_path, capsys, make_walls, finalized
):
    with peer(None) as address:
        code = sweep(tmp_path, "--scheduler", address)
    err = capsys.readouterr().err
    assert code == 2
    assert err == (
        f"wmr: error: scheduler: cannot reach {address!r} within {E.CONNECT_TIMEOUT} s: no "
        f"answer in Dask's protocol (is a Dask scheduler listening there?)\n"
    )
    # the connection's bound is what ended it (not an earlier fault) and nothing waited beyond
    # it: 3.00-3.03 s measured; 0.05 s below: the timer's resolution (threading.Event.wait);
    # ABANDON_TIMEOUT above: the close of the abandoned client (milliseconds, measured)
    (wall,) = make_walls
    assert E.CONNECT_TIMEOUT - 0.05 <= wall < E.CONNECT_TIMEOUT + E.ABANDON_TIMEOUT, wall
    assert list(tmp_path.iterdir()) == []
    no_client_left(finalized)


@needs_dask
@pytest.mark.parametrize(
    ("answer", "cause"),
    [
        (HUGE, lambda: allocation_error(2**62)),
        (
            SHORT,
            lambda: (
                "error: unpack_from requires a buffer of at least 8 bytes for unpacking 8 "
                "bytes at offset 0 (actual buffer size is 1)"
            ),
        ),
    ],
    ids=["4-EiB-length", "short-frame"],
)
def test_a_peer_that_answers_garbage_is_a_scheduler_fault(
    tmp_path, capsys, make_walls, finalized, answer, cause
):
    with peer(answer) as address:
        code = sweep(tmp_path, "--scheduler", address)
    err = capsys.readouterr().err
    assert code == 2
    assert err == (
        f"wmr: error: scheduler: {address!r} does not answer as a Dask scheduler ({cause()})\n"
    )
    assert "out of memory" not in err and "record_every" not in err  # not a scenario's fault
    # the first answer is the fault: no timeout waited for (0.02 s measured), and the close
    # of the abandoned client is bounded by ABANDON_TIMEOUT
    (wall,) = make_walls
    assert wall < E.ABANDON_TIMEOUT, wall
    assert list(tmp_path.iterdir()) == []
    no_client_left(finalized)


@needs_dask
def test_a_garbage_peer_leaves_no_finalizer_traceback_at_exit(tmp_path):
    """The whole command, exit included, in a subprocess (the finalizer ran at the
    interpreter's exit): one line on stderr and nothing after it (no ``Exception ignored in:
    <function Client.__del__ ...>``), and the exit follows the line at once."""
    env = {
        **os.environ,
        "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]),
    }
    with peer(HUGE) as address:
        proc = subprocess.Popen(
            [sys.executable, "-m", "wmr.cli", "sweep", *BASE, "--scheduler", address]
            + ["--out", str(tmp_path / "out")],
            cwd=tmp_path,
            env=env,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        try:
            line = proc.stderr.readline()  # stderr is line-buffered: it comes when printed
            t_line = time.perf_counter()
            rest, out = proc.stderr.read(), proc.stdout.read()
            code = proc.wait(120)  # the unfixed silent case never ended: a bound for a regression
            t_exit = time.perf_counter()
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.wait()
    assert code == 2
    assert line == (
        f"wmr: error: scheduler: {address!r} does not answer as a Dask scheduler "
        f"({allocation_error(2**62)})\n"
    )
    assert rest == "" and out == ""  # no traceback, no summary
    # the finalizer waited 2 x CONNECT_TIMEOUT = 6 s after the line; the interpreter's own
    # exit (NumPy, MuJoCo and distributed loaded) takes 0.1-1.5 s, measured on the loaded box
    assert t_exit - t_line < E.CONNECT_TIMEOUT, t_exit - t_line
    assert list(tmp_path.iterdir()) == []


@needs_dask
def test_a_fault_of_the_client_side_is_not_blamed_on_the_peer(tmp_path, capsys, make_walls):
    """tls:// without TLS settings fails in the client before a byte is read: not "does not
    answer as a Dask scheduler" (the peer, silent here, is never asked), and at once."""
    with peer(None) as address:
        tls = address.replace("tcp://", "tls://")
        code = sweep(tmp_path, "--scheduler", tls)
        err = capsys.readouterr().err
        assert code == 2
        assert err.startswith(f"wmr: error: scheduler: cannot connect to {tls!r}: TypeError: ")
        assert err.count("\n") == 1 and "Traceback" not in err
        code = sweep(tmp_path, "--scheduler", "foo://127.0.0.1:1")  # a scheme Dask lacks
        err = capsys.readouterr().err
        assert code == 2
        assert err.startswith(
            "wmr: error: scheduler: 'foo://127.0.0.1:1' is not an address such as "
            "tcp://host:8786 (unknown address scheme 'foo'"
        )
    assert make_walls[0] < E.ABANDON_TIMEOUT, make_walls  # no timeout waited for
    assert list(tmp_path.iterdir()) == []


@needs_dask
def test_a_real_scheduler_is_still_reached_within_the_bound(make_walls):
    """The bounded start is Dask's own start (a subclass that only adds the bound): a real
    scheduler (in-process, its worker a thread of this process) is connected to, its worker's
    wmr version checked, and the client closed."""
    import distributed

    with distributed.LocalCluster(
        n_workers=1,
        threads_per_worker=1,
        processes=False,
        dashboard_address=None,
        protocol="tcp",  # the transport --scheduler uses, on loopback
        host="127.0.0.1",
    ) as cluster:
        ex = E.make(scheduler=cluster.scheduler_address)
        try:
            assert ex.description == (
                f"the Dask scheduler {cluster.scheduler_address} (1 workers, 1 threads)"
            )
            assert ex.submit(len, "abc").result(timeout=30) == 3
        finally:
            ex.close()
        assert ex.client is None
    (wall,) = make_walls
    assert wall < E.CONNECT_TIMEOUT, wall  # a scheduler answers in milliseconds


# --- --workers -------------------------------------------------------------------------------


def workers_line(text) -> str:
    return (
        f"wmr: error: workers: expected an integer >= 1 and <= {E.max_workers()} "
        f"({E.WORKERS_PER_CORE} per core, {E.cpu_count()} cores here), got {V.show(text, 40)}\n"
    )


BAD_WORKERS = [
    "100000000000000000000",  # issue 20: was an OverflowError traceback (the pool's queue)
    str(10**6),
    str(E.max_workers() + 1),
    "0",
    "-1",
    "2.5",
    "1e3",
    "abc",
    "",
    "1_000",  # int() takes these three, a count on the command line should not
    "+3",
    "\u0663",  # ARABIC-INDIC DIGIT THREE
    "9" * 5000,  # beyond int()'s 4300 digits
]


@pytest.mark.parametrize("text", BAD_WORKERS, ids=[repr(t[:24]) for t in BAD_WORKERS])
@pytest.mark.parametrize("dask", [False, True], ids=["processes", "dask"])
def test_workers_out_of_range_is_one_line_with_the_range(tmp_path, capsys, text, dask):
    code = sweep(tmp_path, "--workers", text, *(["--dask"] if dask else []))
    err = capsys.readouterr().err
    assert code == 2
    assert err == workers_line(text)
    assert list(tmp_path.iterdir()) == []


def test_workers_range_ends_are_taken():
    top = E.max_workers()
    assert top == E.WORKERS_PER_CORE * E.cpu_count() >= 4  # the 2-worker tests fit one core
    assert E.check_workers(" 1 ") == 1
    assert E.check_workers(str(top)) == top
    assert E.check_workers(top) == top
    assert E.check_workers(None) is None


@pytest.mark.parametrize("value", [10**20, 0, -1, True, 2.0, E.max_workers() + 1])
def test_make_refuses_the_same_workers(value):
    """The API (``executors.make``) checks as the command line does; nothing is started."""
    with pytest.raises(ConfigError) as info:
        E.make(workers=value)
    assert f"{info.value}\n" == workers_line(value).removeprefix("wmr: error: ")

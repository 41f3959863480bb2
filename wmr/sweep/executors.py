"""Where a sweep's batches run, behind one interface: ``submit(fn, task) -> future``,
``as_completed(futures)``, ``close()``.

* ``inline``: in the calling process, one task at a time (``--workers 1``);
* ``processes``: a local pool of worker processes (the standard library's
  :class:`concurrent.futures.ProcessPoolExecutor`, started by a fork server so that the
  workers do not inherit the command's threads and signal handlers);
* ``dask``: a Dask distributed cluster (``--scheduler ADDRESS``), or a
  :class:`distributed.LocalCluster` of worker processes on this machine (``--dask``).
  dask.distributed is an optional extra: ``pip install -e ".[cluster]"``.

Local worker processes ignore SIGINT (a Ctrl-C reaches the terminal's whole process group):
the command's own process handles it, cancels what is left and stops the workers.

No scheduling code of our own: the pool and the Dask scheduler hand out the tasks. Every
executor is started before the sweep writes anything, so a scheduler that cannot be reached
is one line of error and an untouched disk: within :data:`CONNECT_TIMEOUT` seconds, a
silent peer included, and a peer that answers garbage is named as such (not as the memory
its garbage asked for). ``--workers`` is bounded (:data:`WORKERS_PER_CORE`).
"""

from __future__ import annotations

import concurrent.futures as cf
import logging
import multiprocessing
import os
import signal
import sys
import threading
from collections.abc import Callable, Iterable, Iterator
from contextlib import contextmanager, suppress

from wmr import _validate as V
from wmr.errors import ConfigError, one_line

#: Seconds within which a Dask scheduler must have answered: the whole of the client's start
#: (TCP connection, Dask's handshake, the scheduler's identity, the client's registration).
#: Dask's own timeout bounds the TCP connection only: ``distributed.comm.core.connect`` reads
#: the handshake without one, so a peer that accepts and stays silent (a stopped scheduler's
#: backlog, another service) held ``Client()`` forever; the bound here is of the whole start.
CONNECT_TIMEOUT = 3

#: Seconds the close of a client whose start failed may take (milliseconds, measured: there
#: is no scheduler to say goodbye to; the bound is for a loop still busy with the cancelled
#: start).
ABANDON_TIMEOUT = 1

#: Seconds within which the scheduler's workers must report their wmr version (each imports
#: wmr for it: 0.4 s on a warm disk here; the margin is for cold disks and busy workers).
VERSIONS_TIMEOUT = 30

#: Local worker processes per core at most (``--workers``, ``--dask --workers``). The tasks
#: are CPU bound (one batch per process, its threads the cores left over), so processes beyond
#: the cores only share them, each with its own memory (NumPy and MuJoCo imported: ~100 MB):
#: ``--workers 1000`` on a laptop swaps it to a halt, 10**20 overflows the pool's queue. Four
#: per core leaves room for oversubscription experiments, and for the two-worker tests on a
#: one-core machine.
WORKERS_PER_CORE = 4


def cpu_count() -> int:
    """Cores this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:
        return max(1, os.cpu_count() or 1)


def max_workers() -> int:
    """The most local worker processes a sweep may start (:data:`WORKERS_PER_CORE`)."""
    return WORKERS_PER_CORE * cpu_count()


def check_workers(value) -> int | None:
    """``--workers``: an integer from 1 to :func:`max_workers` (given as text or as an int),
    or None (not given)."""
    if value is None:
        return None
    n = None
    if isinstance(value, str):
        text = value.strip()
        if text.isascii() and text.isdigit():  # not int() alone: it takes '1_000', '+3', '٣'
            with suppress(ValueError):  # more than 4300 digits: out of range all the same
                n = int(text)
    elif isinstance(value, int) and not isinstance(value, bool):
        n = value
    top = max_workers()
    if n is None or not 1 <= n <= top:
        raise ConfigError(
            f"workers: expected an integer >= 1 and <= {top} ({WORKERS_PER_CORE} per core, "
            f"{cpu_count()} cores here), got {V.show(value, 40)}"
        )
    return n


class Executor:
    """The interface (module docstring). ``workers``: how many tasks run at once;
    ``threads``: the threads one task may use (MuJoCo's batch); ``description``: for the
    summary line."""

    workers: int = 1
    threads: int = 1
    description: str = ""

    def submit(self, fn: Callable, task) -> cf.Future:
        raise NotImplementedError

    def as_completed(self, futures: Iterable) -> Iterator:
        raise NotImplementedError

    def close(self, cancel: bool = False) -> None:
        """Stop the workers (``cancel``: drop the tasks not done yet). Idempotent."""

    def __enter__(self):
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        self.close(cancel=exc_type is not None)


class InlineExecutor(Executor):
    """Runs each task in this process when :meth:`as_completed` reaches it (so results are
    written one by one, as with the pools)."""

    def __init__(self, workers: int = 1):
        self.workers, self.threads = 1, cpu_count()
        self.description = "this process"
        self._pending: dict[cf.Future, tuple] = {}

    def submit(self, fn, task):
        f: cf.Future = cf.Future()
        self._pending[f] = (fn, task)
        return f

    def as_completed(self, futures):
        for f in list(futures):
            fn, task = self._pending.pop(f)
            if f.set_running_or_notify_cancel():
                try:
                    f.set_result(fn(task))
                except Exception as exc:
                    f.set_exception(exc)
            yield f

    def close(self, cancel=False):
        for f in self._pending:
            f.cancel()
        self._pending.clear()


class ProcessExecutor(Executor):
    """A local pool of ``workers`` processes."""

    def __init__(self, workers: int):
        from wmr.sweep import worker

        self.workers, self.threads = workers, max(1, cpu_count() // workers)
        self.description = f"{workers} local processes"
        ctx = multiprocessing.get_context("forkserver")
        ctx.set_forkserver_preload(["wmr.sweep.worker"])  # each worker forks with it imported
        self._pool = cf.ProcessPoolExecutor(
            workers, mp_context=ctx, initializer=worker.init_worker, initargs=(os.getpid(),)
        )

    def submit(self, fn, task):
        return self._pool.submit(fn, task)

    def as_completed(self, futures):
        return cf.as_completed(list(futures))

    def close(self, cancel=False):
        if self._pool is None:
            return
        pool, self._pool = self._pool, None
        if cancel:  # the running tasks too: their workers are stopped, not waited for
            procs = list(getattr(pool, "_processes", {}).values())  # no public API (3.11)
            pool.shutdown(wait=False, cancel_futures=True)
            for p in procs:
                p.terminate()
            for p in procs:
                p.join(5)
        else:
            pool.shutdown(wait=True)


class DaskExecutor(Executor):
    """A Dask distributed client: on the scheduler at ``address``, or on a new
    :class:`distributed.LocalCluster` of ``workers`` single-threaded processes."""

    def __init__(self, address: str | None = None, workers: int | None = None):
        try:
            import distributed
        except ImportError:
            raise ConfigError(
                "scheduler: dask.distributed is not installed (pip install -e "
                '".[cluster]", or pip install "dask[distributed]")'
            ) from None
        self._dist = distributed
        self._futures: list = []
        self.cluster = self.client = None
        self.threads = 1
        quiet = {"silence_logs": logging.ERROR}
        for name in ("distributed", "dask"):  # its INFO lines would go to a root handler
            logging.getLogger(name).setLevel(logging.ERROR)
        if address is None:
            n = workers or cpu_count()
            with _sigint_ignored():  # the worker processes inherit it (module docstring)
                self.cluster = distributed.LocalCluster(
                    n_workers=n,
                    threads_per_worker=1,
                    processes=True,
                    dashboard_address=None,
                    **quiet,
                )
            self.client = distributed.Client(self.cluster, set_as_default=False)
            self.workers = n
            self.description = f"a Dask LocalCluster of {n} processes"
            return
        logging.getLogger("distributed").setLevel(logging.CRITICAL)  # the error below says it
        _check_address(distributed, address)
        self.client = _connect(distributed, address)
        try:
            versions = self.client.run(_wmr_version, callback_timeout=VERSIONS_TIMEOUT)
        except BaseException as exc:
            client, self.client = self.client, None
            _abandon(client)  # bounded: a scheduler that fails here may not answer a goodbye
            if not isinstance(exc, Exception):  # Ctrl-C, SIGTERM: handled by the command
                raise
            if isinstance(exc, ImportError):
                raise ConfigError(
                    f"scheduler: the workers of {address!r} cannot import wmr "
                    f"({one_line(exc, 200)}); install it there too"
                ) from None
            if isinstance(exc, TimeoutError):
                raise ConfigError(
                    f"scheduler: the workers of {address!r} did not report their wmr "
                    f"version within {VERSIONS_TIMEOUT} s"
                ) from None
            raise ConfigError(
                f"scheduler: {address!r} failed while its workers were asked their wmr "
                f"version ({type(exc).__name__}: {one_line(exc, 200)})"
            ) from None
        from wmr import __version__

        other = {w: v for w, v in versions.items() if v != __version__}
        if other:
            self.client.close()
            w, v = next(iter(other.items()))
            raise ConfigError(
                f"scheduler: worker {w} runs wmr {v}, this is wmr "
                f"{__version__}; install the same version on every worker"
            )
        threads = sum(
            w.get("nthreads", 1) for w in self.client.scheduler_info()["workers"].values()
        )
        if not threads:
            print(
                f"wmr: note: the scheduler {address} has no workers yet; the tasks wait "
                f"until `dask worker {address}` joins",
                file=sys.stderr,
            )
        self.workers = max(1, threads)
        self.description = (
            f"the Dask scheduler {address} ({len(versions)} workers, {self.workers} threads)"
        )

    def submit(self, fn, task):
        future = self.client.submit(fn, task, pure=False)
        self._futures.append(future)
        return future

    def as_completed(self, futures):
        return self._dist.as_completed(list(futures), loop=self.client.loop)

    def close(self, cancel=False):
        if self.client is None:
            return
        client, self.client = self.client, None
        try:
            if cancel and self._futures:
                client.cancel(self._futures)
        finally:
            self._futures = []
            client.close()
            if self.cluster is not None:
                self.cluster.close()
                self.cluster = None


@contextmanager
def _sigint_ignored():
    """SIGINT ignored while the LocalCluster starts its worker processes, which inherit that
    (an ignored signal stays ignored across exec, and then neither Python nor asyncio
    installs a handler): a Ctrl-C in the terminal reaches the whole process group, and only
    this process should handle it, by closing the cluster. A Ctrl-C during those seconds is
    dropped."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)


def _check_address(distributed, address: str) -> None:
    """``[scheme://]host:port``, by Dask's own parser (a Client given a malformed address
    fails only when it is garbage-collected)."""
    from distributed.comm import parse_address, parse_host_port, registry

    try:
        scheme, location = parse_address(address)
        if scheme in ("tcp", "tls", "ws", "wss"):
            parse_host_port(location)
        registry.get_backend(scheme).get_connector()  # a scheme this Dask can connect with
    except (ValueError, TypeError) as exc:
        raise ConfigError(
            f"scheduler: {address!r} is not an address such as "
            f"tcp://host:8786 ({one_line(exc, 120)})"
        ) from None


def _connect(distributed, address: str):
    """A client of the scheduler at ``address``, started within :data:`CONNECT_TIMEOUT`
    seconds, or a one-line :class:`ConfigError`.

    Anything raised while connecting is the peer's fault, reported as such: a peer that
    answers garbage makes Dask read a length prefix of up to 2**64 bytes and fail to allocate
    it (a MemoryError, which the command would otherwise advise on as a scenario's trace), or
    fail to unpack it (struct and msgpack errors). A client whose start failed is closed here,
    at once: left to its ``__del__`` at exit, it waited 6 s for its stopped loop and printed a
    traceback."""

    class BoundedClient(distributed.Client):
        def start(self, **kwargs):
            # Client() starts itself; sync()'s callback_timeout bounds that whole start (and
            # cancels it), which the timeout argument does not (CONNECT_TIMEOUT's comment)
            try:
                super().start(callback_timeout=CONNECT_TIMEOUT, **kwargs)
            except BaseException:
                _abandon(self)
                raise

    try:
        return BoundedClient(address, timeout=CONNECT_TIMEOUT, set_as_default=False)
    except TimeoutError:  # before OSError, of which it is one
        raise ConfigError(
            f"scheduler: cannot reach {address!r} within {CONNECT_TIMEOUT} s: no answer in "
            f"Dask's protocol (is a Dask scheduler listening there?)"
        ) from None
    except OSError as exc:  # refused (after Dask's retries), closed, no such host
        cause = exc.__cause__ or exc.__context__
        why = one_line(exc, 160) + (f" ({one_line(cause, 120)})" if cause else "")
        raise ConfigError(
            f"scheduler: cannot reach {address!r} within {CONNECT_TIMEOUT} s: {why}"
        ) from None
    except Exception as exc:
        if _reading(exc):  # garbage: MemoryError, struct.error, msgpack's
            raise ConfigError(
                f"scheduler: {address!r} does not answer as a Dask scheduler "
                f"({type(exc).__name__}: {one_line(exc, 160)})"
            ) from None
        raise ConfigError(  # the client's side: tls:// without TLS settings, inproc://
            f"scheduler: cannot connect to {address!r}: {type(exc).__name__}: {one_line(exc, 160)}"
        ) from None


def _reading(exc: BaseException) -> bool:
    """Whether ``exc`` was raised while Dask read the peer's bytes (a comm's ``read``: the
    peer's fault), not while the client set up its connection."""
    tb = exc.__traceback__
    while tb is not None:
        frame = tb.tb_frame
        if frame.f_code.co_name == "read" and str(frame.f_globals.get("__name__")).startswith(
            "distributed.comm"
        ):
            return True
        tb = tb.tb_next
    return False


def _abandon(client) -> None:
    """Close a client whose start failed, now, and make its ``__del__`` a no-op whatever that
    close did (``Client.close`` returns at once for a closed client)."""
    try:
        with suppress(Exception):  # the start's own error is the one to report
            client.close(timeout=ABANDON_TIMEOUT)
    finally:
        client.status = "closed"


def _wmr_version() -> str:
    from wmr import __version__

    return __version__


def make(workers: int | None = None, scheduler: str | None = None, dask: bool = False) -> Executor:
    """The executor of the command line: ``--scheduler ADDRESS``, ``--dask [--workers N]``,
    or ``--workers N`` local processes (default: one per core; 1: in this process)."""
    if scheduler is not None and dask:
        raise ConfigError("scheduler: give --scheduler ADDRESS or --dask, not both")
    workers = check_workers(workers)
    if scheduler is not None:
        if workers is not None:
            raise ConfigError(
                "workers: a cluster's workers are started with `dask worker` "
                "(drop --workers with --scheduler)"
            )
        if not scheduler.strip():
            raise ConfigError("scheduler: expected an address such as tcp://host:8786")
        return DaskExecutor(scheduler.strip())
    if dask:
        return DaskExecutor(None, workers)
    n = cpu_count() if workers is None else workers
    return InlineExecutor() if n == 1 else ProcessExecutor(n)


def add_arguments(parser, what: str) -> None:
    """``--workers``, ``--scheduler`` and ``--dask``, the executor options of ``wmr sweep`` and
    ``wmr evaluate``, ``what`` the help's object (definitions only; :func:`make` builds the
    executor they choose)."""
    parser.add_argument(
        "--workers",
        metavar="N",
        help="local worker processes (default: one per core; 1: in this process); "
        "with --dask the LocalCluster's processes",
    )
    parser.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help=f"run {what} on the Dask cluster of this scheduler "
        '(tcp://host:8786; pip install -e ".[cluster]")',
    )
    parser.add_argument(
        "--dask", action="store_true", help=f"run {what} on a Dask LocalCluster on this machine"
    )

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
is one line of error and an untouched disk.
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
from contextlib import contextmanager

from wmr.errors import ConfigError, one_line

#: Seconds to wait for a Dask scheduler to answer.
CONNECT_TIMEOUT = 3


def cpu_count() -> int:
    """Cores this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:
        return max(1, os.cpu_count() or 1)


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
        try:
            self.client = distributed.Client(address, timeout=CONNECT_TIMEOUT, set_as_default=False)
        except (OSError, TimeoutError, ValueError, TypeError) as exc:
            raise ConfigError(
                f"scheduler: cannot reach {address!r} within "
                f"{CONNECT_TIMEOUT} s: {one_line(exc, 200)}"
            ) from None
        try:
            versions = self.client.run(_wmr_version)
        except Exception as exc:
            self.client.close()
            raise ConfigError(
                f"scheduler: the workers of {address!r} cannot import wmr "
                f"({one_line(exc, 200)}); install it there too"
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
    from distributed.comm import parse_address, parse_host_port

    try:
        scheme, location = parse_address(address)
        if scheme in ("tcp", "tls", "ws", "wss"):
            parse_host_port(location)
    except (ValueError, TypeError) as exc:
        raise ConfigError(
            f"scheduler: {address!r} is not an address such as "
            f"tcp://host:8786 ({one_line(exc, 120)})"
        ) from None


def _wmr_version() -> str:
    from wmr import __version__

    return __version__


def make(workers: int | None = None, scheduler: str | None = None, dask: bool = False) -> Executor:
    """The executor of the command line: ``--scheduler ADDRESS``, ``--dask [--workers N]``,
    or ``--workers N`` local processes (default: one per core; 1: in this process)."""
    if scheduler is not None and dask:
        raise ConfigError("scheduler: give --scheduler ADDRESS or --dask, not both")
    if workers is not None and (
        isinstance(workers, bool) or not isinstance(workers, int) or workers < 1
    ):
        raise ConfigError(f"workers: expected an integer >= 1, got {workers!r}")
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

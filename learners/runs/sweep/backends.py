"""Where a sweep's tasks run: local processes or a Dask cluster, both as a ``concurrent.futures.Executor``.

The scheduling loop (:mod:`learners.runs.sweep.schedule`) only submits and waits; a backend adds
what differs: how many tasks run at once, which failures mean a lost worker (the task is
then run again elsewhere), how to start over after one, and how to stop at once on Ctrl-C.

* :class:`LocalBackend`: a ``ProcessPoolExecutor`` of spawned processes that ignore SIGINT
  (the sweep handles it) and share the cores among them (numba threads = cores // workers).
  A killed process breaks the pool; it is replaced and the unfinished tasks are run again.
* :class:`DaskBackend`: ``distributed.Client(address).get_executor()``. The scheduler re-runs
  the tasks of a lost worker on another one; a task it gives up on (``KilledWorker``) is
  submitted again. Every worker must run the same tlkit version (checked on connecting, and by
  every task).
"""

from __future__ import annotations

import concurrent.futures as cf
import multiprocessing
import os
import signal
from typing import Any

import tlkit
from tlkit import __version__
from tlkit.errors import ClusterError, DependencyNotInstalled

__all__ = ["LocalBackend", "DaskBackend", "default_workers", "check_address"]

#: The address schemes of Dask's communication layers a scheduler listens on.
SCHEMES = ("tcp", "tls", "ucx", "ws", "wss", "inproc")


def check_address(address: str) -> str:
    """A Dask scheduler address, ``[scheme://]host:port`` (an IPv6 host in brackets), checked before connecting.

    Dask's client waits for its connect timeout on some malformed addresses and then complains
    from its destructor, so they are refused here, at once.

    Raises:
        ClusterError: the address is malformed (the message names it and what was expected).

    Example:
        >>> check_address("tcp://10.0.0.5:8786"), check_address("tcp://[::1]:8786")
        ('tcp://10.0.0.5:8786', 'tcp://[::1]:8786')
    """
    expected = "[tcp://]HOST:PORT (e.g. tcp://10.0.0.5:8786, tcp://[::1]:8786)"
    scheme, sep, rest = address.partition("://")
    if not sep:
        scheme, rest = "tcp", address
    if scheme not in SCHEMES:
        raise ClusterError(f"--cluster {address!r}: the scheme must be one of {', '.join(SCHEMES)}, "
                           f"found {scheme!r}; expected {expected}")
    if scheme == "inproc":
        if not rest:
            raise ClusterError(f"--cluster {address!r}: an inproc address names a process, found nothing after "
                               f"inproc://")
        return address
    if rest.startswith("["):
        host, close, tail = rest[1:].partition("]")
        if not close or not host:
            raise ClusterError(f"--cluster {address!r}: an IPv6 host must be closed by ']'; expected {expected}")
        if not tail.startswith(":"):
            raise ClusterError(f"--cluster {address!r}: a port is missing after the host; expected {expected}")
        port = tail[1:]
    else:
        host, colon, port = rest.rpartition(":")
        if not colon or not host:
            raise ClusterError(f"--cluster {address!r}: HOST:PORT is expected after {scheme}://, found "
                               f"{rest!r}; expected {expected}")
        if any(c in host for c in "/[]: ") or "/" in port:
            raise ClusterError(f"--cluster {address!r}: not a host name or address, found {host!r}; "
                               f"expected {expected}")
    if not (port.isdigit() and 0 < int(port) < 65536):
        raise ClusterError(f"--cluster {address!r}: the port must be an integer in 1..65535, found {port!r}")
    return address if sep else f"tcp://{address}"


def default_workers() -> int:
    """The cores this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


def _init_worker(threads: int) -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    import numba

    numba.set_num_threads(max(1, min(threads, numba.config.NUMBA_NUM_THREADS)))  # type: ignore[attr-defined]  # set at import time


class LocalBackend:
    """``workers`` local processes."""

    name = "local"

    def __init__(self, workers: int | None = None) -> None:
        self.workers = int(workers) if workers else default_workers()
        self.generation = 0
        self._pool: cf.ProcessPoolExecutor | None = None

    def executor(self) -> cf.Executor:
        if self._pool is None:
            threads = max(1, default_workers() // self.workers)
            self._pool = cf.ProcessPoolExecutor(self.workers, mp_context=multiprocessing.get_context("spawn"),
                                                initializer=_init_worker, initargs=(threads,))
        return self._pool

    def lost(self, error: BaseException) -> bool:
        return isinstance(error, cf.process.BrokenProcessPool)

    def renew(self) -> None:
        """Replace a broken pool (its surviving processes are ended)."""
        self.stop()
        self.generation += 1

    def stop(self) -> None:
        """End every worker process now; running tasks are lost, pending ones cancelled."""
        pool, self._pool = self._pool, None
        if pool is None:
            return
        # ProcessPoolExecutor has no public way to end running tasks before Python 3.14
        # (terminate_workers); its process table is the documented-by-use alternative.
        for process in list(getattr(pool, "_processes", {}).values()):
            if process.is_alive():
                process.kill()
        pool.shutdown(wait=True, cancel_futures=True)

    def close(self) -> None:
        pool, self._pool = self._pool, None
        if pool is not None:
            pool.shutdown(wait=True)


def _tlkit_version() -> str:
    return tlkit.__version__


class DaskBackend:
    """The workers of the Dask ``distributed`` scheduler at ``address`` (``tcp://host:8786``)."""

    name = "dask"

    def __init__(self, address: str, *, timeout: float | None = None) -> None:
        try:
            import dask
            import distributed
        except ImportError as error:
            raise DependencyNotInstalled(
                "--cluster needs Dask's distributed scheduler: pip install 'tlkit[dask]'") from error

        self.address = address = check_address(address)
        if timeout is None:  # Dask's own setting (DASK_DISTRIBUTED__COMM__TIMEOUTS__CONNECT), 30 s by default
            timeout = dask.utils.parse_timedelta(dask.config.get("distributed.comm.timeouts.connect"))
        try:
            self.client = distributed.Client(address, timeout=timeout, set_as_default=False)
        except (OSError, TimeoutError, ValueError) as error:
            raise ClusterError(f"--cluster {address}: cannot reach a Dask scheduler: {error}") from None
        try:
            self.client.wait_for_workers(1, timeout=timeout)
        except TimeoutError:
            self.client.close()
            raise ClusterError(f"--cluster {address}: no worker joined the scheduler within {timeout:g} s") from None
        others = {w: v for w, v in self.client.run(_tlkit_version).items() if v != __version__}
        if others:
            self.client.close()
            listed = ", ".join(f"{w} has {v}" for w, v in sorted(others.items()))
            raise ClusterError(f"--cluster {address}: every worker must run tlkit {__version__}: {listed}")
        self.workers = max(1, sum(self.client.nthreads().values()))
        self.generation = 0
        self._executor: Any = self.client.get_executor(pure=False)

    def executor(self) -> cf.Executor:
        return self._executor

    def lost(self, error: BaseException) -> bool:
        from distributed import KilledWorker
        from distributed.comm.core import CommClosedError

        return isinstance(error, KilledWorker | CommClosedError)

    def renew(self) -> None:
        """Nothing to replace: the scheduler keeps going without the lost worker."""

    def stop(self) -> None:
        self._executor.shutdown(wait=False)  # cancels every task of this sweep
        self.client.close()

    def close(self) -> None:
        self.client.close()

"""Running independent tasks serially, on a local Dask cluster or on a running Dask scheduler.

:class:`TaskRunner` is the one piece of machinery that parameter studies and the validation
report share. A task is a picklable function applied to one item; :meth:`TaskRunner.run` yields
``(index, outcome)`` as tasks finish, in completion order. A task that raises (or whose worker
dies) yields a :class:`TaskFailure` rather than stopping the others.

Schedulers:

* ``"serial"``: in this process, one task after the other, no Dask;
* ``"local"``: a :class:`dask.distributed.LocalCluster` with ``workers`` processes (default:
  the usable cores), one thread each;
* an address (``tcp://host:8786``): an existing Dask scheduler. A scheduler that is not there
  fails at once (:class:`~cutfem.errors.StudyError`), not after the default 30 s timeout.

Results do not depend on the scheduler: every task runs with BLAS limited to one thread (in
this process too), so the same floating-point operations happen in the same order wherever a
task runs; cutfem itself draws no random numbers (a perturbed mesh needs its seed). Worker
processes of a local cluster also start with ``OMP_NUM_THREADS=1`` and friends (Dask's
default), without Dask's ``MALLOC_TRIM_THRESHOLD_`` and with ``CUTFEM_WORKERS=1`` (a Dask
worker is a daemon process that cannot fork the cutting's process pool; one worker per core
already uses the cores).
"""

from __future__ import annotations

import contextlib
import logging
import os
import socket
import time
import warnings
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from typing import Any

from ..errors import StudyError

#: Seconds to wait for a scheduler to answer before giving up.
CONNECT_TIMEOUT = 5.0


@dataclass(frozen=True)
class TaskFailure:
    """A task that raised, or whose worker died: the exception's type and message."""

    error: str


def usable_cores() -> int:
    """Cores this process may run on (``os.sched_getaffinity`` where available)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:                                   # not on Linux
        return max(1, os.cpu_count() or 1)


@contextlib.contextmanager
def single_threaded_blas() -> Iterator[None]:
    """BLAS and OpenMP pools limited to one thread for the duration of the block (the loaded
    libraries are scanned on every call, ~10 ms, so that one loaded by an earlier task counts)."""
    from threadpoolctl import threadpool_limits

    with threadpool_limits(1):
        yield


def call_task(fn: Callable[[Any], Any], item: Any, in_worker: bool = False) -> Any:
    """Run ``fn(item)`` the way every task runs: single-threaded BLAS; in a Dask worker also
    ``CUTFEM_WORKERS=1`` unless the worker's environment sets it."""
    if in_worker:
        os.environ.setdefault("CUTFEM_WORKERS", "1")
    with single_threaded_blas():
        return fn(item)


def _worker_call(fn, item):
    return call_task(fn, item, in_worker=True)


def _describe(exc: BaseException) -> str:
    text = " ".join(str(exc).split())
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__


class TaskRunner:
    """Runs tasks on one scheduler; a context manager that starts and stops the cluster.

    Parameters
    ----------
    scheduler : ``"serial"``, ``"local"`` or a scheduler address
    workers : int, optional
        Worker processes of the local cluster (default: the usable cores); ignored otherwise.

    Examples
    --------
    >>> with TaskRunner("serial") as runner:
    ...     sorted(runner.run(abs, [-1, 2]))
    [(0, 1), (1, 2)]
    """

    def __init__(self, scheduler: str = "local", workers: int | None = None):
        self.scheduler = scheduler
        self.workers = workers
        self.client = None
        self._cluster = None

    # ------------------------------------------------------------------ lifetime
    def __enter__(self) -> TaskRunner:
        if self.scheduler == "serial":
            return self
        _quiet_dask_logs()
        if self.scheduler == "local":
            self._start_local()
        else:
            self._connect(self.scheduler)
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        """Disconnect, and stop the local cluster if this runner started it."""
        if self.client is not None:
            with contextlib.suppress(Exception):
                self.client.close()
            self.client = None
        if self._cluster is not None:
            nanny = logging.getLogger("distributed.nanny")
            level = nanny.level
            nanny.setLevel(logging.ERROR)    # "worker still alive after 4 s, killing": expected
            try:
                with contextlib.suppress(Exception):
                    self._cluster.close()
            finally:
                nanny.setLevel(level)
            self._cluster = None

    def _start_local(self) -> None:
        import dask
        from distributed import Client, LocalCluster

        n = self.workers or usable_cores()
        environ = dict(dask.config.get("distributed.nanny.pre-spawn-environ", {}))
        environ.setdefault("CUTFEM_WORKERS", "1")
        # Dask's small malloc trim threshold returns freed memory to the system at once: the
        # many large numpy temporaries of a solve then cost mmap/munmap system time (measured
        # ~20 % of a variant's CPU); a variant's memory is freed when its task ends anyway
        environ.pop("MALLOC_TRIM_THRESHOLD_", None)
        with dask.config.set({"distributed.nanny.pre-spawn-environ": environ}), \
                warnings.catch_warnings():
            # the scheduler's HTTP endpoint moves to a free port when 8787 is taken: not news
            warnings.filterwarnings("ignore", message="Port .* is already in use")
            try:
                self._cluster = LocalCluster(n_workers=n, threads_per_worker=1,
                                             processes=True, dashboard_address=None)
            except Exception as exc:
                raise StudyError(
                    f"cannot start a local Dask cluster of {n} worker(s): {_describe(exc)}; in "
                    "a Python script, run the study under `if __name__ == \"__main__\":` (the "
                    "workers import the script), or use scheduler=\"serial\"") from None
        self.client = Client(self._cluster)

    def _connect(self, address: str) -> None:
        from distributed import Client

        _probe_address(address)
        try:
            self.client = Client(address, timeout=f"{CONNECT_TIMEOUT}s")
        except (OSError, TimeoutError, ValueError) as exc:
            raise StudyError(f"scheduler {address}: cannot connect: {_describe(exc)}") from None

    # ------------------------------------------------------------------ running
    @property
    def threads(self) -> int:
        """Tasks that can run at the same time (worker threads; 1 when serial)."""
        if self.client is None:
            return 1
        return max(1, sum(self.client.nthreads().values()))

    @property
    def description(self) -> str:
        """``"serial"``, ``"local cluster, 2 worker(s)"`` or ``"scheduler ADDRESS, N worker
        thread(s)"`` (the threads of the workers connected when it is asked)."""
        if self.client is None:
            return "serial"
        if self._cluster is not None:
            return f"local cluster, {len(self.client.nthreads())} worker(s)"
        return f"scheduler {self.scheduler}, {sum(self.client.nthreads().values())} thread(s)"

    def run(self, fn: Callable[[Any], Any], items: Sequence[Any],
            keys: Sequence[str] | None = None) -> Iterator[tuple[int, Any]]:
        """Apply ``fn`` to every item; yield ``(index, result or TaskFailure)`` as they finish.

        ``keys`` (optional, one per item) name the Dask tasks (shown in the dashboard).
        """
        if self.client is None:
            for i, item in enumerate(items):
                try:
                    yield i, call_task(fn, item)
                except Exception as exc:                      # a failure is a result
                    yield i, TaskFailure(_describe(exc))
            return
        yield from self._run_dask(fn, items, keys)

    def _run_dask(self, fn, items, keys) -> Iterator[tuple[int, Any]]:
        from distributed import as_completed

        stamp = f"{os.getpid()}-{time.time_ns()}"
        names = [f"cutfem-{stamp}-{k if keys else i}" for i, k in
                 enumerate(keys or range(len(items)))]
        futures = [self.client.submit(_worker_call, fn, item, key=name, pure=False,
                                      retries=0)
                   for item, name in zip(items, names, strict=True)]
        index = {f.key: i for i, f in enumerate(futures)}
        try:
            for fut in as_completed(futures):
                i = index[fut.key]
                try:
                    yield i, fut.result()
                except Exception as exc:                      # worker died, unpicklable...
                    yield i, TaskFailure(_describe(exc))
                fut.release()
        finally:
            for f in futures:
                if not f.done():
                    f.cancel()


def _probe_address(address: str) -> None:
    """Fail at once when nothing listens at a TCP scheduler address (connection refused,
    unknown host), instead of retrying until the connect timeout."""
    from distributed.comm.addressing import parse_address, parse_host_port

    try:
        scheme, loc = parse_address(address, strict=False)
    except ValueError as exc:
        raise StudyError(f"scheduler {address!r}: not an address: {exc}") from None
    if scheme not in ("tcp", "tls"):
        return
    try:
        host, port = parse_host_port(loc, default_port=8786)
    except ValueError as exc:
        raise StudyError(f"scheduler {address!r}: not an address: {exc}") from None
    try:
        with socket.create_connection((host, port), timeout=CONNECT_TIMEOUT):
            pass
    except OSError as exc:
        reason = exc.strerror or type(exc).__name__
        raise StudyError(f"scheduler {address}: cannot connect ({reason}); is a Dask "
                         "scheduler running there (`dask scheduler`)?") from None


def _quiet_dask_logs() -> None:
    """Dask's INFO lines (cluster start, worker registration) are not the user's business."""
    for name in ("distributed", "distributed.scheduler", "distributed.worker",
                 "distributed.nanny", "distributed.core", "distributed.http.proxy"):
        logging.getLogger(name).setLevel(logging.WARNING)

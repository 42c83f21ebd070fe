"""Where a sweep's runs go: this process, a local process pool, or a Dask cluster.

Every executor implements ``map_unordered(function, items)`` (the
:class:`fishsim.experiments.sweep.Executor` interface): it calls ``function(item)`` for every
item somewhere and yields ``(item, result)`` as each finishes, in any order. A run whose task
could not be completed by the engine (its worker died more often than the engine retries) is
yielded as ``(item, TaskLost(reason))`` instead of a result, so the sweep records a failed row
and goes on; nothing already yielded is affected.

Each item is one task (a sweep's item is a batch of grid points,
:func:`fishsim.experiments.sweep.batch_size`, run by one compiled ``BatchSimulator``), and only
a bounded number of tasks is in flight at once (memory flat however long the sweep).
:func:`default_workers` picks the worker count from the cores this process may use.

Dask (optional extra ``fishsim[dask]``): :class:`DaskExecutor` starts an embedded
``distributed.LocalCluster`` when given no scheduler address, or connects to a running
scheduler (``dask scheduler`` / ``dask worker`` processes, dask-jobqueue on Slurm/PBS). Tasks
are submitted with ``pure=False`` (a rerun is a new task, never a cached result). Before the
first task, and inside every task, the worker's fishsim version is compared with the client's;
a mismatch stops the sweep with :class:`WorkerVersionError` naming both.
"""

from __future__ import annotations

import itertools
import os
from collections.abc import Callable
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import dataclass
from typing import Any

__all__ = ["TaskLost", "ExecutorError", "WorkerVersionError", "SerialExecutor", "ProcessExecutor", "DaskExecutor",
           "default_workers", "make_executor", "EXECUTORS"]

EXECUTORS = ("local", "dask")
"""Executor names the CLI accepts (``--executor``)."""


@dataclass(frozen=True)
class TaskLost:
    """Stands for the result of an item whose task the engine gave up on (e.g. its worker died
    more times than the engine retries); ``reason`` says why."""

    reason: str


class ExecutorError(RuntimeError):
    """The engine cannot go on (unreachable scheduler, no workers); the message says
    what to do. Runs finished before it are kept in the results folder."""


class WorkerVersionError(ExecutorError):
    """A worker runs another fishsim version than the client; the message names both."""


def default_workers() -> int:
    """Local worker processes by default: the cores this process may use (at least 1)."""
    try:
        cores = len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - macOS, Windows
        cores = os.cpu_count() or 1
    return max(1, cores)


class _Checked:
    """``function(item)`` after checking the worker's fishsim version against the client's (picklable)."""

    def __init__(self, function: Callable[[Any], Any], client_version: str) -> None:
        self.function = function
        self.client_version = client_version

    def __call__(self, item: Any) -> Any:
        _check_version(self.client_version)
        return self.function(item)


def _fishsim_version() -> str:
    import fishsim

    return fishsim.__version__


def _check_version(client_version: str, worker: str = "this worker") -> None:
    mine = _fishsim_version()
    if mine != client_version:
        raise WorkerVersionError(f"{worker} runs fishsim {mine} but the client runs fishsim {client_version}: "
                                 "install the client's version on every worker")


class SerialExecutor:
    """Runs the items one after another in this process (debugging, tests, ``--workers 1``)."""

    def map_unordered(self, function, items):
        for item in items:
            yield item, function(item)


class ProcessExecutor:
    """A ``concurrent.futures.ProcessPoolExecutor`` of ``workers`` local processes.

    Args:
        workers: processes (default: :func:`default_workers`).
        max_in_flight: tasks submitted and not yet collected (default 2 x workers).
    """

    def __init__(self, workers: int | None = None, max_in_flight: int | None = None) -> None:
        workers = default_workers() if workers is None else workers
        if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
            raise ValueError(f"workers must be an integer >= 1, got {workers!r}")
        self.workers = workers
        self.max_in_flight = max_in_flight if max_in_flight is not None else 2 * workers

    def map_unordered(self, function, items):
        items = iter(items)
        pool = ProcessPoolExecutor(max_workers=self.workers)
        finished = False
        try:
            pending: dict[Any, list[Any]] = {}

            def fill() -> None:
                for item in itertools.islice(items, max(0, self.max_in_flight - len(pending))):
                    pending[pool.submit(function, item)] = item

            fill()
            while pending:
                done, _ = wait(pending, return_when=FIRST_COMPLETED)
                for future in done:
                    item = pending.pop(future)
                    # a dead worker process raises BrokenProcessPool here: the pool is unusable and
                    # the sweep (fishsim.experiments.sweep.run_sweep) reports it with its folder
                    yield item, future.result()
                fill()
            finished = True
        finally:
            if finished:
                pool.shutdown(wait=True)
            else:  # interrupted (Ctrl-C, an error, the consumer stopped): do not wait for runs nobody collects
                processes = list((getattr(pool, "_processes", None) or {}).values())
                pool.shutdown(wait=False, cancel_futures=True)
                for process in processes:
                    process.terminate()


class DaskExecutor:
    """Runs the items as Dask tasks on a ``distributed`` cluster.

    Args:
        scheduler: a scheduler address (``tcp://HOST:PORT``) or None to start an embedded
            ``LocalCluster`` of ``workers`` single-threaded worker processes for this sweep.
        workers: worker processes of the embedded cluster (default :func:`default_workers`;
            with a scheduler address only the sweep's batch size is chosen from it).
        max_in_flight: tasks submitted and not yet collected (default 2 x the cluster's threads).
        connect_timeout_s: how long to wait for the scheduler and for at least one worker, s.
        allowed_failures: how often a task may lose its worker before it is given up
            (distributed's ``scheduler.allowed-failures``, applied to the embedded cluster; an
            external scheduler keeps its own setting). A given-up task yields :class:`TaskLost`.

    Raises:
        ImportError: dask / distributed are not installed (names the extra to install).
    """

    def __init__(self, scheduler: str | None = None, workers: int | None = None, max_in_flight: int | None = None,
                 connect_timeout_s: float = 30.0, allowed_failures: int = 3) -> None:
        require_dask()
        workers = default_workers() if workers is None else workers
        if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
            raise ValueError(f"workers must be an integer >= 1, got {workers!r}")
        if scheduler is not None and not (isinstance(scheduler, str) and "://" in scheduler):
            raise ValueError(f"scheduler must be an address like tcp://HOST:PORT, got {scheduler!r}")
        self.scheduler, self.workers = scheduler, workers
        self.max_in_flight, self.connect_timeout_s = max_in_flight, float(connect_timeout_s)
        self.allowed_failures = int(allowed_failures)

    def _client(self):
        import dask
        from distributed import Client, LocalCluster

        if self.scheduler is None:
            with dask.config.set({"distributed.scheduler.allowed-failures": self.allowed_failures}):
                cluster = LocalCluster(n_workers=self.workers, threads_per_worker=1, processes=True,
                                       dashboard_address="127.0.0.1:0", host="127.0.0.1")
            return Client(cluster, timeout=self.connect_timeout_s), cluster
        try:
            client = Client(self.scheduler, timeout=self.connect_timeout_s)
        except (OSError, TimeoutError) as exc:
            raise ExecutorError(f"cannot reach the Dask scheduler at {self.scheduler}: {exc}") from None
        try:
            client.wait_for_workers(1, timeout=self.connect_timeout_s)
        except TimeoutError:
            client.close()
            raise ExecutorError(f"the Dask scheduler at {self.scheduler} has no worker after "
                               f"{self.connect_timeout_s:g} s: start `dask worker {self.scheduler}`") from None
        return client, None

    def map_unordered(self, function, items):
        from distributed import as_completed
        from distributed.scheduler import KilledWorker

        items = iter(items)
        client, cluster = self._client()
        try:
            version = _fishsim_version()
            for address, theirs in client.run(_fishsim_version).items():
                if theirs != version:
                    raise WorkerVersionError(f"Dask worker {address} runs fishsim {theirs} but the client runs "
                                             f"fishsim {version}: install the client's version on every worker")
            threads = max(1, sum(client.nthreads().values()))
            limit = self.max_in_flight if self.max_in_flight is not None else 2 * threads
            call = _Checked(function, version)
            pending: dict[Any, Any] = {}
            queue = as_completed()

            def submit(n: int) -> None:
                for item in itertools.islice(items, n):
                    future = client.submit(call, item, pure=False)
                    pending[future] = item
                    queue.add(future)

            submit(limit)
            for future in queue:
                item = pending.pop(future)
                try:
                    result = future.result()
                except KilledWorker as exc:
                    result = TaskLost(f"Dask gave the task up after its worker died {self.allowed_failures + 1} "
                                      f"times ({exc})" if self.scheduler is None else f"Dask gave the task up: {exc}")
                yield item, result
                future.release()
                submit(1)
        finally:
            client.close()
            if cluster is not None:
                cluster.close()


def require_dask() -> None:
    """Raise ImportError naming the extra when dask / distributed are missing."""
    try:
        import dask  # noqa: F401
        import distributed  # noqa: F401
    except ImportError as exc:
        raise ImportError(f"--executor dask needs dask and distributed ({exc}); install them with "
                          "pip install 'fishsim[dask]'") from None


def make_executor(name: str = "local", *, workers: int | None = None, scheduler: str | None = None):
    """The executor called ``name`` (``"local"`` or ``"dask"``, :data:`EXECUTORS`).

    ``local`` with one worker runs in this process (:class:`SerialExecutor`); a ``scheduler``
    address needs ``dask``.

    Raises:
        ValueError: an unknown name, a scheduler address with ``local``, or bad numbers.
        ImportError: ``dask`` without dask / distributed installed.
    """
    if name == "local":
        if scheduler is not None:
            raise ValueError("--scheduler needs --executor dask (the local executor runs on this machine only)")
        workers = default_workers() if workers is None else workers
        return SerialExecutor() if workers == 1 else ProcessExecutor(workers)
    if name == "dask":
        return DaskExecutor(scheduler, workers)
    raise ValueError(f"executor must be one of {', '.join(EXECUTORS)}, got {name!r}")


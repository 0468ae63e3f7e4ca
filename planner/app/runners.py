"""Where the runs of an experiment execute: in this process, a local process pool, or Dask.

Every runner maps one picklable function over a list of items and yields ``(position, outcome)``
as runs finish, in any order; ``outcome`` is the function's return value or a :class:`Failed`
with the reason. Runners know nothing about planning (see :mod:`planner.app.experiments`).

* :class:`SequentialRunner` — in this process, one after the other;
* :class:`PoolRunner` — ``N`` spawned local processes (no Dask needed);
* :class:`DaskRunner` — a Dask distributed cluster: a scheduler address (``tcp://host:8786``,
  started by hand with ``dask scheduler`` and ``dask worker ADDRESS``) or ``local:N``, a
  :class:`distributed.LocalCluster` of ``N`` single-threaded worker processes. Dask is imported
  only here, and only when this runner starts.

Failures: a run whose worker process dies is run once more (:data:`ATTEMPTS` in all), then
reported as :class:`Failed` (in the local pool, a run merely in flight beside a dying one is re-run
alone, not failed with it; a local pool found broken while idle is replaced, at most
:data:`IDLE_RESTARTS` times in a row); a run that raises is :class:`Failed` at once. A :class:`Stop`
(set by a signal handler) makes :meth:`Runner.map` cancel what has not finished and return;
finished outcomes have been yielded already.
"""

from __future__ import annotations

import contextlib
import logging
import os
import queue
import signal
import socket
import time
import uuid
from abc import ABC, abstractmethod
from collections import deque
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from typing import Any

log = logging.getLogger(__name__)

#: Environment variables pinning numerical libraries to one thread in worker processes.
SINGLE_THREAD_ENV = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")
#: How often a waiting runner looks at its :class:`Stop` (seconds).
POLL_S = 0.2
#: Worker deaths while a run is in flight that make it :class:`Failed`.
ATTEMPTS = 2
#: Local pools in a row that may be found broken before running anything (a worker killed while
#: idle) and replaced; one more is an error.
IDLE_RESTARTS = ATTEMPTS
#: Prefix of a ``--scheduler`` value asking for a local Dask cluster (``local:N``).
LOCAL_PREFIX = "local:"
#: Seconds to wait for a remote scheduler to answer and for its first worker to join.
CONNECT_TIMEOUT_S = 30.0
#: Statuses of a Dask future, seen after its done-callback, whose result was lost with the worker
#: that held it (a later run killed that worker before the result was read): Dask computes it
#: again, so it is waited for once more, not reported as failed.
RECOMPUTED_STATUSES = frozenset({"lost", "pending"})
#: Dask scheduler policy while a grid runs: a task is retried once after its worker dies
#: (``allowed_failures``), and each single-threaded worker holds exactly one task at a time
#: (``WORKER_SATURATION`` 1), so a dying worker takes only the run it was running with it.
DASK_POLICY = {"allowed_failures": ATTEMPTS - 1, "WORKER_SATURATION": 1.0}
#: Dask configuration of a ``local:N`` cluster: :data:`DASK_POLICY`, and less of Dask's own
#: background work, which takes CPU from the runs on a busy machine (idle, a 2-worker cluster
#: used about 55 ms of CPU a second with Dask's defaults, 11 ms with these): no statistical
#: profiler sampling the workers' stacks every 10 ms, no work stealing (with worker saturation
#: 1 the queued tasks wait on the scheduler: there is nothing to steal), and the event-loop
#: health tick, the system monitor and the memory monitor at 1 s, 5 s and 1 s instead of
#: 20 ms, 0.5 s and 0.1 s (nobody watches a dashboard here; runs use little memory).
LOCAL_DASK_CONFIG = {
    "distributed.scheduler.allowed-failures": DASK_POLICY["allowed_failures"],
    "distributed.scheduler.worker-saturation": DASK_POLICY["WORKER_SATURATION"],
    "distributed.worker.profile.enabled": False,
    "distributed.scheduler.work-stealing": False,
    "distributed.admin.tick.interval": "1s",
    "distributed.admin.system-monitor.interval": "5s",
    "distributed.worker.memory.monitor-interval": "1s",
}
#: Local Dask workers are started from one forkserver that has imported Dask once instead of
#: each spawned worker importing it (about half the cluster's start and most of its close on a
#: loaded 2-core machine); the first of these that this platform has. A worker that the nanny
#: restarts after a crash is spawned.
LOCAL_START_METHODS = ("forkserver", "spawn")


@dataclass(frozen=True)
class Failed:
    """A run that could not finish, with the reason (one line)."""

    reason: str


class Stop:
    """Set by a signal handler; runners check it while waiting and stop early."""

    def __init__(self) -> None:
        self.requested = False

    def request(self) -> None:
        """Ask the runner to stop: cancel unfinished runs, keep the finished ones."""
        self.requested = True


def where() -> tuple[str, str]:
    """``(worker, host)`` of the calling process: the Dask worker address, else ``local:PID``."""
    worker = f"{LOCAL_PREFIX}{os.getpid()}"
    with contextlib.suppress(ImportError, ValueError):
        import sys

        if "distributed" in sys.modules:  # a Dask worker has it loaded; never import it here
            from distributed import get_worker

            worker = get_worker().address
    return worker, socket.gethostname()


def single_threaded() -> None:
    """Pin the numerical libraries of this process to one thread (before they start threads)."""
    os.environ.update({k: "1" for k in SINGLE_THREAD_ENV})


def _pool_worker_init() -> None:
    """Pool workers leave Ctrl-C to the parent (which stops them) and run single-threaded."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    single_threaded()


class Runner(ABC):
    """Runs a function over items; a context manager that owns its processes or cluster."""

    def __enter__(self) -> Runner:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:  # noqa: B027 - optional hook
        """Release processes or cluster connections."""

    @property
    @abstractmethod
    def workers(self) -> int:
        """Worker processes available now."""

    @property
    def description(self) -> str:
        """Where runs execute, for the progress line."""
        return f"{self.workers} worker(s)"

    @abstractmethod
    def map(self, fn: Callable[[Any], Any], items: Sequence[Any],
            stop: Stop | None = None) -> Iterator[tuple[int, Any]]:
        """Yield ``(position in items, fn(item) or Failed)`` as runs finish."""


class SequentialRunner(Runner):
    """Every run in this process, in order."""

    @property
    def workers(self) -> int:
        return 1

    @property
    def description(self) -> str:
        return "this process"

    def map(self, fn: Callable[[Any], Any], items: Sequence[Any],
            stop: Stop | None = None) -> Iterator[tuple[int, Any]]:
        for i, item in enumerate(items):
            if stop is not None and stop.requested:
                return
            try:
                out = fn(item)
            except Exception as exc:  # a planner bug must not lose the grid
                out = Failed(_reason(exc))
            yield i, out


class PoolRunner(Runner):
    """``workers`` spawned local processes, one run each at a time.

    At most ``workers`` runs are in flight. When a worker process dies the whole pool breaks and
    every run in flight is lost, but which of them killed it is unknown: each is charged one
    death and becomes a *suspect*. Suspects are re-run in a fresh pool one at a time, alone, so a
    second death is the run's own; a run is :class:`Failed` after :data:`ATTEMPTS` deaths, and an
    innocent run that was merely in flight beside a dying one is not failed with it. A pool found
    broken while idle (its submission raises) is replaced, no run charged, at most
    :data:`IDLE_RESTARTS` times in a row.
    """

    def __init__(self, workers: int) -> None:
        if workers < 1:
            raise ValueError(f"workers must be >= 1, got {workers}")
        self.n = workers
        self._pool: ProcessPoolExecutor | None = None

    @property
    def workers(self) -> int:
        return self.n

    @property
    def description(self) -> str:
        return f"{self.n} local process(es)"

    def _start(self) -> ProcessPoolExecutor:
        import multiprocessing as mp

        saved = {k: os.environ.get(k) for k in SINGLE_THREAD_ENV}
        single_threaded()  # spawned children inherit it before importing numpy
        try:
            self._pool = ProcessPoolExecutor(self.n, mp_context=mp.get_context("spawn"),
                                             initializer=_pool_worker_init)
        finally:
            for k, v in saved.items():
                if v is None:
                    os.environ.pop(k, None)
                else:
                    os.environ[k] = v
        return self._pool

    def close(self) -> None:
        """Stop the worker processes at once (unfinished runs are abandoned)."""
        pool, self._pool = self._pool, None
        if pool is None:
            return
        # Python 3.11 has no public way to end running workers; they would otherwise finish
        # their runs first, which could take the whole time limit.
        for proc in list(getattr(pool, "_processes", {}).values()):
            with contextlib.suppress(Exception):
                proc.terminate()
        pool.shutdown(wait=True, cancel_futures=True)

    def map(self, fn: Callable[[Any], Any], items: Sequence[Any],
            stop: Stop | None = None) -> Iterator[tuple[int, Any]]:
        pending = deque(range(len(items)))
        suspects: deque[int] = deque()
        deaths = [0] * len(items)
        inflight: dict[Future, int] = {}
        idle_breaks = 0
        pool = self._pool or self._start()
        try:
            while pending or suspects or inflight:
                if stop is not None and stop.requested:
                    return
                try:
                    self._submit(pool, fn, items, pending, suspects, inflight, deaths)
                    idle_breaks = 0
                except BrokenProcessPool:  # it broke while idle (a worker killed between runs)
                    if not inflight:       # else the wait below finds the runs lost, and restarts it
                        idle_breaks += 1
                        if idle_breaks > IDLE_RESTARTS:  # new pools break before running anything
                            self.close()
                            raise
                        log.warning("the worker pool broke while idle; starting a new one")
                        pool = self._restart()
                        continue
                done, _ = wait(inflight, timeout=POLL_S, return_when=FIRST_COMPLETED)
                broken = []
                for fut in done:
                    i = inflight.pop(fut)
                    try:
                        yield i, fut.result()
                    except BrokenProcessPool:
                        broken.append(i)
                    except Exception as exc:
                        yield i, Failed(_reason(exc))
                if not broken:
                    continue
                for fut, i in list(inflight.items()):  # finished since the wait: not lost
                    if fut.done() and fut.exception() is None:
                        del inflight[fut]
                        yield i, fut.result()
                broken += inflight.values()
                inflight.clear()
                log.warning("a worker process died; %d run(s) in flight lost with it", len(broken))
                pool = self._restart()
                for i in sorted(broken):
                    deaths[i] += 1
                    if deaths[i] >= ATTEMPTS:
                        yield i, Failed(f"its worker process died {deaths[i]} times while running it")
                    else:
                        suspects.append(i)
        finally:
            if inflight:
                self.close()

    def _restart(self) -> ProcessPoolExecutor:
        """A fresh pool in place of a broken one."""
        self.close()
        return self._start()

    def _submit(self, pool: ProcessPoolExecutor, fn: Callable[[Any], Any], items: Sequence[Any],
                pending: deque[int], suspects: deque[int], inflight: dict[Future, int],
                deaths: list[int]) -> None:
        """Fill the pool: a suspect (a run lost with a dying worker) only alone, and nothing
        beside it while it runs; otherwise up to ``workers`` runs. A run stays queued when its
        submission raises (a broken pool)."""
        if suspects or any(deaths[i] for i in inflight.values()):
            if suspects and not inflight:
                fut = pool.submit(fn, items[suspects[0]])
                inflight[fut] = suspects.popleft()
            return
        while pending and len(inflight) < self.n:
            fut = pool.submit(fn, items[pending[0]])  # taken off the queue only once submitted
            inflight[fut] = pending.popleft()


class DaskRunner(Runner):
    """Runs on a Dask distributed cluster: one task per run, single-threaded workers.

    Parameters
    ----------
    scheduler
        ``local:N`` (a :class:`distributed.LocalCluster` of ``N`` worker processes, one thread
        each, started and closed by this runner) or a scheduler address (``tcp://host:port``).
        On a remote scheduler the runner sets :data:`DASK_POLICY` while it runs and restores
        the scheduler's own values when it closes.
    """

    def __init__(self, scheduler: str) -> None:
        self.scheduler = scheduler
        self.local_workers = parse_local(scheduler)
        self._client: Any = None
        self._cluster: Any = None
        self._saved_policy: dict[str, Any] | None = None
        self._workers_seen = (0.0, 0)

    def start(self) -> DaskRunner:
        """Start the local cluster or connect to the scheduler (waits for one worker)."""
        import dask
        from distributed import Client, LocalCluster

        # the client's own INFO lines (cluster start and close) are not the user's business
        logging.getLogger("distributed").setLevel(max(logging.getLogger().getEffectiveLevel(), logging.WARNING))

        if self.local_workers is not None:
            with dask.config.set({**LOCAL_DASK_CONFIG,
                                  "distributed.worker.multiprocessing-method": local_start_method()}):
                self._cluster = LocalCluster(n_workers=self.local_workers, threads_per_worker=1,
                                             processes=True, dashboard_address=":0")
            self._client = Client(self._cluster)
            self._client.wait_for_workers(self.local_workers, timeout=CONNECT_TIMEOUT_S)
        else:
            self._client = Client(self.scheduler, timeout=CONNECT_TIMEOUT_S)
            self._client.wait_for_workers(1, timeout=CONNECT_TIMEOUT_S)
            self._saved_policy = self._client.run_on_scheduler(_set_policy, policy=DASK_POLICY)
        return self

    def __enter__(self) -> DaskRunner:
        return self.start()

    def close(self) -> None:
        """Restore the scheduler's policy, close the client (and the local cluster)."""
        client, self._client = self._client, None
        if client is not None:
            if self._saved_policy is not None:
                with contextlib.suppress(Exception):
                    client.run_on_scheduler(_set_policy, policy=self._saved_policy)
            client.close()
        cluster, self._cluster = self._cluster, None
        if cluster is not None:
            cluster.close()

    @property
    def client(self) -> Any:
        """The :class:`distributed.Client` (after :meth:`start`)."""
        if self._client is None:
            raise RuntimeError("DaskRunner used before start()")
        return self._client

    @property
    def workers(self) -> int:
        """Workers the scheduler knows now (asked at most once a second)."""
        asked, count = self._workers_seen
        if self._client is not None and time.monotonic() - asked > 1.0:
            count = len(self._client.scheduler_info(n_workers=-1)["workers"])
            self._workers_seen = (time.monotonic(), count)
        return count

    @property
    def description(self) -> str:
        return f"{self.workers} Dask worker(s) at {self.scheduler}"

    def worker_addresses(self) -> list[str]:
        """Addresses of the cluster's workers now."""
        return sorted(self.client.scheduler_info(n_workers=-1)["workers"])

    def map(self, fn: Callable[[Any], Any], items: Sequence[Any],
            stop: Stop | None = None) -> Iterator[tuple[int, Any]]:
        """One task per item, submitted as one graph; finished tasks are taken as they finish.

        Each future's done-callback puts it on a queue (no wait over all futures still
        running each time one finishes), read with a timeout so that a :class:`Stop` is seen. A
        future whose result was lost with a worker before it was read is waited for again.
        """
        client = self.client
        tag = uuid.uuid4().hex[:8]
        submitted = client.map(fn, list(items), key=[f"planner-run-{tag}-{i}" for i in range(len(items))],
                               pure=False)
        finished: queue.SimpleQueue[Any] = queue.SimpleQueue()
        futures = {fut.key: (i, fut) for i, fut in enumerate(submitted)}
        for fut in submitted:
            fut.add_done_callback(finished.put)
        try:
            while futures:
                if stop is not None and stop.requested:
                    return
                try:
                    fut = finished.get(timeout=POLL_S)
                except queue.Empty:
                    continue
                if stop is not None and stop.requested and fut.status != "finished":
                    continue  # stopping: a worker lost to the same Ctrl-C is no failure
                if fut.status in RECOMPUTED_STATUSES:
                    fut.add_done_callback(finished.put)  # its result died with a worker: Dask runs it again
                    continue
                if fut.key in futures:
                    yield futures.pop(fut.key)[0], _dask_outcome(fut)
        finally:
            if futures:
                client.cancel([f for _, f in futures.values()])


def local_start_method() -> str:
    """The first of :data:`LOCAL_START_METHODS` that this platform's ``multiprocessing`` has."""
    import multiprocessing as mp

    available = mp.get_all_start_methods()
    return next(m for m in LOCAL_START_METHODS if m in available)


def _dask_outcome(fut: Any) -> Any:
    """A finished future's result, or :class:`Failed` with the reason."""
    if fut.status == "finished":
        return fut.result()
    exc = fut.exception() if fut.status == "error" else None
    if exc is not None and type(exc).__name__ == "KilledWorker":
        return Failed(f"its Dask worker died {ATTEMPTS} times while running it")
    return Failed(_reason(exc) if exc is not None else f"Dask task {fut.status}")


def _set_policy(dask_scheduler: Any, policy: dict[str, Any]) -> dict[str, Any]:
    """Set scheduler attributes (run on the scheduler); returns their previous values."""
    old = {name: getattr(dask_scheduler, name) for name in policy}
    for name, value in policy.items():
        setattr(dask_scheduler, name, value)
    return old


def _reason(exc: BaseException) -> str:
    text = str(exc).strip().splitlines()
    return f"{type(exc).__name__}: {text[0]}" if text else type(exc).__name__


def parse_local(scheduler: str) -> int | None:
    """``N`` of ``local:N``; ``None`` for a scheduler address.

    Raises
    ------
    ValueError
        ``local:`` followed by anything but a positive integer.
    """
    if not scheduler.startswith(LOCAL_PREFIX):
        return None
    text = scheduler[len(LOCAL_PREFIX):]
    if not text.isdigit() or int(text) < 1:
        raise ValueError(f"expected local:N with N >= 1 worker processes, got {scheduler!r}")
    return int(text)


def make_runner(scheduler: str | None, workers: int) -> Runner:
    """The runner of ``planner bench``: Dask with ``--scheduler``, else a pool (or this process)."""
    if scheduler is not None:
        return DaskRunner(scheduler)
    return SequentialRunner() if workers <= 1 else PoolRunner(workers)

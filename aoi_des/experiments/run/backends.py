"""Where chunks of replications run: in-process, loky worker processes, or a Dask cluster.

A :class:`Backend` maps a function over tasks and yields the results as
they complete (unordered); the replication driver
(:mod:`aoi_des.experiments.run.driver`) sizes the chunks from the
backend's chunk durations and its number of workers. :func:`open_backend`
is a context manager: it starts the loky pool or connects to (or starts) a
Dask cluster, probes the Dask workers' versions, and shuts everything down
on exit.

Dask is an optional extra: ``dask.distributed`` is imported only when a
Dask backend is opened.
"""

from __future__ import annotations

import contextlib
import functools
import logging
import platform
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import Future
from dataclasses import dataclass, field
from typing import Any

import joblib
from joblib.externals.loky import reusable_executor
from joblib.parallel import LokyBackend

from aoi_des.errors import SimulationError, choice_error
from aoi_des.experiments.provenance import code_versions
from aoi_des.experiments.run.orphans import start_worker, watch_parent

__all__ = [
    "BACKENDS",
    "CHUNK_SECONDS",
    "Backend",
    "check_workers",
    "open_backend",
    "probe_versions",
    "resolve_jobs",
    "shutdown_workers",
]

BACKENDS = ("loky", "dask")
"""Parallel backends (``n_jobs = 1`` with loky runs in-process)."""

#: Chunk durations [s]: at least ``min`` (dispatch and, for campaigns, commit
#: overhead stay small), at most ``target`` (progress and load balance).
CHUNK_SECONDS = {"serial": {"min": 0.02, "target": 1.0},
                 "loky": {"min": 0.02, "target": 0.5},
                 "dask": {"min": 0.5, "target": 2.0}}
DASK_CONNECT_TIMEOUT_S = 5.0
DASK_PROBE_TIMEOUT_S = 20.0
#: A run whose Dask cluster has had no worker for this long stops, one line [s]
#: (the scheduler would wait for one for ever).
DASK_NO_WORKERS_TIMEOUT_S = 30.0
#: A run whose client has lost its scheduler for this long stops, one line [s]
#: (distributed gives up reconnecting after ``DASK_CONNECT_TIMEOUT_S`` already).
DASK_LOST_SCHEDULER_TIMEOUT_S = 10.0
#: How often the cluster is watched during a run [s].
DASK_WATCH_S = 1.0
#: The loggers of dask.distributed and the libraries under it, quieted while a
#: Dask backend is open: a lost scheduler logs half a dozen tracebacks before
#: the run can say so in one line.
DASK_LOGGERS = ("distributed", "tornado", "asyncio", "bokeh")


def _guarded(func: Callable[..., Any], *args: Any) -> Any:
    """``func(*args)`` on a loky worker that exits if the parent process dies.

    The pool's initializer started the watch when the worker started; this
    covers a pool that was made without it (by another joblib user).
    """
    watch_parent()
    return func(*args)


def shutdown_workers() -> None:
    """Stop loky's reusable worker processes (and with them its resource tracker).

    The command line calls it on every way out, so that no worker outlives
    the ``aoi-des`` process; library callers keep the pool for later calls.
    """
    ex = reusable_executor._executor
    if ex is not None:
        with contextlib.suppress(Exception):
            ex.shutdown(wait=True, kill_workers=True)


@dataclass
class Backend:
    """A place to run chunks.

    Attributes
    ----------
    name : str
        ``"serial"`` (in-process), ``"loky"`` or ``"dask"``.
    workers : int
        Worker processes (1 for serial).
    chunk_min_s, chunk_target_s : float
        Shortest and longest chunk wanted [s].
    """

    name: str
    workers: int
    chunk_min_s: float
    chunk_target_s: float
    client: Any = None
    watch: Any = field(default=None, repr=False)
    _parallel: Any = field(default=None, repr=False)
    _loky: Any = field(default=None, repr=False)

    @property
    def parallel(self) -> bool:
        """Whether tasks leave the process."""
        return self.name != "serial"

    @property
    def submits(self) -> bool:
        """Whether :meth:`submit` serves: tasks can be added while others run (loky)."""
        return self.name == "loky"

    def submit(self, func: Callable[..., Any], task: tuple[Any, ...]) -> Future[Any]:
        """``func(*task)`` on a worker of the pool :meth:`map` uses: its future.

        Lets a caller add tasks as results come in (the replication driver
        hands a parameter point its next checkpoint's chunks as soon as the
        point is judged) instead of waiting for a whole map. Loky only
        (:attr:`submits`).
        """
        if not self.submits:
            raise SimulationError("backend", self.name, "takes tasks by map only")
        self._open()
        return self._loky.submit(functools.partial(_guarded, func, *task))

    def _open(self) -> None:
        if self._parallel is not None:
            return
        # One pool for the whole run: workers stay up between rounds.
        n = -1 if self.name == "dask" else self.workers
        # A loky worker watches its parent from its start, before its
        # first task is unpickled (which imports numpy, numba and the
        # planner: seconds on a loaded machine).
        backend = None if self.name == "dask" else LokyBackend(initializer=start_worker)
        self._parallel = joblib.Parallel(n_jobs=n, backend=backend,
                                         return_as="generator_unordered")
        self._parallel.__enter__()
        self._loky = backend

    def map(self, func: Callable[..., Any], tasks: Sequence[tuple[Any, ...]]) -> Iterator[Any]:
        """``func(*task)`` for every task, results in completion order."""
        if not self.parallel or len(tasks) <= 1:
            return (func(*t) for t in tasks)
        self._open()
        if self.name == "loky":
            return iter(self._parallel(joblib.delayed(_guarded)(func, *t) for t in tasks))
        expected = code_versions()
        watch = self.watch
        return _dask_results(self._parallel(joblib.delayed(_dask_guarded)(expected, func, *t)
                                            for t in tasks),
                             watch.fault if watch is not None else None)

    def close(self) -> None:
        """Release the worker pool (loky keeps its processes for reuse by later runs)."""
        if self._parallel is not None:
            self._parallel.__exit__(None, None, None)
            self._parallel = None
            self._loky = None


def clip(text: object, n: int) -> str:
    """``text`` on one line, at most about ``n`` characters, cut between words."""
    words = " ".join(str(text).split())
    if len(words) <= n:
        return words
    cut = words[:n].rsplit(" ", 1)[0]
    return cut.rstrip(",;:") + " ..."


def _dask_results(results: Iterator[Any], fault: Callable[[BaseException], SimulationError]
                  | None = None) -> Iterator[Any]:
    """The results of a Dask map; losing the cluster is one line (the store keeps its chunks)."""
    try:
        yield from results
    except SimulationError:
        raise
    except Exception as e:
        # Chunk tasks return their own errors as values: whatever escapes is
        # the cluster (all workers gone, the scheduler lost, a timeout).
        if fault is not None:
            raise fault(e) from None
        raise SimulationError("backend", "dask", f"the Dask cluster failed: {type(e).__name__}: "
                              f"{clip(e, 200)}; every committed chunk is stored: run the same "
                              "command again to resume") from None


class _DaskWatch:
    """A thread that watches a Dask cluster during a run and names what was lost.

    Every :data:`DASK_WATCH_S` seconds it asks the scheduler for its worker
    count (with a timeout). A cluster with no worker for
    :data:`DASK_NO_WORKERS_TIMEOUT_S`, or a scheduler that does not answer
    for :data:`DASK_LOST_SCHEDULER_TIMEOUT_S`, ends the run: the watch
    closes the client, which cancels the waiting tasks, and :meth:`fault`
    turns the error that follows into one line.
    """

    def __init__(self, client: Any, where: str, field_: str, value: str) -> None:
        self.client, self.where, self.field, self.value = client, where, field_, value
        self.lost: str | None = None
        self.workers_seen = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True, name="aoi-des-dask-watch")

    def start(self) -> None:
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()

    def _workers(self) -> int | None:
        """The scheduler's worker count, or None when it does not answer."""
        client = self.client
        if client.status != "running":
            return None
        try:
            info = client.sync(client.scheduler.identity, n_workers=0,
                               callback_timeout=max(1.0, 2 * DASK_WATCH_S))
            return int(info.get("n_workers", len(info.get("workers", {}))))
        except Exception:
            return None

    def _run(self) -> None:
        since: dict[str, float] = {}
        while not self._stop.wait(DASK_WATCH_S):
            n = self._workers()
            now = time.monotonic()
            state = "scheduler" if n is None else "workers" if n == 0 else None
            if n:
                self.workers_seen = max(self.workers_seen, n)
            for k in ("scheduler", "workers"):
                if k != state:
                    since.pop(k, None)
            if state is None:
                continue
            start = since.setdefault(state, now)
            limit = (DASK_LOST_SCHEDULER_TIMEOUT_S if state == "scheduler"
                     else DASK_NO_WORKERS_TIMEOUT_S)
            if now - start >= limit:
                self.lost = state
                with contextlib.suppress(Exception):
                    self.client.close(timeout=2)
                return

    def fault(self, e: BaseException) -> SimulationError:
        """The one line of a run whose cluster failed with ``e``."""
        resume = "every committed chunk is stored: run the same command again to resume"
        lost = self.lost
        if lost is None and self.client.status != "running":
            lost = "scheduler"
        if lost == "workers":
            return SimulationError(self.field, self.value, (
                f"every Dask worker{self.where} was lost (none for "
                f"{DASK_NO_WORKERS_TIMEOUT_S:g} s); {resume} once workers have joined"))
        if lost == "scheduler":
            return SimulationError(self.field, self.value, (
                f"the Dask scheduler{self.where} was lost (the connection closed and "
                f"did not come back); {resume} once it is up"))
        return SimulationError(self.field, self.value, (
            f"the Dask cluster{self.where} failed: {type(e).__name__}: {clip(e, 160)}; "
            f"{resume}"))


def _quiet_dask_logs() -> Callable[[], None]:
    """Quiet the loggers of dask.distributed and tornado; returns what restores them.

    Called once distributed is imported: its logging configuration gives
    some of its loggers levels of their own, so every existing logger under
    :data:`DASK_LOGGERS` is set (the ones made later inherit the quiet).
    """
    names = [n for n in list(logging.root.manager.loggerDict)
             if any(n == p or n.startswith(p + ".") for p in DASK_LOGGERS)]
    loggers = [logging.getLogger(n) for n in {*names, *DASK_LOGGERS}]
    levels = [lg.level for lg in loggers]
    for lg in loggers:
        lg.setLevel(logging.CRITICAL + 1)

    def restore() -> None:
        for lg, level in zip(loggers, levels, strict=True):
            lg.setLevel(level)

    return restore


def resolve_jobs(n_jobs: Any) -> int:
    """Worker count of ``n_jobs`` (``-1`` or None: every core)."""
    if n_jobs is None or (isinstance(n_jobs, int) and not isinstance(n_jobs, bool)
                          and n_jobs == -1):
        return max(1, int(joblib.cpu_count()))
    if isinstance(n_jobs, bool) or not isinstance(n_jobs, int) or n_jobs < 1:
        raise SimulationError("n_jobs", n_jobs, "must be an integer >= 1 (or -1 for all cores)")
    return n_jobs


def _chunk_seconds(name: str) -> tuple[float, float]:
    c = CHUNK_SECONDS[name]
    return c["min"], c["target"]


@contextlib.contextmanager
def open_backend(name: str = "loky", n_jobs: Any = -1, scheduler_address: str | None = None
                 ) -> Iterator[Backend]:
    """Open a backend for the duration of a ``with`` block.

    Parameters
    ----------
    name : {"loky", "dask"}
        ``loky`` with one job runs in-process (``Backend.name == "serial"``).
    n_jobs : int, optional
        Worker processes (``-1``: every core); for Dask the size of a local
        cluster (ignored with ``scheduler_address``).
    scheduler_address : str, optional
        ``tcp://host:port`` of a running Dask scheduler.

    Raises
    ------
    SimulationError
        A bad name or job count, Dask not installed, an unreachable or
        mismatched cluster (one line each).
    """
    if name not in BACKENDS:
        raise choice_error(SimulationError, "backend", name, BACKENDS, "backend")
    if scheduler_address is not None and name != "dask":
        raise SimulationError("scheduler_address", scheduler_address, "needs `backend` 'dask'")
    jobs = resolve_jobs(n_jobs)
    if name == "dask":
        with _dask(jobs, scheduler_address) as be:
            try:
                yield be
            finally:
                be.close()
        return
    kind = "loky" if jobs > 1 else "serial"
    be = Backend(kind, jobs, *_chunk_seconds(kind))
    try:
        yield be
    finally:
        be.close()


@contextlib.contextmanager
def _dask(n_jobs: int, address: str | None) -> Iterator[Backend]:
    try:
        from dask.distributed import Client, LocalCluster
    except ImportError:
        raise SimulationError("backend", "dask", "needs dask.distributed: pip install "
                              "'aoi-des[dask]'") from None
    cluster = None
    client = None
    restore_logs = _quiet_dask_logs()
    try:
        if address is None:
            try:
                cluster = LocalCluster(n_workers=n_jobs, threads_per_worker=1, processes=True,
                                       host="127.0.0.1", dashboard_address=None,
                                       silence_logs=logging.ERROR)
                client = Client(cluster, timeout=f"{DASK_CONNECT_TIMEOUT_S}s")
            except Exception as e:
                raise SimulationError("n_jobs", n_jobs, f"cannot start a local Dask cluster of "
                                      f"that many workers on 127.0.0.1: {type(e).__name__}: "
                                      f"{e}") from None
        else:
            client = _connect(Client, address)
        _probe(client, address or "the local cluster")
        workers = max(1, sum(client.nthreads().values()))
        watch = _DaskWatch(client, " of the local cluster" if address is None else "",
                           "backend" if address is None else "scheduler_address",
                           "dask" if address is None else address)
        watch.start()
        try:
            with joblib.parallel_config(backend="dask"):
                yield Backend("dask", workers, *_chunk_seconds("dask"), client=client,
                              watch=watch)
        finally:
            watch.stop()
    finally:
        if client is not None:
            with contextlib.suppress(Exception):
                client.close(timeout=5)
        if cluster is not None:
            with contextlib.suppress(Exception):
                cluster.close(timeout=5)
        restore_logs()


def probe_versions() -> dict[str, str]:
    """Run on a Dask worker: the versions it would compute with."""
    return {**code_versions(), "python_version": platform.python_version()}


def _connect(client_class: Any, address: str) -> Any:
    """A Client of the scheduler at ``address``, or one line within the timeout.

    The connection runs in a daemon thread with a hard deadline: something
    that is not a Dask scheduler may accept the connection and never answer
    (an HTTP server), or answer bytes that distributed misreads as a huge
    frame (an HTTP 400 reply).
    """
    box: dict[str, Any] = {}

    def connect() -> None:
        try:
            box["client"] = client_class(address, timeout=f"{DASK_CONNECT_TIMEOUT_S}s")
        except BaseException as e:  # reported by the caller's thread
            box["error"] = e

    t = threading.Thread(target=connect, daemon=True, name="aoi-des-dask-connect")
    t.start()
    t.join(DASK_CONNECT_TIMEOUT_S + 5.0)
    if "client" in box:
        return box["client"]
    e = box.get("error")
    if e is None:
        raise SimulationError("scheduler_address", address,
                              f"no Dask scheduler answered within {DASK_CONNECT_TIMEOUT_S:g} s "
                              "(something accepted the connection but did not speak the "
                              "Dask protocol)")
    if isinstance(e, OSError | TimeoutError):
        raise SimulationError("scheduler_address", address,
                              f"no Dask scheduler answered within {DASK_CONNECT_TIMEOUT_S:g} s "
                              f"({clip(e, 200)})")
    raise SimulationError("scheduler_address", address,
                          f"is not a Dask scheduler (the connection failed with "
                          f"{type(e).__name__}: {clip(e, 160)})")


def _probe(client: Any, where: str) -> None:
    """Every worker imports aoi_des and reports its versions (``client.run``, timed)."""
    field_ = "scheduler_address" if where != "the local cluster" else "backend"
    value = where if field_ == "scheduler_address" else "dask"
    box: dict[str, Any] = {}

    def run() -> None:
        try:
            box["remote"] = client.run(probe_versions, on_error="return")
        except BaseException as e:  # reported by the caller's thread
            box["error"] = e

    t = threading.Thread(target=run, daemon=True, name="aoi-des-dask-probe")
    t.start()
    t.join(DASK_PROBE_TIMEOUT_S)
    remote = box.get("remote")
    if remote is None and "error" not in box:
        raise SimulationError(field_, value, f"the Dask workers did not answer a probe within "
                              f"{DASK_PROBE_TIMEOUT_S:g} s")
    if remote is None or not remote:
        e = box.get("error")
        raise SimulationError(field_, value, "the cluster has no workers" if e is None else
                              f"the probe of the Dask workers failed: {type(e).__name__}: {e}")
    check_workers(remote, field_, value)


def check_workers(remote: dict[str, Any], field_: str, value: Any) -> None:
    """Every worker's probe must have succeeded with the client's versions."""
    local = code_versions()
    for address, got in sorted(remote.items()):
        if isinstance(got, BaseException):
            raise SimulationError(field_, value, f"the probe task failed on the Dask worker "
                                  f"{address} (can it import aoi_des?): "
                                  f"{type(got).__name__}: {got}")
        diff = [f"{k} {got.get(k)!s:.12} (worker) != {v:.12} (client)"
                for k, v in local.items() if got.get(k) != v]
        if diff:
            raise SimulationError(field_, value, f"the Dask worker {address} runs other code: "
                                  + "; ".join(diff) + " (stop it or give it the same install)")


def _dask_guarded(expected: dict[str, str], func: Callable[..., Any], *args: Any) -> Any:
    """``func(*args)`` on a Dask worker that was checked when it joined (a late worker too)."""
    got = code_versions()
    if got != expected:
        from distributed import get_worker

        where = get_worker().address
        diff = [k for k in expected if got.get(k) != expected[k]]
        raise SimulationError("scheduler_address", where, f"this Dask worker runs other code "
                              f"({', '.join(diff)} differ from the client's)")
    return func(*args)

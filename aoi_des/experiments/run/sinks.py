"""Where the replication driver hands its chunks: memory (``simulate``) or a campaign store.

One sink per destination, each told what to keep:

``keep = "rows"``
    Every replication's record: numpy columns in memory (:class:`MemorySink`),
    the ``replications`` table of a store (:class:`StoreSink`).
``keep = "summary"``
    Only the accumulators of the estimates
    (:mod:`aoi_des.experiments.stats.accumulators`): each chunk is scored
    by its job's estimator, accumulated, and its scores are paired with
    those of the other policies of its point as both reach the same
    indices (:class:`~aoi_des.experiments.stats.pairing.Pairing`). Memory
    and store size do not grow with the replication count. A store also
    keeps the scores still waiting for a pair, so that a resumed run folds
    no pair twice and counts no chunk twice.

The scoring, the pairing, the restoring of a point's pairs and the checks
of the checkpoints are the base class's (:class:`Sink`); a destination only
writes and reads. Job keys are ``(point, policy)`` in both (``simulate``'s
point is 0), and the policies of a point are paired in the order the sink
was given.
"""

from __future__ import annotations

import functools
from abc import ABC, abstractmethod
from collections.abc import Callable, Hashable, Mapping, Sequence
from contextlib import AbstractContextManager, nullcontext
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from aoi_des.engines.chunk import ChunkResult
from aoi_des.engines.records import OrderInfo
from aoi_des.experiments.run.driver import Job, error_text
from aoi_des.experiments.stats.accumulators import JobSummary, Quantity, job_summary
from aoi_des.experiments.stats.estimators import Draws, SampleEstimator, pool_draws
from aoi_des.experiments.stats.pairing import Pairing
from aoi_des.experiments.stats.samples import Accumulated, PolicySamples, Rows
from aoi_des.experiments.store.store import CampaignStore

__all__ = ["COLUMNS", "MemorySink", "ScoredChunk", "Sink", "StoreSink", "score_chunk"]

COLUMNS = ("replication", "total_aoi", "task_aoi", "peak_aoi", "attempted", "successful",
           "delivered", "log_weight")
"""The per-replication columns a sink keeps with ``keep = "rows"``."""

Fold = tuple[Hashable, Hashable, int, int, Quantity]
"""A pair folded by a chunk: keys ``a``, ``b``, replications ``start..stop-1``, ``a - b``."""


def _policy(key: Hashable) -> Any:
    return key[1]  # type: ignore[index]


def _point(job_or_group: Any) -> int:
    """The campaign point of a job (its group), or a group itself."""
    group: Any = job_or_group.group if isinstance(job_or_group, Job) else job_or_group
    return int(group)


@dataclass(frozen=True)
class ScoredChunk:
    """What a summary sink keeps of a chunk (:func:`score_chunk`).

    Its replications ``start..stop-1``, engine and orders, its
    :class:`~aoi_des.experiments.stats.accumulators.JobSummary` and the
    scores of its totals (for the paired differences).
    """

    start: int
    stop: int
    engine: str
    orders: tuple[OrderInfo, ...] | None
    summary: JobSummary
    scores: np.ndarray = field(repr=False)

    def __len__(self) -> int:
        return self.stop - self.start


def score_chunk(chunk: ChunkResult, estimator: SampleEstimator,
                task_baselines: Sequence[float] | None, per_order: int | None) -> ScoredChunk:
    """:func:`~aoi_des.experiments.stats.accumulators.job_summary` of a chunk, with what a
    summary sink keeps of its records (a worker's task: module level, pickled by reference)."""
    summary, y = job_summary(chunk, estimator, task_baselines, per_order)
    n = len(chunk)
    start = int(chunk.replication[0]) if n else 0
    stop = int(chunk.replication[-1]) + 1 if n else 0
    return ScoredChunk(start, stop, chunk.engine, chunk.orders, summary, y)


def _by_group(jobs: Sequence[Job]) -> dict[Hashable, list[Job]]:
    """The jobs of each group, in their order (one pass: a campaign has thousands)."""
    out: dict[Hashable, list[Job]] = {}
    for j in jobs:
        out.setdefault(j.group, []).append(j)
    return out


class Sink(ABC):
    """What every destination shares: keeping rows or accumulators (module docstring).

    Parameters
    ----------
    keep : {"rows", "summary"}
    policies : sequence
        The policies of a point in the order their pairs are made (``a``
        before ``b``); others follow in the order they join.
    task_baselines : mapping, optional
        Per job key, its plan's per-task all-success totals [slots]
        (summary mode; a pool's come with its orders).
    """

    def __init__(self, keep: str, policies: Sequence[Hashable] = (),
                 task_baselines: Mapping[Any, Sequence[float] | None] | None = None
                 ) -> None:
        if keep not in ("rows", "summary"):
            raise ValueError(f"keep must be 'rows' or 'summary', not {keep!r}")
        self.keep = keep
        self.rank = {p: i for i, p in enumerate(policies)}
        self.task_baselines = dict(task_baselines or {})
        self.pairing = Pairing()
        self._joined: set[Hashable] = set()

    # -- the driver's interface ---------------------------------------------
    def reserve(self, jobs: Sequence[Job], replications: int) -> None:
        """A group's jobs will hold replications ``0..replications-1``."""
        if self.keep == "rows":
            self._reserve_rows(jobs, replications)
            return
        for group, members in _by_group(jobs).items():
            if group not in self._joined:
                self._join(group, members)

    def scorer(self, job: Job) -> Callable[[ChunkResult], ScoredChunk] | None:
        """What a summary sink keeps of a chunk of ``job``, computed where the chunk runs.

        ``scorer(job)(chunk)`` is :func:`score_chunk` of the chunk for the job's
        estimator: a worker returns that instead of the chunk's records, so
        that the parent, which keeps the chunks of every worker, only pairs
        and stores them (on a campaign of small points the parent's scoring
        otherwise sets the pace of both workers). None with rows.
        """
        if self.keep == "rows":
            return None
        return functools.partial(score_chunk, estimator=job.estimator,
                                 task_baselines=self.task_baselines.get(job.key),
                                 per_order=job.per_order)

    def add(self, job: Job, chunk: ChunkResult | ScoredChunk) -> None:
        """Keep one chunk: its rows, or its accumulators and the pairs it completes.

        ``chunk``: its records, or with accumulators what :meth:`scorer` made of them.
        """
        if self.keep == "rows":
            if not isinstance(chunk, ChunkResult):
                raise TypeError("a sink of rows keeps a chunk's records")
            self._put_rows(job, chunk)
            return
        scored = chunk if isinstance(chunk, ScoredChunk) else score_chunk(
            chunk, job.estimator, self.task_baselines.get(job.key), job.per_order)
        folds: list[Fold] = []
        kept: list[Hashable] = []
        released: list[tuple[Hashable, int]] = []
        if len(scored):
            folds, kept, released = self.pairing.add(job.group, job.key, scored.start,
                                                     scored.scores, scored.summary.total.shift)
        self._put_summary(job, scored, folds, scored.scores if kept else None, released)

    def samples(self, job: Job, stop: int) -> Draws | Quantity:
        """What the stopping rule judges: replications ``0..stop-1`` of the job."""
        if self.keep == "rows":
            total, lw = self._totals(job, stop)
            return pool_draws(total, lw, job.per_order,
                              self._orders(job.key) if job.per_order else None)
        summary = self._accumulated(job.key, stop)
        if summary.n != stop:
            raise RuntimeError(f"the accumulators of {job.key!r} hold {summary.n} "
                               f"replications, not the {stop} of the checkpoint")
        return summary.total

    def finish(self, jobs: Sequence[Job], replications: int, target_met: bool) -> None:
        """A group stopped at ``replications``."""
        self._stopped(jobs, replications, target_met)

    def batch(self) -> AbstractContextManager[None]:
        """A context whose chunks and verdicts are kept together (memory: nothing to do)."""
        return nullcontext()

    def fail(self, job: Job, start: int, stop: int, error: BaseException) -> None:
        """A chunk failed: the job leaves its pairs; the destination records or raises."""
        if self.keep == "summary":
            self._release(job.group, self.pairing.leave(job.group, job.key))
        self._failed(job, start, stop, error)

    # -- pairing ------------------------------------------------------------
    def _join(self, group: Hashable, jobs: Sequence[Job]) -> None:
        """Join a group's jobs to the pairing, with what the destination has folded and kept."""
        self._joined.add(group)
        members = sorted(jobs, key=lambda j: self.rank.get(_policy(j.key), len(self.rank)))
        stored = self._stored_members(group)
        progress = self._pair_progress(group)
        joining = sorted([(j.key, j.per_order) for j in members] + [m[:2] for m in stored],
                         key=lambda m: self.rank.get(_policy(m[0]), len(self.rank)))
        for key, per_order in joining:
            self.pairing.join(group, key, per_order, progress)
        for key, start, shift, y in self._waiting(group):
            if key in self.pairing.waiting:
                self.pairing.wait(key, start, y, shift)
        done = {j.key: j.done.runs for j in members}
        done.update({key: list(runs) for key, _, runs in stored})
        for a, b in {pair: None for key, _ in joining for pair in self.pairing.pairs_of(key)}:
            p = self.pairing.progress[(a, b)]
            if a in done and b in done and not (self.pairing.supplies(a, p, done[a])
                                                and self.pairing.supplies(b, p, done[b])):
                # A policy that failed in an earlier run is run again after its
                # scores were released: the pair keeps the range folded before.
                self.pairing.cut((a, b))
        self._release(group, self.pairing.release(group) if members else [])

    def _pair_progress(self, group: Hashable) -> dict[tuple[Hashable, Hashable], int]:
        """Per pair of the group's jobs, the end of what was folded before (a store's)."""
        return {}

    def _stored_members(self, group: Hashable) -> list[tuple[Hashable, int | None, Any]]:
        """Policies of the group that hold replications but run none (key, per order, the
        runs ``[a, b)`` they hold): their waiting scores pair with a policy the group gained."""
        return []

    def _waiting(self, group: Hashable) -> list[tuple[Hashable, int, float, np.ndarray]]:
        """The scores a store kept waiting for their pairs: ``(key, start, shift, scores)``."""
        return []

    def _release(self, group: Hashable,  # noqa: B027 (memory keeps nothing to delete)
                 released: list[tuple[Hashable, int]]) -> None:
        """Forget the waiting scores no pair needs any more (a store deletes them)."""

    # -- what a destination does --------------------------------------------
    @abstractmethod
    def _reserve_rows(self, jobs: Sequence[Job], replications: int) -> None: ...

    @abstractmethod
    def _put_rows(self, job: Job, chunk: ChunkResult) -> None: ...

    @abstractmethod
    def _put_summary(self, job: Job, chunk: ScoredChunk, folds: list[Fold],
                     waiting: np.ndarray | None, released: list[tuple[Hashable, int]]
                     ) -> None: ...

    @abstractmethod
    def _totals(self, job: Job, stop: int) -> tuple[np.ndarray, np.ndarray]: ...

    @abstractmethod
    def _orders(self, key: Hashable) -> dict[int, OrderInfo]: ...

    @abstractmethod
    def _accumulated(self, key: Hashable, stop: int) -> JobSummary: ...

    @abstractmethod
    def _stopped(self, jobs: Sequence[Job], replications: int, target_met: bool) -> None: ...

    @abstractmethod
    def _failed(self, job: Job, start: int, stop: int, error: BaseException) -> None: ...


def _dtype(column: str) -> type:
    if column in ("peak_aoi", "attempted", "successful", "delivered"):
        return np.int32
    return np.float64 if column == "log_weight" else np.int64


class MemorySink(Sink):
    """Keeps each job's rows or accumulators in memory (``simulate``'s sink).

    With rows, each job's columns are allocated for its checkpoint
    (:meth:`reserve`) and each chunk is written into them at its indices:
    no chunk list and no copy when the run ends (a sequential run's
    columns grow once per checkpoint). A failed chunk is raised.
    """

    def __init__(self, keep: str, policies: Sequence[Hashable] = (),
                 task_baselines: Mapping[Any, Sequence[float] | None] | None = None
                 ) -> None:
        super().__init__(keep, policies, task_baselines)
        self.columns: dict[Hashable, dict[str, np.ndarray]] = {}
        self.capacity: dict[Hashable, int] = {}
        self.traces: dict[Hashable, dict[int, Any]] = {}
        self.engine: dict[Hashable, str] = {}
        self.stopped: dict[Hashable, tuple[int, bool]] = {}
        self.orders: dict[Hashable, dict[int, OrderInfo]] = {}
        self.summaries: dict[Hashable, JobSummary] = {}
        self.pairs: dict[tuple[Hashable, Hashable], Quantity] = {}

    # -- rows -----------------------------------------------------------------
    def _allocate(self, key: Hashable, n: int, like: ChunkResult) -> dict[str, np.ndarray]:
        """Columns of ``n`` rows for a job (the shapes of ``like``), keeping what they hold.

        A column grows in place where it can (``realloc``: no second copy
        alive while it grows). The counters are int32 and the peaks int32
        while they fit: the dtypes of the replications table, which then
        takes the columns as they are.
        """
        cols = self.columns.get(key)
        if cols is None:
            cols = {c: np.zeros((n, *getattr(like, c).shape[1:]), dtype=_dtype(c))
                    for c in COLUMNS}
            self.columns[key] = cols
            return cols
        for c in COLUMNS:
            shape = (n, *cols[c].shape[1:])
            try:
                cols[c].resize(shape, refcheck=True)
            except ValueError:  # a view of it is alive: copy
                grown = np.zeros(shape, dtype=cols[c].dtype)
                grown[:len(cols[c])] = cols[c]
                cols[c] = grown
        return cols

    def _reserve_rows(self, jobs: Sequence[Job], replications: int) -> None:
        for j in jobs:
            self.capacity[j.key] = max(replications, self.capacity.get(j.key, 0))

    def _keep_orders(self, key: Hashable, chunk: ChunkResult | ScoredChunk) -> None:
        self.engine[key] = chunk.engine
        if chunk.orders is not None:
            self.orders.setdefault(key, {}).update((o.order, o) for o in chunk.orders)

    def _put_rows(self, job: Job, chunk: ChunkResult) -> None:
        a, b = int(chunk.replication[0]), int(chunk.replication[-1]) + 1
        cols = self.columns.get(job.key)
        if cols is None or len(cols["replication"]) < b:
            cols = self._allocate(job.key, max(b, self.capacity.get(job.key, 0)), chunk)
        if cols["peak_aoi"].dtype != np.int64 and chunk.peak_aoi.size \
                and int(chunk.peak_aoi.max()) >= 2**31:
            cols["peak_aoi"] = cols["peak_aoi"].astype(np.int64)
        for c in COLUMNS:
            cols[c][a:b] = getattr(chunk, c)
        self._keep_orders(job.key, chunk)
        if chunk.traces is not None:
            self.traces.setdefault(job.key, {}).update(zip(range(a, b), chunk.traces,
                                                           strict=True))

    def _put_summary(self, job: Job, chunk: ScoredChunk, folds: list[Fold],
                     waiting: np.ndarray | None, released: list[tuple[Hashable, int]]
                     ) -> None:
        self._keep_orders(job.key, chunk)
        have = self.summaries.get(job.key)
        summary = chunk.summary
        self.summaries[job.key] = summary if have is None else have.merge(summary)
        for a, b, _, _, q in folds:
            have_q = self.pairs.get((a, b))
            self.pairs[(a, b)] = q if have_q is None else have_q.merge(q)

    def _totals(self, job: Job, stop: int) -> tuple[np.ndarray, np.ndarray]:
        cols = self.columns.get(job.key)
        if cols is None:
            return np.zeros(0, dtype=np.int64), np.zeros(0)
        return cols["total_aoi"][:stop], cols["log_weight"][:stop]

    def _orders(self, key: Hashable) -> dict[int, OrderInfo]:
        return self.orders.get(key, {})

    def _accumulated(self, key: Hashable, stop: int) -> JobSummary:
        return self.summaries.get(key, JobSummary())

    def _stopped(self, jobs: Sequence[Job], replications: int, target_met: bool) -> None:
        for j in jobs:
            self.stopped[j.key] = (replications, target_met)

    def _failed(self, job: Job, start: int, stop: int, error: BaseException) -> None:
        raise error

    # -- after the run ------------------------------------------------------
    def result(self, key: Hashable) -> ChunkResult:
        """A job's records, replications ``0..n-1`` of its stopping point (views, no copy)."""
        n = self.stopped[key][0]
        cols = self.columns.pop(key)
        traces = self.traces.pop(key, None)
        orders = self.orders.get(key)
        return ChunkResult(**{c: cols[c][:n] for c in COLUMNS if c != "replication"},
                           replication=cols["replication"][:n], engine=self.engine.get(key, ""),
                           traces=None if traces is None else tuple(traces[r] for r in range(n)),
                           orders=None if orders is None else tuple(
                               orders[k] for k in sorted(orders)))

    def policy_samples(self, key: Hashable, estimator: SampleEstimator,
                       task_baselines: tuple[float, ...] | None, per_order: int | None,
                       records: ChunkResult | None = None) -> PolicySamples:
        """A job's samples for the tables: its rows (``records``) or its accumulators."""
        orders = self.orders.get(key)
        if records is not None:
            return Rows(estimator, task_baselines, per_order, orders, records.total_aoi,
                        records.log_weight, records.task_aoi)
        pairs = {_policy(b): q for (a, b), q in self.pairs.items() if a == key}
        return Accumulated(estimator, task_baselines, per_order, orders,
                           self.summaries.get(key, JobSummary()), pairs)


class StoreSink(Sink):
    """Commits chunks to a campaign store (module docstring): one transaction per chunk, or
    per :meth:`batch` of chunks that completed together (summaries).

    Records the stopping point and the failures of each (point, policy)
    in its ``plans`` row. With accumulators, a killed run loses the chunks
    in flight only: the next one reads the accumulators' ranges as the done
    replications, each pair's folded range and the waiting scores.
    """

    def __init__(self, store: CampaignStore, keep: str, policies: Sequence[str] = (),
                 task_baselines: Mapping[Any, Sequence[float] | None] | None = None,
                 members: Mapping[int, Sequence[tuple[str, int | None, Any]]] | None = None
                 ) -> None:
        super().__init__(keep, policies, task_baselines)
        self.store = store
        self.members = dict(members or {})

    def batch(self) -> AbstractContextManager[None]:
        """One transaction (one commit) for the chunks and verdicts kept inside, when the
        store keeps summaries (a chunk's accumulators are a few kB); a chunk of rows stays
        one transaction of its own, so that the ``-wal`` file holds one chunk's rows."""
        return self.store.batch() if self.keep == "summary" else nullcontext()

    def _stored_members(self, group: Hashable) -> list[tuple[Hashable, int | None, Any]]:
        return [((group, pol), per, runs) for pol, per, runs in
                self.members.get(_point(group), ())]

    def _pair_progress(self, group: Hashable) -> dict[tuple[Hashable, Hashable], int]:
        return {((group, a), (group, b)): n
                for (a, b), n in self.store.accumulators.pair_progress(_point(group)).items()}

    def _waiting(self, group: Hashable) -> list[tuple[Hashable, int, float, np.ndarray]]:
        return [((group, pol), a, shift, y)
                for pol, a, shift, y in self.store.accumulators.pending(_point(group))]

    def _release(self, group: Hashable, released: list[tuple[Hashable, int]]) -> None:
        self.store.accumulators.release(_point(group), [(_policy(k), a) for k, a in released])

    def _reserve_rows(self, jobs: Sequence[Job], replications: int) -> None:
        """Nothing to prepare: rows are inserted as chunks arrive."""

    def _put_rows(self, job: Job, chunk: ChunkResult) -> None:
        self.store.rows.add_chunk(_point(job), _policy(job.key), chunk)

    def _put_summary(self, job: Job, chunk: ScoredChunk, folds: list[Fold],
                     waiting: np.ndarray | None, released: list[tuple[Hashable, int]]
                     ) -> None:
        summary = chunk.summary
        self.store.accumulators.add_summary(
            _point(job), _policy(job.key), chunk.start, chunk.stop, chunk.engine, summary,
            chunk.orders or (), [(_policy(a), _policy(b), s0, s1, q) for a, b, s0, s1, q in folds],
            None if waiting is None else (waiting, summary.total.shift),
            [(_policy(k), a) for k, a in released])

    def _totals(self, job: Job, stop: int) -> tuple[np.ndarray, np.ndarray]:
        return self.store.rows.samples(_point(job), _policy(job.key), stop=stop)

    def _orders(self, key: Hashable) -> dict[int, OrderInfo]:
        return self.store.orders(*key)  # type: ignore[misc]

    def _accumulated(self, key: Hashable, stop: int) -> JobSummary:
        return self.store.accumulators.summary(*key, stop=stop)  # type: ignore[misc]

    def _stopped(self, jobs: Sequence[Job], replications: int, target_met: bool) -> None:
        by_point = _by_group(jobs)
        with self.store.batch():
            if self.keep == "summary":
                for point in sorted(by_point, key=_point):
                    self.store.accumulators.compact(
                        _point(point), [_policy(j.key) for j in by_point[point]], replications)
            for j in jobs:
                self.store.set_plan(_point(j), _policy(j.key), "done",
                                    replications=replications, target_met=target_met)

    def _failed(self, job: Job, start: int, stop: int, error: BaseException) -> None:
        self.store.set_plan(_point(job), _policy(job.key), "failed",
                            error=f"simulation of replications {start}..{stop - 1} failed: "
                                  f"{error_text(error)}")

"""The in-memory sinks of :func:`aoi_des.experiments.montecarlo.simulate`'s replications.

The replication driver (:mod:`aoi_des.experiments.replications`) hands
every chunk to a sink; a campaign's is the SQLite store, ``simulate``'s is
:class:`MemorySink`, which keeps each policy's records in numpy columns, or
in summary mode :class:`SummarySink`, which keeps only the accumulators of
:mod:`aoi_des.experiments.summary` (memory independent of the replication
count).
"""

from __future__ import annotations

from collections.abc import Hashable, Mapping, Sequence
from typing import Any

import numpy as np

from aoi_des.engines.chunk import ChunkResult
from aoi_des.engines.records import OrderInfo
from aoi_des.experiments.estimators import Draws, pool_draws
from aoi_des.experiments.replications import Job
from aoi_des.experiments.summary import JobSummary, Quantity, job_summary, scores

__all__ = ["COLUMNS", "MemorySink", "SummarySink"]


COLUMNS = ("replication", "total_aoi", "task_aoi", "peak_aoi", "attempted", "successful",
            "delivered", "log_weight")


def _dtype(column: str) -> type:
    if column in ("peak_aoi", "attempted", "successful", "delivered"):
        return np.int32
    return np.float64 if column == "log_weight" else np.int64


class MemorySink:
    """Keeps every policy's records in memory (the driver's sink for ``simulate``).

    Each job's columns are allocated for its checkpoint (:meth:`reserve`)
    and each chunk is written into them at its indices: no chunk list and
    no copy when the run ends (a sequential run's columns grow once per
    checkpoint).
    """

    def __init__(self) -> None:
        self.columns: dict[Any, dict[str, np.ndarray]] = {}
        self.capacity: dict[Any, int] = {}
        self.traces: dict[Any, dict[int, Any]] = {}
        self.engine: dict[Any, str] = {}
        self.stopped: dict[Any, tuple[int, bool]] = {}
        self.orders: dict[Any, dict[int, OrderInfo]] = {}

    def _allocate(self, key: Any, n: int, like: ChunkResult) -> dict[str, np.ndarray]:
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

    def reserve(self, jobs: Sequence[Job], replications: int) -> None:
        for j in jobs:
            self.capacity[j.key] = max(replications, self.capacity.get(j.key, 0))

    def add(self, job: Job, chunk: ChunkResult) -> None:
        a, b = int(chunk.replication[0]), int(chunk.replication[-1]) + 1
        cols = self.columns.get(job.key)
        if cols is None or len(cols["replication"]) < b:
            cols = self._allocate(job.key, max(b, self.capacity.get(job.key, 0)), chunk)
        if cols["peak_aoi"].dtype != np.int64 and chunk.peak_aoi.size \
                and int(chunk.peak_aoi.max()) >= 2**31:
            cols["peak_aoi"] = cols["peak_aoi"].astype(np.int64)
        for c in COLUMNS:
            cols[c][a:b] = getattr(chunk, c)
        self.engine[job.key] = chunk.engine
        if chunk.orders is not None:
            self.orders.setdefault(job.key, {}).update((o.order, o) for o in chunk.orders)
        if chunk.traces is not None:
            self.traces.setdefault(job.key, {}).update(zip(range(a, b), chunk.traces,
                                                           strict=True))

    def samples(self, job: Job, stop: int) -> Draws:
        cols = self.columns.get(job.key)
        if cols is None:
            return Draws(np.zeros(0, dtype=np.int64), np.zeros(0))
        return pool_draws(cols["total_aoi"][:stop], cols["log_weight"][:stop], job.per_order,
                          self.orders.get(job.key))

    def finish(self, jobs: Sequence[Job], replications: int, target_met: bool) -> None:
        for j in jobs:
            self.stopped[j.key] = (replications, target_met)

    def fail(self, job: Job, start: int, stop: int, error: BaseException) -> None:
        raise error

    def result(self, key: Any) -> ChunkResult:
        """A job's records, replications ``0..n-1`` of its stopping point (views, no copy)."""
        n = self.stopped[key][0]
        cols = self.columns.pop(key)
        traces = self.traces.pop(key, None)
        orders = self.orders.pop(key, None)
        return ChunkResult(**{c: cols[c][:n] for c in COLUMNS if c != "replication"},
                           replication=cols["replication"][:n], engine=self.engine.get(key, ""),
                           traces=None if traces is None else tuple(traces[r] for r in range(n)),
                           orders=None if orders is None else tuple(
                               orders[k] for k in sorted(orders)))


class SummarySink:
    """Keeps every job's accumulators only (the sink of ``simulate`` in summary mode).

    Per job a :class:`~aoi_des.experiments.summary.JobSummary` of its total
    and tasks; per pair of jobs of one group (in the group's job order) the
    accumulators of their paired difference. A pair needs both jobs' scores
    at the same indices, so a job's scores wait here until every job of its
    group has reached them; the driver dispatches a round's chunks in index
    order, which keeps that wait to the chunks in flight.

    Parameters
    ----------
    task_baselines : mapping, optional
        Per job key, its plan's per-task all-success totals [slots] (the
        :class:`~aoi_des.experiments.estimators.Sampling`'s); a pool's come
        with its orders.
    """

    def __init__(self, task_baselines: Mapping[Hashable, Sequence[float] | None] | None = None
                 ) -> None:
        self.task_baselines = dict(task_baselines or {})
        self.summaries: dict[Hashable, JobSummary] = {}
        self.pairs: dict[tuple[Hashable, Hashable], Quantity] = {}
        self.engine: dict[Hashable, str] = {}
        self.stopped: dict[Hashable, tuple[int, bool]] = {}
        self.orders: dict[Hashable, dict[int, OrderInfo]] = {}
        self.members: dict[Hashable, list[Job]] = {}
        self._group_of: dict[Hashable, Hashable] = {}
        self._waiting: dict[Hashable, dict[int, tuple[int, np.ndarray]]] = {}
        self._paired_to: dict[Hashable, int] = {}

    def reserve(self, jobs: Sequence[Job], replications: int) -> None:
        for j in jobs:
            if j.key not in self._group_of:
                self._group_of[j.key] = j.group
                self.members.setdefault(j.group, []).append(j)

    def add(self, job: Job, chunk: ChunkResult) -> None:
        if chunk.orders is not None:
            self.orders.setdefault(job.key, {}).update((o.order, o) for o in chunk.orders)
        summary, y = job_summary(chunk, job.estimator, self.task_baselines.get(job.key),
                                 job.per_order, self.orders.get(job.key))
        have = self.summaries.get(job.key)
        self.summaries[job.key] = summary if have is None else have.merge(summary)
        self.engine[job.key] = chunk.engine
        members = self.members.get(job.group, [job])
        if len(members) > 1 and len(chunk):
            a = int(chunk.replication[0])
            self._waiting.setdefault(job.key, {})[a] = (a + len(chunk), y)
            self._pair(job.group, members)

    def _covered(self, key: Hashable, start: int) -> int:
        """End of the waiting scores of ``key`` contiguous from ``start``."""
        waiting, end = self._waiting.get(key, {}), start
        while end in waiting:
            end = waiting[end][0]
        return end

    def _take(self, key: Hashable, start: int, stop: int) -> np.ndarray:
        """The waiting scores of ``key`` for ``start..stop-1``, released."""
        waiting, parts, at = self._waiting[key], [], start
        while at < stop:
            end, y = waiting.pop(at)
            parts.append(y[:stop - at])
            if end > stop:
                waiting[stop] = (end, y[stop - at:])
            at = end
        return parts[0] if len(parts) == 1 else np.concatenate(parts)

    def _pair(self, group: Hashable, members: list[Job]) -> None:
        """Fold the paired differences over the indices every member has reached."""
        start = self._paired_to.get(group, 0)
        stop = min(self._covered(j.key, start) for j in members)
        if stop <= start:
            return
        ys = [self._take(j.key, start, stop) for j in members]
        index = np.arange(start, stop, dtype=np.int64)
        for i, a in enumerate(members):
            for b, yb in zip(members[i + 1:], ys[i + 1:], strict=True):
                ya = ys[i]
                per = a.per_order if a.per_order is not None else b.per_order
                d = ya - yb if ya.dtype.kind in "iu" and yb.dtype.kind in "iu" \
                    else ya.astype(float) - yb.astype(float)
                shift = self.summaries[a.key].total.shift - self.summaries[b.key].total.shift
                q = scores(d, None if per is None else index // per, shift)
                have = self.pairs.get((a.key, b.key))
                self.pairs[(a.key, b.key)] = q if have is None else have.merge(q)
        self._paired_to[group] = stop

    def samples(self, job: Job, stop: int) -> Quantity:
        summary = self.summaries.get(job.key, JobSummary())
        if summary.n != stop:
            raise RuntimeError(f"the accumulators of {job.key!r} hold {summary.n} "
                               f"replications, not the {stop} of the checkpoint")
        return summary.total

    def finish(self, jobs: Sequence[Job], replications: int, target_met: bool) -> None:
        for j in jobs:
            self.stopped[j.key] = (replications, target_met)

    def fail(self, job: Job, start: int, stop: int, error: BaseException) -> None:
        raise error

    def pairs_of(self, key: Hashable) -> dict[Hashable, Quantity]:
        """The paired differences ``key - other`` accumulated, by the other job's key."""
        return {b: q for (a, b), q in self.pairs.items() if a == key}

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
from aoi_des.experiments.replications import Done, Job
from aoi_des.experiments.summary import JobSummary, Quantity, job_summary, paired_scores

__all__ = ["COLUMNS", "MemorySink", "Pairing", "SummarySink"]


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


class Pairing:
    """The paired differences of the jobs of groups, folded as their scores arrive.

    A pair (``a - b``, ``a`` before ``b`` in the order the jobs joined) needs
    both jobs' scores at the same replication indices, which arrive in
    separate chunks of different ranges. Each pair has its *progress* ``p``
    (indices ``0..p-1`` folded); a job's scores wait here, as the chunks
    they came in, until every live pair of the job has passed them. A job
    that leaves (it failed) is left out of the pairing from then on: its
    pairs keep what was folded before. The driver dispatches a round's
    chunks in index order, which keeps the wait to the chunks in flight.
    """

    def __init__(self) -> None:
        self.members: dict[Hashable, list[Hashable]] = {}
        self.per_order: dict[Hashable, int | None] = {}
        self.progress: dict[tuple[Hashable, Hashable], int] = {}
        # The live pairs of each job, in the order they were made (a campaign
        # has thousands of jobs: a scan of every live pair per chunk would
        # grow with their square).
        self._live_of: dict[Hashable, dict[tuple[Hashable, Hashable], None]] = {}
        #: Per job: the chunks of scores waiting, ``start -> (stop, scores, shift)``.
        self.waiting: dict[Hashable, dict[int, tuple[int, np.ndarray, float]]] = {}

    def join(self, group: Hashable, key: Hashable, per_order: int | None,
             progress: Mapping[tuple[Hashable, Hashable], int] | None = None) -> None:
        """A job of ``group`` (after the members already there); ``progress``: of its
        pairs when a store has folded some before."""
        if key in self.per_order:
            return
        self.per_order[key] = per_order
        for other in self.members.setdefault(group, []):
            pair = (other, key)
            self.progress[pair] = int((progress or {}).get(pair, 0))
            self._live_of.setdefault(other, {})[pair] = None
            self._live_of.setdefault(key, {})[pair] = None
        self.members[group].append(key)
        self.waiting.setdefault(key, {})

    def pairs_of(self, key: Hashable) -> list[tuple[Hashable, Hashable]]:
        """The live pairs ``key`` is in (in the order they were made)."""
        return list(self._live_of.get(key, ()))

    def _drop(self, pair: tuple[Hashable, Hashable]) -> None:
        for k in pair:
            self._live_of.get(k, {}).pop(pair, None)

    def wait(self, key: Hashable, start: int, y: np.ndarray, shift: float) -> None:
        """Keep scores of ``key`` from ``start`` (restored from a store, say)."""
        # A chunk's totals are a view of its whole record buffer (about 14 values per
        # replication): keep a copy of the scores only, not the buffer.
        y = y.copy() if y.base is not None else y
        self.waiting[key][start] = (start + len(y), y, shift)

    def _covered(self, key: Hashable, at: int) -> int:
        """End of the waiting scores of ``key`` contiguous from ``at``."""
        waiting, end = self.waiting.get(key, {}), at
        while True:
            nxt = next((b for a, (b, _, _) in waiting.items() if a <= end < b), None)
            if nxt is None:
                return end
            end = nxt

    def _slice(self, key: Hashable, start: int, stop: int) -> tuple[np.ndarray, float]:
        parts, at, shift = [], start, 0.0
        waiting = self.waiting[key]
        while at < stop:
            a, (b, y, shift) = next((a, v) for a, v in waiting.items() if a <= at < v[0])
            parts.append(y[at - a:min(b, stop) - a])
            at = min(b, stop)
        return (parts[0] if len(parts) == 1 else np.concatenate(parts)), shift

    def supplies(self, key: Hashable, at: int, done: Done) -> bool:
        """Whether ``key`` can still give its scores from ``at`` on: each index done
        (by an earlier run) is waiting here."""
        for a, b in done.runs:
            if b <= at:
                continue
            s = max(a, at)
            if self._covered(key, s) < b:
                return False
        return True

    def cut(self, pair: tuple[Hashable, Hashable]) -> None:
        """Fold nothing more into ``pair`` (its scores cannot be completed)."""
        self._drop(pair)

    def add(self, group: Hashable, key: Hashable, start: int, y: np.ndarray, shift: float
            ) -> tuple[list[tuple[Hashable, Hashable, int, int, Quantity]], list[Hashable],
                       list[tuple[Hashable, int]]]:
        """A chunk of scores of ``key`` from ``start``.

        Returns the pairs folded (``a``, ``b``, ``start``, ``stop``, the
        :class:`~aoi_des.experiments.summary.Quantity` of ``a - b`` over
        those indices), whether the chunk waits (``[key]`` or ``[]``) and the
        chunks released (``(job, start)``).
        """
        if not self.pairs_of(key):
            return [], [], []
        self.wait(key, start, y, shift)
        folds = []
        for a, b in sorted(self.pairs_of(key), key=self._rank(group)):
            p = self.progress[(a, b)]
            stop = min(self._covered(a, p), self._covered(b, p))
            if stop <= p:
                continue
            ya, sa = self._slice(a, p, stop)
            yb, sb = self._slice(b, p, stop)
            per = self.per_order[a] if self.per_order[a] is not None else self.per_order[b]
            folds.append((a, b, p, stop, paired_scores(ya, yb, sa - sb, p, per)))
            self.progress[(a, b)] = stop
        released = self._release(self.members.get(group, []))
        kept = [key] if start in self.waiting[key] else []
        return folds, kept, [r for r in released if r != (key, start)]

    def _rank(self, group: Hashable) -> Any:
        order = {k: i for i, k in enumerate(self.members.get(group, []))}
        return lambda p: (order.get(p[0], 0), order.get(p[1], 0))

    def _release(self, keys: Sequence[Hashable]) -> list[tuple[Hashable, int]]:
        out = []
        for k in keys:
            pairs = self.pairs_of(k)
            low = min((self.progress[p] for p in pairs), default=None)
            waiting = self.waiting.get(k, {})
            for a in [a for a, (b, _, _) in waiting.items() if low is None or b <= low]:
                del waiting[a]
                out.append((k, a))
        return out

    def leave(self, group: Hashable, key: Hashable) -> list[tuple[Hashable, int]]:
        """``key`` failed: its pairs stop where they are; the chunks released."""
        for p in self.pairs_of(key):
            self._drop(p)
        return self.release(group)

    def release(self, group: Hashable) -> list[tuple[Hashable, int]]:
        """Release the waiting chunks of ``group`` that no live pair needs; ``(job, start)``."""
        return self._release(self.members.get(group, []))


class SummarySink:
    """Keeps every job's accumulators only (the sink of ``simulate`` in summary mode).

    Per job a :class:`~aoi_des.experiments.summary.JobSummary` of its total
    and tasks; per pair of jobs of one group (in the group's job order) the
    accumulators of their paired difference, folded by :class:`Pairing`.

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
        self.pairing = Pairing()

    def reserve(self, jobs: Sequence[Job], replications: int) -> None:
        for j in jobs:
            self.pairing.join(j.group, j.key, j.per_order)

    def add(self, job: Job, chunk: ChunkResult) -> None:
        if chunk.orders is not None:
            self.orders.setdefault(job.key, {}).update((o.order, o) for o in chunk.orders)
        summary, y = job_summary(chunk, job.estimator, self.task_baselines.get(job.key),
                                 job.per_order, self.orders.get(job.key))
        have = self.summaries.get(job.key)
        self.summaries[job.key] = summary if have is None else have.merge(summary)
        self.engine[job.key] = chunk.engine
        if len(chunk):
            folds, _, _ = self.pairing.add(job.group, job.key, int(chunk.replication[0]), y,
                                           summary.total.shift)
            for a, b, _, _, q in folds:
                have_q = self.pairs.get((a, b))
                self.pairs[(a, b)] = q if have_q is None else have_q.merge(q)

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

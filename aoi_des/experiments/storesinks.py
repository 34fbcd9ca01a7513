"""The campaign store as the replication driver's sink: rows or accumulators.

:class:`StoreSink` (``keep = "rows"``) commits every chunk's rows;
:class:`SummaryStoreSink` (``keep = "summary"``) its accumulators and the
paired differences it completes. Both commit one transaction per chunk and
record the stopping points and failures per (point, policy) in the store.
"""

from __future__ import annotations

from collections.abc import Hashable, Mapping, Sequence

from aoi_des.engines.chunk import ChunkResult
from aoi_des.experiments.estimators import Draws, pool_draws
from aoi_des.experiments.replications import Job, error_text
from aoi_des.experiments.sink import Pairing
from aoi_des.experiments.store import CampaignStore
from aoi_des.experiments.summary import Quantity, job_summary

__all__ = ["StoreSink", "SummaryStoreSink"]


def _pair(job: Job) -> tuple[int, str]:
    """The (point, policy) of a campaign's job."""
    key: tuple[int, str] = job.key  # type: ignore[assignment]
    return int(key[0]), str(key[1])


def _by_point(jobs: Sequence[Job]) -> dict[int, list[Job]]:
    """The jobs of each point, in their order (one pass: a campaign has thousands)."""
    out: dict[int, list[Job]] = {}
    for j in jobs:
        out.setdefault(_pair(j)[0], []).append(j)
    return out


class StoreSink:
    """Commits every chunk; records stopping points and failures per (point, policy)."""

    def __init__(self, store: CampaignStore) -> None:
        self.store = store

    def reserve(self, jobs: Sequence[Job], replications: int) -> None:
        """Nothing to prepare: rows are inserted as chunks arrive."""

    def add(self, job: Job, chunk: ChunkResult) -> None:
        self.store.add_chunk(*_pair(job), chunk)

    def samples(self, job: Job, stop: int) -> Draws | Quantity:
        total, lw = self.store.samples(*_pair(job), stop=stop)
        per = job.per_order
        return pool_draws(total, lw, per, self.store.orders(*_pair(job)) if per else None)

    def finish(self, jobs: Sequence[Job], replications: int, target_met: bool) -> None:
        for j in jobs:
            self.store.set_plan(*_pair(j), "done", replications=replications,
                                target_met=target_met)

    def fail(self, job: Job, start: int, stop: int, error: BaseException) -> None:
        self.store.set_plan(*_pair(job), "failed",
                            error=f"simulation of replications {start}..{stop - 1} failed: "
                                  f"{error_text(error)}")


class SummaryStoreSink(StoreSink):
    """Summary mode: commits every chunk's accumulators, and the pairs it completes.

    One transaction per chunk holds its accumulators (keyed by its
    replication range), the paired differences its arrival folds (with
    :class:`~aoi_des.experiments.sink.Pairing`: per pair of policies of a
    point, over the indices both have reached) and its scores while another
    policy of the point has not reached them. A killed run loses the chunks
    in flight only; the next one reads the accumulators' ranges as the done
    replications, each pair's folded range, and the waiting scores, so no
    chunk and no pair is counted twice. A pair that cannot be completed (a
    policy that failed in an earlier run is run again after its scores were
    released) keeps the range folded before.
    """

    def __init__(self, store: CampaignStore, policies: Sequence[str],
                 task_baselines: Mapping[Hashable, Sequence[float] | None]) -> None:
        super().__init__(store)
        self.rank = {p: i for i, p in enumerate(policies)}
        self.task_baselines = dict(task_baselines)
        self.pairing = Pairing()
        self.points: set[int] = set()

    def reserve(self, jobs: Sequence[Job], replications: int) -> None:
        by_point = _by_point(jobs)
        for point in sorted(set(by_point) - self.points):
            self._restore(point, by_point[point])

    def _restore(self, point: int, jobs: Sequence[Job]) -> None:
        """Join a point's jobs to the pairing, with what the store has folded and kept."""
        self.points.add(point)
        progress: dict[tuple[Hashable, Hashable], int] = {
            ((point, a), (point, b)): n for (a, b), n in self.store.pair_progress(point).items()}
        members = sorted(jobs, key=lambda j: self.rank.get(_pair(j)[1], len(self.rank)))
        for j in members:
            self.pairing.join(j.group, j.key, j.per_order, progress)
        for policy, start, shift, y in self.store.pending(point):
            if (point, policy) in self.pairing.waiting:
                self.pairing.wait((point, policy), start, y, shift)
        done = {j.key: j.done for j in members}
        for a, b in {pair: None for j in members for pair in self.pairing.pairs_of(j.key)}:
            p = self.pairing.progress[(a, b)]
            if a in done and b in done and not (self.pairing.supplies(a, p, done[a])
                                                and self.pairing.supplies(b, p, done[b])):
                self.pairing.cut((a, b))
        released = self.pairing.release(members[0].group) if members else []
        self.store.release(point, [(_policy(k), a) for k, a in released])

    def add(self, job: Job, chunk: ChunkResult) -> None:
        point, policy = _pair(job)
        summary, y = job_summary(chunk, job.estimator, self.task_baselines.get(job.key),
                                 job.per_order)
        start, stop = int(chunk.replication[0]), int(chunk.replication[-1]) + 1
        folds, kept, released = self.pairing.add(job.group, job.key, start, y,
                                                 summary.total.shift)
        pairs: list[tuple[str, str, int, int, Quantity]] = [
            (_policy(a), _policy(b), s0, s1, q) for a, b, s0, s1, q in folds]
        self.store.add_summary(point, policy, start, stop, chunk.engine, summary,
                               chunk.orders or (), pairs,
                               (y, summary.total.shift) if kept else None,
                               [(_policy(k), a) for k, a in released])

    def samples(self, job: Job, stop: int) -> Quantity:
        summary = self.store.summary(*_pair(job), stop=stop)
        if summary.n != stop:
            raise RuntimeError(f"the accumulators of {job.key!r} hold {summary.n} "
                               f"replications, not the {stop} of the checkpoint")
        return summary.total

    def finish(self, jobs: Sequence[Job], replications: int, target_met: bool) -> None:
        by_point = _by_point(jobs)
        with self.store.batch():
            for point in sorted(by_point):
                self.store.compact(point, [_pair(j)[1] for j in by_point[point]], replications)
        super().finish(jobs, replications, target_met)

    def fail(self, job: Job, start: int, stop: int, error: BaseException) -> None:
        released = self.pairing.leave(job.group, job.key)
        self.store.release(_pair(job)[0], [(_policy(k), a) for k, a in released])
        super().fail(job, start, stop, error)


def _policy(key: Hashable) -> str:
    return str(key[1])  # type: ignore[index]

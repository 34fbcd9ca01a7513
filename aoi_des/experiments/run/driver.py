"""The replication driver: the one path from works to per-replication records.

``simulate`` (one parameter point), campaigns (many points, resumable) and
the benchmark all run replications through :func:`run_replications`. It
takes *jobs* -- one per (point, policy), each with its work
(:mod:`aoi_des.engines.work`) and the indices already done -- grouped by
point, and

1. replays the stopping rule (:class:`~aoi_des.experiments.stats.stopping.ReplicationRule`)
   on each group's stored prefix, so a resumed run continues where it stopped;
2. runs, in rounds, the missing replications below each group's next
   checkpoint as chunks on a :class:`~aoi_des.experiments.backends.Backend`,
   handing every chunk to a *sink* as it completes (memory for ``simulate``,
   the SQLite store for a campaign);
3. judges the rule at the checkpoint once a group's prefix is complete: the
   group stops, or gets its next checkpoint. On loky the chunks run as a
   stream: a group judged while others still run gets its next
   checkpoint's chunks at once, so no worker waits for the round's last
   chunk.

Chunk sizing (one rule)
-----------------------
A job without a time estimate first runs a pilot chunk
(:data:`~aoi_des.engines.work.PILOT` replications for its engine, at most
its checkpoint, a pool's as many whole orders, the rest of one at least; the
results are kept) and
is timed: in-process, or on the workers when more jobs than workers need
one (a campaign's points). Then every round cuts the missing work ``W`` (seconds, from
the measured CPU seconds per replication of each job) into chunks of
``clip(W / (4 workers), chunk_min_s, chunk_target_s)`` seconds -- at least
four chunks per worker when there is enough work, long enough for the
dispatch overhead to stay small; a chunk also respects its work's
:meth:`~aoi_des.engines.work.Work.chunk_limit` (a vectorized chunk holds at
most :data:`~aoi_des.engines.work.MAX_CHUNK_DRAWS` uniforms), so the
engine's working memory does not grow with the run. Work estimated below
:data:`SERIAL_BELOW_S` runs in-process: starting worker processes would
cost more. An explicit ``chunk_size`` replaces both the pilot and the rule. None of this affects
the results: replication ``r`` depends only on ``(seed, r)``.
"""

from __future__ import annotations

import bisect
import contextlib
import itertools
import math
import queue
import sys
import time
import traceback
from collections.abc import Callable, Hashable, Iterable, Mapping, Sequence
from concurrent.futures import Future
from contextlib import AbstractContextManager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

from aoi_des.engines.chunk import ChunkResult
from aoi_des.engines.importance import PolicyTilt, Tilt
from aoi_des.engines.work import PILOT, Work
from aoi_des.errors import AoiDesError
from aoi_des.experiments.run.backends import Backend
from aoi_des.experiments.stats.accumulators import Quantity
from aoi_des.experiments.stats.accumulators import estimate as accumulated_estimate
from aoi_des.experiments.stats.estimators import Draws, SampleEstimator
from aoi_des.experiments.stats.intervals import Estimate
from aoi_des.experiments.stats.stopping import ReplicationRule
from aoi_des.experiments.store.store import index_runs

__all__ = ["BATCH_CHUNKS", "GROUP_COMMIT_S", "SERIAL_BELOW_S", "Done", "DriverRecord", "Job",
           "Sink", "error_text", "point_jobs", "run_replications"]

#: Below this estimated remaining work [s] a round runs in-process.
SERIAL_BELOW_S = 0.3
#: Each round aims at this many chunks per worker.
CHUNKS_PER_WORKER = 4


class Done:
    """Replication indices done, as sorted disjoint runs ``[a, b)``.

    Memory grows with the runs (about the chunks out of order), not with
    the replication count.
    """

    def __init__(self, indices: Iterable[int] = ()) -> None:
        self.runs: list[tuple[int, int]] = index_runs(indices)

    @classmethod
    def of_runs(cls, runs: Iterable[tuple[int, int]]) -> Done:
        """The indices of the runs ``[a, b)`` (e.g. a store's :meth:`done_runs`)."""
        done = cls()
        for a, b in runs:
            done.add(a, b)
        return done

    def add(self, start: int, stop: int) -> None:
        """Mark ``start..stop-1`` done."""
        if stop <= start:
            return
        i = bisect.bisect_left(self.runs, (start, start))
        if i and self.runs[i - 1][1] >= start:
            i -= 1
        j = i
        while j < len(self.runs) and self.runs[j][0] <= stop:
            start, stop = min(start, self.runs[j][0]), max(stop, self.runs[j][1])
            j += 1
        self.runs[i:j] = [(start, stop)]

    def update(self, indices: Iterable[int]) -> None:
        """Mark indices done (a ``range`` in one step)."""
        if isinstance(indices, range) and indices.step == 1:
            self.add(indices.start, indices.stop)
            return
        for i in indices:
            self.add(i, i + 1)

    def __contains__(self, i: object) -> bool:
        if not isinstance(i, int):
            return False
        k = bisect.bisect_right(self.runs, (i, math.inf)) - 1
        return k >= 0 and self.runs[k][0] <= i < self.runs[k][1]

    def __len__(self) -> int:
        return sum(b - a for a, b in self.runs)

    def prefix(self) -> int:
        """Length of the contiguous prefix ``0..k-1``."""
        return self.runs[0][1] if self.runs and self.runs[0][0] == 0 else 0

    def missing(self, target: int) -> list[tuple[int, int]]:
        """The runs of ``0..target-1`` not done."""
        out, at = [], 0
        for a, b in self.runs:
            if a >= target:
                break
            if a > at:
                out.append((at, a))
            at = max(at, b)
        if at < target:
            out.append((at, target))
        return out


@dataclass
class Job:
    """The replications of one plan (one policy at one parameter point).

    Attributes
    ----------
    key : hashable
        Identifies the job to the sink, e.g. ``(point, policy)``.
    group : hashable
        Jobs of one group (the policies of one point) share replication
        indices and are judged together.
    work : Work
        What its chunks run (:mod:`aoi_des.engines.work`: a plan, an order
        pool or a closed-loop policy, with its engine and link model).
    done : Done or iterable of int
        Replication indices already done (stored by an earlier run).
    estimator : SampleEstimator
        Turns the job's totals into the estimate the stopping rule judges.
    tilt : Tilt or float, optional
        Importance sampling of the failed updates (with ``estimator.name ==
        "importance"``): the plan's tilt, or for a pool the target of the
        tilt of each order.
    judged : bool
        Whether the stopping rule judges the job (False: it only follows its
        group's checkpoints, as the mean-link reference of a stochastic link).
    """

    key: Hashable
    group: Hashable
    work: Work
    done: Done = field(default_factory=Done)
    estimator: SampleEstimator = field(default_factory=lambda: SampleEstimator("naive", None))
    tilt: Tilt | PolicyTilt | float | None = None
    seconds_per_replication: float | None = None
    failed: bool = False
    judged: bool = True

    def __post_init__(self) -> None:
        if not isinstance(self.done, Done):
            self.done = Done(self.done)

    @property
    def per_order(self) -> int | None:
        """Replications per order of a pool (None: independent replications)."""
        return self.work.per_order

    def estimate(self, samples: Draws | Quantity) -> Estimate:
        """The estimate of the job's mean total AoI from its draws or accumulators."""
        if isinstance(samples, Quantity):
            return accumulated_estimate(self.estimator, samples)
        return self.estimator.estimate(samples)

    def prefix(self) -> int:
        """Length of the contiguous prefix ``0..k-1`` of done indices."""
        return self.done.prefix()


def point_jobs(point: Hashable, works: Mapping[Any, Work],
               sampling: Mapping[Any, Any] | None = None,
               done: Mapping[Any, Sequence[tuple[int, int]]] | None = None,
               judged: bool = True) -> list[Job]:
    """The jobs of one parameter point: key ``(point, policy)``, group ``point``.

    ``sampling``: each policy's :class:`~aoi_des.experiments.stats.estimators.Sampling`
    (its estimator and tilt; default naive sampling); ``done``: the runs
    ``[a, b)`` of replications stored by an earlier run.
    """
    out = []
    for name, work in works.items():
        s = None if sampling is None else sampling[name]
        job = Job((point, name), point, work, Done.of_runs((done or {}).get(name, ())),
                  judged=judged)
        if s is not None:
            job.estimator, job.tilt = s.estimator, s.tilt
        out.append(job)
    return out


class Sink(Protocol):
    """Where the driver hands its records (:mod:`aoi_des.experiments.run.sinks`)."""

    def reserve(self, jobs: Sequence[Job], replications: int) -> None:
        """The group of ``jobs`` will hold replications ``0..replications-1`` (a checkpoint)."""

    def add(self, job: Job, chunk: Any) -> None:
        """Keep one chunk: its records, or what :meth:`scorer` made of them."""

    def samples(self, job: Job, stop: int) -> Draws | Quantity:
        """Total AoI [slots], log-weight (and a pool's clusters) of replications ``0..stop-1``,
        or their accumulators (:mod:`aoi_des.experiments.stats.accumulators`)."""

    def finish(self, jobs: Sequence[Job], replications: int, target_met: bool) -> None:
        """The group of ``jobs`` stopped at ``replications``."""

    def fail(self, job: Job, start: int, stop: int, error: BaseException) -> None:
        """A chunk failed: record it (the job is then dropped) or raise to stop the run."""

    def batch(self) -> AbstractContextManager[None]:
        """A context whose chunks and verdicts are kept together (a store: one transaction)."""

    def scorer(self, job: Job) -> Callable[[ChunkResult], Any] | None:
        """What to keep of a chunk of ``job``, made where it runs (None: its records)."""


class Progress(Protocol):
    """What the driver reports progress to (a tqdm bar, or nothing)."""

    def update(self, n: int) -> None: ...

    def set_total(self, total: int) -> None: ...


class ProgressBar:
    """A tqdm bar on stderr (a no-op when disabled): a :class:`Progress`."""

    def __init__(self, enabled: bool, desc: str, total: int, unit: str = "rep") -> None:
        self.bar = None
        if enabled:
            from tqdm.auto import tqdm  # a core dependency, imported when a bar is drawn

            self.bar = tqdm(total=total, desc=desc, unit=unit, dynamic_ncols=True,
                            leave=True, file=sys.stderr)

    def update(self, n: int) -> None:
        if self.bar is not None:
            self.bar.update(n)

    def set_total(self, total: int) -> None:
        if self.bar is not None and total != self.bar.total:
            self.bar.total = total
            self.bar.refresh()

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


@dataclass
class DriverRecord:
    """What a :func:`run_replications` call did."""

    replications_run: int = 0
    chunks: int = 0
    rounds: int = 0
    wall_time_s: float = 0.0


#: Least time between two updates of the progress bar's total while chunks stream in [s].
PROGRESS_TOTAL_S = 0.5

#: Most chunks the stream hands to the sink in one :meth:`Sink.batch` (a store's transaction:
#: it bounds the ``-wal`` file, which cannot be checkpointed while a transaction is open).
BATCH_CHUNKS = 16
#: Longest time such a transaction of completed chunks stays open before its commit [s].
GROUP_COMMIT_S = 0.25


def error_text(e: BaseException) -> str:
    """One line describing an error: the message of a user error, else type and location."""
    if isinstance(e, AoiDesError):
        return str(e)
    tb = traceback.extract_tb(e.__traceback__)
    where = f" (at {Path(tb[-1].filename).name}:{tb[-1].lineno})" if tb else ""
    return f"{type(e).__name__}: {e}{where}"


def _chunk_task(key: Hashable, work: Work, seed: int, start: int, stop: int, trace: bool,
                tilt: Tilt | PolicyTilt | float | None = None,
                keep: Callable[[ChunkResult], Any] | None = None
                ) -> tuple[Hashable, int, int, Any, float, BaseException | None]:
    """Worker side: one chunk of job ``key``, timed; an error is returned, not raised.

    ``keep``: what the sink keeps of the records (:meth:`Sink.scorer`), made
    here and returned instead of them (not in the time: the sizing rule
    times the simulation).

    The sink decides what a failed chunk means (a campaign records it and
    goes on with the other jobs; ``simulate`` raises it). The time is the
    thread's CPU time: the chunk's work, which the sizing rule needs, not
    the time other programs took from it (on a loaded machine a pilot's
    wall time overestimated the work up to 5x, so chunks came out small).
    """
    t0 = time.thread_time()
    try:
        res = work.run(seed, start, stop, trace, tilt)
    except Exception as e:
        return key, start, stop, None, time.thread_time() - t0, e
    elapsed = time.thread_time() - t0
    if keep is not None:
        try:
            return key, start, stop, keep(res), elapsed, None
        except Exception as e:
            return key, start, stop, None, elapsed, e
    return key, start, stop, res, elapsed, None


def _count(runs: Sequence[tuple[int, int]]) -> int:
    return sum(b - a for a, b in runs)


@dataclass
class _Group:
    jobs: list[Job]
    target: int

    def complete(self) -> bool:
        return all(not j.done.missing(self.target) for j in self.jobs)


class _Driver:
    def __init__(self, rule: ReplicationRule, seed: int, backend: Backend, sink: Sink,
                 chunk_size: int | None, trace: bool, progress: Progress | None) -> None:
        self.rule, self.seed = rule, seed
        self.backend, self.sink, self.trace = backend, sink, trace
        self.chunk_size = chunk_size
        self.progress = progress
        self.record = DriverRecord()
        self.groups: dict[Hashable, _Group] = {}
        self._total_at = -math.inf  # when the progress total was last set [monotonic s]

    # -- bookkeeping ------------------------------------------------------
    def start(self, jobs: Sequence[Job]) -> None:
        by_group: dict[Hashable, list[Job]] = {}
        for j in jobs:
            by_group.setdefault(j.group, []).append(j)
        for g, members in by_group.items():
            have = min(j.prefix() for j in members)
            done, met, n = self.rule.replay(have, self._estimates_at(members))
            if done:
                self.sink.finish(members, n, met)
            else:
                self.sink.reserve(members, n)
                self.groups[g] = _Group(members, n)

    def _estimates_at(self, jobs: Sequence[Job]) -> Callable[[int], list[Estimate]]:
        def at(c: int) -> list[Estimate]:
            return [j.estimate(self.sink.samples(j, c)) for j in jobs if j.judged]
        return at

    def _missing(self, job: Job, target: int) -> list[tuple[int, int]]:
        """The runs ``[a, b)`` of replications below ``target`` still to do."""
        return job.done.missing(target)

    def total_target(self) -> int:
        return sum(g.target * len(g.jobs) for g in self.groups.values())

    def _accept(self, job: Job, start: int, stop: int, res: ChunkResult | None, elapsed: float,
                err: BaseException | None) -> None:
        if err is not None or res is None:
            job.failed = True
            self.sink.fail(job, start, stop, err or RuntimeError("no result"))
            return
        self.sink.add(job, res)
        job.done.add(start, stop)
        n = stop - start
        self.record.replications_run += n
        self.record.chunks += 1
        spr = elapsed / max(1, n)
        old = job.seconds_per_replication
        job.seconds_per_replication = spr if old is None else 0.5 * (old + spr)
        if self.progress is not None:
            self.progress.update(n)

    # -- one round --------------------------------------------------------
    def _pilots(self, jobs: list[tuple[Job, int]]) -> None:
        """Timed pilot chunks of the jobs that have no time estimate.

        In-process, or on the workers when there are more such jobs than
        workers (a campaign's points: a pilot of the vectorized engine may be
        a point's whole checkpoint, so in-process pilots would leave the
        workers idle while the parent simulates every point in turn).
        """
        calls: list[tuple[Job, tuple[Any, ...]]] = []
        for job, target in jobs:
            missing = self._missing(job, target)
            if not missing:
                continue
            size = PILOT.get(job.work.engine, PILOT["des"])
            a, b = missing[0]
            m = job.per_order
            # A pool's pilot is whole orders (their planning included): the rest
            # of one at least, up to the engine's pilot size (a campaign of small
            # points then runs a pool's checkpoint in one chunk, as a plan's).
            b = min(b, a + size) if m is None else \
                min(b, max((a // m + 1) * m, -(-(a + size) // m) * m))
            calls.append((job, self._call(job, a, b)))
        if self.backend.submits and len(calls) > self.backend.workers:
            self._drain(calls, judge=False)
            return
        if self.backend.parallel and len(calls) > self.backend.workers:
            by_key = {job.key: job for job, _ in calls}
            for key, a, b, res, elapsed, err in self.backend.map(_chunk_task,
                                                                 [c for _, c in calls]):
                self._accept(by_key[key], a, b, res, elapsed, err)
            return
        for job, c in calls:
            out = _chunk_task(*c)
            self._accept(job, *out[1:])

    def _tasks(self, work: list[tuple[Job, int]]) -> tuple[list[tuple[Job, int, int]], float]:
        """Chunks of the missing replications, and the estimated work [s]."""
        missing = {id(j): self._missing(j, t) for j, t in work}
        seconds = sum(_count(missing[id(j)]) * (j.seconds_per_replication or 0.0)
                      for j, _ in work)
        be = self.backend
        chunk_s = min(be.chunk_target_s, max(be.chunk_min_s,
                                             seconds / (CHUNKS_PER_WORKER * be.workers)))
        tasks: list[tuple[Job, int, int]] = []
        for job, _ in work:
            m = missing[id(job)]
            if not m:
                continue
            if self.chunk_size is not None:
                size = self.chunk_size
            else:
                size = max(1, math.ceil(chunk_s / max(job.seconds_per_replication or 0.0,
                                                       1e-9)))
                limit = job.work.chunk_limit()
                if limit is not None:
                    size = min(size, limit)
            per = job.per_order
            if per is not None:
                # Whole orders per chunk, cut at order boundaries: each order
                # is planned by one worker.
                size = per * max(1, round(size / per))
            for a, b in m:
                cuts = [a, *range((a // size + 1) * size, b, size), b] if per is not None \
                    else [*range(a, b, size), b]
                tasks.extend((job, s, e) for s, e in itertools.pairwise(cuts))
        # In index order (stable: jobs in order at one start), so that the jobs
        # of a group progress together: a summary sink pairs their indices.
        tasks.sort(key=lambda t: t[1])
        return tasks, seconds

    def round(self) -> None:
        self.record.rounds += 1
        work = [(j, g.target) for g in self.groups.values() for j in g.jobs if not j.failed]
        if self.chunk_size is None:
            self._pilots([(j, t) for j, t in work if j.seconds_per_replication is None])
        tasks, seconds = self._tasks(work)
        serial = self.backend.name == "loky" and self.chunk_size is None \
            and seconds < SERIAL_BELOW_S
        if not serial and self.backend.submits:
            self._stream(tasks)
            return
        jobs = {j.key: j for j, _, _ in tasks}
        calls = [self._call(j, a, b) for j, a, b in tasks]
        results = (_chunk_task(*c) for c in calls) if serial else \
            self.backend.map(_chunk_task, calls)
        for key, a, b, res, elapsed, err in results:
            job = jobs[key]
            if not job.failed:
                self._accept(job, a, b, res, elapsed, err)
            # The sink has copied what it keeps: the loop variable would keep
            # the chunk alive while the next one is made (two chunks' working
            # memory at once), or the last one while the rule judges.
            del res
        self._judge()

    def _stream(self, tasks: list[tuple[Job, int, int]]) -> None:
        """Run chunks as a stream: a group judged as soon as its checkpoint is complete.

        The round's chunks are submitted at once; whenever a group's
        checkpoint is complete it is judged, and a group that goes on gets
        the chunks of its next checkpoint at once, behind those already
        waiting, so the workers do not idle while the last chunks of the
        other groups run. What is judged is the same (the prefix at each
        checkpoint), only the order of the chunks changes.
        """
        self._drain(self._calls(tasks), judge=True)
        # A round with nothing to run (its pilots completed every checkpoint),
        # or groups whose jobs still need a pilot: judged, the rest next round.
        self._judge()

    def _calls(self, tasks: list[tuple[Job, int, int]]) -> list[tuple[Job, tuple[Any, ...]]]:
        """The :func:`_chunk_task` arguments of chunks ``(job, start, stop)``."""
        return [(j, self._call(j, a, b)) for j, a, b in tasks]

    def _call(self, job: Job, start: int, stop: int) -> tuple[Any, ...]:
        """The :func:`_chunk_task` arguments of replications ``start..stop-1`` of ``job``."""
        return (job.key, job.work, self.seed, start, stop, self.trace, job.tilt,
                self.sink.scorer(job))

    def _drain(self, calls: list[tuple[Job, tuple[Any, ...]]], judge: bool) -> None:
        """Run chunk calls on the workers (:meth:`Backend.submit`) and keep their results.

        The chunks are handed to the sink as they complete, in transactions
        (:meth:`Sink.batch`) that each stay open at most :data:`GROUP_COMMIT_S`
        and hold at most :data:`BATCH_CHUNKS` chunks: a few commits (syncs)
        a second instead of one per chunk. On a campaign of small points the
        parent's commits otherwise set the pace of both workers (a sync costs
        some milliseconds; a point's chunk often less). A run killed meanwhile
        loses the chunks of the open transaction as it loses those still on
        the workers: they run again. With ``judge``, the groups they touch are
        judged in the transaction and those that go on get their next chunks
        (:meth:`_stream`). Completed futures come through a queue filled by
        their callbacks: a wake-up costs what it hands over, not a look at
        every chunk still pending (thousands, on a campaign).
        """
        pending: dict[Future[Any], Job] = {}
        ready: queue.SimpleQueue[Future[Any]] = queue.SimpleQueue()
        tx: contextlib.ExitStack | None = None  # the open transaction
        opened, kept = 0.0, 0

        def submit(more: list[tuple[Job, tuple[Any, ...]]]) -> None:
            for job, call in more:
                fut = self.backend.submit(_chunk_task, call)
                pending[fut] = job
                fut.add_done_callback(ready.put)

        def hold() -> None:
            nonlocal tx, opened, kept
            if tx is None:
                tx = contextlib.ExitStack()
                tx.enter_context(self.sink.batch())
                opened, kept = time.monotonic(), 0

        def commit() -> None:
            nonlocal tx
            if tx is not None:
                stack, tx = tx, None
                stack.close()

        try:
            submit(calls)
            if judge:
                submit(self._calls(self._tasks(self._judge())[0]))  # completed by pilots
            while pending:
                wait_s = None if tx is None else max(0.0, opened + GROUP_COMMIT_S
                                                     - time.monotonic())
                try:
                    done = [ready.get(timeout=wait_s)]
                except queue.Empty:  # nothing more within the transaction's time
                    commit()
                    continue
                with contextlib.suppress(queue.Empty):
                    while True:
                        done.append(ready.get_nowait())
                touched: set[Hashable] = set()
                for fut in done:
                    hold()
                    job = pending.pop(fut)
                    _, a, b, res, elapsed, err = fut.result()
                    if not job.failed:
                        self._accept(job, a, b, res, elapsed, err)
                    touched.add(job.group)
                    del res  # as in round(): the sink has copied what it keeps
                    kept += 1
                    if kept >= BATCH_CHUNKS:
                        commit()
                going_on: list[tuple[Job, int]] = []
                if judge:
                    hold()
                    going_on = self._judge(touched)
                if time.monotonic() - opened >= GROUP_COMMIT_S:
                    commit()
                if going_on:
                    submit(self._calls(self._tasks(going_on)[0]))
            commit()
        except BaseException:
            if tx is not None:  # roll back: a chunk may be half written
                stack, tx = tx, None
                with contextlib.suppress(BaseException):
                    stack.__exit__(*sys.exc_info())
            raise
        finally:
            for fut in pending:
                fut.cancel()

    def _judge(self, groups: Iterable[Hashable] | None = None) -> list[tuple[Job, int]]:
        """Judge every group whose checkpoint is complete; the work of those that go on.

        ``groups``: only these (those whose chunks just completed: no other
        group's checkpoint can have completed since the last judgement);
        default: all. Returns the ``(job, next checkpoint)`` of the groups
        given a next checkpoint whose jobs all have a time estimate (their
        chunks can be cut at once).
        """
        going_on: list[tuple[Job, int]] = []
        for g in (list(self.groups) if groups is None else
                  [g for g in self.groups if g in groups]):
            grp = self.groups[g]
            grp.jobs = [j for j in grp.jobs if not j.failed]
            if not grp.jobs:
                del self.groups[g]
                continue
            if not grp.complete():
                continue  # after a pilot: the rest of the checkpoint comes next round
            stop, met, nxt = self.rule.judge(self._estimates_at(grp.jobs)(grp.target))
            if stop:
                self.sink.finish(grp.jobs, grp.target, met)
                del self.groups[g]
            else:
                grp.target = nxt
                self.sink.reserve(grp.jobs, nxt)
                if all(j.seconds_per_replication is not None for j in grp.jobs):
                    going_on += [(j, nxt) for j in grp.jobs]
        # The bar's total looks at every group: at most every PROGRESS_TOTAL_S
        # while chunks stream in (thousands of groups, a judgement per wake-up).
        now = time.monotonic()
        if self.progress is not None and (groups is None
                                          or now - self._total_at >= PROGRESS_TOTAL_S):
            self._total_at = now
            self.progress.set_total(self.record.replications_run + sum(
                _count(self._missing(j, g.target)) for g in self.groups.values()
                for j in g.jobs))
        return going_on


def run_replications(
    jobs: Sequence[Job],
    rule: ReplicationRule,
    *,
    seed: int,
    backend: Backend,
    sink: Sink,
    chunk_size: int | None = None,
    trace: bool = False,
    progress: Progress | None = None,
) -> DriverRecord:
    """Run every job's replications to its group's stopping point.

    Parameters
    ----------
    jobs : sequence of Job
        One per (point, policy); ``done`` holds what an earlier run stored.
    rule : ReplicationRule
        The fixed count or the sequential stopping rule.
    seed : int
        Root seed of the replication streams.
    backend : Backend
        Where chunks run (:func:`aoi_des.experiments.run.backends.open_backend`).
    sink : Sink
        Receives every chunk and the stopping points.
    chunk_size : int, optional
        Replications per chunk (default: the sizing rule of the module docstring).
    trace : bool
        Keep SimPy traces in the chunks.
    progress : optional
        Told of every completed chunk.

    Returns
    -------
    DriverRecord
    """
    t0 = time.perf_counter()
    driver = _Driver(rule, seed, backend, sink, chunk_size, trace, progress)
    driver.start(jobs)
    if progress is not None:
        progress.set_total(driver.total_target())
    while driver.groups:
        driver.round()
    driver.record.wall_time_s = time.perf_counter() - t0
    return driver.record

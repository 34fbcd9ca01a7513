"""Streaming accumulators of replications: the summary mode.

In summary mode a run keeps, instead of one row per replication, the
accumulators its estimates are computed from; memory and store size are
then independent of the replication count. The estimates are those of the
rows (:mod:`aoi_des.experiments.stats.estimators`), to rounding:

* a plan's quantity (the total AoI, or one task's): the count, mean and
  second and third central moments of its estimator scores (naive: ``X``;
  importance sampling: ``W (X - X0)``, with ``X0`` added back) -- the
  skewness-corrected interval (:mod:`aoi_des.experiments.stats.intervals`)
  needs nothing else;
* a randomized policy's quantity: per order ``k``, the count and sum of the
  scores; its interval is the t-interval over the order means with ``K - 1``
  degrees of freedom (:func:`~aoi_des.experiments.stats.intervals.means_estimate`),
  and ``K`` is small (one plan per order);
* the diagnostics: ``events`` (replications whose value differs from the
  all-success one) and, for importance sampling, ``sum w`` and ``sum w^2``
  over them (the effective sample size);
* per pair of jobs of one group (the policies of one point, which share
  replication indices: common random numbers) the same moments of the
  paired difference of their scores.

Numerics
--------
Totals are about 1e9 slots with standard deviations about 1e5, so naive
sums of squares would lose most digits. Integer scores (naive sampling:
every total is an integer) are accumulated *exactly*, as Python integers
(:class:`IntMoments`: ``sum x``, ``sum x^2`` and ``sum x^3``, each chunk's
powers taken about its first value in int64 without overflow); their mean,
variance and third central moment are then correctly rounded, and
independent of how the replications were cut into chunks or in which order
the chunks arrived. Floating scores (importance sampling) are accumulated
as ``(n, mean, M2, M3)`` per chunk (two passes within the chunk) and merged
with the pairwise updates of Chan, Golub and LeVeque (``M2``) and Pébay
(``M3``) (:class:`FloatMoments`); they agree with the rows to about 1e-15
relative, and may differ in the last bits between two runs whose chunks
arrived in another order. A paired difference is accumulated
as the moments of the difference itself, not from cross-products of the
two policies' sums: with common random numbers the pair is highly
correlated, and ``M2_a + M2_b - 2 C_ab`` would cancel.

Records written before the third moment
---------------------------------------
A store written before the third moment was accumulated holds
``["int", n, s1, s2]`` and ``["float", n, mean, M2]``; they load with the
third moment unknown (None), which stays unknown through every merge. Their
estimates are those they were made with: the plain t-interval (no skewness
correction) and, as the store keeps no per-cycle failure probabilities
either, the event-count reliability rule of
:func:`~aoi_des.experiments.stats.estimators.flag`.

Checkpoints
-----------
The sequential stopping rule asks for the estimate from replications
``0..c-1`` at each checkpoint ``c``. The driver cuts chunks below the
current checkpoint only and judges it once every replication below it is
done, so at that moment a job's running accumulators hold exactly
``0..c-1``; the sinks (:mod:`aoi_des.experiments.run.sinks`) check that they do.

References
----------
.. [1] T. F. Chan, G. H. Golub and R. J. LeVeque, "Algorithms for computing
   the sample variance: analysis and recommendations", The American
   Statistician 37(3), 1983, eq. (2.1b).
.. [2] P. Pébay, "Formulas for robust, one-pass parallel computation of
   covariances and arbitrary-order statistical moments", Sandia report
   SAND2008-6212, 2008, eq. (2.1) (the pairwise update of ``M3``).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from aoi_des.engines.chunk import ChunkResult
from aoi_des.engines.records import OrderInfo
from aoi_des.experiments.stats.estimators import SampleEstimator, flag, score
from aoi_des.experiments.stats.intervals import (
    Estimate,
    means_estimate,
    moments_estimate,
    skewness,
)

__all__ = ["FloatMoments", "IntMoments", "JobSummary", "Quantity", "difference", "estimate",
           "interval", "job_summary", "negated", "paired_scores", "quantity",
           "quantity_from_record", "quantity_record", "summary_from_record", "summary_record"]

#: Squares in one int64 dot product stay below this (no overflow).
_INT64_SAFE = 2**62


def _exact_sum_of_squares(d: NDArray[np.int64]) -> int:
    """``sum d^2`` exactly (int64 dot products in blocks that cannot overflow)."""
    if d.size == 0:
        return 0
    m = int(np.abs(d).max())
    if m == 0:
        return 0
    if m >= 2**31:
        return sum(v * v for v in d.tolist())
    per = max(1, _INT64_SAFE // (m * m))
    return sum(int(np.dot(d[i:i + per], d[i:i + per])) for i in range(0, d.size, per))


def _block_sum(v: NDArray[np.int64], block: int) -> int:
    """``sum v`` exactly when every block of ``block`` consecutive terms sums in int64."""
    return sum(int(v[i:i + block].sum()) for i in range(0, v.size, block))


def _exact_sum_of_cubes(d: NDArray[np.int64]) -> int:
    """``sum d^3`` exactly, in int64 without overflow.

    With ``|d| < 2^31``, ``d = h 2^16 + l`` (``0 <= l < 2^16``, ``|h| <= 2^15``),
    so ``d^3 = h^3 2^48 + 3 h^2 l 2^32 + 3 h l^2 2^16 + l^3``, each product
    below ``2^48`` in magnitude and summed in blocks of ``2^14`` (sums below
    ``2^62``). Larger values: Python integers.
    """
    if d.size == 0:
        return 0
    m = int(np.abs(d).max())
    if m >= 2**31:
        return sum(v * v * v for v in d.tolist())
    h, low = d >> 16, d & 0xFFFF
    b = 2**14
    return ((_block_sum(h * h * h, b) << 48) + 3 * (_block_sum(h * h * low, b) << 32)
            + 3 * (_block_sum(h * low * low, b) << 16) + _block_sum(low * low * low, b))


@dataclass
class IntMoments:
    """Exact ``n``, ``sum x``, ``sum x^2`` and ``sum x^3`` of integer values (Python integers).

    ``s3`` None: unknown (a record written before it was accumulated).
    """

    n: int = 0
    s1: int = 0
    s2: int = 0
    s3: int | None = 0

    @classmethod
    def of(cls, x: NDArray[Any]) -> IntMoments:
        x = np.asarray(x, dtype=np.int64).reshape(-1)
        if x.size == 0:
            return cls()
        c = int(x[0])
        d = x - np.int64(c)
        n = int(d.size)
        span = int(np.abs(d).max())
        sd = int(d.sum()) if n * span < 2**63 else sum(d.tolist())
        sd2 = _exact_sum_of_squares(d)
        sd3 = _exact_sum_of_cubes(d)
        return cls(n, sd + n * c, sd2 + 2 * c * sd + n * c * c,
                   sd3 + 3 * c * sd2 + 3 * c * c * sd + n * c * c * c)

    def merge(self, other: IntMoments | FloatMoments) -> IntMoments | FloatMoments:
        if isinstance(other, FloatMoments):
            return self.to_float().merge(other)
        s3 = None if self.s3 is None or other.s3 is None else self.s3 + other.s3
        return IntMoments(self.n + other.n, self.s1 + other.s1, self.s2 + other.s2, s3)

    def to_float(self) -> FloatMoments:
        return FloatMoments(self.n, self.mean, self.m2, self.m3)

    @property
    def mean(self) -> float:
        return self.s1 / self.n if self.n else math.nan

    @property
    def m2(self) -> float:
        """``sum (x - mean)^2``, correctly rounded."""
        return (self.n * self.s2 - self.s1 * self.s1) / self.n if self.n else math.nan

    @property
    def m3(self) -> float | None:
        """``sum (x - mean)^3 = (n^2 s3 - 3 n s1 s2 + 2 s1^3) / n^2``, correctly rounded."""
        if self.s3 is None:
            return None
        n, s1 = self.n, self.s1
        return (n * n * self.s3 - 3 * n * s1 * self.s2 + 2 * s1 ** 3) / (n * n) if n \
            else math.nan

    @property
    def std(self) -> float:
        if self.n < 2:
            return math.nan
        return math.sqrt((self.n * self.s2 - self.s1 * self.s1) / (self.n * (self.n - 1)))


@dataclass
class FloatMoments:
    """``n``, mean, ``M2 = sum (x - mean)^2`` and ``M3 = sum (x - mean)^3`` of floating
    values (the pairwise merges of Chan et al. and Pébay).

    ``m3`` None: unknown (a record written before it was accumulated).
    """

    n: int = 0
    mean: float = math.nan
    m2: float = 0.0
    m3: float | None = 0.0

    @classmethod
    def of(cls, y: NDArray[Any]) -> FloatMoments:
        y = np.asarray(y, dtype=np.float64).reshape(-1)
        if y.size == 0:
            return cls()
        mean = float(np.mean(y))
        d = y - mean
        # numpy's pairwise sums, not BLAS's dot: a threaded dot splits the sum by
        # thread, so its last bits depended on the threads of the process that
        # scored the chunk (the parent's, or a worker's one).
        return cls(int(y.size), mean, float(np.sum(d * d)), float(np.sum(d * d * d)))

    def merge(self, other: IntMoments | FloatMoments) -> FloatMoments:
        o = other.to_float() if isinstance(other, IntMoments) else other
        if o.n == 0:
            return dataclasses.replace(self)
        if self.n == 0:
            return dataclasses.replace(o)
        na, nb = self.n, o.n
        n = na + nb
        delta = o.mean - self.mean
        m3 = None
        if self.m3 is not None and o.m3 is not None:
            m3 = (self.m3 + o.m3 + delta ** 3 * (na * nb * (na - nb) / (n * n))
                  + 3.0 * delta * (na * o.m2 - nb * self.m2) / n)
        return FloatMoments(n, self.mean + delta * (nb / n),
                            self.m2 + o.m2 + delta * delta * (na * nb / n), m3)

    def to_float(self) -> FloatMoments:
        return self

    @property
    def std(self) -> float:
        return math.sqrt(self.m2 / (self.n - 1)) if self.n >= 2 else math.nan


def _moments(y: NDArray[Any]) -> IntMoments | FloatMoments:
    return IntMoments.of(y) if y.dtype.kind in "iu" else FloatMoments.of(y)


def _order_sums(y: NDArray[Any], cluster: NDArray[np.int64]) -> dict[int, list[Any]]:
    """Per order: ``[count, sum]`` of the scores (exact for integers); ``cluster`` sorted."""
    ids, start, counts = np.unique(cluster, return_index=True, return_counts=True)
    if y.dtype.kind in "iu":
        sums: list[Any] = [int(s) for s in np.add.reduceat(y.astype(np.int64), start)]
    else:  # sequential sums, as numpy.bincount in the rows' cluster_estimate
        sums = np.bincount(cluster - cluster[0], weights=y)[ids - cluster[0]].tolist()
    return {int(k): [int(c), s] for k, c, s in zip(ids, counts, sums, strict=True)}


@dataclass
class Quantity:
    """Accumulators of one quantity's estimator scores over some replications.

    Attributes
    ----------
    n : int
        Replications.
    moments : IntMoments or FloatMoments or None
        Of the scores (a plan; None for a randomized policy).
    orders : dict of int to [count, sum], or None
        Per order, of the scores (a randomized policy; None for a plan).
    shift : float
        Added back to the mean and the interval (``X0`` of importance sampling).
    events : int or None
        Replications whose value differs from the all-success value (None: unknown).
    weight_sum, weight_square_sum : float
        ``sum w`` and ``sum w^2`` over the events (importance sampling).
    """

    n: int = 0
    moments: IntMoments | FloatMoments | None = None
    orders: dict[int, list[Any]] | None = None
    shift: float = 0.0
    events: int | None = None
    weight_sum: float = 0.0
    weight_square_sum: float = 0.0

    def merge(self, other: Quantity) -> Quantity:
        """The accumulators of both sets of replications (disjoint index ranges)."""
        if other.n == 0:
            return self
        if self.n == 0:
            return other
        moments = None if self.moments is None or other.moments is None \
            else self.moments.merge(other.moments)
        orders = None
        if self.orders is not None and other.orders is not None:
            # A new dict sharing the unchanged orders' pairs (a pool's pair is never
            # changed in place): a merge costs the other's orders, not all of them.
            orders = dict(self.orders)
            for k, (c, s) in other.orders.items():
                a, b = orders.get(k, (0, 0))
                orders[k] = [a + c, b + s]
        events = None if self.events is None or other.events is None \
            else self.events + other.events
        return Quantity(self.n + other.n, moments, orders, self.shift, events,
                        self.weight_sum + other.weight_sum,
                        self.weight_square_sum + other.weight_square_sum)

    def order_means(self) -> NDArray[np.float64]:
        """The orders' mean scores, by increasing order index."""
        if self.orders is None:
            raise ValueError("a plan's quantity has no orders")
        return np.array([s / c for _, (c, s) in sorted(self.orders.items())], dtype=float)


def quantity(x: NDArray[Any], log_weight: NDArray[np.float64], baseline: Any, name: str,
             cluster: NDArray[np.int64] | None = None) -> tuple[Quantity, NDArray[Any]]:
    """A chunk's :class:`Quantity` of values ``x``, and its per-replication scores.

    The scores, events and weights of
    :meth:`~aoi_des.experiments.stats.estimators.SampleEstimator.__call__`:
    ``baseline`` is the all-success value (one, or per replication for a
    pool; None when unknown); ``cluster`` the order of each replication.
    """
    x = np.asarray(x)
    events = None if baseline is None else int(np.count_nonzero(x != baseline))
    y, shift = score(x, log_weight, baseline, name)
    sw = sw2 = 0.0
    if name == "importance":
        w = np.exp(np.asarray(log_weight, dtype=float))[x != baseline]
        sw, sw2 = float(w.sum()), float(np.square(w).sum())
    q = scores(y, cluster, shift)
    return dataclasses.replace(q, events=events, weight_sum=sw, weight_square_sum=sw2), y


def scores(y: NDArray[Any], cluster: NDArray[np.int64] | None, shift: float = 0.0) -> Quantity:
    """The :class:`Quantity` of given scores (a paired difference's, say)."""
    y = np.asarray(y)
    if cluster is None:
        return Quantity(int(y.size), _moments(y), None, shift)
    return Quantity(int(y.size), None, _order_sums(y, cluster) if y.size else {}, shift)


def interval(q: Quantity, confidence: float) -> Estimate:
    """The t-interval of a quantity (over the order means for a pool), ``shift`` added back."""
    if q.orders is not None:
        e = means_estimate(q.order_means(), q.n, confidence)
    elif q.moments is None or q.n == 0:
        e = moments_estimate(0, math.nan, math.nan, confidence)
    else:
        m = q.moments
        m3 = m.m3
        skew = None if m3 is None else skewness(q.n, float(m.m2), float(m3))
        e = moments_estimate(q.n, float(m.mean), m.std, confidence, skew)
    if q.shift:
        e = dataclasses.replace(e, mean=e.mean + q.shift, ci_low=e.ci_low + q.shift,
                                ci_high=e.ci_high + q.shift)
    return e


def estimate(estimator: SampleEstimator, q: Quantity) -> Estimate:
    """What ``estimator`` gives on the replications ``q`` accumulates (flags included)."""
    e = interval(q, estimator.confidence)
    if estimator.name == "naive":
        return flag(dataclasses.replace(e, events=q.events), estimator.rarest_failure)
    sw, sw2 = q.weight_sum, q.weight_square_sum
    ess = sw * sw / sw2 if sw2 > 0 else 0.0
    return flag(dataclasses.replace(e, estimator="importance", events=q.events,
                                     effective_sample_size=ess), estimator.rarest_failure)


def difference(estimator: SampleEstimator, q: Quantity) -> Estimate:
    """The paired difference's estimate (as :meth:`SampleEstimator.difference`: no flags)."""
    return dataclasses.replace(interval(q, estimator.confidence), estimator=estimator.name)


@dataclass
class JobSummary:
    """Accumulators of one job (a plan or an order pool): its total and each task's.

    Attributes
    ----------
    total : Quantity
    tasks : list of Quantity
    """

    total: Quantity = field(default_factory=Quantity)
    tasks: list[Quantity] = field(default_factory=list)

    @property
    def n(self) -> int:
        return self.total.n

    def merge(self, other: JobSummary) -> JobSummary:
        if not self.tasks:
            return other if self.n == 0 else JobSummary(self.total.merge(other.total))
        return JobSummary(self.total.merge(other.total),
                          [a.merge(b) for a, b in zip(self.tasks, other.tasks, strict=True)])


def _pool_baselines(orders: Mapping[int, OrderInfo], cluster: NDArray[np.int64],
                    task: int | None) -> NDArray[np.float64] | None:
    """Per replication its order's all-success value (None unless every order has one)."""
    k0, k1 = int(cluster[0]), int(cluster[-1])
    infos = [orders.get(k) for k in range(k0, k1 + 1)]
    if not all(i is not None and i.baseline is not None for i in infos):
        return None
    per = [i.baseline if task is None else i.task_baseline[task]  # type: ignore[union-attr,index]
           for i in infos]
    return np.asarray(per, dtype=float)[cluster - k0]


def job_summary(chunk: ChunkResult, estimator: SampleEstimator,
                task_baselines: Sequence[float] | None, per_order: int | None,
                orders: Mapping[int, OrderInfo] | None = None
                ) -> tuple[JobSummary, NDArray[Any]]:
    """A chunk's :class:`JobSummary`, and the scores of its totals (for paired differences).

    ``orders``: a pool's orders by index (those of the chunk at least).
    """
    lw = chunk.log_weight
    if per_order is None:
        total, y = quantity(chunk.total_aoi, lw, estimator.baseline, estimator.name)
        tasks = [quantity(chunk.task_aoi[:, k], lw, None if task_baselines is None
                          else float(task_baselines[k]), estimator.name)[0]
                 for k in range(chunk.task_aoi.shape[1])]
        return JobSummary(total, tasks), y
    if len(chunk) == 0:
        return JobSummary(), np.zeros(0)
    cluster = chunk.replication // per_order
    infos = dict(orders or {})
    infos.update((o.order, o) for o in (chunk.orders or ()))
    total, y = quantity(chunk.total_aoi, lw, _pool_baselines(infos, cluster, None),
                        estimator.name, cluster)
    tasks = [quantity(chunk.task_aoi[:, k], lw, _pool_baselines(infos, cluster, k),
                      estimator.name, cluster)[0] for k in range(chunk.task_aoi.shape[1])]
    return JobSummary(total, tasks), y


def negated(q: Quantity) -> Quantity:
    """The accumulators of ``-x`` (a paired difference ``b - a`` from ``a - b``; exact)."""
    m = q.moments
    if isinstance(m, IntMoments):
        m = IntMoments(m.n, -m.s1, m.s2, None if m.s3 is None else -m.s3)
    elif isinstance(m, FloatMoments):
        m = FloatMoments(m.n, -m.mean, m.m2, None if m.m3 is None else -m.m3)
    orders = None if q.orders is None else {k: [c, -s] for k, (c, s) in q.orders.items()}
    return dataclasses.replace(q, moments=m, orders=orders, shift=-q.shift)


def paired_scores(ya: NDArray[Any], yb: NDArray[Any], shift: float, start: int,
                  per_order: int | None) -> Quantity:
    """The :class:`Quantity` of the paired difference ``a - b`` of replications
    ``start..start+n-1`` from both jobs' scores (``shift``: ``X0_a - X0_b``).

    The scores of :meth:`~aoi_des.experiments.stats.estimators.SampleEstimator.difference`;
    ``per_order``: a pool's replications per order (its clusters), None for two plans.
    """
    d = ya - yb if ya.dtype.kind in "iu" and yb.dtype.kind in "iu" \
        else ya.astype(float) - yb.astype(float)
    cluster = None if per_order is None \
        else np.arange(start, start + d.size, dtype=np.int64) // per_order
    return scores(d, cluster, shift)


# ---------------------------------------------------------------------------
# records (the campaign store keeps accumulators as JSON; exact round trip)
# ---------------------------------------------------------------------------
def quantity_record(q: Quantity) -> dict[str, Any]:
    """A :class:`Quantity` as plain JSON values (integers exact, floats by ``repr``)."""
    m = q.moments
    moments: list[Any] | None = None
    if isinstance(m, IntMoments):
        moments = ["int", m.n, m.s1, m.s2, *(() if m.s3 is None else (m.s3,))]
    elif isinstance(m, FloatMoments):
        moments = ["float", m.n, m.mean, m.m2, *(() if m.m3 is None else (m.m3,))]
    return {"n": q.n, "moments": moments,
            "orders": None if q.orders is None else [[k, c, s] for k, (c, s)
                                                     in sorted(q.orders.items())],
            "shift": q.shift, "events": q.events, "weight_sum": q.weight_sum,
            "weight_square_sum": q.weight_square_sum}


def quantity_from_record(r: Mapping[str, Any]) -> Quantity:
    """The inverse of :func:`quantity_record`.

    A record without the third moment (written before it was accumulated)
    loads with it unknown (module docstring).
    """
    m = r.get("moments")
    moments: IntMoments | FloatMoments | None = None
    if m is not None:
        third = m[4] if len(m) > 4 else None
        moments = IntMoments(int(m[1]), int(m[2]), int(m[3]),
                             None if third is None else int(third)) if m[0] == "int" \
            else FloatMoments(int(m[1]), float(m[2]), float(m[3]),
                              None if third is None else float(third))
    orders = None if r.get("orders") is None else {int(k): [int(c), s]
                                                   for k, c, s in r["orders"]}
    return Quantity(int(r["n"]), moments, orders, float(r.get("shift", 0.0)), r.get("events"),
                    float(r.get("weight_sum", 0.0)), float(r.get("weight_square_sum", 0.0)))


def summary_record(s: JobSummary) -> dict[str, Any]:
    """A :class:`JobSummary` as plain JSON values."""
    return {"total": quantity_record(s.total), "tasks": [quantity_record(t) for t in s.tasks]}


def summary_from_record(r: Mapping[str, Any]) -> JobSummary:
    """The inverse of :func:`summary_record`."""
    return JobSummary(quantity_from_record(r["total"]),
                      [quantity_from_record(t) for t in r.get("tasks", [])])

"""Estimators of expected AoI: naive sampling and importance sampling, with diagnostics.

Both estimate ``E[X]`` for a per-replication total ``X`` (the total AoI of a
policy, or of one task) and report how much the sample says about the
failed updates that make ``X`` vary.

``naive``
    The sample mean of ``X`` and its t-interval
    (:func:`~aoi_des.experiments.stats.intervals.estimate`).
``importance``
    The replications were drawn under the tilted measure of
    :mod:`aoi_des.engines.importance` and carry log-weights ``log W``. Under
    the mean link the all-success total ``X0`` (every update succeeds) is
    known exactly, and ``X - X0`` is 0 unless an update failed, so the
    estimator is

        ``X0 + mean(W (X - X0))``,

    i.e. the importance-sampling estimate of ``E[X - X0]`` with ``X0`` as an
    exact control variate: without it, the weights of the many replications
    without a failure (about ``e^target`` each) would dominate the variance.
    The interval is the t-interval of ``W (X - X0)`` shifted by ``X0``.
``auto``
    Importance sampling when the naive sample is expected to contain fewer
    than :data:`AUTO_EVENTS` replications with a failed update (computed
    exactly from the failure probabilities of the plan's cycles, or of the
    cycles of a closed-loop policy's all-success run), or when the
    reliability rule below would flag it (its rarest failure expected fewer
    than :data:`MIN_CYCLE_FAILURES` times) and a tilt would change the
    measure; naive sampling otherwise and always under the stochastic links
    (:func:`choose`).

Diagnostics and the reliability rule
------------------------------------
``events`` counts the replications whose total differs from ``X0`` -- the
only ones that carry information about the failures. For importance
sampling, ``effective_sample_size`` is ``(sum w)^2 / sum w^2`` over them.
Both are reported; neither decides reliability.

An interval is flagged unreliable (:func:`flag`) when every replication
gave the same value (then there is no interval at all), or when the
sample cannot have seen each failure often enough: with ``q~_i`` the
probability that update ``i`` fails under the sampling measure (the true
``q_i`` for naive sampling, the tilted one for importance sampling) over
the cycles whose outcome matters in the all-success run, the rarest of them
(:func:`rarest_failure`) must be expected at least
:data:`MIN_CYCLE_FAILURES` = 10 times among the ``n`` replications:

    ``n min_i q~_i >= 10``.

Why this rule: the interval is only as good as the sample's picture of
every failure's cost, and a cycle whose failure is expected a few times in
the sample leaves the cost of that failure to chance -- the runs that miss
it are exactly those whose skewness looks small, so no statistic of the
sample alone can flag them. Measured with ``tests/data/interval_coverage.py``
(the 95% interval against the exact expectation of the dp plan,
``expected_total_aoi(plan, "exact")``, over ``seeds`` seeded runs of ``n``
replications; ``est.`` the estimator, ``*`` where it is the default's
choice; ``n q~`` is ``n min_i q~_i``; ``flag`` the share of runs flagged;
coverage over the runs not flagged, or over all of them when all are, with
its 95% Wilson interval; ``misses`` below / above the interval; ``t`` the
plain t-interval's coverage of the same runs [%]; near-far is the layout
``layout.family = "near-far"``, ``layout.seed = 74``):

======== ======= ===== ====== ====== ===== ==== ==================== ========= =====
layout   p_th        n est.     n q~ seeds flag coverage [95% CI]     misses    t
======== ======= ===== ====== ====== ===== ==== ==================== ========= =====
near-far 0.9999    200 IS      10.00 10000   0% 94.86 [94.41, 95.28]  222/292   93.2
near-far 0.99999   200 IS      10.53 10000   0% 94.92 [94.47, 95.33]  239/269   93.8
near-far 0.99     5000 naive   11.97  2000   0% 95.75 [94.77, 96.55]   44/41    94.6
paper    0.99     5000 naive   11.97  2000   0% 94.85 [93.79, 95.74]   47/56    94.5
near-far 0.99      500 IS*     14.58 10000   0% 95.51 [95.09, 95.90]  222/227   93.0
paper    0.99      200 IS      16.67 10000   0% 95.23 [94.79, 95.63]  251/226   94.8
paper    0.999     200 IS      18.18 10000   0% 95.29 [94.86, 95.69]  253/218   94.5
near-far 0.999     500 IS*     20.00 10000   0% 95.46 [95.03, 95.85]  224/230   93.5
paper    0.9       500 naive*  24.46 10000   0% 94.98 [94.53, 95.39]  234/268   94.6
near-far 0.9999    500 IS*     25.00 10000   0% 94.84 [94.39, 95.26]  261/255   94.1
near-far 0.99999   500 IS*     26.32 10000   0% 94.98 [94.53, 95.39]  254/248   94.4
paper    0.99      500 IS*     41.67 10000   0% 94.63 [94.17, 95.05]  271/266   94.5
paper    0.999     500 IS*     45.45 10000   0% 94.74 [94.28, 95.16]  270/256   94.6
paper    0.9999    500 IS*     50.00 10000   0% 95.19 [94.75, 95.59]  231/250   95.0
paper    0.99999   500 IS*     50.00 10000   0% 95.30 [94.87, 95.70]  224/246   95.0
near-far 0.99     2000 IS*     58.33  5000   0% 94.58 [93.92, 95.17]  128/143   94.0
near-far 0.999    2000 IS*     80.00  5000   0% 95.12 [94.49, 95.68]  116/128   94.3
paper    0.9      2000 naive*  97.86  5000   0% 94.94 [94.30, 95.51]  122/131   94.8
near-far 0.9999   2000 IS*    100.00  5000   0% 94.82 [94.17, 95.40]  119/140   94.6
near-far 0.99999  2000 IS*    105.26  5000   0% 94.78 [94.13, 95.36]  133/128   94.5
paper    0.5       500 naive* 110.60 10000   0% 94.96 [94.51, 95.37]  259/245   94.8
paper    0.99     2000 IS*    166.67  5000   0% 95.48 [94.87, 96.02]  103/123   95.4
paper    0.999    2000 IS*    181.82  5000   0% 94.94 [94.30, 95.51]  118/135   95.0
paper    0.9999   2000 IS*    200.00  5000   0% 95.14 [94.51, 95.70]  123/120   95.1
paper    0.99999  2000 IS*    200.00  5000   0% 95.36 [94.74, 95.91]  113/119   95.3
paper    0.9      5000 naive  244.65  2000   0% 95.15 [94.12, 96.01]   44/53    95.0
paper    0.5      2000 naive* 442.40  5000   0% 95.14 [94.51, 95.70]  114/129   95.1
-------- ------- ----- ------ ------ ----- ---- -------------------- --------- -----
near-far 0.999     100 naive    0.05 10000 100% 68.09 [67.17, 69.00] 2753/438   63.4
near-far 0.99      100 naive    0.24 10000 100% 96.71 [96.34, 97.04]   94/235   79.9
paper    0.99      100 naive    0.24 10000 100% 88.18 [87.53, 88.80]  673/509   82.0
near-far 0.999     500 naive    0.26 10000 100% 96.93 [96.57, 97.25]  102/205   79.4
near-far 0.999    2000 naive    1.06  5000 100% 89.46 [88.58, 90.28]   85/442   85.0
near-far 0.99      500 naive    1.20 10000 100% 87.04 [86.37, 87.68]  198/1098  84.9
paper    0.99      500 naive    1.20 10000 100% 97.60 [97.28, 97.88]  222/18    92.0
near-far 0.99       50 IS       1.46 10000 100% 86.48 [85.80, 87.14]  108/1244  79.5
near-far 0.999      50 IS       2.00 10000 100% 88.12 [87.47, 88.74]  140/1048  82.4
near-far 0.9999     50 IS       2.50 10000 100% 91.50 [90.94, 92.03]  170/680   87.5
near-far 0.99999    50 IS       2.63 10000 100% 93.54 [93.04, 94.01]  188/458   91.4
near-far 0.999    5000 naive    2.65  2000 100% 93.05 [91.85, 94.08]   39/100   90.6
near-far 0.99      100 IS       2.92 10000 100% 82.85 [82.10, 83.58]  155/1560  80.8
near-far 0.999     100 IS       4.00 10000 100% 87.10 [86.43, 87.74]  187/1103  86.6
paper    0.99       50 IS       4.17 10000 100% 96.55 [96.17, 96.89]  193/152   93.8
paper    0.999      50 IS       4.55 10000 100% 96.57 [96.19, 96.91]  197/146   94.2
near-far 0.99     2000 naive    4.79  5000 100% 94.92 [94.28, 95.49]  133/121   92.6
paper    0.99     2000 naive    4.79  5000 100% 95.00 [94.36, 95.57]  129/121   94.1
paper    0.9       100 naive    4.89 10000 100% 95.56 [95.14, 95.95]  194/250   94.8
near-far 0.9999    100 IS       5.00 10000 100% 91.98 [91.43, 92.50]  210/592   91.2
near-far 0.99999   100 IS       5.26 10000 100% 94.11 [93.63, 94.55]  238/351   92.8
near-far 0.99      200 IS       5.83 10000 100% 88.57 [87.93, 89.18]  180/963   88.3
near-far 0.999     200 IS       8.00 10000 100% 93.59 [93.09, 94.05]  203/438   91.1
paper    0.99      100 IS       8.33 10000 100% 95.77 [95.36, 96.15]  235/188   94.5
paper    0.999     100 IS       9.09 10000 100% 95.61 [95.19, 95.99]  227/212   94.4
======== ======= ===== ====== ====== ===== ==== ==================== ========= =====

Each of the 27 regimes that pass the rule covers 94.6-95.8%, its misses
balanced, from 200 replications up (the t-interval: 93.0-95.4%, its misses
on the high side where the scores are most skewed); the 25 below it cover
68-98%. A fixed count of events or of effective sample size does not
separate them: on the near-far layout at ``p_th = 0.9999`` with 100
replications, 64 events and an effective sample size of about 38 (both
above the former threshold of 30) covered 92.0%. The cycles of the
smallest ``q~`` that together carry less than 1% of the sum of the ``q~_i``
are left out of the minimum (:data:`FAILURE_MASS`): a failure that rare
moves the mean by far less than its standard error, and counting it would
flag a naive sample forever over one near-certain cycle.

Where the failure probabilities are unknown -- a store written before they
were recorded, a randomized policy (its orders have their own cycles) --
the former rule applies: fewer than :data:`MIN_EVENTS` events, or an
effective sample size below it, flag the interval. The sequential
stopping rule requires a reliable interval as well as the precision
(:class:`~aoi_des.experiments.stats.stopping.ReplicationRule`).

Randomized policies
-------------------
The replications of a randomized policy share their task order in groups
(:mod:`aoi_des.engines.pool`): each estimator then scores every replication
as above (with its order's all-success total and tilt) and takes the
interval from the order means
(:func:`~aoi_des.experiments.stats.intervals.cluster_estimate`), flagged unreliable
with fewer than :data:`MIN_ORDERS` orders. Paired differences with such a
policy are clustered the same way.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Hashable, Mapping
from dataclasses import dataclass
from typing import Any, NamedTuple, TypeVar

import numpy as np
from numpy.typing import NDArray

from aoi_des.engines.importance import DEFAULT_TARGET, PolicyTilt, Tilt
from aoi_des.engines.records import OrderInfo
from aoi_des.engines.work import SamplingBasis, Work
from aoi_des.errors import SimulationError, choice_error
from aoi_des.experiments.stats.intervals import Estimate, cluster_estimate, estimate

__all__ = ["AUTO_EVENTS", "ESTIMATORS", "FAILURE_MASS", "MIN_CYCLE_FAILURES", "MIN_EVENTS",
           "MIN_ORDERS", "Draws", "SampleEstimator", "Sampling", "choose", "flag", "pool_draws",
           "rarest_failure", "sampling_for", "sampling_target", "score"]

K = TypeVar("K", bound=Hashable)

ESTIMATORS = ("auto", "naive", "importance")
"""Estimator names (``auto``: see :func:`choose`)."""

#: Fewest expected failures of the rarest relevant update among the replications (under
#: the sampling measure) for an interval to count as reliable (module docstring).
MIN_CYCLE_FAILURES = 10
#: Share of the summed failure probabilities the rarest failure is taken from (module docstring).
FAILURE_MASS = 0.99
#: Fewest events (or effective sample size) for an interval to count as reliable where the
#: failure probabilities are unknown (older stores, randomized policies).
MIN_EVENTS = 30
#: ``auto`` picks importance sampling below this many expected naive events.
AUTO_EVENTS = 100
#: Fewest orders for the interval of a randomized policy to count as reliable.
MIN_ORDERS = 10


def choose(estimator: str, link: str, expected: float, naive_flagged: bool = False) -> str:
    """The estimator that runs: ``"naive"`` or ``"importance"``.

    Parameters
    ----------
    estimator : {"auto", "naive", "importance"}
    link : str
        Importance sampling needs the ``mean`` link, whose all-success total
        is deterministic; with a stochastic link every replication varies,
        and the naive estimator applies.
    expected : float
        Expected naive events at the run's first checkpoint (:func:`expected_events`).
    naive_flagged : bool
        Whether the reliability rule (:func:`flag`) would flag a naive sample
        of the first checkpoint while a tilt would change the measure: ``auto``
        then samples under the tilt, whose rarest failure is sampled often
        enough.
    """
    if estimator not in ESTIMATORS:
        raise choice_error(SimulationError, "estimator", estimator, ESTIMATORS, "estimator")
    if estimator == "importance" and link != "mean":
        raise SimulationError("estimator", estimator, f"importance sampling needs the 'mean' "
                              f"link (with link={link!r} every replication varies: use "
                              "the naive estimator)")
    if estimator == "auto":
        rare = expected < AUTO_EVENTS or naive_flagged
        return "importance" if link == "mean" and rare else "naive"
    return estimator


def rarest_failure(probabilities: Any, mass: float = FAILURE_MASS) -> float | None:
    """The smallest failure probability that the reliability rule counts [-].

    Parameters
    ----------
    probabilities : array_like
        ``q~_i`` of the updates whose outcome matters, under the sampling measure.
    mass : float
        The cycles of smallest ``q~`` whose sum is below ``1 - mass`` of the
        total are left out (module docstring).

    Returns
    -------
    float or None
        None when no update can fail (every replication is the all-success one).
    """
    q = np.sort(np.asarray(probabilities, dtype=float).reshape(-1))
    q = q[q > 0.0]
    if q.size == 0:
        return None
    below = np.cumsum(q) < (1.0 - mass) * float(q.sum())
    return float(q[int(np.count_nonzero(below))])


class Draws(NamedTuple):
    """One quantity's replications ``0..n-1`` of one plan or order pool, for an estimator.

    Attributes
    ----------
    values : ndarray, shape (n,)
        Per-replication values (a total AoI [slots]).
    log_weight : ndarray, shape (n,)
        Log likelihood ratios (0 under naive sampling).
    baseline : ndarray, shape (n,), optional
        Per replication the all-success value of its order (pools only).
    cluster : ndarray of int, shape (n,), optional
        Per replication its order (pools only).
    """

    values: NDArray[Any]
    log_weight: NDArray[np.float64]
    baseline: NDArray[np.float64] | None = None
    cluster: NDArray[np.int64] | None = None


def pool_draws(values: NDArray[Any], log_weight: NDArray[np.float64], per_order: int | None,
               orders: Mapping[int, OrderInfo] | None, task: int | None = None) -> Draws:
    """:class:`Draws` of replications ``0..n-1``, with the clusters and baselines of a pool.

    ``per_order`` None: a plan's replications (no clusters). ``task``: the
    baselines of that task instead of the total's.
    """
    if per_order is None:
        return Draws(values, log_weight)
    cluster = np.arange(len(values), dtype=np.int64) // per_order
    infos = [(orders or {}).get(k) for k in range(int(cluster[-1]) + 1 if len(cluster) else 0)]
    base = None
    if infos and all(i is not None and i.baseline is not None for i in infos):
        per = [i.baseline if task is None else i.task_baseline[task]  # type: ignore[union-attr,index]
               for i in infos]
        base = np.asarray(per, dtype=float)[cluster]
    return Draws(values, log_weight, base, cluster)


Baseline = float | NDArray[np.float64] | None
"""All-success value: one for a plan, or one per replication (its order's, for a pool)."""


def score(x: NDArray[Any], log_weight: NDArray[np.float64] | None, baseline: Baseline,
           name: str) -> tuple[NDArray[Any], float]:
    """Per-replication values whose mean estimates ``E[X]``, and a constant to add back.

    Naive: ``X`` itself. Importance: ``W (X - X0)``, ``X0`` added back (one
    plan) or included (per replication).
    """
    if name == "naive":
        return x, 0.0
    if baseline is None or log_weight is None:
        raise SimulationError("estimator", name, "needs the all-success total and "
                              "the replications' log-weights")
    w = np.exp(np.asarray(log_weight, dtype=float))
    if np.ndim(baseline) == 0:
        x0 = float(baseline)
        d = x.astype(np.int64) - np.int64(x0) if x.dtype.kind in "iu" else x - x0
        return w * d, x0
    b = np.asarray(baseline, dtype=float)
    return b + w * (x - b), 0.0


def _interval(y: NDArray[Any], cluster: NDArray[Any] | None, confidence: float,
              shift: float = 0.0) -> Estimate:
    e = estimate(y, confidence) if cluster is None else cluster_estimate(y, cluster, confidence)
    if shift:
        e = dataclasses.replace(e, mean=e.mean + shift, ci_low=e.ci_low + shift,
                                ci_high=e.ci_high + shift)
    return e


@dataclass(frozen=True)
class SampleEstimator:
    """How the per-replication totals of one plan are turned into an estimate.

    Attributes
    ----------
    name : {"naive", "importance"}
    baseline : float or None
        The all-success total ``X0`` [slots] (None under a stochastic link, or
        for a randomized policy, whose baselines are per order and given at
        each call).
    confidence : float
        Two-sided level of the intervals.
    rarest_failure : float or None
        The failure probability of the rarest update that matters, under the
        sampling measure (:func:`rarest_failure`; the reliability rule of
        :func:`flag`); None: unknown (the former event-count rule applies).
    """

    name: str
    baseline: float | None
    confidence: float = 0.95
    rarest_failure: float | None = None

    def with_baseline(self, baseline: float | None) -> SampleEstimator:
        """The same estimator for another quantity (one task's total) with its ``X0``."""
        return dataclasses.replace(self, baseline=baseline)

    def estimate(self, draws: Draws) -> Estimate:
        """The estimate of ``E[X]`` from :class:`Draws`."""
        return self(draws.values, draws.log_weight, baseline=draws.baseline,
                    cluster=draws.cluster)

    def __call__(self, values: NDArray[Any], log_weight: NDArray[np.float64] | None = None,
                 *, baseline: Baseline = None, cluster: NDArray[np.int64] | None = None
                 ) -> Estimate:
        """The estimate of ``E[X]`` from replications ``X`` (and their log-weights).

        ``baseline`` replaces the estimator's ``X0`` (per replication, for a
        pool); ``cluster`` groups the replications by order
        (:func:`~aoi_des.experiments.stats.intervals.cluster_estimate`).
        """
        x = np.asarray(values)
        b = self.baseline if baseline is None else baseline
        events = None if b is None else int(np.count_nonzero(x != b))
        y, shift = score(x, log_weight, b, self.name)
        e = _interval(y, cluster, self.confidence, shift)
        if self.name == "naive":
            return flag(dataclasses.replace(e, events=events), self.rarest_failure)
        w = np.exp(np.asarray(log_weight, dtype=float))
        on = x != b
        sw, sw2 = float(w[on].sum()), float(np.square(w[on]).sum())
        ess = sw * sw / sw2 if sw2 > 0 else 0.0
        return flag(dataclasses.replace(e, estimator="importance", events=events,
                                         effective_sample_size=ess), self.rarest_failure)

    def difference(self, other: SampleEstimator, a: NDArray[np.int64], wa: NDArray[np.float64]
                   | None, b: NDArray[np.int64], wb: NDArray[np.float64] | None, *,
                   baseline_a: Baseline = None, baseline_b: Baseline = None,
                   cluster: NDArray[np.int64] | None = None) -> Estimate:
        """The estimate of ``E[X_a] - E[X_b]`` from paired replications (same indices).

        Naive: the mean of ``a - b``. Importance: ``(X0_a - X0_b) +
        mean(W_a (a - X0_a) - W_b (b - X0_b))`` (each policy has its own tilt).
        ``cluster`` groups the pairs by the order of a randomized policy.
        """
        n = min(len(a), len(b))
        a, b = np.asarray(a)[:n], np.asarray(b)[:n]
        if self.name != other.name:
            raise SimulationError("estimator", f"{self.name}/{other.name}", "paired "
                                  "replications must be sampled under one estimator")
        cl = None if cluster is None else np.asarray(cluster)[:n]
        if self.name == "naive":
            diff = a.astype(np.int64) - b.astype(np.int64) \
                if a.dtype.kind in "iu" and b.dtype.kind in "iu" else a - b
            return dataclasses.replace(_interval(diff, cl, self.confidence), estimator="naive")
        ba = self.baseline if baseline_a is None else _head(baseline_a, n)
        bb = other.baseline if baseline_b is None else _head(baseline_b, n)
        ya, sa = score(a, None if wa is None else np.asarray(wa)[:n], ba, self.name)
        yb, sb = score(b, None if wb is None else np.asarray(wb)[:n], bb, self.name)
        return dataclasses.replace(_interval(ya - yb, cl, self.confidence, sa - sb),
                                   estimator="importance")


def _head(baseline: Baseline, n: int) -> Baseline:
    return baseline if baseline is None or np.ndim(baseline) == 0 \
        else np.asarray(baseline)[:n]


def flag(e: Estimate, rarest: float | None = None) -> Estimate:
    """Mark an estimate unreliable when its sample says too little about the failures.

    ``rarest``: the failure probability of the rarest update that matters,
    under the sampling measure (:func:`rarest_failure`); the rule of the
    module docstring. None: the former rule on the events and the effective
    sample size.
    """
    if not e.reliable:
        return e
    if e.clusters is not None and e.clusters < MIN_ORDERS:
        return dataclasses.replace(e, reliable=False, note=(
            f"only {e.clusters} order(s) of the randomized policy (fewer than {MIN_ORDERS}): "
            "the interval over orders is unreliable"))
    if rarest is not None:
        seen = e.n * rarest
        if seen < MIN_CYCLE_FAILURES:
            return dataclasses.replace(e, reliable=False, note=(
                f"the rarest failed update (probability {rarest:.3g} per replication "
                f"{'under the tilt' if e.estimator == 'importance' else 'as sampled'}) is "
                f"expected {seen:.3g} times in {e.n} "
                f"replications (fewer than {MIN_CYCLE_FAILURES}): the interval is unreliable"))
        return e
    if e.events is not None and e.events < MIN_EVENTS:
        return dataclasses.replace(e, reliable=False, note=(
            f"only {e.events} replication(s) with a failed update (fewer than {MIN_EVENTS}): "
            "the interval is unreliable"))
    ess = e.effective_sample_size
    if ess is not None and not (math.isfinite(ess) and ess >= MIN_EVENTS):
        return dataclasses.replace(e, reliable=False, note=(
            f"effective sample size {ess:.3g} of the weighted failures (below {MIN_EVENTS}): "
            "the interval is unreliable"))
    return e


@dataclass(frozen=True)
class Sampling:
    """How one plan's (or order pool's) replications are drawn and estimated.

    Attributes
    ----------
    estimator : SampleEstimator
        For the total AoI (its ``baseline`` is the all-success total; None
        for a pool, whose baselines are per order).
    tilt : Tilt or PolicyTilt or float or None
        The importance-sampling measure (None: naive sampling): a plan's
        tilt, a closed-loop policy's rule, or for a pool the target of the
        tilt each order gets.
    task_baselines : tuple of float or None
        Each task's all-success total [slots] (None under a stochastic link
        and for a pool).
    expected_events : float or None
        Expected naive events at the first checkpoint (None under a stochastic
        link; for a pool, those of its order 0).
    per_order : int or None
        Replications per order of a pool (None for a plan).
    """

    estimator: SampleEstimator
    tilt: Tilt | PolicyTilt | float | None
    task_baselines: tuple[float, ...] | None
    expected_events: float | None
    per_order: int | None = None

    def record(self) -> dict[str, Any]:
        """The sampling as plain values (result metadata, the campaign store)."""
        rec: dict[str, Any] = {"estimator": self.estimator.name,
                               "all_success_total": self.estimator.baseline,
                               "all_success_task": None if self.task_baselines is None
                               else list(self.task_baselines),
                               "expected_naive_events": self.expected_events,
                               "rarest_failure": self.estimator.rarest_failure}
        if isinstance(self.tilt, Tilt | PolicyTilt):
            rec.update(tilt_target=self.tilt.target, tilt_factor=self.tilt.factor,
                       tilted_failures_per_replication=self.tilt.expected_failures())
        elif self.tilt is not None:
            rec.update(tilt_target=float(self.tilt))
        if self.per_order is not None:
            rec.update(replications_per_order=self.per_order)
        return rec


def _naive_flagged(b: Any, n: int) -> bool:
    """Whether a naive sample of ``n`` would be flagged while the tilt would not be the identity."""
    if b.failure is None or b.tilted is None or tuple(b.failure) == tuple(b.tilted):
        return False
    rarest = rarest_failure(b.failure)
    return rarest is not None and n * rarest < MIN_CYCLE_FAILURES


def sampling_target(tilt_target: float | None) -> float:
    """The tilt target :func:`sampling_for` hands :meth:`~aoi_des.engines.work.Work.basis`."""
    return DEFAULT_TARGET if tilt_target is None else tilt_target


def sampling_for(works: Mapping[K, Work], estimator: str, first_checkpoint: int,
                 confidence: float = 0.95, tilt_target: float | None = None,
                 bases: Mapping[K, SamplingBasis] | None = None) -> dict[K, Sampling]:
    """The sampling of each work of one parameter point (they share replications).

    One estimator serves all of them (their paired differences need it):
    ``auto`` picks importance sampling when any work expects fewer than
    :data:`AUTO_EVENTS` naive events at ``first_checkpoint``, and none runs
    under a stochastic link or with a work that does not support it. Plans
    and closed-loop policies support it under the mean link (a closed-loop
    policy with the tilt of its all-success run's cycles,
    :class:`~aoi_des.engines.importance.PolicyTilt`). What each work
    contributes -- its all-success totals, tilt, expected events and the
    failure probabilities of the reliability rule -- is its
    :meth:`~aoi_des.engines.work.Work.basis`; ``bases`` holds those already
    computed (by a campaign's planning workers, of the same target and
    checkpoint), the others are computed here.
    """
    target = sampling_target(tilt_target)
    known = bases or {}
    basis = {key: known[key] if key in known else w.basis(target, first_checkpoint)
             for key, w in works.items()}
    links = {w.link for w in works.values()}
    link = "mean" if links == {"mean"} else next(iter(links - {"mean"}))
    least = min((b.expected_events for b in basis.values() if b.expected_events is not None),
                default=math.inf)
    name = choose(estimator, link, least, any(_naive_flagged(b, first_checkpoint)
                                              for b in basis.values()))
    if not all(w.supports_importance for w in works.values()):
        name = "naive"
    out: dict[K, Sampling] = {}
    for key, b in basis.items():
        q = b.tilted if name == "importance" else b.failure
        rarest = None if q is None else rarest_failure(q)
        out[key] = Sampling(SampleEstimator(name, b.baseline, confidence, rarest),
                            b.tilt if name == "importance" else None, b.task_baselines,
                            b.expected_events, works[key].per_order)
    return out

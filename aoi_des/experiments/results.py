"""Result tables: one schema for ``simulate``, campaign summaries and exports.

The same quantity has the same column name wherever it appears:

Per replication (``simulate(...).replications``, ``campaign export``)
    ``policy``, ``replication``, ``total_aoi`` [slots], ``task_aoi_<task>``
    and ``peak_aoi_<task>`` per task [slots] (task columns named after the
    scenario's task names), ``attempted``, ``successful``, ``delivered``,
    ``log_weight`` (the replication's log likelihood ratio under importance
    sampling, 0 under naive sampling: the rows of an importance-sampled run
    are drawn under the tilted measure), and ``order`` when a randomized
    policy ran (the index of the task order the row ran, missing for the
    other policies); campaign exports add ``point`` and the grid columns
    first and ``engine`` last.
Summary, one row per policy (``simulate(...).summary``, ``campaign summary``)
    ``policy``, ``replications``, ``mean``, ``std``, ``se``, ``ci_low``,
    ``ci_high``, ``half_width``, ``relative_half_width``, ``confidence``
    (of the mean total AoI [slots]; NaN bounds when there is no interval),
    ``estimator``, ``events``, ``effective_sample_size``, ``reliable``,
    ``note`` (:mod:`aoi_des.experiments.estimators`), ``orders`` (the task
    orders a randomized policy's interval was computed from; missing for a
    plan), ``target_met``, ``expected_exact``, ``expected_approx``
    (analytical, under the mean link [slots]; for a randomized policy the
    mean over the orders run, estimated), ``expected_exact_se``,
    ``expected_approx_se`` (the standard errors of those means over orders;
    NaN for a plan), ``dev_exact_se``, ``dev_approx_se`` ((mean - expected)
    / se; for a randomized policy paired by order: each order's mean
    against its own expectation);
    campaign summaries add ``point``, the grid columns, ``status``, plan
    figures, the paired difference against a reference policy
    (``reference``, ``diff_*`` as below) and ``error``.
Per task (``task_summary``)
    ``policy``, ``task`` (its name), then the summary's statistic columns.
Paired differences (``paired``, ``campaign paired``)
    ``policy_a``, ``policy_b``, ``diff_n``, ``diff_mean``, ``diff_std``,
    ``diff_se``, ``diff_ci_low``, ``diff_ci_high``, ``confidence``,
    ``estimator``, ``diff_orders``: the mean of ``a - b`` over the common
    replication indices [slots], its interval from the order means when a
    randomized policy is in the pair (``diff_orders`` of them).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from aoi_des.engines.chunk import ChunkResult
from aoi_des.engines.records import OrderInfo
from aoi_des.errors import SimulationError
from aoi_des.experiments.estimators import Draws, SampleEstimator, pool_draws
from aoi_des.experiments.stats import Estimate, means_estimate
from aoi_des.experiments.summary import JobSummary, Quantity
from aoi_des.experiments.summary import difference as summary_difference
from aoi_des.experiments.summary import estimate as summary_estimate
from aoi_des.planning.expected import expected_total_aoi
from aoi_des.planning.schedule import Plan

__all__ = ["PAIRED_COLUMNS", "STAT_COLUMNS", "SUMMARY_COLUMNS", "Expectation", "PolicyDraws",
           "PolicySummary", "expectation", "paired_difference", "paired_rows", "pool_expectation",
           "replications_table", "summary_row", "task_columns", "task_summary_rows"]

STAT_COLUMNS = ["replications", "mean", "std", "se", "ci_low", "ci_high", "half_width",
                "relative_half_width", "confidence", "estimator", "events",
                "effective_sample_size", "reliable", "note", "orders"]
SUMMARY_COLUMNS = ["policy", *STAT_COLUMNS, "target_met", "expected_exact", "expected_approx",
                   "expected_exact_se", "expected_approx_se", "dev_exact_se", "dev_approx_se"]
PAIRED_COLUMNS = ["policy_a", "policy_b", "diff_n", "diff_mean", "diff_std", "diff_se",
                  "diff_ci_low", "diff_ci_high", "confidence", "estimator", "diff_orders"]


def task_columns(names: Sequence[str]) -> list[str]:
    """Column suffixes of the tasks: their names (made unique by their index if repeated)."""
    if len(set(names)) == len(names):
        return list(names)
    return [f"{n}_{i}" for i, n in enumerate(names)]


class Expectation:
    """The analytical expectations of a plan, or of a randomized policy, under the mean link.

    Attributes
    ----------
    exact, approx : float
        Expected total AoI, exact and under the paper's P~1 approximation
        [slots]; for a randomized policy the mean over the orders simulated.
    exact_task, approx_task : ndarray, shape (N,)
        The same per task.
    orders : int or None
        Orders averaged (None: one plan, the values are exact).
    exact_se, approx_se : float
        Standard errors of the means over orders (NaN for one plan).
    by_order : dict of str to ndarray, optional
        Per order ``k``: ``exact`` and ``approx`` (K,), ``exact_task`` and
        ``approx_task`` (K, N).
    """

    def __init__(self, exact: float, approx: float, exact_task: Any, approx_task: Any,
                 orders: int | None = None, exact_se: float = math.nan,
                 approx_se: float = math.nan,
                 by_order: dict[str, NDArray[np.float64]] | None = None) -> None:
        self.exact = float(exact)
        self.approx = float(approx)
        self.exact_task = np.asarray(exact_task, dtype=float)
        self.approx_task = np.asarray(approx_task, dtype=float)
        self.orders = orders
        self.exact_se = float(exact_se)
        self.approx_se = float(approx_se)
        self.by_order = by_order


def expectation(plan: Plan) -> Expectation:
    """:class:`Expectation` of a plan (:func:`aoi_des.expected_total_aoi`)."""
    return Expectation(expected_total_aoi(plan, "exact"), expected_total_aoi(plan, "approx"),
                       expected_total_aoi(plan, "exact", per_task=True),
                       expected_total_aoi(plan, "approx", per_task=True))


def pool_expectation(orders: Sequence[OrderInfo]) -> Expectation:
    """:class:`Expectation` of a randomized policy: the mean over the orders simulated."""
    k = len(orders)
    by = {"exact": np.array([o.exact for o in orders], dtype=float),
          "approx": np.array([o.approx for o in orders], dtype=float),
          "exact_task": np.array([o.exact_task for o in orders], dtype=float).reshape(k, -1),
          "approx_task": np.array([o.approx_task for o in orders], dtype=float).reshape(k, -1)}

    def se(v: NDArray[np.float64]) -> float:
        return float(np.std(v, ddof=1) / math.sqrt(k)) if k >= 2 else math.nan

    def mean(v: NDArray[np.float64]) -> Any:
        return v.mean(axis=0) if k else np.full(v.shape[1:], math.nan)

    return Expectation(mean(by["exact"]), mean(by["approx"]), mean(by["exact_task"]),
                       mean(by["approx_task"]), k, se(by["exact"]), se(by["approx"]), by)


def _estimator_of(estimator: SampleEstimator, pooled: bool,
                  task_baselines: tuple[float, ...] | None, task: int | None
                  ) -> SampleEstimator:
    """The estimator of the total (``task`` None) or of one task's total: a plan's
    carries that task's all-success baseline; a pool's baselines are per order."""
    if task is None or pooled:
        return estimator
    return estimator.with_baseline(None if task_baselines is None
                                   else float(task_baselines[task]))


@dataclass(frozen=True)
class PolicyDraws:
    """One policy's replications ``0..n-1`` at one point, as the tables need them.

    Attributes
    ----------
    estimator : SampleEstimator
    total : ndarray of int64, shape (n,)
        Total AoI [slots].
    log_weight : ndarray, shape (n,)
    task : ndarray of int64, shape (n, N), optional
        Per-task totals [slots] (for the task table).
    task_baselines : tuple of float, optional
        A plan's per-task all-success totals.
    per_order : int, optional
        Replications per order of a randomized policy.
    orders : dict of int to OrderInfo, optional
        Its orders by index.
    """

    estimator: SampleEstimator
    total: NDArray[np.int64]
    log_weight: NDArray[np.float64]
    task: NDArray[np.int64] | None = None
    task_baselines: tuple[float, ...] | None = None
    per_order: int | None = None
    orders: Mapping[int, OrderInfo] | None = None

    @property
    def pooled(self) -> bool:
        """Whether the replications are grouped by order (a randomized policy)."""
        return self.per_order is not None

    def draws(self, task: int | None = None) -> Draws:
        """The total's (or one task's) :class:`~aoi_des.experiments.estimators.Draws`."""
        x = self.total if task is None else np.asarray(self.task)[:, task]
        return pool_draws(x, self.log_weight, self.per_order, self.orders, task)

    def estimator_of(self, task: int | None) -> SampleEstimator:
        return _estimator_of(self.estimator, self.pooled, self.task_baselines, task)

    def estimate(self, task: int | None = None) -> Estimate:
        """The estimate of the mean total (or task total) AoI [slots]."""
        return self.estimator_of(task).estimate(self.draws(task))

    def expectation(self) -> Expectation | None:
        """A pool's expectation over the orders of its replications (None for a plan)."""
        if not self.pooled or not len(self.total):
            return None
        k = (len(self.total) - 1) // int(self.per_order or 1) + 1
        infos = [(self.orders or {}).get(i) for i in range(k)]
        return pool_expectation([o for o in infos if o is not None]) \
            if all(o is not None for o in infos) else None

    def deviation(self, est: Estimate, expected: Expectation | None, which: str,
                  task: int | None = None) -> float:
        """``(mean - expected) / se``: for a pool, paired with each order's own value."""
        value = None if expected is None else (
            getattr(expected, which) if task is None
            else float(getattr(expected, f"{which}_task")[task]))
        if value is None or not math.isfinite(value) or est.n < 2:
            return math.nan
        if not self.pooled or expected is None or expected.by_order is None:
            return float(est.deviation_se(value))
        d = self.draws(task)
        assert d.cluster is not None
        per = expected.by_order[which] if task is None \
            else expected.by_order[f"{which}_task"][:, task]
        ref = per[d.cluster]
        base = None if d.baseline is None else d.baseline - ref
        e = self.estimator_of(task)(d.values - ref, d.log_weight, baseline=base,
                                    cluster=d.cluster)
        return float(e.deviation_se(0.0))


@dataclass(frozen=True)
class PolicySummary:
    """One policy's accumulators at one point (summary mode), as the tables need them.

    The interface of :class:`PolicyDraws`, computed from the accumulators of
    :mod:`aoi_des.experiments.summary` instead of per-replication rows.

    Attributes
    ----------
    estimator : SampleEstimator
    summary : JobSummary
        The total's and each task's accumulators.
    task_baselines : tuple of float, optional
    per_order : int, optional
    orders : dict of int to OrderInfo, optional
    pairs : dict of str to Quantity
        The paired differences ``this - other`` by the other policy.
    """

    estimator: SampleEstimator
    summary: JobSummary
    task_baselines: tuple[float, ...] | None = None
    per_order: int | None = None
    orders: Mapping[int, OrderInfo] | None = None
    pairs: Mapping[Any, Quantity] = dataclasses.field(default_factory=dict)

    @property
    def pooled(self) -> bool:
        return self.per_order is not None

    @property
    def n(self) -> int:
        return self.summary.n

    def quantity(self, task: int | None = None) -> Quantity:
        return self.summary.total if task is None else self.summary.tasks[task]

    def estimator_of(self, task: int | None) -> SampleEstimator:
        return _estimator_of(self.estimator, self.pooled, self.task_baselines, task)

    def estimate(self, task: int | None = None) -> Estimate:
        """The estimate of the mean total (or task total) AoI [slots]."""
        return summary_estimate(self.estimator_of(task), self.quantity(task))

    def expectation(self) -> Expectation | None:
        """A pool's expectation over the orders of its replications (None for a plan)."""
        if not self.pooled or not self.n:
            return None
        k = (self.n - 1) // int(self.per_order or 1) + 1
        infos = [(self.orders or {}).get(i) for i in range(k)]
        return pool_expectation([o for o in infos if o is not None]) \
            if all(o is not None for o in infos) else None

    def deviation(self, est: Estimate, expected: Expectation | None, which: str,
                  task: int | None = None) -> float:
        """``(mean - expected) / se``: for a pool, paired with each order's own value."""
        value = _expected_value(expected, which, task)
        if value is None or not math.isfinite(value) or est.n < 2:
            return math.nan
        if not self.pooled or expected is None or expected.by_order is None:
            return float(est.deviation_se(value))
        per = expected.by_order[which] if task is None \
            else expected.by_order[f"{which}_task"][:, task]
        q = self.quantity(task)
        means = q.order_means() + q.shift
        e = means_estimate(means - per[:means.size], q.n, self.estimator.confidence)
        return float(e.deviation_se(0.0))

    def difference(self, other: PolicySummary, name: Any) -> Estimate:
        """``E[this] - E[other]`` from the accumulated pairs (``name``: the other's key)."""
        if self.pooled and other.pooled and self.per_order != other.per_order:
            raise SimulationError("replications_per_order", (self.per_order, other.per_order),
                                  "paired pools need the same replications per order")
        if self.estimator.name != other.estimator.name:
            raise SimulationError("estimator", f"{self.estimator.name}/{other.estimator.name}",
                                  "paired replications must be sampled under one estimator")
        return summary_difference(self.estimator, self.pairs.get(name, Quantity()))


def _expected_value(expected: Expectation | None, which: str, task: int | None
                    ) -> float | None:
    if expected is None:
        return None
    return getattr(expected, which) if task is None \
        else float(getattr(expected, f"{which}_task")[task])


Tables = PolicyDraws | PolicySummary
"""What the table functions read: one policy's rows or its accumulators."""


def replications_table(results: Mapping[str, ChunkResult], task_names: Sequence[str],
                       per_order: Mapping[str, int | None] | None = None) -> pd.DataFrame:
    """One row per replication and policy (columns in the module docstring).

    Compact columns (about 80 bytes per replication with N = 5): the AoI
    totals need int64, the peaks (``<= T + A(0)``) and the update counts fit
    int32; the policy is categorical. ``per_order`` gives the replications
    per order of the randomized policies: their rows get the ``order`` they
    ran (missing for the others).
    """
    per_order = per_order or {}
    pooled = any(v is not None for v in per_order.values())
    names = task_columns(task_names)
    policies = pd.CategoricalDtype(list(results))
    frames = []
    for code, (name, res) in enumerate(results.items()):
        cols: dict[str, Any] = {
            "policy": pd.Categorical.from_codes(np.full(len(res), code, dtype=np.int8),
                                                dtype=policies),
            "replication": res.replication, "total_aoi": res.total_aoi}
        for k, tn in enumerate(names):
            cols[f"task_aoi_{tn}"] = res.task_aoi[:, k]
        peak = res.peak_aoi.astype(np.int32, copy=False) if res.peak_aoi.size and \
            res.peak_aoi.max() < 2**31 else res.peak_aoi
        for k, tn in enumerate(names):
            cols[f"peak_aoi_{tn}"] = peak[:, k]
        cols.update(attempted=res.attempted.astype(np.int32, copy=False),
                    successful=res.successful.astype(np.int32, copy=False),
                    delivered=res.delivered.astype(np.int32, copy=False),
                    log_weight=res.log_weight)
        if pooled:
            m = per_order.get(name)
            cols["order"] = pd.array(res.replication // m if m else [None] * len(res),
                                     dtype="Int64")
        frames.append(pd.DataFrame(cols, copy=False))
    if not frames:
        return pd.DataFrame(columns=["policy", "replication", "total_aoi"])
    return frames[0] if len(frames) == 1 else pd.concat(frames, ignore_index=True)


def _expected_columns(expected: Expectation | None) -> dict[str, Any]:
    return {"expected_exact": math.nan if expected is None else expected.exact,
            "expected_approx": math.nan if expected is None else expected.approx,
            "expected_exact_se": math.nan if expected is None else expected.exact_se,
            "expected_approx_se": math.nan if expected is None else expected.approx_se}


def summary_row(policy: str, draws: Tables, expected: Expectation | None,
                target_met: bool | None = None) -> dict[str, Any]:
    """The summary row of one policy from its replications (total AoI [slots]).

    For a randomized policy ``expected`` defaults to the mean over its orders.
    """
    expected = draws.expectation() or expected if draws.pooled else expected
    est = draws.estimate()
    return {"policy": policy, **est.record(), "target_met": target_met,
            **_expected_columns(expected),
            "dev_exact_se": draws.deviation(est, expected, "exact"),
            "dev_approx_se": draws.deviation(est, expected, "approx")}


def task_summary_rows(policy: str, draws: Tables, task_names: Sequence[str],
                      expected: Expectation | None) -> list[dict[str, Any]]:
    """One row per task of one policy from its (n, N) per-task totals [slots]."""
    expected = draws.expectation() or expected if draws.pooled else expected
    rows = []
    for k, tn in enumerate(task_names):
        est = draws.estimate(k)
        ex = None if expected is None else float(expected.exact_task[k])
        ap = None if expected is None else float(expected.approx_task[k])
        rows.append({"policy": policy, "task": tn, **est.record(),
                     "expected_exact": math.nan if ex is None else ex,
                     "expected_approx": math.nan if ap is None else ap,
                     "dev_exact_se": draws.deviation(est, expected, "exact", k),
                     "dev_approx_se": draws.deviation(est, expected, "approx", k)})
    return rows


def paired_record(d: Estimate) -> dict[str, Any]:
    """``diff_*`` columns of a paired difference (:meth:`SampleEstimator.difference`)."""
    return {"diff_n": d.n, "diff_mean": d.mean, "diff_std": d.std, "diff_se": d.se,
            "diff_ci_low": d.ci_low, "diff_ci_high": d.ci_high, "confidence": d.confidence,
            "estimator": d.estimator, "diff_orders": d.clusters}


def paired_difference(a: Tables, b: Tables, name: Any = None) -> Estimate:
    """``E[a] - E[b]`` from the common replication indices (clustered by a pool's orders).

    Two pools cluster on their shared order index ``r // m`` (the same
    ``m``): the pair of orders of one index is one cluster. Accumulators
    (:class:`PolicySummary`) give the pair accumulated under ``b``'s key ``name``.
    """
    if isinstance(a, PolicySummary) or isinstance(b, PolicySummary):
        if not (isinstance(a, PolicySummary) and isinstance(b, PolicySummary)):
            raise SimulationError("draws", type(b).__name__, "pairs rows with rows, "
                                  "accumulators with accumulators")
        return a.difference(b, name)
    n = min(len(a.total), len(b.total))
    da, db = a.draws(), b.draws()
    if a.pooled and b.pooled and a.per_order != b.per_order:
        raise SimulationError("replications_per_order", (a.per_order, b.per_order),
                              "paired pools need the same replications per order")
    cluster = da.cluster if da.cluster is not None else db.cluster
    return a.estimator.difference(b.estimator, da.values, da.log_weight, db.values,
                                  db.log_weight, baseline_a=da.baseline, baseline_b=db.baseline,
                                  cluster=None if cluster is None else cluster[:n])


def paired_rows(draws: Mapping[str, Tables]) -> list[dict[str, Any]]:
    """Every pair of policies ``(a, b)``, ``a`` before ``b`` in the given order."""
    names = list(draws)
    out = []
    for i, a in enumerate(names):
        for b in names[i + 1:]:
            d = paired_difference(draws[a], draws[b], b)
            out.append({"policy_a": a, "policy_b": b, **paired_record(d)})
    return out

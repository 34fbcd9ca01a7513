"""Result tables: one schema for ``simulate``, campaign summaries and exports.

The same quantity has the same column name wherever it appears:

Per replication (``simulate(...).replications``, ``campaign export``)
    ``policy``, ``replication``, ``total_aoi`` [slots], ``task_aoi_<task>``
    and ``peak_aoi_<task>`` per task [slots] (task columns named after the
    scenario's task names), ``attempted``, ``successful``, ``delivered``,
    ``log_weight`` (the replication's log likelihood ratio under importance
    sampling, 0 under naive sampling: the rows of an importance-sampled run
    are drawn under the tilted measure); campaign exports add ``point`` and
    the grid columns first and ``engine`` last.
Summary, one row per policy (``simulate(...).summary``, ``campaign summary``)
    ``policy``, ``replications``, ``mean``, ``std``, ``se``, ``ci_low``,
    ``ci_high``, ``half_width``, ``relative_half_width``, ``confidence``
    (of the mean total AoI [slots]; NaN bounds when there is no interval),
    ``estimator``, ``events``, ``effective_sample_size``, ``reliable``,
    ``note`` (:mod:`aoi_des.experiments.estimators`), ``target_met``, ``expected_exact``,
    ``expected_approx`` (analytical, under the mean link [slots]),
    ``dev_exact_se``, ``dev_approx_se`` ((mean - expected) / se);
    campaign summaries add ``point``, the grid columns, ``status``, plan
    figures, the paired difference against a reference policy
    (``reference``, ``diff_*`` as below) and ``error``.
Per task (``task_summary``)
    ``policy``, ``task`` (its name), then the summary's statistic columns.
Paired differences (``paired``, ``campaign paired``)
    ``policy_a``, ``policy_b``, ``diff_n``, ``diff_mean``, ``diff_std``,
    ``diff_se``, ``diff_ci_low``, ``diff_ci_high``, ``confidence``,
    ``estimator``: the mean of ``a - b`` over the common replication
    indices [slots].
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import pandas as pd

from aoi_des.engines.chunk import ChunkResult
from aoi_des.experiments.estimators import SampleEstimator
from aoi_des.experiments.stats import Estimate
from aoi_des.planning.expected import expected_total_aoi
from aoi_des.planning.schedule import Plan

__all__ = ["PAIRED_COLUMNS", "STAT_COLUMNS", "SUMMARY_COLUMNS", "Expectation", "expectation",
           "paired_rows", "replications_table", "summary_row", "task_columns",
           "task_summary_rows"]

STAT_COLUMNS = ["replications", "mean", "std", "se", "ci_low", "ci_high", "half_width",
                "relative_half_width", "confidence", "estimator", "events",
                "effective_sample_size", "reliable", "note"]
SUMMARY_COLUMNS = ["policy", *STAT_COLUMNS, "target_met", "expected_exact", "expected_approx",
                   "dev_exact_se", "dev_approx_se"]
PAIRED_COLUMNS = ["policy_a", "policy_b", "diff_n", "diff_mean", "diff_std", "diff_se",
                  "diff_ci_low", "diff_ci_high", "confidence", "estimator"]


def task_columns(names: Sequence[str]) -> list[str]:
    """Column suffixes of the tasks: their names (made unique by their index if repeated)."""
    if len(set(names)) == len(names):
        return list(names)
    return [f"{n}_{i}" for i, n in enumerate(names)]


class Expectation:
    """The analytical expectations of a plan under the mean link [slots].

    Attributes
    ----------
    exact, approx : float
        Expected total AoI, exact and under the paper's P~1 approximation.
    exact_task, approx_task : ndarray, shape (N,)
        The same per task.
    """

    def __init__(self, exact: float, approx: float, exact_task: Any, approx_task: Any) -> None:
        self.exact = float(exact)
        self.approx = float(approx)
        self.exact_task = np.asarray(exact_task, dtype=float)
        self.approx_task = np.asarray(approx_task, dtype=float)


def expectation(plan: Plan) -> Expectation:
    """:class:`Expectation` of a plan (:func:`aoi_des.expected_total_aoi`)."""
    return Expectation(expected_total_aoi(plan, "exact"), expected_total_aoi(plan, "approx"),
                       expected_total_aoi(plan, "exact", per_task=True),
                       expected_total_aoi(plan, "approx", per_task=True))


def replications_table(results: Mapping[str, ChunkResult], task_names: Sequence[str]
                       ) -> pd.DataFrame:
    """One row per replication and policy (columns in the module docstring).

    Compact columns (about 80 bytes per replication with N = 5): the AoI
    totals need int64, the peaks (``<= T + A(0)``) and the update counts fit
    int32; the policy is categorical.
    """
    names = task_columns(task_names)
    policies = pd.CategoricalDtype(list(results))
    frames = []
    for code, res in enumerate(results.values()):
        cols: dict[str, Any] = {
            "policy": pd.Categorical.from_codes(np.full(len(res), code, dtype=np.int8),
                                                dtype=policies),
            "replication": res.replication, "total_aoi": res.total_aoi}
        for k, tn in enumerate(names):
            cols[f"task_aoi_{tn}"] = res.task_aoi[:, k]
        peak = res.peak_aoi.astype(np.int32) if res.peak_aoi.size and \
            res.peak_aoi.max() < 2**31 else res.peak_aoi
        for k, tn in enumerate(names):
            cols[f"peak_aoi_{tn}"] = peak[:, k]
        cols.update(attempted=res.attempted.astype(np.int32),
                    successful=res.successful.astype(np.int32),
                    delivered=res.delivered.astype(np.int32), log_weight=res.log_weight)
        frames.append(pd.DataFrame(cols, copy=False))
    if not frames:
        return pd.DataFrame(columns=["policy", "replication", "total_aoi"])
    return frames[0] if len(frames) == 1 else pd.concat(frames, ignore_index=True)


def _dev(est: Any, expected: float | None) -> float:
    if expected is None or not math.isfinite(expected) or est.n < 2:
        return math.nan
    return float(est.deviation_se(expected))


def summary_row(policy: str, est: Estimate, expected: Expectation | None,
                target_met: bool | None = None) -> dict[str, Any]:
    """The summary row of one policy from the estimate of its mean total AoI [slots]."""
    ex = expected.exact if expected is not None else None
    ap = expected.approx if expected is not None else None
    return {"policy": policy, **est.record(), "target_met": target_met,
            "expected_exact": math.nan if ex is None else ex,
            "expected_approx": math.nan if ap is None else ap,
            "dev_exact_se": _dev(est, ex), "dev_approx_se": _dev(est, ap)}


def task_summary_rows(policy: str, task_aoi: Any, log_weight: Any, task_names: Sequence[str],
                      expected: Expectation | None, estimator: SampleEstimator,
                      task_baselines: Sequence[float] | None) -> list[dict[str, Any]]:
    """One row per task of one policy from its (R, N) per-task totals [slots].

    ``task_baselines`` are the tasks' all-success totals (the control variate
    of the importance estimator; None under a stochastic link).
    """
    rows = []
    x = np.asarray(task_aoi)
    for k, tn in enumerate(task_names):
        est_k = estimator.with_baseline(None if task_baselines is None
                                        else float(task_baselines[k]))
        est = est_k(x[:, k] if x.size else np.zeros(0, dtype=np.int64), log_weight)
        ex = float(expected.exact_task[k]) if expected is not None else None
        ap = float(expected.approx_task[k]) if expected is not None else None
        rows.append({"policy": policy, "task": tn, **est.record(),
                     "expected_exact": math.nan if ex is None else ex,
                     "expected_approx": math.nan if ap is None else ap,
                     "dev_exact_se": _dev(est, ex), "dev_approx_se": _dev(est, ap)})
    return rows


def paired_record(d: Estimate) -> dict[str, Any]:
    """``diff_*`` columns of a paired difference (:meth:`SampleEstimator.difference`)."""
    return {"diff_n": d.n, "diff_mean": d.mean, "diff_std": d.std, "diff_se": d.se,
            "diff_ci_low": d.ci_low, "diff_ci_high": d.ci_high, "confidence": d.confidence,
            "estimator": d.estimator}


def paired_rows(samples: Mapping[str, tuple[Any, Any]],
                estimators: Mapping[str, SampleEstimator]) -> list[dict[str, Any]]:
    """Every pair of policies ``(a, b)``, ``a`` before ``b`` in the given order.

    ``samples[p]`` is ``(total_aoi, log_weight)`` of policy ``p``.
    """
    names = list(samples)
    out = []
    for i, a in enumerate(names):
        for b in names[i + 1:]:
            (xa, wa), (xb, wb) = samples[a], samples[b]
            d = estimators[a].difference(estimators[b], xa, wa, xb, wb)
            out.append({"policy_a": a, "policy_b": b, **paired_record(d)})
    return out

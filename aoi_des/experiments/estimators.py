"""Estimators of expected AoI: naive sampling and importance sampling, with diagnostics.

Both estimate ``E[X]`` for a per-replication total ``X`` (the total AoI of a
policy, or of one task) and report how much the sample says about the
failed updates that make ``X`` vary.

``naive``
    The sample mean of ``X`` and its t-interval (:func:`~aoi_des.experiments.stats.estimate`).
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
    exactly from the plan's failure probabilities), naive sampling otherwise
    and always under the stochastic links (:func:`choose`).

Diagnostics (documented thresholds)
-----------------------------------
``events`` counts the replications whose total differs from ``X0`` -- the
only ones that carry information about the failures. For importance
sampling, ``effective_sample_size`` is ``(sum w)^2 / sum w^2`` over them.
An interval is flagged unreliable when fewer than :data:`MIN_EVENTS`
events (or an effective sample size below it) were seen, or when every
replication gave the same value (then there is no interval at all). The
sequential stopping rule requires a reliable interval as well as the
precision (:class:`~aoi_des.experiments.stats.Replications`).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Hashable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from aoi_des.engines.chunk import compiled
from aoi_des.engines.importance import DEFAULT_TARGET, Tilt
from aoi_des.engines.vectorized import CompiledPlan, all_success, plan_tilt, relevant_cycles
from aoi_des.errors import SimulationError, choice_error
from aoi_des.experiments.stats import Estimate, estimate
from aoi_des.planning.schedule import Plan

__all__ = ["AUTO_EVENTS", "ESTIMATORS", "MIN_EVENTS", "SampleEstimator", "Sampling", "choose",
           "expected_events", "sampling_for"]

ESTIMATORS = ("auto", "naive", "importance")
"""Estimator names (``auto``: see :func:`choose`)."""

#: Fewest events (or effective sample size) for an interval to count as reliable.
MIN_EVENTS = 30
#: ``auto`` picks importance sampling below this many expected naive events.
AUTO_EVENTS = 100


def expected_events(failure: NDArray[np.float64], relevant: NDArray[np.bool_],
                    replications: int) -> float:
    """Expected replications with at least one failed update among ``replications``.

    ``n (1 - prod_i (1 - q_i))`` over the cycles whose outcome matters.
    """
    q = np.asarray(failure, dtype=float)[np.asarray(relevant, dtype=bool)]
    p_none = float(np.exp(np.sum(np.log1p(-np.minimum(q, 1.0 - 1e-300)))))
    return replications * (1.0 - p_none)


def choose(estimator: str, link: str, expected: float) -> str:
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
    """
    if estimator not in ESTIMATORS:
        raise choice_error(SimulationError, "estimator", estimator, ESTIMATORS, "estimator")
    if estimator == "importance" and link != "mean":
        raise SimulationError("estimator", estimator, f"importance sampling needs the 'mean' "
                              f"link (with link={link!r} every replication varies: use "
                              "the naive estimator)")
    if estimator == "auto":
        return "importance" if link == "mean" and expected < AUTO_EVENTS else "naive"
    return estimator


@dataclass(frozen=True)
class SampleEstimator:
    """How the per-replication totals of one plan are turned into an estimate.

    Attributes
    ----------
    name : {"naive", "importance"}
    baseline : float or None
        The all-success total ``X0`` [slots] (None under a stochastic link).
    confidence : float
        Two-sided level of the intervals.
    """

    name: str
    baseline: float | None
    confidence: float = 0.95

    def with_baseline(self, baseline: float | None) -> SampleEstimator:
        """The same estimator for another quantity (one task's total) with its ``X0``."""
        return dataclasses.replace(self, baseline=baseline)

    def __call__(self, values: NDArray[np.int64], log_weight: NDArray[np.float64] | None = None
                 ) -> Estimate:
        """The estimate of ``E[X]`` from replications ``X`` (and their log-weights)."""
        x = np.asarray(values)
        events = None if self.baseline is None else int(np.count_nonzero(x != self.baseline))
        if self.name == "naive":
            return _flag(dataclasses.replace(estimate(x, self.confidence), events=events))
        if self.baseline is None or log_weight is None:
            raise SimulationError("estimator", self.name, "needs the all-success total and "
                                  "the replications' log-weights")
        w = np.exp(np.asarray(log_weight, dtype=float))
        d = x.astype(np.int64) - np.int64(self.baseline) if x.dtype.kind in "iu" \
            else x - self.baseline
        e = estimate(w * d, self.confidence)
        on = d != 0
        sw, sw2 = float(w[on].sum()), float(np.square(w[on]).sum())
        ess = sw * sw / sw2 if sw2 > 0 else 0.0
        x0 = float(self.baseline)
        shifted = dataclasses.replace(
            e, mean=e.mean + x0, ci_low=e.ci_low + x0, ci_high=e.ci_high + x0,
            estimator="importance", events=events, effective_sample_size=ess)
        return _flag(shifted)

    def difference(self, other: SampleEstimator, a: NDArray[np.int64], wa: NDArray[np.float64]
                   | None, b: NDArray[np.int64], wb: NDArray[np.float64] | None) -> Estimate:
        """The estimate of ``E[X_a] - E[X_b]`` from paired replications (same indices).

        Naive: the mean of ``a - b``. Importance: ``(X0_a - X0_b) +
        mean(W_a (a - X0_a) - W_b (b - X0_b))`` (each policy has its own tilt).
        """
        n = min(len(a), len(b))
        a, b = np.asarray(a)[:n], np.asarray(b)[:n]
        if self.name != other.name:
            raise SimulationError("estimator", f"{self.name}/{other.name}", "paired "
                                  "replications must be sampled under one estimator")
        if self.name == "naive":
            diff = a.astype(np.int64) - b.astype(np.int64) \
                if a.dtype.kind in "iu" and b.dtype.kind in "iu" else a - b
            return dataclasses.replace(estimate(diff, self.confidence),
                                       estimator="naive")
        if self.baseline is None or other.baseline is None or wa is None or wb is None:
            raise SimulationError("estimator", "importance", "needs the all-success totals "
                                  "and the log-weights")
        ya = np.exp(np.asarray(wa)[:n]) * (a - self.baseline)
        yb = np.exp(np.asarray(wb)[:n]) * (b - other.baseline)
        e = estimate(ya - yb, self.confidence)
        shift = float(self.baseline) - float(other.baseline)
        return dataclasses.replace(e, mean=e.mean + shift, ci_low=e.ci_low + shift,
                                   ci_high=e.ci_high + shift, estimator="importance")


def _flag(e: Estimate) -> Estimate:
    """Mark an estimate unreliable when its sample says too little about the failures."""
    if not e.reliable:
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
    """How one plan's replications are drawn and estimated.

    Attributes
    ----------
    estimator : SampleEstimator
        For the total AoI (its ``baseline`` is the all-success total).
    tilt : Tilt or None
        The importance-sampling measure (None: naive sampling).
    task_baselines : tuple of float or None
        Each task's all-success total [slots] (None under a stochastic link).
    expected_events : float or None
        Expected naive events at the first checkpoint (None under a stochastic link).
    """

    estimator: SampleEstimator
    tilt: Tilt | None
    task_baselines: tuple[float, ...] | None
    expected_events: float | None

    def record(self) -> dict[str, Any]:
        """The sampling as plain values (result metadata, the campaign store)."""
        rec: dict[str, Any] = {"estimator": self.estimator.name,
                               "all_success_total": self.estimator.baseline,
                               "all_success_task": None if self.task_baselines is None
                               else list(self.task_baselines),
                               "expected_naive_events": self.expected_events}
        if self.tilt is not None:
            rec.update(tilt_target=self.tilt.target, tilt_factor=self.tilt.factor,
                       tilted_failures_per_replication=self.tilt.expected_failures())
        return rec


def sampling_for(works: Mapping[Any, Plan | CompiledPlan], estimator: str, link: str,
                 first_checkpoint: int, confidence: float = 0.95,
                 tilt_target: float | None = None) -> dict[Hashable, Sampling]:
    """The sampling of each plan of one parameter point (they share replications).

    One estimator serves all of them (their paired differences need it):
    ``auto`` picks importance sampling when any plan expects fewer than
    :data:`AUTO_EVENTS` naive events at ``first_checkpoint``.
    """
    target = DEFAULT_TARGET if tilt_target is None else tilt_target
    info: dict[Hashable, tuple[Any, ...]] = {}
    for key, work in works.items():
        if link != "mean":
            info[key] = (None, None, None, None)
            continue
        cp = compiled(work)
        base = all_success(cp)
        tilt = plan_tilt(cp, target)
        expected = expected_events(tilt.failure, relevant_cycles(cp), first_checkpoint)
        info[key] = (float(base.total_aoi[0]), tuple(float(x) for x in base.task_aoi[0]),
                     tilt, expected)
    least = min((v[3] for v in info.values() if v[3] is not None), default=math.inf)
    name = choose(estimator, link, least)
    return {key: Sampling(SampleEstimator(name, v[0], confidence),
                          v[2] if name == "importance" else None, v[1], v[3])
            for key, v in info.items()}

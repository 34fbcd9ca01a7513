"""Estimates and paired differences: the one interval arithmetic of the package.

Every Monte Carlo figure of aoi-des -- ``simulate``, a campaign's summary,
the benchmark -- comes from these functions, so the same sample gives the
same mean, interval and stopping point wherever it is summarized.

Intervals
---------
:func:`estimate` gives the sample mean, the sample standard deviation
(``ddof = 1``) and a two-sided interval for the mean that corrects the
Student-t interval for the skewness of the sample (Hall's transformation,
below); :func:`paired_difference` the same for ``a - b`` over paired
replications (common random numbers: replication ``r`` of every policy
reads the same streams). :func:`cluster_estimate` is the interval of grouped
replications -- those of a randomized policy share their task order in
groups (:mod:`aoi_des.engines.pool`), so they are not independent: the
mean of the ``K`` group means, with the plain t-interval of those means
(``K - 1`` degrees of freedom; ``K`` is small, and a skewness estimated
from a few means would add noise, not accuracy). Its variance estimate
contains the spread over orders and over outcomes together; it is unbiased
for any group sizes, and the groups of one run differ in size only in the
last one. The t quantile is :func:`scipy.special.stdtrit`, the inverse of
Student's t distribution function, the same numbers as
``scipy.stats.t.ppf`` without the cost of importing ``scipy.stats``.

The skewness-corrected interval (Hall 1992)
-------------------------------------------
The totals of a policy are right-skewed: most replications see no failed
update, a few see one and pay for it, and importance-sampling scores
``W (X - X0)`` are skewed further by their weights (skewness 1.3 to 14 in
the regimes measured below). The studentized mean ``T = sqrt(n) (mean -
mu) / s`` of a skewed sample is itself skewed, to first order ``T ~ Z -
gamma (2 Z^2 + 1) / (6 sqrt(n))`` (its Edgeworth expansion), so the
symmetric t-interval misses the mean on one side more often than on the
other and covers less than its level: measured on the near-far layout
(``layout.family = "near-far"``, ``layout.seed = 74``) at ``p_th = 0.999``
with 500 replications, 93.5% of 10000 seeds, 554 of its 651 misses above the
interval (Hall's: 95.5%, 224 below and 230
above). Hall's transformation removes that term:

    ``g(x) = x + gamma x^2 / 3 + gamma^2 x^3 / 27 + gamma / (6 n)``,

with ``gamma`` the sample skewness ``m3 / s^3`` (``m3 = sum (x - mean)^3 /
n``), makes ``sqrt(n) g((mean - mu) / s)`` normal to ``O(1/n)``. ``g`` is
monotone (``g'(x) = (1 + gamma x / 3)^2``) and inverted in closed form,
``g^-1(y) = (3 / gamma) (cbrt(1 + gamma (y - gamma / (6 n))) - 1)``, so the
interval is

    ``[mean - s g^-1(t / sqrt(n)), mean - s g^-1(-t / sqrt(n))]``

with ``t = t_{(1+c)/2, n-1}``: exactly the t-interval when ``gamma = 0``,
shifted towards the long tail and widened on its side otherwise (to first
order, both bounds move up by ``s gamma (2 t^2 + 1) / (6 n)``, Johnson's
correction). ``half_width`` is half the interval's length. Fewer than three
values, or a skewness that is not finite, give the t-interval.

Why this interval (measured with ``tests/data/interval_coverage.py``: the
exact expectation of the dp plan, ``expected_total_aoi(plan, "exact")``,
against the 95% interval of 2000-10000 seeded runs per regime; the table is
in :mod:`aoi_des.experiments.stats.estimators`): Hall's interval covered
94.6-95.8% in each of the 27 regimes whose reliability rule
(:func:`~aoi_des.experiments.stats.estimators.flag`) holds, from 200
replications up, its misses balanced between the two sides; the
t-interval covered 93.0-95.4% in the same runs, its misses mostly above
(near-far, ``p_th = 0.999``, 500 replications: 93.5% against 95.5%). A
studentized bootstrap would need the replications themselves, and the
summary mode (:mod:`aoi_des.experiments.stats.accumulators`) keeps only
moments: Hall's interval needs the third one, which the accumulators keep
exactly (integers) or merge pairwise (floats), so rows and accumulators
give the same interval.

References
----------
.. [1] P. Hall, "On the removal of skewness by transformation", Journal of
   the Royal Statistical Society B 54(1), 1992, pp. 221-228.
.. [2] N. J. Johnson, "Modified t tests and confidence intervals for
   asymmetrical populations", Journal of the American Statistical
   Association 73(363), 1978, pp. 536-544.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.special import stdtrit

from aoi_des.errors import SimulationError

__all__ = ["Estimate", "cluster_estimate", "estimate", "hall_bounds", "means_estimate",
           "moments_estimate", "paired_difference", "skewness", "t_quantile"]


def t_quantile(confidence: float, n: int) -> float:
    """Two-sided Student-t factor ``t_{(1 + confidence)/2, n - 1}`` [-] (``n >= 2``)."""
    return float(stdtrit(n - 1, 0.5 + confidence / 2.0))


@dataclass(frozen=True)
class Estimate:
    """Sample mean with its skewness-corrected t confidence interval (module docstring).

    Attributes
    ----------
    n : int
        Sample size.
    mean, std : float
        Sample mean and standard deviation (``ddof=1``; NaN when ``n < 2``).
    se : float
        Standard error ``std / sqrt(n)``.
    ci_low, ci_high : float
        The interval's bounds (Hall's, module docstring; ``mean -+ half_width``
        when the sample is not skewed).
    half_width : float
        ``(ci_high - ci_low) / 2``: ``t_{(1+confidence)/2, n-1} se`` when the
        sample is not skewed.
    confidence : float
        Two-sided level of the interval.
    estimator : str
        ``"naive"`` or ``"importance"`` (:mod:`aoi_des.experiments.estimators`).
    events : int or None
        Replications that carry information about the rare event: those
        whose total differs from the all-success total (None: every one).
    effective_sample_size : float or None
        ``(sum w)^2 / sum w^2`` over those replications, for importance
        sampling (None for naive sampling).
    reliable : bool
        Whether the interval can be trusted (see ``note`` when not).
    note : str
        Why the interval is flagged, in words ("" when reliable).
    clusters : int or None
        Groups of replications the interval was computed from (the orders of
        a randomized policy, :func:`cluster_estimate`); None: independent
        replications.
    skewness : float or None
        The sample skewness ``m3 / s^3`` the interval was corrected with
        (None: not known, the plain t-interval).
    """

    n: int
    mean: float
    std: float
    se: float
    ci_low: float
    ci_high: float
    half_width: float
    confidence: float = 0.95
    estimator: str = "naive"
    events: int | None = None
    effective_sample_size: float | None = None
    reliable: bool = True
    note: str = ""
    clusters: int | None = None
    skewness: float | None = None

    @property
    def relative_half_width(self) -> float:
        """``half_width / |mean|`` (inf when the mean is 0 and the width is not)."""
        if self.mean == 0:
            return math.inf if self.half_width != 0 else 0.0
        return abs(self.half_width / self.mean)

    def deviation_se(self, expected: float) -> float:
        """``(mean - expected) / se``; 0 or +-inf when ``se == 0``."""
        diff = self.mean - expected
        if self.se > 0:
            return diff / self.se
        if abs(diff) <= 1e-9 * max(1.0, abs(expected)):
            return 0.0
        return math.copysign(math.inf, diff)

    def record(self) -> dict[str, Any]:
        """The columns of a summary table: ``replications``, ``mean``, ..., ``note``."""
        return {"replications": self.n, "mean": self.mean, "std": self.std, "se": self.se,
                "ci_low": self.ci_low, "ci_high": self.ci_high,
                "half_width": self.half_width, "relative_half_width": self.relative_half_width,
                "confidence": self.confidence, "estimator": self.estimator,
                "events": self.events, "effective_sample_size": self.effective_sample_size,
                "reliable": self.reliable, "note": self.note, "orders": self.clusters}


def _check_confidence(confidence: float) -> float:
    if isinstance(confidence, bool) or not isinstance(confidence, int | float) \
            or not 0.0 < confidence < 1.0:
        raise SimulationError("confidence", confidence, "must be in (0, 1)")
    return float(confidence)


def skewness(n: int, m2: float, m3: float) -> float:
    """Sample skewness ``gamma = (m3 / n) / s^3`` with ``s^2 = m2 / (n - 1)`` [-].

    ``m2``, ``m3``: the sums of squared and cubed deviations from the mean.
    NaN for ``n < 3`` or ``m2 <= 0`` (no skewness to correct for).
    """
    if n < 3 or not m2 > 0.0 or not math.isfinite(m3):
        return math.nan
    s = math.sqrt(m2 / (n - 1))
    return (m3 / n) / (s * s * s)


def _hall_inverse(y: float, gamma: float, n: int) -> float:
    """``g^-1(y)`` of Hall's transformation (module docstring).

    ``cbrt(1 + u) - 1`` as ``u / (a^2 + a + 1)`` with ``a = cbrt(1 + u)``:
    no cancellation for a small ``gamma``, and ``y - gamma / (6 n)`` itself at
    ``gamma = 0``.
    """
    v = y - gamma / (6.0 * n)
    u = gamma * v
    a = math.copysign(abs(1.0 + u) ** (1.0 / 3.0), 1.0 + u)
    return 3.0 * v / (a * a + a + 1.0)


def hall_bounds(n: int, mean: float, std: float, gamma: float, confidence: float = 0.95
                ) -> tuple[float, float]:
    """Hall's skewness-corrected interval for the mean (module docstring).

    Parameters
    ----------
    n : int
        Sample size, ``>= 2``.
    mean, std : float
        Sample mean and standard deviation (``ddof = 1``), in the sample's unit.
    gamma : float
        Sample skewness (:func:`skewness`); not finite: the t-interval.
    confidence : float
        Two-sided level, in (0, 1).

    Returns
    -------
    (float, float)
        The interval's bounds, in the sample's unit.
    """
    t = t_quantile(confidence, n)
    if not math.isfinite(gamma) or gamma == 0.0:
        hw = t * std / math.sqrt(n)
        return mean - hw, mean + hw
    r = t / math.sqrt(n)
    return (mean - std * _hall_inverse(r, gamma, n), mean - std * _hall_inverse(-r, gamma, n))


def estimate(values: Any, confidence: float = 0.95) -> Estimate:
    """Mean, standard deviation and skewness-corrected t CI of a sample (module docstring).

    Parameters
    ----------
    values : array_like, shape (n,)
        The sample (e.g. per-replication total AoI [slots]).
    confidence : float
        Two-sided level of the interval, in (0, 1).

    Returns
    -------
    Estimate
        NaN spread and interval for fewer than two values. A sample whose
        values are all equal has no interval either (NaN bounds, flagged
        unreliable): a zero-width interval is never presented as one.
    """
    confidence = _check_confidence(confidence)
    a = np.asarray(values)
    if a.dtype != np.float64:
        return _own_estimate(a.astype(np.float64).reshape(-1), confidence)
    x = a.reshape(-1)  # the caller's floats: left as they are
    n = int(x.size)
    mean = float(np.mean(x)) if n else math.nan
    std = float(np.std(x, ddof=1)) if n >= 2 else math.nan
    gamma = math.nan
    if n >= 3:
        d = x - mean
        gamma = skewness(n, float(np.sum(d * d)), float(np.sum(d * d * d)))  # as FloatMoments
    return moments_estimate(n, mean, std, confidence, gamma)


#: Deviations summed per piece by :func:`_power_sum` (8 Ki floats: 64 KiB temporaries; at
#: least numpy's pairwise block of 128, below which it does not halve).
_PIECE = 1 << 13


def _power_sum(d: NDArray[np.float64], power: int, start: int, n: int) -> float:
    """``np.sum(p * p)`` (``power`` 2) or ``np.sum(p * p * p)`` (3) of ``p = d[start:start + n]``,
    bit for bit, without the array of powers.

    numpy sums a contiguous float64 array pairwise: it halves a run longer
    than 128 at a multiple of 8 below its middle and adds the halves' sums.
    Halving the same way down to pieces of at most :data:`_PIECE` and
    summing each piece's powers with numpy is the same tree of additions.
    """
    if n <= _PIECE:
        p = d[start:start + n]
        return float(np.sum(p * p if power == 2 else p * p * p))
    half = n // 2
    half -= half % 8
    return _power_sum(d, power, start, half) + _power_sum(d, power, start + half, n - half)


def _own_estimate(x: NDArray[np.float64], confidence: float) -> Estimate:
    """:func:`estimate` of a float copy of integer totals that it may overwrite.

    The deviations ``d = x - mean`` take the copy's place, and their squares
    and cubes are summed piece by piece (:func:`_power_sum`): one array of
    the sample's size (8 bytes per replication) instead of three, the same
    numbers as ``np.std(x, ddof=1)`` (the square root of the squares' sum
    over ``n - 1``, from the same mean) and as :func:`estimate` on floats.
    """
    n = int(x.size)
    mean = float(np.mean(x)) if n else math.nan
    std = gamma = math.nan
    if n >= 2:
        d = np.subtract(x, mean, out=x)
        s2 = _power_sum(d, 2, 0, n)
        std = math.sqrt(s2 / (n - 1))
        if n >= 3:
            gamma = skewness(n, s2, _power_sum(d, 3, 0, n))
    return moments_estimate(n, mean, std, confidence, gamma)


def moments_estimate(n: int, mean: float, std: float, confidence: float = 0.95,
                     skew: float | None = None) -> Estimate:
    """The :func:`estimate` of a sample known by its size, mean, standard deviation and
    skewness.

    The summary mode (:mod:`aoi_des.experiments.stats.accumulators`) keeps only
    these moments; the branches (no replication, one, all equal) are those of
    :func:`estimate`. ``skew`` None or NaN: the plain t-interval (a sample
    of fewer than three values, or accumulators stored without the third
    moment).
    """
    confidence = _check_confidence(confidence)
    nan = math.nan
    if n == 0:
        return Estimate(0, nan, nan, nan, nan, nan, nan, confidence, reliable=False,
                        note="no replication")
    if n < 2:
        return Estimate(n, mean, nan, nan, nan, nan, nan, confidence, reliable=False,
                        note="one replication: no interval")
    se = std / math.sqrt(n)
    if std == 0.0:
        return Estimate(n, mean, std, se, nan, nan, nan, confidence, reliable=False,
                        note="every replication gave the same value: no interval")
    gamma = nan if skew is None else float(skew)
    lo, hi = hall_bounds(n, mean, std, gamma, confidence)
    return Estimate(n, mean, std, se, lo, hi, 0.5 * (hi - lo), confidence,
                    skewness=gamma if math.isfinite(gamma) else None)


def cluster_estimate(values: Any, cluster: Any, confidence: float = 0.95) -> Estimate:
    """Mean and t-based CI of grouped replications, from their group means.

    Parameters
    ----------
    values : array_like, shape (n,)
        Per-replication values.
    cluster : array_like of int, shape (n,)
        Group of each replication (e.g. its task order).
    confidence : float
        Two-sided level, in (0, 1).

    Returns
    -------
    Estimate
        ``n`` the replications, ``clusters`` the groups ``K``; ``mean`` the
        mean of the group means, ``std`` their standard deviation and ``se =
        std / sqrt(K)``, the interval with ``t_{K-1}`` (none for ``K < 2``).
    """
    x = np.asarray(values, dtype=np.float64).reshape(-1)
    g = np.asarray(cluster).reshape(-1)
    if g.shape != x.shape:
        raise SimulationError("cluster", g.shape, f"must have the shape of values, {x.shape}")
    if x.size == 0:
        return dataclasses.replace(estimate(x, confidence), clusters=0)
    _, inv = np.unique(g, return_inverse=True)
    return means_estimate(np.bincount(inv, weights=x) / np.bincount(inv), int(x.size),
                          confidence)


def means_estimate(means: Any, n: int, confidence: float = 0.95) -> Estimate:
    """The :func:`cluster_estimate` of ``n`` replications known by their ``K`` group means.

    The plain t-interval of the means (module docstring: no skewness correction).
    """
    m = np.asarray(means, dtype=np.float64).reshape(-1)
    k = int(m.size)
    e = moments_estimate(k, float(np.mean(m)) if k else math.nan,
                         float(np.std(m, ddof=1)) if k >= 2 else math.nan, confidence)
    note = e.note.replace("replication", "order") if e.note else ""
    return dataclasses.replace(e, n=int(n), clusters=int(np.size(means)), note=note)


def paired_difference(a: Any, b: Any, confidence: float = 0.95) -> Estimate:
    """Estimate of ``E[a - b]`` from paired samples (same replication indices).

    With common random numbers the pairs are positively correlated and the
    interval of the difference is much narrower than that of two
    independent means.

    Parameters
    ----------
    a, b : array_like, shape (n,)
        Paired per-replication values (e.g. total AoI of two policies) [slots].
    """
    xa = np.asarray(a)
    xb = np.asarray(b)
    if xa.shape != xb.shape:
        raise SimulationError("b", xb.shape, f"must have the shape of a, {xa.shape}")
    if xa.dtype.kind in "iu" and xb.dtype.kind in "iu":
        diff = xa.astype(np.int64) - xb.astype(np.int64)  # exact before the float mean
    else:
        diff = xa.astype(float) - xb.astype(float)
    return estimate(diff, confidence)

"""Tests of the statistics (aoi_des.experiments.stats): intervals and the stopping rule.

The interval of a symmetric sample against ``scipy.stats.t`` on a fixed
sample; Hall's skewness-corrected interval against its closed form (the
transformation inverted exactly) and its first-order expansion (Johnson's
shift); its coverage on exponential samples (skewness 2) against the
t-interval's, over fixed seeds; the reliability rule's figure (the rarest
failure); the stopping rule's checkpoints on a seeded sample whose needed
size is known from its coefficient of variation.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats

from aoi_des.errors import SimulationError
from aoi_des.experiments.stats.estimators import (
    MIN_CYCLE_FAILURES,
    SampleEstimator,
    flag,
    rarest_failure,
)
from aoi_des.experiments.stats.intervals import (
    estimate,
    hall_bounds,
    paired_difference,
    skewness,
    t_quantile,
)
from aoi_des.experiments.stats.stopping import ReplicationRule


def test_estimate_and_paired_difference() -> None:
    x = np.arange(10.0)
    e = estimate(x)
    assert e.mean == 4.5 and e.std == pytest.approx(np.std(x, ddof=1))
    hw = stats.t.ppf(0.975, 9) * e.std / math.sqrt(10)
    assert (e.ci_low, e.ci_high) == (pytest.approx(4.5 - hw), pytest.approx(4.5 + hw))
    assert math.isnan(estimate([3.0]).std)
    a = np.array([10, 12, 15], dtype=np.int64)
    d = paired_difference(a, a - 2)
    # All equal: no interval at all (never a zero-width one), flagged.
    assert (d.mean, d.std) == (2.0, 0.0) and math.isnan(d.half_width)
    assert not d.reliable and "same value" in d.note
    with pytest.raises(SimulationError, match="shape"):
        paired_difference(a, a[:2])


def test_stop_rule_checkpoints() -> None:
    r = ReplicationRule(None, 0.01, 10, 1000, 10)
    rng = np.random.default_rng(0)
    x = 100 + rng.normal(0, 10, 1000)  # cv 0.1: needs about (1.96 * 0.1 / 0.01)^2 = 384
    stop, met, nxt = r.judge([estimate(x[:10])])
    assert not stop and 20 <= nxt <= 40  # at most 4x
    done, met, n = r.replay(len(x), lambda c: [estimate(x[:c])])
    assert done and met and 300 < n < 600
    # the maximum stops without meeting the target
    r2 = ReplicationRule(None, 0.001, 10, 50, 10)
    assert r2.replay(len(x), lambda c: [estimate(x[:c])]) == (True, False, 50)
    # a fixed count is one checkpoint
    fixed = ReplicationRule(30, None, 30, 30, 30)
    assert fixed.replay(30, lambda c: [estimate(x[:c])]) == (True, True, 30)
    assert fixed.replay(29, lambda c: [estimate(x[:c])]) == (False, False, 30)


def test_t_quantile_is_students() -> None:
    for n in (2, 3, 10, 1000):
        for c in (0.9, 0.95, 0.999):
            assert t_quantile(c, n) == pytest.approx(stats.t.ppf(0.5 + c / 2, n - 1), rel=1e-12)


def test_hall_interval_inverts_the_transformation() -> None:
    # g(x) = x + gamma x^2 / 3 + gamma^2 x^3 / 27 + gamma / (6 n); the interval is
    # {mu : |sqrt(n) g((mean - mu) / s)| <= t}: at its bounds, sqrt(n) g = -+t exactly.
    n, mean, std, c = 80, 10.0, 3.0, 0.95
    t = stats.t.ppf(0.5 + c / 2, n - 1)
    for gamma in (-2.5, -0.3, 1e-9, 0.7, 3.0, 14.0):
        lo, hi = hall_bounds(n, mean, std, gamma, c)

        def g(x: float, gamma: float = gamma) -> float:
            return x + gamma * x**2 / 3 + gamma**2 * x**3 / 27 + gamma / (6 * n)

        assert math.sqrt(n) * g((mean - lo) / std) == pytest.approx(t, rel=1e-12)
        assert math.sqrt(n) * g((mean - hi) / std) == pytest.approx(-t, rel=1e-12)
    # No skewness: the t-interval; a small one: Johnson's shift s gamma (2 t^2 + 1) / (6 n).
    hw = t * std / math.sqrt(n)
    assert hall_bounds(n, mean, std, 0.0, c) == (mean - hw, mean + hw)
    lo, hi = hall_bounds(10**6, mean, std, 0.5, c)
    t6 = stats.t.ppf(0.975, 10**6 - 1)
    shift = std * 0.5 * (2 * t6**2 + 1) / (6 * 10**6)
    assert (lo + hi) / 2 - mean == pytest.approx(shift, rel=1e-3)


def test_estimate_corrects_for_the_sample_skewness() -> None:
    x = np.array([1.0, 1.0, 1.0, 2.0, 1.0, 9.0, 1.0, 1.0, 3.0, 1.0])
    e = estimate(x)
    d = x - x.mean()
    gamma = float(np.mean(d**3)) / float(np.std(x, ddof=1)) ** 3
    assert e.skewness == pytest.approx(gamma) == skewness(10, float(d @ d), float(np.sum(d**3)))
    assert (e.ci_low, e.ci_high) == hall_bounds(10, e.mean, e.std, e.skewness)
    assert e.ci_high - e.mean > e.mean - e.ci_low  # longer towards the long tail
    assert e.half_width == pytest.approx((e.ci_high - e.ci_low) / 2)


def test_hall_covers_skewed_samples_better_than_t() -> None:
    # Exponential samples (skewness 2), n = 20, 4000 samples of one fixed seed: the
    # t-interval covers the mean 91.8% (misses it above the interval far more often than
    # below); Hall's interval 94.5%. Binomial SD of a coverage over 4000 samples: 0.34%.
    # (Seeded: the figures are this seed's, the gap of 2.7% is 8 SD.)
    rng = np.random.default_rng(2021)
    x = rng.exponential(1.0, (4000, 20))
    t_cov = hall_cov = 0
    for row in x:
        e = estimate(row)
        hall_cov += e.ci_low <= 1.0 <= e.ci_high
        hw = t_quantile(0.95, 20) * e.se
        t_cov += e.mean - hw <= 1.0 <= e.mean + hw
    assert 0.94 <= hall_cov / 4000 <= 0.96
    assert t_cov / 4000 < hall_cov / 4000 - 0.015


def test_the_reliability_rule_reads_the_rarest_failure() -> None:
    # The cycles of smallest q~ that together hold less than 1% of the sum are left out.
    assert rarest_failure([0.2, 0.25, 0.01, 0.0]) == 0.01
    assert rarest_failure([0.2, 0.25, 0.001]) == 0.2          # 0.001 < 1% of 0.451
    assert rarest_failure([0.0, 0.0]) is None
    x = np.array([5.0] * 90 + [6.0] * 10)
    e = SampleEstimator("naive", 5.0, rarest_failure=0.05)(x)
    assert not e.reliable and "expected 5 times in 100" in e.note    # 100 x 0.05 < 10
    assert SampleEstimator("naive", 5.0, rarest_failure=0.1)(x).reliable
    assert MIN_CYCLE_FAILURES == 10
    # Unknown (an older store): the event-count rule, 10 events < 30.
    old = SampleEstimator("naive", 5.0)(x)
    assert not old.reliable and "fewer than 30" in old.note
    assert flag(old) == old


def _float_estimate(x: np.ndarray) -> str:
    """The estimate of a float sample (the caller's array, numpy's own sums)."""
    return repr(estimate(np.asarray(x, dtype=np.float64)))


@pytest.mark.parametrize("n", [0, 1, 2, 3, 8, 9, 127, 129, 1000, 65536, 65537, 131081, 400_003])
def test_integer_estimate_matches_numpy_sums_bit_for_bit(n: int) -> None:
    # Integer totals are estimated from one float copy, their powers summed piece by
    # piece as numpy's pairwise sum splits: the same numbers as on the float sample.
    rng = np.random.default_rng(n)
    for x in (rng.integers(4000, 9000, n), rng.geometric(0.01, n) * 37,
              np.full(n, 5, dtype=np.int64), rng.integers(-50, 50, (n, 5))[:, 2]):
        before = x.copy()
        assert repr(estimate(x)) == _float_estimate(x)
        assert np.array_equal(x, before)  # the caller's integers are left as they are

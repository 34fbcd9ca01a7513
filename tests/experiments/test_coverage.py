"""Coverage of the default estimator's 95% interval where failed updates are rare (slow).

The mission's core claim -- the simulator validates the paper's P~1
approximation -- needs intervals that hold exactly where the approximation
is good: at high ``p_th``, where a replication sees a failed update once in
hundreds or thousands. The naive t-interval covered the exact expectation
in 43.5% of 200 seeds at ``p_th = 0.9999`` (most intervals had zero width).

Here, on the paper scenario's dp plan, with the default estimator (``auto``,
which picks importance sampling) and 2000 replications per seed, the
interval must cover ``expected_total_aoi(plan, "exact")`` in 93-97% of 1000
seeds at each of ``p_th`` = 0.999, 0.9999 and 0.99999, and never have zero
width. Tolerance: with 1000 seeds the binomial standard deviation of the
coverage is 0.7%, so 93-97% is about +-2.9 SD around 95%. (Measured over
3000 seeds at 0.999: 94.6%, misses balanced 73 below and 88 above: the
skewness of the weighted samples, about 1.4, leaves the t-interval within a
standard deviation of its level at n = 2000.)
"""

from __future__ import annotations

import math

import pytest

import aoi_des

SEEDS = range(1000, 2000)
REPLICATIONS = 2000


@pytest.mark.slow
@pytest.mark.parametrize("p_th", [0.999, 0.9999, 0.99999])
def test_default_interval_covers_the_exact_expectation(p_th: float) -> None:
    sc = aoi_des.load_scenario("paper", {"sensing.p_th": p_th})
    plan = aoi_des.plan(sc, "dp")
    exact = aoi_des.expected_total_aoi(plan, "exact")
    covered = 0
    for seed in SEEDS:
        row = aoi_des.simulate(sc, plans={"dp": plan}, replications=REPLICATIONS, seed=seed,
                               n_jobs=1).summary.iloc[0]
        assert row.estimator == "importance" and row.reliable, (seed, row.note)
        assert math.isfinite(row.ci_low) and row.ci_high > row.ci_low  # never zero width
        covered += row.ci_low <= exact <= row.ci_high
    coverage = covered / len(SEEDS)
    assert 0.93 <= coverage <= 0.97, coverage

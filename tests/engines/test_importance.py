"""Tests of the importance sampling of failed updates (aoi_des.engines.importance).

* the tilt: its expected failures, cap and identity cases;
* the likelihood ratio by exhaustive enumeration: over all 2^n outcomes of a
  small plan, sum_tilted P~ W = 1 and sum P~ W X = the exact expected total
  AoI of :func:`aoi_des.planning.expected.expected_total_aoi`;
* the SimPy and the vectorized engine bit for bit under the tilt (outcomes
  and log-weights);
* the tilt is refused where it has no meaning (stochastic links).
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest

import aoi_des
from aoi_des.config.scenario import scenario_from_dict
from aoi_des.engines import vectorized
from aoi_des.engines.chunk import simulate_chunk
from aoi_des.engines.importance import MAX_TILTED, choose_tilt, failure_probabilities
from aoi_des.errors import SimulationError
from aoi_des.planning.expected import expected_total_aoi

FIELDS = ("total_aoi", "task_aoi", "peak_aoi", "attempted", "successful", "delivered")


def small_plan(p_th: float, horizon: int = 3000, n_tasks: int = 3) -> aoi_des.Plan:
    doc = aoi_des.load_scenario("paper").to_dict()
    doc["tasks"] = doc["tasks"][:n_tasks]
    sc = scenario_from_dict(doc, {"timing.horizon_slots": horizon,
                                  "sensing.p_th": p_th})
    return aoi_des.plan(sc, "dp")


# --------------------------------------------------------------------------- #
# The tilt
# --------------------------------------------------------------------------- #
def test_tilt_reaches_its_target_and_respects_the_cap() -> None:
    q = np.array([1e-4, 2e-4, 5e-5, 1e-4])
    t = choose_tilt(q, np.ones(4, dtype=bool), target=1.0)
    assert t.expected_failures() == pytest.approx(1.0, rel=1e-9)
    assert np.all(t.tilted <= MAX_TILTED) and np.all(t.tilted >= q)
    # Proportional below the cap: every ratio q~/q is the one factor c.
    np.testing.assert_allclose(t.tilted / q, t.factor, rtol=1e-12)
    # A target beyond what the cap allows: every relevant cycle at the cap.
    capped = choose_tilt(q, np.ones(4, dtype=bool), target=3.0)
    np.testing.assert_allclose(capped.tilted, MAX_TILTED)


def test_tilt_leaves_irrelevant_and_frequent_failures_alone() -> None:
    q = np.array([1e-4, 1e-4, 0.0])
    t = choose_tilt(q, np.array([True, False, True]))
    assert t.tilted[0] > q[0]
    np.testing.assert_array_equal(t.tilted[1:], q[1:])
    np.testing.assert_array_equal(t.log_lr_fail[1:], 0.0)
    # Failures already frequent (sum q >= target): the identity.
    assert choose_tilt(np.array([0.3, 0.4, 0.5]), np.ones(3, dtype=bool)).identity
    # Below the target with one update at the cap: the others make up the rest.
    t = choose_tilt(np.array([0.6, 0.1, 0.1]), np.ones(3, dtype=bool))
    assert t.tilted[0] == 0.6 and t.expected_failures() == pytest.approx(0.4)


@pytest.mark.parametrize("target", [0.0, -1.0, float("nan"), True, "1"])
def test_tilt_rejects_a_bad_target(target) -> None:
    with pytest.raises(SimulationError, match=r"^tilt"):
        choose_tilt(np.array([1e-4]), np.array([True]), target=target)


def test_failure_probabilities_is_every_attempt_failing() -> None:
    q = failure_probabilities([0.3, 0.3, 1.0, 0.5], [2, 0, 3, 1])
    np.testing.assert_allclose(q, [0.49, 1.0, 0.0, 0.5])


# --------------------------------------------------------------------------- #
# The likelihood ratio, exactly
# --------------------------------------------------------------------------- #
def test_weights_are_exact_likelihood_ratios_by_enumeration() -> None:
    plan = small_plan(0.999, horizon=24000)
    cp = vectorized.compile_plan(plan)
    tilt = vectorized.plan_tilt(cp)
    n = tilt.n_cycles
    assert 2 <= n <= 14 and not tilt.identity
    # One row per outcome pattern: v below q~ (failure) or above it (success).
    fails = np.array(list(itertools.product([False, True], repeat=n)))
    V = np.where(fails, tilt.tilted / 2, (1 + tilt.tilted) / 2)
    b = vectorized.simulate_tilted(cp, tilt, V)
    p_tilted = np.prod(np.where(fails, tilt.tilted, 1 - tilt.tilted), axis=1)
    w = np.exp(b.log_weight)
    assert np.sum(p_tilted * w) == pytest.approx(1.0, rel=1e-12)
    np.testing.assert_allclose(p_tilted * w,
                               np.prod(np.where(fails, tilt.failure, 1 - tilt.failure), axis=1),
                               rtol=1e-12)
    exact = expected_total_aoi(plan, "exact")
    assert np.sum(p_tilted * w * b.total_aoi) == pytest.approx(exact, rel=1e-12)


def test_weighted_mean_covers_the_exact_expectation() -> None:
    plan = small_plan(0.9999, horizon=24000)
    R = 4000
    res = simulate_chunk(plan, 5, 0, R, tilt=1.0)
    w = np.exp(res.log_weight)
    y = w * res.total_aoi
    se = y.std(ddof=1) / np.sqrt(R)
    exact = expected_total_aoi(plan, "exact")
    assert abs(y.mean() - exact) < 3.0 * se
    # The tilt made failures typical: many replications carry one.
    assert np.count_nonzero(res.log_weight != res.log_weight.max()) > R // 4


# --------------------------------------------------------------------------- #
# Engines
# --------------------------------------------------------------------------- #
def test_simpy_and_vectorized_are_bit_identical_under_the_tilt() -> None:
    plan = small_plan(0.999, horizon=24000)
    a = simulate_chunk(plan, 31, 10, 250, engine="des", tilt=1.0)
    b = simulate_chunk(plan, 31, 10, 250, engine="vectorized", tilt=1.0)
    assert len(set(b.total_aoi.tolist())) > 3
    for f in (*FIELDS, "log_weight"):
        np.testing.assert_array_equal(getattr(a, f), getattr(b, f), err_msg=f)
    # Chunks split anywhere give the same replications.
    parts = [simulate_chunk(plan, 31, s, e, tilt=1.0) for s, e in ((10, 97), (97, 250))]
    np.testing.assert_array_equal(np.concatenate([p.log_weight for p in parts]), b.log_weight)


def test_tilt_is_refused_for_stochastic_links() -> None:
    plan = small_plan(0.999)
    with pytest.raises(SimulationError, match="link"):
        simulate_chunk(plan, 0, 0, 5, link="los-nlos", tilt=1.0)
    with pytest.raises(SimulationError, match="importance"):
        aoi_des.simulate(plan.scenario, plans={"dp": plan}, replications=50, n_jobs=1,
                         link="los-nlos", estimator="importance")

"""Tests of aoi_des.model.aoi and aoi_des.model.aoi_periodic (Sections II-D and III of the paper).

Four kinds: exact timelines on fixed inputs, brute-force cross-checks (all
2^n success patterns with a naive slot-by-slot loop written here), checks
against closed-form theory (periodic updates), and hypothesis properties.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from aoi_des.errors import ArgumentError
from aoi_des.model import aoi, aoi_periodic

# --------------------------------------------------------------------------- #
# Independent reference: the paper's recursion eq. (10), slot by slot.
# --------------------------------------------------------------------------- #


def naive_path(generation, delivery, success, horizon, initial_age=0):
    """A(1..T) by the literal recursion: +1 per slot, t - g on a successful delivery."""
    age = initial_age
    out = []
    for t in range(1, horizon + 1):
        age = age + 1
        for g, d, s in zip(generation, delivery, success, strict=True):
            if d == t and s:
                age = t - g
        out.append(age)
    return out


def brute_force_expected_total(generation, delivery, probability, horizon, initial_age=0):
    """E[total AoI] by enumerating every success pattern, weighted by its probability."""
    expected = 0.0
    for pattern in itertools.product([False, True], repeat=len(generation)):
        weight = math.prod(p if s else 1.0 - p for p, s in zip(probability, pattern, strict=True))
        expected += weight * sum(naive_path(generation, delivery, pattern, horizon, initial_age))
    return expected


@st.composite
def plans(draw, max_updates=6, min_updates=0):
    """A valid one-task plan: non-decreasing generation and delivery, g <= d, d >= 1."""
    n = draw(st.integers(min_updates, max_updates))
    g_prev = draw(st.integers(0, 3))
    d_prev = 1
    generation, delivery = [], []
    for _ in range(n):
        g = g_prev + draw(st.integers(0, 4))
        d = max(d_prev, g + draw(st.integers(0, 4)), 1)
        generation.append(g)
        delivery.append(d)
        g_prev, d_prev = g, d
    last = delivery[-1] if delivery else 3
    horizon = draw(st.integers(0, last + 4))
    initial_age = draw(st.integers(0, 5))
    return generation, delivery, horizon, initial_age


probabilities = st.floats(0.0, 1.0, allow_nan=False)


# --------------------------------------------------------------------------- #
# Exact timelines
# --------------------------------------------------------------------------- #


def test_path_two_successes():
    # Updates generated at 2 and 6, delivered at 3 and 8.
    path = aoi.aoi_path_sample([2, 6], [3, 8], [True, True], 10)
    assert path.tolist() == [1, 2, 1, 2, 3, 4, 5, 2, 3, 4]
    assert aoi.total_aoi_sample_path([2, 6], [3, 8], [True, True], 10) == 27
    assert aoi.peak_aoi_sample_path([2, 6], [3, 8], [True, True], 10) == 5


def test_path_first_update_fails():
    path = aoi.aoi_path_sample([2, 6], [3, 8], [False, True], 10)
    assert path.tolist() == [1, 2, 3, 4, 5, 6, 7, 2, 3, 4]
    assert aoi.total_aoi_sample_path([2, 6], [3, 8], [False, True], 10) == 37
    assert aoi.peak_aoi_sample_path([2, 6], [3, 8], [False, True], 10) == 7


def test_delivery_counts_in_its_own_slot():
    # Generated at 0, delivered at 1: A(1) = 1 - 0 = 1, not A(0) + 1 = 4.
    path = aoi.aoi_path_sample([0], [1], [True], 4, initial_age=3)
    assert path.tolist() == [1, 2, 3, 4]
    # Delivered at 3 with g = 3 (zero transmission time): A(3) = 0.
    path = aoi.aoi_path_sample([3], [3], [True], 5, initial_age=2)
    assert path.tolist() == [3, 4, 0, 1, 2]
    assert aoi.total_aoi_sample_path([3], [3], [True], 5, initial_age=2) == 10
    assert aoi.peak_aoi_sample_path([3], [3], [True], 5, initial_age=2) == 4


def test_initial_age_without_updates():
    assert aoi.aoi_path_sample([], [], [], 4, initial_age=2).tolist() == [3, 4, 5, 6]
    assert aoi.total_aoi_sample_path([], [], [], 4, initial_age=2) == 18
    assert aoi.peak_aoi_sample_path([], [], [], 4, initial_age=2) == 6
    assert aoi.expected_total_aoi_exact([], [], [], 4, initial_age=2) == 18.0
    assert aoi.total_aoi_sample_path([], [], [], 0) == 0


def test_delivery_after_horizon_is_lost():
    path = aoi.aoi_path_sample([2, 5], [3, 7], [True, True], 6)
    assert path.tolist() == [1, 2, 1, 2, 3, 4]
    assert aoi.total_aoi_sample_path([2, 5], [3, 7], [True, True], 6) == 13
    # Delivered exactly at T: counts in A(T) only.
    assert aoi.aoi_path_sample([2, 5], [3, 6], [True, True], 6).tolist() == [1, 2, 1, 2, 3, 1]


def test_two_deliveries_in_one_slot_keep_the_freshest():
    # Both delivered at slot 4; the second (fresher) one wins when it succeeds.
    assert aoi.aoi_path_sample([1, 3], [4, 4], [True, True], 5).tolist() == [1, 2, 3, 1, 2]
    assert aoi.aoi_path_sample([1, 3], [4, 4], [True, False], 5).tolist() == [1, 2, 3, 3, 4]
    assert aoi.aoi_path_sample([1, 3], [4, 4], [False, True], 5).tolist() == [1, 2, 3, 1, 2]


def test_expected_path_fixed_values():
    # P = 0.5 on both updates of test_path_two_successes, by hand:
    # E[G] = 0 until 2, then 0.5*2 = 1 from slot 3, then 0.5*6 + 0.5*1 = 3.5 from slot 8.
    path = aoi.aoi_path_expected([2, 6], [3, 8], [0.5, 0.5], 10)
    np.testing.assert_allclose(path, [1, 2, 2, 3, 4, 5, 6, 4.5, 5.5, 6.5], rtol=0, atol=1e-12)
    assert aoi.expected_total_aoi_exact([2, 6], [3, 8], [0.5, 0.5], 10) == pytest.approx(39.5)
    # Approximation: 55 - 0.5*2*8 - 0.5*(6-2)*3 = 41.
    assert aoi.expected_total_aoi_approx([2, 6], [3, 8], [0.5, 0.5], 10) == pytest.approx(41.0)


def test_sample_paths_fixed_matrix():
    success = np.array([[True, True], [False, True], [True, False], [False, False]])
    totals = aoi.total_aoi_sample_paths([2, 6], [3, 8], success, 10)
    assert totals.dtype == np.int64
    assert totals.tolist() == [27, 37, 1 + 2 + sum(range(1, 9)), 55]


def test_average_aoi():
    assert aoi.average_aoi(27, 10) == pytest.approx(2.7)
    np.testing.assert_allclose(aoi.average_aoi([27, 37], 10), [2.7, 3.7])


def test_mean_age_in_seconds_of_a_known_path():
    # One task, T = 10 slots of 0.1 s: ages 1..10 slots sum to 55 -> 5.5 slots = 0.55 s.
    total = aoi.total_aoi_sample_path([], [], [], 10)
    assert total == 55
    assert aoi.mean_age_s(total, 10, 1, 0.1) == pytest.approx(0.55)
    # Two tasks: the mean of their ages; linear, so differences convert alike.
    np.testing.assert_allclose(aoi.mean_age_s([110, 90], 10, 2, 0.1), [0.55, 0.45])
    for bad in ({"slot_s": 0.0}, {"slot_s": math.nan}, {"n_tasks": 0}):
        with pytest.raises(ArgumentError, match=next(iter(bad))):
            aoi.mean_age_s(1.0, **{"horizon": 10, "n_tasks": 1, "slot_s": 0.1, **bad})


def test_aoi_gain_values():
    # P (g - g') (T - d + 1): delivery slot itself counts.
    assert aoi.aoi_gain(6, 2, 0.5, 8, 10) == pytest.approx(0.5 * 4 * 3)
    assert aoi.aoi_gain(6, 2, 0.5, 11, 10) == 0.0
    assert aoi.aoi_gain(6, 2, 0.5, 10, 10) == pytest.approx(0.5 * 4 * 1)
    np.testing.assert_allclose(aoi.aoi_gain([6, 7], 2, [1.0, 0.5], 8, 10), [12.0, 7.5])
    assert aoi.expected_aoi_reduction(6, 1.0, 0.5, 8, 10) == pytest.approx(0.5 * 5 * 3)


# --------------------------------------------------------------------------- #
# Brute force
# --------------------------------------------------------------------------- #

BRUTE_CASES = [
    ([2, 6, 9], [3, 8, 12], [0.3, 0.8, 0.6], 14, 0),
    ([1, 4, 4, 10], [2, 5, 7, 11], [0.9, 0.2, 0.5, 0.99], 15, 3),
    ([0, 3, 5, 8, 12], [1, 4, 6, 10, 13], [0.5, 0.5, 0.7, 0.1, 1.0], 12, 1),
    ([2, 3], [4, 4], [0.4, 0.6], 6, 0),
]


@pytest.mark.parametrize(("g", "d", "p", "T", "a0"), BRUTE_CASES)
def test_exact_expectation_equals_brute_force(g, d, p, T, a0):
    expected = brute_force_expected_total(g, d, p, T, a0)
    assert aoi.expected_total_aoi_exact(g, d, p, T, a0) == pytest.approx(expected, rel=1e-9)
    assert aoi.aoi_path_expected(g, d, p, T, a0).sum() == pytest.approx(expected, rel=1e-9)


@settings(max_examples=60, deadline=None)
@given(plan=plans(max_updates=5), data=st.data())
def test_exact_expectation_brute_force_property(plan, data):
    g, d, T, a0 = plan
    p = data.draw(st.lists(probabilities, min_size=len(g), max_size=len(g)))
    expected = brute_force_expected_total(g, d, p, T, a0)
    got = aoi.expected_total_aoi_exact(g, d, p, T, a0)
    assert got == pytest.approx(expected, rel=1e-9, abs=1e-9)


# --------------------------------------------------------------------------- #
# Approximation vs exact
# --------------------------------------------------------------------------- #


@settings(max_examples=100, deadline=None)
@given(plan=plans())
def test_approx_equals_exact_when_every_update_succeeds(plan):
    g, d, T, a0 = plan
    ones = [1.0] * len(g)
    exact = aoi.expected_total_aoi_exact(g, d, ones, T, a0)
    assert aoi.expected_total_aoi_approx(g, d, ones, T, a0) == exact
    assert exact == aoi.total_aoi_sample_path(g, d, [True] * len(g), T, a0)


@settings(max_examples=150, deadline=None)
@given(plan=plans(), data=st.data())
def test_approx_is_an_upper_bound_on_exact(plan, data):
    g, d, T, a0 = plan
    p = data.draw(st.lists(probabilities, min_size=len(g), max_size=len(g)))
    exact = aoi.expected_total_aoi_exact(g, d, p, T, a0)
    approx = aoi.expected_total_aoi_approx(g, d, p, T, a0)
    assert approx >= exact - 1e-9 * max(1.0, abs(exact))


def test_approx_strictly_above_exact_after_a_possible_failure():
    # Second update: exact drop 0.5*(6 - 1) > approx drop 0.5*(6 - 2).
    g, d, p = [2, 6], [3, 8], [0.5, 0.5]
    assert aoi.expected_total_aoi_approx(g, d, p, 10) - aoi.expected_total_aoi_exact(
        g, d, p, 10
    ) == pytest.approx(0.5 * (2 - 1) * 3)
    # With a single update the approximation is exact.
    assert aoi.expected_total_aoi_approx([4], [6], [0.3], 10, 2) == pytest.approx(
        aoi.expected_total_aoi_exact([4], [6], [0.3], 10, 2)
    )


@settings(max_examples=100, deadline=None)
@given(plan=plans(min_updates=1), data=st.data())
def test_gain_and_reduction_are_the_effect_of_the_last_update(plan, data):
    g, d, T, a0 = plan
    p = data.draw(st.lists(probabilities, min_size=len(g), max_size=len(g)))
    g_prev = g[-2] if len(g) > 1 else -a0
    gain = aoi.aoi_gain(g[-1], g_prev, p[-1], d[-1], T)
    without = aoi.expected_total_aoi_approx(g[:-1], d[:-1], p[:-1], T, a0)
    with_last = aoi.expected_total_aoi_approx(g, d, p, T, a0)
    assert without - with_last == pytest.approx(gain, rel=1e-9, abs=1e-9)
    # Exact: E[G] held by the BS before the last delivery, by its own recursion.
    eg = -a0
    for gi, pi in zip(g[:-1], p[:-1], strict=True):
        eg = pi * gi + (1 - pi) * eg
    reduction = aoi.expected_aoi_reduction(g[-1], eg, p[-1], d[-1], T)
    without = aoi.expected_total_aoi_exact(g[:-1], d[:-1], p[:-1], T, a0)
    with_last = aoi.expected_total_aoi_exact(g, d, p, T, a0)
    assert without - with_last == pytest.approx(reduction, rel=1e-9, abs=1e-9)
    assert reduction >= gain - 1e-9


# --------------------------------------------------------------------------- #
# Hypothesis properties of sample paths
# --------------------------------------------------------------------------- #


@settings(max_examples=150, deadline=None)
@given(plan=plans(), data=st.data())
def test_sample_path_properties(plan, data):
    g, d, T, a0 = plan
    s = data.draw(st.lists(st.booleans(), min_size=len(g), max_size=len(g)))
    path = aoi.aoi_path_sample(g, d, s, T, a0)
    assert path.tolist() == naive_path(g, d, s, T, a0)
    assert np.all(path >= 0)
    # Drops (any step other than +1) happen only at delivery slots.
    previous = np.concatenate(([a0], path[:-1]))
    step_slots = np.flatnonzero(path - previous != 1) + 1
    assert set(step_slots.tolist()) <= set(d)
    assert np.all(path - previous <= 1)
    total = aoi.total_aoi_sample_path(g, d, s, T, a0)
    assert isinstance(total, int)
    assert total == int(path.sum())
    if T >= 1:
        assert aoi.peak_aoi_sample_path(g, d, s, T, a0) == int(path.max())


@settings(max_examples=100, deadline=None)
@given(plan=plans(), data=st.data())
def test_vectorised_equals_scalar(plan, data):
    g, d, T, a0 = plan
    n_rep = data.draw(st.integers(0, 12))
    rows = data.draw(
        st.lists(
            st.lists(st.booleans(), min_size=len(g), max_size=len(g)),
            min_size=n_rep,
            max_size=n_rep,
        )
    )
    matrix = np.array(rows, dtype=bool).reshape(n_rep, len(g))
    totals = aoi.total_aoi_sample_paths(g, d, matrix, T, a0)
    assert totals.dtype == np.int64
    assert totals.shape == (n_rep,)
    assert totals.tolist() == [aoi.total_aoi_sample_path(g, d, r, T, a0) for r in matrix]


def test_vectorised_all_patterns_mean_is_exact_expectation():
    g, d, p, T, a0 = BRUTE_CASES[1]
    patterns = np.array(list(itertools.product([False, True], repeat=len(g))))
    weights = np.prod(np.where(patterns, p, 1 - np.asarray(p)), axis=1)
    totals = aoi.total_aoi_sample_paths(g, d, patterns, T, a0)
    assert float(weights @ totals) == pytest.approx(
        aoi.expected_total_aoi_exact(g, d, p, T, a0), rel=1e-12
    )


@settings(max_examples=100, deadline=None)
@given(plan=plans(), data=st.data())
def test_expected_path_sums_to_exact_total(plan, data):
    g, d, T, a0 = plan
    p = data.draw(st.lists(probabilities, min_size=len(g), max_size=len(g)))
    path = aoi.aoi_path_expected(g, d, p, T, a0)
    assert path.shape == (T,)
    assert np.all(path >= -1e-12)
    assert path.sum() == pytest.approx(
        aoi.expected_total_aoi_exact(g, d, p, T, a0), rel=1e-9, abs=1e-9
    )


# --------------------------------------------------------------------------- #
# Multi-task
# --------------------------------------------------------------------------- #


@pytest.mark.parametrize("method", ["exact", "approx"])
def test_per_task_matches_single_task(method):
    single = {"exact": aoi.expected_total_aoi_exact, "approx": aoi.expected_total_aoi_approx}[
        method
    ]
    # Interleaved updates of tasks 0 and 2; task 1 has none.
    task = [2, 0, 2, 0]
    g = [1, 3, 6, 9]
    d = [2, 5, 8, 11]
    p = [0.9, 0.6, 0.7, 0.8]
    a0 = [1.0, 2.0, 0.0]
    out = aoi.per_task_expected_total_aoi(task, g, d, p, 3, 12, a0, method=method)
    assert out.shape == (3,)
    assert out[0] == pytest.approx(single([3, 9], [5, 11], [0.6, 0.8], 12, 1.0))
    assert out[1] == pytest.approx(12 * 13 / 2 + 2.0 * 12)
    assert out[2] == pytest.approx(single([1, 6], [2, 8], [0.9, 0.7], 12, 0.0))
    scalar_a0 = aoi.per_task_expected_total_aoi(task, g, d, p, 3, 12, method=method)
    assert scalar_a0[1] == pytest.approx(78.0)


def test_both_methods_at_once_are_each_method_alone():
    # One check and one grouping for both methods: the same bits as each alone,
    # with a horizon that cuts some tasks' deliveries and a fractional a0.
    rng = np.random.default_rng(7)
    for n_tasks, n, T in [(1, 0, 5), (3, 12, 40), (5, 30, 60), (4, 25, 500)]:
        task = rng.integers(0, n_tasks, n)
        g = np.sort(rng.integers(0, 50, n))
        d = g + 3
        p = rng.uniform(0.0, 1.0, n)
        a0 = rng.uniform(0.0, 5.0, n_tasks)
        exact, approx = aoi.per_task_expected_total_aois(task, g, d, p, n_tasks, T, a0)
        for method, got in (("exact", exact), ("approx", approx)):
            alone = aoi.per_task_expected_total_aoi(task, g, d, p, n_tasks, T, a0, method=method)
            assert got.tobytes() == alone.tobytes()


# --------------------------------------------------------------------------- #
# Closed-form theory: periodic updates
# --------------------------------------------------------------------------- #


def periodic_plan(period, delay, n_updates):
    k = np.arange(1, n_updates + 1)
    return k * period, k * period + delay


@settings(max_examples=200, deadline=None)
@given(
    period=st.integers(1, 20),
    delay=st.integers(0, 15),
    probability=st.one_of(st.sampled_from([0.0, 1.0, 1e-7, 5e-5]), probabilities),
    n_updates=st.integers(0, 40),
    extra=st.one_of(st.none(), st.integers(-30, 30)),
    initial_age=st.one_of(st.integers(0, 10), st.floats(0, 10)),
)
def test_periodic_closed_form_equals_recursion(
    period, delay, probability, n_updates, extra, initial_age
):
    g, d = periodic_plan(period, delay, n_updates)
    full = n_updates * period + delay
    horizon = None if extra is None else max(0, full + extra)
    T = full if horizon is None else horizon
    exact = aoi.expected_total_aoi_exact(g, d, [probability] * n_updates, T, initial_age)
    closed = aoi_periodic.periodic_expected_total_aoi(
        period, delay, probability, n_updates, horizon, initial_age
    )
    assert closed == pytest.approx(exact, rel=1e-9, abs=1e-9)


def test_periodic_closed_form_fixed_value():
    # D = 3, d = 1, K = 2, P = 1, a0 = 0, T = 7: path 1,2,3,1,2,3,1 -> 13.
    assert aoi_periodic.periodic_expected_total_aoi(3, 1, 1.0, 2) == pytest.approx(13.0)
    assert aoi.total_aoi_sample_path([3, 6], [4, 7], [True, True], 7) == 13


@pytest.mark.parametrize(
    ("period", "delay", "probability"),
    [(1, 0, 1.0), (3, 1, 0.6), (10, 4, 0.9), (7, 0, 0.25), (5, 12, 0.05)],
)
def test_long_run_average_is_the_limit_of_the_finite_formula(period, delay, probability):
    limit = aoi_periodic.periodic_long_run_average_aoi(period, delay, probability)
    errors = []
    for K in (10**5, 10**6):
        T = K * period + delay
        finite = aoi_periodic.periodic_expected_total_aoi(period, delay, probability, K,
                                                          initial_age=2)
        errors.append(finite / T - limit)
    # The total is limit*T + O(1), so the error on the average decays like 1/T:
    # small, and shrinking by the factor ~10 between the two horizons (a wrong
    # constant in the limit would leave the ratio near 1). The O(1) term grows
    # like (D/P)^2, hence a tolerance relative to the limit.
    assert abs(errors[1]) < 1e-4 * max(limit, 1.0)
    if abs(errors[0]) > 1e-9:
        assert errors[1] / errors[0] == pytest.approx(
            (10**5 * period + delay) / (10**6 * period + delay), rel=1e-2
        )


def test_long_run_average_values():
    # P = 1, D = 1, d = 0: update k generated and delivered at slot k, so A(t) = 0.
    assert aoi_periodic.periodic_long_run_average_aoi(1, 0, 1.0) == 0.0
    assert aoi_periodic.periodic_long_run_average_aoi(4, 2, 0.5) == pytest.approx(2 + 8 - 2.5)
    assert aoi_periodic.periodic_long_run_average_aoi(4, 2, 0.0) == math.inf


# --------------------------------------------------------------------------- #
# Bad input
# --------------------------------------------------------------------------- #

BAD_CALLS = [
    (lambda: aoi.total_aoi_sample_path([1, 2], [3], [True], 5), "same length"),
    (lambda: aoi.total_aoi_sample_path([1], [3], [True, False], 5), "one entry per update"),
    (
        lambda: aoi.total_aoi_sample_path([4], [3], [True], 5),
        r"generation = \[4\]: must be <= delivery",
    ),
    (lambda: aoi.total_aoi_sample_path([1], [3], [True], -1), "horizon = -1: must be >= 0"),
    (
        lambda: aoi.total_aoi_sample_path([1], [3], [True], 2.5),  # type: ignore[arg-type]
        "horizon = 2.5: must be an integer",
    ),
    (lambda: aoi.total_aoi_sample_path([1], [3], [True], 5, -1), "initial_age = -1: must be >= 0"),
    (lambda: aoi.total_aoi_sample_path([1, 2], [5, 3], [1, 1], 5), "delivery order"),
    (lambda: aoi.total_aoi_sample_path([3, 2], [3, 4], [1, 1], 5), "non-decreasing"),
    (
        lambda: aoi.total_aoi_sample_path([0], [0], [True], 5),
        r"delivery = \[0\]: slots must be >= 1",
    ),
    (lambda: aoi.total_aoi_sample_path([1.5], [3], [True], 5), "integer-valued"),
    (lambda: aoi.total_aoi_sample_path([1], [3], [2], 5), "boolean"),
    (lambda: aoi.total_aoi_sample_paths([1], [3], [True], 5), "2-D"),
    (lambda: aoi.peak_aoi_sample_path([1], [3], [True], 0), "horizon = 0: must be >= 1"),
    (lambda: aoi.average_aoi(10, 0), "horizon = 0: must be >= 1"),
    (lambda: aoi.expected_total_aoi_exact([1], [3], [1.5], 5), r"\[0, 1\]"),
    (lambda: aoi.expected_total_aoi_approx([1], [3], [0.5], -2), "horizon = -2: must be >= 0"),
    (lambda: aoi.expected_total_aoi_exact([1], [3], [0.5], 5, -0.5), "initial_age"),
    (lambda: aoi.aoi_gain(2, 3, 0.5, 4, 10), r"previous_generation = 3: must be <= generation = 2"),
    (lambda: aoi.aoi_gain(5, 3, 0.5, 4, 10), "generation = 5: must be <= delivery = 4"),
    (lambda: aoi.expected_aoi_reduction(5, 6.5, 0.5, 8, 10), "expected_previous_generation"),
    (
        lambda: aoi.per_task_expected_total_aoi(
            [0],
            [1],
            [2],
            [0.5],
            1,
            5,
            method="greedy",  # type: ignore[arg-type]
        ),
        "method = 'greedy': must be 'exact' or 'approx'",
    ),
    (lambda: aoi.per_task_expected_total_aoi([0, 1], [1], [2], [0.5], 2, 5), "same length"),
    (lambda: aoi.per_task_expected_total_aoi([2], [1], [2], [0.5], 2, 5), "task indices"),
    (
        lambda: aoi.per_task_expected_total_aoi([0], [3], [2], [0.5], 1, 5),
        r"generation = \[3\]: must be <= delivery.*\(task 0\)",
    ),
    (lambda: aoi.per_task_expected_total_aoi([0], [1], [2], [0.5], 1, -1), "horizon"),
    (lambda: aoi.per_task_expected_total_aoi([0], [1], [2], [0.5], 2, 5, [1, 2, 3]), "shape"),
    (lambda: aoi_periodic.periodic_expected_total_aoi(0, 1, 0.5, 3), "period = 0: must be >= 1"),
    (lambda: aoi_periodic.periodic_expected_total_aoi(2, -1, 0.5, 3), "delay = -1: must be >= 0"),
    (lambda: aoi_periodic.periodic_expected_total_aoi(2, 1, 1.2, 3), r"\[0, 1\]"),
    (
        lambda: aoi_periodic.periodic_expected_total_aoi(2, 1, 0.5, 3, -4),
        "horizon = -4: must be >= 0",
    ),
    (lambda: aoi_periodic.periodic_long_run_average_aoi(2, 1, -0.1), "probability"),
]


@pytest.mark.parametrize(("call", "message"), BAD_CALLS)
def test_bad_input_raises_value_error(call, message):
    with pytest.raises(ValueError, match=message) as info:
        call()
    # One line "field = value: reason", the field naming the argument.
    assert isinstance(info.value, ArgumentError)
    assert str(info.value).startswith(f"{info.value.field} ")

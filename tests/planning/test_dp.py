"""Tests of the DP fill (aoi_des.planning.dp): the compiled fill is the numpy recursion,
cell by cell.

On random cycle models (durations, generation offsets, probabilities, some
pairs that cannot deliver, first cycles that come late or never), both
models and both rewards: every cell's value, task, predecessor instant and
class are equal (horizons many times the longest cycle, so that the
compiled fill's ring of states wraps many times), and the schedule the
compiled fill's runs lead back to is the tables' own.
"""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from aoi_des.config.scenario import load_scenario
from aoi_des.planning import dp
from aoi_des.planning.dp import DpModel


def random_model(rng: np.random.Generator, kind: str, N: int, T: int) -> DpModel:
    M = N if kind == "pairwise" else 1
    dur = rng.integers(max(2, T // 40), max(3, T // 5), (M, N)).astype(float)
    dur[rng.random((M, N)) < 0.15] = np.inf
    Ts = np.floor(dur * rng.uniform(0.2, 0.8, (M, N)))
    fdur = rng.integers(max(2, T // 40), max(3, T // 4), N).astype(float)
    fdur[rng.random(N) < 0.2] = np.inf
    return DpModel(kind, dur, np.where(np.isfinite(dur), Ts, np.inf), rng.uniform(0.9, 1.0, (M, N)),
                   fdur, np.floor(np.where(np.isfinite(fdur), fdur * 0.5, np.inf)),
                   rng.uniform(0.9, 1.0, N), np.zeros(3))


@settings(max_examples=40, deadline=None)
@given(st.sampled_from(["pairwise", "reference"]), st.sampled_from(["exact", "approx"]),
       st.integers(1, 5), st.integers(50, 3000), st.integers(0, 2**32 - 1))
def test_compiled_fill_equals_the_slotwise_recursion(kind, reward, N, T, seed) -> None:
    rng = np.random.default_rng(seed)
    sc = load_scenario("paper", {"tasks": [{"position_m": [50.0 + 10 * k, 40.0]}
                                           for k in range(N)],
                                 "timing.horizon_slots": T})
    model = random_model(rng, kind, N, T)
    slow = dp.DpTables.of(sc, model, reward)
    fast = dp.DpTables.of(sc, model, reward)
    dp.fill_slotwise(slow)
    runs = dp.fill_compiled(fast)
    np.testing.assert_array_equal(fast.V, slow.V)
    np.testing.assert_array_equal(fast.back_task, slow.back_task)
    reached = fast.back_task >= -1
    np.testing.assert_array_equal(fast.back_t[reached], slow.back_t[reached])
    np.testing.assert_array_equal(fast.back_c[reached], slow.back_c[reached])
    # The compiled fill's runs lead back to the same schedule and value as the tables.
    assert dp._backtrack_runs(fast, runs) == dp._backtrack(slow)


@settings(max_examples=15, deadline=None)
@given(st.sampled_from(["pairwise", "reference"]), st.integers(1, 5), st.integers(50, 2000),
       st.integers(0, 2**32 - 1))
def test_a_fill_with_more_runs_than_room_starts_again_with_the_same_result(kind, N, T, seed
                                                                            ) -> None:
    # Room for one run per class: every fill with a second run in some class stops
    # and starts again with room for every instant; cells, runs and schedule as usual.
    rng = np.random.default_rng(seed)
    sc = load_scenario("paper", {"tasks": [{"position_m": [50.0 + 10 * k, 40.0]}
                                           for k in range(N)],
                                 "timing.horizon_slots": T})
    model = random_model(rng, kind, N, T)
    roomy = dp.DpTables.of(sc, model, "exact")
    tight = dp.DpTables.of(sc, model, "exact")
    wide = dp.fill_compiled(roomy)
    kept = dp.RUNS_KEPT
    try:
        dp.RUNS_KEPT = 1
        narrow = dp.fill_compiled(tight)
    finally:
        dp.RUNS_KEPT = kept
    if wide.count.max() > 1:
        assert narrow.start.shape[0] == T + 1  # it started again with room for every instant
    np.testing.assert_array_equal(tight.V, roomy.V)
    np.testing.assert_array_equal(tight.back_task, roomy.back_task)
    np.testing.assert_array_equal(narrow.count, wide.count)
    for a, b in ((narrow.start, wide.start), (narrow.kind, wide.kind),
                 (narrow.task, wide.task)):
        for c, k in enumerate(wide.count):
            np.testing.assert_array_equal(a[:k, c], b[:k, c])
    assert dp._backtrack_runs(tight, narrow) == dp._backtrack_runs(roomy, wide)

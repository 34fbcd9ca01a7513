"""Tests of aoi_des.planning.cycle_paper: the paper's sensing step, solved where it can win.

The sensing step solves eq. (17) only at the sensing times whose upper
bound on ``G_avg`` reaches what a first pass found; these tests check the
bound and that the pick is the one of the full enumeration (every sensing
time solved), on random instances; that the flight times the cache
remembers are the solved ones; that the DP model's cycle figures are the
cycles'; and that flying a losing design only as far as it could still win
gives the designs of full flights.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from aoi_des.model.sensing import attempts_needed, optimal_flight_time, update_success_probability
from aoi_des.planning import cycle as cy
from aoi_des.planning import cycle_design as cd
from aoi_des.planning import cycle_paper as cp
from aoi_des.planning.cycle_design import SensingFlight, average_gain
from aoi_des.planning.transmission_cache import TransmissionCache

instances = st.tuples(
    st.floats(20.0, 500.0), st.floats(0.0, 2 * np.pi),  # target: radius [m], angle [rad]
    st.floats(-300.0, 300.0), st.floats(-300.0, 300.0), st.floats(25.0, 100.0),  # start [m]
    st.integers(0, 20_000),  # start slot
    st.floats(0.0, 1.0),  # previous generation, as a fraction of the start slot
    st.sampled_from([0.9, 0.99, 0.9999]),  # p_th
    st.floats(0.5, 2.0),  # T_t as a multiple of the initial design's
)


def _flight_of(make_scenario, case) -> tuple[SensingFlight, TransmissionCache]:  # type: ignore[no-untyped-def]
    """The sensing flight of one drawn instance (one task, T = 30000), and its cache."""
    r, a, sx, sy, sz, t, gfrac, p_th, _ = case
    sc = make_scenario([(r * np.cos(a), r * np.sin(a))], timing__horizon_slots=30_000,
                       sensing__p_th=p_th)
    assume(np.linalg.norm(np.array([sx, sy, sz]) - sc.bs_position_m) > sc.bs.min_separation_m)
    cache = TransmissionCache()
    return SensingFlight.of(sc, 0, np.array([sx, sy, sz]), t, -gfrac * t, cache), cache


@settings(max_examples=40, deadline=None)
@given(instances)
def test_pruned_sensing_step_is_the_full_enumeration(make_scenario, case) -> None:
    f, _ = _flight_of(make_scenario, case)
    tt_scale = case[-1]
    first = cp._paper_initial_design(f)
    Tt = float(round(first.transmission_slots * tt_scale)) if first is not None else 500.0
    Ts = cp._sensing_times(f, Tt)
    picked = cp._paper_sensing_step(f, Tt)
    if not len(Ts):
        assert picked is None
        return
    G, k, w = cp._step_designs(f, Ts, Tt)
    bound = cp._step_gain_bounds(f, Ts, Tt)
    assert np.all(bound >= G)
    # Each block's bounds bound its rows' bounds of the same kind, hence their gains.
    c, _, _ = cp._step_constants(f, Ts, Tt)
    clf = f.geometry.closest_log_failure
    tight = np.array([cp._tight_gain_bound(c, clf, ts) for ts in Ts])
    assert np.all(tight >= G)
    for lo in range(0, len(Ts), cp.ROW_BLOCK):
        hi = min(len(Ts), lo + cp.ROW_BLOCK)
        assert cp._block_bound(c, clf, Ts, lo, hi, False) >= bound[lo:hi].max()
        assert cp._block_bound(c, clf, Ts, lo, hi, True) >= tight[lo:hi].max()
    i = int(np.argmax(G))
    assert picked == ((int(k[i]), int(w[i])) if np.isfinite(G[i]) else None)


@settings(max_examples=30, deadline=None)
@given(instances)
def test_a_flights_scalar_figures_are_the_vector_functions(make_scenario, case) -> None:
    # evaluate() works on floats (SensingFlight.success_probability,
    # delivery_offset_scalar, the scalar G_avg) and the sensing step on the
    # geometry's stored ln(1 - p): the same numbers, bit for bit, as the
    # documented vector functions.
    f, cache = _flight_of(make_scenario, case)
    sc, (sx, sy, sz, t, gfrac, p_th) = f.scenario, case[2:8]
    assert not f.distance_m.flags.writeable and not f.attempts.flags.writeable
    # The geometry is the start point's, whatever the slot and the horizon.
    other = sc.with_overrides({"timing.horizon_slots": 40_000})
    assert SensingFlight.of(other, 0, np.array([sx, sy, sz]), 7, 0.0, cache).geometry \
        is f.geometry
    xi = sc.sensing.xi_per_m
    k = np.arange(f.kmax + 1)
    for w in (0, 1, 3, int(f.attempts[0]), 10**6):
        ws = np.full(k.shape, w)
        want = update_success_probability(f.distance_m, xi, ws)
        np.testing.assert_array_equal(f.success_probabilities(k, ws), want)
        assert [f.success_probability(int(i), w) for i in k[:: max(1, len(k) // 20)]] == \
            want[:: max(1, len(k) // 20)].tolist()
    np.testing.assert_array_equal(f.attempts, attempts_needed(f.distance_m, xi, p_th))
    need = 3 * sc.sensing.data_per_attempt_bits
    prof = cache.profile(sc, f.positions_m[0], need, 5_000)
    for bits in (0.0, need / 7, need, prof.cum_bits[-1, 0], 2 * prof.cum_bits[-1, 0]):
        assert prof.delivery_offset_scalar(bits) == prof.delivery_offset(np.array([bits]),
                                                                         path=0)[0]
    for P, Ts, D in ((0.95, 12.0, 400.0), (0.99, 3.0, 29_990.0 - t), (0.9, 5.0, np.inf),
                     (0.9, 5.0, 0.0)):
        assert cd._average_gain_scalar(P, Ts, D, t, -gfrac * t, 30_000) == \
            float(average_gain(P, Ts, D, t, -gfrac * t, 30_000))


@settings(max_examples=20, deadline=None)
@given(st.floats(20.0, 900.0), st.integers(0, 2**32 - 1))
def test_remembered_flight_times_are_the_solved_ones(paper, d0, seed) -> None:
    # The cache answers eq. (17) row by row from what it solved before for
    # the same distance: the numbers of a fresh solve, bit for bit, in any
    # order of requests and sizes.
    rng = np.random.default_rng(seed)
    cache = TransmissionCache()
    for _ in range(4):
        Ts = rng.choice(np.arange(2, int(rng.integers(10, 3000))), size=int(rng.integers(1, 300)))
        Ts = Ts.astype(float)
        np.testing.assert_array_equal(
            cache.flight_times(paper, d0, Ts),
            optimal_flight_time(Ts, d0, paper.sensing.xi_per_m, paper.step_m))


@settings(max_examples=15, deadline=None)
@given(st.floats(20.0, 500.0), st.floats(0.0, 2 * np.pi), st.floats(-300.0, 300.0),
       st.floats(-300.0, 300.0), st.floats(25.0, 100.0), st.integers(0, 25_000))
def test_cycle_figures_are_the_cycles(make_scenario, r, a, sx, sy, sz, t) -> None:
    # The DP's model takes duration, sensing time, P and end position
    # without materializing the cycle: the cycle's own numbers.
    sc = make_scenario([(r * np.cos(a), r * np.sin(a))], timing__horizon_slots=30_000)
    x0 = np.array([sx, sy, sz])
    assume(np.linalg.norm(x0 - sc.bs_position_m) > sc.bs.min_separation_m)
    c = cy.optimize_cycle(sc, 0, x0, t, -0.5 * t)
    f = cy.optimize_cycle_figures(sc, 0, x0, t, -0.5 * t)
    assert (c is None) == (f is None)
    if c is not None and f is not None:
        assert (f.duration_slots, f.sensing_slots, f.success_probability) == \
            (c.duration_slots, c.sensing_slots, c.success_probability)
        np.testing.assert_array_equal(f.end_position_m, c.end_position_m)


@settings(max_examples=15, deadline=None)
@given(st.floats(20.0, 500.0), st.floats(0.0, 2 * np.pi), st.floats(-300.0, 300.0),
       st.floats(-300.0, 300.0), st.floats(25.0, 100.0), st.integers(0, 28_000),
       st.floats(0.0, 1.0))
def test_capped_flights_give_the_designs_of_full_flights(make_scenario, r, a, sx, sy, sz, t,
                                                         gfrac) -> None:
    # A sensing step's design is flown only as far as it could still beat
    # the current one: the method's result is the one with full flights.
    sc = make_scenario([(r * np.cos(a), r * np.sin(a))], timing__horizon_slots=30_000)
    x0 = np.array([sx, sy, sz])
    assume(np.linalg.norm(x0 - sc.bs_position_m) > sc.bs.min_separation_m)
    capped = cp.optimize_cycle_paper(sc, 0, x0, t, -gfrac * t, cache=TransmissionCache())
    full_evaluate = SensingFlight.evaluate
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(SensingFlight, "evaluate",
                   lambda self, k, w, iterations=0, at_least=None: full_evaluate(
                       self, k, w, iterations))
        full = cp.optimize_cycle_paper(sc, 0, x0, t, -gfrac * t, cache=TransmissionCache())
    assert capped == full


def test_no_design_delivers_only_where_the_search_finds_none(paper) -> None:
    # Where the bound proves that no design of any task delivers by T, the
    # paper method's first step and the threshold search find none either
    # (nor any design with more attempts than the fewest); it proves some of
    # the starts near the end of the horizon, not the early ones.
    from aoi_des.config.scenario import load_scenario

    sc = load_scenario("paper")
    rng = np.random.default_rng(29)
    cache = TransmissionCache()
    cache.best_snr(sc)
    T = sc.horizon_slots
    proved = 0
    for _ in range(80):
        r, a = rng.uniform(0.0, 450.0), rng.uniform(0.0, 2 * np.pi)
        x = np.array([r * np.cos(a), r * np.sin(a), rng.uniform(25.0, 100.0)])
        t = int(T - rng.integers(1, 2500))
        if not cd.no_design_delivers(sc, x, t, cache):
            continue
        proved += 1
        for task in range(sc.n_tasks):
            f = SensingFlight.of(sc, task, x, t, -1000.0, cache)
            assert cp._paper_initial_design(f) is None
            assert cy.optimize_cycle_threshold(sc, task, x, t, -1000.0, cache=cache) is None
            for k in (0, f.kmax // 2, f.kmax):
                for w in range(f.geometry.attempts_at(k), f.geometry.attempts_at(k) + 4):
                    assert f.evaluate(k, w) is None
    assert proved > 10
    assert not cd.no_design_delivers(sc, np.array([150.0, 80.0, 25.0]), 0, cache)

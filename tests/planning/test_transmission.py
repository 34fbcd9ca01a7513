"""Tests of the transmission phase: the link on the antenna's plane and the flights' cache.

Kinds of test (STYLE.md):

* **exact checks**: the plane link (``aoi_des.config.link``) is the position
  link evaluated on the plane through the antenna; its scalar twins agree
  with the vector functions to 1e-12 relative (numpy's and math's elementary
  functions round differently, nothing else differs);
* **exact behaviour of the cache**: hits, misses, the bound and its
  least-recently-used policy, one scenario per cache, and answers that do
  not depend on what the cache holds (plans with a shared cache equal plans
  without; a flight extended from a stored one equals the flight from the
  start; the no-flight delivery bound refuses only what no flight delivers);
* **against a numerical derivative**: the closed-form gradient of the
  Al-Hourani SNR against Richardson-extrapolated differences (1e-7), and
  the flight it steers against the central-difference flight (same slots,
  bits to 1e-9, points to 1e-6 m).
"""

from __future__ import annotations

import numpy as np
import pytest
from numpy.typing import NDArray

from aoi_des import Scenario, plan
from aoi_des.config import link
from aoi_des.errors import ArgumentError
from aoi_des.planning import cycle as cy
from aoi_des.planning import transmission as tr
from aoi_des.planning.transmission import transmission_profile, transmission_profile_scalar
from aoi_des.planning.transmission_cache import TransmissionCache


@pytest.fixture(scope="module", params=["paper", "uma_av"])
def scenario(request: pytest.FixtureRequest) -> Scenario:
    return request.getfixturevalue(request.param)


def _plane_points(scenario: Scenario, n: int = 500) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(3)
    s = rng.uniform(-3900.0, 3900.0, n)
    z = rng.uniform(scenario.uav.min_height_m, scenario.uav.max_height_m, n)
    return s, z


# --------------------------------------------------------------------------- #
# The link on the plane
# --------------------------------------------------------------------------- #
def test_plane_snr_is_the_snr_at_the_positions_of_the_plane(scenario: Scenario) -> None:
    s, z = _plane_points(scenario)
    bs = scenario.bs_position_m
    direction = np.array([0.6, -0.8])
    pos = np.column_stack([bs[0] + s * direction[0], bs[1] + s * direction[1], z])
    np.testing.assert_allclose(link.plane_snr_db(scenario, s, z), link.snr_db_at(scenario, pos),
                               rtol=1e-12)
    np.testing.assert_allclose(link.plane_bits_per_slot(scenario, s, z),
                               link.bits_per_slot_at(scenario, pos), rtol=1e-12)
    # The SNR depends on the horizontal distance |s| only.
    np.testing.assert_array_equal(link.plane_snr_db(scenario, -s, z),
                                  link.plane_snr_db(scenario, s, z))


def test_plane_scalar_twins_agree_with_the_vector_functions(scenario: Scenario) -> None:
    s, z = _plane_points(scenario)
    vec_snr = link.plane_snr_db(scenario, s, z)
    vec_bits = link.plane_bits_per_slot(scenario, s, z)
    sca_snr = [link.plane_snr_db_scalar(scenario, float(a), float(b))
               for a, b in zip(s, z, strict=True)]
    sca_bits = [link.plane_bits_per_slot_scalar(scenario, float(a), float(b))
                for a, b in zip(s, z, strict=True)]
    assert all(type(x) is float for x in sca_snr + sca_bits)
    np.testing.assert_allclose(sca_snr, vec_snr, rtol=1e-12)
    np.testing.assert_allclose(sca_bits, vec_bits, rtol=1e-12)
    assert (np.asarray(sca_bits) > 0).any() and (np.asarray(sca_bits) == 0).any()


def _assert_scalar_flight_is_the_vector_flight(scenario: Scenario, start: NDArray[np.float64],
                                               need_bits: float, max_slots: int) -> None:
    """The compiled one-path flight from ``start`` flies the vectorised flight of one path."""
    sca = transmission_profile_scalar(scenario, start, need_bits, max_slots)
    vec = transmission_profile(scenario, start[None, :], need_bits, max_slots)
    assert sca.bits.shape == vec.bits.shape
    np.testing.assert_allclose(sca.s, vec.s, rtol=0, atol=1e-9)
    np.testing.assert_allclose(sca.z, vec.z, rtol=0, atol=1e-9)
    # The twins round the step and the bits differently: the flights agree
    # to nanometres and the bits to 1e-9 (the existing agreement test's bound).
    np.testing.assert_allclose(sca.cum_bits, vec.cum_bits, rtol=1e-9)
    assert bool(sca.converged[0]) == bool(vec.converged[0])


def test_scalar_flight_is_the_vector_flight_of_one_path(scenario: Scenario) -> None:
    _assert_scalar_flight_is_the_vector_flight(scenario, np.array([150.0, 80.0, 25.0]),
                                               80e6, 3000)


@pytest.mark.parametrize("start", [(6.0, 3.0, 25.0), (-4.0, 9.0, 30.0), (0.0, 0.0, 60.0),
                                   (150.0, 80.0, 140.0), (30.0, -20.0, 5.0)])
def test_flights_past_the_antenna_and_the_envelope_are_the_vector_flights(
        paper: Scenario, start: tuple[float, float, float]) -> None:
    # Starts beside or above the antenna (the separation disc's push-out) and
    # outside [h_min, h_max] (the step shortened to one): the scalar flight's
    # checks that skip their hypot fly the vector flight, which computes all.
    _assert_scalar_flight_is_the_vector_flight(paper, np.array(start), 80e6, 1500)


# --------------------------------------------------------------------------- #
# The cache
# --------------------------------------------------------------------------- #
def test_cache_answers_a_covered_request_from_the_stored_flight(paper: Scenario) -> None:
    cache = TransmissionCache()
    start = np.array([150.0, 80.0, 25.0])
    first = cache.profile(paper, start, 80e6, 3000)
    assert (cache.hits, cache.misses, len(cache)) == (0, 1, 1)
    # Less data from the same point: the stored flight carried it.
    assert cache.profile(paper, start, 40e6, 3000) is first
    assert (cache.hits, cache.misses) == (1, 1)
    # More data: a longer flight replaces the stored one; its prefix is the old flight.
    longer = cache.profile(paper, start, 160e6, 3000)
    assert longer is not first and (cache.hits, cache.misses, len(cache)) == (1, 2, 1)
    L = first.bits.shape[0]
    np.testing.assert_array_equal(longer.cum_bits[: L + 1], first.cum_bits)
    assert longer.delivery_offset(80e6, path=0)[0] == first.delivery_offset(80e6, path=0)[0]


def test_cache_is_bounded_and_drops_the_least_recently_used(paper: Scenario) -> None:
    cache = TransmissionCache(max_entries=2)
    a, b, c = (np.array([x, 0.0, 25.0]) for x in (100.0, 200.0, 300.0))
    pa = cache.profile(paper, a, 20e6, 500)
    cache.profile(paper, b, 20e6, 500)
    assert cache.profile(paper, a, 20e6, 500) is pa  # a is now the most recent
    cache.profile(paper, c, 20e6, 500)  # drops b
    assert len(cache) == 2
    assert cache.profile(paper, a, 20e6, 500) is pa
    misses = cache.misses
    cache.profile(paper, b, 20e6, 500)
    assert cache.misses == misses + 1
    cache.clear()
    assert len(cache) == 0
    with pytest.raises(ArgumentError, match=r"^max_entries = 0: must be an integer >= 1"):
        TransmissionCache(max_entries=0)


def test_a_cache_serves_one_scenario(paper: Scenario, uma_av: Scenario) -> None:
    cache = TransmissionCache()
    start = np.array([150.0, 80.0, 25.0])
    cache.profile(paper, start, 20e6, 500)
    cache.profile(paper.with_overrides({}), start, 20e6, 500)  # an equal scenario is fine
    with pytest.raises(ArgumentError, match=r"^cache = .*serves scenario 'paper', not 'uma_av'"):
        cache.profile(uma_av, start, 20e6, 500)


def test_a_cache_serves_the_horizons_of_one_scenario(paper: Scenario) -> None:
    # Scenarios that differ only in their horizon (and name) share the
    # flights; anything else is another scenario.
    cache = TransmissionCache()
    start = np.array([150.0, 80.0, 25.0])
    a = cache.profile(paper, start, 20e6, 500)
    misses = cache.misses
    longer = paper.with_overrides({"timing.horizon_slots": 60_000, "name": "longer"})
    assert cache.profile(longer, start, 20e6, 500) is a and cache.misses == misses
    with pytest.raises(ArgumentError, match=r"^cache = .*differs in more than its horizon"):
        cache.profile(paper.with_overrides({"sensing.p_th": 0.9}), start, 20e6, 500)
    # A remembered result is the horizon's own unless it is any horizon's.
    assert cache.remember(paper, "k", lambda: 1) == 1
    assert cache.remember(longer, "k", lambda: 2) == 2
    assert cache.remember(paper, "k", lambda: 3) == 1
    assert cache.remember(paper, "g", lambda: 4, any_horizon=True) == 4
    assert cache.remember(longer, "g", lambda: 5, any_horizon=True) == 4


def test_plans_at_several_horizons_with_one_cache_equal_plans_without(make_scenario) -> None:
    # A campaign's points along T share one cache (experiments.runner): each
    # plan is the one of a fresh cache, cycle for cycle.
    base = make_scenario([(60.0, 30.0), (-40.0, 50.0), (30.0, -70.0)], timing__horizon_slots=3000)
    cache = TransmissionCache()
    for horizon in (3000, 6000, 4500):
        sc = base.with_overrides({"timing.horizon_slots": horizon})
        for policy in ("dp", "greedy", "random"):
            alone = plan(sc, policy)
            shared = plan(sc, policy, cache=cache)
            assert shared.to_frame().equals(alone.to_frame()), (horizon, policy)
            for c1, c2 in zip(alone.cycles, shared.cycles, strict=True):
                np.testing.assert_array_equal(c1.positions_m, c2.positions_m)
                np.testing.assert_array_equal(c1.tx_bits, c2.tx_bits)
    assert cache.hits > 0


def test_plans_with_a_shared_cache_equal_plans_without(make_scenario) -> None:
    sc = make_scenario([(60.0, 30.0), (-40.0, 50.0), (30.0, -70.0)], timing__horizon_slots=6000)
    cache = TransmissionCache()
    for policy in ("dp", "greedy", "random"):
        alone = plan(sc, policy)
        shared = plan(sc, policy, cache=cache)
        assert shared.to_frame().equals(alone.to_frame()), policy
        for c1, c2 in zip(alone.cycles, shared.cycles, strict=True):
            np.testing.assert_array_equal(c1.positions_m, c2.positions_m)
    assert cache.hits > cache.misses > 0


def test_optimize_cycle_uses_the_cache_it_is_given(make_scenario) -> None:
    sc = make_scenario([(60.0, 30.0)], timing__horizon_slots=3000)
    cache = TransmissionCache()
    x0 = np.asarray(sc.uav.start_m, dtype=float)
    c1 = cy.optimize_cycle(sc, 0, x0, 0, 0.0, cache=cache)
    misses = cache.misses
    c2 = cy.optimize_cycle(sc, 0, x0, 0, 0.0, cache=cache)
    assert c1 is not None and c2 is not None and cache.misses == misses
    assert c1.record() == c2.record()


# --------------------------------------------------------------------------- #
# The closed-form gradient (Al-Hourani) against central differences
# --------------------------------------------------------------------------- #
def test_closed_form_plane_gradient_is_the_derivative_of_the_snr(paper: Scenario) -> None:
    # Against Richardson-extrapolated central differences of the vector SNR
    # (error O(h^4) plus rounding ~1e-13 / h): 1e-7 of the gradient's norm.
    s, z = _plane_points(paper)
    s = np.where(np.abs(s) < 20.0, 20.0, s)  # off the cone point above the antenna
    snr, gs, gz = link.plane_snr_gradient(paper, s, z)
    np.testing.assert_array_equal(snr, link.plane_snr_db(paper, s, z))

    def diff(f, h):  # type: ignore[no-untyped-def]
        return (f(h) - f(-h)) / (2 * h)

    def richardson(f, h=1e-2):  # type: ignore[no-untyped-def]
        return (4 * diff(f, h / 2) - diff(f, h)) / 3

    ns = richardson(lambda h: link.plane_snr_db(paper, s + h, z))
    nz = richardson(lambda h: link.plane_snr_db(paper, s, z + h))
    norm = np.hypot(gs, gz)
    assert np.max(np.abs(gs - ns) / norm) < 1e-7
    assert np.max(np.abs(gz - nz) / norm) < 1e-7
    # The scalar twin: the same SNR as plane_snr_function_scalar, the
    # gradient to rounding; 0 along s right above the antenna.
    f = link.plane_snr_gradient_function_scalar(paper)
    g = link.plane_snr_function_scalar(paper)
    sca = np.array([f(float(a), float(b)) for a, b in zip(s, z, strict=True)])
    assert all(f(float(a), float(b))[0] == g(float(a), float(b)) for a, b in zip(s, z, strict=True))
    np.testing.assert_allclose(sca[:, 1], gs, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(sca[:, 2], gz, rtol=1e-12, atol=1e-15)
    assert f(0.0, 60.0)[1] == 0.0 and link.plane_snr_gradient(paper, 0.0, 60.0)[1] == 0.0


@pytest.mark.parametrize("start", [(150.0, 80.0, 25.0), (-90.0, -260.0, 25.0),
                                   (30.0, 5.0, 60.0), (400.0, -300.0, 25.0), (12.0, 0.0, 30.0)])
def test_closed_form_flight_flies_the_central_difference_flight(
        paper: Scenario, monkeypatch: pytest.MonkeyPatch, start: tuple[float, ...]) -> None:
    # The planner's flights follow the closed-form gradient; the central
    # differences of step GRADIENT_STEP_M (what the flight used before, and
    # still uses for channels without a closed form) carry a rounding error
    # of about 1e-10 of the gradient. The two fly the same slots with the
    # same bits to 1e-9 relative, at the same points to 1e-6 m.
    x = np.array(start)
    closed = transmission_profile_scalar(paper, x, 160e6, 30000)
    closed_vec = transmission_profile(paper, x[None, :], 160e6, 30000)
    monkeypatch.setattr(tr, "has_plane_snr_gradient", lambda sc: False)
    diffs = transmission_profile_scalar(paper, x, 160e6, 30000)
    diffs_vec = transmission_profile(paper, x[None, :], 160e6, 30000)
    for a, b in ((closed, diffs), (closed_vec, diffs_vec)):
        assert a.bits.shape == b.bits.shape and bool(a.converged[0]) == bool(b.converged[0])
        np.testing.assert_array_equal(a.bits > 0, b.bits > 0)
        np.testing.assert_allclose(a.cum_bits, b.cum_bits, rtol=1e-9)
        np.testing.assert_allclose(a.s, b.s, rtol=0, atol=1e-6)
        np.testing.assert_allclose(a.z, b.z, rtol=0, atol=1e-6)
        assert a.delivery_offset(160e6, path=0)[0] == b.delivery_offset(160e6, path=0)[0]


@pytest.mark.parametrize("name", ["paper", "uma_av"])
def test_a_longer_flight_goes_on_from_the_stored_one(request: pytest.FixtureRequest,
                                                     name: str) -> None:
    # The cache extends a stored flight from its last slot: the result is
    # the flight computed from the start, bit for bit.
    sc = request.getfixturevalue(name)
    start = np.array([150.0, 80.0, 25.0 if name == "paper" else 40.0])
    cache = TransmissionCache()
    cache.profile(sc, start, 20e6, 30000)
    cache.profile(sc, start, 60e6, 300)  # stops at the horizon
    resumed = cache.profile(sc, start, 200e6, 30000)
    fresh = transmission_profile_scalar(sc, start, 200e6, 30000)
    assert cache.misses == 3
    for f in ("s", "z", "bits", "snr_db", "cum_bits", "converged", "tail_bits"):
        np.testing.assert_array_equal(getattr(resumed, f), getattr(fresh, f), err_msg=f)


def _random_start(rng: np.random.Generator, r_min: float, r_max: float) -> NDArray[np.float64]:
    """A start point [m]: ``r_min..r_max`` from the origin, at a uniform angle, 25-100 m high."""
    r, a = rng.uniform(r_min, r_max), rng.uniform(0.0, 2 * np.pi)
    return np.array([r * np.cos(a), r * np.sin(a), rng.uniform(25.0, 100.0)])


def _random_request(rng: np.random.Generator) -> tuple[NDArray[np.float64], float, int]:
    """A start point 20-500 m out (:func:`_random_start`), bits to send and a slot budget."""
    x = _random_start(rng, 20.0, 500.0)
    return x, float(rng.uniform(1e6, 200e6)), int(rng.integers(1, 1500))


def _armed(scenario: Scenario) -> tuple[TransmissionCache, float]:
    """A cache armed with the envelope's best SNR, and its bound on a slot's bits [bit]."""
    cache = TransmissionCache()
    cache.best_snr(scenario)
    bound = cache.slot_bits_bound(scenario)
    assert bound is not None
    return cache, bound


def test_cannot_deliver_agrees_with_the_flights(paper: Scenario) -> None:
    # Armed by an undelivered flight, the bound refuses only requests that
    # no flight delivers; the flights of the refused requests confirm it.
    rng = np.random.default_rng(5)
    cache = TransmissionCache()
    assert not cache.cannot_deliver(paper, 1e12, 1)  # not armed yet
    cache.profile(paper, np.array([300.0, 0.0, 25.0]), 200e6, 50)
    refused = 0
    for _ in range(60):
        x, need, slots = _random_request(rng)
        p = transmission_profile_scalar(paper, x, need, slots)
        delivered = p.delivery_offset(need, path=0)[0] <= slots
        if cache.cannot_deliver(paper, need, slots):
            refused += 1
            assert not delivered
    assert refused > 5


def test_the_distance_bound_never_refuses_what_a_flight_sends(scenario: Scenario) -> None:
    # For every prefix of a flight (and its tail after convergence), the
    # bits it sent are not refused by the bound from its start point; the
    # bound refuses more than the envelope's alone (Al-Hourani), or the same
    # (TR 36.777: no pathloss floor).
    rng = np.random.default_rng(17)
    cache, _ = _armed(scenario)
    tighter = 0
    for _ in range(40):
        x = _random_start(rng, 0.0, 600.0)
        p = transmission_profile_scalar(scenario, x, 1e12, 1500)
        cum, L = p.cum_bits[:, 0], p.bits.shape[0]
        tail = float(p.tail_bits[0])
        ns = [*range(1, L + 1), *(L + m for m in (1, 10, 500))]
        for n in ns:
            sent = float(cum[n]) if n <= L else float(cum[L]) + (n - L) * tail
            assert not cache.cannot_deliver(scenario, sent, n, x), (x, n)
            need = sent * 1.5 + 1.0
            refused = cache.cannot_deliver(scenario, need, n, x)
            assert refused >= cache.cannot_deliver(scenario, need, n)
            tighter += refused and not cache.cannot_deliver(scenario, need, n)
    assert (tighter > 100) == (scenario.channel.model == "al-hourani")


def test_a_flight_gives_up_only_when_it_cannot_deliver_in_time(paper: Scenario) -> None:
    # With the cache's bound on a slot's bits, a flight that delivers is flown
    # as without it, bit for bit; one that does not stops early, as a prefix
    # of the full flight that does not cover the request; resumed, it is the
    # full flight.
    rng = np.random.default_rng(11)
    _, bound = _armed(paper)
    stopped = 0
    for _ in range(40):
        x, need, slots = _random_request(rng)
        full = transmission_profile_scalar(paper, x, need, slots)
        short = transmission_profile_scalar(paper, x, need, slots, give_up_bits=bound)
        delivered = full.delivery_offset(need, path=0)[0] <= slots
        L = short.bits.shape[0]
        assert short.covers(need, slots) == delivered or bool(full.converged[0])
        for f, n in (("s", L + 1), ("z", L + 1), ("cum_bits", L + 1), ("bits", L),
                     ("snr_db", L)):
            np.testing.assert_array_equal(getattr(short, f), getattr(full, f)[:n], err_msg=f)
        if not short.covers(need, slots):
            stopped += 1
            assert L < slots and not delivered
            resumed = transmission_profile_scalar(paper, x, need, slots, resume=short)
            np.testing.assert_array_equal(resumed.cum_bits, full.cum_bits)
    assert stopped > 5

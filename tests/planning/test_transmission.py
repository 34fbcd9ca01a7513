"""Tests of the transmission phase: the link on the antenna's plane and the flights' cache.

Kinds of test (STYLE.md):

* **exact checks**: the plane link (``aoi_des.config.link``) is the position
  link evaluated on the plane through the antenna; its scalar twins agree
  with the vector functions to 1e-12 relative (numpy's and math's elementary
  functions round differently, nothing else differs);
* **exact behaviour of the cache**: hits, misses, the bound and its
  least-recently-used policy, one scenario per cache, and answers that do
  not depend on what the cache holds (plans with a shared cache equal plans
  without).
"""

from __future__ import annotations

import numpy as np
import pytest

from aoi_des import Scenario, plan
from aoi_des.config import link
from aoi_des.errors import ArgumentError
from aoi_des.planning import cycle as cy
from aoi_des.planning.transmission import (
    TransmissionCache,
    transmission_profile,
    transmission_profile_scalar,
)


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


def test_scalar_flight_is_the_vector_flight_of_one_path(scenario: Scenario) -> None:
    start = np.array([150.0, 80.0, 25.0])
    sca = transmission_profile_scalar(scenario, start, 80e6, 3000)
    vec = transmission_profile(scenario, start[None, :], 80e6, 3000)
    assert sca.bits.shape == vec.bits.shape
    np.testing.assert_allclose(sca.s, vec.s, rtol=0, atol=1e-9)
    np.testing.assert_allclose(sca.z, vec.z, rtol=0, atol=1e-9)
    # The twins round the step and the bits differently: the flights agree
    # to nanometres and the bits to 1e-9 (the existing agreement test's bound).
    np.testing.assert_allclose(sca.cum_bits, vec.cum_bits, rtol=1e-9)
    assert bool(sca.converged[0]) == bool(vec.converged[0])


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

"""Tests of the replication streams (aoi_des.engines.streams) and their use by the engines.

* the definition: block ``r // B`` of seed ``s`` is
  ``Generator(PCG64(SeedSequence(s, spawn_key=(b, 0))))`` and the ``i``-th
  sensing uniform of replication ``r`` is its element ``i B + r mod B``;
  the channel stream is ``SeedSequence(s, spawn_key=(r, 1))``;
* the SimPy engine's reader (``SensingStream``), one uniform at a time or
  in bulk, past its first rows, and the vectorized engine's bulk draws read
  the same numbers;
* hypothesis properties: identity under any split of a range into chunks
  (aligned to blocks or not), for the uniforms and for the engine's totals,
  naive and importance-sampled; the ``i``-th number does not depend on how
  many are drawn;
* the engines bit for bit on ranges that cross block boundaries;
* common random numbers across plans with different numbers of attempts.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import aoi_des
from aoi_des.config.scenario import scenario_from_dict
from aoi_des.engines import streams
from aoi_des.engines.chunk import ChunkResult, simulate_chunk
from aoi_des.engines.streams import (
    BLOCK_SIZE,
    SensingStream,
    block_uniforms,
    channel_stream,
    replication_streams,
    sensing_uniforms,
)
from aoi_des.planning.schedule import Plan

B = BLOCK_SIZE
FIELDS = ("total_aoi", "task_aoi", "peak_aoi", "attempted", "successful", "delivered",
          "log_weight", "replication")


def documented_block(seed: int, block: int, k: int = 0) -> np.random.Generator:
    return np.random.Generator(np.random.PCG64(np.random.SeedSequence(seed, spawn_key=(block, k))))


def assert_same(a: ChunkResult, b: ChunkResult) -> None:
    for f in FIELDS:
        np.testing.assert_array_equal(getattr(a, f), getattr(b, f), err_msg=f)


def small_plan(p_th: float = 0.9, horizon: int = 6000, n_tasks: int = 3) -> Plan:
    doc = aoi_des.load_scenario("paper").to_dict()
    doc["tasks"] = doc["tasks"][:n_tasks]
    sc = scenario_from_dict(doc, {"timing.horizon_slots": horizon, "sensing.p_th": p_th})
    return aoi_des.plan(sc, "dp")


# --------------------------------------------------------------------------- #
# The definition
# --------------------------------------------------------------------------- #
@pytest.mark.parametrize("seed", [0, 1, 2**32 + 5, 2**130 + 7])
def test_blocks_are_the_documented_generators_read_column_major(seed: int) -> None:
    n = 5
    for b in (0, 3, 2**32 + 1):
        flat = documented_block(seed, b).random(n * B)
        U = block_uniforms(seed, b, n)
        assert U.shape == (n, B)
        np.testing.assert_array_equal(U, flat.reshape(n, B))
        for r in (b * B, b * B + 1, b * B + 700, (b + 1) * B - 1):
            expected = flat[np.arange(n) * B + r % B]
            np.testing.assert_array_equal(SensingStream(seed, r).random(n), expected)
            (only,) = replication_streams(seed, r, (streams.SENSING_STREAM,))
            assert [only.random() for _ in range(n)] == expected.tolist()


def test_channel_stream_is_the_documented_generator_per_replication() -> None:
    ref = documented_block(42, 17, streams.CHANNEL_STREAM)
    assert channel_stream(42, 17).random(5).tolist() == ref.random(5).tolist()
    _, chan = replication_streams(42, 17)
    assert chan.standard_normal(3).tolist() == \
        documented_block(42, 17, streams.CHANNEL_STREAM).standard_normal(3).tolist()
    with pytest.raises(streams.SimulationError, match="streams"):
        replication_streams(42, 17, (2,))


def test_reader_grows_past_its_first_rows_and_agrees_with_bulk_draws() -> None:
    seed, r, n = 9, 5 * B + 17, 300            # far beyond the first rows drawn
    one_by_one = SensingStream(seed, r)
    values = [one_by_one.random() for _ in range(n)]
    np.testing.assert_array_equal(values, block_uniforms(seed, 5, n)[:, r % B])
    mixed = SensingStream(seed, r, draws=3)
    out = np.empty(40)
    head = [mixed.random() for _ in range(3)]
    mixed.random(out=out)
    np.testing.assert_array_equal(np.concatenate([head, out, mixed.random(2)]), values[:45])
    # Other replications of the same block, read after the block grew, agree too.
    np.testing.assert_array_equal(SensingStream(seed, r + 1).random(n),
                                  block_uniforms(seed, 5, n)[:, r % B + 1])


def test_readers_in_threads_extend_a_block_consistently() -> None:
    from concurrent.futures import ThreadPoolExecutor
    seed, n = 2**33 + 1, 500     # a block no other test reads, extended many times

    def read(r: int) -> list[float]:
        s = SensingStream(seed, r)
        return [s.random() for _ in range(n)]

    with ThreadPoolExecutor(4) as pool:
        got = list(pool.map(read, range(8)))
    ref = block_uniforms(seed, 0, n)
    for r, values in enumerate(got):
        np.testing.assert_array_equal(values, ref[:, r])


def test_sensing_uniforms_rows_are_the_replications_streams() -> None:
    U = sensing_uniforms(3, B - 5, 2 * B + 9, 7)
    assert U.shape == (B + 14, 7)
    assert U.T.flags.c_contiguous   # draw-major, as the vectorized engine reads it
    for k in (0, 4, 5, 6, B + 4, B + 13):
        np.testing.assert_array_equal(U[k], SensingStream(3, B - 5 + k).random(7))
    assert sensing_uniforms(3, 10, 10, 7).shape == (0, 7)
    assert sensing_uniforms(3, 10, 20, 0).shape == (10, 0)


# --------------------------------------------------------------------------- #
# Properties: chunking, the number of draws
# --------------------------------------------------------------------------- #
@st.composite
def split_ranges(draw, max_start: int = 3 * B, max_length: int = 2 * B + 100):
    start = draw(st.integers(0, max_start))
    stop = start + draw(st.integers(1, max_length))
    cuts = draw(st.lists(st.integers(start + 1, stop - 1), max_size=6, unique=True)) \
        if stop - start > 1 else []
    # Block boundaries inside the range are cut sometimes, not always.
    edges = [start, *sorted(cuts), stop]
    return start, stop, edges


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(rng=split_ranges(), seed=st.integers(0, 2**64), n=st.integers(0, 9))
def test_property_uniforms_do_not_depend_on_the_chunking(rng, seed: int, n: int) -> None:
    start, stop, edges = rng
    whole = sensing_uniforms(seed, start, stop, n)
    parts = [sensing_uniforms(seed, a, b, n) for a, b in itertools.pairwise(edges)]
    np.testing.assert_array_equal(np.concatenate(parts), whole)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2**40), start=st.integers(0, 4 * B), length=st.integers(1, 50),
       n1=st.integers(1, 30), n2=st.integers(1, 30))
def test_property_the_ith_number_does_not_depend_on_how_many_are_drawn(
        seed: int, start: int, length: int, n1: int, n2: int) -> None:
    a = sensing_uniforms(seed, start, start + length, n1)
    b = sensing_uniforms(seed, start, start + length, n2)
    m = min(n1, n2)
    np.testing.assert_array_equal(a[:, :m], b[:, :m])


@pytest.fixture(scope="module")
def plan() -> Plan:
    return small_plan()


@settings(max_examples=25, deadline=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
@given(rng=split_ranges(), seed=st.integers(0, 2**32), tilted=st.booleans())
def test_property_engine_totals_do_not_depend_on_the_chunking(plan: Plan, rng, seed: int,
                                                               tilted: bool) -> None:
    start, stop, edges = rng
    tilt = 1.0 if tilted else None
    whole = simulate_chunk(plan, seed, start, stop, tilt=tilt)
    parts = [simulate_chunk(plan, seed, a, b, tilt=tilt)
             for a, b in itertools.pairwise(edges)]
    assert_same(whole, ChunkResult.concat(parts[::-1]))


def test_engine_passes_do_not_change_the_numbers(plan: Plan, monkeypatch) -> None:
    from aoi_des.engines import vectorized
    ref = simulate_chunk(plan, 4, 100, 5 * B + 3)
    monkeypatch.setattr(vectorized, "PASS_DRAWS", 1)   # one block per pass
    assert_same(simulate_chunk(plan, 4, 100, 5 * B + 3), ref)
    monkeypatch.setattr(vectorized, "PASS_DRAWS", 2**30)   # the whole range in one pass
    assert_same(simulate_chunk(plan, 4, 100, 5 * B + 3), ref)


# --------------------------------------------------------------------------- #
# Engines
# --------------------------------------------------------------------------- #
@pytest.mark.parametrize("tilt", [None, 1.0])
def test_simpy_and_vectorized_agree_across_block_boundaries(plan: Plan, tilt) -> None:
    for a, b in [(B - 40, B + 40), (3 * B - 1, 3 * B + 2)]:
        des = simulate_chunk(plan, 8, a, b, engine="des", tilt=tilt)
        vec = simulate_chunk(plan, 8, a, b, engine="vectorized", tilt=tilt)
        assert des.engine == "des" and vec.engine == "vectorized"
        for f in FIELDS:
            np.testing.assert_array_equal(getattr(des, f), getattr(vec, f), err_msg=f)


def test_sensing_outcomes_are_common_random_numbers_across_plans() -> None:
    """Two plans that share their first cycles but read different numbers of uniforms.

    Plan b is plan a followed by cycles of a task plan a does not serve.
    Each replication reads the same uniforms for the shared cycles under
    both plans, so the AoI of their tasks is equal replication by
    replication, while the other task's is not.
    """
    p = small_plan(0.99, horizon=12000)
    sc = p.scenario
    first = list(p.cycles[:2])
    served = sorted({c.task for c in first})
    other = next(c for c in p.cycles if c.task not in served)
    extra = [other.shifted(first[-1].delivery_slot - other.start_slot)]
    extra.append(other.shifted(extra[0].delivery_slot - other.start_slot))
    a = Plan(sc, "sequence", tuple(first))
    b = Plan(sc, "sequence", tuple(first + extra))
    assert sum(c.attempts for c in b.cycles) > sum(c.attempts for c in a.cycles)
    ra = simulate_chunk(a, 2, 0, 3 * B)
    rb = simulate_chunk(b, 2, 0, 3 * B)
    np.testing.assert_array_equal(ra.task_aoi[:, served], rb.task_aoi[:, served])
    assert len(set(ra.task_aoi[:, served[0]].tolist())) > 1   # the outcomes do vary
    assert not np.array_equal(ra.task_aoi[:, other.task], rb.task_aoi[:, other.task])
    # And the SimPy engine reads them alike.
    db = simulate_chunk(b, 2, B - 3, B + 3, engine="des")
    np.testing.assert_array_equal(db.task_aoi, rb.task_aoi[B - 3:B + 3])


def test_engines_agree_with_more_than_eight_updates_per_task() -> None:
    """A task's updates beyond 8 go to further pattern groups (vectorized kernel)."""
    p = small_plan(0.5, horizon=40000, n_tasks=2)
    per_task = [sum(c.task == n for c in p.cycles) for n in range(2)]
    assert max(per_task) > 16   # three groups or more
    des = simulate_chunk(p, 6, B - 30, B + 30, engine="des")
    vec = simulate_chunk(p, 6, B - 30, B + 30, engine="vectorized")
    for f in FIELDS:
        np.testing.assert_array_equal(getattr(des, f), getattr(vec, f), err_msg=f)
    assert len(set(vec.peak_aoi[:, 0].tolist())) > 3


def test_empty_ranges_and_plans_without_draws(plan: Plan) -> None:
    empty = simulate_chunk(plan, 1, B + 5, B + 5)
    assert len(empty) == 0 and empty.task_aoi.shape == (0, plan.scenario.n_tasks)
    idle = Plan(plan.scenario, "sequence", ())
    T, N = plan.scenario.horizon_slots, plan.scenario.n_tasks
    for engine in ("vectorized", "des"):
        res = simulate_chunk(idle, 1, B - 2, B + 2, engine=engine)
        assert res.task_aoi.tolist() == [[T * (T + 1) // 2] * N] * 4
        assert res.peak_aoi.tolist() == [[T] * N] * 4

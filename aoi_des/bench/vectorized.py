"""The vectorized engine against the SimPy engine and against the random-number floor.

``vectorized_vs_simpy``
    Replications per second of the vectorized engine over the SimPy engine
    (both through :func:`aoi_des.engines.chunk.simulate_chunk`, random
    streams included). Target (issue 13): at least 300.
``vectorized_vs_rng_floor``
    Time per replication of the vectorized engine over the floor: numpy
    drawing the very uniforms the engine reads, in bulk, as the streams
    define them (:mod:`aoi_des.engines.streams`): one Generator per block of
    ``B`` replications, seeded from its SeedSequence, drawing its ``n B``
    uniforms in one call into a reused buffer (so the floor pays neither
    page faults nor memory traffic that a kernel working in cache avoids).
    Reported with it: one Generator drawing ``R x n`` uniforms in one call
    (the floor before the block streams, which ignored seeding), one
    Generator per replication (the former stream definition) and the
    engine's split between materializing the uniforms and the AoI. Target
    (issue 13): at most 2 times the floor.
"""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from aoi_des import Plan
from aoi_des.engines.chunk import simulate_chunk
from aoi_des.engines.streams import BLOCK_SIZE, block_generator, sensing_uniforms
from aoi_des.engines.vectorized import compile_plan, simulate_uniforms

from .sizes import SEED, Sizes
from .timing import interleave, ratios, record, side, stats

__all__ = ["vectorized_vs_rng_floor", "vectorized_vs_simpy"]


def _chunk_timer(plan: Plan, n: int, engine: str) -> Callable[[], float]:
    """Timer: seconds per replication of ``simulate_chunk`` over replications ``0..n-1``."""
    def run() -> float:
        t = time.perf_counter()
        simulate_chunk(plan, SEED, 0, n, engine=engine)
        return (time.perf_counter() - t) / n
    return run


def vectorized_vs_simpy(plan: Plan, s: Sizes) -> dict[str, Any]:
    """The ``vectorized_vs_simpy`` record: replications per second, vectorized / SimPy."""
    a, b = interleave([_chunk_timer(plan, s.vectorized_replications, "vectorized"),
                       _chunk_timer(plan, s.des_replications, "des")], s.repeats)
    return record(
        "vectorized_vs_simpy", "replications per second: vectorized / SimPy (simulate_chunk, "
                               "mean link, streams included)",
        side("vectorized", "replications/s", [1 / x for x in a], load=a.other_load,
             replications=s.vectorized_replications),
        side("SimPy", "replications/s", [1 / x for x in b], load=b.other_load,
             replications=s.des_replications),
        ratios(b, a), 300.0, ">=", "x")


def vectorized_vs_rng_floor(plan: Plan, s: Sizes) -> dict[str, Any]:
    """The ``vectorized_vs_rng_floor`` record: engine / numpy drawing its uniforms."""
    cp = compile_plan(plan)
    R, n = s.vectorized_replications, cp.n_draws
    B = BLOCK_SIZE
    engine = _chunk_timer(plan, R, "vectorized")

    def floor() -> float:
        buf = np.empty((n, B))
        t = time.perf_counter()
        for b in range(-(-R // B)):
            block_generator(SEED, b).random(out=buf)
        return (time.perf_counter() - t) / R

    def one_generator() -> float:
        g = np.random.Generator(np.random.PCG64(SEED))
        t = time.perf_counter()
        g.random((R, n))
        return (time.perf_counter() - t) / R

    def per_generator() -> float:
        m = s.per_generator_replications
        Gen, PCG64, SeedSequence = np.random.Generator, np.random.PCG64, np.random.SeedSequence
        t = time.perf_counter()
        for r in range(m):
            Gen(PCG64(SeedSequence(SEED, spawn_key=(r, 0)))).random(n)
        return (time.perf_counter() - t) / m

    def uniforms() -> float:
        t = time.perf_counter()
        sensing_uniforms(SEED, 0, R, n)
        return (time.perf_counter() - t) / R

    U = sensing_uniforms(SEED, 0, R, n)

    def aoi_part() -> float:
        t = time.perf_counter()
        simulate_uniforms(cp, U)
        return (time.perf_counter() - t) / R

    a, b, c, g, u, v = interleave([engine, floor, per_generator, one_generator, uniforms,
                                   aoi_part], s.repeats)
    return record(
        "vectorized_vs_rng_floor", "time per replication: vectorized engine / numpy drawing "
                                   "the same uniforms in bulk (one Generator per block of "
                                   f"{B} replications, n B uniforms per call)",
        side("vectorized (simulate_chunk)", "us/replication", a, 1e6, replications=R,
             draws_per_replication=n),
        side(f"floor: the block streams, one Generator per {B} replications, n B uniforms "
             "per call", "us/replication", b, 1e6, block_size=B),
        ratios(a, b), 2.0, "<=", "x",
        single_generator_floor=side("one Generator, R x n in one call (no seeding, one "
                                    "array)", "us/replication", g, 1e6),
        ratio_vs_single_generator_floor=statistics.median(ratios(a, g)),
        per_generator_floor=side("one Generator per replication (SeedSequence(seed, "
                                 "spawn_key=(r, 0)) + random(n): the former streams)",
                                 "us/replication", c, 1e6,
                                 replications=s.per_generator_replications),
        ratio_vs_per_generator_floor=statistics.median(ratios(a, c)),
        breakdown={"sensing_uniforms": stats(u, 1e6), "simulate_uniforms": stats(v, 1e6),
                   "unit": "us/replication",
                   "note": "the two steps apart: the (R, n) uniforms materialized "
                           "(streams.sensing_uniforms), then the AoI from that matrix "
                           "(vectorized.simulate_uniforms); the engine fuses them in passes "
                           "of a few blocks kept in cache"},
        notes="the floor draws the uniforms replication r reads (element i B + r mod B of "
              "block r // B's stream) exactly as the engine does, without the AoI; the "
              "engine's excess over it is its kernel (one reduction per cycle over its "
              "attempts' rows, table look-ups per task)")

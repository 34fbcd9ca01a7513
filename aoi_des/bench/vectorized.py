"""The vectorized engine against the SimPy engine and against the random-number floor.

``vectorized_vs_simpy``
    Replications per second of the vectorized engine over the SimPy engine
    (both through :func:`aoi_des.engines.chunk.simulate_chunk`, random
    streams included). Target: at least 200.
``vectorized_vs_rng_floor``
    Time per replication of the vectorized engine over the floor: one
    PCG64 Generator drawing the same ``R x n_draws`` uniforms in one call.
    That floor ignores the per-replication streams the engine must honour
    (results independent of chunking), so the per-replication-Generator
    floor (``R`` Generators, each drawing ``n_draws``) is reported too, with
    the engine's split between computing the uniforms and the AoI. Target:
    at most 3 times the single-Generator floor.
"""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from aoi_des import Plan
from aoi_des.engines.chunk import simulate_chunk
from aoi_des.engines.streams import sensing_uniforms
from aoi_des.engines.vectorized import compile_plan, simulate_uniforms

from .simpy_engine import replication_rngs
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
        ratios(b, a), 200.0, ">=", "x")


def vectorized_vs_rng_floor(plan: Plan, s: Sizes) -> dict[str, Any]:
    """The ``vectorized_vs_rng_floor`` record: engine / one Generator, per replication."""
    cp = compile_plan(plan)
    R, n = s.vectorized_replications, cp.n_draws
    engine = _chunk_timer(plan, R, "vectorized")

    def floor() -> float:
        g = np.random.Generator(np.random.PCG64(SEED))
        t = time.perf_counter()
        g.random((R, n))
        return (time.perf_counter() - t) / R

    def per_generator() -> float:
        m = s.per_generator_replications
        t = time.perf_counter()
        for rng in replication_rngs(0, m):
            rng.random(n)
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

    a, b, c, u, v = interleave([engine, floor, per_generator, uniforms, aoi_part], s.repeats)
    return record(
        "vectorized_vs_rng_floor", "time per replication: vectorized engine / one PCG64 "
                                   "Generator drawing the same R x n uniforms in one call",
        side("vectorized (simulate_chunk)", "us/replication", a, 1e6, replications=R,
             draws_per_replication=n),
        side("floor: one Generator, R x n in one call", "us/replication", b, 1e6),
        ratios(a, b), 3.0, "<=", "x",
        per_generator_floor=side("floor: one Generator per replication (replication_streams "
                                 "+ random(n))", "us/replication", c, 1e6,
                                 replications=s.per_generator_replications),
        ratio_vs_per_generator_floor=statistics.median(ratios(a, c)),
        breakdown={"sensing_uniforms": stats(u, 1e6), "simulate_uniforms": stats(v, 1e6),
                   "unit": "us/replication"},
        notes="the engine must give replication r the numbers of its own stream "
              "(SeedSequence(seed, spawn_key=(r, 0))), which sensing_uniforms computes with a "
              "numpy transcription of SeedSequence and PCG64: the one-Generator floor is a "
              "bound the design cannot reach, the per-replication-Generator floor is what it "
              "replaces")

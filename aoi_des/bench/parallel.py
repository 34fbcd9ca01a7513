"""Parallel speedup of a SimPy Monte Carlo run, next to the machine's own scaling.

``parallel_speedup``
    Wall time of a SimPy Monte Carlo run (:func:`aoi_des.simulate`,
    ``engine="des"``) on one worker over two loky workers, sized to about
    20 s of work on one worker. Reported with two baselines of the
    machine's scaling, timed in the same interleaved sequence (busy 1,
    busy 2, engine 1, engine 2, run 1, run 2, ...): two pure-Python busy
    loops in two processes against one, started together (what two cores
    give a tiny working set), and two independent SimPy processes against
    one (what they give this engine's work, without loky). Target: at
    least 1.8.
"""

from __future__ import annotations

import math
import statistics
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from aoi_des import Plan, simulate
from aoi_des.engines.chunk import simulate_chunk

from .processes import busy_loops, engine_processes, plan_file
from .sizes import SEED, Sizes
from .timing import interleave, ratios, record, side

__all__ = ["parallel_speedup"]


def _baseline(one: Sequence[float], two: Sequence[float], labels: tuple[str, str],
              definition: str, **fields: Any) -> dict[str, Any]:
    """A scaling baseline: ``2 x one / two`` per repeat, with both sides."""
    r = ratios(one, two, factor=2.0)
    return {"ratio": statistics.median(r), "ratio_min": min(r), "ratio_max": max(r),
            "samples": r, "one_process_s": side(labels[0], "s", one),
            "two_processes_s": side(labels[1], "s", two), **fields, "definition": definition}


def _busy_iterations(busy_loop_s: float) -> int:
    """Iterations of a busy loop that lasts about ``busy_loop_s`` alone (at least 10^5)."""
    n_it = 500_000
    return max(100_000, int(n_it * busy_loop_s / busy_loops(1, n_it)))


def parallel_speedup(plan: Plan, s: Sizes, tmp: Path) -> dict[str, Any]:
    """The ``parallel_speedup`` record: 1 worker / 2 loky workers, wall time."""
    t = time.perf_counter()
    simulate_chunk(plan, SEED, 0, 50, engine="des")
    spr = (time.perf_counter() - t) / 50
    R = max(100, math.ceil(s.parallel_work_s / spr))
    R_engine = max(20, math.ceil(s.engine_scaling_s / spr))
    sc = plan.scenario
    plan_path = plan_file(plan, tmp)

    def run(jobs: int) -> Callable[[], float]:
        def f() -> float:
            t = time.perf_counter()
            simulate(sc, "dp", replications=R, seed=SEED, n_jobs=jobs, engine="des",
                     plans={"dp": plan})
            return time.perf_counter() - t
        return f

    # Start the loky workers (they stay up between calls) before timing.
    simulate(sc, "dp", replications=8, seed=SEED, n_jobs=2, engine="des", plans={"dp": plan},
             chunk_size=2)
    n_it = _busy_iterations(s.busy_loop_s)
    busy_loops(2, n_it)
    one, two, e1, e2, a, b = interleave(
        [lambda: busy_loops(1, n_it), lambda: busy_loops(2, n_it),
         lambda: engine_processes(1, plan_path, R_engine),
         lambda: engine_processes(2, plan_path, R_engine), run(1), run(2)],
        s.repeats, warmup=False)
    raw = _baseline(one, two, ("one busy loop", "two busy loops together (slowest)"),
                    "2 x (one pure-Python busy loop alone) / (two identical loops started "
                    "together, the slowest): 2.0 on two free cores", iterations=n_it)
    eng = _baseline(e1, e2, ("one SimPy process", "two SimPy processes together (slowest)"),
                    "2 x (one process running simulate_chunk(engine='des') alone) / (two "
                    "identical processes started together, the slowest): the hardware's "
                    "scaling for this engine's work, without loky", replications=R_engine)
    speedup = ratios(a, b)
    return record(
        "parallel_speedup", "wall time of a SimPy Monte Carlo run: 1 worker / 2 loky workers",
        side("1 worker (simulate, engine='des', n_jobs=1)", "s", a, replications=R),
        side("2 workers (n_jobs=2, loky)", "s", b, replications=R),
        speedup, 1.8, ">=", "x", raw_machine_scaling=raw, engine_scaling=eng,
        speedup_over_raw_scaling=statistics.median(ratios(speedup, raw["samples"])),
        speedup_over_engine_scaling=statistics.median(ratios(speedup, eng["samples"])),
        notes=f"about {s.parallel_work_s:g} s of work on one worker ({R} replications at "
              f"{spr * 1e3:.3f} ms); two CPU-bound processes scale by {raw['ratio']:.2f}x "
              f"(busy loops) and {eng['ratio']:.2f}x (independent SimPy processes) on this "
              "machine")

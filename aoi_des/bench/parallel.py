"""Parallel speedup of a SimPy Monte Carlo run, against the machine's own ceiling.

``parallel_speedup``
    Wall time of a SimPy Monte Carlo run (:func:`aoi_des.simulate`,
    ``engine="des"``, naive sampling) on one worker over two loky workers,
    sized to about 20 s of work on one worker. Target: at least 0.95 of
    the ceiling below, measured in the same run (the target is 0.95 times
    the ceiling's median; ``fraction_of_ceiling`` is the median over the
    repeats of speedup / ceiling).
``parallel_ceiling``
    The machine's ceiling for that work: the same replications run by one
    process alone over two independent processes started together, each
    running half of them, without joblib, timed from their release to the
    last one's result (:func:`~aoi_des.bench.processes.split_engine_processes`).
    What no driver can beat on this machine: a VM's two vCPUs that share a
    core, or other programs, show here. Target: at least 1.8 (what two free
    cores give this engine).

Both rows come from one interleaved sequence (busy 1, busy 2, ceiling 1,
ceiling 2, run 1, run 2, ...), with a third baseline: two pure-Python busy
loops in two processes against one, started together (what two cores give
a tiny working set). The driver's own costs (the pilot chunk, chunk
dispatch and results, the statistics) are measured from the same run:
``driver_overhead`` compares each driver run with the ceiling's process of
the same worker count.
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

from .processes import busy_loops, plan_file, split_engine_processes
from .sizes import SEED, Sizes
from .timing import interleave, ratios, record, side

__all__ = ["ROWS", "parallel_speedup"]

#: The rows :func:`parallel_speedup` returns, in order.
ROWS = ("parallel_speedup", "parallel_ceiling")

#: Fraction of the ceiling the driver must reach.
CEILING_FRACTION = 0.95


def _baseline(one: Sequence[float], two: Sequence[float], labels: tuple[str, str],
              definition: str, factor: float = 2.0, **fields: Any) -> dict[str, Any]:
    """A scaling baseline: ``factor x one / two`` per repeat, with both sides."""
    r = ratios(one, two, factor=factor)
    return {"ratio": statistics.median(r), "ratio_min": min(r), "ratio_max": max(r),
            "samples": r, "one_process_s": side(labels[0], "s", one),
            "two_processes_s": side(labels[1], "s", two), **fields, "definition": definition}


def _busy_iterations(busy_loop_s: float) -> int:
    """Iterations of a busy loop that lasts about ``busy_loop_s`` alone (at least 10^5)."""
    n_it = 500_000
    return max(100_000, int(n_it * busy_loop_s / busy_loops(1, n_it)))


def _driver_overhead(run1: Sequence[float], run2: Sequence[float], one: Sequence[float],
                     two: Sequence[float]) -> dict[str, Any]:
    """Each driver run over the ceiling's process(es) of the same worker count, per repeat."""
    return {"one_worker": statistics.median(ratios(run1, one)),
            "two_workers": statistics.median(ratios(run2, two)),
            "one_worker_samples": ratios(run1, one), "two_workers_samples": ratios(run2, two),
            "definition": "driver wall time / the same replications in independent processes "
                          "without joblib (1 worker: one process; 2 workers: two processes, "
                          "half each): 1 + the driver's share (pilot chunk, dispatch, results, "
                          "statistics, load imbalance at the end)"}


def parallel_speedup(plan: Plan, s: Sizes, tmp: Path) -> list[dict[str, Any]]:
    """The ``parallel_speedup`` and ``parallel_ceiling`` records, from one interleaved run."""
    t = time.perf_counter()
    simulate_chunk(plan, SEED, 0, 50, engine="des")
    spr = (time.perf_counter() - t) / 50
    R = max(100, math.ceil(s.parallel_work_s / spr))
    sc = plan.scenario
    plan_path = plan_file(plan, tmp)

    def run(jobs: int) -> Callable[[], float]:
        def f() -> float:
            t = time.perf_counter()
            # Naive sampling: the replications the ceiling's processes run.
            simulate(sc, "dp", replications=R, seed=SEED, n_jobs=jobs, engine="des",
                     plans={"dp": plan}, estimator="naive")
            return time.perf_counter() - t
        return f

    # Start the loky workers (they stay up between calls) before timing.
    simulate(sc, "dp", replications=8, seed=SEED, n_jobs=2, engine="des", plans={"dp": plan},
             chunk_size=2, estimator="naive")
    n_it = _busy_iterations(s.busy_loop_s)
    busy_loops(2, n_it)
    one, two, c1, c2, a, b = interleave(
        [lambda: busy_loops(1, n_it), lambda: busy_loops(2, n_it),
         lambda: split_engine_processes(1, plan_path, R),
         lambda: split_engine_processes(2, plan_path, R), run(1), run(2)],
        s.repeats, warmup=False)
    raw = _baseline(one, two, ("one busy loop", "two busy loops together (slowest)"),
                    "2 x (one pure-Python busy loop alone) / (two identical loops started "
                    "together, the slowest): 2.0 on two free cores", iterations=n_it)
    ceiling = ratios(c1, c2)
    speedup = ratios(a, b)
    fraction = ratios(speedup, ceiling)
    ceiling_median = statistics.median(ceiling)
    overhead = _driver_overhead(a, b, c1, c2)
    work = (f"{R} SimPy replications of the paper scenario's dp plan ({spr * 1e3:.3f} ms "
            f"each, about {s.parallel_work_s:g} s on one core)")
    speed = record(
        "parallel_speedup", "wall time of a SimPy Monte Carlo run: 1 worker / 2 loky workers",
        side("1 worker (simulate, engine='des', n_jobs=1)", "s", a, replications=R),
        side("2 workers (n_jobs=2, loky)", "s", b, replications=R),
        speedup, CEILING_FRACTION * ceiling_median, ">=", "x", raw_machine_scaling=raw,
        ceiling=ceiling_median, fraction_of_ceiling=statistics.median(fraction),
        fraction_of_ceiling_samples=fraction, driver_overhead=overhead,
        speedup_over_raw_scaling=statistics.median(ratios(speedup, raw["samples"])),
        notes=f"{work}; target {CEILING_FRACTION:g} x the ceiling of this run "
              f"({ceiling_median:.3g}x, parallel_ceiling); two busy loops scale by "
              f"{raw['ratio']:.2f}x")
    ceil = record(
        "parallel_ceiling", "the machine's ceiling for that work: one process / two "
        "independent processes with half the replications each, without joblib",
        side("one process, all replications", "s", c1, replications=R),
        side("two processes started together, half each (until both are done)", "s", c2,
             replications=R),
        ceiling, 1.8, ">=", "x", speedup_over_ceiling=statistics.median(fraction),
        notes=f"{work}; the speedup of the driver is {statistics.median(fraction):.3g} of "
              f"this ceiling (target >= {CEILING_FRACTION:g}); the driver's wall time over "
              f"the ceiling's processes: {overhead['one_worker']:.3f} (1 worker), "
              f"{overhead['two_workers']:.3f} (2 workers)")
    return [speed, ceil]

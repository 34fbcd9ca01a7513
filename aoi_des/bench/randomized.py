"""The random baseline as a distribution over task orders: what its order pool costs.

``randomized_policy``
    Side a: ``simulate(sc, "random", replications=R, seed=SEED, n_jobs=1,
    replications_per_order=50)`` on the paper scenario (its own ``p_th``),
    the policy as a distribution: replication ``r`` runs order ``r // 50``
    of the pool (:mod:`aoi_des.engines.pool`), so the run plans ``K = R /
    50`` orders. Side b: the old way, one order drawn once,
    ``simulate(sc, "random", replications=R, plans={"random": plan(sc,
    "random", seed=SEED)}, n_jobs=1)``. Both in wall time per replication,
    planning included, on a freshly built scenario.

    Every repeat starts from a fresh process state: the pool's process
    caches (in :mod:`aoi_des.caches`: the planned orders
    ``engines.pool.plans`` and the order caches ``engines.pool.order_caches``)
    are emptied before each call of either side
    (untimed), so that every repeat of side a plans its K orders as a fresh
    worker would, and afterwards (the suite's later measurements find
    nothing left over). With ``n_jobs=1`` the "worker" is this process, so
    the record can read what the run planned: each order's
    ``planning_time_s`` and the :class:`~aoi_des.planning.randomized.OrderCache`
    counters (cycles computed = misses, served by task prefix = hits, a
    hit being a redraw of ``random``, the end-of-order "does any task
    still fit" check, or a prefix shared with an earlier order).

    Target: the pool's cost per replication at most 1/20 of planning one
    order per replication -- the per-repeat ratio ``a / (median planning
    time per order of that repeat)`` at most :data:`TARGET` (0.05). With 50
    replications per order the floor is ``1/50 = 0.02`` plus the
    simulation's own cost; a pool that re-planned an order per chunk, or
    per replication, misses it. The ratio is of two figures of the same
    run, so the machine's speed cancels. The measurement is also met only
    when every repeat planned all K orders (the caches were emptied) and
    gave the same means (the runs are seeded).

The record also gives the ratio a / b (what treating the baseline as a
distribution costs over simulating one order), and what that cost buys:
the relative half-width of both intervals. Side b's interval covers only
the sensing outcomes of one order; side a's covers the orders too (its
interval comes from the K order means, with K - 1 degrees of freedom, and
is flagged unreliable below 10 orders), and b's interval need not hold the
distribution's mean at all (``b_interval_holds_a_mean``).
"""

from __future__ import annotations

import math
import statistics
import time
from collections.abc import Callable
from typing import Any

from aoi_des import caches, simulate
from aoi_des import plan as make_plan
from aoi_des.engines import pool  # noqa: F401  (registers the pool's caches)

from .scenarios import paper_scenario
from .sizes import SEED, Sizes
from .timing import interleave, ratios, record, side, stats

__all__ = ["PER_ORDER", "POLICY", "POOL_CACHES", "TARGET", "clear_process_caches",
           "randomized_policy"]

#: The pool's caches in the registry (:mod:`aoi_des.caches`).
POOL_CACHES = ("engines.pool.plans", "engines.pool.order_caches",
               "engines.pool.transmission_caches")

#: The randomized policy measured (a uniformly random task each cycle).
POLICY = "random"
#: Replications per order of side a (the default of ``simulate``).
PER_ORDER = 50
#: Target of ``a / planning time per order`` (the pool at least 20 times cheaper than
#: planning an order per replication).
TARGET = 0.05

_INTERVAL = ("mean", "std", "half_width", "relative_half_width", "ci_low", "ci_high",
             "estimator", "reliable", "orders")


def clear_process_caches() -> None:
    """Empty the pool's process caches: planned orders and order caches (a fresh worker)."""
    caches.clear(POOL_CACHES)


def _interval(summary: Any) -> dict[str, Any]:
    """The interval fields of a one-policy ``SimulationResult.summary``."""
    row = summary.iloc[0]
    out: dict[str, Any] = {}
    for key in _INTERVAL:
        v = row[key]
        if key == "estimator":
            out[key] = str(v)
        elif key == "reliable":
            out[key] = bool(v)
        elif key == "orders":
            out[key] = None if v is None or (isinstance(v, float) and math.isnan(v)) else int(v)
        else:
            out[key] = float(v)
    return out


def _spread(xs: list[float]) -> dict[str, Any]:
    """Median, minimum, maximum and count of ``xs`` (no samples: there are K per repeat)."""
    out = stats(xs)
    del out["samples"]
    return {**out, "n": len(xs)}


def _pool_timer(R: int, runs: list[dict[str, Any]]) -> Callable[[], float]:
    """Timer: seconds per replication of the pooled run (side a); ``runs`` gets what it planned."""
    def run() -> float:
        sc = paper_scenario()
        clear_process_caches()
        t = time.perf_counter()
        res = simulate(sc, POLICY, replications=R, seed=SEED, n_jobs=1,
                       replications_per_order=PER_ORDER)
        wall = time.perf_counter() - t
        plans = [v[0] for v in caches.cache(POOL_CACHES[0]).values() if v[0] is not None]
        order_caches = caches.cache(POOL_CACHES[1]).values()
        flights = caches.cache(POOL_CACHES[2]).values()
        runs.append({"wall_s": wall,
                     "plan_times_s": [float(p.planning_time_s) for p in plans],
                     "cycles_per_order": [len(p.cycles) for p in plans],
                     "hits": sum(c.hits for c in order_caches),
                     "misses": sum(c.misses for c in order_caches),
                     "flight_hits": sum(f.hits for f in flights),
                     "flight_misses": sum(f.misses for f in flights),
                     "interval": _interval(res.summary)})
        clear_process_caches()
        return wall / R
    return run


def _single_timer(R: int, runs: list[dict[str, Any]]) -> Callable[[], float]:
    """Timer: seconds per replication of one order planned once (side b)."""
    def run() -> float:
        sc = paper_scenario()
        clear_process_caches()
        t = time.perf_counter()
        p = make_plan(sc, POLICY, seed=SEED)
        res = simulate(sc, POLICY, replications=R, seed=SEED, plans={POLICY: p}, n_jobs=1)
        wall = time.perf_counter() - t
        runs.append({"wall_s": wall, "plan_time_s": float(p.planning_time_s),
                     "cycles": len(p.cycles), "interval": _interval(res.summary)})
        return wall / R
    return run


def randomized_policy(s: Sizes) -> dict[str, Any]:
    """The ``randomized_policy`` record (the module docstring)."""
    R = s.randomized_replications
    K = math.ceil(R / PER_ORDER)
    # Imports and first-call costs, untimed (a small scenario: one task, a short horizon).
    simulate(paper_scenario(3000, 1), POLICY, replications=2 * PER_ORDER, seed=SEED, n_jobs=1)
    pool_runs: list[dict[str, Any]] = []
    single_runs: list[dict[str, Any]] = []
    a, b = interleave([_pool_timer(R, pool_runs), _single_timer(R, single_runs)], s.repeats,
                      warmup=False)
    clear_process_caches()
    per_repeat_plan = [statistics.median(r["plan_times_s"]) for r in pool_runs]
    ratio_samples = ratios(a, per_repeat_plan)
    a_over_b = ratios(a, b)
    all_plan = [x for r in pool_runs for x in r["plan_times_s"]]
    planned = [len(r["plan_times_s"]) for r in pool_runs]
    hits = [r["hits"] / len(r["plan_times_s"]) for r in pool_runs]
    misses = [r["misses"] / len(r["plan_times_s"]) for r in pool_runs]
    ia, ib = pool_runs[0]["interval"], single_runs[0]["interval"]
    same = (all(r["interval"]["mean"] == ia["mean"] for r in pool_runs)
            and all(r["interval"]["mean"] == ib["mean"] for r in single_runs))
    ok = same and all(n == K for n in planned)
    holds = ib["ci_low"] <= ia["mean"] <= ib["ci_high"]
    share = [sum(r["plan_times_s"]) / r["wall_s"] for r in pool_runs]
    cache = {"hits_per_order": statistics.median(hits),
             "misses_per_order": statistics.median(misses),
             "hits": [r["hits"] for r in pool_runs], "misses": [r["misses"] for r in pool_runs],
             "flight_hits": [r["flight_hits"] for r in pool_runs],
             "flight_misses": [r["flight_misses"] for r in pool_runs]}
    med_ab = statistics.median(a_over_b)
    med_plan = statistics.median(all_plan)
    return record(
        "randomized_policy", "time per replication of the random policy as a distribution "
                             f"(pool of {K} orders, {PER_ORDER} replications each, planning "
                             "included) / planning one order",
        side(f"random as a distribution (simulate, replications_per_order={PER_ORDER}, "
             f"{K} orders planned)", "ms/replication", a, 1e3, replications=R, orders=K,
             orders_planned=planned, planning_share=stats(share)),
        side("random as one order drawn once (plan + simulate(plans=...))", "ms/replication",
             b, 1e3, replications=R, orders=1,
             plan_time_s=stats([r["plan_time_s"] for r in single_runs])),
        ratio_samples, TARGET, "<=", "x (a / one order's planning)", extra_ok=ok,
        policy=POLICY, replications_per_order=PER_ORDER,
        ratio_a_over_b=stats(a_over_b),
        plan_time_per_order_s=_spread(all_plan),
        plan_time_per_order_per_repeat_s=per_repeat_plan,
        cycles_per_order=_spread([float(x) for r in pool_runs for x in r["cycles_per_order"]]),
        order_cache=cache,
        interval_a=ia, interval_b=ib,
        b_interval_holds_a_mean=bool(holds),
        deterministic=bool(same),
        notes=(f"a / b = {med_ab:.3g}; planning per order {med_plan:.3g} s (median of "
               f"{len(all_plan)}), {cache['misses_per_order']:.3g} cycles computed and "
               f"{cache['hits_per_order']:.3g} served by the OrderCache per order; relative "
               f"half-width a {ia['relative_half_width']:.3g} ({K} orders, outcomes and "
               f"orders) vs b {ib['relative_half_width']:.3g} (one order's outcomes"
               f"{'' if holds else ', its interval misses the distribution mean'}); target: "
               f"a <= {TARGET:g} x one order's planning (each repeat plans its orders afresh: "
               "the pool's process caches are emptied between repeats)"))

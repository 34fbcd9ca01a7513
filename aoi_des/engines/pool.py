"""Order pools: the worker payload of a randomized policy.

A randomized policy (:mod:`aoi_des.planning.randomized`) is a distribution
over task orders, so its expected total AoI averages over orders as well as
over sensing outcomes. Its replications are grouped by order: replication
``r`` runs order ``k = r // m`` of the pool (``m = per_order`` replications
per order), order ``k`` being drawn from the stream of ``(seed, k)``. A run
of ``n`` replications therefore samples ``ceil(n / m)`` orders, more as the
run grows, and the estimators (:mod:`aoi_des.experiments.estimators`) treat
each order as a *cluster*: the interval of the mean comes from the order
means, so it covers the variation over orders and over outcomes together.

Why a pool and not one order per replication: planning an order (a dozen
cycle optimizations) costs about 0.3 s on the paper scenario, some 10^5
times a vectorized replication. Sharing an order between ``m``
replications costs little precision -- the spread of the total AoI over
orders is tens of times its spread over sensing outcomes, so the variance
of the mean is ``(s_order^2 + s_outcome^2 / m) / K`` with the first term
dominating -- and makes the run ``m`` times cheaper.

Where orders are planned: on the workers, in the chunks that need them
(:func:`run_work`). Each process keeps the orders it planned
(:data:`PLANS_KEPT`) and one :class:`~aoi_des.planning.randomized.OrderCache`
per scenario, so the chunks of one order on one worker plan it once and
orders share the cycles of their common prefixes. Planning is
deterministic, so an order is the same on every worker.
"""

from __future__ import annotations

import dataclasses
from collections import OrderedDict
from dataclasses import dataclass, field
from typing import Any

from aoi_des.config.scenario import Scenario
from aoi_des.engines.chunk import ChunkResult, compiled, payload, run_chunk
from aoi_des.engines.closed_loop import ClosedLoopWork, run_closed_loop
from aoi_des.engines.importance import Tilt
from aoi_des.engines.records import OrderInfo
from aoi_des.engines.vectorized import CompiledPlan, all_success, plan_tilt
from aoi_des.errors import SimulationError
from aoi_des.planning.expected import expected_total_aoi
from aoi_des.planning.policies import plan as make_plan
from aoi_des.planning.randomized import RANDOMIZED, OrderCache
from aoi_des.planning.schedule import Plan

__all__ = ["DEFAULT_PER_ORDER", "OrderPool", "Work", "run_work"]

#: Replications per order by default (see the module docstring).
DEFAULT_PER_ORDER = 50
#: Planned orders one process keeps (a paper-scenario plan holds about 1 MB).
PLANS_KEPT = 64
#: Order caches one process keeps (one per scenario and planner setting).
CACHES_KEPT = 4


@dataclass(frozen=True)
class OrderPool:
    """The orders of one randomized policy in one run: what a worker needs to plan them.

    Attributes
    ----------
    scenario : Scenario
    policy : {"random", "random-round"}
    seed : int
        Root seed of the orders (the run's seed).
    per_order : int
        Replications per order, ``m >= 1``.
    cycle_method : str or None
        One-cycle optimizer (None: the scenario's).
    engine, link : str
        The engine and link model the orders' payloads are made for.
    planned : tuple of (int, payload, OrderInfo)
        Orders planned beforehand (by a campaign's planning workers, or read
        from its store), shipped with the pool so that the workers running
        their chunks do not plan them again; the others are planned where
        they are needed. Not part of the pool's identity.
    """

    scenario: Scenario
    policy: str
    seed: int
    per_order: int
    cycle_method: str | None = None
    engine: str = "vectorized"
    link: str = "mean"
    planned: tuple[tuple[int, Plan | CompiledPlan, OrderInfo], ...] = field(
        default=(), compare=False, repr=False)

    def __post_init__(self) -> None:
        if self.policy not in RANDOMIZED:
            raise SimulationError("policy", self.policy, f"is not a randomized policy "
                                  f"{RANDOMIZED}")
        m = self.per_order
        if isinstance(m, bool) or not isinstance(m, int) or m < 1:
            raise SimulationError("replications_per_order", m, "must be an integer >= 1")

    def order_of(self, replication: int) -> int:
        """The order replication ``replication`` runs."""
        return int(replication) // self.per_order

    def plan(self, k: int) -> Plan:
        """The plan of order ``k`` (planned once per process; again when only its
        payload was shipped)."""
        p = _planned(self, k)[0]
        if p is None:
            p = _planned(dataclasses.replace(self, planned=()), k)[0]
        assert p is not None  # planned here
        return p

    def info(self, k: int) -> OrderInfo:
        """The figures of order ``k`` (:class:`~aoi_des.engines.records.OrderInfo`)."""
        return _planned(self, k)[2]

    def work(self, k: int) -> Plan | CompiledPlan:
        """The chunk payload of order ``k`` (:func:`aoi_des.engines.chunk.payload`)."""
        return _planned(self, k)[1]

    def adopt(self, k: int, plan: Plan) -> None:
        """Keep an order planned elsewhere (e.g. by a planning worker) as order ``k``.

        Raises
        ------
        SimulationError
            If ``plan`` is not order ``k`` of this pool.
        """
        if (plan.policy, plan.seed, plan.order) != (self.policy, self.seed, k) \
                or plan.scenario != self.scenario:
            raise SimulationError("plan", f"{plan.policy} order {plan.order}",
                                  f"is not order {k} of this pool of {self.policy!r} orders")
        _planned(self, k, plan)

    def for_engine(self, engine: str, link: str) -> OrderPool:
        """The same orders, for another engine and link model."""
        return OrderPool(self.scenario, self.policy, self.seed, self.per_order,
                         self.cycle_method, engine, link)

    def with_planned(self, orders: dict[int, tuple[Plan | CompiledPlan, OrderInfo]]
                     ) -> OrderPool:
        """The same pool carrying orders planned elsewhere (payloads for its engine and link)."""
        return dataclasses.replace(self, planned=tuple(
            (int(k), w, info) for k, (w, info) in sorted(orders.items())))


Work = Plan | CompiledPlan | OrderPool | ClosedLoopWork
"""A chunk payload: one plan (:func:`~aoi_des.engines.chunk.payload`), an order pool, or a
closed-loop policy (:class:`~aoi_des.engines.closed_loop.ClosedLoopWork`)."""

_PLANS: OrderedDict[tuple[Any, ...], tuple[Plan | None, Plan | CompiledPlan, OrderInfo]] = \
    OrderedDict()
_CACHES: OrderedDict[tuple[Any, ...], OrderCache] = OrderedDict()


def _order_cache(pool: OrderPool) -> OrderCache:
    key = (pool.scenario, pool.cycle_method or pool.scenario.planner.cycle_method)
    oc = _CACHES.get(key)
    if oc is None:
        oc = _CACHES[key] = OrderCache()
        while len(_CACHES) > CACHES_KEPT:
            _CACHES.popitem(last=False)
    _CACHES.move_to_end(key)
    return oc


def _planned(pool: OrderPool, k: int, given: Plan | None = None
             ) -> tuple[Plan | None, Plan | CompiledPlan, OrderInfo]:
    key = (pool.scenario, pool.policy, pool.seed, pool.cycle_method, pool.engine, pool.link, k)
    hit = _PLANS.get(key)
    if hit is not None:
        _PLANS.move_to_end(key)
        return hit
    if given is None:
        for j, w, i in pool.planned:
            if j == k:  # planned beforehand: the payload is all a chunk needs
                return None, w, i
    p = given if given is not None else make_plan(
        pool.scenario, pool.policy, seed=pool.seed, order=k, cycle_method=pool.cycle_method,
        order_cache=_order_cache(pool))
    work = payload(p, pool.engine, pool.link)
    base = all_success(compiled(work)) if pool.link == "mean" else None
    info = OrderInfo(
        order=k, tasks=tuple(c.task for c in p.cycles),
        exact=float(expected_total_aoi(p, "exact")), approx=float(expected_total_aoi(p, "approx")),
        exact_task=tuple(float(x) for x in expected_total_aoi(p, "exact", per_task=True)),
        approx_task=tuple(float(x) for x in expected_total_aoi(p, "approx", per_task=True)),
        baseline=None if base is None else float(base.total_aoi[0]),
        task_baseline=None if base is None else tuple(float(x) for x in base.task_aoi[0]))
    _PLANS[key] = (p, work, info)
    while len(_PLANS) > PLANS_KEPT:
        _PLANS.popitem(last=False)
    return p, work, info


def run_work(work: Work, seed: int, start: int, stop: int, link: str, engine: str,
             trace: bool = False, tilt: Tilt | float | None = None) -> ChunkResult:
    """Replications ``start..stop-1`` of a payload: one plan, or the orders of a pool.

    Parameters
    ----------
    work : Plan, CompiledPlan, OrderPool or ClosedLoopWork
    seed, start, stop, link, engine, trace
        As :func:`aoi_des.engines.chunk.run_chunk` (checked arguments).
    tilt : Tilt or float, optional
        Importance sampling: a plan's tilt, or the target of the automatic
        tilt (:func:`~aoi_des.engines.vectorized.plan_tilt`), chosen per order
        for a pool.

    Returns
    -------
    ChunkResult
        For a pool, with ``orders`` set.
    """
    if isinstance(work, ClosedLoopWork):
        if tilt is not None:
            raise SimulationError("tilt", tilt, f"importance sampling needs an open-loop plan, "
                                  f"not the closed-loop policy {work.name!r}")
        return run_closed_loop(work, seed, start, stop, link, engine, trace)
    if not isinstance(work, OrderPool):
        if tilt is not None and not isinstance(tilt, Tilt):
            tilt = plan_tilt(compiled(work), tilt)
        return run_chunk(work, seed, start, stop, link, engine, trace, tilt)
    if isinstance(tilt, Tilt):
        raise SimulationError("tilt", "Tilt", "an order pool takes the target of the "
                              "automatic tilt (a number), chosen per order")
    m = work.per_order
    if stop <= start:
        empty = run_chunk(work.work(start // m), seed, start, start, link, engine, trace)
        return dataclasses.replace(empty, orders=())
    parts, infos = [], []
    for k in range(start // m, (stop - 1) // m + 1):
        w, info = work.work(k), work.info(k)
        t = None
        if tilt is not None:
            t = plan_tilt(compiled(w), float(tilt))
            info = dataclasses.replace(info, tilt_factor=t.factor)
        parts.append(run_chunk(w, seed, max(start, k * m), min(stop, (k + 1) * m), link,
                               engine, trace, t))
        infos.append(info)
    return dataclasses.replace(ChunkResult.concat(parts), orders=tuple(infos))

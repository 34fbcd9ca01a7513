"""Order pools: the worker payload of a randomized policy.

A randomized policy (:mod:`aoi_des.planning.randomized`) is a distribution
over task orders, so its expected total AoI averages over orders as well as
over sensing outcomes. Its replications are grouped by order: replication
``r`` runs order ``k = r // m`` of the pool (``m = per_order`` replications
per order), order ``k`` being drawn from the stream of ``(seed, k)``. A run
of ``n`` replications therefore samples ``ceil(n / m)`` orders, more as the
run grows, and the estimators (:mod:`aoi_des.experiments.stats.estimators`) treat
each order as a *cluster*: the interval of the mean comes from the order
means, so it covers the variation over orders and over outcomes together.

Why a pool and not one order per replication: planning an order (a dozen
cycle optimizations) costs about 0.3 s on the paper scenario, some 10^5
times a vectorized replication. Sharing an order between ``m``
replications costs little precision -- the spread of the total AoI over
orders is tens of times its spread over sensing outcomes, so the variance
of the mean is ``(s_order^2 + s_outcome^2 / m) / K`` with the first term
dominating -- and makes the run ``m`` times cheaper.

Where orders are planned: the first ones (those of the first checkpoint of
a campaign, order 0 of ``simulate``) with the point, shipped with the pool;
the others on the workers, in the chunks that need them
(:meth:`OrderPool.run`). Each process keeps the orders it planned
(:data:`PLANS_KEPT`) and one :class:`~aoi_des.planning.randomized.OrderCache`
per scenario (both in the registry of :mod:`aoi_des.caches`), so the chunks
of one order on one worker plan it once and orders share the cycles of
their common prefixes. Planning is deterministic, so an order is the same
on every worker.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any

from aoi_des.caches import LruCache
from aoi_des.config.scenario import Scenario
from aoi_des.engines.chunk import ChunkResult
from aoi_des.engines.codec import decode_payload, encode_payload
from aoi_des.engines.importance import PolicyTilt, Tilt
from aoi_des.engines.records import OrderInfo
from aoi_des.engines.vectorized import CompiledPlan, all_success, plan_tilt
from aoi_des.engines.work import PlanningContext, PlanWork, SamplingBasis, Work
from aoi_des.errors import SimulationError
from aoi_des.planning.expected import expectation, plan_summary
from aoi_des.planning.policies import plan as make_plan
from aoi_des.planning.randomized import RANDOMIZED, OrderCache
from aoi_des.planning.schedule import Plan
from aoi_des.planning.transmission_cache import TransmissionCache, sharing_key

__all__ = ["DEFAULT_PER_ORDER", "OrderPool"]

#: Replications per order by default (see the module docstring).
DEFAULT_PER_ORDER = 50
#: Planned orders one process keeps (a paper-scenario plan holds about 1 MB).
PLANS_KEPT = 64
#: Order caches one process keeps (one per scenario and planner setting): the horizons
#: of a campaign along T (six in Fig. 1) each have one, and a worker runs their chunks
#: in turn, so fewer than the horizons would evict each one before its next chunk.
CACHES_KEPT = 8
#: Transmission caches one process keeps (one per scenario up to its horizon).
FLIGHT_CACHES_KEPT = 2

_PLANS: LruCache[tuple[Plan | None, PlanWork, OrderInfo]] = LruCache(
    "engines.pool.plans", PLANS_KEPT, "planned orders of randomized policies (plan, payload, "
    "figures)")
_CACHES: LruCache[OrderCache] = LruCache(
    "engines.pool.order_caches", CACHES_KEPT, "cycles of common order prefixes, per scenario")
_FLIGHTS: LruCache[TransmissionCache] = LruCache(
    "engines.pool.transmission_caches", FLIGHT_CACHES_KEPT, "transmission flights and "
    "one-cycle designs of the order caches, shared by the horizons of one scenario")


@dataclass(frozen=True)
class OrderPool(Work):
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
        Orders planned beforehand (with the point, or read from a campaign's
        store), shipped with the pool so that the workers running their
        chunks do not plan them again; the others are planned where they
        are needed. Not part of the pool's identity.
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

    # -- a kind of work -------------------------------------------------------
    @classmethod
    def make(cls, policy: str, ctx: PlanningContext) -> OrderPool:
        """The pool of ``policy``'s orders, with the context's first orders planned."""
        pool = cls(ctx.scenario, policy, ctx.seed, ctx.per_order, ctx.cycle_method,
                   ctx.engine, ctx.link)
        for k, pk in enumerate(ctx.plans(policy, max(1, ctx.orders_ahead))):
            pool.adopt(k, pk)
        return pool.with_planned({k: (pool.order(k).payload, pool.info(k))
                                  for k in range(max(1, ctx.orders_ahead))})

    @classmethod
    def decode(cls, policy: str, blobs: dict[int, bytes], ctx: PlanningContext
               ) -> OrderPool | None:
        orders = {k: decode_payload(b, ctx.scenario) for k, b in blobs.items() if k >= 0}
        if not orders or any(info is None for _, info in orders.values()):
            return None
        pool = cls(ctx.scenario, policy, ctx.seed, ctx.per_order, ctx.cycle_method,
                   ctx.engine, ctx.link)
        return pool.with_planned({k: (w, info) for k, (w, info) in orders.items()
                                  if info is not None})

    def run(self, seed: int, start: int, stop: int, trace: bool = False,
            tilt: Tilt | PolicyTilt | float | None = None) -> ChunkResult:
        """Replications ``start..stop-1``: each runs its order ``r // per_order``.

        ``tilt``: the target of the automatic tilt (a number), chosen per
        order (:func:`~aoi_des.engines.vectorized.plan_tilt`). The result
        carries the figures of the orders it ran (``orders``).
        """
        if isinstance(tilt, Tilt | PolicyTilt):
            raise SimulationError("tilt", type(tilt).__name__, "an order pool takes the "
                                  "target of the automatic tilt (a number), chosen per order")
        m = self.per_order
        if stop <= start:
            empty = self.order(start // m).run(seed, start, start, trace)
            return dataclasses.replace(empty, orders=())
        parts, infos = [], []
        for k in range(start // m, (stop - 1) // m + 1):
            w, info = self.order(k), self.info(k)
            t = None
            if tilt is not None:
                t = plan_tilt(w.compiled, float(tilt))
                info = dataclasses.replace(info, tilt_factor=t.factor)
            parts.append(w.run(seed, max(start, k * m), min(stop, (k + 1) * m), trace, t))
            infos.append(info)
        return dataclasses.replace(ChunkResult.concat(parts), orders=tuple(infos))

    def encode(self) -> dict[int, bytes]:
        return {k: encode_payload(w, info) for k, w, info in self.planned}

    def basis(self, tilt_target: float, first_checkpoint: int) -> SamplingBasis:
        # A pool is judged by its order 0 (the estimator is chosen for the point) and
        # tilted order by order on the workers; its baselines come with its orders.
        if self.link != "mean":
            return SamplingBasis()
        return SamplingBasis(tilt=tilt_target, expected_events=self.order(0).basis(
            tilt_target, first_checkpoint).expected_events)

    def for_link(self, link: str) -> OrderPool:
        return OrderPool(self.scenario, self.policy, self.seed, self.per_order,
                         self.cycle_method, "vectorized" if link == "mean" else "des", link)

    def describe(self) -> dict[str, Any]:
        """Order 0's :func:`~aoi_des.planning.expected.plan_summary` (a plan of the policy)."""
        return plan_summary(self.plan(0))

    def shown_plan(self) -> Plan:
        return self.plan(0)

    # -- the orders ---------------------------------------------------------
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

    def order(self, k: int) -> PlanWork:
        """Order ``k`` as the work of one plan (its payload for the pool's engine and link)."""
        return _planned(self, k)[1]

    def adopt(self, k: int, plan: Plan) -> None:
        """Keep an order planned elsewhere (e.g. with the point) as order ``k``.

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

    def with_planned(self, orders: dict[int, tuple[Plan | CompiledPlan, OrderInfo]]
                     ) -> OrderPool:
        """The same pool carrying orders planned elsewhere (payloads for its engine and link)."""
        return dataclasses.replace(self, planned=tuple(
            (int(k), w, info) for k, (w, info) in sorted(orders.items())))


def _order_cache(pool: OrderPool) -> OrderCache:
    """The process's order cache of the pool's scenario and cycle method.

    The order caches of scenarios that differ only in their horizon share one
    :class:`~aoi_des.planning.transmission_cache.TransmissionCache` (as the
    points of a campaign along T are planned), armed with the envelope's best
    SNR as :func:`~aoi_des.planning.policies.plan_many` arms it: the flights
    of one horizon serve the others, and hopeless flights stop early.
    """
    key = (pool.scenario, pool.cycle_method or pool.scenario.planner.cycle_method)
    oc = _CACHES.get(key)
    if oc is None:
        flights = _FLIGHTS.get_or_make(sharing_key(pool.scenario), TransmissionCache)
        flights.best_snr(pool.scenario)
        oc = _CACHES.put(key, OrderCache(transmission=flights))
    return oc


def _planned(pool: OrderPool, k: int, given: Plan | None = None
             ) -> tuple[Plan | None, PlanWork, OrderInfo]:
    key = (pool.scenario, pool.policy, pool.seed, pool.cycle_method, pool.engine, pool.link, k)
    hit = _PLANS.get(key)
    if hit is not None:
        return hit
    if given is None:
        for j, w, i in pool.planned:
            if j == k:  # planned beforehand: the payload is all a chunk needs
                return None, PlanWork(pool.policy, pool.engine, pool.link, w), i
    p = given if given is not None else make_plan(
        pool.scenario, pool.policy, seed=pool.seed, order=k, cycle_method=pool.cycle_method,
        order_cache=_order_cache(pool))
    work = PlanWork.of(p, pool.engine, pool.link, pool.policy)
    base = all_success(work.compiled) if pool.link == "mean" else None
    # The totals are the sums of the per-task expectations (as expected_total_aoi sums them).
    ex = expectation(p)
    info = OrderInfo(
        order=k, tasks=tuple(c.task for c in p.cycles), exact=ex.exact, approx=ex.approx,
        exact_task=tuple(ex.exact_task.tolist()), approx_task=tuple(ex.approx_task.tolist()),
        baseline=None if base is None else float(base.total_aoi[0]),
        task_baseline=None if base is None else tuple(float(x) for x in base.task_aoi[0]))
    return _PLANS.put(key, (p, work, info))

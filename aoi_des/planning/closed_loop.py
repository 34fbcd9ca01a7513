"""Closed-loop policies: the next cycle from the realized state, using the BS's feedback.

Each policy is a deterministic function of the
:class:`~aoi_des.planning.feedback.DecisionState` (no random numbers, no
order pool): the engine (:mod:`aoi_des.engines.des`) asks it for a cycle at
every decision epoch. Cycles come from the scenario's
:class:`~aoi_des.planning.designs.CycleDesigns` (templates shifted to the
epoch; exact designs near the end of the horizon), and every one starts at
the epoch and where the UAV is (the engine checks it: "The UAV is where it
is" in :mod:`aoi_des.planning.feedback`). From the origin of its class (where
a cycle of the last task ends: its templates start there) a cycle depends
on the last task, the task and the epoch alone; the process keeps those
shifted to their epoch (the cache ``planning.closed_loop.cycles``), which
the replications that reach the same epoch share; and there every policy
but ``retry`` takes its task from the epoch, the last task and what the UAV
knows of the BS alone, which the process keeps too (the cache
``planning.closed_loop.decisions``: a replication that meets a state met
before takes the same cycle without deciding again). ``E[G_n]`` below is the
expected generation of task n's freshest update at the BS given what the
UAV knows (:func:`~aoi_des.planning.feedback.expected_generation`: with no
feedback delay, the realized generation ``G_n``), and a task's *age* is
``now - E[G_n]``. Ties go to the lowest task index; a candidate that
cannot deliver by T is skipped, and the policy stops when none can.

``retry``
    Follows the open-loop dp plan's order; when a verdict says an update
    failed (and no newer update of that task is known to have succeeded),
    the failed task is sensed again at once (several such verdicts at one
    epoch, possible only with a feedback delay: the one with the largest
    age). The plan's later cycles are re-timed: shifted to start at the
    epoch. A plan's cycle is executed only from where it starts: when it
    does not deliver by T once shifted, or does not start at the UAV's
    position (near the horizon an earlier cycle of the plan was skipped or
    shortened, and the plan's next cycle starts at the end point of a task
    the UAV never flew to), that task's cycle is designed from the UAV's
    position and the epoch (:meth:`~aoi_des.planning.designs.CycleDesigns.cycle`:
    the template, shortened near T), and when none delivers by T the plan's
    next cycle is tried. With no failure it executes exactly the dp plan's
    cycles.
``max-age``
    The task with the largest age at the BS.
``max-gain``
    The paper's greedy rule on the realized state: the task whose cycle
    from here and now has the largest average AoI gain ``G_avg = P (g -
    E[G_n]) (T - d + 1) / (d - now)`` (eq. (13)).
``whittle``
    The largest Whittle index ``W_n`` (derivation below).
``rolling-dp``
    Receding horizon: the DP of Section V re-solved at every epoch from the
    realized state (:func:`~aoi_des.planning.dp.dp_schedule_from` on the
    templates' pairwise model, the first cycle from where the UAV is, the
    per-task states ``E[G_n]``); its first cycle is executed. Solutions are
    memoized per process by ``(now, last task, E[G])``, so replications that
    share their history up to an epoch share its DP (on the paper scenario
    about 0.17 ms per solve of the 6-7 thousand slots that typically remain,
    1.1 ms from the start: the cells of every remaining slot, the largest
    cost of the policy's replications).

Whittle index (derivation)
--------------------------
Kadota, Sinha, Uysal-Biyikoglu, Singh and Modiano [2] schedule one
transmission per slot among N links; link i succeeds with probability
``p_i`` and its age ``h_i`` (in slots) drops to 1 on a success. Relaxing the
one-transmission constraint with a charge ``C`` per transmission decouples
the links; each then solves ``min lim 1/K E sum_k (alpha h(k) + C u(k))``,
whose optimum is a threshold policy (transmit iff ``h >= H``), and the
Whittle index ``W(h)`` is the charge at which thresholds ``h`` and ``h + 1``
cost the same. Here a "slot" becomes an *epoch* of task i: a cycle of
``tau_i = d - now`` slots whose update, generated ``T_s`` slots after the
start, succeeds with ``P_i`` and leaves the age at ``r_i = tau_i - T_s`` at
the delivery. In epochs, ages after a success are ``r, r + 1, ...``; with
threshold ``r + M`` a renewal cycle lasts ``L = M + K`` epochs, ``K ~
Geometric(P)`` (``E K = 1/P``, ``E K^2 = (2 - P)/P^2``), and costs
``alpha sum_{j<L} (r + j) + C K``. The average cost ``N(M)/D(M)`` with
``D = M + 1/P`` and ``N = alpha [r D + (E L^2 - E L)/2] + C/P`` is
indifferent between ``M`` and ``M + 1`` iff ``N(M) = (N(M+1) - N(M)) D(M)``,
i.e. ``C = (alpha P / 2) (M + 1)(M + 2/P)`` -- ``r`` cancels, and with
``r = 1`` (``M = h - 1``) this is Kadota et al.'s ``(alpha p h / 2)(h + (2 -
p)/p)``. Back in slots: an epoch of task i lasts ``tau_i`` slots and an age
of ``h`` epochs is ``tau_i h`` slots, so one epoch costs ``alpha = tau_i^2``
per epoch of age (plus a constant, which no threshold changes), and one
transmission holds the UAV for ``tau_i`` slots, so the charge per slot of
UAV time is ``C / tau_i``. The idle epochs ``M`` at the decision satisfy
``M + 1 = (age + T_s) / tau_i = Delta_i / tau_i``, ``Delta_i = g - E[G_i]``
being the age drop of the paper's AoI gain. Every task weighs alike in the
total AoI, so the index per slot of UAV time is

    ``W_i = (Delta_i / 2) (P_i Delta_i / tau_i + 2 - P_i)``      [slots]

the index the policy maximizes. It keeps Kadota's structure -- quadratic
in the age, larger for reliable links -- adds the cycle time (a long
cycle lowers the index of an old task), and, like Kadota's
infinite-horizon index, ignores the remaining horizon (unlike ``max-gain``,
whose ``G_avg`` weighs ``T - d + 1``).

References
----------
.. [1] S. Zhang, H. Zhang, L. Song, Z. Han and H. V. Poor, "Sensing and
   Communication Tradeoff Design for AoI Minimization in a Cellular Internet
   of UAVs", eq. (13), Section V and Section VI (the greedy baseline).
.. [2] I. Kadota, A. Sinha, E. Uysal-Biyikoglu, R. Singh and E. Modiano,
   "Scheduling Policies for Minimizing Age of Information in Broadcast
   Wireless Networks", IEEE/ACM Trans. Networking 26(6), 2018 (Whittle's
   index for unreliable links, Section V).
"""

from __future__ import annotations

import dataclasses
import hashlib
import math
import pickle
from collections.abc import Callable, Iterable
from typing import Any

import numpy as np

from aoi_des.caches import LruCache
from aoi_des.errors import ArgumentError, choice_error
from aoi_des.planning.designs import CycleDesigns
from aoi_des.planning.dp import DpModel, dp_schedule_from
from aoi_des.planning.feedback import (
    POSITION_TOLERANCE_M,
    Decision,
    DecisionState,
    decision,
    expected_generation,
    starts_at,
)
from aoi_des.planning.fleet import uav_scenario
from aoi_des.planning.schedule import Cycle, Plan

__all__ = ["CLOSED_LOOP", "DESCRIPTIONS", "FleetPolicy", "MaxAge", "MaxGain", "MemberPolicy",
           "Retry", "RollingDp", "Whittle", "make_fleet_policy", "make_policy", "whittle_index"]

CLOSED_LOOP = ("retry", "max-age", "max-gain", "whittle", "rolling-dp")
"""The closed-loop policies (they decide from the BS's feedback)."""

DESCRIPTIONS = {
    "retry": "the dp plan's order, re-timed; a failed update is sensed again at once",
    "max-age": "the task with the largest age at the BS",
    "max-gain": "the largest average AoI gain G_avg from the realized state (greedy)",
    "whittle": "the largest Whittle index (Kadota et al. 2018, with the cycle time)",
    "rolling-dp": "the DP re-solved from the realized state at every epoch",
}
"""One line per closed-loop policy (``aoi-des simulate --help``)."""

#: DP solutions one process keeps per rolling-dp policy.
ROLLING_KEPT = 20_000

_MEMO: LruCache[tuple[int, ...]] = LruCache(
    "planning.closed_loop.rolling_dp", ROLLING_KEPT,
    "rolling-dp's task orders by scenario, designs, instant, last task and expected ages")

#: Cycles one process keeps for the policies (a paper-scenario cycle adds about 4 kB:
#: its shifted transmission slots; the flight is its template's).
CYCLES_KEPT = 4096

_CYCLES: LruCache[Cycle | None] = LruCache(
    "planning.closed_loop.cycles", CYCLES_KEPT,
    "the policies' cycles from their class's origin by scenario, designs, last task, task "
    "and instant")
#: Decisions one process keeps for the policies (the state's key, a few hundred bytes, and
#: the cycle, most often one the cache of cycles holds too).
DECISIONS_KEPT = 4096

_DECISIONS: LruCache[Cycle | None] = LruCache(
    "planning.closed_loop.decisions", DECISIONS_KEPT,
    "the cycle each policy takes at its class's origin by policy, scenario, designs, instant, "
    "last task and knowledge (None: none)")
_MISSING = object()


def whittle_index(age_drop: float, success_probability: float, duration: float) -> float:
    """``W = (Delta / 2) (P Delta / tau + 2 - P)`` [slots] (module docstring).

    Parameters
    ----------
    age_drop : float
        ``Delta = g - E[G]`` [slots].
    success_probability : float
        ``P`` [-].
    duration : float
        ``tau = d - now`` [slots], > 0.
    """
    P = success_probability
    return 0.5 * age_drop * (P * age_drop / duration + 2.0 - P)


class _ClosedLoop:
    """What every closed-loop policy shares: the designs, candidates, the tie rule."""

    closed_loop = True
    name = ""

    def __init__(self, designs: CycleDesigns) -> None:
        self.designs = designs
        self.scenario = designs.scenario
        # Where each class's templates start (as floats), and the designs in a cache key.
        self._origins = tuple(tuple(float(x) for x in o) for o in designs.origins_m)
        self._designs_key = (self.scenario.digest(), designs.cycle_method, designs.exact)
        self._decisions_key: tuple[Any, ...] = (self.name, *self._designs_key)

    @property
    def history_key(self) -> tuple[Any, ...]:
        """What the policy's decisions are a function of, besides the state: its name and
        designs (equal keys, equal decisions; :mod:`aoi_des.engines.epochs`)."""
        return self._decisions_key

    def decide(self, s: DecisionState) -> Decision | None:
        """The policy's decision (:meth:`_decide`), memoized per process at the class's origin.

        There a policy's cycle depends on the last task, the task and the
        instant alone (:meth:`_origin`), and which task it takes on the
        instant, the last task and ``E[G]`` -- a function of the known
        generations and the pending updates -- alone: the process keeps the
        cycle it takes (the cache ``planning.closed_loop.decisions``), and a
        state met before gets the same cycle, with its ``step``.
        """
        if self._origin(s) is None:
            return self._decide(s)
        key = (self._decisions_key, s.now, s.last_task, s.known_generation, s.pending)
        c = _DECISIONS.get(key, _MISSING)
        if c is _MISSING:
            d = self._decide(s)
            _DECISIONS.put(key, None if d is None else d.cycle)
            return d
        return None if c is None else decision(c, s.step)

    def _decide(self, s: DecisionState) -> Decision | None:
        """The policy's rule (its class), the cycle from :meth:`_cycle` or :meth:`_first`."""
        raise NotImplementedError

    def _origin(self, s: DecisionState) -> tuple[float, ...] | None:
        """The origin of ``s.last_task``'s class when the UAV is there (templates), else None.

        There (within :data:`~aoi_des.planning.feedback.POSITION_TOLERANCE_M`,
        the test of :meth:`~aoi_des.planning.designs.CycleDesigns.unshifted`)
        a cycle of the designs depends on the last task, the task and the
        instant alone, and is taken from the process cache; with exact
        designs, on the position and the previous generation too.
        """
        if self.designs.exact:
            return None
        origin = self._origins[s.last_task + 1]
        position = s.position_m
        if type(position) is np.ndarray:
            position = position.tolist()  # the same floats, read faster by math.dist
        return origin if math.dist(origin, position) <= POSITION_TOLERANCE_M else None

    def _cycle(self, s: DecisionState, task: int, expected: list[float],
               origin: Any = _MISSING) -> Cycle | None:
        """``designs.cycle`` from the state; ``origin``: :meth:`_origin`'s answer, if known."""
        if origin is _MISSING:
            origin = self._origin(s)
        if origin is None:
            return self.designs.cycle(s.last_task, task, s.now, s.position_m, expected[task])
        key = (self._designs_key, s.last_task, task, s.now)
        c = _CYCLES.get(key, _MISSING)
        if c is _MISSING:
            # From the origin itself: the cycle the UAV's position gives (the same branch).
            c = _CYCLES.put(key, self.designs.cycle(s.last_task, task, s.now, origin,
                                                    expected[task]))
        return c

    def _first(self, s: DecisionState, tasks: Iterable[int], expected: list[float]
               ) -> Decision | None:
        origin = self._origin(s)
        for n in tasks:
            c = self._cycle(s, n, expected, origin)
            if c is not None:
                return decision(c, s.step)
        return None

    def _best(self, s: DecisionState, score: Any) -> Decision | None:
        """The fitting candidate of largest ``score(cycle, E[G_n])`` (lowest index on ties)."""
        e = expected_generation(s)
        best: tuple[float, Cycle] | None = None
        for n in range(self.scenario.n_tasks):
            c = self._cycle(s, n, e)
            if c is None:
                continue
            v = float(score(c, e[n]))
            if best is None or v > best[0]:
                best = (v, c)
        return None if best is None else Decision(best[1], s.step)


class Retry(_ClosedLoop):
    """``retry`` (module docstring).

    Parameters
    ----------
    plan : Plan
        The open-loop dp plan it follows.
    designs : CycleDesigns
    """

    name = "retry"

    def __init__(self, plan: Plan, designs: CycleDesigns) -> None:
        super().__init__(designs)
        self.plan = plan
        # The plan it follows, by content: its cycles' pickle (equal bytes, equal cycles).
        cycles = hashlib.sha256(pickle.dumps(plan.cycles, protocol=5)).hexdigest()
        self._decisions_key = (*self._decisions_key, cycles)

    def decide(self, s: DecisionState) -> Decision | None:
        e: list[float] | None = None  # E[G], when a cycle is designed
        stale = [v.task for v in s.verdicts
                 if not v.success and s.known_generation[v.task] < v.generation_slot]
        if stale:
            e = expected_generation(s)
            task = max(stale, key=lambda n: (s.now - e[n], -n))  # type: ignore[index]
            c = self._cycle(s, task, e)
            if c is not None:
                return decision(c, s.step)
        T = self.scenario.horizon_slots
        for k in range(s.step + 1, len(self.plan.cycles)):
            c = self.plan.cycles[k]
            offset = s.now - c.start_slot
            if c.delivery_slot + offset <= T and starts_at(c, s.position_m):
                return decision(c.shifted(offset) if offset else c, k)
            # The plan's cycle does not fit by T, or starts where an earlier
            # cycle of the plan (skipped or shortened here) would have ended:
            # that task's cycle from where and when the UAV is, else the next.
            if e is None:
                e = expected_generation(s)
            c = self._cycle(s, c.task, e)
            if c is not None:
                return decision(c, k)
        return None


class MaxAge(_ClosedLoop):
    """``max-age`` (module docstring)."""

    name = "max-age"

    def _decide(self, s: DecisionState) -> Decision | None:
        e = expected_generation(s)
        order = sorted(range(self.scenario.n_tasks), key=lambda n: (e[n], n))
        return self._first(s, order, e)


class _ByScore(_ClosedLoop):
    """A policy that takes the fitting candidate of largest score (lowest index on ties).

    :meth:`_ClosedLoop._best` on the candidates' timings: each candidate is
    scored as the cycle it would be (``score(P, g, d, E[G_n])`` of its
    generation and delivery instants once shifted to the epoch) and only
    the one taken is shifted.
    """

    def _best_shifted(self, s: DecisionState,
                      score: Callable[[float, int, int, float], float]) -> Decision | None:
        e = expected_generation(s)
        position = tuple(float(x) for x in s.position_m)  # read once per candidate
        best: tuple[float, Cycle, int, int] | None = None
        for n in range(self.scenario.n_tasks):
            found = self.designs.unshifted(s.last_task, n, s.now, position, e[n])
            if found is None:
                continue
            c, offset = found
            v = float(score(c.success_probability, c.generation_slot + offset,
                            c.delivery_slot + offset, e[n]))
            if best is None or v > best[0]:
                best = (v, c, offset, n)
        if best is None:
            return None
        _, c, offset, n = best
        origin = self._origin(s)
        if origin is not None:  # the same cycle, shifted once per process
            return decision(self._cycle(s, n, e, origin), s.step)  # type: ignore[arg-type]
        return decision(c.shifted(offset) if offset else c, s.step)


class MaxGain(_ByScore):
    """``max-gain`` (module docstring)."""

    name = "max-gain"

    def _decide(self, s: DecisionState) -> Decision | None:
        T, now = self.scenario.horizon_slots, s.now
        return self._best_shifted(s, lambda P, g, d, g_prev: P * (g - g_prev) * (T - d + 1)
                                  / (d - now))


class Whittle(_ByScore):
    """``whittle`` (module docstring)."""

    name = "whittle"

    def _decide(self, s: DecisionState) -> Decision | None:
        now = s.now
        return self._best_shifted(s, lambda P, g, d, g_prev: whittle_index(g - g_prev, P,
                                                                           d - now))


class RollingDp(_ClosedLoop):
    """``rolling-dp`` (module docstring).

    Parameters
    ----------
    designs : CycleDesigns
    reward : {"exact", "approx"}, optional
        The DP's reward (default ``scenario.planner.dp_reward``).
    """

    name = "rolling-dp"

    def __init__(self, designs: CycleDesigns, reward: str | None = None) -> None:
        super().__init__(designs)
        self.reward = reward or self.scenario.planner.dp_reward
        base = designs.dp_model()
        # One model per origin: the first cycle from where the last one ended.
        self.models: tuple[DpModel, ...] = (base, *(
            dataclasses.replace(base, first_duration=base.duration[o],
                                first_generation_offset=base.generation_offset[o],
                                first_probability=base.probability[o])
            for o in range(self.scenario.n_tasks)))
        self.key = (self.scenario.digest(), designs.cycle_method, designs.exact, self.reward)
        self._decisions_key = (self.name, *self.key)

    def order(self, s: DecisionState, expected: list[float]) -> tuple[int, ...]:
        """The DP's task order from the state (memoized per process)."""
        key = (self.key, s.now, s.last_task, tuple(expected))
        order = _MEMO.get(key)  # a tuple, never None
        if order is None:
            order = _MEMO.put(key, tuple(dp_schedule_from(
                self.scenario, self.models[s.last_task + 1], s.now, np.asarray(expected),
                self.reward)))
        return order

    def _decide(self, s: DecisionState) -> Decision | None:
        e = expected_generation(s)
        return self._first(s, self.order(s, e), e)


def make_policy(name: str, designs: CycleDesigns, plan: Plan | None = None) -> _ClosedLoop:
    """The closed-loop policy ``name`` on the scenario's designs.

    Parameters
    ----------
    name : str
        One of :data:`CLOSED_LOOP`.
    designs : CycleDesigns
    plan : Plan, optional
        The open-loop dp plan (``retry`` only).

    Raises
    ------
    ArgumentError
        Field ``policy`` for an unknown name, ``plan`` when ``retry`` has none.
    """
    if name not in CLOSED_LOOP:
        raise choice_error(ArgumentError, "policy", name, CLOSED_LOOP, "closed-loop policy")
    if name == "retry":
        if plan is None:
            raise ArgumentError("plan", None, "the retry policy follows a dp plan")
        return Retry(plan, designs)
    if name == "rolling-dp":
        return RollingDp(designs)
    return {"max-age": MaxAge, "max-gain": MaxGain, "whittle": Whittle}[name](designs)


# --------------------------------------------------------------------------- #
# Fleets: one policy per UAV, over its own tasks
# --------------------------------------------------------------------------- #
def _relabel(cycle: Cycle, task: int) -> Cycle:
    """``cycle`` with another task index (``dataclasses.replace`` without its machinery)."""
    out = object.__new__(Cycle)
    out.__dict__.update(cycle.__dict__)
    out.__dict__["task"] = task
    return out


class MemberPolicy:
    """One UAV of a fleet running a closed-loop policy over its own tasks.

    The policy is made for the UAV's scenario alone
    (:func:`~aoi_des.planning.fleet.uav_scenario`: its start, its envelope,
    its tasks numbered ``0..n_k - 1``) and sees what that UAV knows: its
    position and epoch, and the BS's verdicts on its own updates (each task
    is served by one UAV, so these are the BS's ages of its tasks). This
    object translates between the fleet's task indices, which the engine,
    the BS and the uplink use, and the UAV's own: the state's
    ``known_generation`` restricted to the UAV's tasks, ``last_task``,
    ``pending`` and ``verdicts`` renumbered, and the decided cycle carried
    back to the fleet's index of its task. Nothing else changes, so the
    UAV decides exactly as it would alone.

    Parameters
    ----------
    policy : object
        A closed-loop policy of the UAV's scenario (:func:`make_policy`).
    tasks : sequence of int
        The fleet's index of each of the UAV's tasks, in the UAV's order.
    """

    closed_loop = True

    def __init__(self, policy: Any, tasks: Iterable[int]) -> None:
        self.policy = policy
        self.name = str(policy.name)
        self.tasks = tuple(int(n) for n in tasks)
        self._local = {n: i for i, n in enumerate(self.tasks)}

    def decide(self, s: DecisionState) -> Decision | None:
        """The UAV's policy's decision on its own tasks, in the fleet's task indices."""
        local = self._local
        mine = DecisionState(
            s.now, s.cycles_done, s.position_m, local.get(s.last_task, -1),
            tuple(s.known_generation[n] for n in self.tasks),
            tuple(p._replace(task=local[p.task]) for p in s.pending),
            tuple(v._replace(task=local[v.task]) for v in s.verdicts), s.step)
        d = self.policy.decide(mine)
        if d is None:
            return None
        return decision(_relabel(d.cycle, self.tasks[d.cycle.task]), d.step)


@dataclasses.dataclass(frozen=True)
class FleetPolicy:
    """A closed-loop policy run by every UAV of a fleet, each over its own tasks.

    Attributes
    ----------
    name : str
        The policy's name (one of :data:`CLOSED_LOOP`).
    members : tuple of MemberPolicy or None
        Per UAV (``scenario.uav_specs`` order); None for a UAV without tasks
        (it stays at its start).
    """

    name: str
    members: tuple[MemberPolicy | None, ...]
    closed_loop = True


def make_fleet_policy(name: str, scenario: Any, designs_of: Callable[[Any], CycleDesigns],
                      plan: Plan | None = None) -> FleetPolicy:
    """The closed-loop policy ``name`` for every UAV of a fleet (``scenario.n_uavs >= 2``).

    UAV ``k`` runs ``make_policy(name, designs_of(sub), plan_k)`` on its own
    scenario ``sub`` (:func:`~aoi_des.planning.fleet.uav_scenario`), ``plan_k``
    being its cycles in the fleet's dp plan as planned (``Plan.dedicated``,
    the independent planner's; ``retry`` only).

    Parameters
    ----------
    name : str
    scenario : Scenario
        The fleet.
    designs_of : callable
        The cycle designs of a UAV's scenario (built once per scenario).
    plan : Plan, optional
        The fleet's dp plan (``retry`` only).

    Raises
    ------
    ArgumentError
        As :func:`make_policy`; ``fleet.planning`` other than ``independent``.
    """
    if name not in CLOSED_LOOP:
        raise choice_error(ArgumentError, "policy", name, CLOSED_LOOP, "closed-loop policy")
    if scenario.fleet.planning != "independent":
        raise ArgumentError("fleet.planning", scenario.fleet.planning,
                            f"the closed-loop policy {name!r} decides each UAV's cycles as "
                            "the independent planner plans them (as if its subchannel were "
                            "free); use fleet.planning = 'independent'")
    planned = None if plan is None else (plan.dedicated or plan)
    members: list[MemberPolicy | None] = []
    for k in range(scenario.n_uavs):
        sub = uav_scenario(scenario, k)
        if sub is None:
            members.append(None)
            continue
        tasks = [n for n, u in enumerate(scenario.task_uavs) if u == k]
        mine = None
        if planned is not None:
            local = {n: i for i, n in enumerate(tasks)}
            mine = Plan(scenario=sub, policy=planned.policy,
                        cycles=tuple(_relabel(c, local[c.task])
                                     for c, u in zip(planned.cycles, planned.uavs, strict=True)
                                     if u == k))
        members.append(MemberPolicy(make_policy(name, designs_of(sub), mine), tasks))
    return FleetPolicy(name, tuple(members))

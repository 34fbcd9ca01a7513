"""Closed-loop payloads: the worker side of a policy that decides from the BS's feedback.

A closed-loop policy (:mod:`aoi_des.planning.closed_loop`) picks each cycle
from the realized outcomes, so a replication's timeline is not a plan's:
it runs in the SimPy engine (:mod:`aoi_des.engines.des`), which asks the
policy at every decision epoch. :class:`ClosedLoopWork` is the kind of work
(:mod:`aoi_des.engines.work`) of such a policy: what a worker needs is the
policy object (its cycle designs, and for ``retry`` the dp plan it
follows), pickled with the chunk. Replication ``r`` reads the streams of
``(seed, r)`` (:mod:`aoi_des.engines.streams`), the sensing uniforms one per
attempt in execution order, as every policy does: the same numbers as the
open-loop plans of the run, for paired differences under common random
numbers.

The vectorized engine does not run closed-loop policies. It runs a plan's
fixed timeline on an ``(R, n_draws)`` matrix of uniforms, column ``j``
being the ``j``-th attempt of every replication; under a closed-loop
policy the cycle that reads column ``j`` (its task, its success
probability and its timing) depends on the replication's earlier outcomes,
so the replications of a block no longer share a timeline. A bit-identical
vectorization would have to branch per replication at every epoch -- the
event loop again, in numpy -- and would buy little: a closed-loop
replication whose history was met before costs about what a plan's does
in SimPy (its decisions are read from the policy's tree of histories,
:mod:`aoi_des.engines.epochs`), one that meets a new history some
microseconds per cycle in decisions and their bookkeeping, and rolling-dp
a DP solve for every state no replication met before (``aoi-des bench``,
row ``closed_loop``).

Importance sampling (under the mean link) tilts every cycle the policy
executes by one factor, that of the cycles of its all-success run
(:class:`~aoi_des.engines.importance.PolicyTilt`), and its control variate
is the all-success total (:func:`all_success`: every update succeeds, a
deterministic replication). Under the tilt a replication reads one sensing
uniform per executed cycle, as a plan's does.

A fleet (``scenario.n_uavs >= 2``) runs the policy on every UAV over its
own tasks (:func:`~aoi_des.planning.closed_loop.make_fleet_policy`, each
UAV on its own scenario's designs; :mod:`aoi_des.engines.fleet`); its
all-success run, tilt and expected events are those of every UAV's
cycles together, UAV by UAV, each cycle with its delivery as executed
(after any wait for a subchannel). A fleet of one UAV is the one-UAV
system.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

import numpy as np

from aoi_des.config.scenario import Scenario
from aoi_des.engines import des
from aoi_des.engines.chunk import ChunkResult, des_chunk
from aoi_des.engines.fleet import simulate_fleet_replication
from aoi_des.engines.importance import (
    PolicyTilt,
    Tilt,
    choose_tilt,
    expected_events,
    failure_probabilities,
)
from aoi_des.engines.records import ReplicationResult
from aoi_des.engines.work import PlanningContext, SamplingBasis, Work
from aoi_des.errors import SimulationError
from aoi_des.planning.closed_loop import FleetPolicy, make_fleet_policy, make_policy
from aoi_des.planning.feedback import Decision, DecisionState
from aoi_des.planning.schedule import Cycle, Plan

__all__ = ["ClosedLoopWork", "all_success", "all_success_cycles"]


@dataclass(frozen=True)
class ClosedLoopWork(Work):
    """The chunks of a closed-loop policy: its decisions, made in SimPy at every epoch.

    Attributes
    ----------
    scenario : Scenario
    decider : object
        The closed-loop policy (:mod:`aoi_des.planning.closed_loop`): its
        cycle designs, and for ``retry`` the dp plan it follows.
    link : str
        Link model of its chunks (any: the SimPy engine runs them all).
    design_time_s : float
        Wall time spent building its cycle designs [s] (reported in results).
    """

    scenario: Scenario
    decider: Any
    link: str = "mean"
    design_time_s: float = 0.0

    @property
    def policy(self) -> str:  # type: ignore[override]
        return str(self.decider.name)

    @property
    def engine(self) -> str:  # type: ignore[override]
        """Always ``"des"``: the SimPy model asks the policy at every decision epoch."""
        return "des"

    @classmethod
    def check(cls, policy: str, engine: str, estimator: str) -> None:
        """Refuse the vectorized engine (module docstring)."""
        if engine == "vectorized":
            raise SimulationError("engine", engine, f"the vectorized engine runs plans, not the "
                                  f"closed-loop policy {policy!r}; use engine 'des' or 'auto'")

    @classmethod
    def make(cls, policy: str, ctx: PlanningContext) -> ClosedLoopWork:
        sc = ctx.scenario
        if sc.n_uavs > 1:
            # Every UAV runs the policy over its own tasks, on its own scenario's designs.
            if sc.fleet.planning != "independent":
                make_fleet_policy(policy, sc, ctx.designs)  # refuses it, naming the field
            built: list[float] = []

            def designs_of(sub: Scenario) -> Any:
                d = ctx.designs(sub)
                built.append(d.build_time_s)
                return d

            dp = ctx.plans("dp")[0] if policy == "retry" else None
            return cls(sc, make_fleet_policy(policy, sc, designs_of, dp), ctx.link,
                       sum(built))
        designs = ctx.designs()
        dp = ctx.plans("dp")[0] if policy == "retry" else None
        return cls(sc, make_policy(policy, designs, dp), ctx.link, designs.build_time_s)

    @classmethod
    def decode(cls, policy: str, blobs: dict[int, bytes], ctx: PlanningContext) -> None:
        return None  # nothing is stored: the designs are built again

    def shell(self) -> Plan:
        """An empty plan of the scenario: what the engine needs besides the policy."""
        return Plan(scenario=self.scenario, policy=self.policy, cycles=())

    def run(self, seed: int, start: int, stop: int, trace: bool = False,
            tilt: Tilt | PolicyTilt | float | None = None) -> ChunkResult:
        """Replications ``start..stop-1`` with SimPy, under the work's link model.

        ``tilt``: importance sampling (mean link), a
        :class:`~aoi_des.engines.importance.PolicyTilt` or the target of the
        automatic one (:meth:`tilt`).
        """
        if isinstance(tilt, Tilt):
            raise SimulationError("tilt", "Tilt", f"the closed-loop policy {self.policy!r} "
                                  "picks its cycles from the outcomes: it is tilted by a "
                                  "PolicyTilt (a rule), not by a plan's cycles")
        if tilt is not None and not isinstance(tilt, PolicyTilt):
            tilt = self.tilt(float(tilt))
        if tilt is not None and self.link != "mean":
            raise SimulationError("link", self.link, "importance sampling needs the 'mean' link")
        return des_chunk(self.shell(), seed, start, stop, self.link, trace, tilt,
                         policy=self.decider)

    def encode(self) -> dict[int, bytes]:
        return {}

    @property
    def supports_importance(self) -> bool:
        """Under the mean link (the all-success run is then deterministic)."""
        return self.link == "mean"

    def tilt(self, target: float) -> PolicyTilt:
        """The automatic tilt: the factor of the all-success run's cycles (module docstring)."""
        q, relevant = _path_failures(self, all_success_cycles(self)[1])
        return PolicyTilt(choose_tilt(q, relevant, target))

    def basis(self, tilt_target: float, first_checkpoint: int) -> SamplingBasis:
        """The all-success run (every update succeeds: deterministic): the control
        variate, the tilt of its cycles and the expected events.

        A replication follows the all-success run until its first failed update,
        so the probability that it sees none is the product of ``1 - q`` over
        the run's cycles whose outcome matters: the expected events are exact.
        """
        if self.link != "mean":
            return SamplingBasis()
        x0, cycles = all_success_cycles(self)
        q, relevant = _path_failures(self, cycles)
        tilt = PolicyTilt(choose_tilt(q, relevant, tilt_target))
        return SamplingBasis(float(x0.total_aoi), tuple(float(x) for x in x0.task_aoi), tilt,
                             expected_events(q, relevant, first_checkpoint),
                             tuple(float(x) for x in q[relevant]),
                             tuple(float(x) for x in tilt.path.tilted[relevant]))

    def for_link(self, link: str) -> ClosedLoopWork:
        return dataclasses.replace(self, link=link)

    def describe(self) -> dict[str, Any]:
        return {"policy": self.policy, "closed_loop": True, "engine": "des", "n_cycles": None,
                "design_time_s": self.design_time_s, "expected_exact": None,
                "expected_approx": None, "seed": None}


class _EverySensingSucceeds:
    """A sensing stream whose every uniform is 0: each attempt with ``p > 0`` succeeds."""

    def random(self, size: int | None = None) -> Any:
        """0.0, or ``size`` zeros (a fleet's UAVs read their uniforms in bulk)."""
        return 0.0 if size is None else np.zeros(size)


class _Recorded:
    """A policy that makes the decisions of ``policy`` and keeps the cycles it returns."""

    closed_loop = True

    def __init__(self, policy: Any) -> None:
        self.policy = policy
        self.name = policy.name
        self.cycles: list[Cycle] = []

    def decide(self, state: DecisionState) -> Decision | None:
        d = self.policy.decide(state)
        if d is not None:
            self.cycles.append(d.cycle)
        return d


def all_success(work: ClosedLoopWork) -> ReplicationResult:
    """The replication in which every update succeeds (mean link): deterministic.

    Its total is the all-success value ``X0`` against which the estimators
    count the replications that saw a failed update (``events``), and the
    control variate of importance sampling.
    """
    return all_success_cycles(work)[0]


def all_success_cycles(work: ClosedLoopWork) -> tuple[ReplicationResult, list[Cycle]]:
    """The all-success replication and the cycles it executes, in order.

    A cycle the policy returns at or after ``T`` is not executed (the engine
    stops there) and is left out. A fleet's cycles come UAV by UAV, each
    UAV's in execution order (the order its log likelihood ratio is summed
    in), each with its delivery as executed (after any wait for a subchannel).
    """
    stream: Any = _EverySensingSucceeds()
    T = work.scenario.horizon_slots
    if isinstance(work.decider, FleetPolicy):
        recs = [None if m is None else _Recorded(m) for m in work.decider.members]
        fp = FleetPolicy(work.decider.name, tuple(recs))  # type: ignore[arg-type]
        res = simulate_fleet_replication(work.shell(), stream, policy=fp, trace=True)
        delivered = _deliveries(res, work.scenario)
        cycles = []
        for k, rec in enumerate(recs):
            mine = [] if rec is None else [c for c in rec.cycles if c.start_slot < T]
            cycles += [dataclasses.replace(c, delivery_slot=delivered.get((k, i), T + 1))
                       for i, c in enumerate(mine)]
        return dataclasses.replace(res, trace=None), cycles
    rec = _Recorded(work.decider)
    res = des.simulate_replication(work.shell(), stream, policy=rec)
    return res, [c for c in rec.cycles if c.start_slot < T]


def _deliveries(res: ReplicationResult, scenario: Scenario) -> dict[tuple[int, int], int]:
    """(UAV, its cycle index) -> the delivery instant, from a closed-loop fleet's trace."""
    assert res.trace is not None
    uav_of = scenario.task_uavs
    return {(uav_of[e.task], e.cycle): e.slot for e in res.trace.events if e.kind == "deliver"}


def _path_failures(work: ClosedLoopWork, cycles: list[Cycle]) -> tuple[Any, Any]:
    """``q`` of the all-success run's cycles, and whether each one's outcome matters."""
    T = work.scenario.horizon_slots
    q = failure_probabilities([c.attempt_probability for c in cycles],
                              [c.attempts for c in cycles])
    relevant = [c.attempts >= 1 and c.delivery_slot <= T for c in cycles]
    return q, np.asarray(relevant, dtype=bool)

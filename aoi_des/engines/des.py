"""Discrete-event model of one replication: the UAV executes a Plan (SimPy).

Time is ``env.now`` in slots on the instant axis of :mod:`aoi_des.plan`:
instants ``t = 0, 1, ..., T`` are slot boundaries and the age ``A_n(t)`` is
evaluated at ``t = 1..T``. Four kinds of process share one
``simpy.Environment``:

* :class:`Uav` executes the cycles a policy picks (:mod:`aoi_des.planning.feedback`;
  a plan is the open-loop policy :class:`~aoi_des.planning.feedback.OpenLoop`)
  cycle by cycle: sensing flight, sensing attempts (:func:`sense`), upload
  over the BS link, and the rest of the planned flight, then asks the
  policy for the next cycle;
* :func:`sense` makes the ``omega`` attempts of ``t0`` slots each. Attempt
  ``k`` succeeds when ``u < p`` for the next uniform ``u`` of the sensing
  stream and ``p = exp(-xi d_s)`` (eq. (2), ``Cycle.attempt_probability``;
  the attempts are made while hovering, so all at the same distance). The
  UAV does not learn the outcome (footnote 1 of the paper: the BS verifies
  it), so it always makes every planned attempt; the update succeeds iff at
  least one attempt does (eq. (3));
* the BS link (:mod:`aoi_des.engines.links`: :class:`~aoi_des.engines.links.MeanLink`
  or :class:`~aoi_des.engines.links.BlockFadingLink`) carries the
  upload and decides its delivery instant;
* :class:`AgeMonitor`, the AoI bookkeeping at the BS, and, with
  ``trace=True``, a sampler that records ``A_n(t)`` at every slot.

Where and when the UAV is
-------------------------
The UAV replays each cycle's planned positions (``Cycle.positions_m``,
instants ``F..d``) relative to the cycle's *actual* start ``F' = F + delta``,
``delta`` being the delay accumulated so far. Its sensing ends at
``g' = g + delta``. The upload then progresses slot by slot from ``g'``:
the slot starting at instant ``g' + j`` is sent from the planned position of
instant ``g + j``; if the data are not complete when the planned
transmission path ends (``j > d - g``) the UAV hovers at its last point and
keeps transmitting. If the data complete early the update is delivered at
that earlier instant but the UAV still finishes the planned flight. The
next cycle starts at ``max(d', F_next + delta)`` with ``d'`` the actual
delivery: the UAV always waits for the delivery, and otherwise keeps the
plan's timing (for the contiguous plans of the planner, ``F_next = d``, so
this is ``max(d', d + delta)``). An update not delivered by ``T`` is lost;
cycles starting at or after ``T`` are not executed.

With a policy: the decision epoch of cycle ``i + 1`` is the end of cycle
``i``, ``max(d', d + delta)`` (the UAV is then at the planned end of its
path), and the cycle the policy returns starts at ``max(epoch,
F_next + delta)`` -- for a plan the rule above, bit for bit. A closed-loop
policy designs each cycle at the epoch (``F_next`` = the epoch and
``delta = 0``), so it starts at once, where the previous one ended: the
engine checks both on every cycle (slot exact, position within
:data:`~aoi_des.planning.feedback.POSITION_TOLERANCE_M`) and raises a
:class:`~aoi_des.errors.TrajectoryError` naming the policy, the
replication and the cycle otherwise. The BS's verdict on each delivered
update reaches the UAV ``bs.feedback_delay_slots`` after the delivery
(:class:`~aoi_des.planning.feedback.Knowledge`). The epochs' states, the
policy's decisions and that check are :mod:`aoi_des.engines.epochs`'s, and
so is the tree of a pure policy's decisions by history, which the UAV walks
while its history is one met before.

Random numbers
--------------
Randomness is an argument: the sensing stream (anything with ``random()``;
the replication's :class:`~aoi_des.engines.streams.SensingStream`, which
reads its column of the block's stream) and the channel stream (a
``numpy.random.Generator``), both of :mod:`aoi_des.engines.streams`. The
``i``-th sensing uniform of a replication is the same number whatever
reads it and however many are read. Sensing draws: for each
executed cycle in execution order, one uniform per attempt in attempt
order -- for every policy, open- or closed-loop. So a closed-loop policy
reads the same uniforms as the open-loop dp plan for as long as it executes
the same cycles; a cycle it adds (a retry of a failed update) reads the next
``omega`` uniforms of the stream, those the plan's next cycle would have
read, and every later cycle reads the uniforms that follow.
Under importance sampling (:mod:`aoi_des.engines.importance`) a replication
draws instead one uniform per executed cycle, which decides the update
under the tilted failure probability -- a plan's cycle ``i`` from its
:class:`~aoi_des.engines.importance.Tilt`, a closed-loop policy's cycle
from its own ``q`` by the policy's
:class:`~aoi_des.engines.importance.PolicyTilt` -- and the replication's
log likelihood ratio is summed cycle by cycle in execution order.
Channel draws: per block in time order, the state uniform (LoS iff
``u < Pr_L``), then ``X = sigma * standard_normal()`` when shadowing is used.
Blocks without a transmission slot draw nothing. The ``mean`` link draws no
channel number, so the sensing outcomes are common random numbers across
link models, policies and parameter points.

Same-instant ordering
---------------------
Model events (timeouts, process ends, deliveries) use SimPy's ``NORMAL``
priority; the trace sampler wakes at :data:`SAMPLE_PRIORITY` and the end of
the horizon at :data:`HORIZON_PRIORITY`, both processed after every model
event of the same instant. So a delivery at instant ``t`` counts in
``A(t)`` (eq. (10)), and a delivery at ``T`` is within the horizon.

Counters: an update is *attempted* when its sensing completed by ``T``
(``g' <= T``), *successful* when it is attempted and its sensing succeeded,
*delivered* when it is successful and delivered by ``T``.

References
----------
.. [1] S. Zhang, H. Zhang, L. Song, Z. Han and H. V. Poor, "Sensing and
   Communication Tradeoff Design for AoI Minimization in a Cellular Internet
   of UAVs", Section II (eqs. (2)-(10)).
"""

from __future__ import annotations

from collections.abc import Generator as PyGenerator
from typing import TYPE_CHECKING, Any

import numpy as np
import simpy
from numpy.typing import NDArray

from aoi_des.engines.epochs import Epochs, history_tree
from aoi_des.engines.importance import PolicyTilt, Tilt, failure_probabilities
from aoi_des.engines.links import (
    LINK_MODELS,
    BlockFadingLink,
    CycleChannel,
    LazyTables,
    MeanLink,
    make_link,
)
from aoi_des.engines.records import ReplicationResult, Trace, TraceEvent
from aoi_des.engines.streams import UniformStream
from aoi_des.errors import SimulationError, choice_error
from aoi_des.planning.feedback import OpenLoop, Policy
from aoi_des.planning.schedule import check_plan

if TYPE_CHECKING:
    from aoi_des.planning.schedule import Cycle, Plan

__all__ = ["GRANT_PRIORITY", "HORIZON_PRIORITY", "SAMPLE_PRIORITY", "AgeMonitor", "At", "Uav",
           "release", "run_to_horizon", "sample_ages", "sense", "sense_tilted",
           "simulate_replication"]

GRANT_PRIORITY = simpy.events.EventPriority(2)
"""SimPy priority of a fleet's subchannel grants (:mod:`aoi_des.engines.fleet`): after
every model event of their instant, so that the uploads asked for and the
subchannels freed at one instant compete together."""

SAMPLE_PRIORITY = simpy.events.EventPriority(3)
"""SimPy priority of the trace sampler: after every model event of its instant."""

HORIZON_PRIORITY = simpy.events.EventPriority(4)
"""SimPy priority of the end of the horizon: the very last event at ``T``."""


# --------------------------------------------------------------------------- #
# Priority events
# --------------------------------------------------------------------------- #
class At(simpy.events.Event):
    """A timeout with an explicit same-instant priority (SimPy's are NORMAL).

    Built like :class:`simpy.events.Timeout`: triggered at creation and
    scheduled ``delay`` slots ahead with ``priority``.
    """

    def __init__(self, env: simpy.Environment, delay: int,
                 priority: simpy.events.EventPriority) -> None:
        # simpy.events.Event.__init__ inlined, as simpy's own Timeout.__init__ does.
        self.env = env
        self.callbacks: list[Any] = []
        self._ok = True
        self._value = None
        env.schedule(self, priority, delay)


# --------------------------------------------------------------------------- #
# AoI bookkeeping at the BS
# --------------------------------------------------------------------------- #
class AgeMonitor:
    """Per-task AoI at the BS, integrated exactly between events.

    Keeps, per task, the generation instant ``G_n`` of the freshest
    successful update received (``-A_n(0)`` before any) and the instant up
    to which the ages are summed. Between two events ``A_n(t) = t - G_n``
    grows by one per slot, so a segment of ages is an arithmetic series and
    its maximum is its last term: the cost is O(events), never O(T).

    Parameters
    ----------
    n_tasks : int
        ``N``.
    horizon : int
        ``T`` [slots], ``>= 1``.
    initial_age : int
        ``A_n(0)`` [slots], ``>= 0``.
    """

    def __init__(self, n_tasks: int, horizon: int, initial_age: int = 0) -> None:
        self.horizon = int(horizon)
        self.generation = [-int(initial_age)] * n_tasks
        self._summed_to = [0] * n_tasks
        self._total = [0] * n_tasks
        self._peak = [-1] * n_tasks
        self.attempted = 0
        self.successful = 0
        self.delivered = 0

    def age(self, task: int, t: int) -> int:
        """``A_n(t)`` [slots] with the updates received so far."""
        return t - self.generation[task]

    def _advance(self, task: int, t_end: int) -> None:
        # Sum A(a+1) .. A(t_end) with the current G: (a+1 + t_end) n / 2 - n G.
        a = self._summed_to[task]
        if t_end <= a:
            return
        n = t_end - a
        G = self.generation[task]
        self._total[task] += (a + 1 + t_end) * n // 2 - n * G
        self._peak[task] = max(self._peak[task], t_end - G)
        self._summed_to[task] = t_end

    def receive(self, task: int, generation: int, now: int) -> None:
        """A successful update generated at ``generation`` arrives at instant ``now``.

        The ages before ``now`` keep the old ``G``; ``A(now)`` already uses
        the new one (a delivery at ``t`` counts in ``A(t)``, eq. (10)).
        """
        # _advance(task, now - 1), inlined: one call per delivery.
        G = self.generation[task]
        a = self._summed_to[task]
        if now - 1 > a:
            n = now - 1 - a
            self._total[task] += (a + now) * n // 2 - n * G
            if now - 1 - G > self._peak[task]:
                self._peak[task] = now - 1 - G
            self._summed_to[task] = now - 1
        if generation > G:
            self.generation[task] = int(generation)

    def finish(self) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
        """Sum the ages up to ``T``; return (total, peak) per task [slots]."""
        T = self.horizon
        gen, summed, total, peak = self.generation, self._summed_to, self._total, self._peak
        for n in range(len(gen)):  # _advance(n, T), inlined: one pass over the tasks
            a = summed[n]
            if T > a:
                k, G = T - a, gen[n]
                total[n] += (a + 1 + T) * k // 2 - k * G
                if T - G > peak[n]:
                    peak[n] = T - G
                summed[n] = T
        return (np.asarray(self._total, dtype=np.int64), np.asarray(self._peak, dtype=np.int64))

    def total(self) -> int:
        """The per-task totals summed so far, added up [slots] (after :meth:`finish`: the total)."""
        return sum(self._total)


def run_to_horizon(env: simpy.Environment, horizon: int) -> None:
    """Process every event before the end of the horizon, its :data:`HORIZON_PRIORITY` event.

    As ``env.run(until=At(env, horizon, HORIZON_PRIORITY))``, event for event
    (the end's event is processed too), without the exception that stops
    ``env.run``.
    """
    end = At(env, horizon, HORIZON_PRIORITY)
    step = env.step
    while end.callbacks is not None:
        step()


def release(env: simpy.Environment, uavs: list[Uav]) -> None:
    """Let a replication's SimPy objects go as soon as it ends (after :func:`run_to_horizon`).

    Drops the events still scheduled after the horizon (SimPy keeps them in
    ``Environment._queue``) and stops every UAV's process (:meth:`Uav.stop`).
    A finished replication's environment, its events and its suspended
    processes reference one another; without this, each replication's
    objects wait for the cycle collector (a few percent of a fleet's
    replication, in collections that walk them all), while now they are
    freed when the caller drops them, but for the environment itself (a
    cycle of its own, as SimPy binds its event classes to it). Nothing of
    the replication may run after it.
    """
    env._queue.clear()
    for u in uavs:
        u.stop()


def sample_ages(env: simpy.Environment, monitor: AgeMonitor, out: NDArray[np.int64]
             ) -> PyGenerator[simpy.events.Event, Any, None]:
    """Trace sampler: ``out[n, t-1] = A_n(t)`` after the model events of instant ``t``."""
    n_tasks, horizon = out.shape
    for t in range(1, horizon + 1):
        yield At(env, 1, SAMPLE_PRIORITY)
        for n in range(n_tasks):
            out[n, t - 1] = monitor.age(n, t)


# --------------------------------------------------------------------------- #
# Sensing
# --------------------------------------------------------------------------- #
def sense(env: simpy.Environment, cycle: Cycle, index: int, rng: UniformStream,
          attempt_slots: int, log: list[TraceEvent] | None = None
          ) -> PyGenerator[simpy.events.Event, Any, bool]:
    """The sensing attempts of one cycle (eqs. (2)-(3)); returns the update's success.

    Each attempt lasts ``attempt_slots`` (``t0``) slots and draws one
    uniform from ``rng`` when it ends; it succeeds iff ``u < p``. All planned
    attempts are made whatever their outcome (the UAV cannot judge them).

    Parameters
    ----------
    env : simpy.Environment
    cycle : Cycle
        Gives ``attempts`` (``omega``) and ``attempt_probability`` (``p``).
    index : int
        Index of the cycle in the plan (for the trace).
    rng : UniformStream
        The replication's sensing stream (:class:`~aoi_des.engines.streams.SensingStream`).
    attempt_slots : int
        ``t0`` [slots].
    log : list of TraceEvent, optional
        Trace to append to.
    """
    p = cycle.attempt_probability
    success = False
    timeout, draw = env.timeout, rng.random
    for _ in range(cycle.attempts):
        yield timeout(attempt_slots)
        if log is None:
            if draw() < p:
                success = True
            continue
        ok = bool(draw() < p)
        success = success or ok
        log.append(TraceEvent(int(env.now), "attempt", cycle.task, index, ok))
    return success


def sense_tilted(env: simpy.Environment, cycle: Cycle, index: int, rng: UniformStream,
                 attempt_slots: int, failure_probability: float,
                 log: list[TraceEvent] | None = None
                 ) -> PyGenerator[simpy.events.Event, Any, bool]:
    """The sensing of one cycle under importance sampling; returns the update's success.

    The attempts take their ``omega t0`` slots; then one uniform ``v`` of
    the sensing stream decides the update: it fails iff ``v <
    failure_probability`` (the tilted ``q~`` of
    :mod:`aoi_des.engines.importance`), the same rule as the vectorized
    engine's :func:`~aoi_des.engines.vectorized.simulate_tilted`.
    """
    if cycle.attempts:
        yield env.timeout(cycle.attempts * attempt_slots)
    return not bool(rng.random() < failure_probability)


# --------------------------------------------------------------------------- #
# The UAV
# --------------------------------------------------------------------------- #
class Uav:
    """The UAV executing the cycles a policy picks (see the module docstring).

    Parameters
    ----------
    env : simpy.Environment
    plan : Plan
        The plan (executed when ``policy`` is None); gives the scenario.
    link : MeanLink or BlockFadingLink
        Or, in a fleet whose UAVs share subchannels, its
        :class:`~aoi_des.engines.fleet.SharedLink`.
    monitor : AgeMonitor
        The BS's bookkeeping, told of every delivered successful update.
    sensing_rng : UniformStream
        The replication's sensing stream (:class:`~aoi_des.engines.streams.SensingStream`).
    log : list of TraceEvent, optional
        Trace to append to.
    tilt : Tilt or PolicyTilt, optional
        Importance sampling of the updates' failures (:mod:`aoi_des.engines.importance`:
        a plan's :class:`~aoi_des.engines.importance.Tilt`, a closed-loop
        policy's :class:`~aoi_des.engines.importance.PolicyTilt`); the
        replication's log likelihood ratio accumulates in ``log_weight``.
    policy : Policy, optional
        Picks each cycle (:mod:`aoi_des.planning.feedback`); default the
        open-loop ``plan``.
    replication : int, optional
        The replication's index, named in a :class:`~aoi_des.errors.TrajectoryError`.
    access : Uplink, optional
        A fleet's BS uplink (:class:`aoi_des.engines.fleet.Uplink`): the UAV asks it
        for a subchannel when its sensing ends, hovers until one is granted,
        and frees it at the delivery. None: the paper's dedicated subchannel.
    member : int
        The UAV's index in its fleet (for ``access``).
    first_index : int
        Index, in the traced plan, of the first cycle this UAV executes (a
        fleet's UAVs number their cycles in one plan).
    """

    def __init__(self, env: simpy.Environment, plan: Plan, link: MeanLink | BlockFadingLink,
                 monitor: AgeMonitor, sensing_rng: UniformStream,
                 log: list[TraceEvent] | None = None, tilt: Tilt | PolicyTilt | None = None,
                 policy: Policy | None = None, replication: int | None = None,
                 access: Any = None, member: int = 0, first_index: int = 0) -> None:
        self.env = env
        self.plan = plan
        self.link = link
        self.monitor = monitor
        self.rng = sensing_rng
        self.log = log
        self.tilt = tilt
        self.policy: Policy = OpenLoop(plan) if policy is None else policy
        self.replication = replication
        self.access = access
        self.member = member
        self.first_index = first_index
        self.log_weight = 0.0
        #: The log likelihood ratio of each executed cycle, in order (importance sampling).
        self.log_terms: list[float] = []
        #: (cycle index, success) of the upload in progress, if any (kept with a trace only).
        self.uploading: tuple[int, bool] | None = None
        #: The cycles executed, in order.
        self.cycles: list[Cycle] = []
        self._steps = self.run()
        self.process = env.process(self._steps)

    def stop(self) -> None:
        """End the process after the horizon: close its generator, leave the event it waits on.

        A suspended process and the event it waits on reference each other
        (the event's callback is the process), and its generator's frame
        references the UAV, which references the process: without this, a
        replication's processes and their events are freed by the cycle
        collector, not as soon as the replication ends.
        """
        self._steps.close()
        target = self.process.target
        if target is not None and target.callbacks is not None:
            target.callbacks.clear()

    def _note(self, kind: str, c: Cycle, i: int, value: Any = None) -> None:
        if self.log is not None:
            self.log.append(TraceEvent(int(self.env.now), kind, c.task, self.first_index + i,
                                       value))

    def run(self) -> PyGenerator[simpy.events.Event, Any, None]:
        """Process: ask the policy for a cycle, execute it, until T or no cycle.

        The sensing (:func:`sense`, :func:`sense_tilted`) and the upload (the
        link's ``upload``) run inside this process (``yield from``; without a
        trace or a tilt the attempts of :func:`sense` are made here, and the
        ``mean`` link's upload is its one timeout) rather than as SimPy
        sub-processes, which would cost two events each (their start and
        their end) and a process object. What their end event did to the
        same-instant order is kept: the UAV went on only after the model
        events already due at that instant, so it yields a zero-delay
        timeout when any is; the order of everything it does next (its
        trace, its requests, the channel draws of a fleet's links) is the
        sub-processes' own, event for event.
        """
        env, mon, log, tilt, rng = self.env, self.monitor, self.log, self.tilt, self.rng
        access, link, policy = self.access, self.link, self.policy
        member, first = self.member, self.first_index
        timeout, cycles, peek = env.timeout, self.cycles, env.peek
        sc = self.plan.scenario
        T = sc.horizon_slots
        t0 = sc.sensing.attempt_slots
        delay, i = 0, 0
        # An open-loop plan's decision is its next cycle whatever the state: the state, the
        # verdicts and the position, which nothing else reads, are not built for it.
        planned = policy.plan.cycles if type(policy) is OpenLoop else None
        # Any other policy decides at the epochs (a pure one's decisions of histories met
        # before are read from its tree; a fleet's UAVs, whose deliveries depend on one
        # another's uploads, go without).
        tree = None if planned is not None or access is not None else history_tree(policy, sc)
        epochs: Epochs | None = None  # made at the first epoch that asks the policy
        # On the tree: the nodes after the history so far by the outcome of its last cycle
        # (the root's key is None), the last node walked and that outcome; off it: None.
        after = None if tree is None else tree.top
        node, outcome = None, None
        # The mean link's upload (MeanLink.upload) is its planned d - g slots: one timeout.
        mean = type(link) is MeanLink
        draw = rng.random
        # The instant, as env.now: kept here across the timeouts, read back after the others.
        now = int(env.now)
        while True:
            if planned is not None:
                if i >= len(planned):
                    return
                c = planned[i]
            else:
                nxt = None if after is None else after.get(outcome)
                if nxt is not None:  # a history met before: the decision kept for it
                    node, decision, after = nxt, nxt.decision, nxt.children
                else:  # checked: its cycle starts where and when the UAV is
                    if epochs is None:
                        epochs = Epochs(policy, sc, self.replication, tree)
                    decision, after = epochs.decide(now, node, outcome), None
                if decision is None:
                    return
                c = decision[0]
            wait = c.start_slot + delay - now
            if wait > 0:
                yield timeout(wait)
                now += wait
            start = now
            if start >= T:
                return
            delay = start - c.start_slot
            cycles.append(c)
            if log is not None:
                self._note("start", c, i)
            flight = c.sensing_start_slot - c.start_slot
            yield timeout(flight)  # the sensing flight
            now += flight
            if log is not None:
                self._note("sense", c, i)
            if tilt is None and log is None:
                # sense(), its attempts made here: one timeout of t0 slots and one uniform each.
                p, success = c.attempt_probability, False
                for _ in range(c.attempts):
                    yield timeout(t0)
                    if draw() < p:
                        success = True
                now += c.attempts * t0
            elif tilt is None:
                success = yield from sense(env, c, i, rng, t0, log)
                now = int(env.now)
            else:
                q = float(failure_probabilities([c.attempt_probability], [c.attempts])[0])
                relevant = c.attempts >= 1 and c.delivery_slot + delay <= T
                tilted, log_fail, log_success = tilt.step(i, q, relevant)
                success = yield from sense_tilted(env, c, i, rng, t0, tilted)
                # Summed cycle by cycle in execution order, as the vectorized engine sums
                # a plan's; a fleet sums its members' terms in its own order.
                term = log_success if success else log_fail
                self.log_terms.append(term)
                self.log_weight += term
                now = int(env.now)
            if peek() == now:
                yield timeout(0)  # behind the events due now, as a sub-process's end
            g = now
            mon.attempted += 1
            mon.successful += success
            if log is not None:
                self._note("generate", c, i, success)
                self.uploading = (i, success)
            channel = None
            if access is not None:
                # Hover where the sensing ended until the BS grants a subchannel.
                channel = yield access.acquire(member, c, first + i)
                now = int(env.now)
            if mean:
                tx = c.delivery_slot - c.generation_slot
                yield timeout(tx)
                now += tx
            else:
                yield from link.upload(c, i, log)
                now = int(env.now)
            if peek() == now:
                yield timeout(0)  # behind the events due now, as a sub-process's end
            if channel is not None:
                access.release(channel, member, c, first + i)
            d = now
            if success:
                mon.delivered += 1
                mon.receive(c.task, g, d)
            if after is not None:
                outcome = (g, d, success)
            elif epochs is not None:
                epochs.delivered(g, d, success)
            if log is not None:
                self.uploading = None
                self._note("deliver", c, i, success)
            # The rest of the planned flight: the next epoch is its end.
            wait = c.delivery_slot + delay - d
            if wait > 0:
                yield timeout(wait)
                now += wait
            i += 1


# --------------------------------------------------------------------------- #
# One replication
# --------------------------------------------------------------------------- #
def simulate_replication(
    plan: Plan,
    sensing_rng: UniformStream,
    channel_rng: np.random.Generator | None = None,
    link: str = "mean",
    trace: bool = False,
    tables: tuple[CycleChannel, ...] | LazyTables | None = None,
    checked: bool = False,
    tilt: Tilt | PolicyTilt | None = None,
    policy: Policy | None = None,
    replication: int | None = None,
) -> ReplicationResult:
    """Run one replication of a plan, or of a policy, with SimPy.

    Parameters
    ----------
    plan : Plan
        The schedule to execute (planned or synthetic).
    sensing_rng : UniformStream
        Sensing stream of the replication (:func:`aoi_des.engines.streams.sensing_stream`;
        anything with ``random()`` returning a uniform float will do).
    channel_rng : numpy.random.Generator, optional
        Channel stream; required by the stochastic links, unused by ``mean``.
    link : {"mean", "los-nlos", "los-nlos-shadowing"}
        BS link model.
    trace : bool
        Record the events and the per-slot AoI paths (costs O(N T) memory).
    tables : tuple of CycleChannel, optional
        :func:`channel_tables` of the plan, to share between replications.
    checked : bool
        Skip :func:`check_plan` (the caller already ran it).
    tilt : Tilt or PolicyTilt, optional
        Importance sampling of the updates' failures (mean link only): a
        :class:`~aoi_des.engines.importance.Tilt` of the plan's cycles, or
        for a closed-loop policy a
        :class:`~aoi_des.engines.importance.PolicyTilt`.
    policy : Policy, optional
        Picks the cycles from the realized state (:mod:`aoi_des.planning.feedback`);
        default the open-loop ``plan``. A closed-loop policy's ``plan`` only
        gives the scenario (an empty plan will do).
    replication : int, optional
        The replication's index, named when a closed-loop policy's cycle
        does not start where the UAV is; default the ``replication`` of the
        sensing stream (:class:`~aoi_des.engines.streams.SensingStream`).

    Returns
    -------
    ReplicationResult
        Totals over ``t = 1..T`` [slots] and counters.

    Raises
    ------
    TrajectoryError
        A closed-loop policy returned a cycle that does not start at the
        epoch and at the UAV's position (:mod:`aoi_des.planning.feedback`).
    """
    if link not in LINK_MODELS:
        raise choice_error(SimulationError, "link", link, LINK_MODELS, "link model")
    if plan.uavs:
        raise SimulationError("plan", f"a fleet of {plan.scenario.n_uavs} UAVs",
                              "one UAV's model cannot run it: use "
                              "aoi_des.engines.fleet.simulate_fleet_replication")
    if not checked:
        check_plan(plan, need_positions=link != "mean")
    sc = plan.scenario
    T = sc.horizon_slots
    env = simpy.Environment()
    monitor = AgeMonitor(sc.n_tasks, T, sc.timing.initial_age_slots)
    log: list[TraceEvent] | None = [] if trace else None
    paths = None
    if trace:
        paths = np.zeros((sc.n_tasks, T), dtype=np.int64)
        env.process(sample_ages(env, monitor, paths))
    if tilt is not None and link != "mean":
        raise SimulationError("link", link, "importance sampling needs the 'mean' link")
    closed = policy is not None and policy.closed_loop
    if closed and sc.n_uavs > 1:
        raise SimulationError("scenario", f"a fleet of {sc.n_uavs} UAVs", "one UAV's model "
                              "cannot run its closed-loop policy: use "
                              "aoi_des.engines.fleet.simulate_fleet_replication")
    if tilt is not None and closed != isinstance(tilt, PolicyTilt):
        raise SimulationError("tilt", type(tilt).__name__, "a closed-loop policy is tilted "
                              "by a PolicyTilt (a rule for the cycles it picks), an open-loop "
                              "plan by the Tilt of its cycles")
    if closed and link != "mean":
        tables = LazyTables(sc)
    bs_link = make_link(link, env, plan, channel_rng, tables)
    if replication is None:
        replication = getattr(sensing_rng, "replication", None)
    uav = Uav(env, plan, bs_link, monitor, sensing_rng, log, tilt, policy, replication)
    if isinstance(tables, LazyTables):
        tables.cycles = uav.cycles
    run_to_horizon(env, T)
    release(env, [uav])
    if log is not None and uav.uploading is not None:
        i, ok = uav.uploading
        log.append(TraceEvent(T, "lost", uav.cycles[i].task, i, ok))
    total, peak = monitor.finish()
    tr = Trace(tuple(log), paths) if log is not None and paths is not None else None
    return ReplicationResult(monitor.total(), total, peak, monitor.attempted,
                             monitor.successful, monitor.delivered, tr, uav.log_weight)

"""The policy interface: what a scheduling policy sees at each decision epoch.

The paper's schedule is open-loop: the UAV follows a fixed plan whatever
happens. But the BS verifies every update (footnote 1 of the paper), so it
can tell the UAV, at the delivery, whether the update succeeded. A
*policy* picks the next update cycle at each decision epoch from what the
UAV knows then; the engine (:mod:`aoi_des.engines.des`) executes the cycle
and asks again at the next epoch.

Decision epochs
---------------
Epoch ``k`` is the end of cycle ``k - 1``: the later of its delivery and the
end of its planned flight (``0`` for the first). The BS's verdict on an
update (success or failure of its sensing) reaches the UAV
``bs.feedback_delay_slots`` slots after the delivery (default 0: at the
delivery itself, in time for the epoch it ends). The UAV never waits for a
verdict: it decides with the verdicts that have arrived by the epoch.

What a policy sees: :class:`DecisionState`
------------------------------------------
``now`` (the epoch [slot]), ``cycles_done`` (cycles executed so far), the UAV's
``position_m`` and ``last_task`` (the task of the cycle it just ended, -1
before the first: where the next cycle starts), ``known_generation`` (per
task, the generation instant of the freshest update the UAV knows the BS
holds; ``-A_n(0)`` before any), ``pending`` (delivered updates whose verdict
has not arrived, with their success probabilities), ``verdicts`` (the
verdicts that arrived since the previous epoch) and ``step`` (a number the
policy attached to its previous decision; an open-loop plan uses the
plan's cycle index, ``retry`` the index of the dp plan's cycle it follows).
With no feedback delay ``pending`` is empty and the UAV's knowledge is the
BS's: ``now - known_generation[n]`` is the age ``A_n(now)`` at the BS.

A policy is an object with ``name``, ``closed_loop`` and
``decide(state) -> Decision | None`` (None: no further cycle; the UAV stays
idle to the end of the horizon). A decision is a
:class:`~aoi_des.planning.schedule.Cycle` and its ``step``. A policy whose
decisions are a pure function of the state may say so with a hashable
``history_key`` (equal keys, equal decisions): the engine then keeps its
decisions by the history of outcomes that led to them and asks it only at
a history no replication met before (:mod:`aoi_des.engines.epochs`). The engine
starts the cycle at ``max(now, cycle.start_slot + delay)``, ``delay`` being
how late the previous cycle started against its own ``start_slot``: an
open-loop plan keeps its timing and its planned idle times, exactly as the
engine executed plans before this interface (:class:`OpenLoop`, tested bit
for bit); a closed-loop policy designs each cycle at ``now``, so it starts
at once.

The UAV is where it is
----------------------
A cycle is a flight: its planned positions (``Cycle.positions_m``) start
where the UAV is, and the bits of its upload (``omega x`` data per attempt,
eq. (9)) are those of that flight. So every cycle a closed-loop policy
returns must start at the epoch (``cycle.start_slot == now``) and at the
UAV's position (:func:`starts_at`: within :data:`POSITION_TOLERANCE_M`); a
cycle planned from another point (a task's end point the UAV never flew
to) would teleport the UAV and carry bits it could not send from where it
is. The engine refuses such a cycle
(:class:`~aoi_des.errors.TrajectoryError`, naming the policy, the
replication and the cycle), so a policy cannot break the invariant silently.

:class:`Knowledge` is the engine's bookkeeping of the verdicts (the
pending queue, the arrival instants); policies only read the
:class:`DecisionState` it makes.

References
----------
.. [1] S. Zhang, H. Zhang, L. Song, Z. Han and H. V. Poor, "Sensing and
   Communication Tradeoff Design for AoI Minimization in a Cellular Internet
   of UAVs", Section II-B (footnote 1: the BS verifies the sensing) and
   Section V (the open-loop schedule).
"""

from __future__ import annotations

import math
from collections import deque
from typing import TYPE_CHECKING, NamedTuple, Protocol

import numpy as np

from aoi_des.planning.schedule import Cycle, Plan

if TYPE_CHECKING:
    from aoi_des.config.scenario import Scenario

__all__ = ["POSITION_TOLERANCE_M", "Decision", "DecisionState", "Knowledge", "OpenLoop",
           "Pending", "Policy", "Verdict", "decision", "distance_m", "expected_generation",
           "start_offset_m", "starts_at", "verdict"]

POSITION_TOLERANCE_M = 1e-6
"""Largest distance [m] between the UAV and the start of the next cycle of a closed-loop policy.

Cycles of one task end at the same point whatever their origin (the
transmission flight starts above the target), up to rounding: 1e-13 m on
the paper scenario, so 1e-6 m separates rounding from a real jump by many
orders of magnitude either way."""


class Verdict(NamedTuple):
    """The BS's verdict on one delivered update, as the UAV receives it.

    Attributes
    ----------
    cycle_index : int
        The cycle's index in the replication (execution order).
    task : int
        0-based task index.
    generation_slot : int
        ``g``, the update's generation instant [slot].
    delivery_slot : int
        ``d``, its delivery instant [slot].
    success : bool
        Whether its sensing succeeded (eq. (3)).
    """

    cycle_index: int
    task: int
    generation_slot: int
    delivery_slot: int
    success: bool


class Pending(NamedTuple):
    """A delivered update whose verdict has not reached the UAV yet."""

    task: int
    generation_slot: int
    success_probability: float


class DecisionState(NamedTuple):
    """What the UAV knows at a decision epoch (see the module docstring).

    Attributes
    ----------
    now : int
        The epoch [slot].
    cycles_done : int
        Cycles executed so far (the next cycle's index).
    position_m : ndarray, shape (3,)
        The UAV's position [m].
    last_task : int
        Task of the cycle just ended (-1 before the first cycle).
    known_generation : tuple of int
        Per task, the generation instant [slot] of the freshest update the UAV
        knows the BS holds (``-A_n(0)`` before any).
    pending : tuple of Pending
        Delivered updates without a verdict yet, in delivery order.
    verdicts : tuple of Verdict
        Verdicts that arrived since the previous epoch, in delivery order.
    step : int
        The ``step`` of the policy's previous decision (-1 before the first).
    """

    now: int
    cycles_done: int
    position_m: np.ndarray
    last_task: int
    known_generation: tuple[int, ...]
    pending: tuple[Pending, ...]
    verdicts: tuple[Verdict, ...]
    step: int


class Decision(NamedTuple):
    """A policy's choice: the next cycle, and a number it gets back as ``state.step``."""

    cycle: Cycle
    step: int


#: ``tuple.__new__``: a named tuple made from a tuple of its fields, as its class's call makes it.
_tuple_new = tuple.__new__


def verdict(cycle_index: int, task: int, generation_slot: int, delivery_slot: int,
            success: bool) -> Verdict:
    """``Verdict(...)``, made as fast as a tuple (the engine makes one per delivery)."""
    return _tuple_new(Verdict, (cycle_index, task, generation_slot, delivery_slot, success))


def decision(cycle: Cycle, step: int) -> Decision:
    """``Decision(cycle, step)``, made as fast as a tuple (one per decision epoch)."""
    return _tuple_new(Decision, (cycle, step))


class Policy(Protocol):
    """A scheduling policy (see the module docstring)."""

    name: str
    closed_loop: bool

    def decide(self, state: DecisionState) -> Decision | None:
        """The next cycle from ``state``, or None for no further cycle."""


def expected_generation(state: DecisionState) -> list[float]:
    """Per task, ``E[G_n]`` [slot] given what the UAV knows.

    The known generation, updated by every pending update in delivery order
    with its success probability (``E[G] <- P g + (1 - P) E[G]``); with no
    feedback delay, the known generation itself.
    """
    out = [float(g) for g in state.known_generation]
    for p in state.pending:
        if p.generation_slot > out[p.task]:
            P = p.success_probability
            out[p.task] = P * p.generation_slot + (1.0 - P) * out[p.task]
    return out


def distance_m(a_m: np.ndarray, b_m: np.ndarray) -> float:
    """Euclidean distance [m] between two points [m] (3-vectors)."""
    return math.dist(a_m, b_m)


def start_offset_m(cycle: Cycle, position_m: np.ndarray) -> float:
    """Distance [m] from ``position_m`` [m] to the first planned position of ``cycle``.

    ``inf`` for a cycle without planned positions (it cannot show where it starts).
    """
    pos = cycle.positions_m
    if type(pos) is not np.ndarray or pos.dtype != np.float64:
        pos = np.asarray(pos, dtype=float)
    if pos.ndim != 2 or pos.shape[0] == 0 or pos.shape[1] != len(position_m):
        return math.inf
    if type(position_m) is np.ndarray:
        position_m = position_m.tolist()
    # On Python floats: the same distance, read faster than numpy's scalars.
    return math.dist(pos[0].tolist(), position_m)


def starts_at(cycle: Cycle, position_m: np.ndarray) -> bool:
    """Whether ``cycle`` starts at ``position_m`` [m] (within :data:`POSITION_TOLERANCE_M`)."""
    return start_offset_m(cycle, position_m) <= POSITION_TOLERANCE_M


class OpenLoop:
    """An open-loop plan as a policy: cycle ``k`` at epoch ``k``, whatever the verdicts.

    Parameters
    ----------
    plan : Plan
    """

    closed_loop = False

    def __init__(self, plan: Plan) -> None:
        self.plan = plan
        self.name = plan.policy

    def decide(self, state: DecisionState) -> Decision | None:
        """Cycle ``state.cycles_done`` of the plan (None after the last)."""
        i = state.cycles_done
        cycles = self.plan.cycles
        return Decision(cycles[i], i) if i < len(cycles) else None


class Knowledge:
    """The UAV's knowledge of the BS's verdicts during one replication (engine side).

    Parameters
    ----------
    scenario : Scenario
        Gives ``N``, ``A_n(0)`` and ``bs.feedback_delay_slots``.
    """

    def __init__(self, scenario: Scenario) -> None:
        self.delay = int(scenario.bs.feedback_delay_slots)
        self.generation = [-int(scenario.timing.initial_age_slots)] * scenario.n_tasks
        # (arrival instant, verdict, success probability), by delivery order.
        self._queue: deque[tuple[int, Verdict, float]] = deque()
        # With no delay, the verdicts arrived since the last epoch (applied at once).
        self._arrived: list[Verdict] = []

    def deliver(self, verdict: Verdict, success_probability: float) -> None:
        """An update was delivered at ``verdict.delivery_slot``; its verdict arrives later.

        With no feedback delay it arrives at the delivery, which comes before
        the next epoch (the end of the cycle): it is applied at once.
        """
        if self.delay:
            self._queue.append((verdict.delivery_slot + self.delay, verdict,
                                success_probability))
            return
        self._arrived.append(verdict)
        if verdict.success and verdict.generation_slot > self.generation[verdict.task]:
            self.generation[verdict.task] = verdict.generation_slot

    def advance(self, now: int) -> list[Verdict]:
        """Apply the verdicts arrived by epoch ``now``; return those arrived since the last epoch.

        :meth:`state` without the state: the engine calls it alone at an
        epoch whose state it does not need (:mod:`aoi_des.engines.epochs`).
        """
        if not self.delay:
            arrived, self._arrived = self._arrived, []
            return arrived
        arrived = []
        q, generation = self._queue, self.generation
        while q and q[0][0] <= now:
            v = q.popleft()[1]
            arrived.append(v)
            if v.success and v.generation_slot > generation[v.task]:
                generation[v.task] = v.generation_slot
        return arrived

    def state(self, now: int, cycles_done: int, position_m: np.ndarray, last_task: int,
              step: int) -> DecisionState:
        """The :class:`DecisionState` at epoch ``now`` (the verdicts arrived by then applied)."""
        arrived = self.advance(now)
        q = self._queue
        pending = tuple([Pending(v.task, v.generation_slot, P) for _, v, P in q]) if q else ()
        # DecisionState(...) without the generated __new__'s call: one per decision epoch.
        return _tuple_new(DecisionState, (now, cycles_done, position_m, last_task,
                                          tuple(self.generation), pending, tuple(arrived),
                                          step))

"""A UAV's decision epochs under a policy: the state it knows, the decision, its check.

The SimPy engine (:class:`~aoi_des.engines.des.Uav`) executes the cycles a
policy picks (:mod:`aoi_des.planning.feedback`). :class:`Epochs` is one
replication's side of that exchange: at each decision epoch it makes the
:class:`~aoi_des.planning.feedback.DecisionState` from the UAV's
:class:`~aoi_des.planning.feedback.Knowledge` of the BS's verdicts, asks the
policy, and checks that a closed-loop policy's cycle starts where and when
the UAV is ("The UAV is where it is" in :mod:`aoi_des.planning.feedback`);
at each delivery it passes the verdict on to the knowledge.

Histories met before
--------------------
A closed-loop policy that is a pure function of the state says so with a
hashable ``history_key`` (the package's policies,
:mod:`aoi_des.planning.closed_loop`: equal keys, equal decisions). Under such
a policy a replication's state at epoch ``k`` is a function of the outcomes
of its first ``k`` cycles alone: each cycle starts at its epoch (the check
above), so its sensing ends at a fixed instant ``g``, and what follows --
the next epoch, the UAV's position, the verdict, when it reaches the UAV --
is fixed by the update's success and its delivery instant ``d`` (the one
outcome a stochastic link varies). By induction the decision at epoch ``k``
is a function of the outcomes ``(g, d, success)`` of cycles ``0..k-1``: the
process keeps the decisions of the histories it met in a tree
(:class:`HistoryTree`, one per policy, for the engine scenario it first
runs on; the cache ``engines.epochs.histories``), whose node for a history holds its decision
and whose edges are the next cycle's outcomes. A replication walks the
tree from its root while its history is one met before, and neither builds
a state nor asks the policy: its decisions, its cycles and its numbers are
those the policy would give. At the first history never met, the knowledge
is made again from the path walked (the verdicts delivered and the epochs
at which they were read, in order: the same operations as along the way,
hence the same state), and from there on the replication decides as
without the tree and adds its decisions to it. A decision enters the tree
only once it has passed the check, so a walk never skips a check that
would fail. A full tree (:data:`NODES_KEPT`) keeps what it holds and grows
no more: the first replications of a run meet the most frequent histories
(the all-success run and its single failures), which are those kept.

The trees change no result: without one (a policy without
``history_key``, a fleet's UAVs, another engine scenario) every epoch asks
the policy, which answers what the tree would have.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np

from aoi_des.caches import LruCache
from aoi_des.errors import TrajectoryError
from aoi_des.planning.feedback import (
    POSITION_TOLERANCE_M,
    Decision,
    Knowledge,
    start_offset_m,
    verdict,
)

if TYPE_CHECKING:
    from aoi_des.config.scenario import Scenario
    from aoi_des.planning.feedback import Policy
    from aoi_des.planning.schedule import Cycle

__all__ = ["NODES_KEPT", "Epochs", "HistoryTree", "Node", "history_tree"]

#: Nodes (decisions) one tree keeps: about 0.4 kB each, besides the cycles they hold (a
#: shifted paper-scenario cycle adds about 5 kB, and the policies' caches of cycles hold
#: most of them too). On the paper scenario at p_th = 0.9 a tree holds about 600 nodes
#: after 1000 replications and 1200 after 6000: this is tens of thousands of replications.
NODES_KEPT = 8192

#: Trees one process keeps (one per pure policy).
TREES_KEPT = 8

_TREES: LruCache[HistoryTree] = LruCache(
    "engines.epochs.histories", TREES_KEPT,
    "per pure closed-loop policy, the decisions of the histories of outcomes its "
    "replications met")


class Node:
    """A history's decision in a :class:`HistoryTree`.

    Attributes
    ----------
    decision : Decision or None
        The policy's decision at the history's epoch (None: no further cycle).
    children : dict
        The outcome ``(g, d, success)`` of the decided cycle -> the node of the
        history it extends.
    parent : Node or None
        The history without its last cycle (None: the root, epoch 0).
    now : int
        The epoch [slot].
    outcome : tuple of (int, int, bool) or None
        The outcome of the previous cycle (the edge from ``parent``).
    """

    __slots__ = ("children", "decision", "now", "outcome", "parent")

    def __init__(self, decision: Decision | None, parent: Node | None, now: int,
                 outcome: tuple[int, int, bool] | None) -> None:
        self.decision = decision
        self.children: dict[tuple[int, int, bool] | None, Node] = {}
        self.parent = parent
        self.now = now
        self.outcome = outcome

    def path(self) -> list[Node]:
        """The nodes from the root to this one."""
        out: list[Node] = []
        n: Node | None = self
        while n is not None:
            out.append(n)
            n = n.parent
        out.reverse()
        return out


class HistoryTree:
    """The decisions of one pure policy by history (module docstring).

    Parameters
    ----------
    scenario : Scenario
        The engine's scenario (its horizon, its attempts' length, the UAV's
        start, the BS's feedback delay), for which the histories hold.
    limit : int
        Most nodes kept.
    """

    __slots__ = ("limit", "scenario", "size", "top")

    def __init__(self, scenario: Scenario, limit: int = NODES_KEPT) -> None:
        self.scenario = scenario
        self.limit = int(limit)
        #: The root (epoch 0) under the key ``None``: the walk's first step is a child's.
        self.top: dict[tuple[int, int, bool] | None, Node] = {}
        self.size = 0

    @property
    def root(self) -> Node | None:
        """The node of epoch 0 (None: no replication met it yet)."""
        return self.top.get(None)

    def add(self, parent: Node | None, outcome: tuple[int, int, bool] | None,
            decision: Decision | None, now: int) -> Node | None:
        """The node of ``parent``'s history extended by ``outcome`` (None: the tree is full)."""
        if self.size >= self.limit:
            return None
        node = Node(decision, parent, now, outcome)
        (self.top if parent is None else parent.children)[outcome] = node
        self.size += 1
        return node


def history_tree(policy: Any, scenario: Scenario) -> HistoryTree | None:
    """The process's tree of ``policy`` run on ``scenario`` (None: the policy is not pure).

    One tree per ``policy.history_key``, for the first engine scenario it
    runs on; on another (unequal) scenario the replications go without.
    """
    key = getattr(policy, "history_key", None)
    if key is None or not policy.closed_loop:
        return None
    tree = _TREES.get(key)
    if tree is None:
        return _TREES.put(key, HistoryTree(scenario, NODES_KEPT))
    if tree.scenario is not scenario:
        if tree.scenario != scenario:
            return None
        tree.scenario = scenario  # the next replications compare identities
    return tree


class Epochs:
    """One replication's decision epochs under ``policy`` (module docstring).

    The engine walks the tree itself while the replication's history is one
    met before (a node's ``children`` by the outcome of its cycle, from the
    tree's ``top``), and asks :meth:`decide` at the first epoch it is not:
    from then on every epoch is decided here and every delivery reported
    (:meth:`delivered`).

    Parameters
    ----------
    policy : Policy
    scenario : Scenario
        The engine's scenario.
    replication : int or None
        Named when a cycle does not start where the UAV is.
    tree : HistoryTree, optional
        The policy's decisions by history (:func:`history_tree`), to which the
        replication adds those it meets first; None: every epoch asks the policy.
    """

    def __init__(self, policy: Policy, scenario: Scenario, replication: int | None,
                 tree: HistoryTree | None = None) -> None:
        self.policy = policy
        self.scenario = scenario
        self.replication = replication
        self.tree = tree
        #: The knowledge of the verdicts (None: on the tree, made when leaving it).
        self.know: Knowledge | None = None if tree is not None else Knowledge(scenario)
        #: The tree's node of the last epoch (None before the first, or off the tree).
        self.node: Node | None = None
        #: The outcome (g, d, success) of the last cycle delivered.
        self.outcome: tuple[int, int, bool] | None = None
        # The next cycle's index, the last cycle and its step, where the UAV is.
        self.i = 0
        self.cycle: Cycle | None = None
        self.step = -1
        self.position: np.ndarray | None = None

    def decide(self, now: int, node: Node | None = None,
               outcome: tuple[int, int, bool] | None = None) -> Decision | None:
        """The policy's decision at epoch ``now``, checked ("The UAV is where it is").

        On the tree, the first call names the last node walked (None: not
        even the root) and the outcome of its cycle.
        """
        if self.know is None:
            self._leave_tree(node, outcome)
        know = self.know
        assert know is not None
        if self.position is None:
            self.position = np.asarray(self.scenario.uav.start_m, dtype=float)
        last_task = -1 if self.cycle is None else self.cycle.task
        d = self.policy.decide(know.state(now, self.i, self.position, last_task, self.step))
        if d is not None:
            c, self.step = d
            self.cycle = c
            if self.policy.closed_loop and c.start_slot < self.scenario.horizon_slots:
                self._check(c, now)
        tree = self.tree
        if tree is not None:
            self.node = tree.add(self.node, self.outcome, d, now)
            if self.node is None:
                self.tree = None  # full: this replication goes on without it
        return d

    def delivered(self, g: int, d: int, success: bool) -> None:
        """The last decided cycle's update was generated at ``g`` and delivered at ``d``."""
        c = self.cycle
        assert c is not None and self.know is not None
        self.know.deliver(verdict(self.i, c.task, g, d, bool(success)), c.success_probability)
        self.outcome = (g, d, success)
        self.i += 1
        self.position = c.end_position_m

    def _leave_tree(self, node: Node | None, outcome: tuple[int, int, bool] | None) -> None:
        """The knowledge at the epoch after ``node``'s, from the path walked to it.

        The verdicts of the path's cycles are delivered and read at the path's
        epochs, in order (the last one's outcome is ``outcome``).
        """
        know = Knowledge(self.scenario)
        path = [] if node is None else node.path()
        for j, n in enumerate(path):
            know.advance(n.now)
            assert n.decision is not None
            c = n.decision.cycle
            g, d, success = path[j + 1].outcome if j + 1 < len(path) else outcome  # type: ignore[misc]
            know.deliver(verdict(j, c.task, g, d, bool(success)), c.success_probability)
        self.know, self.node, self.outcome = know, node, outcome
        if path:
            last = path[-1].decision
            assert last is not None
            self.i, self.cycle, self.step = len(path), last.cycle, last.step
            self.position = last.cycle.end_position_m

    def _check(self, c: Cycle, now: int) -> None:
        """Refuse a closed-loop cycle that does not start at ``now`` and where the UAV is."""
        position = self.position
        assert position is not None
        # start_offset_m on floats (the same distance): its numpy reading costs more.
        try:
            if c.start_slot == now and math.dist(
                    c.positions_m[0].tolist(), position.tolist()) <= POSITION_TOLERANCE_M:
                return
        except (AttributeError, IndexError, TypeError, ValueError):
            pass  # not a (K, 3) array: the message below says why
        off = start_offset_m(c, position)
        if c.start_slot == now and off <= POSITION_TOLERANCE_M:
            return
        where = ", ".join(f"{x:.3f}" for x in np.asarray(position, dtype=float))
        raise TrajectoryError(
            str(self.policy.name), self.replication, self.i,
            f"the cycle of task {c.task} starts at slot {c.start_slot}, {off:.6g} m from the "
            f"UAV, which is at slot {now} and ({where}) m: every cycle must start where and "
            "when the previous one ended")

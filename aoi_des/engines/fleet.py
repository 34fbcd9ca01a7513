"""Discrete-event model of a fleet: K UAV processes contending for the BS's subchannels.

The fleet's plan (:mod:`aoi_des.planning.fleet`) gives every UAV its cycles
as planned under the paper's dedicated subchannel (``Plan.dedicated``, or
the plan itself when nothing waits). Here each UAV is one
:class:`~aoi_des.engines.des.Uav` process executing its own cycles exactly
as the paper's single UAV does (flight, attempts, upload, the rest of the
planned flight; a delay carried to the next cycle), with one addition:
when its sensing ends it asks the BS's :class:`Uplink` for a subchannel,
hovers until one is granted and frees it at the delivery. The uplink is
not precomputed: grants are made from the requests of the replication as
it runs, so a stochastic link (a slower or faster upload) moves the
others' grants too.

The uplink is a small resource of ``M`` subchannels rather than a
``simpy.Resource`` / ``PriorityResource`` because its rule needs two
things those do not give: the requests made and the subchannels freed at
one instant compete together (a SimPy resource grants at the release,
before a request of the same instant is made), and the age-aware rule
ranks the waiting uploads by a priority that depends on the instant of the
grant. So a grant is decided by one event per instant at
:data:`~aoi_des.engines.des.GRANT_PRIORITY`, after every model event of the
instant, by the same rule as
:func:`~aoi_des.planning.fleet.queue_timeline`; under the ``mean`` link
the replication then executes exactly that function's timeline, which
is what the vectorized engine and the exact expectation use.

Access models: ``dedicated`` is ``M = K`` (nothing ever waits); ``queue``
is ``M = fleet.subchannels``; ``shared`` with ``M < K`` replaces the
uplink and the UAVs' links with a :class:`SharedUplink`: a UAV starts its
upload at its generation on subchannel ``k mod M`` (a :class:`SharedLink`),
and the subchannel recomputes its transmitters' bits under their mutual
interference whenever one starts or completes, scheduling the next
completion; under the ``mean`` link this executes
:func:`~aoi_des.planning.fleet.shared_timeline` bit for bit (the same
:class:`~aoi_des.planning.fleet.SharedSubchannel` arithmetic). Under the
block-fading links a :class:`FadedSharedUplink` does the same with each
UAV's received power its own faded SNR (its own block state, LoS/NLoS and
shadowing of its own path at its own position): ``SINR_k = snr_k / (1 +
sum_j snr_j)`` over the others on its subchannel, the threshold applied to
the SINR; the blocks are aligned in time for all UAVs, so the subchannel
also recomputes at every block boundary while one of its UAVs transmits.
Uploads that never overlap on a subchannel are delivered as under the
dedicated link, bit for bit. With ``M >= K`` no subchannel is shared and
every link model runs as under ``dedicated``.

Random numbers: UAV ``k`` reads the sensing uniforms of its segment of the
replication's stream (``Plan.draw_starts`` of its first cycle; under
importance sampling, one uniform per executed cycle of the plan, in plan
order); the stochastic links of all UAVs read the replication's one
channel stream, in the order of the events (each UAV has its own block
state, since the LoS state is that of its own path; on shared subchannels
the states are drawn in the subchannels' updates, in the order
:class:`FadedSharedUplink` gives).

Closed-loop policies (:func:`closed_loop_members`, ``policy`` of
:func:`simulate_fleet_replication`): every UAV runs the policy over its own
tasks (:class:`~aoi_des.planning.closed_loop.MemberPolicy`), from its own
position, epoch and the BS's verdicts on its own updates. It designs each
cycle at its epoch as if its subchannel were free, as the independent
planner plans; its upload then waits for a subchannel as an open-loop
member's does, so its delivery, its verdict and its next epoch come as much
later, and the next cycle starts where and when the UAV then is (the
engine's trajectory check, per UAV). Its links are built for the cycles it
executes as it executes them. Random numbers: UAV ``k`` of ``K`` reads the
replication's sensing uniforms ``u[k], u[k + K], u[k + 2K], ...`` (one per
attempt, or one per executed cycle under importance sampling, in its
execution order): disjoint, unbounded and dense, so no UAV's outcomes
depend on how far the others got (contiguous segments would need a bound
on a UAV's draws, and the block layout of the sensing streams makes far
draws costly). With ``K = 1`` this is the one-UAV closed-loop stream, bit
for bit. Under importance sampling one
:class:`~aoi_des.engines.importance.PolicyTilt` tilts every executed cycle
of every UAV, and the log likelihood ratio is summed UAV by UAV, each in
execution order. A closed-loop UAV numbers its traced cycles from 0 (the
trace names the UAV through the task, ``scenario.task_uavs``).
"""

from __future__ import annotations

import dataclasses
import functools
import heapq
import itertools
from collections.abc import Callable
from collections.abc import Generator as PyGenerator
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np
import simpy

from aoi_des.config.link import BITS_SLACK, slot_bits
from aoi_des.engines import des
from aoi_des.engines.importance import PolicyTilt, Tilt
from aoi_des.engines.links import (
    LINK_MODELS,
    CycleChannel,
    LazyTables,
    channel_tables,
    draw_block_state,
    make_link,
)
from aoi_des.engines.records import ReplicationResult, Trace, TraceEvent
from aoi_des.engines.streams import SensingStream
from aoi_des.errors import SimulationError, choice_error
from aoi_des.model.radio import db_to_linear, linear_to_db
from aoi_des.planning.fleet import SharedSubchannel, Transmission, UploadPath, upload_path
from aoi_des.planning.schedule import Plan, check_plan

if TYPE_CHECKING:
    from aoi_des.config.scenario import Scenario
    from aoi_des.planning.closed_loop import FleetPolicy, MemberPolicy
    from aoi_des.planning.schedule import Cycle

__all__ = ["FadedSharedLink", "FadedSharedUplink", "Member", "SharedLink", "SharedUplink",
           "Uplink", "closed_loop_members", "fleet_members", "simulate_fleet_replication"]


class _Request(NamedTuple):
    asked: int          # instant the upload was asked for (the generation)
    uav: int
    cycle: int          # the cycle's index in the traced plan
    task: int
    tx_slots: int       # the planned transmission phase d - g [slots]
    gain: float         # P (g - g_prev): AoI reduction per remaining slot
    event: simpy.Event


#: ``_Request(*fields)`` without the Python-level ``__new__`` of a NamedTuple: one C call.
_new_request: Callable[[tuple[Any, ...]], _Request] = functools.partial(tuple.__new__, _Request)


class Uplink:
    """The BS's ``M`` subchannels, granted once per instant by the fleet's rule.

    Parameters
    ----------
    env : simpy.Environment
    subchannels : int
        ``M``.
    rule : {"fcfs", "age"}
        ``fleet.bs_rule`` (:mod:`aoi_des.planning.fleet`).
    horizon : int
        ``T`` [slots].
    initial_age : int
        ``A_n(0)`` [slots] (the age rule's previous generation of a first update).
    log : list of TraceEvent, optional
        Trace: ``"wait"`` when an upload is asked for (value: the UAV),
        ``"grant"`` when it gets a subchannel (value: (UAV, subchannel)),
        ``"free"`` when it frees it.

    Attributes
    ----------
    busy : int
        Subchannels in use.
    peak_busy : int
        The most ever in use at once (never more than ``M``).
    """

    def __init__(self, env: simpy.Environment, subchannels: int, rule: str, horizon: int,
                 initial_age: int = 0, log: list[TraceEvent] | None = None) -> None:
        self.env = env
        self.rule = rule
        self.horizon = int(horizon)
        self.initial_age = int(initial_age)
        self.log = log
        self.free = list(range(int(subchannels)))  # a heap: the lowest free one first
        self.waiting: list[_Request] = []  # fcfs: a heap, the first to ask first
        self.busy = 0
        self.peak_busy = 0
        self._last_generation: dict[int, int] = {}
        self._granting = False
        self._fcfs = rule != "age"

    def acquire(self, uav: int, cycle: Cycle, index: int) -> simpy.Event:
        """Ask for a subchannel now (the upload's generation); the event's value is its index."""
        env = self.env
        now = int(env.now)
        task = cycle.task
        last = self._last_generation
        prev = last.get(task, -self.initial_age)
        last[task] = now
        ev = env.event()
        if self._fcfs:
            # A _Request compares as its (asked, uav, ...): the rule's order; a UAV asks
            # once at a time, so no two requests tie on (asked, uav) and the fields after
            # them, which only the age rule ranks by, are never compared.
            heapq.heappush(self.waiting, _new_request((now, uav, index, task, 0, 0.0, ev)))
        else:
            self.waiting.append(_new_request((
                now, uav, index, task, cycle.delivery_slot - cycle.generation_slot,
                cycle.success_probability * (now - prev), ev)))
        if self.log is not None:
            self.log.append(TraceEvent(now, "wait", task, index, uav))
        if not self._granting and self.free:
            self._granting = True
            des.At(env, 0, des.GRANT_PRIORITY).callbacks.append(self._grant)
        return ev

    def release(self, channel: int, uav: int, cycle: Cycle, index: int) -> None:
        """The upload on ``channel`` is delivered: the subchannel is free from now."""
        heapq.heappush(self.free, channel)
        self.busy -= 1
        if self.log is not None:
            self.log.append(TraceEvent(int(self.env.now), "free", cycle.task, index,
                                       (uav, channel)))
        if not self._granting and self.waiting:  # this instant's grant, as acquire's
            self._granting = True
            des.At(self.env, 0, des.GRANT_PRIORITY).callbacks.append(self._grant)

    def _rank(self, r: _Request, now: int) -> tuple[float, int]:
        if self.rule == "age":
            # The expected reduction of the task's total AoI if served now.
            return -(r.gain * (self.horizon - (now + r.tx_slots) + 1)), r.uav
        return float(r.asked), r.uav

    def _grant(self, _: simpy.Event) -> None:
        self._granting = False
        env = self.env
        now = int(env.now)
        waiting, free, log, schedule = self.waiting, self.free, self.log, env.schedule
        while waiting and free:
            if self._fcfs:  # the first to ask (the lowest UAV index among equals)
                req = heapq.heappop(waiting)
            else:
                req = min(waiting, key=lambda r: self._rank(r, now))
                waiting.remove(req)
            channel = heapq.heappop(free)
            self.busy += 1
            if self.busy > self.peak_busy:
                self.peak_busy = self.busy
            if log is not None:
                log.append(TraceEvent(now, "grant", req.task, req.cycle, (req.uav, channel)))
            # req.event.succeed(channel), inlined (the event is new: never triggered).
            ev = req.event
            ev._ok = True
            ev._value = channel
            schedule(ev)


class _SubchannelUpdates:
    """When the shared subchannels are updated: at most once per instant, and at the next event.

    The scheduling that :class:`SharedUplink` and :class:`FadedSharedUplink`
    share: :meth:`_request` asks for one update of a subchannel at the
    present instant, at :data:`~aoi_des.engines.des.GRANT_PRIORITY`;
    :meth:`_wake` schedules the update a subchannel's own state asks for
    next (its next completion, or a block boundary), which a change of its
    transmitters since makes stale (the subchannel's version). A subclass
    implements ``_update(ch)``, which raises the version.
    """

    def __init__(self, env: simpy.Environment, subchannels: int,
                 log: list[TraceEvent] | None) -> None:
        self.env = env
        self.log = log
        self.subchannels = int(subchannels)
        self._version = [0] * self.subchannels
        self._update_at = [-1] * self.subchannels
        #: The most transmitters ever on one subchannel at once.
        self.peak_sharing = 0

    def _update(self, ch: int) -> None:
        raise NotImplementedError

    def _request(self, ch: int) -> None:
        now = int(self.env.now)
        if self._update_at[ch] != now:
            self._update_at[ch] = now
            des.At(self.env, 0, des.GRANT_PRIORITY).callbacks.append(
                lambda _: self._update(ch))

    def _wake(self, ch: int, delay: int) -> None:
        version = self._version[ch]
        des.At(self.env, delay, des.GRANT_PRIORITY).callbacks.append(
            lambda _: self._tick(ch, version))

    def _tick(self, ch: int, version: int) -> None:
        if version == self._version[ch]:  # else the transmitters changed since
            self._update(ch)


class SharedUplink(_SubchannelUpdates):
    """The BS's ``M`` shared subchannels: rates that react to transmissions starting and ending.

    UAV ``k`` transmits on subchannel ``k mod M``
    (:class:`~aoi_des.planning.fleet.SharedSubchannel`, one per subchannel).
    An upload that starts (:meth:`transmit`, at its generation) or completes
    changes its subchannel's transmitters, so the subchannel is updated once
    at that instant, at :data:`~aoi_des.engines.des.GRANT_PRIORITY` (after
    every model event of the instant, so that the uploads that start and
    complete at one instant change the rates together): the completed
    uploads are delivered, the new ones join, every transmitter's bits are
    recomputed and the next completion is scheduled (a completion scheduled
    before is then stale). Under the ``mean`` link this is the arithmetic
    of :func:`~aoi_des.planning.fleet.shared_timeline`, call for call.

    Parameters
    ----------
    env : simpy.Environment
    scenario : Scenario
    subchannels : int
        ``M``.
    log : list of TraceEvent, optional
        Trace: ``"transmit"`` when an upload starts (value: (UAV, subchannel)).
    """

    def __init__(self, env: simpy.Environment, scenario: Scenario, subchannels: int,
                 log: list[TraceEvent] | None = None) -> None:
        super().__init__(env, subchannels, log)
        self.channels = [SharedSubchannel(scenario) for _ in range(self.subchannels)]
        self._joining: list[list[Transmission]] = [[] for _ in range(self.subchannels)]
        self._events: dict[Transmission, simpy.Event] = {}  # an upload -> its delivery

    def transmit(self, uav: int, path: UploadPath, index: int, task: int,
                 cycle: int) -> simpy.Event | None:
        """Start an upload now; the event succeeds at its delivery (None: nothing to send)."""
        if path.need_bits <= 0.0:
            return None
        now = int(self.env.now)
        ch = uav % self.subchannels
        tx = Transmission(uav, index, path, now)
        ev = self.env.event()
        self._events[tx] = ev
        self._joining[ch].append(tx)
        if self.log is not None:
            self.log.append(TraceEvent(now, "transmit", task, cycle, (uav, ch)))
        self._request(ch)
        return ev

    def _update(self, ch: int) -> None:
        now = int(self.env.now)
        self._update_at[ch] = -1
        channel = self.channels[ch]
        for tx in channel.advance(now):
            self._events.pop(tx).succeed()
        for tx in self._joining[ch]:
            channel.join(tx)
        self._joining[ch].clear()
        self.peak_sharing = max(self.peak_sharing, len(channel.active))
        nxt = channel.recompute(now)
        self._version[ch] += 1
        if nxt is not None:
            self._wake(ch, nxt - now)


class SharedLink:
    """One UAV's BS link on a shared subchannel (the ``upload`` process the UAV runs).

    Parameters
    ----------
    uplink : SharedUplink
    uav : int
    paths : tuple of UploadPath
        Per planned cycle of the UAV.
    first_index : int
        Index of its first cycle in the traced plan.
    """

    name = "mean"

    def __init__(self, uplink: SharedUplink, uav: int, paths: tuple[UploadPath, ...],
                 first_index: int = 0) -> None:
        self.uplink = uplink
        self.uav = uav
        self.paths = paths
        self.first_index = first_index

    def upload(self, cycle: Cycle, index: int, log: list[TraceEvent] | None = None
               ) -> PyGenerator[simpy.events.Event, Any, None]:
        """Process that ends at the instant the upload's bits are complete."""
        ev = self.uplink.transmit(self.uav, self.paths[index], index, cycle.task,
                                  self.first_index + index)
        if ev is not None:
            yield ev


class _Faded:
    """An upload in progress on a shared subchannel under a block-fading link."""

    __slots__ = ("cycle", "event", "need", "sent", "start", "table", "task", "uav")

    def __init__(self, uav: int, table: CycleChannel, start: int, need: float, task: int,
                 cycle: int, event: simpy.Event) -> None:
        self.uav = uav
        self.table = table
        self.start = start      # its generation instant, offset 0 of its table [slot]
        self.need = need        # bits to send [bit]
        self.sent = 0.0         # bits sent up to the subchannel's last update [bit]
        self.task = task
        self.cycle = cycle      # its cycle's index in the traced plan
        self.event = event      # succeeds at its delivery


class FadedSharedUplink(_SubchannelUpdates):
    """The BS's ``M`` shared subchannels under a block-fading link (``los-nlos``, ``-shadowing``).

    As :class:`SharedUplink`, UAV ``k`` transmits on subchannel ``k mod M``
    from its generation until its bits are complete, every transmitter's
    slots recomputed at :data:`~aoi_des.engines.des.GRANT_PRIORITY` when an
    upload starts or completes; here also at every block boundary (blocks
    of ``B = link.block_slots`` slots of the absolute time axis, aligned
    for all UAVs) while one is active, since the block states, and with
    them every transmitter's rate, change there: one event per block
    boundary, as :class:`~aoi_des.engines.links.BlockFadingLink` sleeps to
    a block's end.

    Each UAV keeps its own block state (LoS/NLoS, and the shadowing ``X``
    [dB] of its own path), drawn as the UAV's
    :class:`~aoi_des.engines.links.BlockFadingLink` draws it: when an upload
    of the UAV is active in a block it has no state for, with the LoS
    probability at its position of that slot; the state is kept across its
    uploads within a block. Its faded SNR in a slot is that of its table
    (``CycleChannel``, the planned position of the slot) in its state,
    minus ``X``; a slot it shares carries ``min(alone, slot_bits(SINR))``,
    ``SINR = snr_k / (1 + sum_j snr_j)`` in linear power over the noise,
    the sum over the others transmitting on its subchannel, each at its own
    faded SNR (the arithmetic of
    :func:`~aoi_des.planning.fleet.shared_bits`, with faded SNRs for the
    mean ones); alone, it carries exactly the bits the UAV's
    ``BlockFadingLink`` would, summed per block the same way, so uploads
    that never overlap on a subchannel are delivered as under the
    dedicated link.

    Random numbers: the replication's one channel stream, in the order of
    the updates (at an instant, the subchannels in the order their updates
    were scheduled; on a subchannel, the transmitters entering a block
    without a state draw in UAV order): the state uniform, then the
    shadowing normal when used, as ``BlockFadingLink``.

    Parameters
    ----------
    env : simpy.Environment
    scenario : Scenario
    subchannels : int
        ``M``.
    rng : numpy.random.Generator
        The replication's channel stream.
    shadowing : bool
        ``los-nlos-shadowing`` when True.
    log : list of TraceEvent, optional
        Trace: ``"transmit"`` when an upload starts (value: (UAV, subchannel)),
        ``"block"`` when a UAV's block state is drawn (value: (LoS, X [dB])).
    """

    def __init__(self, env: simpy.Environment, scenario: Scenario, subchannels: int,
                 rng: np.random.Generator, shadowing: bool,
                 log: list[TraceEvent] | None = None) -> None:
        super().__init__(env, subchannels, log)
        self.scenario = scenario
        self.rng = rng
        self.shadowing = shadowing
        self.block_slots = scenario.link.block_slots
        self._threshold_db = scenario.radio.snr_threshold_db
        self._active: list[list[_Faded]] = [[] for _ in range(self.subchannels)]
        self._joining: list[list[_Faded]] = [[] for _ in range(self.subchannels)]
        self._since = [0] * self.subchannels
        self._cum = [np.zeros((0, 0)) for _ in range(self.subchannels)]
        self._done: list[list[bool]] = [[] for _ in range(self.subchannels)]
        self._next_delivery: list[int | None] = [None] * self.subchannels
        self._blocks: dict[int, tuple[int, bool, float]] = {}  # UAV -> (block, LoS, X)

    def transmit(self, uav: int, table: CycleChannel, need: float, task: int,
                 cycle: int) -> simpy.Event | None:
        """Start an upload now; the event succeeds at its delivery (None: nothing to send)."""
        if need <= 0.0:
            return None
        now = int(self.env.now)
        ch = uav % self.subchannels
        ev = self.env.event()
        self._joining[ch].append(_Faded(uav, table, now, need, task, cycle, ev))
        if self.log is not None:
            self.log.append(TraceEvent(now, "transmit", task, cycle, (uav, ch)))
        self._request(ch)
        return ev

    def _state(self, tx: _Faded, block: int, now: int) -> tuple[bool, float]:
        """UAV ``tx.uav``'s state in ``block``, drawn if it has none (BlockFadingLink's draw)."""
        st = self._blocks.get(tx.uav)
        if st is None or st[0] != block:
            tab = tx.table
            p_los = float(tab.los_probability[min(now - tx.start, len(tab.los_probability) - 1)])
            los, x = draw_block_state(self.rng, p_los, self.scenario, self.shadowing)
            st = (block, los, x)
            self._blocks[tx.uav] = st
            if self.log is not None:
                self.log.append(TraceEvent(now, "block", tx.task, tx.cycle, (los, x)))
        return st[1], st[2]

    def _update(self, ch: int) -> None:
        now = int(self.env.now)
        self._update_at[ch] = -1
        active = self._active[ch]
        # The slots sent since the last update, and the uploads complete now.
        e = now - self._since[ch]
        if e > 0 and active:
            cum = self._cum[ch]
            m = min(e, cum.shape[1])
            complete = self._next_delivery[ch] == now
            done = self._done[ch]
            kept = []
            for r, tx in enumerate(active):
                if m:
                    tx.sent = float(cum[r, m - 1])
                if complete and done[r]:
                    tx.event.succeed()
                else:
                    kept.append(tx)
            active = kept
        active.extend(self._joining[ch])
        self._joining[ch].clear()
        active.sort(key=lambda t: t.uav)
        self._active[ch] = active
        self._since[ch] = now
        self.peak_sharing = max(self.peak_sharing, len(active))
        self._version[ch] += 1
        self._next_delivery[ch] = None
        self._cum[ch] = np.zeros((0, 0))
        self._done[ch] = []
        if not active:
            return
        B = self.block_slots
        block = now // B
        n = (block + 1) * B - now  # to the block's end: the states stand until then
        rows = []
        snrs = []
        for tx in active:
            los, x = self._state(tx, block, now)
            tab = tx.table
            idx = np.minimum(np.arange(now - tx.start, now - tx.start + n),
                             len(tab.los_probability) - 1)
            snr = (tab.snr_los_db if los else tab.snr_nlos_db)[idx]
            # Alone: BlockFadingLink's bits, expression for expression.
            if x == 0.0:
                bits = (tab.bits_los if los else tab.bits_nlos)[idx]
            else:
                snr = snr - x
                bits = (slot_bits(self.scenario, snr) if np.any(snr >= self._threshold_db)
                        else np.zeros(n))
            rows.append(bits)
            snrs.append(snr)
        if len(active) > 1:
            # SharedSubchannel's arithmetic (shared_bits) at the faded SNRs.
            power = np.asarray(db_to_linear(np.stack(snrs)), dtype=float)
            others = np.stack([power[np.arange(len(active)) != i].sum(axis=0)
                               for i in range(len(active))])
            sinr = np.asarray(linear_to_db(power / (1.0 + others)), dtype=float)
            rows = list(np.minimum(np.stack(rows), slot_bits(self.scenario, sinr)))
        cum = np.stack([tx.sent + np.cumsum(b) for tx, b in zip(active, rows, strict=True)])
        reached = cum >= np.array([tx.need for tx in active])[:, None]
        hit = reached.any(axis=1)
        nxt = now + n
        if hit.any():
            first = np.where(hit, reached.argmax(axis=1), n)
            k = int(first.min())
            self._done[ch] = (first == k).tolist()
            self._next_delivery[ch] = nxt = now + k + 1
            cum = cum[:, :k + 1]
        self._cum[ch] = cum
        self._wake(ch, nxt - now)


class FadedSharedLink:
    """One UAV's BS link on a shared subchannel under a block-fading link.

    Parameters
    ----------
    uplink : FadedSharedUplink
    uav : int
    tables : tuple of CycleChannel or LazyTables
        Per cycle of the UAV (:func:`~aoi_des.engines.links.channel_tables`
        of its plan, or a closed-loop UAV's :class:`~aoi_des.engines.links.LazyTables`).
    first_index : int
        Index of its first cycle in the traced plan.
    """

    def __init__(self, uplink: FadedSharedUplink, uav: int,
                 tables: tuple[CycleChannel, ...] | LazyTables, first_index: int = 0) -> None:
        self.uplink = uplink
        self.uav = uav
        self.tables = tables
        self.first_index = first_index
        self.name = "los-nlos-shadowing" if uplink.shadowing else "los-nlos"

    def upload(self, cycle: Cycle, index: int, log: list[TraceEvent] | None = None
               ) -> PyGenerator[simpy.events.Event, Any, None]:
        """Process that ends at the instant the upload's bits are complete."""
        # The bits BlockFadingLink sends (not the mean link's UploadPath.need_bits).
        need = cycle.bits_required * (1.0 - BITS_SLACK)
        ev = self.uplink.transmit(self.uav, self.tables[index], need, cycle.task,
                                  self.first_index + index)
        if ev is not None:
            yield ev


class _Draws:
    """The replication's sensing uniforms, drawn from its stream as far as they are read."""

    def __init__(self, rng: SensingStream | np.random.Generator) -> None:
        self._rng = rng
        self.values: list[float] = []

    def at(self, i: int) -> float:
        """Uniform ``i`` of the replication (0-based)."""
        values = self.values
        if i >= len(values):
            n = max(i + 1 - len(values), len(values), 64)
            values.extend(float(x) for x in self._rng.random(n))
        return values[i]


class _Strided:
    """UAV ``k``'s uniforms in a closed-loop fleet of ``K``: ``u[k], u[k + K], u[k + 2K], ...``."""

    def __init__(self, draws: _Draws, start: int, step: int) -> None:
        self._draws = draws
        self._next = start
        self._step = step

    def random(self) -> float:
        i = self._next
        self._next = i + self._step
        return self._draws.at(i)


class _LazyPaths:
    """The shared-subchannel uploads of the cycles a closed-loop UAV executes, made when asked."""

    def __init__(self, scenario: Scenario) -> None:
        self.scenario = scenario
        self.cycles: list[Cycle] = []

    def __getitem__(self, index: int) -> UploadPath:
        return upload_path(self.scenario, self.cycles[index])


class _Segment:
    """UAV ``k``'s part of the replication's uniforms: ``values[start], values[start + 1], ...``."""

    def __init__(self, values: list[float], start: int) -> None:
        #: The next uniform: the iterator's own ``__next__``, one C call per uniform.
        self.random: Callable[[], float] = itertools.islice(values, start, None).__next__


@dataclasses.dataclass(frozen=True)
class Member:
    """One UAV of a fleet's plan, as its process executes it.

    Attributes
    ----------
    uav : int
        Its index in the fleet.
    plan : Plan
        Its planned cycles (global task indices) in a scenario whose
        ``[uav]`` is this UAV's (its start, its envelope).
    first_index : int
        Index of its first cycle in the dedicated plan (its trace names its
        cycles from there).
    draw_start : int
        Its first sensing uniform.
    tilt_start, tilt_stop : int
        Its executed cycles in the fleet's plan (importance sampling's slice).
    tables : tuple of CycleChannel or None
        Channel tables of its cycles (stochastic links).
    paths : tuple of UploadPath or None
        Its uploads on a shared subchannel (``shared`` access with ``M < K``).
    policy : MemberPolicy or None
        The closed-loop policy it runs over its own tasks
        (:func:`closed_loop_members`; ``plan`` then has no cycles and only
        gives its scenario); None: it executes ``plan``.
    """

    uav: int
    plan: Plan
    first_index: int
    draw_start: int
    tilt_start: int
    tilt_stop: int
    tables: tuple[CycleChannel, ...] | None = None
    paths: tuple[UploadPath, ...] | None = None
    policy: MemberPolicy | None = None


def fleet_members(plan: Plan, link: str = "mean") -> tuple[Member, ...]:
    """The UAVs of a fleet's plan, each with its cycles as planned (once per plan)."""
    sc = plan.scenario
    planned = plan.dedicated if plan.dedicated is not None else plan
    # The executed cycles of the plan, numbered as importance sampling numbers them.
    executed = [u for u, c in zip(plan.uavs, plan.cycles, strict=True)
                if c.start_slot < sc.horizon_slots]
    shares = _shares(sc)
    out = []
    t0 = 0
    for k, spec in enumerate(sc.uav_specs):
        idx = [i for i, u in enumerate(planned.uavs) if u == k]
        n_flown = executed.count(k)
        sub = dataclasses.replace(sc, uav=spec.kinematics(sc.uav))
        mine = dataclasses.replace(planned, scenario=sub,
                                   cycles=tuple(planned.cycles[i] for i in idx),
                                   assumed_delivery_slots=(), uavs=(), draw_starts=(),
                                   n_draws=None, dedicated=None)
        first = idx[0] if idx else len(planned.cycles)
        draw = planned.draw_starts[idx[0]] if idx else 0
        out.append(Member(k, mine, first, draw, t0, t0 + n_flown,
                          channel_tables(mine) if link != "mean" else None,
                          tuple(upload_path(sc, c) for c in mine.cycles) if shares else None))
        t0 += n_flown
    return tuple(out)


def closed_loop_members(plan: Plan, policy: FleetPolicy) -> tuple[Member, ...]:
    """The UAVs of a fleet running a closed-loop policy, each over its own tasks.

    UAV ``k``'s member has an empty plan in a scenario whose ``[uav]`` is
    its own (its start, its envelope) and ``policy.members[k]``; it numbers
    its cycles from 0 in execution order (a trace names the UAV by the
    task, ``scenario.task_uavs``) and reads the sensing uniforms ``k, k + K,
    k + 2K, ...`` of the replication (module docstring).
    """
    sc = plan.scenario
    if len(policy.members) != sc.n_uavs:
        raise SimulationError("policy", policy.name, f"has {len(policy.members)} UAVs' "
                              f"policies for a fleet of {sc.n_uavs}")
    out = []
    for k, spec in enumerate(sc.uav_specs):
        sub = dataclasses.replace(sc, uav=spec.kinematics(sc.uav))
        shell = Plan(scenario=sub, policy=policy.name, cycles=())
        out.append(Member(k, shell, 0, k, 0, 0, policy=policy.members[k]))
    return tuple(out)


def _shares(scenario: Scenario) -> bool:
    """Whether UAVs share a subchannel: ``shared`` access with fewer subchannels than UAVs."""
    return scenario.fleet.access == "shared" and scenario.fleet.subchannels < scenario.n_uavs


def _slice(tilt: Tilt, a: int, b: int) -> Tilt:
    return dataclasses.replace(tilt, failure=tilt.failure[a:b], tilted=tilt.tilted[a:b],
                               log_lr_fail=tilt.log_lr_fail[a:b],
                               log_lr_success=tilt.log_lr_success[a:b])


def simulate_fleet_replication(
    plan: Plan,
    sensing_rng: SensingStream | np.random.Generator,
    channel_rng: np.random.Generator | None = None,
    link: str = "mean",
    trace: bool = False,
    members: tuple[Member, ...] | None = None,
    checked: bool = False,
    tilt: Tilt | PolicyTilt | None = None,
    policy: FleetPolicy | None = None,
) -> ReplicationResult:
    """Run one replication of a fleet's plan, or of a closed-loop policy, with SimPy.

    See the module docstring.

    Parameters
    ----------
    plan : Plan
        A fleet's plan (``plan.uavs`` set; :func:`aoi_des.plan` of a fleet
        scenario); with ``policy``, any plan of the fleet's scenario (an
        empty one will do: it only gives the scenario).
    sensing_rng : SensingStream or numpy.random.Generator
        The replication's sensing stream; ``plan.n_draws`` uniforms are read
        (one per executed cycle under importance sampling); under a
        closed-loop policy as many as its UAVs read.
    channel_rng : numpy.random.Generator, optional
        The replication's channel stream (stochastic links).
    link : {"mean", "los-nlos", "los-nlos-shadowing"}
    trace : bool
        Record the events (the uplink's among them) and the per-slot AoI paths.
    members : tuple of Member, optional
        :func:`fleet_members` of the plan, to share between replications.
    checked : bool
        Skip :func:`check_plan`.
    tilt : Tilt or PolicyTilt, optional
        Importance sampling of the updates' failures (mean link): a plan's
        :class:`~aoi_des.engines.importance.Tilt`, or under ``policy`` its
        :class:`~aoi_des.engines.importance.PolicyTilt` (one factor on every
        executed cycle of every UAV).
    policy : FleetPolicy, optional
        A closed-loop policy run by every UAV over its own tasks
        (:func:`~aoi_des.planning.closed_loop.make_fleet_policy`; module docstring).

    Returns
    -------
    ReplicationResult
        As :func:`aoi_des.engines.des.simulate_replication`; the log-weight
        summed over the executed cycles in plan order (a closed-loop
        policy's: UAV by UAV, each in execution order).

    Raises
    ------
    TrajectoryError
        A UAV's closed-loop policy returned a cycle that does not start
        where and when the UAV is.
    """
    if link not in LINK_MODELS:
        raise choice_error(SimulationError, "link", link, LINK_MODELS, "link model")
    closed = policy is not None and bool(policy.closed_loop)
    if not plan.uavs and not closed:
        raise SimulationError("plan", "one UAV", "is not a fleet's plan: use "
                              "aoi_des.engines.des.simulate_replication")
    if tilt is not None and link != "mean":
        raise SimulationError("link", link, "importance sampling needs the 'mean' link")
    if tilt is not None and closed != isinstance(tilt, PolicyTilt):
        raise SimulationError("tilt", type(tilt).__name__, "a closed-loop policy is tilted "
                              "by a PolicyTilt (a rule for the cycles it picks), a fleet's "
                              "plan by the Tilt of its cycles")
    shares = _shares(plan.scenario)
    if shares and link != "mean" and channel_rng is None:
        raise SimulationError("channel_rng", None, f"link {link!r} needs a channel stream")
    if not checked:
        check_plan(plan, need_positions=link != "mean")
    if members is None:
        members = (closed_loop_members(plan, policy) if policy is not None and closed
                   else fleet_members(plan, link))
    sc = plan.scenario
    T = sc.horizon_slots
    env = simpy.Environment()
    monitor = des.AgeMonitor(sc.n_tasks, T, sc.timing.initial_age_slots)
    log: list[TraceEvent] | None = [] if trace else None
    paths = None
    if trace:
        paths = np.zeros((sc.n_tasks, T), dtype=np.int64)
        env.process(des.sample_ages(env, monitor, paths))
    # dedicated, or shared with a subchannel per UAV: no upload ever waits or shares.
    M = sc.fleet.subchannels if sc.fleet.access == "queue" else sc.n_uavs
    uplink = Uplink(env, M, sc.fleet.bs_rule, T, sc.timing.initial_age_slots, log)
    shared: SharedUplink | FadedSharedUplink | None = None
    if shares and link == "mean":
        shared = SharedUplink(env, sc, sc.fleet.subchannels, log)
    elif shares and channel_rng is not None:
        shared = FadedSharedUplink(env, sc, sc.fleet.subchannels, channel_rng,
                                   link == "los-nlos-shadowing", log)
    replication = getattr(sensing_rng, "replication", None)
    if closed:
        uavs = _closed_loop_uavs(env, sc, members, link, sensing_rng, channel_rng, monitor,
                                 log, tilt, replication, None if shared else uplink, shared)
    else:
        if isinstance(tilt, PolicyTilt):  # refused above: keeps the type checker informed
            raise SimulationError("tilt", "PolicyTilt", "a fleet's plan is tilted by a Tilt")
        n = tilt.n_cycles if tilt is not None else int(plan.n_draws or 0)
        values = sensing_rng.random(n).tolist() if n else []
        uavs = []
        for m in members:
            start = m.tilt_start if tilt is not None else m.draw_start
            if isinstance(shared, FadedSharedUplink):
                if m.tables is None:
                    raise SimulationError("members", "fleet_members(plan)", "were built for "
                                          "another link: build them for this link")
                bs_link: Any = FadedSharedLink(shared, m.uav, m.tables, m.first_index)
            elif shared is not None:
                if m.paths is None:
                    raise SimulationError("members", "fleet_members(plan)", "were built for "
                                          "another access model: build them for this plan")
                bs_link = SharedLink(shared, m.uav, m.paths, m.first_index)
            else:
                bs_link = make_link(link, env, m.plan, channel_rng, m.tables)
            uavs.append(des.Uav(env, m.plan, bs_link, monitor, _Segment(values, start), log,
                                None if tilt is None else _slice(tilt, m.tilt_start,
                                                                 m.tilt_stop),
                                None, replication, access=None if shared else uplink,
                                member=m.uav, first_index=m.first_index))
    des.run_to_horizon(env, T)
    des.release(env, uavs)
    if log is not None:
        for u in uavs:
            if u.uploading is not None:
                i, ok = u.uploading
                log.append(TraceEvent(T, "lost", u.cycles[i].task, u.first_index + i, ok))
    total, peak = monitor.finish()
    log_weight = 0.0
    for u in uavs:  # in plan order, as the vectorized engine sums it
        for term in u.log_terms:
            log_weight += term
    tr = Trace(tuple(log), paths) if log is not None and paths is not None else None
    return ReplicationResult(monitor.total(), total, peak, monitor.attempted,
                             monitor.successful, monitor.delivered, tr, log_weight)


def _closed_loop_uavs(env: simpy.Environment, sc: Scenario, members: tuple[Member, ...],
                      link: str, sensing_rng: SensingStream | np.random.Generator,
                      channel_rng: np.random.Generator | None, monitor: des.AgeMonitor,
                      log: list[TraceEvent] | None, tilt: Tilt | PolicyTilt | None,
                      replication: int | None, uplink: Uplink | None,
                      shared: SharedUplink | FadedSharedUplink | None) -> list[des.Uav]:
    """The processes of a closed-loop fleet: each UAV asks its policy for every cycle.

    A UAV's link is built for the cycles it executes as it executes them
    (channel tables and shared-subchannel uploads made when first asked),
    as the one-UAV engine does for a closed-loop policy.
    """
    draws = _Draws(sensing_rng)
    uavs = []
    for m in members:
        tables = LazyTables(m.plan.scenario) if link != "mean" else None
        lazy_paths = _LazyPaths(sc) if isinstance(shared, SharedUplink) else None
        if isinstance(shared, FadedSharedUplink) and tables is not None:
            bs_link: Any = FadedSharedLink(shared, m.uav, tables, 0)
        elif lazy_paths is not None and isinstance(shared, SharedUplink):
            bs_link = SharedLink(shared, m.uav, lazy_paths, 0)  # type: ignore[arg-type]
        else:
            bs_link = make_link(link, env, m.plan, channel_rng, tables)
        u = des.Uav(env, m.plan, bs_link, monitor, _Strided(draws, m.uav, len(members)), log,
                    tilt, m.policy, replication, access=uplink, member=m.uav, first_index=0)
        if tables is not None:
            tables.cycles = u.cycles
        if lazy_paths is not None:
            lazy_paths.cycles = u.cycles
        uavs.append(u)
    return uavs

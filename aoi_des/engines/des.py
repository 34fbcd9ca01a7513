"""Discrete-event model of one replication: the UAV executes a Plan (SimPy).

Time is ``env.now`` in slots on the instant axis of :mod:`aoi_des.plan`:
instants ``t = 0, 1, ..., T`` are slot boundaries and the age ``A_n(t)`` is
evaluated at ``t = 1..T``. Four kinds of process share one
``simpy.Environment``:

* :class:`Uav` executes the plan cycle by cycle: sensing flight, sensing
  attempts (:func:`sense`), upload over the BS link, and the rest of the
  planned flight;
* :func:`sense` makes the ``omega`` attempts of ``t0`` slots each. Attempt
  ``k`` succeeds when ``u < p`` for the next uniform ``u`` of the sensing
  stream and ``p = exp(-xi d_s)`` (eq. (2), ``Cycle.attempt_probability``;
  the attempts are made while hovering, so all at the same distance). The
  UAV does not learn the outcome (footnote 1 of the paper: the BS verifies
  it), so it always makes every planned attempt; the update succeeds iff at
  least one attempt does (eq. (3));
* the BS link (:class:`MeanLink` or :class:`BlockFadingLink`) carries the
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

Link models
-----------
``mean``
    The paper's link: mean pathloss (eq. (5)) and a deterministic rate, so
    the delivery instant is the plan's, ``d' = g' + (d - g)``.
``los-nlos``
    The LoS/NLoS state of each block of ``B = scenario.link.block_slots``
    slots of the absolute time axis (instants ``[b B, (b + 1) B)``) is drawn
    with the LoS probability at the UAV position of the first transmission
    slot of that block; the block uses ``PL_LoS`` or ``PL_NLoS``, not their
    dB average. A slot carries ``W log2(1 + SNR) slot_s`` bits when
    ``SNR >= gamma_th`` and nothing otherwise (eqs. (6)-(8)), so a delivery
    can come later or earlier than planned.
``los-nlos-shadowing``
    As ``los-nlos`` with a zero-mean normal shadowing ``X`` [dB] per block
    added to the pathloss, of standard deviation ``link.shadowing_los_db`` or
    ``link.shadowing_nlos_db`` according to the block's state.

Random numbers
--------------
Randomness is an argument: the sensing stream and the channel stream are
``numpy.random.Generator`` objects (built per replication by
:func:`aoi_des.montecarlo.replication_streams`). Sensing draws: for each
executed cycle in plan order, one uniform per attempt in attempt order.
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
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np
import simpy
from numpy.typing import NDArray

from aoi_des.errors import SimulationError
from aoi_des.model import radio
from aoi_des.planning.schedule import check_plan

if TYPE_CHECKING:
    from aoi_des.config.scenario import Scenario
    from aoi_des.planning.schedule import Cycle, Plan

__all__ = [
    "HORIZON_PRIORITY",
    "LINK_MODELS",
    "SAMPLE_PRIORITY",
    "AgeMonitor",
    "BlockFadingLink",
    "CycleChannel",
    "MeanLink",
    "ReplicationResult",
    "SimulationError",
    "Trace",
    "TraceEvent",
    "Uav",
    "channel_tables",
    "check_plan",
    "make_link",
    "sense",
    "simulate_replication",
]

LINK_MODELS = ("mean", "los-nlos", "los-nlos-shadowing")
"""Link models of the BS link (see the module docstring)."""

SAMPLE_PRIORITY = simpy.events.EventPriority(2)
"""SimPy priority of the trace sampler: after every model event of its instant."""

HORIZON_PRIORITY = simpy.events.EventPriority(3)
"""SimPy priority of the end of the horizon: the very last event at ``T``."""

#: Relative slack on the bits still to send, the same as the planner's
#: delivery search (``cycle.TransmissionProfile.delivery_offset``), so that a
#: slot the planner counts as completing the upload completes it here too.
_BITS_SLACK = 1e-12


# --------------------------------------------------------------------------- #
# Records
# --------------------------------------------------------------------------- #
class TraceEvent(NamedTuple):
    """One event of a traced replication.

    Attributes
    ----------
    slot : int
        Instant of the event [slot].
    kind : str
        ``"start"`` (cycle starts), ``"sense"`` (first attempt starts),
        ``"attempt"`` (an attempt ends; value: its success), ``"generate"``
        (sensing ends; value: the update's success), ``"block"`` (a channel
        block is drawn; value: ``(los, shadowing_db)``), ``"deliver"`` (the
        upload is complete; value: the update's success) or ``"lost"`` (the
        upload was not complete at ``T``; value: the update's success).
    task : int
        0-based task index.
    cycle : int
        0-based index of the cycle in the plan.
    value : Any
        See ``kind``; None for ``"start"`` and ``"sense"``.
    """

    slot: int
    kind: str
    task: int
    cycle: int
    value: Any = None


@dataclass(frozen=True)
class Trace:
    """Events and AoI sample paths of one replication.

    Attributes
    ----------
    events : tuple of TraceEvent
        In processing order (time order; same-instant events in the order
        SimPy processed them).
    aoi : ndarray of int64, shape (N, T)
        ``aoi[n, t - 1] = A_n(t)`` [slots], as seen by the sampler after the
        model events of instant ``t``.
    """

    events: tuple[TraceEvent, ...]
    aoi: NDArray[np.int64]


@dataclass(frozen=True)
class ReplicationResult:
    """Per-replication totals (a few numbers) and the optional trace.

    Attributes
    ----------
    total_aoi : int
        ``sum_n sum_{t=1}^T A_n(t)`` [slots].
    task_aoi : ndarray of int64, shape (N,)
        ``sum_{t=1}^T A_n(t)`` of each task [slots].
    peak_aoi : ndarray of int64, shape (N,)
        ``max_{1<=t<=T} A_n(t)`` of each task [slots].
    attempted, successful, delivered : int
        Updates whose sensing completed by T / that also succeeded / that
        were also delivered by T.
    trace : Trace or None
        Only with ``trace=True``.
    """

    total_aoi: int
    task_aoi: NDArray[np.int64]
    peak_aoi: NDArray[np.int64]
    attempted: int
    successful: int
    delivered: int
    trace: Trace | None = None


# --------------------------------------------------------------------------- #
# Priority events
# --------------------------------------------------------------------------- #
class _At(simpy.events.Event):
    """A timeout with an explicit same-instant priority (SimPy's are NORMAL).

    Built like :class:`simpy.events.Timeout`: triggered at creation and
    scheduled ``delay`` slots ahead with ``priority``.
    """

    def __init__(self, env: simpy.Environment, delay: int,
                 priority: simpy.events.EventPriority) -> None:
        super().__init__(env)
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
        self._advance(task, now - 1)
        if generation > self.generation[task]:
            self.generation[task] = int(generation)

    def finish(self) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
        """Sum the ages up to ``T``; return (total, peak) per task [slots]."""
        for n in range(len(self.generation)):
            self._advance(n, self.horizon)
        return (np.asarray(self._total, dtype=np.int64), np.asarray(self._peak, dtype=np.int64))


def _sampler(env: simpy.Environment, monitor: AgeMonitor, out: NDArray[np.int64]
             ) -> PyGenerator[simpy.events.Event, Any, None]:
    """Trace sampler: ``out[n, t-1] = A_n(t)`` after the model events of instant ``t``."""
    n_tasks, horizon = out.shape
    for t in range(1, horizon + 1):
        yield _At(env, 1, SAMPLE_PRIORITY)
        for n in range(n_tasks):
            out[n, t - 1] = monitor.age(n, t)


# --------------------------------------------------------------------------- #
# Sensing
# --------------------------------------------------------------------------- #
def sense(env: simpy.Environment, cycle: Cycle, index: int, rng: np.random.Generator,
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
    rng : numpy.random.Generator
        The replication's sensing stream.
    attempt_slots : int
        ``t0`` [slots].
    log : list of TraceEvent, optional
        Trace to append to.
    """
    p = cycle.attempt_probability
    success = False
    for _ in range(cycle.attempts):
        yield env.timeout(attempt_slots)
        ok = bool(rng.random() < p)
        success = success or ok
        if log is not None:
            log.append(TraceEvent(int(env.now), "attempt", cycle.task, index, ok))
    return success


# --------------------------------------------------------------------------- #
# BS links
# --------------------------------------------------------------------------- #
class MeanLink:
    """The paper's link: mean pathloss, deterministic rate; delivery as planned.

    Parameters
    ----------
    env : simpy.Environment
    """

    name = "mean"

    def __init__(self, env: simpy.Environment) -> None:
        self.env = env

    def upload(self, cycle: Cycle, index: int, log: list[TraceEvent] | None = None
               ) -> PyGenerator[simpy.events.Event, Any, None]:
        """Process that ends at the delivery instant ``g' + (d - g)``."""
        yield self.env.timeout(cycle.delivery_slot - cycle.generation_slot)


@dataclass(frozen=True)
class CycleChannel:
    """Channel along one cycle's planned transmission path, by slot offset ``j``.

    Element ``j`` belongs to the slot that starts ``j`` slots after the
    generation instant, sent from the planned position of instant
    ``g + min(j, d - g)`` (the UAV hovers at its last point after the
    planned path ends).

    Attributes
    ----------
    los_probability : ndarray, shape (d - g + 1,)
        ``Pr_L`` [-].
    snr_los_db, snr_nlos_db : ndarray, shape (d - g + 1,)
        SNR with ``PL_LoS`` / ``PL_NLoS`` and no shadowing [dB].
    bits_los, bits_nlos : ndarray, shape (d - g + 1,)
        Bits per slot without shadowing [bit], 0 where ``SNR < gamma_th``.
    """

    los_probability: NDArray[np.float64]
    snr_los_db: NDArray[np.float64]
    snr_nlos_db: NDArray[np.float64]
    bits_los: NDArray[np.float64]
    bits_nlos: NDArray[np.float64]


def _slot_bits(scenario: Scenario, snr_db: NDArray[np.float64]) -> NDArray[np.float64]:
    """Bits per slot [bit] at SNRs [dB]: ``W log2(1 + SNR) slot_s``, 0 below ``gamma_th``."""
    r = scenario.radio
    bits = np.asarray(radio.bits_per_slot(radio.rate_bps(snr_db, r.bandwidth_hz),
                                       scenario.timing.slot_s), dtype=float)
    return np.where(snr_db >= r.snr_threshold_db, bits, 0.0)


def channel_tables(plan: Plan) -> tuple[CycleChannel, ...]:
    """Per-cycle channel tables of a plan for the block-fading links.

    Computed once per plan and shared by all replications (the positions
    are the planned ones; only the block states and shadowing are random).
    """
    sc = plan.scenario
    model = sc.channel_model
    bs = sc.bs_position_m
    out = []
    for c in plan.cycles:
        pos = np.asarray(c.positions_m, dtype=float)[c.generation_slot - c.start_slot:]
        p_los = np.asarray(model.los_probability(pos, bs), dtype=float).reshape(-1)
        snr = []
        for pl in (model.pathloss_los_db(pos, bs), model.pathloss_nlos_db(pos, bs)):
            rx = radio.received_power_dbm(sc.radio.tx_power_dbm, pl)
            snr.append(np.asarray(radio.snr_db(rx, sc.radio.noise_dbm), dtype=float).reshape(-1))
        out.append(CycleChannel(p_los, snr[0], snr[1], _slot_bits(sc, snr[0]),
                                _slot_bits(sc, snr[1])))
    return tuple(out)


class BlockFadingLink:
    """LoS/NLoS block fading, optionally with log-normal shadowing per block.

    Parameters
    ----------
    env : simpy.Environment
    scenario : Scenario
        Gives ``link.block_slots``, the shadowing deviations and the radio.
    tables : tuple of CycleChannel
        From :func:`channel_tables` of the plan being executed.
    rng : numpy.random.Generator
        The replication's channel stream.
    shadowing : bool
        ``los-nlos-shadowing`` when True, ``los-nlos`` otherwise.
    """

    def __init__(self, env: simpy.Environment, scenario: Scenario,
                 tables: tuple[CycleChannel, ...], rng: np.random.Generator,
                 shadowing: bool) -> None:
        self.env = env
        self.scenario = scenario
        self.tables = tables
        self.rng = rng
        self.shadowing = shadowing
        self.name = "los-nlos-shadowing" if shadowing else "los-nlos"
        self.block_slots = scenario.link.block_slots
        # The block last drawn: (index, los, shadowing_db). A block can hold
        # the end of one upload and the start of the next; it keeps its state.
        self._block: tuple[int, bool, float] | None = None

    def _state(self, block: int, p_los: float, cycle: Cycle, index: int,
               log: list[TraceEvent] | None) -> tuple[bool, float]:
        if self._block is None or self._block[0] != block:
            los = bool(self.rng.random() < p_los)
            x = 0.0
            if self.shadowing:
                lk = self.scenario.link
                sigma = lk.shadowing_los_db if los else lk.shadowing_nlos_db
                x = float(sigma * self.rng.standard_normal())
            self._block = (block, los, x)
            if log is not None:
                log.append(TraceEvent(int(self.env.now), "block", cycle.task, index, (los, x)))
        return self._block[1], self._block[2]

    def upload(self, cycle: Cycle, index: int, log: list[TraceEvent] | None = None
               ) -> PyGenerator[simpy.events.Event, Any, None]:
        """Process that ends at the instant the upload's bits are complete.

        One SimPy event per block: within a block the state is constant, so
        the bits of its slots are summed at once and the process sleeps to
        the block's end or to the completing slot's end.
        """
        env = self.env
        tab = self.tables[index]
        last = len(tab.los_probability) - 1  # d - g: hover index
        need = cycle.bits_required * (1.0 - _BITS_SLACK)
        g_act = int(env.now)
        if need <= 0.0:
            return  # nothing to send: delivered at the generation instant
        sent = 0.0
        B = self.block_slots
        th = self.scenario.radio.snr_threshold_db
        while True:
            u = int(env.now)
            j = u - g_act
            block = u // B
            n = (block + 1) * B - u
            los, x = self._state(block, float(tab.los_probability[min(j, last)]), cycle, index,
                                 log)
            idx = np.minimum(np.arange(j, j + n), last)
            if x == 0.0:
                bits = (tab.bits_los if los else tab.bits_nlos)[idx]
            else:
                snr = (tab.snr_los_db if los else tab.snr_nlos_db)[idx] - x
                bits = _slot_bits(self.scenario, snr) if np.any(snr >= th) else np.zeros(n)
            cum = sent + np.cumsum(bits)
            k = int(np.searchsorted(cum, need, side="left"))
            if k < n:
                # The slot starting at u + k completes the data: delivery at its end.
                yield env.timeout(k + 1)
                return
            sent = float(cum[-1])
            yield env.timeout(n)


def make_link(name: str, env: simpy.Environment, plan: Plan,
              channel_rng: np.random.Generator | None,
              tables: tuple[CycleChannel, ...] | None = None) -> MeanLink | BlockFadingLink:
    """Build the BS link ``name`` (one of :data:`LINK_MODELS`) for one replication."""
    if name == "mean":
        return MeanLink(env)
    if name in ("los-nlos", "los-nlos-shadowing"):
        if channel_rng is None:
            raise SimulationError("channel_rng", None, f"link {name!r} needs a channel stream")
        return BlockFadingLink(env, plan.scenario,
                               channel_tables(plan) if tables is None else tables,
                               channel_rng, shadowing=name == "los-nlos-shadowing")
    raise SimulationError("link", name, f"unknown link model (choose from "
                                        f"{', '.join(LINK_MODELS)})")


# --------------------------------------------------------------------------- #
# The UAV
# --------------------------------------------------------------------------- #
class Uav:
    """The UAV executing a plan, cycle by cycle (see the module docstring).

    Parameters
    ----------
    env : simpy.Environment
    plan : Plan
    link : MeanLink or BlockFadingLink
    monitor : AgeMonitor
        The BS's bookkeeping, told of every delivered successful update.
    sensing_rng : numpy.random.Generator
        The replication's sensing stream.
    log : list of TraceEvent, optional
        Trace to append to.
    """

    def __init__(self, env: simpy.Environment, plan: Plan, link: MeanLink | BlockFadingLink,
                 monitor: AgeMonitor, sensing_rng: np.random.Generator,
                 log: list[TraceEvent] | None = None) -> None:
        self.env = env
        self.plan = plan
        self.link = link
        self.monitor = monitor
        self.rng = sensing_rng
        self.log = log
        #: (cycle index, success) of the upload in progress, if any.
        self.uploading: tuple[int, bool] | None = None
        self.process = env.process(self.run())

    def _note(self, kind: str, c: Cycle, i: int, value: Any = None) -> None:
        if self.log is not None:
            self.log.append(TraceEvent(int(self.env.now), kind, c.task, i, value))

    def run(self) -> PyGenerator[simpy.events.Event, Any, None]:
        """Process: execute the cycles in plan order until T."""
        env, mon = self.env, self.monitor
        T = self.plan.scenario.horizon_slots
        t0 = self.plan.scenario.sensing.attempt_slots
        cycles = self.plan.cycles
        delay = 0
        if cycles and cycles[0].start_slot > 0:
            yield env.timeout(cycles[0].start_slot)
        for i, c in enumerate(cycles):
            start = int(env.now)
            if start >= T:
                return
            delay = start - c.start_slot
            self._note("start", c, i)
            yield env.timeout(c.flight_slots)
            self._note("sense", c, i)
            success = yield env.process(sense(env, c, i, self.rng, t0, self.log))
            g = int(env.now)
            mon.attempted += 1
            mon.successful += success
            self._note("generate", c, i, success)
            self.uploading = (i, success)
            yield env.process(self.link.upload(c, i, self.log))
            self.uploading = None
            d = int(env.now)
            if success:
                mon.delivered += 1
                mon.receive(c.task, g, d)
            self._note("deliver", c, i, success)
            if i + 1 < len(cycles):
                # Wait for the rest of the planned flight (or the planned idle time).
                wait = cycles[i + 1].start_slot + delay - d
                if wait > 0:
                    yield env.timeout(wait)


# --------------------------------------------------------------------------- #
# One replication
# --------------------------------------------------------------------------- #
def simulate_replication(
    plan: Plan,
    sensing_rng: np.random.Generator,
    channel_rng: np.random.Generator | None = None,
    link: str = "mean",
    trace: bool = False,
    tables: tuple[CycleChannel, ...] | None = None,
    checked: bool = False,
) -> ReplicationResult:
    """Run one replication of a plan with SimPy.

    Parameters
    ----------
    plan : Plan
        The schedule to execute (planned or synthetic).
    sensing_rng : numpy.random.Generator
        Sensing stream of the replication.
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

    Returns
    -------
    ReplicationResult
        Totals over ``t = 1..T`` [slots] and counters.
    """
    if link not in LINK_MODELS:
        raise SimulationError("link", link, f"unknown link model (choose from "
                                            f"{', '.join(LINK_MODELS)})")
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
        env.process(_sampler(env, monitor, paths))
    bs_link = make_link(link, env, plan, channel_rng, tables)
    uav = Uav(env, plan, bs_link, monitor, sensing_rng, log)
    env.run(until=_At(env, T, HORIZON_PRIORITY))
    if log is not None and uav.uploading is not None:
        i, ok = uav.uploading
        log.append(TraceEvent(T, "lost", plan.cycles[i].task, i, ok))
    total, peak = monitor.finish()
    tr = Trace(tuple(log), paths) if log is not None and paths is not None else None
    return ReplicationResult(int(total.sum()), total, peak, monitor.attempted,
                             monitor.successful, monitor.delivered, tr)

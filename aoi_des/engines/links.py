"""The BS link of the SimPy model: when an upload's bits are complete.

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

Every link is a small object whose ``upload(cycle, index, log)`` SimPy process
ends at the delivery instant; :func:`make_link` builds the one a replication
uses. The block-fading links read their random numbers from the
replication's channel stream (:mod:`aoi_des.engines.streams`: one
Generator per replication, unlike the sensing streams, which come in blocks
of replications; only this SimPy model reads it): per block in time order,
the state uniform (LoS iff ``u < Pr_L``), then ``X = sigma *
standard_normal()`` when shadowing is used; blocks without a transmission
slot draw nothing.

References
----------
.. [1] S. Zhang, H. Zhang, L. Song, Z. Han and H. V. Poor, "Sensing and
   Communication Tradeoff Design for AoI Minimization in a Cellular Internet
   of UAVs", eqs. (5)-(9).
"""

from __future__ import annotations

from collections.abc import Generator as PyGenerator
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
import simpy
from numpy.typing import NDArray

from aoi_des.config.link import BITS_SLACK, slot_bits
from aoi_des.engines.records import TraceEvent
from aoi_des.errors import SimulationError, choice_error
from aoi_des.model import radio

if TYPE_CHECKING:
    from aoi_des.config.scenario import Scenario
    from aoi_des.planning.schedule import Cycle, Plan

__all__ = ["LINK_MODELS", "BlockFadingLink", "CycleChannel", "LazyTables", "MeanLink",
           "channel_tables", "cycle_channel", "draw_block_state", "make_link"]

LINK_MODELS = ("mean", "los-nlos", "los-nlos-shadowing")
"""Link models of the BS link (see the module docstring)."""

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


def cycle_channel(scenario: Scenario, cycle: Cycle) -> CycleChannel:
    """The :class:`CycleChannel` of one cycle's planned transmission path."""
    sc = scenario
    model = sc.channel_model
    bs = sc.bs_position_m
    pos = np.asarray(cycle.positions_m, dtype=float)[cycle.generation_slot - cycle.start_slot:]
    p_los = np.asarray(model.los_probability(pos, bs), dtype=float).reshape(-1)
    snr = []
    for pl in (model.pathloss_los_db(pos, bs), model.pathloss_nlos_db(pos, bs)):
        rx = radio.received_power_dbm(sc.radio.tx_power_dbm, pl)
        snr.append(np.asarray(radio.snr_db(rx, sc.radio.noise_dbm), dtype=float).reshape(-1))
    return CycleChannel(p_los, snr[0], snr[1], slot_bits(sc, snr[0]), slot_bits(sc, snr[1]))


def channel_tables(plan: Plan) -> tuple[CycleChannel, ...]:
    """Per-cycle channel tables of a plan for the block-fading links.

    Computed once per plan and shared by all replications (the positions
    are the planned ones; only the block states and shadowing are random).
    """
    return tuple(cycle_channel(plan.scenario, c) for c in plan.cycles)


class LazyTables:
    """Channel tables of the cycles a closed-loop policy executes, made when first asked.

    ``tables[i]`` is the :class:`CycleChannel` of ``cycles[i]`` (the engine
    sets ``cycles`` to the list of executed cycles). Tables are kept by the
    cycle's positions array, which a cycle shares with every time-shifted
    copy of it (:meth:`~aoi_des.planning.schedule.Cycle.shifted`), so a
    cycle design reused at many instants is tabulated once per replication.
    """

    def __init__(self, scenario: Scenario) -> None:
        self.scenario = scenario
        self.cycles: list[Cycle] = []
        self._by_path: dict[int, tuple[Any, CycleChannel]] = {}

    def __getitem__(self, index: int) -> CycleChannel:
        c = self.cycles[index]
        hit = self._by_path.get(id(c.positions_m))
        if hit is None or hit[0] is not c.positions_m:
            hit = (c.positions_m, cycle_channel(self.scenario, c))
            self._by_path[id(c.positions_m)] = hit
        return hit[1]


def draw_block_state(rng: np.random.Generator, p_los: float, scenario: Scenario,
                     shadowing: bool) -> tuple[bool, float]:
    """One block's link state: LoS with probability ``p_los``, and its shadowing ``X`` [dB].

    Reads the channel stream ``rng``: one uniform (LoS when below ``p_los``),
    then, with ``shadowing``, one standard normal scaled by
    ``link.shadowing_los_db`` or ``link.shadowing_nlos_db``; ``X = 0``
    without. The one draw of every block-fading link (one UAV's, or each
    UAV's on a shared subchannel), so that they read the stream alike.
    """
    los = bool(rng.random() < p_los)
    x = 0.0
    if shadowing:
        lk = scenario.link
        sigma = lk.shadowing_los_db if los else lk.shadowing_nlos_db
        x = float(sigma * rng.standard_normal())
    return los, x


class BlockFadingLink:
    """LoS/NLoS block fading, optionally with log-normal shadowing per block.

    Parameters
    ----------
    env : simpy.Environment
    scenario : Scenario
        Gives ``link.block_slots``, the shadowing deviations and the radio.
    tables : tuple of CycleChannel or LazyTables
        From :func:`channel_tables` of the plan being executed (indexed by
        cycle index), or a :class:`LazyTables` of a closed-loop policy.
    rng : numpy.random.Generator
        The replication's channel stream.
    shadowing : bool
        ``los-nlos-shadowing`` when True, ``los-nlos`` otherwise.
    """

    def __init__(self, env: simpy.Environment, scenario: Scenario,
                 tables: tuple[CycleChannel, ...] | LazyTables, rng: np.random.Generator,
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
            los, x = draw_block_state(self.rng, p_los, self.scenario, self.shadowing)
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
        need = cycle.bits_required * (1.0 - BITS_SLACK)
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
                bits = slot_bits(self.scenario, snr) if np.any(snr >= th) else np.zeros(n)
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
              tables: tuple[CycleChannel, ...] | LazyTables | None = None
              ) -> MeanLink | BlockFadingLink:
    """Build the BS link ``name`` (one of :data:`LINK_MODELS`) for one replication."""
    if name == "mean":
        return MeanLink(env)
    if name in ("los-nlos", "los-nlos-shadowing"):
        if channel_rng is None:
            raise SimulationError("channel_rng", None, f"link {name!r} needs a channel stream")
        return BlockFadingLink(env, plan.scenario,
                               channel_tables(plan) if tables is None else tables,
                               channel_rng, shadowing=name == "los-nlos-shadowing")
    raise choice_error(SimulationError, "link", name, LINK_MODELS, "link model")

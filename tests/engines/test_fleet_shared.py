"""Many UAVs, one cell, shared subchannels: uploads at once under mutual interference.

Kinds, as named in STYLE.md:

* exact timelines: two UAVs on one subchannel, one near the BS and one
  far: who transmits when, the SINR of a slot both transmit computed by
  hand from their positions, the deliveries; the whole executed timeline
  against a slot-by-slot model written here from the radio equations;
  two UAVs of equal SNR, whose mutual interference stalls both for good;
* identities: ``shared`` with ``M >= K`` is ``dedicated`` bit for bit;
  the SimPy model, whose subchannels recompute their rates as uploads
  start and end, executes exactly the timeline
  :func:`~aoi_des.planning.fleet.shared_timeline` precomputes, so both
  engines agree bit for bit (naive and importance sampling);
* invariants: interference never completes an upload earlier than
  planned; over many seeded replications the uploads start at their
  generation, on their UAV's subchannel, along the precomputed timeline;
* statistics: the simulated means cover the exact expectation of the
  executed timeline at their nominal rate over 240 seeds.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
import pytest
from builders import build_scenario, same_rows
from scipy import stats

import aoi_des
from aoi_des.config.scenario import scenario_from_dict
from aoi_des.engines.chunk import simulate_chunk
from aoi_des.engines.codec import decode_payload, encode_payload
from aoi_des.engines.fleet import fleet_members, simulate_fleet_replication
from aoi_des.engines.streams import channel_stream, sensing_stream
from aoi_des.errors import SimulationError
from aoi_des.planning.fleet import shared_timeline, upload_path
from aoi_des.planning.schedule import Cycle

PAPER_TASKS = [(150.0, 80.0), (-220.0, 140.0), (-90.0, -260.0), (310.0, -170.0), (40.0, 420.0)]
SPEED_OF_LIGHT_MPS = 299_792_458.0

_PLANS: dict[tuple[Any, ...], aoi_des.Plan] = {}


def planned(key: tuple[Any, ...], sc: aoi_des.Scenario) -> aoi_des.Plan:
    """The dp plan of ``sc``, planned once per test session."""
    if key not in _PLANS:
        _PLANS[key] = aoi_des.plan(sc, "dp")
    return _PLANS[key]


def near_far(horizon: int = 4000, p_th: float = 0.99) -> aoi_des.Scenario:
    """Two UAVs on one subchannel: Near serves a task by the BS, Far one 420 m away."""
    doc = aoi_des.load_scenario("paper").to_dict()
    doc["timing"]["horizon_slots"] = horizon
    doc["sensing"]["p_th"] = p_th
    doc["uavs"] = [{"name": "Near", "start_m": [60.0, 0.0, 100.0]},
                   {"name": "Far", "start_m": [-300.0, 0.0, 100.0]}]
    doc["tasks"] = [{"name": "N", "position_m": [90.0, 30.0], "uav": "Near"},
                    {"name": "F", "position_m": [-420.0, -60.0], "uav": "Far"}]
    doc["fleet"] = {"access": "shared", "subchannels": 1}
    return scenario_from_dict(doc)


def near_far_plan(horizon: int = 4000, p_th: float = 0.99) -> aoi_des.Plan:
    return planned(("near-far", horizon, p_th), near_far(horizon, p_th))


def fleet(k: int, m: int, access: str = "shared", horizon: int = 6000,
          **more: Any) -> aoi_des.Scenario:
    return build_scenario(PAPER_TASKS, timing__horizon_slots=horizon, fleet__size=k,
                          fleet__subchannels=m, fleet__access=access,
                          fleet__start_radius_m=150.0, **more)


def fleet_plan(k: int, m: int, access: str = "shared", horizon: int = 6000,
               **more: Any) -> aoi_des.Plan:
    return planned(("fleet", k, m, access, horizon, tuple(sorted(more.items()))),
                   fleet(k, m, access, horizon, **more))


def per_uav(p: aoi_des.Plan) -> list[list[Cycle]]:
    return [[c for c, u in zip(p.cycles, p.uavs, strict=True) if u == k]
            for k in range(p.scenario.n_uavs)]


def same_cycle(a: Cycle, b: Cycle) -> bool:
    return (a.record() == b.record()
            and all(np.array_equal(getattr(a, f), getattr(b, f))
                    for f in ("positions_m", "tx_slots", "tx_snr_db", "tx_bits")))


# --------------------------------------------------------------------------- #
# The radio equations by hand (Al-Hourani, eqs. (5)-(8))
# --------------------------------------------------------------------------- #
def received_mw(sc: aoi_des.Scenario, pos: Sequence[float]) -> float:
    """Mean received power [mW] at a UAV position: P_T - PL_a, PL_a of eq. (5)."""
    ch, bs = sc.channel, sc.bs.position_m
    r = math.hypot(pos[0] - bs[0], pos[1] - bs[1])
    dz = pos[2] - bs[2]
    phi = math.degrees(math.atan2(dz, r))
    p_los = 1.0 / (1.0 + ch.a * math.exp(-ch.b * (phi - ch.a)))
    fspl = 20.0 * math.log10(4.0 * math.pi * sc.radio.carrier_hz * math.hypot(r, dz)
                             / SPEED_OF_LIGHT_MPS)
    pl = fspl + p_los * ch.eta_los_db + (1.0 - p_los) * ch.eta_nlos_db
    return 10.0 ** ((sc.radio.tx_power_dbm - pl) / 10.0)


def slot_bits_by_hand(sc: aoi_des.Scenario, sinr: float) -> float:
    """Bits of a slot at a linear SINR: W t_slot log2(1 + SINR) at or above gamma_th."""
    if 10.0 * math.log10(sinr) < sc.radio.snr_threshold_db:
        return 0.0
    return sc.radio.bandwidth_hz * sc.timing.slot_s * math.log2(1.0 + sinr)


def slot_by_slot(sc: aoi_des.Scenario, plans: Sequence[Sequence[Cycle]], m: int
                 ) -> list[list[tuple[int, int]]]:
    """Per UAV, (generation, delivery) of its uploads delivered by T: a slot-by-slot model.

    Written from the model's statement alone: UAV k on subchannel k mod M
    uploads from its generation, the slot j after it sent from the planned
    position of instant g + min(j, d - g); its bits at the SINR against the
    other UAVs of its subchannel transmitting in that slot; the next cycle
    starts at max(delivery, planned start + delay).
    """
    T = sc.horizon_slots
    noise_mw = 10.0 ** (sc.radio.noise_dbm / 10.0)
    # Per UAV: [cycle index, delay, generation, bits sent] of the cycle in flight.
    state: dict[int, list[Any]] = {k: [0, 0, plans[k][0].generation_slot, 0.0]
                                   for k in range(len(plans)) if plans[k]}
    out: list[list[tuple[int, int]]] = [[] for _ in plans]
    for t in range(T):
        on = [k for k, s in state.items() if s[2] <= t]
        power = {}
        for k in on:
            c = plans[k][state[k][0]]
            j = min(t - state[k][2], c.delivery_slot - c.generation_slot)
            power[k] = received_mw(sc, c.positions_m[c.generation_slot - c.start_slot + j])
        for k in on:
            others = sum(power[x] for x in on if x != k and x % m == k % m)
            state[k][3] += slot_bits_by_hand(sc, power[k] / (noise_mw + others))
        for k in on:
            i, delay, g, sent = state[k]
            c = plans[k][i]
            if sent >= c.bits_required * (1 - 1e-12):
                out[k].append((g, t + 1))
                if i + 1 == len(plans[k]):
                    del state[k]
                    continue
                nxt = plans[k][i + 1]
                start = max(t + 1, c.delivery_slot + delay, nxt.start_slot + delay)
                state[k] = [i + 1, start - nxt.start_slot,
                            nxt.generation_slot + start - nxt.start_slot, 0.0]
    return out


# --------------------------------------------------------------------------- #
# Exact timelines
# --------------------------------------------------------------------------- #
def test_near_and_far_uav_exact_timeline() -> None:
    p = near_far_plan()
    sc = p.scenario
    assert p.dedicated is not None
    near_plan, far_plan = per_uav(p.dedicated)
    near, far = per_uav(p)
    # As planned, Far generates while Near's first upload is under way.
    g_near, g_far = near_plan[0].generation_slot, far_plan[0].generation_slot
    assert g_near < g_far < near_plan[0].delivery_slot
    # Near's first upload: alone until Far starts, then slowed by Far's interference.
    assert near[0].transmission_start_slot == g_near
    assert near[0].delivery_slot > near_plan[0].delivery_slot
    # The first slot both transmit, by hand: each at its planned position of that slot.
    s = g_far
    pos_near = near_plan[0].positions_m[g_near - near_plan[0].start_slot + (s - g_near)]
    pos_far = far_plan[0].positions_m[g_far - far_plan[0].start_slot]
    noise = 10.0 ** (sc.radio.noise_dbm / 10.0)
    s_near, s_far = received_mw(sc, pos_near), received_mw(sc, pos_far)
    sinr_near, sinr_far = s_near / (noise + s_far), s_far / (noise + s_near)
    th = sc.radio.snr_threshold_db
    assert 10 * math.log10(sinr_near) >= th > 10 * math.log10(sinr_far)
    at = int(np.flatnonzero(near[0].tx_slots == s)[0])
    assert near[0].tx_snr_db[at] == pytest.approx(10 * math.log10(sinr_near), abs=1e-9)
    assert near[0].tx_bits[at] == pytest.approx(slot_bits_by_hand(sc, sinr_near), rel=1e-9)
    # Near captures the subchannel: Far sends nothing until Near's delivery.
    assert far[0].transmission_start_slot == near[0].delivery_slot
    assert not np.any(far[0].tx_slots < near[0].delivery_slot)
    # Near's next cycle starts at its delivery, its upload shares with Far's.
    assert near[1].start_slot == near[0].delivery_slot
    assert near[1].transmission_start_slot > near[1].generation_slot  # Far captures first
    # The deliveries, from the slot-by-slot model of this file: Near delivers
    # three updates by T; Far's one upload is still in progress at T (lost).
    ref = slot_by_slot(sc, [near_plan, far_plan], 1)
    assert ref[0] == [(c.generation_slot, c.delivery_slot) for c in near]
    assert ref[1] == []
    T = sc.horizon_slots
    assert len(near) == 3 and near[-1].delivery_slot <= T < far[0].delivery_slot
    # No upload waits under shared access: the longer phases are transmission.
    assert not p.upload_waits().any()
    split = p.time_split()
    assert split["wait_slots"] == 0
    assert sum(split.values()) == 2 * T


def trio_plan() -> aoi_des.Plan:
    """Three UAVs on one subchannel: Near captures it, Mid and Far stall each other."""
    doc = near_far(6000, 0.8).to_dict()
    doc["uavs"].insert(1, {"name": "Mid", "start_m": [0.0, 200.0, 100.0]})
    doc["tasks"].insert(1, {"name": "M", "position_m": [-50.0, 260.0], "uav": "Mid"})
    return planned(("trio",), scenario_from_dict(doc))


@pytest.mark.parametrize("case", ["near-far", "k3m2", "trio"])
def test_shared_timeline_is_the_slot_by_slot_sinr_model(case: str) -> None:
    p = {"near-far": lambda: near_far_plan(8000, 0.8),
         "k3m2": lambda: fleet_plan(3, 2, horizon=12000, sensing__p_th=0.8),
         "trio": trio_plan}[case]()
    assert p.dedicated is not None
    m = p.scenario.fleet.subchannels
    ref = slot_by_slot(p.scenario, per_uav(p.dedicated), m)
    T = p.scenario.horizon_slots
    got = [[(c.generation_slot, c.delivery_slot) for c in mine if c.delivery_slot <= T]
           for mine in per_uav(p)]
    assert got == ref
    assert sum(len(x) for x in ref) >= 3


def test_equal_uavs_stall_each_other_for_good() -> None:
    """Mirrored about the BS, their SINRs stay near 0 dB < gamma_th: nobody completes."""
    doc = aoi_des.load_scenario("paper").to_dict()
    doc["timing"]["horizon_slots"] = 4000
    doc["uavs"] = [{"name": "U1", "start_m": [100.0, 0.0, 100.0]},
                   {"name": "U2", "start_m": [-100.0, 0.0, 100.0]}]
    doc["tasks"] = [{"name": "E", "position_m": [200.0, 0.0], "uav": "U1"},
                    {"name": "W", "position_m": [-200.0, 0.0], "uav": "U2"}]
    doc["fleet"] = {"access": "shared", "subchannels": 1}
    p = planned(("mirror",), scenario_from_dict(doc))
    T = p.scenario.horizon_slots
    assert p.dedicated is not None
    a, b = per_uav(p)
    # One cycle each, generated at once; never delivered, with no bit sent.
    assert len(a) == len(b) == 1 and a[0].generation_slot == b[0].generation_slot
    for c in (a[0], b[0]):
        assert c.delivery_slot == T + 1 and c.bits_sent == 0.0 and len(c.tx_slots) == 0
        assert c.positions_m.shape == (c.delivery_slot - c.start_slot + 1, 3)
    # The total AoI is that of no update at all, in expectation and in every replication.
    no_update = p.scenario.n_tasks * T * (T + 1) // 2
    assert aoi_des.expected_total_aoi(p) == no_update
    res = simulate_fleet_replication(p, sensing_stream(0, 0), trace=True)
    assert res.total_aoi == no_update and res.delivered == 0
    assert res.trace is not None
    assert [(e.slot, e.kind) for e in res.trace.events if e.kind in ("transmit", "lost")] == \
        [(a[0].generation_slot, "transmit"), (b[0].generation_slot, "transmit"),
         (T, "lost"), (T, "lost")]


# --------------------------------------------------------------------------- #
# Identities
# --------------------------------------------------------------------------- #
@pytest.mark.parametrize("k", [2, 3])
def test_shared_with_a_subchannel_per_uav_is_dedicated(k: int) -> None:
    a = fleet_plan(k, k, access="dedicated")
    b = fleet_plan(k, k, access="shared")
    assert a.dedicated is None and b.dedicated is None
    assert all(same_cycle(x, y) for x, y in zip(a.cycles, b.cycles, strict=True))
    assert aoi_des.expected_total_aoi(a) == aoi_des.expected_total_aoi(b)
    # The timeline itself, with no shortcut: every upload alone, as planned.
    plans = per_uav(a)
    flown = shared_timeline(b.scenario, plans, k)
    assert all(same_cycle(x, y) for mine, ours in zip(plans, flown, strict=True)
               for x, y in zip(mine, ours, strict=True))
    assert [len(x) for x in flown] == [len(x) for x in plans]
    for engine in ("vectorized", "des"):
        assert same_rows(simulate_chunk(a, 9, 0, 64, engine=engine),
                         simulate_chunk(b, 9, 0, 64, engine=engine))


@pytest.mark.parametrize(("k", "m"), [(2, 1), (4, 2), (3, 2)])
def test_both_engines_run_the_shared_fleet_bit_for_bit(k: int, m: int) -> None:
    p = fleet_plan(k, m, sensing__p_th=0.8) if k > 2 else near_far_plan(8000, 0.8)
    assert p.dedicated is not None  # the uploads do share
    a = simulate_chunk(p, 3, 0, 96, engine="vectorized")
    b = simulate_chunk(p, 3, 0, 96, engine="des")
    assert same_rows(a, b)
    ta = simulate_chunk(p, 3, 0, 96, engine="vectorized", tilt=1.5)
    tb = simulate_chunk(p, 3, 0, 96, engine="des", tilt=1.5)
    assert same_rows(ta, tb) and np.array_equal(ta.log_weight, tb.log_weight)


def test_the_simpy_model_transmits_what_the_timeline_precomputes() -> None:
    p = near_far_plan(8000, 0.8)
    T = p.scenario.horizon_slots
    res = simulate_fleet_replication(p, sensing_stream(2, 5), trace=True)
    assert res.trace is not None
    ev = res.trace.events
    got = sorted((e.value[0], e.slot) for e in ev if e.kind == "transmit")
    want = sorted((u, c.generation_slot) for c, u in zip(p.cycles, p.uavs, strict=True)
                  if c.generation_slot <= T)
    assert got == want
    # Deliveries (and the losses at T) at the instants the timeline gives;
    # the trace numbers the cycles as the plans as planned do.
    ends = {e.cycle: e.slot for e in ev if e.kind in ("deliver", "lost")}
    assert p.dedicated is not None
    index = [i for k in range(2) for i, u in enumerate(p.dedicated.uavs) if u == k]
    flown = [c for mine in per_uav(p) for c in mine]
    want_ends = {index[j]: min(c.delivery_slot, T) for j, c in
                 enumerate(flown) if c.generation_slot <= T}
    assert ends == want_ends
    assert sorted(want_ends.values()) != sorted(c.delivery_slot for c in p.dedicated.cycles)


def test_a_shared_plan_round_trips_through_the_store_codec() -> None:
    p = near_far_plan()
    back, _ = decode_payload(encode_payload(p), p.scenario)
    assert isinstance(back, aoi_des.Plan) and back.dedicated is not None
    assert all(same_cycle(x, y) for x, y in zip(back.cycles, p.cycles, strict=True))
    assert same_rows(simulate_chunk(back, 2, 0, 32, engine="des"),
                     simulate_chunk(p, 2, 0, 32, engine="des"))


# --------------------------------------------------------------------------- #
# Invariants
# --------------------------------------------------------------------------- #
@pytest.mark.parametrize("case", ["near-far", "k4m2", "k3m2", "k3m1"])
def test_interference_never_completes_an_upload_earlier_than_planned(case: str) -> None:
    p = {"near-far": lambda: near_far_plan(8000, 0.8),
         "k4m2": lambda: fleet_plan(4, 2, sensing__p_th=0.8),
         "k3m2": lambda: fleet_plan(3, 2, sensing__p_th=0.8),
         "k3m1": lambda: fleet_plan(3, 1)}[case]()
    assert p.dedicated is not None
    sc = p.scenario
    moved = 0
    for flown, plan in zip(per_uav(p), per_uav(p.dedicated), strict=True):
        delay = 0
        for c, q in zip(flown, plan, strict=False):
            # Delays only grow; each upload takes at least its planned slots.
            assert c.start_slot - q.start_slot >= delay
            delay = c.start_slot - q.start_slot
            assert c.generation_slot == q.generation_slot + delay  # no wait before uploading
            assert c.transmission_slots >= q.transmission_slots
            moved += c.transmission_slots > q.transmission_slots
            # Slot by slot, never more bits than alone on the planned path.
            path = upload_path(sc, q)
            j = c.tx_slots - c.generation_slot
            alone = path.alone_bits[np.minimum(j, path.last)]
            assert np.all(c.tx_bits <= alone)
            if c.delivery_slot <= sc.horizon_slots:
                assert c.bits_sent >= c.bits_required * (1 - 1e-12)
            assert c.positions_m.shape == (c.delivery_slot - c.start_slot + 1, 3)
    assert moved >= 1


@pytest.mark.parametrize(("k", "m"), [(4, 2), (3, 1)])
def test_uploads_start_at_their_generation_on_their_subchannel_in_every_replication(
        k: int, m: int) -> None:
    p = fleet_plan(k, m, sensing__p_th=0.8)
    T = p.scenario.horizon_slots
    members = fleet_members(p)
    timeline = None
    for r in range(8):
        res = simulate_fleet_replication(p, sensing_stream(7, r), trace=True, members=members)
        assert res.trace is not None
        ev = res.trace.events
        gen = {(e.cycle, e.slot) for e in ev if e.kind == "generate"}
        sent = [(e.cycle, e.slot, e.value) for e in ev if e.kind == "transmit"]
        assert {(i, s) for i, s, _ in sent} == gen  # no UAV waits to transmit
        assert all(ch == u % m for _, _, (u, ch) in sent)
        # The sensing outcomes move no upload: the same timeline in every replication.
        ends = [(e.cycle, e.slot) for e in ev if e.kind in ("deliver", "lost")]
        assert len(ends) == len(sent) and all(s <= T for _, s in ends)
        timeline = timeline or (sent, ends)
        assert (sent, ends) == timeline
        assert 0 <= res.delivered <= res.successful <= res.attempted


def test_stochastic_links_on_a_shared_subchannel_need_a_channel_stream() -> None:
    p = near_far_plan()
    with pytest.raises(SimulationError, match=r"channel_rng.*'los-nlos' needs a channel"):
        simulate_fleet_replication(p, sensing_stream(0, 0), link="los-nlos")
    # The faded model itself: tests/engines/test_fleet_shared_fading.py.
    res = simulate_fleet_replication(p, sensing_stream(0, 0), channel_stream(0, 0),
                                     link="los-nlos", members=fleet_members(p, "los-nlos"))
    assert res.attempted >= 1
    # With a subchannel per UAV nothing is shared: every link model runs.
    q = fleet_plan(2, 2)
    link = "los-nlos-shadowing"
    res = simulate_fleet_replication(q, sensing_stream(0, 0), channel_stream(0, 0), link=link,
                                     members=fleet_members(q, link))
    assert res.attempted >= 1


# --------------------------------------------------------------------------- #
# Statistics: coverage of the executed timeline's exact expectation
# --------------------------------------------------------------------------- #
def test_simulated_means_cover_the_exact_expectation_of_the_shared_timeline() -> None:
    """240 seeds x 200 replications: the 95% t-interval covers 93-97% of the time.

    The coverage count of a 95% interval over 240 seeds has a binomial
    standard deviation of 3.4 (1.4%): 93-97% is +-1.5 SD. At ``p_th = 0.8``
    the totals' skewness is ~3 (12 updates delivered by T), small enough
    for the t-interval at 200 replications.
    """
    p = near_far_plan(8000, 0.8)
    assert p.dedicated is not None
    exact = aoi_des.expected_total_aoi(p)
    ded = aoi_des.expected_total_aoi(p.dedicated)
    assert exact > ded  # sharing only delays deliveries
    R, seeds = 200, 240
    t = stats.t.ppf(0.975, R - 1)
    covered = covered_dedicated = 0
    for s in range(seeds):
        x = simulate_chunk(p, 1000 + s, 0, R, engine="vectorized").total_aoi.astype(float)
        h = t * x.std(ddof=1) / math.sqrt(R)
        covered += abs(x.mean() - exact) <= h
        covered_dedicated += abs(x.mean() - ded) <= h
    assert 0.93 * seeds <= covered <= 0.97 * seeds
    # The paper's dedicated-subchannel expectation is not what the fleet does.
    assert covered_dedicated < 0.5 * seeds

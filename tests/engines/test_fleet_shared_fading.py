"""Block-fading links on shared subchannels: each UAV's faded SNR against the others'.

Kinds, as named in STYLE.md:

* exact timelines: two UAVs on one subchannel whose LoS and NLoS
  pathlosses are equal, so every block state gives the mean SNR: the
  faded engine delivers at the slots of the slot-by-slot SINR model of
  ``test_fleet_shared`` (written from the radio equations), as the mean
  link's engine does, open-loop plans and closed-loop policies alike;
* identities: two UAVs on one subchannel whose uploads are far apart are
  the queue engine under the same fading, bit for bit (totals, ages,
  counts, the block states drawn, the AoI paths); the vectorized engine
  keeps refusing a stochastic link;
* invariants: never more transmitters on a subchannel than its UAVs, one
  upload per UAV at a time; every upload draws its UAV's block state at
  its start (unless its UAV drew one in that block) and at every block
  boundary while it transmits;
* end to end: ``aoi-des simulate --link los-nlos`` under shared access.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from builders import mirror_pair
from test_fleet_shared import near_far, per_uav, slot_by_slot

import aoi_des
from aoi_des.config.scenario import scenario_from_dict
from aoi_des.engines.chunk import simulate_chunk
from aoi_des.engines.fleet import fleet_members, simulate_fleet_replication
from aoi_des.engines.records import ReplicationResult
from aoi_des.engines.streams import channel_stream, sensing_stream
from aoi_des.errors import AoiDesError

FADING = ("los-nlos", "los-nlos-shadowing")

_PLANS: dict[str, aoi_des.Plan] = {}


def equal_pathloss_plan() -> aoi_des.Plan:
    """Near and Far on one subchannel, ``eta_NLoS = eta_LoS``, no shadowing: no fading."""
    if "equal" not in _PLANS:
        doc = near_far(8000, 0.8).to_dict()
        doc["channel"]["eta_nlos_db"] = doc["channel"]["eta_los_db"]
        doc["link"]["shadowing_los_db"] = doc["link"]["shadowing_nlos_db"] = 0.0
        _PLANS["equal"] = aoi_des.plan(scenario_from_dict(doc), "dp")
    return _PLANS["equal"]


def apart_plans() -> tuple[aoi_des.Plan, aoi_des.Plan]:
    """One cycle per UAV on one subchannel, the second generated 400 slots after the first's
    planned delivery: under queue access and under shared access."""
    if "apart" not in _PLANS:
        sc = mirror_pair(planning="aware")
        p = aoi_des.plan(sc, "dp")
        first = p.cycles[p.uavs.index(0)]
        second = p.cycles[p.uavs.index(1)].shifted(400)
        assert second.generation_slot > first.delivery_slot + 300
        _PLANS["apart"] = dataclasses.replace(
            p, cycles=(first, second), uavs=(0, 1), draw_starts=(0, first.attempts),
            n_draws=first.attempts + second.attempts, assumed_delivery_slots=(), dedicated=None)
    q = _PLANS["apart"]
    shared = dataclasses.replace(q.scenario,
                                 fleet=dataclasses.replace(q.scenario.fleet, access="shared"))
    return q, dataclasses.replace(q, scenario=shared)


def uploads(res: ReplicationResult, task_uavs: tuple[int, ...]
            ) -> dict[tuple[int, int], tuple[int, int, str]]:
    """(UAV, traced cycle) -> (start, end, how it ended) of every upload of a replication."""
    assert res.trace is not None
    out: dict[tuple[int, int], tuple[int, int, str]] = {}
    start = {(e.value[0], e.cycle): e.slot for e in res.trace.events if e.kind == "transmit"}
    for e in res.trace.events:
        if e.kind in ("deliver", "lost"):
            key = (task_uavs[e.task], e.cycle)
            out[key] = (start[key], e.slot, e.kind)
    return out


# --------------------------------------------------------------------------- #
# Exact timeline
# --------------------------------------------------------------------------- #
@pytest.mark.parametrize("link", FADING)
def test_faded_sinr_with_equal_pathlosses_is_the_slot_by_slot_model(link: str) -> None:
    """Every block state gives the mean SNR: the deliveries of the radio equations by hand."""
    p = equal_pathloss_plan()
    sc = p.scenario
    assert p.dedicated is not None  # the uploads do share
    ref = slot_by_slot(sc, per_uav(p.dedicated), 1)
    assert sum(len(x) for x in ref) >= 10
    members = fleet_members(p, link)
    mean = simulate_fleet_replication(p, sensing_stream(0, 0), trace=True)
    for r in range(2):
        res = simulate_fleet_replication(p, sensing_stream(0, r), channel_stream(0, r),
                                         link=link, members=members, trace=True)
        ups = uploads(res, sc.task_uavs)
        got = [sorted((s, e) for (u, _), (s, e, how) in ups.items()
                      if u == k and how == "deliver") for k in range(2)]
        assert got == ref
        # Both UAVs transmit at once for some slots: the SINR, not the SNR, decides.
        a = [(s, e) for (u, _), (s, e, _) in ups.items() if u == 0]
        b = [(s, e) for (u, _), (s, e, _) in ups.items() if u == 1]
        assert any(s0 < e1 and s1 < e0 for s0, e0 in a for s1, e1 in b)
        if r == 0:
            assert res.total_aoi == mean.total_aoi and res.delivered == mean.delivered


# --------------------------------------------------------------------------- #
# Identities
# --------------------------------------------------------------------------- #
@pytest.mark.parametrize("link", FADING)
def test_uploads_far_apart_are_the_queue_engine_bit_for_bit(link: str) -> None:
    q, s = apart_plans()
    mq, ms = fleet_members(q, link), fleet_members(s, link)
    for r in range(24):
        a = simulate_fleet_replication(q, sensing_stream(4, r), channel_stream(4, r),
                                       link=link, members=mq, trace=True)
        b = simulate_fleet_replication(s, sensing_stream(4, r), channel_stream(4, r),
                                       link=link, members=ms, trace=True)
        assert a.trace is not None and b.trace is not None
        # Nothing waited under queue access, nothing overlapped under shared access.
        waits = {(e.value, e.cycle): e.slot for e in a.trace.events if e.kind == "wait"}
        assert all(e.slot == waits[(e.value[0], e.cycle)]
                   for e in a.trace.events if e.kind == "grant")
        assert (a.total_aoi, a.attempted, a.successful, a.delivered, a.log_weight) == \
            (b.total_aoi, b.attempted, b.successful, b.delivered, b.log_weight)
        assert np.array_equal(a.task_aoi, b.task_aoi) and np.array_equal(a.peak_aoi, b.peak_aoi)
        assert np.array_equal(a.trace.aoi, b.trace.aoi)
        blocks = [[(e.slot, e.task, e.value) for e in t.events if e.kind == "block"]
                  for t in (a.trace, b.trace)]
        assert blocks[0] == blocks[1] and len(blocks[0]) >= 2


def test_the_vectorized_engine_still_refuses_a_stochastic_link() -> None:
    p = equal_pathloss_plan()
    with pytest.raises(AoiDesError, match="link"):
        simulate_chunk(p, 0, 0, 4, engine="vectorized", link="los-nlos")
    res = simulate_chunk(p, 0, 0, 4, engine="des", link="los-nlos")
    assert len(res.total_aoi) == 4


# --------------------------------------------------------------------------- #
# Invariants
# --------------------------------------------------------------------------- #
@pytest.mark.parametrize("link", FADING)
def test_subchannels_never_hold_more_than_their_uavs_and_blocks_are_drawn_per_uav(
        link: str) -> None:
    from test_fleet_shared import fleet_plan, trio_plan

    for p in (trio_plan(), fleet_plan(3, 2, horizon=12000, sensing__p_th=0.8)):
        sc = p.scenario
        T, M, K, B = sc.horizon_slots, sc.fleet.subchannels, sc.n_uavs, sc.link.block_slots
        members = fleet_members(p, link)
        for r in range(3):
            res = simulate_fleet_replication(p, sensing_stream(1, r), channel_stream(1, r),
                                             link=link, members=members, trace=True)
            assert res.trace is not None
            ev = res.trace.events
            ups = uploads(res, sc.task_uavs)
            assert len(ups) == sum(e.kind == "transmit" for e in ev)
            assert all(ch == u % M for e in ev if e.kind == "transmit"
                       for u, ch in [e.value])
            for t in range(0, T, 7):
                on = [u for (u, _), (s, e, _) in ups.items() if s <= t < e]
                assert len(on) == len(set(on))  # one upload per UAV at a time
                for ch in range(M):
                    assert sum(u % M == ch for u in on) <= len(range(ch, K, M))
            # Block states: each upload's own, at its start and at every block boundary
            # while it transmits, unless its UAV drew the block's state before.
            drawn: dict[tuple[int, int], list[int]] = {}
            for e in ev:
                if e.kind == "block":
                    drawn.setdefault((sc.task_uavs[e.task], e.cycle), []).append(e.slot)
            seen: set[tuple[int, int]] = set()  # (UAV, block) drawn
            for (u, i), (s, e, how) in sorted(ups.items(), key=lambda kv: kv[1][0]):
                end = e if how == "deliver" else T + 1
                want = [t for t in range(s, end) if t == s or t % B == 0]
                want = [t for t in want if t < T or (t == T and how == "lost")]
                want = [t for t in want if (u, t // B) not in seen]
                assert drawn.get((u, i), []) == want
                seen.update((u, t // B) for t in want)
            assert sum(len(x) for x in drawn.values()) == sum(e.kind == "block" for e in ev)


# --------------------------------------------------------------------------- #
# End to end
# --------------------------------------------------------------------------- #
def test_the_cli_simulates_a_shared_fleet_under_a_fading_link(
        capsys: pytest.CaptureFixture[str]) -> None:
    from aoi_des.cli.main import main

    base = ["simulate", "paper", "--set", "fleet.size=2", "--set",
            "fleet.subchannels=1", "--set", "fleet.access=shared", "--set",
            "fleet.start_radius_m=150", "--set", "timing.horizon_slots=3000",
            "--replications", "12", "--jobs", "1", "--policy", "dp"]
    assert main([*base, "--link", "los-nlos"]) == 0
    out = capsys.readouterr().out
    assert "link los-nlos" in out and "los-nlos vs the mean link" in out
    assert main([*base, "--link", "los-nlos-shadowing", "--engine", "vectorized"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err


@pytest.mark.parametrize("policy", ["max-age", "max-gain"])
def test_a_closed_loop_fleet_under_equal_pathlosses_fades_as_the_mean_link(policy: str) -> None:
    """Closed-loop UAVs on one shared subchannel: no fading, so the mean link's replications."""
    from aoi_des.engines.kinds import designs_for
    from aoi_des.planning.closed_loop import make_fleet_policy
    from aoi_des.planning.schedule import Plan

    sc = equal_pathloss_plan().scenario
    pol = make_fleet_policy(policy, sc, designs_for)
    shell = Plan(scenario=sc, policy=policy, cycles=())
    for r in range(3):
        mean = simulate_fleet_replication(shell, sensing_stream(2, r), policy=pol, trace=True)
        res = simulate_fleet_replication(shell, sensing_stream(2, r), channel_stream(2, r),
                                         link="los-nlos", policy=pol, trace=True)
        assert mean.trace is not None and res.trace is not None
        ends = [[(e.slot, e.task, e.kind) for e in t.events if e.kind in ("deliver", "lost")]
                for t in (mean.trace, res.trace)]
        assert ends[0] == ends[1] and len(ends[0]) >= 4
        assert (res.total_aoi, res.delivered) == (mean.total_aoi, mean.delivered)
        assert any(e.kind == "block" for e in res.trace.events)

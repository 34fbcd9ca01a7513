"""Many UAVs, one cell: the fleet's plans, its SimPy model and its expectations.

Kinds, as named in STYLE.md:

* identities: one UAV is the paper's system bit for bit (plans,
  expectations, simulated totals); ``queue`` with ``M >= K`` is
  ``dedicated`` bit for bit; the SimPy model, which grants the
  subchannels as the replication runs, executes exactly the timeline
  :func:`~aoi_des.planning.fleet.queue_timeline` precomputes, so both
  engines agree bit for bit (naive and importance sampling);
* exact timelines: two UAVs, one subchannel: who waits, for how long, who
  transmits when;
* invariants: over many seeded replications, on stochastic links too, never
  more than ``M`` uploads at once, a subchannel never idle while an upload
  waits, grants in the rule's order;
* statistics: the simulated means cover the exact expectation of the
  executed timeline at their nominal rate over 240 seeds.
"""

from __future__ import annotations

import gc
import math
from typing import Any

import numpy as np
import pytest
from builders import build_scenario, mirror_pair, same_rows
from scipy import stats

import aoi_des
from aoi_des.config.scenario import scenario_from_dict
from aoi_des.engines.chunk import simulate_chunk
from aoi_des.engines.codec import decode_payload, encode_payload
from aoi_des.engines.fleet import fleet_members, simulate_fleet_replication
from aoi_des.engines.records import TraceEvent
from aoi_des.engines.streams import channel_stream, sensing_stream
from aoi_des.errors import ScenarioError, SimulationError
from aoi_des.planning.fleet import queue_timeline

T_SHORT = 6000  # 60 s: a few cycles per UAV, plans in well under a second

# Five tasks around the BS (the paper's layout), two to four UAVs on a circle.
PAPER_TASKS = [(150.0, 80.0), (-220.0, 140.0), (-90.0, -260.0), (310.0, -170.0), (40.0, 420.0)]


def fleet(k: int, m: int, access: str = "queue", rule: str = "fcfs", horizon: int = T_SHORT,
          radius: float = 150.0, **more: Any) -> aoi_des.Scenario:
    return build_scenario(PAPER_TASKS, timing__horizon_slots=horizon, fleet__size=k,
                          fleet__subchannels=m, fleet__access=access, fleet__bs_rule=rule,
                          fleet__start_radius_m=radius, **more)


def uplink_log(trace: Any) -> list[TraceEvent]:
    return [e for e in trace.events if e.kind in ("wait", "grant", "free")]


def intervals(trace: Any) -> list[tuple[int, int, int, int, int]]:
    """(uav, subchannel, asked, granted, freed or None) per upload, from a trace."""
    asked: dict[int, int] = {}
    out: dict[int, list[Any]] = {}
    for e in uplink_log(trace):
        if e.kind == "wait":
            asked[e.cycle] = e.slot
        elif e.kind == "grant":
            out[e.cycle] = [e.value[0], e.value[1], asked[e.cycle], e.slot, None]
        else:
            out[e.cycle][4] = e.slot
    return [tuple(v) for v in out.values()]  # type: ignore[misc]


def check_uplink(trace: Any, m: int, horizon: int) -> None:
    """Never more than M at once, one upload per subchannel, no idle subchannel while one waits."""
    iv = intervals(trace)
    for t in range(horizon + 1):
        live = [x for x in iv if x[3] <= t < (x[4] if x[4] is not None else horizon + 1)]
        assert len(live) <= m
        assert len({x[1] for x in live}) == len(live)
        waiting = [x for x in iv if x[2] <= t < x[3]]
        if waiting:
            assert len(live) == m, (t, waiting, live)
    # Uploads asked for and never granted by T wait with every subchannel busy, too.


# --------------------------------------------------------------------------- #
# The scenario
# --------------------------------------------------------------------------- #
def test_fleet_size_places_the_uavs_on_a_circle_and_assigns_every_task() -> None:
    sc = fleet(4, 2)
    assert sc.n_uavs == 4
    starts = np.array([u.start_m for u in sc.uav_specs])
    assert np.allclose(np.hypot(starts[:, 0], starts[:, 1]), 150.0, atol=1e-3)
    assert np.allclose(starts[:, 2], sc.uav.start_m[2])
    assert len(sc.task_uavs) == sc.n_tasks and set(sc.task_uavs) <= set(range(4))
    # nearest: each task goes to the UAV whose start is nearest.
    for t, k in zip(sc.tasks, sc.task_uavs, strict=True):
        d = np.hypot(*(starts[:, :2] - np.asarray(t.position_m)).T)
        assert k == int(np.argmin(d))


def test_balanced_assignment_gives_no_uav_more_than_its_share() -> None:
    sc = fleet(2, 1, fleet__assignment="balanced", radius=300.0)
    loads = np.bincount(sc.task_uavs, minlength=2)
    assert loads.max() <= math.ceil(sc.n_tasks / 2)


def test_uav_tables_and_task_pins() -> None:
    doc = aoi_des.load_scenario("paper").to_dict()
    doc["uavs"] = [{"name": "North", "start_m": [0.0, 300.0, 100.0]},
                   {"name": "South", "start_m": [0.0, -300.0, 100.0], "max_speed_mps": 15.0}]
    doc["tasks"][0]["uav"] = "South"
    sc = scenario_from_dict(doc)
    assert [u.name for u in sc.uav_specs] == ["North", "South"]
    assert sc.task_uavs[0] == 1
    assert sc.uav_specs[1].kinematics(sc.uav).max_speed_mps == 15.0
    doc["tasks"][1]["uav"] = "East"
    with pytest.raises(ScenarioError, match=r"tasks\[1\]\.uav = 'East'"):
        scenario_from_dict(doc)
    doc["tasks"][1].pop("uav")
    doc["fleet"] = {"size": 3}
    with pytest.raises(ScenarioError, match=r"fleet\.size = 3"):
        scenario_from_dict(doc)


@pytest.mark.parametrize("bad", [{"fleet.access": "csma"}, {"fleet.subchannels": 0},
                                 {"fleet.bs_rule": "random"}, {"fleet.size": 0}])
def test_bad_fleet_values_name_their_key(bad: dict[str, Any]) -> None:
    (key, _value), = bad.items()
    with pytest.raises(ScenarioError, match=rf"{key} = "):
        aoi_des.load_scenario("paper", overrides=bad)


# --------------------------------------------------------------------------- #
# Identities
# --------------------------------------------------------------------------- #
def test_one_uav_is_the_paper_system_bit_for_bit() -> None:
    base = build_scenario(PAPER_TASKS, timing__horizon_slots=T_SHORT)
    doc = base.to_dict()
    doc["uavs"] = [{"name": "Solo", "start_m": list(base.uav.start_m)}]
    doc["fleet"] = {"access": "queue", "subchannels": 1}
    solo = scenario_from_dict(doc)
    for sc in (solo, base.with_overrides({"fleet.size": 1, "fleet.access": "queue"})):
        assert sc.n_uavs == 1
        a, b = aoi_des.plan(base, "dp"), aoi_des.plan(sc, "dp")
        assert not b.uavs and len(a.cycles) == len(b.cycles)
        for x, y in zip(a.cycles, b.cycles, strict=True):
            assert x.record() == y.record() and np.array_equal(x.positions_m, y.positions_m)
        assert aoi_des.expected_total_aoi(a) == aoi_des.expected_total_aoi(b)
        for engine in ("vectorized", "des"):
            assert same_rows(simulate_chunk(a, 5, 0, 64, engine=engine),
                             simulate_chunk(b, 5, 0, 64, engine=engine))


@pytest.mark.parametrize("k", [2, 3])
def test_queue_with_a_subchannel_per_uav_is_dedicated(k: int) -> None:
    a = aoi_des.plan(fleet(k, k, access="dedicated"), "dp")
    b = aoi_des.plan(fleet(k, k + 1, access="queue"), "dp")
    assert a.dedicated is None and b.dedicated is None
    assert [c.record() for c in a.cycles] == [c.record() for c in b.cycles]
    assert a.uavs == b.uavs and a.draw_starts == b.draw_starts
    assert aoi_des.expected_total_aoi(a) == aoi_des.expected_total_aoi(b)
    for engine in ("vectorized", "des"):
        assert same_rows(simulate_chunk(a, 9, 0, 64, engine=engine),
                         simulate_chunk(b, 9, 0, 64, engine=engine))


def test_dedicated_fleet_is_k_copies_of_the_paper_system() -> None:
    sc = fleet(3, 3, access="dedicated")
    p = aoi_des.plan(sc, "dp")
    total = 0.0
    for k in range(3):
        from aoi_des.planning.fleet import uav_scenario

        sub = uav_scenario(sc, k)
        assert sub is not None
        mine = aoi_des.plan(sub, "dp")
        ours = [c for c, u in zip(p.cycles, p.uavs, strict=True) if u == k]
        assert [(c.start_slot, c.delivery_slot, c.attempts) for c in mine.cycles] == \
            [(c.start_slot, c.delivery_slot, c.attempts) for c in ours]
        total += aoi_des.expected_total_aoi(mine)
    assert math.isclose(aoi_des.expected_total_aoi(p), total, rel_tol=1e-12)


@pytest.mark.parametrize(("k", "m", "rule"), [(2, 1, "fcfs"), (3, 1, "age"), (3, 2, "fcfs"),
                                               (4, 2, "age"), (4, 1, "fcfs")])
def test_both_engines_run_the_contended_fleet_bit_for_bit(k: int, m: int, rule: str) -> None:
    p = aoi_des.plan(fleet(k, m, rule=rule), "dp")
    assert p.dedicated is not None  # the uploads do wait
    a = simulate_chunk(p, 3, 0, 96, engine="vectorized")
    b = simulate_chunk(p, 3, 0, 96, engine="des")
    assert same_rows(a, b)
    ta = simulate_chunk(p, 3, 0, 96, engine="vectorized", tilt=1.5)
    tb = simulate_chunk(p, 3, 0, 96, engine="des", tilt=1.5)
    assert same_rows(ta, tb) and np.array_equal(ta.log_weight, tb.log_weight)


def test_the_simpy_model_grants_what_the_timeline_precomputes() -> None:
    p = aoi_des.plan(fleet(3, 1, rule="age"), "dp")
    res = simulate_fleet_replication(p, sensing_stream(1, 0), trace=True)
    assert res.trace is not None
    got = sorted((u, g, f) for u, _, _, g, f in intervals(res.trace))
    T = p.scenario.horizon_slots
    want = sorted((u, c.generation_slot + _wait(p, i),
                   c.delivery_slot if c.delivery_slot <= T else None)
                  for i, (c, u) in enumerate(zip(p.cycles, p.uavs, strict=True))
                  if c.generation_slot + _wait(p, i) <= T)
    assert got == want


def test_a_replication_is_freed_when_it_returns_not_by_the_cycle_collector() -> None:
    """des.release: only the environment's own cycle (SimPy binds its event classes to it)."""
    p = aoi_des.plan(fleet(3, 1), "dp")
    for link in ("mean", "los-nlos"):
        members = fleet_members(p, link)
        simulate_fleet_replication(p, sensing_stream(0, 0), channel_stream(0, 0), link=link,
                                   members=members)
        gc.collect()
        gc.disable()
        try:
            res = simulate_fleet_replication(p, sensing_stream(0, 1), channel_stream(0, 1),
                                             link=link, members=members)
            left = gc.collect()
        finally:
            gc.enable()
        assert res.attempted > 0
        assert left <= 16, link  # 8 with simpy 4.1: the environment and its bound classes


def _wait(p: aoi_des.Plan, i: int) -> int:
    """The hover wait of the plan's cycle ``i``: its transmission phase beyond the planned one."""
    assert p.dedicated is not None
    c = p.cycles[i]
    k = p.uavs[i]
    j = p.uavs[:i].count(k)
    planned = [x for x, u in zip(p.dedicated.cycles, p.dedicated.uavs, strict=True) if u == k][j]
    return c.transmission_slots - planned.transmission_slots


def test_dedicated_expectation_is_that_of_the_plans_as_planned() -> None:
    p = aoi_des.plan(fleet(3, 1), "dp")
    assert p.dedicated is not None
    planned = aoi_des.expected_total_aoi(p.dedicated)
    assert planned == aoi_des.expected_total_aoi(aoi_des.plan(fleet(3, 3, "dedicated"), "dp"))
    # Waiting only delays deliveries: the contended fleet is never fresher in expectation.
    assert aoi_des.expected_total_aoi(p) > planned


def test_a_fleet_plan_round_trips_through_the_store_codec() -> None:
    p = aoi_des.plan(fleet(3, 1), "dp")
    back, _ = decode_payload(encode_payload(p), p.scenario)
    assert isinstance(back, aoi_des.Plan) and back.dedicated is not None
    assert back.uavs == p.uavs and back.draw_starts == p.draw_starts
    assert back.n_draws == p.n_draws
    assert [c.record() for c in back.dedicated.cycles] == \
        [c.record() for c in p.dedicated.cycles]
    assert same_rows(simulate_chunk(back, 2, 0, 32, engine="des"),
                     simulate_chunk(p, 2, 0, 32, engine="des"))


# --------------------------------------------------------------------------- #
# An exact timeline: two UAVs, one subchannel
# --------------------------------------------------------------------------- #
def test_two_uavs_one_subchannel_exact_timeline() -> None:
    sc = mirror_pair(bs_rule="fcfs")
    p = aoi_des.plan(sc, "dp")
    ded = p.dedicated
    assert ded is not None
    u1 = [c for c, u in zip(ded.cycles, ded.uavs, strict=True) if u == 0]
    u2 = [c for c, u in zip(ded.cycles, ded.uavs, strict=True) if u == 1]
    # Mirrored: the same planned cycles, so both ask for the subchannel at once.
    assert [(c.generation_slot, c.delivery_slot) for c in u1] == \
        [(c.generation_slot, c.delivery_slot) for c in u2]
    g, d = u1[0].generation_slot, u1[0].delivery_slot
    tx = d - g
    res = simulate_fleet_replication(p, sensing_stream(0, 0), trace=True)
    assert res.trace is not None
    log = uplink_log(res.trace)
    # Both ask at g; U1 (the lower index) gets subchannel 0 at once; U2 hovers tx slots.
    assert [(e.slot, e.kind, e.value) for e in log[:4]] == [
        (g, "wait", 0), (g, "wait", 1), (g, "grant", (0, 0)), (d, "free", (0, 0))]
    assert (log[4].slot, log[4].kind, log[4].value) == (d, "grant", (1, 0))
    # U2's first cycle as flown: its upload starts tx slots late, delivers at d + tx.
    flown2 = [c for c, u in zip(p.cycles, p.uavs, strict=True) if u == 1]
    assert flown2[0].delivery_slot == d + tx
    assert flown2[0].transmission_slots == 2 * tx
    # While waiting, U2 hovers where its sensing ended.
    w = flown2[0].generation_slot - flown2[0].start_slot
    assert np.array_equal(flown2[0].positions_m[w:w + tx + 1],
                          np.repeat(flown2[0].positions_m[w:w + 1], tx + 1, axis=0))
    # U1's second cycle starts at d; U2's at d + tx, one wait later.
    flown1 = [c for c, u in zip(p.cycles, p.uavs, strict=True) if u == 0]
    assert flown1[1].start_slot == d and flown2[1].start_slot == d + tx
    check_uplink(res.trace, 1, sc.horizon_slots)


def test_queue_timeline_fcfs_serves_the_first_to_ask() -> None:
    sc = mirror_pair(bs_rule="fcfs")
    ded = aoi_des.plan(sc, "dp").dedicated
    assert ded is not None
    per = [[c for c, u in zip(ded.cycles, ded.uavs, strict=True) if u == k] for k in (0, 1)]
    # U2 asks one slot earlier: it is served first, U1 waits.
    early = [[c.shifted(1) for c in per[0]], per[1]]
    flown = queue_timeline(sc, early, 1, "fcfs")
    assert flown[1][0].transmission_slots == per[1][0].transmission_slots
    assert flown[0][0].transmission_slots > per[0][0].transmission_slots


# --------------------------------------------------------------------------- #
# Invariants over many replications, stochastic links included
# --------------------------------------------------------------------------- #
@pytest.mark.parametrize(("k", "m", "rule", "link"), [
    (3, 1, "fcfs", "mean"), (4, 2, "age", "mean"), (3, 1, "fcfs", "los-nlos"),
    (4, 2, "age", "los-nlos-shadowing")])
def test_never_more_than_m_uploads_and_no_idle_subchannel_while_one_waits(
        k: int, m: int, rule: str, link: str) -> None:
    p = aoi_des.plan(fleet(k, m, rule=rule), "dp")
    members = fleet_members(p, link)
    for r in range(12):
        res = simulate_fleet_replication(p, sensing_stream(4, r), channel_stream(4, r),
                                         link=link, trace=True, members=members)
        assert res.trace is not None
        check_uplink(res.trace, m, p.scenario.horizon_slots)


def test_fcfs_grants_in_the_order_asked() -> None:
    p = aoi_des.plan(fleet(4, 1), "dp")
    res = simulate_fleet_replication(p, sensing_stream(0, 3), trace=True)
    assert res.trace is not None
    iv = sorted(intervals(res.trace), key=lambda x: x[3])
    assert [(x[2], x[0]) for x in iv] == sorted((x[2], x[0]) for x in iv)


def test_stochastic_links_move_the_grants() -> None:
    """Under fading the uploads take other times, so the others' grants move with them."""
    p = aoi_des.plan(fleet(3, 1), "dp")
    mean = simulate_fleet_replication(p, sensing_stream(0, 0), trace=True)
    fade = simulate_fleet_replication(p, sensing_stream(0, 0), channel_stream(0, 0),
                                      link="los-nlos-shadowing", trace=True)
    assert mean.trace is not None and fade.trace is not None
    assert intervals(mean.trace) != intervals(fade.trace)


def test_one_uav_model_refuses_a_fleet_and_given_sequences_of_a_fleet_are_refused() -> None:
    from aoi_des.engines.des import simulate_replication

    p = aoi_des.plan(fleet(2, 1), "dp")
    with pytest.raises(SimulationError, match="fleet_replication"):
        simulate_replication(p, sensing_stream(0, 0))
    with pytest.raises(aoi_des.AoiDesError, match="sequences of a fleet"):
        aoi_des.plan(fleet(2, 1), "sequence", sequence=[0, 1])
    # The shared subchannel is modelled (tests/engines/test_fleet_shared.py).
    assert set(aoi_des.plan(fleet(2, 1, access="shared"), "dp").uavs) == {0, 1}


# --------------------------------------------------------------------------- #
# Randomized orders: one order per UAV, from the stream of (seed, k, UAV)
# --------------------------------------------------------------------------- #
def test_a_fleet_of_one_draws_the_paper_systems_random_orders_bit_for_bit() -> None:
    base = build_scenario(PAPER_TASKS, timing__horizon_slots=T_SHORT)
    solo = base.with_overrides({"fleet.size": 1, "fleet.access": "queue"})
    assert solo.n_uavs == 1
    for policy in ("random", "random-round"):
        for k in (0, 3):
            a = aoi_des.plan(base, policy, seed=7, order=k)
            b = aoi_des.plan(solo, policy, seed=7, order=k)
            assert not b.uavs and (b.seed, b.order) == (7, k)
            assert [c.record() for c in a.cycles] == [c.record() for c in b.cycles]
            assert aoi_des.expected_total_aoi(a) == aoi_des.expected_total_aoi(b)
    ra = aoi_des.simulate(base, "random", replications=40, seed=2, n_jobs=1,
                          replications_per_order=10)
    rb = aoi_des.simulate(solo, "random", replications=40, seed=2, n_jobs=1,
                          replications_per_order=10)
    assert np.array_equal(ra.replications.total_aoi, rb.replications.total_aoi)


@pytest.mark.parametrize("policy", ["random", "random-round"])
def test_a_fleets_order_is_one_reproducible_order_per_uav_of_its_own_tasks(policy: str) -> None:
    from aoi_des.planning.fleet import uav_scenario
    from aoi_des.planning.policies import _plan_uav

    sc = fleet(2, 1)
    orders = [aoi_des.plan(sc, policy, seed=5, order=k) for k in range(3)]
    again = aoi_des.plan(sc, policy, seed=5, order=1)
    assert [c.record() for c in again.cycles] == [c.record() for c in orders[1].cycles]
    assert again.uavs == orders[1].uavs and (again.seed, again.order) == (5, 1)

    def per_uav(p: aoi_des.Plan) -> list[list[int]]:
        planned = p.dedicated or p
        return [[c.task for c, u in zip(planned.cycles, planned.uavs, strict=True) if u == k]
                for k in range(2)]

    assert len({str(per_uav(p)) for p in orders}) == 3  # other k, other orders
    for k, p in enumerate(orders):
        assert set(p.uavs) == {0, 1}
        for u, tasks in enumerate(per_uav(p)):
            own = [i for i, v in enumerate(sc.task_uavs) if v == u]
            assert tasks and set(tasks) <= set(own)
            # UAV u's order is the one-UAV order of its tasks from the stream (5, k, u).
            sub = uav_scenario(sc, u)
            assert sub is not None
            alone = _plan_uav(sub, policy, 5, sc.planner.dp_reward, order=k, uav=u)
            assert tasks == [own[c.task] for c in alone.cycles]
    # The order cache a pool shares across orders changes no plan.
    from aoi_des.planning.randomized import OrderCache

    oc = OrderCache()
    cached = [aoi_des.plan(sc, policy, seed=5, order=k, order_cache=oc) for k in range(3)]
    assert [[c.record() for c in p.cycles] for p in cached] == \
        [[c.record() for c in p.cycles] for p in orders]


def test_simulated_random_fleet_covers_the_mean_of_its_orders_exact_expectations() -> None:
    sc = fleet(2, 1)
    res = aoi_des.simulate(sc, ["dp", "random", "random-round"], replications=200, seed=3,
                           n_jobs=1, replications_per_order=20)
    by = res.summary.set_index("policy")
    for policy in ("random", "random-round"):
        row = by.loc[policy]
        assert row["orders"] == 10 and len(res.orders[policy]) == 10
        exact = [o.exact for o in res.orders[policy]]
        assert row["expected_exact"] == pytest.approx(np.mean(exact), rel=1e-12)
        assert row["ci_low"] <= row["expected_exact"] <= row["ci_high"]
        # Order k of the pool is the fleet's plan of order k.
        p = aoi_des.plan(sc, policy, seed=3, order=4)
        assert res.orders[policy][4].exact == aoi_des.expected_total_aoi(p)
    naive = aoi_des.simulate(sc, "random", replications=40, seed=3, n_jobs=1,
                             replications_per_order=20, estimator="naive")
    on_des = aoi_des.simulate(sc, "random", replications=40, seed=3, n_jobs=1,
                              replications_per_order=20, estimator="naive", engine="des")
    assert np.array_equal(naive.replications.total_aoi, on_des.replications.total_aoi)


def test_contention_aware_planning_takes_the_randomized_orders() -> None:
    sc = fleet(2, 1, fleet__planning="aware")
    p = aoi_des.plan(sc, "random", seed=1, order=0)
    independent = aoi_des.plan(fleet(2, 1), "random", seed=1, order=0)
    assert p.dedicated is None and (p.seed, p.order) == (1, 0)
    assert aoi_des.expected_total_aoi(p) <= aoi_des.expected_total_aoi(independent)


# --------------------------------------------------------------------------- #
# Statistics: coverage of the executed timeline's exact expectation
# --------------------------------------------------------------------------- #
def test_simulated_means_cover_the_exact_expectation_of_the_executed_timeline() -> None:
    """240 seeds x 200 replications: the 95% t-interval covers 93-97% of the time.

    With 240 seeds the coverage count of a 95% interval has a binomial
    standard deviation of 3.4 (1.4%); 93-97% is a +-1.5 SD window around
    95%. At ``p_th = 0.8`` the totals' skewness is ~2, small enough for the
    t-interval's nominal coverage at 200 replications (at 0.99 it is ~10 and
    the t-interval itself undercovers, whatever the model).
    """
    p = aoi_des.plan(fleet(3, 1, sensing__p_th=0.8), "dp")
    assert p.dedicated is not None
    exact = aoi_des.expected_total_aoi(p)
    ded = aoi_des.expected_total_aoi(p.dedicated)
    R, seeds = 200, 240
    t = stats.t.ppf(0.975, R - 1)
    covered = 0
    covered_dedicated = 0
    for s in range(seeds):
        x = simulate_chunk(p, 1000 + s, 0, R, engine="vectorized").total_aoi.astype(float)
        h = t * x.std(ddof=1) / math.sqrt(R)
        covered += abs(x.mean() - exact) <= h
        covered_dedicated += abs(x.mean() - ded) <= h
    assert 0.93 * seeds <= covered <= 0.97 * seeds
    # The paper's dedicated-subchannel expectation is not what the fleet does.
    assert covered_dedicated < 0.5 * seeds


def test_fleet_runs_through_simulate_both_engines_and_estimators() -> None:
    sc = fleet(3, 1)
    p = aoi_des.plan(sc, "dp")
    naive = aoi_des.simulate(sc, "dp", replications=200, seed=4, n_jobs=1, estimator="naive")
    assert naive.summary.loc[0, "mean"] == pytest.approx(
        simulate_chunk(p, 4, 0, 200).total_aoi.mean(), rel=1e-12)
    assert naive.summary.loc[0, "expected_exact"] == pytest.approx(
        aoi_des.expected_total_aoi(p), rel=1e-12)
    on_des = aoi_des.simulate(sc, "dp", replications=200, seed=4, n_jobs=1, estimator="naive",
                              engine="des")
    assert on_des.summary.loc[0, "mean"] == naive.summary.loc[0, "mean"]
    tilted = aoi_des.simulate(sc, "dp", replications=2000, seed=4, n_jobs=1,
                              estimator="importance")
    row = tilted.summary.iloc[0]
    assert abs(row["mean"] - aoi_des.expected_total_aoi(p)) <= 4 * row["se"]


def test_plans_with_gaps_keep_the_uav_timing_rule_in_both_engines() -> None:
    """A planned gap between cycles absorbs a wait, as the UAV's process absorbs it."""
    from aoi_des.planning.fleet import combine

    sc = fleet(3, 1)
    ded = aoi_des.plan(sc, "dp").dedicated
    assert ded is not None
    per = [[c for c, u in zip(ded.cycles, ded.uavs, strict=True) if u == k] for k in range(3)]
    # UAV 1 idles 1200 slots before its second cycle and keeps the later ones' timing.
    gapped = [per[0], per[1][:1] + [c.shifted(1200) for c in per[1][1:]], per[2]]
    flown = queue_timeline(sc, gapped, 1, "fcfs")
    p = combine(sc, "dp", flown, gapped, [ded], 0.0)
    assert p.dedicated is not None
    first, second = p.cycles[p.uavs.index(1)], p.cycles[p.uavs.index(1) + 1]
    wait = p.upload_waits()[p.uavs.index(1)]
    # The first upload waits, but less than the gap: the second cycle keeps its
    # planned start (the wait does not push it further).
    assert 0 < wait < 1200
    assert first.delivery_slot < gapped[1][1].start_slot == second.start_slot
    for tilt in (None, 1.5):
        a = simulate_chunk(p, 6, 0, 64, engine="vectorized", tilt=tilt)
        b = simulate_chunk(p, 6, 0, 64, engine="des", tilt=tilt)
        assert same_rows(a, b)

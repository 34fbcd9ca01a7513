"""Tests of the SimPy model (aoi_des.des) and the vectorized engine (aoi_des.vectorized).

Kinds, as named in STYLE.md:

* exact timelines on tiny synthetic plans (events and AoI paths, including the
  same-slot ordering rule and the horizon rules);
* an independent slot-by-slot re-implementation of the stochastic links and
  of the UAV's timing rule, compared event by event;
* cross-checks of the engines: SimPy vs vectorized bit for bit, the BS
  bookkeeping vs the pure AoI math of aoi_des.aoi;
* hypothesis properties on random synthetic plans.

Closed-form theory and Monte Carlo agreement tests are in tests/experiments/test_montecarlo.py.
"""

from __future__ import annotations

import functools
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import aoi_des
from aoi_des.config.scenario import scenario_from_dict
from aoi_des.engines import des, links, vectorized
from aoi_des.engines.chunk import simulate_chunk
from aoi_des.engines.streams import replication_streams
from aoi_des.model import aoi, radio
from aoi_des.planning.schedule import Cycle, Plan

T0 = 2  # the paper scenario's attempt_slots t0


# --------------------------------------------------------------------------- #
# Synthetic plans
# --------------------------------------------------------------------------- #
def make_cycle(task: int, start: int, flight: int, attempts: int, p: float, delay: int, *,
               positions: np.ndarray | None = None, bits: float = 1e6, t0: int = T0) -> Cycle:
    """A cycle with the given timing: g = start + flight + attempts t0, d = g + delay."""
    S = start + flight
    g = S + attempts * t0
    d = g + delay
    if positions is None:
        positions = np.tile([0.0, 0.0, 100.0], (d - start + 1, 1))
    n_tx = max(d - g, 0)
    return Cycle(task=task, start_slot=start, sensing_start_slot=S, attempts=attempts,
                 generation_slot=g, transmission_start_slot=g, delivery_slot=d,
                 success_probability=1.0 - (1.0 - p) ** attempts, attempt_probability=p,
                 sensing_distance_m=25.0, bits_required=bits, bits_sent=bits,
                 positions_m=np.asarray(positions, dtype=float),
                 tx_slots=np.arange(g, d, dtype=np.int64), tx_snr_db=np.zeros(n_tx),
                 tx_bits=np.full(n_tx, bits / max(n_tx, 1)))


@functools.cache
def scenario_with_horizon(horizon: int, n_tasks: int = 2) -> aoi_des.Scenario:
    """The paper scenario with ``n_tasks`` of its tasks and horizon T."""
    doc = aoi_des.load_scenario("paper").to_dict()
    doc["tasks"] = doc["tasks"][:n_tasks]
    # (Overriding "tasks" through load_scenario's overrides is refused by io.py.)
    return scenario_from_dict(doc, {"timing.horizon_slots": horizon})


def synthetic_plan(scenario: aoi_des.Scenario, cycles: list[Cycle]) -> Plan:
    return Plan(scenario=scenario, policy="sequence", cycles=tuple(cycles))


def run(plan: Plan, seed: int = 0, r: int = 0, link: str = "mean", trace: bool = True
        ) -> des.ReplicationResult:
    sensing, channel = replication_streams(seed, r)
    return des.simulate_replication(plan, sensing, channel, link=link, trace=trace)


def tr(res: des.ReplicationResult) -> des.Trace:
    assert res.trace is not None
    return res.trace


@pytest.fixture(scope="module")
def paper_dp_8000() -> Plan:
    sc = aoi_des.load_scenario("paper", {"timing.horizon_slots": 8000})
    return aoi_des.plan(sc, "dp")


# --------------------------------------------------------------------------- #
# Exact timelines
# --------------------------------------------------------------------------- #
def tiny_plan() -> Plan:
    """Three cycles on T = 20 with forced outcomes (p = 1 always succeeds, p = 0 never)."""
    sc = scenario_with_horizon(20)
    return synthetic_plan(sc, [
        make_cycle(0, 0, 1, 1, 1.0, 2),    # F=0, S=1, g=3,  d=5
        make_cycle(1, 5, 1, 2, 0.0, 2),    # F=5, S=6, g=10, d=12 (sensing fails)
        make_cycle(0, 12, 0, 1, 1.0, 6),   # F=12, S=12, g=14, d=20 = T
    ])


def test_exact_timeline_events() -> None:
    res = run(tiny_plan())
    E = des.TraceEvent
    assert list(tr(res).events) == [
        E(0, "start", 0, 0), E(1, "sense", 0, 0), E(3, "attempt", 0, 0, True),
        E(3, "generate", 0, 0, True), E(5, "deliver", 0, 0, True),
        E(5, "start", 1, 1), E(6, "sense", 1, 1), E(8, "attempt", 1, 1, False),
        E(10, "attempt", 1, 1, False), E(10, "generate", 1, 1, False),
        E(12, "deliver", 1, 1, False),
        E(12, "start", 0, 2), E(12, "sense", 0, 2), E(14, "attempt", 0, 2, True),
        E(14, "generate", 0, 2, True), E(20, "deliver", 0, 2, True),
    ]


def test_exact_timeline_aoi_paths_and_same_slot_rule() -> None:
    res = run(tiny_plan())
    path0 = [1, 2, 3, 4] + [t - 3 for t in range(5, 20)] + [20 - 14]
    path1 = list(range(1, 21))
    # Same-slot rule: the sampler at t = 5 sees the post-delivery age 5 - 3 = 2,
    # and the delivery at t = T = 20 counts in A(20) = 6.
    assert tr(res).aoi.tolist() == [path0, path1]
    assert tr(res).aoi[0, 4] == 2 and tr(res).aoi[0, 19] == 6
    assert res.task_aoi.tolist() == [sum(path0), sum(path1)]
    assert res.total_aoi == sum(path0) + sum(path1)
    assert res.peak_aoi.tolist() == [max(path0), 20]
    assert (res.attempted, res.successful, res.delivered) == (3, 2, 2)


def test_horizon_rules_lost_update_and_unexecuted_cycles() -> None:
    sc = scenario_with_horizon(20)
    plan = synthetic_plan(sc, [
        make_cycle(0, 0, 1, 1, 1.0, 2),     # delivered at 5
        make_cycle(1, 10, 2, 2, 1.0, 7),    # g = 16 <= T, d = 23 > T: lost
        make_cycle(0, 23, 0, 1, 1.0, 1),    # starts after T: not executed
    ])
    res = run(plan)
    E = des.TraceEvent
    assert list(tr(res).events) == [
        E(0, "start", 0, 0), E(1, "sense", 0, 0), E(3, "attempt", 0, 0, True),
        E(3, "generate", 0, 0, True), E(5, "deliver", 0, 0, True),
        E(10, "start", 1, 1), E(12, "sense", 1, 1), E(14, "attempt", 1, 1, True),
        E(16, "attempt", 1, 1, True), E(16, "generate", 1, 1, True), E(20, "lost", 1, 1, True),
    ]
    assert (res.attempted, res.successful, res.delivered) == (2, 2, 1)
    assert tr(res).aoi[1].tolist() == list(range(1, 21))
    # A cycle still sensing at T is not attempted.
    plan2 = synthetic_plan(sc, [make_cycle(0, 15, 1, 3, 1.0, 1)])   # g = 22
    res2 = run(plan2)
    assert (res2.attempted, res2.successful, res2.delivered) == (0, 0, 0)
    assert [e.kind for e in tr(res2).events] == ["start", "sense", "attempt", "attempt"]


def test_sensing_draw_order_is_plan_order_then_attempt_order() -> None:
    sc = scenario_with_horizon(60)
    plan = synthetic_plan(sc, [make_cycle(k % 2, 10 * k, 1, 3, 0.5, 2) for k in range(5)])
    seed, r = 11, 7
    res = run(plan, seed, r)
    u = replication_streams(seed, r)[0].random(15)
    attempts = [e.value for e in tr(res).events if e.kind == "attempt"]
    assert attempts == (u < 0.5).tolist()
    generated = [e.value for e in tr(res).events if e.kind == "generate"]
    assert generated == (u.reshape(5, 3) < 0.5).any(axis=1).tolist()


def test_zero_cycle_plan_ages_grow_linearly() -> None:
    sc = scenario_with_horizon(50)
    plan = synthetic_plan(sc, [])
    res = run(plan)
    assert tr(res).aoi.tolist() == [list(range(1, 51))] * 2
    assert res.task_aoi.tolist() == [50 * 51 // 2] * 2
    assert res.peak_aoi.tolist() == [50, 50]
    b = vectorized.simulate_block(plan, [replication_streams(0, r)[0] for r in range(3)])
    assert b.task_aoi.tolist() == [[1275, 1275]] * 3
    assert b.total_aoi.tolist() == [2550] * 3


def test_initial_age_shifts_the_path() -> None:
    doc = scenario_with_horizon(10).to_dict()
    sc = scenario_from_dict(doc, {"timing.initial_age_slots": 4})
    plan = synthetic_plan(sc, [make_cycle(0, 0, 0, 1, 1.0, 3)])   # g = 2, d = 5
    res = run(plan)
    assert tr(res).aoi[0].tolist() == [5, 6, 7, 8, 3, 4, 5, 6, 7, 8]
    assert tr(res).aoi[1].tolist() == list(range(5, 15))
    b = vectorized.simulate_block(plan, [replication_streams(0, 0)[0]])
    assert b.task_aoi[0].tolist() == res.task_aoi.tolist()
    assert b.peak_aoi[0].tolist() == res.peak_aoi.tolist() == [8, 14]


# --------------------------------------------------------------------------- #
# Stochastic links: independent slot-by-slot reference
# --------------------------------------------------------------------------- #
def reference_run(plan: Plan, seed: int, r: int, link: str) -> list[tuple]:
    """The module docstring's rules, re-implemented slot by slot (no SimPy)."""
    sc = plan.scenario
    T, B = sc.horizon_slots, sc.link.block_slots
    model, bs, radio = sc.channel_model, sc.bs_position_m, sc.radio
    srng, crng = replication_streams(seed, r)
    events: list[tuple] = []
    block: tuple[int, bool, float] | None = None
    t, delay = 0, 0
    for i, c in enumerate(plan.cycles):
        t = max(t, c.start_slot + delay)
        if t >= T:
            break
        delay = t - c.start_slot
        events.append((t, "start", c.task, i, None))
        t += c.flight_slots
        if t > T:
            break
        events.append((t, "sense", c.task, i, None))
        ok = False
        for _ in range(c.attempts):
            t += T0
            if t > T:
                return events
            a = bool(srng.random() < c.attempt_probability)
            ok = ok or a
            events.append((t, "attempt", c.task, i, a))
        events.append((t, "generate", c.task, i, ok))
        g_act, sent, last = t, 0.0, c.delivery_slot - c.generation_slot
        while True:
            if t >= T:
                events.append((T, "lost", c.task, i, ok))
                return events
            j = t - g_act
            pos = c.positions_m[c.generation_slot - c.start_slot + min(j, last)]
            if link == "mean":
                t = g_act + last
                break
            if block is None or block[0] != t // B:
                los = bool(crng.random() < float(model.los_probability(pos, bs)))
                x = 0.0
                if link == "los-nlos-shadowing":
                    sigma = sc.link.shadowing_los_db if los else sc.link.shadowing_nlos_db
                    x = sigma * crng.standard_normal()
                block = (t // B, los, x)
                events.append((t, "block", c.task, i, (los, x)))
            pl = (model.pathloss_los_db if block[1] else model.pathloss_nlos_db)(pos, bs)
            snr = radio.tx_power_dbm - (float(pl) + block[2]) - radio.noise_dbm
            if snr >= radio.snr_threshold_db:
                sent += radio.bandwidth_hz * math.log2(1 + 10 ** (snr / 10)) * sc.timing.slot_s
            t += 1
            if sent >= c.bits_required * (1 - 1e-12):
                break
        if t > T:
            events.append((T, "lost", c.task, i, ok))
            return events
        events.append((t, "deliver", c.task, i, ok))
    return events


def approach_plan(horizon: int = 1500) -> Plan:
    """Cycles whose upload starts ~1 km out (NLoS below gamma_th) and flies in to 100 m."""
    sc = scenario_with_horizon(horizon)
    cycles, start = [], 0
    for k in range(4):
        flight, attempts, delay = 5, 2, 120
        n = flight + attempts * T0 + delay + 1
        x = np.concatenate([np.full(flight + attempts * T0, 1000.0),
                            np.linspace(1000.0, 100.0, delay + 1)])
        pos = np.column_stack([x, np.zeros(n), np.full(n, 100.0)])
        cycles.append(make_cycle(k % 2, start, flight, attempts, 0.6, delay, positions=pos,
                                 bits=4e6))
        start = cycles[-1].delivery_slot + 7 * (k % 2)   # a planned idle gap after odd cycles
    return synthetic_plan(sc, cycles)


@pytest.mark.parametrize("link", ["mean", "los-nlos", "los-nlos-shadowing"])
def test_links_match_slot_by_slot_reference(link: str) -> None:
    plan = approach_plan()
    for r in range(6):
        res = run(plan, seed=3, r=r, link=link)
        got = [tuple(e) for e in tr(res).events]
        ref = reference_run(plan, 3, r, link)
        assert len(got) == len(ref)
        for a, b in zip(got, ref, strict=True):
            assert a[:4] == b[:4]
            if a[1] == "block":
                assert a[4][0] == b[4][0] and a[4][1] == pytest.approx(b[4][1], abs=1e-12)
            else:
                assert a[4] == b[4]


def test_stochastic_link_moves_deliveries_and_the_next_cycles() -> None:
    plan = approach_plan()
    planned = [c.delivery_slot for c in plan.cycles]
    seen = set()
    for r in range(20):
        res = run(plan, seed=5, r=r, link="los-nlos-shadowing")
        deliveries = [e.slot for e in tr(res).events if e.kind == "deliver"]
        starts = [e.slot for e in tr(res).events if e.kind == "start"]
        for k, d in enumerate(deliveries):
            seen.add(np.sign(d - planned[k] - (starts[k] - plan.cycles[k].start_slot)))
        # Next start = max(actual delivery, planned next start + accumulated delay).
        for k in range(1, len(starts)):
            delay = starts[k - 1] - plan.cycles[k - 1].start_slot
            assert starts[k] == max(deliveries[k - 1], plan.cycles[k].start_slot + delay)
    assert {-1.0, 1.0} <= seen   # deliveries both earlier and later than planned


def test_sensing_outcomes_are_common_across_links() -> None:
    plan = approach_plan()
    outcomes = {}
    for link in links.LINK_MODELS:
        res = run(plan, seed=9, r=4, link=link)
        outcomes[link] = [e.value for e in tr(res).events if e.kind == "attempt"]
    assert outcomes["mean"] == outcomes["los-nlos"] == outcomes["los-nlos-shadowing"]


def test_channel_tables_use_los_and_nlos_pathloss_not_their_mean() -> None:
    plan = approach_plan()
    sc = plan.scenario
    tab = links.channel_tables(plan)[0]
    c = plan.cycles[0]
    pos = c.positions_m[c.generation_slot - c.start_slot:]
    model = sc.channel_model
    snr = sc.radio.tx_power_dbm - model.pathloss_nlos_db(pos, sc.bs_position_m) - sc.radio.noise_dbm
    np.testing.assert_allclose(tab.snr_nlos_db, snr, rtol=0, atol=1e-9)
    assert tab.bits_nlos[0] == 0.0 and tab.bits_los[0] > 0.0   # 1 km out: NLoS below gamma_th
    rate = radio.rate_bps(tab.snr_los_db[-1], sc.radio.bandwidth_hz)
    assert tab.bits_los[-1] == pytest.approx(rate * sc.timing.slot_s, rel=1e-12)


# --------------------------------------------------------------------------- #
# Engines and bookkeeping cross-checks
# --------------------------------------------------------------------------- #
FIELDS = ("total_aoi", "task_aoi", "peak_aoi", "attempted", "successful", "delivered")


def test_simpy_and_vectorized_are_bit_identical_on_the_paper_plan(paper_dp_8000: Plan) -> None:
    a = simulate_chunk(paper_dp_8000, 2024, 0, 60, engine="des")
    b = simulate_chunk(paper_dp_8000, 2024, 0, 60, engine="vectorized")
    for f in FIELDS:
        assert getattr(a, f).dtype == np.int64
        np.testing.assert_array_equal(getattr(a, f), getattr(b, f), err_msg=f)


def test_simpy_and_vectorized_are_bit_identical_with_frequent_failures() -> None:
    plan = approach_plan()   # P = 0.84 per update: many failure patterns
    a = simulate_chunk(plan, 77, 100, 300, engine="des")
    b = simulate_chunk(plan, 77, 100, 300, engine="vectorized")
    assert len(set(b.total_aoi.tolist())) > 5
    for f in FIELDS:
        np.testing.assert_array_equal(getattr(a, f), getattr(b, f), err_msg=f)


def test_monitor_matches_pure_aoi_math(paper_dp_8000: Plan) -> None:
    sc = paper_dp_8000.scenario
    for r in range(8):
        res = run(paper_dp_8000, seed=1, r=r)
        ok = [e.value for e in tr(res).events if e.kind == "generate"]
        for n in range(sc.n_tasks):
            idx = [i for i, c in enumerate(paper_dp_8000.cycles) if c.task == n]
            g = [paper_dp_8000.cycles[i].generation_slot for i in idx]
            d = [paper_dp_8000.cycles[i].delivery_slot for i in idx]
            s = [ok[i] for i in idx]
            assert res.task_aoi[n] == aoi.total_aoi_sample_path(g, d, s, sc.horizon_slots)
            assert res.peak_aoi[n] == aoi.peak_aoi_sample_path(g, d, s, sc.horizon_slots)
            np.testing.assert_array_equal(tr(res).aoi[n],
                                          aoi.aoi_path_sample(g, d, s, sc.horizon_slots))


def test_vectorized_accepts_generator_rows_and_uniform_matrices() -> None:
    plan = approach_plan()
    cp = vectorized.compile_plan(plan)
    rngs = [replication_streams(4, r)[0] for r in range(10)]
    U = vectorized.draw_uniforms(cp, rngs)
    a = vectorized.simulate_uniforms(cp, U)
    b = vectorized.simulate_block(plan, [replication_streams(4, r)[0] for r in range(10)])
    for f in FIELDS:
        np.testing.assert_array_equal(getattr(a, f), getattr(b, f))
    with pytest.raises(des.SimulationError, match="uniforms"):
        vectorized.simulate_uniforms(cp, U[:, :-1])


def test_check_plan_rejects_overlapping_and_inconsistent_cycles() -> None:
    sc = scenario_with_horizon(40)
    with pytest.raises(des.SimulationError, match=r"plan\.cycles\[1\].*previous cycle"):
        des.check_plan(synthetic_plan(sc, [make_cycle(0, 0, 1, 1, 1, 5),
                                           make_cycle(1, 3, 1, 1, 1, 5)]))
    bad = make_cycle(0, 0, 1, 2, 0.5, 3)
    from dataclasses import replace
    with pytest.raises(des.SimulationError, match="delivery must be >= 1"):
        des.check_plan(synthetic_plan(sc, [make_cycle(0, 0, 0, 0, 1.0, 0)]))
    with pytest.raises(des.SimulationError, match="attempts x t0"):
        des.check_plan(synthetic_plan(sc, [replace(bad, attempts=3)]))
    with pytest.raises(des.SimulationError, match="positions_m"):
        des.check_plan(synthetic_plan(sc, [replace(bad, positions_m=np.zeros((2, 3)))]),
                       need_positions=True)
    with pytest.raises(des.SimulationError, match="link = 'fading'"):
        run(synthetic_plan(sc, []), link="fading")


# --------------------------------------------------------------------------- #
# Properties on random synthetic plans
# --------------------------------------------------------------------------- #
@st.composite
def random_plans(draw):
    T = draw(st.sampled_from([1, 9, 40]))
    sc = scenario_with_horizon(T)
    cycles, start = [], draw(st.integers(0, 3))
    for _ in range(draw(st.integers(0, 7))):
        flight, attempts = draw(st.integers(0, 3)), draw(st.integers(0, 3))
        delay = max(draw(st.integers(0, 5)), 1 - (start + flight + attempts * T0))  # d >= 1
        c = make_cycle(draw(st.integers(0, 1)), start, flight, attempts,
                       draw(st.sampled_from([0.0, 0.3, 0.8, 1.0])), delay)
        cycles.append(c)
        start = c.delivery_slot + draw(st.integers(0, 3))
    return synthetic_plan(sc, cycles)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(plan=random_plans(), seed=st.integers(0, 2**40), r=st.integers(0, 50))
def test_property_engines_agree_and_paths_are_consistent(plan: Plan, seed: int, r: int) -> None:
    res = run(plan, seed, r)
    b = vectorized.simulate_block(plan, [replication_streams(seed, r)[0]])
    for f in FIELDS:
        assert np.asarray(getattr(res, f)).tolist() == np.asarray(getattr(b, f))[0].tolist(), f
    path = tr(res).aoi
    T = plan.scenario.horizon_slots
    assert path.shape == (2, T)
    assert (path >= 0).all()
    assert path.sum(axis=1).tolist() == res.task_aoi.tolist()
    assert path.max(axis=1).tolist() == res.peak_aoi.tolist()
    # The age grows by one per slot except at slots with a successful delivery.
    drops = {(e.task, e.slot) for e in tr(res).events if e.kind == "deliver" and e.value}
    full = np.concatenate([np.full((2, 1), plan.scenario.timing.initial_age_slots), path], 1)
    for n in range(2):
        for t in range(1, T + 1):
            if (n, t) not in drops:
                assert full[n, t] == full[n, t - 1] + 1
    assert res.delivered <= res.successful <= res.attempted <= len(plan.cycles)

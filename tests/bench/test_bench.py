"""Tests of the benchmark suite (aoi_des.bench, ``aoi-des bench``).

* the command: ``aoi-des bench --quick --json --out FILE`` runs once (about
  a minute) and reports the sixteen measurements with numeric ratios and
  targets; nothing is asserted about speed (the importance-sampling record's
  variance-reduction factors must exceed 1: a property of the estimator, not of
  the machine; the randomized-policy record's ratios and verdict must follow
  from its own samples);
* the record of a measurement: its median ratio, and the repeats that other
  processes disturbed, on fixed samples; the child processes' command line;
* correctness of the slot-ticking reference model, which the suite times
  against the engine: identical per-task totals, peaks and counters for the
  same random numbers, on planned plans and (hypothesis) on random
  synthetic plans with idle gaps, zero-length phases, failing attempts and
  cycles cut by the horizon;
* exact event counts: the bare-timeout loop processes the number of events
  asked, and the counter counts the event that stops ``env.run(until=...)``.
"""

from __future__ import annotations

import contextlib
import dataclasses
import functools
import io
import json
import math
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import simpy
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import aoi_des
from aoi_des import caches
from aoi_des.bench import fleet as fleet_bench
from aoi_des.bench import importance, machine, processes, randomized, timing
from aoi_des.bench import suite as bench
from aoi_des.bench.processes import child_command
from aoi_des.bench.sizes import QUICK
from aoi_des.cli import bench as bench_cli
from aoi_des.cli.bench import table
from aoi_des.cli.main import main
from aoi_des.engines import des, pool
from aoi_des.engines.chunk import simulate_chunk
from aoi_des.engines.records import ReplicationResult
from aoi_des.engines.streams import replication_streams
from aoi_des.engines.vectorized import all_success, compile_plan, plan_tilt
from aoi_des.planning.schedule import Cycle, Plan

T0 = 2  # the paper scenario's attempt_slots t0


# --------------------------------------------------------------------------- #
# The command
# --------------------------------------------------------------------------- #
@pytest.fixture(scope="module")
def quick(tmp_path_factory: pytest.TempPathFactory) -> tuple[dict[str, Any], Path]:
    out = tmp_path_factory.mktemp("bench") / "bench.json"
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        status = main(["bench", "--quick", "--json", "--quiet", "--out", str(out)])
    assert status == 0
    return json.loads(buf.getvalue()), out


@pytest.mark.slow
def test_quick_json_reports_all_sixteen(quick: tuple[dict[str, Any], Path]) -> None:
    res, _ = quick
    names = [m["name"] for m in res["measurements"]]
    assert names == list(bench.MEASUREMENTS)
    assert names == ["simpy_overhead", "event_vs_slot", "vectorized_vs_simpy",
                     "vectorized_vs_rng_floor", "importance_sampling", "randomized_policy",
                     "closed_loop", "parallel_speedup", "parallel_ceiling",
                     "memory_per_replication",
                     "planner", "scalar_transmission", "fleet_planning", "fleet_vectorized",
                     "fleet_simpy_overhead", "end_to_end"]
    for m in res["measurements"]:
        for key in ("ratio", "ratio_min", "ratio_max", "target"):
            assert isinstance(m[key], float) and math.isfinite(m[key]), (m["name"], key)
        assert m["ratio_min"] <= m["ratio"] <= m["ratio_max"]
        assert isinstance(m["met"], bool) and m["direction"] in (">=", "<=")
        assert isinstance(m["unit"], str) and m["unit"]
        assert isinstance(m["a"], dict) and isinstance(m["b"], dict)
    assert res["quick"] is True
    for key in ("cpu_count", "platform", "python", "numpy", "simpy", "cpu_model"):
        assert key in res["machine"]


@pytest.mark.slow
def test_quick_timed_sides_have_five_interleaved_samples(
        quick: tuple[dict[str, Any], Path]) -> None:
    res, _ = quick
    timed = [m for m in res["measurements"]
             if m["name"] not in ("memory_per_replication", "end_to_end")]
    for m in timed:
        assert m["repeats"] >= 5, m["name"]
        for side in ("a", "b"):
            s = m[side]
            assert len(s["samples"]) == m["repeats"]
            assert s["min"] <= s["median"] <= s["max"]


@pytest.mark.slow
def test_quick_event_vs_slot_identical_and_counts(quick: tuple[dict[str, Any], Path]) -> None:
    res, _ = quick
    m = {r["name"]: r for r in res["measurements"]}
    assert m["event_vs_slot"]["identical"] is True
    so = m["simpy_overhead"]
    assert so["b"]["events_counted"] == so["b"]["events"] \
        == so["a"]["events_per_replication"] * so["a"]["replications"]
    ps, pc = m["parallel_speedup"], m["parallel_ceiling"]
    assert math.isfinite(ps["raw_machine_scaling"]["ratio"])
    # The speedup's target is 0.95 of the ceiling measured in the same run, and its
    # fraction of the ceiling follows from the two rows' samples, repeat by repeat.
    assert ps["target"] == pytest.approx(0.95 * pc["ratio"])
    assert ps["ceiling"] == pc["ratio"]
    speedup = [x / y for x, y in zip(ps["a"]["samples"], ps["b"]["samples"], strict=True)]
    ceiling = [x / y for x, y in zip(pc["a"]["samples"], pc["b"]["samples"], strict=True)]
    fraction = [x / y for x, y in zip(speedup, ceiling, strict=True)]
    assert ps["fraction_of_ceiling_samples"] == pytest.approx(fraction)
    assert pc["speedup_over_ceiling"] == ps["fraction_of_ceiling"]
    assert pc["a"]["replications"] == pc["b"]["replications"] == ps["a"]["replications"]
    assert m["end_to_end"]["a"]["status"] == "complete"
    assert m["end_to_end"]["b"]["status"] == "complete"


@pytest.mark.slow
def test_quick_scalar_transmission_twins_fly_the_same_flight(
        quick: tuple[dict[str, Any], Path]) -> None:
    res, _ = quick
    m = {r["name"]: r for r in res["measurements"]}["scalar_transmission"]
    assert m["same_flight"] is True
    assert m["a"]["slots"] == m["b"]["slots"] > 0
    assert m["max_bits_difference_relative"] < 1e-9
    assert m["direction"] == ">=" and m["target"] == 3.0 and m["a"]["unit"] == "us/slot"
    assert "carrying" in table(res)


@pytest.mark.slow
def test_quick_importance_sampling_reduces_the_variance(
        quick: tuple[dict[str, Any], Path]) -> None:
    res, _ = quick
    m = {r["name"]: r for r in res["measurements"]}["importance_sampling"]
    assert m["direction"] == "<=" and m["target"] == 1.5 and m["a"]["unit"] == "us/replication"
    assert m["p_th"] == 0.9999
    for key in ("variance_reduction_factor", "variance_reduction_factor_exact",
                "efficiency_per_second", "efficiency_per_second_exact"):
        assert isinstance(m[key], float) and math.isfinite(m[key]) and m[key] > 1.0, key
    assert m["efficiency_per_second"] == pytest.approx(m["variance_reduction_factor"]
                                                       / m["ratio"])
    naive, imp, exact = m["naive"], m["importance"], m["exact"]
    assert naive["events"] >= 1 and imp["events"] >= 1
    assert naive["replications"] >= bench.QUICK.importance_naive_replications
    assert imp["replications"] == bench.QUICK.importance_replications
    assert m["variance_reduction_factor"] == pytest.approx(
        naive["per_replication_variance"] / imp["per_replication_variance"])
    assert exact["factor"] == pytest.approx(exact["naive_variance"]
                                            / exact["importance_variance"])
    # Both estimates agree with the exact mean (within 5 standard errors).
    for e in (naive, imp):
        assert abs(e["mean"] - exact["mean"]) <= 5 * e["se"]
    assert "variance-reduction factor" in table(res)


@pytest.mark.slow
def test_quick_randomized_policy_record_follows_from_its_samples(
        quick: tuple[dict[str, Any], Path]) -> None:
    res, _ = quick
    m = {r["name"]: r for r in res["measurements"]}["randomized_policy"]
    R = bench.QUICK.randomized_replications
    K = math.ceil(R / randomized.PER_ORDER)
    assert m["direction"] == "<=" and m["target"] == randomized.TARGET == 0.05
    assert m["a"]["unit"] == m["b"]["unit"] == "ms/replication"
    assert m["a"]["replications"] == m["b"]["replications"] == R
    assert m["a"]["orders"] == K and m["b"]["orders"] == 1
    # Every repeat planned its K orders afresh (the process caches were emptied).
    assert m["a"]["orders_planned"] == [K] * m["repeats"]
    assert m["deterministic"] is True
    # The ratio: a [s/replication] / the repeat's median planning time per order.
    per_order = m["plan_time_per_order_per_repeat_s"]
    assert len(per_order) == m["repeats"]
    expected = [a / 1e3 / p for a, p in zip(m["a"]["samples"], per_order, strict=True)]
    assert m["ratio"] == pytest.approx(float(np.median(expected)))
    assert (m["ratio_min"], m["ratio_max"]) == pytest.approx((min(expected), max(expected)))
    a_over_b = [a / b for a, b in zip(m["a"]["samples"], m["b"]["samples"], strict=True)]
    assert m["ratio_a_over_b"]["samples"] == pytest.approx(a_over_b)
    assert m["ratio_a_over_b"]["median"] == pytest.approx(float(np.median(a_over_b)))
    assert m["met"] is (m["ratio"] <= 0.05)
    # Planning and the order cache: K orders per repeat, each computed at least one cycle.
    pt = m["plan_time_per_order_s"]
    assert pt["n"] == K * m["repeats"] and 0.0 < pt["min"] <= pt["median"] <= pt["max"]
    assert 0.0 < m["b"]["plan_time_s"]["median"]
    oc, cyc = m["order_cache"], m["cycles_per_order"]
    assert oc["misses_per_order"] == pytest.approx(float(np.median(oc["misses"])) / K)
    assert oc["hits_per_order"] == pytest.approx(float(np.median(oc["hits"])) / K)
    assert cyc["min"] >= 1 and oc["misses_per_order"] >= 1
    # Each cycle taken was looked up in the cache (computed or served).
    assert oc["misses_per_order"] + oc["hits_per_order"] >= cyc["median"]
    for share in m["a"]["planning_share"]["samples"]:
        assert 0.0 < share < 1.0
    # The intervals: a's from the K order means, b's from one order's outcomes.
    ia, ib = m["interval_a"], m["interval_b"]
    assert ia["orders"] == K and ib["orders"] is None
    assert K < 10 and ia["reliable"] is False  # flagged: fewer than 10 orders
    for iv in (ia, ib):
        for key in ("mean", "std", "half_width", "relative_half_width", "ci_low", "ci_high"):
            assert isinstance(iv[key], float) and math.isfinite(iv[key]), key
        assert iv["ci_low"] < iv["mean"] < iv["ci_high"]
        assert iv["relative_half_width"] == pytest.approx(iv["half_width"] / abs(iv["mean"]))
    assert m["b_interval_holds_a_mean"] is (ib["ci_low"] <= ia["mean"] <= ib["ci_high"])
    assert "served by the OrderCache" in table(res)


def test_clear_process_caches_makes_the_pool_plan_again() -> None:
    sc = scenario_with_horizon(3000)
    p = pool.OrderPool(sc, "random", 0, 10)
    first = p.plan(0)
    plans, order_caches = (caches.cache(n) for n in randomized.POOL_CACHES[:2])
    assert len(plans) and len(order_caches)
    oc = order_caches.values()[0]
    assert p.plan(0) is first and oc.misses > 0
    randomized.clear_process_caches()
    assert not len(plans) and not len(order_caches)
    again = p.plan(0)
    assert again is not first and again.cycles and order_caches.values()[0] is not oc
    assert [c.task for c in again.cycles] == [c.task for c in first.cycles]
    randomized.clear_process_caches()


@pytest.mark.parametrize("p_th", [0.5, 0.999])
def test_exact_variances_match_large_samples(p_th: float) -> None:
    # p_th 0.5: failures are common, the tilt is the identity (factor 1); 0.999: tilted.
    sc = aoi_des.load_scenario("paper", {"timing.horizon_slots": 6000, "sensing.p_th": p_th})
    plan = aoi_des.plan(sc, "greedy")
    cp = compile_plan(plan)
    tilt = plan_tilt(cp, 1.0)
    ex = importance.exact_variances(cp, tilt)
    assert ex is not None and ex["patterns"] == 2 ** ex["updates_enumerated"]
    x0 = float(all_success(cp).total_aoi[0])
    n = 100_000
    x = simulate_chunk(plan, 1, 0, n, engine="vectorized").total_aoi.astype(float)
    c = simulate_chunk(plan, 1, 0, n, engine="vectorized", tilt=tilt)
    y = np.exp(c.log_weight) * (c.total_aoi - x0)
    assert y.mean() + x0 == pytest.approx(ex["mean"], abs=5 * y.std() / n ** 0.5)
    assert y.var() == pytest.approx(ex["importance_variance"], rel=0.05)
    if p_th == 0.5:
        assert x.var() == pytest.approx(ex["naive_variance"], rel=0.05)
        assert ex["factor"] == pytest.approx(1.0)
    else:
        assert ex["factor"] > 100.0


@pytest.mark.slow
def test_out_file_and_table(quick: tuple[dict[str, Any], Path]) -> None:
    res, out = quick
    assert json.loads(out.read_text()) == res
    text = table(res)
    head = text.splitlines()[0].split()
    assert head[0] == "name" and "ratio" in head and "target" in head and "met" in head
    for name in bench.MEASUREMENTS:
        assert name in text
    assert "QUICK" in text


def test_fleet_rows_on_a_small_fleet() -> None:
    """The three fleet rows come from one run: their targets, sides and the aware plan."""
    s = dataclasses.replace(QUICK, fleet_uavs=2, fleet_tasks=4, fleet_horizon=3000,
                            fleet_subchannels=1, fleet_replications=200,
                            fleet_engine_replications=2)
    recs = fleet_bench.fleet_cost(s)
    assert [r["name"] for r in recs] == list(fleet_bench.ROWS)
    plan_rec, vec_rec, simpy_rec = recs
    assert (plan_rec["target"], plan_rec["direction"]) == (1.0, "<=")
    assert plan_rec["ratio"] == pytest.approx(plan_rec["a"]["median"] / 5.0)
    assert vec_rec["a"]["replications"] == 200
    assert simpy_rec["target"] == 2.5 and simpy_rec["a"]["events_per_replication"] > 0
    assert simpy_rec["b"]["events"] == 2 * simpy_rec["a"]["events_per_replication"]
    aware = plan_rec["aware"]
    assert aware["expected_aware"] <= aware["expected_independent"]
    assert "QUICK" in plan_rec["notes"]


def test_rows_measured_together_run_together() -> None:
    assert bench._check_names(["parallel_ceiling"]) == ["parallel_speedup"]
    assert bench._check_names(["fleet_simpy_overhead"]) == ["fleet_planning"]
    assert bench._check_names(["planner", "parallel_speedup"]) == ["parallel_speedup",
                                                                    "planner"]
    with pytest.raises(ValueError, match="nope"):
        bench._check_names(["nope"])


def test_load_averages_have_two_decimals() -> None:
    loads = machine.load_average()
    if loads is None:
        pytest.skip("no load averages on this platform")
    assert len(loads) == 3 and all(round(x, 2) == x for x in loads)


def test_unknown_measurement_is_a_usage_error(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["bench", "--only", "nope"]) == 2
    err = capsys.readouterr().err
    assert "nope" in err and "simpy_overhead" in err and len(err.strip().splitlines()) == 1


# --------------------------------------------------------------------------- #
# The record and the child processes
# --------------------------------------------------------------------------- #
def test_record_ratio_quiet_leaves_out_the_disturbed_repeats() -> None:
    loud = timing.DISTURBED_CORES + 0.5
    a = timing.side("a", "s", [1.0, 1.0, 1.0, 1.0, 1.0], load=[0.0, loud, 0.0, 0.0, 0.0])
    b = timing.side("b", "s", [2.0, 3.0, 4.0, 5.0, 6.0], load=[0.0, 0.0, 0.0, loud, 0.0])
    rec = timing.record("x", "b / a", a, b, [2.0, 3.0, 4.0, 5.0, 6.0], 3.5, ">=", "x")
    assert (rec["ratio"], rec["ratio_min"], rec["ratio_max"]) == (4.0, 2.0, 6.0)
    assert rec["met"] is True and rec["repeats"] == 5
    assert rec["disturbed_repeats"] == 2 and rec["other_load_max_cores"] == loud
    assert rec["ratio_quiet"] == 4.0  # the median of 2, 4 and 6
    assert a["other_load_cores"] == [0.0, loud, 0.0, 0.0, 0.0]


def test_record_without_loads_has_no_quiet_ratio() -> None:
    a = timing.side("a", "s", [1.0], load=[None])
    rec = timing.record("x", "b / a", a, a, [1.0], 1.0, "<=", "x", extra_ok=False, notes="n")
    assert "ratio_quiet" not in rec and "other_load_cores" not in a
    assert rec["met"] is False and rec["notes"] == "n"


def test_busy_child_says_ready_then_runs_from_the_start_time_sent() -> None:
    p = subprocess.run(child_command("1000", module=processes.BUSY), input="0\n",
                       capture_output=True, text=True, check=True, timeout=60)
    ready, seconds = p.stdout.split()
    assert ready == "ready" and 0.0 < float(seconds) < 1.0


def test_busy_child_imports_no_numerical_library() -> None:
    # The machine-scaling baseline must not carry the package's working set.
    code = ("import runpy, sys; sys.argv = ['busy', 'x']; "
            "import aoi_des.bench.busy; "
            "print(sorted(m for m in ('numpy', 'scipy', 'pandas', 'simpy') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, timeout=60).stdout
    assert out.strip() == "[]"


@pytest.mark.slow
def test_split_engine_processes_run_every_share(paper_plan: Any, tmp_path: Path) -> None:
    plan = paper_plan(3000, "dp")
    path = processes.plan_file(plan, tmp_path)
    assert 0.0 < processes.split_engine_processes(2, path, 10) < 60.0
    # A share is the replications START.. of the full run, not a run of its own.
    p = subprocess.run(child_command("engine", str(path), "3", "--start", "7"), input="go\n",
                       capture_output=True, text=True, check=True, timeout=60)
    ready, seconds = p.stdout.split()
    assert ready == "ready" and float(seconds) > 0.0


def test_unknown_child_is_a_usage_error() -> None:
    p = subprocess.run(child_command("nope"), capture_output=True, text=True, timeout=60)
    assert p.returncode == 2 and "nope" in p.stderr


# --------------------------------------------------------------------------- #
# Event counting
# --------------------------------------------------------------------------- #
@pytest.mark.parametrize("n", [2, 3, 10, 1234])
def test_bare_timeouts_processes_the_events_asked(n: int) -> None:
    with bench.count_events() as counted:
        assert bench.bare_timeouts(n) == n
    assert counted[0] == n


def test_bare_timeouts_needs_two_events() -> None:
    with pytest.raises(ValueError, match="n_events"):
        bench.bare_timeouts(1)


def test_count_events_counts_the_stopping_event_and_restores_step() -> None:
    original = simpy.Environment.step
    sc = scenario_with_horizon(20)
    with bench.count_events() as counted:
        des.simulate_replication(Plan(sc, "sequence", ()), replication_streams(0, 0)[0])
    # The UAV process's initialization and termination, and the horizon event.
    assert counted[0] == 3
    assert simpy.Environment.step is original


# --------------------------------------------------------------------------- #
# The slot-ticking reference
# --------------------------------------------------------------------------- #
def same(a: ReplicationResult, b: ReplicationResult) -> bool:
    return (a.total_aoi == b.total_aoi and np.array_equal(a.task_aoi, b.task_aoi)
            and np.array_equal(a.peak_aoi, b.peak_aoi)
            and (a.attempted, a.successful, a.delivered)
            == (b.attempted, b.successful, b.delivered))


def both(plan: Plan, r: int) -> tuple[ReplicationResult, ReplicationResult]:
    return (des.simulate_replication(plan, replication_streams(7, r)[0]),
            bench.slot_reference(plan, replication_streams(7, r)[0]))


@pytest.fixture(scope="module")
def paper_plans() -> dict[str, Plan]:
    # A low p_th so that updates fail and the ages differ between replications.
    sc = aoi_des.load_scenario("paper", {"timing.horizon_slots": 6000, "sensing.p_th": 0.5})
    return {p: aoi_des.plan(sc, p) for p in ("greedy", "random")}


@pytest.mark.parametrize("policy", ["greedy", "random"])
def test_slot_reference_identical_to_engine_on_planned_plans(
        paper_plans: dict[str, Plan], policy: str) -> None:
    plan = paper_plans[policy]
    results = [both(plan, r) for r in range(20)]
    for e, f in results:
        assert same(e, f)
    # Not a vacuous check: some replication lost an update.
    assert min(e.delivered for e, _ in results) < len(plan.cycles)


@functools.cache
def scenario_with_horizon(horizon: int, n_tasks: int = 2) -> aoi_des.Scenario:
    tasks = aoi_des.load_scenario("paper").to_dict()["tasks"][:n_tasks]
    return aoi_des.load_scenario("paper", {"tasks": tasks, "timing.horizon_slots": horizon})


def make_cycle(task: int, start: int, flight: int, attempts: int, p: float,
               delay: int) -> Cycle:
    """A cycle with g = start + flight + attempts t0 and d = g + delay (mean link)."""
    S = start + flight
    g = S + attempts * T0
    d = g + delay
    return Cycle(task=task, start_slot=start, sensing_start_slot=S, attempts=attempts,
                 generation_slot=g, transmission_start_slot=g, delivery_slot=d,
                 success_probability=1.0 - (1.0 - p) ** attempts, attempt_probability=p,
                 sensing_distance_m=25.0, bits_required=1e6, bits_sent=1e6,
                 positions_m=np.zeros((d - start + 1, 3)), tx_slots=np.zeros(0, np.int64),
                 tx_snr_db=np.zeros(0), tx_bits=np.zeros(0))


@st.composite
def synthetic_plans(draw: st.DrawFn) -> Plan:
    horizon = draw(st.integers(1, 60))
    n_tasks = draw(st.integers(1, 2))
    cycles = []
    t = draw(st.integers(0, 5))
    for _ in range(draw(st.integers(0, 8))):
        flight = draw(st.integers(0, 4))
        attempts = draw(st.integers(0, 3))
        delay = draw(st.integers(0, 5))
        if t + flight + attempts * T0 + delay < 1:
            delay = 1
        p = draw(st.sampled_from([0.0, 0.3, 0.7, 1.0]))
        c = make_cycle(draw(st.integers(0, n_tasks - 1)), t, flight, attempts, p, delay)
        cycles.append(c)
        t = c.delivery_slot + draw(st.integers(0, 3))  # idle gap between cycles
    return Plan(scenario_with_horizon(horizon, n_tasks), "sequence", tuple(cycles))


@settings(max_examples=80, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(synthetic_plans(), st.integers(0, 1000))
def test_slot_reference_identical_to_engine_on_synthetic_plans(plan: Plan, r: int) -> None:
    e, f = both(plan, r)
    assert same(e, f)


def test_large_scenario_has_distinct_tasks_within_the_radius() -> None:
    sc = bench.large_scenario(20, 1000)
    pos = np.array([t.position_m for t in sc.tasks])
    assert sc.n_tasks == 20 and sc.horizon_slots == 1000
    assert np.all(np.hypot(pos[:, 0], pos[:, 1]) <= 500.0)
    assert len({tuple(p) for p in pos.tolist()}) == 20


@pytest.mark.slow
def test_memory_summary_side_is_constant(paper_plan: Any, tmp_path: Path) -> None:
    # simulate(keep="summary") in a fresh child: its peak grows by at most one chunk's
    # uniforms between a tenth of the count and the count (a correctness check).
    from aoi_des.bench.memory import _summary_side
    side = _summary_side(processes.plan_file(paper_plan(6000, "dp"), tmp_path), 100_000)
    assert side["replications"] == [10_000, 100_000]
    assert side["met"] and side["growth_bytes"] <= side["growth_limit_bytes"]


def test_memory_record_is_the_ratio_to_the_result_table(monkeypatch: pytest.MonkeyPatch,
                                                        tmp_path: Path) -> None:
    # The row's ratio is the larger engine's peak growth per replication over the result
    # table's own bytes per replication, against 1.2 (fixed child records: no process).
    from aoi_des.bench import memory
    from aoi_des.bench.sizes import QUICK

    def child(plan_path: Path, n: int, engine: str, keep: str = "rows") -> dict[str, Any]:
        per = {"vectorized": 110, "des": 120}[engine] if keep == "rows" else 0
        return {"hwm_before": 1000, "hwm": 1000 + per * n, "result_table_bytes": 100 * n,
                "replications": n}

    monkeypatch.setattr(memory, "memory_child", child)
    monkeypatch.setattr(memory, "plan_file", lambda plan, tmp: tmp / "plan.pkl")
    rec = memory.memory_per_replication(None, QUICK, tmp_path)  # type: ignore[arg-type]
    assert rec["a"]["ratio_to_record"] == pytest.approx(1.1)
    assert rec["b"]["ratio_to_record"] == pytest.approx(1.2)
    assert rec["ratio"] == pytest.approx(1.2) and rec["target"] == memory.RECORD_RATIO_TARGET
    assert rec["direction"] == "<=" and rec["met"] is (rec["ratio"] <= 1.2)
    assert "x record" in table({"measurements": [rec], "machine": {
        "cpu_model": "-", "cpu_count": 1, "platform": "-", "python": "-", "numpy": "-",
        "simpy": "-", "load_average": None, "load_average_end": None},
        "quick": True, "wall_time_s": 0.0})


# --------------------------------------------------------------------------- #
# What limits a missed row, and its profile
# --------------------------------------------------------------------------- #
def test_every_measurement_says_what_limits_it() -> None:
    assert set(bench.LIMITS) == set(bench.MEASUREMENTS)
    assert all(text.strip() for text in bench.LIMITS.values())


def _fake_result(met: bool) -> dict[str, Any]:
    a = timing.side("a", "s", [2.0])
    rec = timing.record("closed_loop", "a / b", a, a, [2.0], 3.0 if met else 1.0, "<=", "x")
    return {"measurements": [bench._with_limits(rec)],
            "machine": {"cpu_model": "cpu", "cpu_count": 2, "platform": "p", "python": "3",
                        "numpy": "2", "simpy": "4", "load_average": None,
                        "load_average_end": None},
            "quick": False, "sizes": {}, "wall_time_s": 1.0}


def test_a_missed_row_prints_what_limits_it_and_its_profile_command() -> None:
    missed = _fake_result(met=False)
    rec = missed["measurements"][0]
    assert rec["limits"] == bench.LIMITS["closed_loop"]
    assert rec["profile_command"] == "aoi-des bench --only closed_loop --profile 30"
    line = [x for x in table(missed).splitlines() if "MISSED" in x]
    assert len(line) == 1 and bench.LIMITS["closed_loop"] in line[0] \
        and rec["profile_command"] in line[0]
    met = _fake_result(met=True)
    assert "limits" not in met["measurements"][0] and "MISSED" not in table(met)


def test_profile_option_prints_the_functions_with_the_most_own_time(
        monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]) -> None:
    def fake_run_benchmarks(**_: Any) -> dict[str, Any]:
        sum(i * i for i in range(200_000))  # some own time for the profile to show
        return _fake_result(met=False)
    monkeypatch.setattr(bench_cli, "run_benchmarks", fake_run_benchmarks)
    assert main(["bench", "--only", "closed_loop", "--quiet", "--profile", "5"]) == 0
    out = capsys.readouterr().out
    assert "MISSED; what limits it" in out
    profile = out.split("profile (this process; the 5 functions with the most own time):")[1]
    assert "fake_run_benchmarks" in profile or "<genexpr>" in profile
    assert main(["bench", "--only", "closed_loop", "--profile", "0"]) == 2
    err = capsys.readouterr().err
    assert "--profile 0" in err and len(err.strip().splitlines()) == 1

"""Tests of the one replication driver (aoi_des.experiments.run.driver).

``simulate`` is a one-point campaign: with the same scenario, policies, seed
and replication rule, the two give the same replications, means, interval
bounds and paired differences bit for bit (not merely close), with a fixed
count and with a precision target (the same stopping point). And the
driver's output does not depend on the worker count, the chunk size or on
being interrupted and resumed (the latter in tests/experiments/test_store.py).
"""

from __future__ import annotations

import contextlib
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pytest

import aoi_des
from aoi_des.engines.chunk import simulate_chunk
from aoi_des.engines.work import PILOT, PlanWork
from aoi_des.experiments.run import driver as rp
from aoi_des.experiments.run.backends import open_backend
from aoi_des.experiments.run.runner import run_campaign
from aoi_des.experiments.stats.estimators import Draws, SampleEstimator
from aoi_des.experiments.stats.samples import Rows
from aoi_des.experiments.stats.stopping import ReplicationRule
from aoi_des.experiments.study.campaign import campaign_from_dict
from aoi_des.experiments.tables.reports import campaign_paired, campaign_summary, replications_frame

OVERRIDES = {"timing.horizon_slots": 3000, "sensing.p_th": 0.9}
POLICIES = ["greedy", "random"]
SEED = 5
STAT_COLUMNS = ["replications", "mean", "std", "se", "ci_low", "ci_high", "half_width",
                "relative_half_width", "confidence", "orders", "target_met", "expected_exact",
                "expected_approx", "expected_exact_se", "expected_approx_se", "dev_exact_se",
                "dev_approx_se"]
PAIRED_COLUMNS = ["policy_a", "policy_b", "diff_n", "diff_mean", "diff_std", "diff_se",
                  "diff_ci_low", "diff_ci_high", "confidence", "diff_orders"]


def one_point(replications: dict[str, Any], tmp_path: Path, jobs: int = 2,
              per_order: int = 50) -> Path:
    c = campaign_from_dict({
        "name": "one_point", "scenario": "paper", "policies": POLICIES, "seed": SEED,
        "replications_per_order": per_order,
        "overrides": {"timing.horizon_slots": OVERRIDES["timing.horizon_slots"]},
        "grid": {"sensing.p_th": [OVERRIDES["sensing.p_th"]]},
        "replications": {**replications, "keep": "rows"}})  # compared row by row
    store = tmp_path / "one.sqlite"
    rec = run_campaign(c, store, n_jobs=jobs, progress=False)
    assert rec.status == "complete"
    return store


def assert_same(res: aoi_des.SimulationResult, store: Path) -> None:
    # Per replication: the rows the campaign stored are the rows simulate returned.
    camp = replications_frame(store).drop(columns=["point", "sensing.p_th", "engine"])
    sim = res.replications.astype({"policy": str})
    camp = camp.sort_values(["policy", "replication"], ignore_index=True)
    sim = sim.sort_values(["policy", "replication"], ignore_index=True)
    assert list(camp.columns) == list(sim.columns)
    pd.testing.assert_frame_equal(camp, sim, check_dtype=False, check_exact=True)
    # Summaries: identical floats, not approximately equal ones.
    cs = campaign_summary(store).set_index("policy")[STAT_COLUMNS]
    ss = res.summary.set_index("policy")[STAT_COLUMNS]
    pd.testing.assert_frame_equal(cs.astype(object), ss.astype(object), check_exact=True)
    cp = campaign_paired(store)[PAIRED_COLUMNS]
    pd.testing.assert_frame_equal(cp, res.paired[PAIRED_COLUMNS], check_exact=True)


def test_simulate_is_a_one_point_campaign_fixed_count(tmp_path: Path) -> None:
    sc = aoi_des.load_scenario("paper", OVERRIDES)
    res = aoi_des.simulate(sc, POLICIES, replications=400, seed=SEED, n_jobs=1)
    assert_same(res, one_point({"count": 400}, tmp_path))
    assert res.summary.replications.tolist() == [400, 400]


def test_simulate_is_a_one_point_campaign_precision_target(tmp_path: Path) -> None:
    sc = aoi_des.load_scenario("paper", OVERRIDES)
    # The random policy's precision comes from its orders (10 replications each).
    rule = {"relative_half_width": 0.01, "min": 50, "max": 5000, "batch": 50}
    res = aoi_des.simulate(sc, POLICIES, seed=SEED, n_jobs=2, precision=0.01,
                           min_replications=50, max_replications=5000, batch=50,
                           replications_per_order=10)
    assert_same(res, one_point(rule, tmp_path, jobs=1, per_order=10))
    n = int(res.summary.replications.iloc[0])
    assert 50 < n < 5000 and res.summary.target_met.all()  # stopped by the rule, not a bound
    # The stopping point is the first checkpoint whose prefix meets the target.
    r = ReplicationRule(None, 0.01, 50, 5000, 50)
    draws = {p: Rows(SampleEstimator(s["estimator"], s["all_success_total"]),
                     per_order=s.get("replications_per_order"),
                     orders={o.order: o for o in res.orders.get(p, ())},
                     total=x.total_aoi.to_numpy(), log_weight=x.log_weight.to_numpy())
             for p in POLICIES
             for x, s in [(res.replications[res.replications.policy == p],
                           res.metadata["plans"][p]["sampling"])]}

    def at(c: int) -> list[Any]:
        return [Rows(d.estimator, per_order=d.per_order, orders=d.orders, total=d.total[:c],
                     log_weight=d.log_weight[:c]).estimate() for d in draws.values()]

    assert r.replay(n, at) == (True, True, n)
    assert at(n)[1].clusters == -(-n // 10)


class _Sink:
    def __init__(self) -> None:
        self.rows: dict[Any, list[Any]] = {}
        self.stopped: dict[Any, int] = {}

    def reserve(self, jobs: Any, replications: int) -> None:
        self.reserved = replications

    def add(self, job: rp.Job, chunk: Any) -> None:
        self.rows.setdefault(job.key, []).append(chunk)

    def totals(self, job: rp.Job, stop: int) -> np.ndarray:
        return self.samples(job, stop)[0]

    def samples(self, job: rp.Job, stop: int) -> Draws:
        parts = sorted(self.rows.get(job.key, []), key=lambda c: int(c.replication[0]))
        if not parts:
            return Draws(np.zeros(0, np.int64), np.zeros(0))
        return Draws(np.concatenate([c.total_aoi for c in parts])[:stop],
                     np.concatenate([c.log_weight for c in parts])[:stop])

    def finish(self, jobs: Any, replications: int, target_met: bool) -> None:
        for j in jobs:
            self.stopped[j.key] = replications

    def fail(self, job: rp.Job, start: int, stop: int, error: BaseException) -> None:
        raise error

    def batch(self) -> contextlib.AbstractContextManager[None]:
        return contextlib.nullcontext()

    def scorer(self, job: rp.Job) -> None:
        return None


@pytest.mark.parametrize("jobs, chunk_size", [(1, None), (2, None), (2, 7), (1, 1000)])
def test_driver_output_is_independent_of_workers_and_chunks(jobs: int, chunk_size: int | None
                                                            ) -> None:
    sc = aoi_des.load_scenario("paper", OVERRIDES)
    plan = aoi_des.plan(sc, "greedy")
    sink = _Sink()
    with open_backend("loky", jobs) as be:
        rec = rp.run_replications([rp.Job("g", 0, PlanWork.of(plan, "vectorized", "mean"))],
                                  ReplicationRule(1500, None, 1500, 1500, 1500), seed=SEED,
                                  backend=be, sink=sink, chunk_size=chunk_size)
    assert rec.replications_run == 1500 and sink.stopped == {"g": 1500}
    ref = simulate_chunk(plan, SEED, 0, 1500)
    job = rp.Job("g", 0, PlanWork.of(plan, "vectorized", "mean"))
    np.testing.assert_array_equal(sink.totals(job, 1500), ref.total_aoi)
    if chunk_size:
        assert {len(c) for c in sink.rows["g"]} <= {chunk_size, 1500 % chunk_size}


def test_driver_resumes_from_done_indices() -> None:
    sc = aoi_des.load_scenario("paper", OVERRIDES)
    plan = aoi_des.plan(sc, "greedy")
    work = PlanWork.of(plan, "vectorized", "mean")
    first = _Sink()
    with open_backend("loky", 1) as be:
        rp.run_replications([rp.Job("g", 0, work)], ReplicationRule(300, None, 300, 300, 300),
                            seed=SEED, backend=be,
                            sink=first, chunk_size=100)
        # A second run that already holds replications 0..99 and 200..299 only runs 100..199.
        have = first.rows["g"][0], first.rows["g"][2]
        second = _Sink()
        second.rows["g"] = list(have)
        done = set(range(100)) | set(range(200, 300))
        rec = rp.run_replications([rp.Job("g", 0, work, done=done)],
                                  ReplicationRule(300, None, 300, 300, 300), seed=SEED,
                                  backend=be, sink=second, chunk_size=100)
    assert rec.replications_run == 100
    np.testing.assert_array_equal(second.totals(rp.Job("g", 0, work), 300),
                                  first.totals(rp.Job("g", 0, work), 300))


def test_pilot_then_chunks_by_the_sizing_rule() -> None:
    sc = aoi_des.load_scenario("paper", OVERRIDES)
    plan = aoi_des.plan(sc, "greedy")
    sink = _Sink()
    with open_backend("loky", 1) as be:
        rp.run_replications([rp.Job("g", 0, PlanWork.of(plan, "des", "mean"))],
                            ReplicationRule(40, None, 40, 40, 40), seed=SEED, backend=be, sink=sink)
    sizes = [len(c) for c in sorted(sink.rows["g"], key=lambda c: int(c.replication[0]))]
    assert sizes[0] == PILOT["des"] and sum(sizes) == 40

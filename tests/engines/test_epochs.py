"""A pure policy's decisions by history (:mod:`aoi_des.engines.epochs`): they change nothing.

* identity: every closed-loop policy's chunk -- totals, peaks, counters,
  traces, weights under a tilt, with and without a feedback delay, under a
  stochastic link -- is the same with the process's tree of histories as
  without it (every epoch asking the policy), bit for bit, whether the tree
  is empty, filled by the same replications before, or full;
* the walk: a replication whose history was met before asks the policy
  nothing, and one met first adds its decisions to the tree;
* :meth:`~aoi_des.planning.feedback.Knowledge.advance` is :meth:`state`'s
  bookkeeping without the state (what the walk replays).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

import aoi_des
from aoi_des import caches
from aoi_des.engines import epochs
from aoi_des.engines.closed_loop import ClosedLoopWork
from aoi_des.planning.closed_loop import CLOSED_LOOP, make_policy
from aoi_des.planning.designs import build_designs
from aoi_des.planning.feedback import Knowledge, verdict

HISTORIES = "engines.epochs.histories"


def _scenario(delay: int = 0) -> aoi_des.Scenario:
    return aoi_des.load_scenario("paper", {"timing.horizon_slots": 9000, "sensing.p_th": 0.6,
                                           "bs.feedback_delay_slots": delay})


class _Impure:
    """A policy's decisions without its ``history_key``: every epoch asks it."""

    closed_loop = True

    def __init__(self, policy: Any) -> None:
        self.policy, self.name, self.calls = policy, policy.name, 0

    def decide(self, state: Any) -> Any:
        self.calls += 1
        return self.policy.decide(state)


def _rows(res: Any) -> tuple[Any, ...]:
    traces = None if res.traces is None else [(t.events, t.aoi.tobytes()) for t in res.traces]
    return (res.total_aoi.tobytes(), res.task_aoi.tobytes(), res.peak_aoi.tobytes(),
            res.attempted.tobytes(), res.successful.tobytes(), res.delivered.tobytes(),
            res.log_weight.tobytes(), traces)


@pytest.mark.parametrize("delay", [0, 40])
@pytest.mark.parametrize("name", CLOSED_LOOP)
def test_the_tree_changes_no_number(name: str, delay: int) -> None:
    sc = _scenario(delay)
    designs = build_designs(sc)
    dp = aoi_des.plan(sc, "dp") if name == "retry" else None
    pure = ClosedLoopWork(sc, make_policy(name, designs, dp))
    bare = ClosedLoopWork(sc, _Impure(make_policy(name, designs, dp)))
    caches.clear([HISTORIES])
    for start, stop, trace in ((0, 40, False), (20, 60, False), (0, 6, True)):
        assert _rows(pure.run(3, start, stop, trace)) == _rows(bare.run(3, start, stop, trace))
    tilt = pure.tilt(0.5)
    assert _rows(pure.run(5, 0, 30, tilt=tilt)) == _rows(bare.run(5, 0, 30, tilt=tilt))
    fading = pure.for_link("los-nlos")
    assert _rows(fading.run(4, 0, 10)) == _rows(bare.for_link("los-nlos").run(4, 0, 10))


def test_a_history_met_before_asks_the_policy_nothing() -> None:
    sc = _scenario()
    policy = make_policy("max-age", build_designs(sc))
    counted = _Impure(policy)
    counted.history_key = ("counted", *policy.history_key)  # type: ignore[attr-defined]
    work = ClosedLoopWork(sc, counted)
    caches.clear([HISTORIES])
    first = work.run(7, 0, 30)
    asked = counted.calls
    tree = epochs.history_tree(counted, work.shell().scenario)
    assert asked > 0 and tree is not None and tree.root is not None and tree.size == asked
    again = work.run(7, 0, 30)
    assert counted.calls == asked and _rows(again) == _rows(first)
    work.run(7, 30, 60)  # new replications: some histories are new, most are not
    assert asked < counted.calls and tree.size == counted.calls


def test_a_full_tree_grows_no_more_and_changes_nothing(monkeypatch: pytest.MonkeyPatch) -> None:
    sc = _scenario()
    designs = build_designs(sc)
    bare = ClosedLoopWork(sc, _Impure(make_policy("whittle", designs)))
    monkeypatch.setattr(epochs, "NODES_KEPT", 25)
    caches.clear([HISTORIES])
    pure = ClosedLoopWork(sc, make_policy("whittle", designs))
    a = pure.run(2, 0, 40)
    tree = epochs.history_tree(pure.decider, pure.shell().scenario)
    assert tree is not None and tree.size == 25
    assert _rows(a) == _rows(bare.run(2, 0, 40)) == _rows(pure.run(2, 0, 40))
    assert tree.size == 25


def test_another_engine_scenario_goes_without_the_tree() -> None:
    sc = _scenario()
    policy = make_policy("max-gain", build_designs(sc))
    caches.clear([HISTORIES])
    assert epochs.history_tree(policy, sc) is not None
    assert epochs.history_tree(policy, sc.with_overrides({})) is not None  # equal
    assert epochs.history_tree(policy, sc.with_overrides({"bs.feedback_delay_slots": 3})) is None
    assert epochs.history_tree(_Impure(policy), sc) is None


@pytest.mark.parametrize("delay", [0, 7])
def test_advance_is_the_state_without_the_state(delay: int) -> None:
    sc = _scenario(delay)
    a, b = Knowledge(sc), Knowledge(sc)
    rng = np.random.default_rng(1)
    now = 0
    for i in range(12):
        d = now + int(rng.integers(3, 9))
        v = verdict(i, int(rng.integers(sc.n_tasks)), now + 2, d, bool(rng.random() < 0.7))
        for k in (a, b):
            k.deliver(v, 0.8)
        now = d + int(rng.integers(0, 4))
        if i % 3:
            b.advance(now)
            a.state(now, i, np.zeros(3), -1, -1)
        else:
            sa, sb = (k.state(now, i, np.zeros(3), -1, -1) for k in (a, b))
            assert sa._replace(position_m=None) == sb._replace(position_m=None)
    assert a.generation == b.generation and list(a._queue) == list(b._queue)


def test_the_bench_and_the_registry_know_the_tree() -> None:
    from aoi_des.bench.closed_loop import CLOSED_LOOP_CACHES

    assert HISTORIES in CLOSED_LOOP_CACHES and HISTORIES in {c.name for c in caches.caches()}

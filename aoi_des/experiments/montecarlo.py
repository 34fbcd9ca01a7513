"""Monte Carlo simulation of one scenario: plan, replicate, summarize.

:func:`simulate` is a one-point campaign kept in memory: it plans the
scenario with each policy, runs the plans' replications through the one
replication driver (:mod:`aoi_des.experiments.replications`, the same
chunking, stopping rule and statistics as a campaign) and returns a
:class:`SimulationResult` whose tables have the columns of
:mod:`aoi_des.experiments.results`. For the same scenario, policies, seed
and replication rule, ``simulate`` and a one-point campaign give the same
replications, means, intervals and paired differences, bit for bit.

Random streams: replication ``r`` reads the streams of ``(seed, r)``
(:mod:`aoi_des.engines.streams`); the sensing outcomes are common random
numbers across policies, so the paired differences are tight. The
analytical expectations are those of the plan under the paper's mean link;
under the stochastic links the deviations from them measure the effect of
the link model.

References
----------
.. [1] S. Zhang, H. Zhang, L. Song, Z. Han and H. V. Poor, "Sensing and
   Communication Tradeoff Design for AoI Minimization in a Cellular Internet
   of UAVs", eqs. (10)-(11).
"""

from __future__ import annotations

import dataclasses
import numbers
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import pandas as pd

from aoi_des.config.scenario import Scenario
from aoi_des.engines.chunk import (
    ChunkResult,
    check_integer,
    check_link,
    payload,
    resolve_engine,
)
from aoi_des.engines.closed_loop import ClosedLoopWork, check_engine
from aoi_des.engines.pool import DEFAULT_PER_ORDER, OrderPool, Work
from aoi_des.engines.records import OrderInfo, Trace
from aoi_des.errors import SimulationError, choice_error
from aoi_des.experiments import output
from aoi_des.experiments.backends import open_backend
from aoi_des.experiments.closed_loop import CLOSED_LOOP, closed_loop_works
from aoi_des.experiments.estimators import (
    SampleEstimator,
    Sampling,
    sampling_for,
)
from aoi_des.experiments.limits import check_simulation
from aoi_des.experiments.replications import Job, Progress, run_replications
from aoi_des.experiments.results import (
    PAIRED_COLUMNS,
    PolicyDraws,
    PolicySummary,
    Tables,
    expectation,
    paired_difference,
    paired_record,
    paired_rows,
    replications_table,
    summary_row,
    task_summary_rows,
)
from aoi_des.experiments.simresult import SimulationResult
from aoi_des.experiments.sink import MemorySink, SummarySink
from aoi_des.experiments.stats import Replications
from aoi_des.planning.cycle import check_cycle_method
from aoi_des.planning.policies import POLICIES
from aoi_des.planning.policies import plan as make_plan
from aoi_des.planning.randomized import RANDOMIZED
from aoi_des.planning.schedule import Plan

__all__ = ["KEEP", "SimulationResult", "replication_rule", "simulate"]

KEEP = ("rows", "summary")
"""What a run keeps: every replication's row, or only the accumulators of its estimates."""


def _resolve_policies(policy: str | Sequence[str], plans: Mapping[str, Plan] | None
                      ) -> list[str]:
    if isinstance(policy, str):
        names = list(GROUPS.get(policy, [policy]))
    elif isinstance(policy, Sequence) and policy and all(isinstance(p, str) for p in policy):
        names = list(policy)
    else:
        raise SimulationError("policy", policy, "must be a policy name, a list of names or 'all'")
    if len(set(names)) != len(names):
        raise SimulationError("policy", policy, "lists a policy twice")
    for n in names:
        if n not in (*POLICIES, *CLOSED_LOOP) and (plans is None or n not in plans):
            known = [*POLICIES, *CLOSED_LOOP, *(plans or {})]
            raise choice_error(SimulationError, "policy", n, [*dict.fromkeys(known), *GROUPS],
                               "policy")
    return names


GROUPS = {"all": POLICIES, "closed-loop": CLOSED_LOOP}
"""Policy names that stand for several: ``all`` the open-loop plans, ``closed-loop`` the others."""


def replication_rule(replications: Any = None, target_rel_halfwidth: Any = None,
                     min_replications: Any = None, max_replications: Any = None,
                     batch: Any = None, confidence: Any = 0.95) -> Replications:
    """The :class:`~aoi_des.experiments.stats.Replications` rule of ``simulate``'s arguments.

    A fixed count ``replications`` (default 1000) without
    ``target_rel_halfwidth``; otherwise sequential stopping between
    ``min_replications`` (default 100) and ``max_replications`` (default
    100000), judged every ``batch`` replications at least (default
    ``min_replications``). An argument that would have no effect -- a count
    with a precision target, bounds or a batch without one -- is an error.

    Raises
    ------
    SimulationError
        Naming the offending parameter.
    """
    if isinstance(confidence, bool) or not isinstance(confidence, numbers.Real) \
            or not 0.0 < float(confidence) < 1.0:
        raise SimulationError("confidence", confidence, "must be a number in (0, 1)")
    conf = float(confidence)
    if target_rel_halfwidth is None:
        for name, value in (("min_replications", min_replications),
                            ("max_replications", max_replications), ("batch", batch)):
            if value is not None:
                raise SimulationError(name, value, "has no effect without a precision target "
                                      "(`target_rel_halfwidth`)")
        n = check_integer("replications", 1000 if replications is None else replications,
                          minimum=1)
        return Replications(n, None, n, n, n, conf)
    if replications is not None:
        raise SimulationError("replications", replications, "has no effect with a precision "
                              "target (`target_rel_halfwidth`): bound the run with "
                              "`min_replications` and `max_replications`")
    tr = target_rel_halfwidth
    if isinstance(tr, bool) or not isinstance(tr, numbers.Real) or not 0.0 < float(tr) < 1.0:
        raise SimulationError("target_rel_halfwidth", tr, "must be a number in (0, 1)")
    lo = check_integer("min_replications", 100 if min_replications is None else min_replications,
                       minimum=2)
    hi = check_integer("max_replications",
                       100_000 if max_replications is None else max_replications, minimum=lo)
    step = lo if batch is None else check_integer("batch", batch, minimum=1)
    return Replications(None, float(tr), lo, hi, step, conf)


def _works(scenario: Scenario, names: list[str], plans: Mapping[str, Plan] | None, seed: int,
           engine: str, link: str, per_order: int, cycle_method: str | None, backend: Any
           ) -> tuple[dict[str, Plan], dict[str, Work]]:
    """Each policy's plan (a pool's order 0) and worker payload (a pool for a randomized one,
    a :class:`ClosedLoopWork` for a closed-loop one, which has no plan)."""
    chosen: dict[str, Plan] = {}
    works: dict[str, Work] = {}
    closed = [n for n in names if n in CLOSED_LOOP and (plans is None or n not in plans)]
    for name in names:
        if name in closed:
            continue
        if plans is not None and name in plans:
            p = plans[name]
            if p.scenario != scenario:
                raise SimulationError(f"plans[{name!r}]", p.policy,
                                      "was planned for another scenario")
            chosen[name], works[name] = p, payload(p, engine, link)
        elif name in RANDOMIZED:
            pool = OrderPool(scenario, name, seed, per_order, cycle_method, engine, link)
            chosen[name], works[name] = pool.plan(0), pool
        else:
            p = make_plan(scenario, name, cycle_method=cycle_method)
            chosen[name], works[name] = p, payload(p, engine, link)
    dp = chosen.get("dp") if plans is None or "dp" not in plans else None
    loops = closed_loop_works(scenario, closed, dp, cycle_method, backend.map)
    return chosen, {n: loops[n] if n in loops else works[n] for n in names}


def simulate(
    scenario: Scenario,
    policy: str | Sequence[str] = "dp",
    replications: int | None = None,
    seed: int = 0,
    n_jobs: int = -1,
    engine: str = "auto",
    link: str = "mean",
    target_rel_halfwidth: float | None = None,
    min_replications: int | None = None,
    max_replications: int | None = None,
    chunk_size: int | None = None,
    plans: Mapping[str, Plan] | None = None,
    trace: bool = False,
    confidence: float = 0.95,
    batch: int | None = None,
    estimator: str = "auto",
    tilt: float | None = None,
    replications_per_order: int | None = None,
    cycle_method: str | None = None,
    progress: Progress | None = None,
    keep: str = "rows",
) -> SimulationResult:
    """Monte Carlo simulation of the total AoI of one or more policies' plans.

    Parameters
    ----------
    scenario : Scenario
        The scenario to plan and simulate.
    policy : str or list of str
        ``"dp"``, ``"greedy"``, ``"random"``, ``"random-round"`` (open-loop
        plans), the closed-loop policies ``"retry"``, ``"max-age"``,
        ``"max-gain"``, ``"whittle"``, ``"rolling-dp"``
        (:mod:`aoi_des.planning.closed_loop`; SimPy engine, naive estimator,
        no analytical expectation), a list of them, ``"all"`` (the four
        open-loop ones), ``"closed-loop"`` (the five closed-loop ones), or
        keys of ``plans``.
    replications : int, optional
        Number of replications ``>= 1`` (default 1000); not with ``target_rel_halfwidth``.
    seed : int
        Root seed ``>= 0`` of the replication streams and of the randomized
        policies' orders.
    n_jobs : int
        Worker processes (loky); ``-1``: all cores, ``1``: in-process.
    engine : {"auto", "des", "vectorized"}
        See :func:`aoi_des.engines.chunk.resolve_engine`.
    link : {"mean", "los-nlos", "los-nlos-shadowing"}
        BS link model (see :mod:`aoi_des.engines.des`).
    target_rel_halfwidth : float, optional
        Sequential stopping: stop when the CI half-width of every policy's
        mean total AoI is at most this fraction of ``|mean|``, in (0, 1).
    min_replications, max_replications : int, optional
        Bounds of the sequential run, ``2 <= min <= max`` (default 100 and
        100000); only with ``target_rel_halfwidth``.
    chunk_size : int, optional
        Replications per chunk; default from a timed pilot chunk. Results
        do not depend on it.
    plans : mapping of str to Plan, optional
        Precomputed (or synthetic) plans by policy name, used instead of
        planning; they must belong to ``scenario``. A plan given for a
        randomized policy is simulated as it is: one order, no pool.
    trace : bool
        Keep a :class:`~aoi_des.engines.records.Trace` per replication (SimPy
        engine; O(N T) memory each).
    confidence : float
        Two-sided level of the intervals, in (0, 1).
    batch : int, optional
        Least replications between two checkpoints of the sequential rule
        (default ``min_replications``).
    estimator : {"auto", "naive", "importance"}
        Naive sampling, importance sampling of the failed updates (mean
        link), or ``auto``: importance sampling when fewer than 100
        replications with a failed update are expected at the first
        checkpoint (:mod:`aoi_des.experiments.estimators`); naive with
        ``trace``. The summary's ``estimator`` column says which ran.
    tilt : float, optional
        Expected failed updates per replication under the importance
        sampling measure (default 1; :mod:`aoi_des.engines.importance`);
        not with ``estimator="naive"``.
    replications_per_order : int, optional
        A randomized policy (``random``, ``random-round``) runs order
        ``r // replications_per_order`` in replication ``r``, each order
        drawn from the stream of ``(seed, k)`` and planned on the workers;
        its interval is computed from the order means
        (:mod:`aoi_des.engines.pool`). Default 50.
    cycle_method : {"paper", "threshold", "brute-force"}, optional
        One-cycle optimizer of the plans (default the scenario's).
    progress : Progress, optional
        Told of the replications as their chunks complete (``update(n)``)
        and of the run's total (``set_total(n)``), e.g. the command line's
        progress bar; none by default.
    keep : {"rows", "summary"}
        ``"rows"``: every replication's row (the ``replications`` table);
        ``"summary"``: only the accumulators of the estimates
        (:mod:`aoi_des.experiments.summary`), memory independent of the
        replication count; the same summary, task and paired tables (to
        rounding), no ``replications`` table and no traces.

    Returns
    -------
    SimulationResult

    Raises
    ------
    SimulationError
        On a bad argument, with one line naming it and its value.
    """
    seed = check_integer("seed", seed, minimum=0)
    link = check_link(link)
    eng = resolve_engine(engine, link, bool(trace))
    rule = replication_rule(replications, target_rel_halfwidth, min_replications,
                            max_replications, batch, confidence)
    if chunk_size is not None:
        chunk_size = check_integer("chunk_size", chunk_size, minimum=1)
    n_jobs = check_integer("n_jobs", n_jobs)
    names = _resolve_policies(policy, plans)
    per_order = DEFAULT_PER_ORDER if replications_per_order is None else check_integer(
        "replications_per_order", replications_per_order, minimum=1)
    if cycle_method is not None:
        check_cycle_method(cycle_method)
    if tilt is not None and estimator == "naive":
        raise SimulationError("tilt", tilt, "has no effect with the naive estimator")
    if keep not in KEEP:
        raise choice_error(SimulationError, "keep", keep, KEEP, "choice")
    if trace and keep == "summary":
        raise SimulationError("keep", keep, "traces are per replication: use keep='rows'")
    if trace and estimator == "importance":
        raise SimulationError("estimator", estimator, "traces show sample paths of the real "
                              "measure: use the naive estimator with `trace`")
    for n in names:
        if n in CLOSED_LOOP and (plans is None or n not in plans):
            check_engine(engine, n)
    check_simulation(scenario, [n for n in names if not plans or n not in plans],
                     int(rule.max if rule.sequential else rule.count or 0),
                     "max_replications" if rule.sequential else "replications")
    with open_backend("loky", n_jobs) as be:
        t_plan = time.perf_counter()
        chosen, works = _works(scenario, names, plans, seed, eng, link, per_order, cycle_method,
                               be)
        planning_s = time.perf_counter() - t_plan
        t_start = time.perf_counter()
        sampling = sampling_for(works, "naive" if trace else estimator, link,
                                rule.first_checkpoint(), rule.confidence, tilt)
        jobs = [Job(name, 0, w, estimator=sampling[name].estimator, tilt=sampling[name].tilt)
                for name, w in works.items()]
        summary = SummarySink({n: s.task_baselines for n, s in sampling.items()}) \
            if keep == "summary" else None
        if summary is not None and link != "mean":  # the link effect's pairs, in the same run
            jobs += [Job(("mean link", n), 0, _mean_link_work(w), judged=False, link="mean",
                         engine="vectorized") for n, w in works.items()]
        sink = summary or MemorySink()
        run_replications(jobs, rule, seed=seed, link=link, engine=eng, backend=be, sink=sink,
                         chunk_size=chunk_size, trace=bool(trace), progress=progress)
        if isinstance(sink, MemorySink):
            results = {name: sink.result(name) for name in works}
            effect = None if link == "mean" else _link_effect(works, results, sink, seed, be)
    closed = [n for n, w in works.items() if isinstance(w, ClosedLoopWork)]
    label = eng if not closed or eng == "des" else \
        ("des" if len(closed) == len(works) else f"{eng} (plans), des (closed-loop)")
    run = _Run(scenario, chosen, works, sampling, rule, seed, label, link)
    elapsed = time.perf_counter() - t_start
    if isinstance(sink, SummarySink):
        res = run.summary_result(sink, elapsed, planning_s)
        effect = None if link == "mean" else _summary_link_effect(works, sink)
    else:
        res = run.result(results, sink, bool(trace), elapsed, planning_s)
    return res if effect is None else dataclasses.replace(res, link_effect=effect)


def _link_effect(works: dict[str, Work], results: dict[str, ChunkResult], sink: MemorySink,
                 seed: int, backend: Any) -> pd.DataFrame:
    """The stochastic link's effect per policy: paired against the mean link (CRN).

    The mean-link replications are the same indices (and orders), naive
    sampling, with the vectorized engine: their sensing outcomes are those
    of the stochastic run wherever its delays leave the same cycles attempted.
    """
    ref = MemorySink()
    naive = SampleEstimator("naive", None)
    rows = []
    for name, work in works.items():
        job = Job(name, 0, _mean_link_work(work))
        n = sink.stopped[name][0]
        run_replications([job], Replications(n, None, n, n, n), seed=seed, link="mean",
                         engine="vectorized", backend=backend, sink=ref)
        m, r = ref.result(name), results[name]
        per = job.per_order
        a = PolicyDraws(naive, r.total_aoi, r.log_weight, per_order=per,
                        orders=_by_order(r.orders))
        b = PolicyDraws(naive, m.total_aoi, m.log_weight, per_order=per,
                        orders=_by_order(m.orders))
        rows.append(_link_row(name, paired_difference(a, b), b.estimate().mean))
    return pd.DataFrame(rows)


def _summary_link_effect(works: dict[str, Work], sink: SummarySink) -> pd.DataFrame:
    """:func:`_link_effect` from the pairs accumulated against the mean-link jobs."""
    naive = SampleEstimator("naive", None)
    rows = []
    for name, work in works.items():
        per = work.per_order if isinstance(work, OrderPool) else None
        ref = ("mean link", name)
        a = PolicySummary(naive, sink.summaries[name], per_order=per, pairs=sink.pairs_of(name))
        b = PolicySummary(naive, sink.summaries[ref], per_order=per)
        rows.append(_link_row(name, a.difference(b, ref), b.estimate().mean))
    return pd.DataFrame(rows)


def _link_row(name: str, d: Any, base: float) -> dict[str, Any]:
    return {"policy": name, "mean_link_mean": base, **paired_record(d),
            "diff_percent": 100 * d.mean / base, "diff_ci_low_percent": 100 * d.ci_low / base,
            "diff_ci_high_percent": 100 * d.ci_high / base}


def _mean_link_work(work: Work) -> Work:
    """The same plan (or orders) under the mean link, for the vectorized engine."""
    if isinstance(work, OrderPool):
        return work.for_engine("vectorized", "mean")
    return work if isinstance(work, ClosedLoopWork) \
        else payload(_plan_of(work), "vectorized", "mean")


def _plan_of(work: Work) -> Plan:
    if not isinstance(work, Plan):
        raise SimulationError("plans", type(work).__name__, "the link effect needs the plans")
    return work


def _by_order(orders: Sequence[OrderInfo] | None) -> dict[int, OrderInfo] | None:
    return None if orders is None else {o.order: o for o in orders}


@dataclass(frozen=True)
class _Run:
    """What a ``simulate`` call ran: enough to build its tables and metadata."""

    scenario: Scenario
    plans: dict[str, Plan]
    works: dict[str, Work]
    sampling: dict[Any, Sampling]
    rule: Replications
    seed: int
    engine: str
    link: str

    def draws(self, name: str, r: ChunkResult) -> PolicyDraws:
        s = self.sampling[name]
        return PolicyDraws(s.estimator, r.total_aoi, r.log_weight, r.task_aoi,
                           s.task_baselines, s.per_order, _by_order(r.orders))

    def result(self, results: dict[str, ChunkResult], sink: MemorySink, trace: bool,
               runtime_s: float, planning_s: float) -> SimulationResult:
        draws: dict[str, Tables] = {n: self.draws(n, r) for n, r in results.items()}
        traces = {n: r.traces or () for n, r in results.items()} if trace else None
        orders = {n: r.orders for n, r in results.items() if r.orders is not None}
        per_order = {n: s.per_order for n, s in self.sampling.items()}
        table = replications_table(results, self.scenario.task_names, per_order)
        return self.tables(draws, sink.stopped, table, traces, orders, runtime_s, planning_s)

    def summary_result(self, sink: SummarySink, runtime_s: float, planning_s: float
                       ) -> SimulationResult:
        draws: dict[str, Tables] = {}
        for n in self.works:
            s = self.sampling[n]
            draws[n] = PolicySummary(s.estimator, sink.summaries[n], s.task_baselines,
                                     s.per_order, sink.orders.get(n), sink.pairs_of(n))
        orders = {n: tuple(o[k] for k in sorted(o)) for n, o in sink.orders.items()
                  if n in self.works}
        res = self.tables(draws, sink.stopped, replications_table({}, self.scenario.task_names),
                          None, orders, runtime_s, planning_s)
        return dataclasses.replace(res, keep="summary")

    def tables(self, draws: dict[str, Tables], stopped: Mapping[Any, tuple[int, bool]],
               table: pd.DataFrame, traces: dict[str, tuple[Trace, ...]] | None,
               orders: dict[str, tuple[OrderInfo, ...]], runtime_s: float, planning_s: float
               ) -> SimulationResult:
        expected = {n: None if draws[n].pooled or n not in self.plans
                    else expectation(self.plans[n]) for n in draws}
        summary = pd.DataFrame([summary_row(n, d, expected[n], stopped[n][1])
                                for n, d in draws.items()])
        names = self.scenario.task_names
        task_summary = pd.DataFrame([row for n, d in draws.items()
                                     for row in task_summary_rows(n, d, names, expected[n])])
        paired = pd.DataFrame(paired_rows(draws), columns=PAIRED_COLUMNS)
        meta = output.run_metadata(
            self.scenario, seed=self.seed, engine=self.engine, link=self.link,
            policies=list(self.works), replications=self.rule.record(),
            plans={n: self._plan_record(n, orders.get(n)) for n in self.works})
        return SimulationResult(table, summary, task_summary, paired, self.plans, self.seed,
                                self.engine, self.link, self.rule, traces, runtime_s,
                                planning_s, meta, orders=orders)

    def _plan_record(self, name: str, orders: tuple[OrderInfo, ...] | None) -> dict[str, Any]:
        w = self.works[name]
        if isinstance(w, ClosedLoopWork):
            return {"policy": name, "closed_loop": True, "engine": "des",
                    "design_time_s": w.design_time_s,
                    "sampling": self.sampling[name].record()}
        p = self.plans[name]
        rec: dict[str, Any] = {"policy": p.policy, "seed": p.seed, "cycles": len(p),
                               "sampling": self.sampling[name].record()}
        if orders is not None:
            rec.update(orders=len(orders), order_tasks=[list(o.tasks) for o in orders])
        return rec

"""Executing a campaign into its store.

:func:`run_campaign` resolves every point's scenario (a point that fails
validation is recorded as failed, the others go on), plans each
(point, policy) once -- in parallel over points, on the same backend, with
the planning function of ``simulate``
(:func:`~aoi_des.experiments.run.works.plan_works`) -- and runs the
replications through the one replication driver
(:func:`~aoi_des.experiments.run.driver.run_replications`) on loky worker processes or a
Dask cluster, into a :class:`~aoi_des.experiments.run.sinks.StoreSink`. Each chunk is
committed to the store as it arrives (with the others that completed at the same time,
when the store keeps summaries). A rerun against the same store runs only what is
missing and ends with the same rows as an uninterrupted run: replication ``r``'s random
streams derive from ``(seed, r)`` only, and the stopping rule is judged on the stored
prefix ``0..c-1`` at the checkpoints of
:class:`~aoi_des.experiments.stats.stopping.ReplicationRule`, the policies of a point
together.

Reading a store back (status, summary, paired differences, export) is in
:mod:`aoi_des.experiments.tables.reports`.
"""

from __future__ import annotations

import json
import sqlite3
import sys
import time
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from aoi_des.config.scenario import Scenario
from aoi_des.engines.kinds import KINDS
from aoi_des.engines.work import SamplingBasis, Work
from aoi_des.errors import CampaignError, SimulationError, StoreError, check_path
from aoi_des.experiments.provenance import now
from aoi_des.experiments.run.backends import Backend, open_backend, resolve_jobs
from aoi_des.experiments.run.driver import (
    Job,
    ProgressBar,
    error_text,
    point_jobs,
    run_replications,
)
from aoi_des.experiments.run.sinks import StoreSink
from aoi_des.experiments.run.works import planned_or_error, planning
from aoi_des.experiments.stats.accumulators import job_summary
from aoi_des.experiments.stats.estimators import Sampling, sampling_for, sampling_target
from aoi_des.experiments.store.file import check_file
from aoi_des.experiments.store.store import CampaignStore, open_for_run, unreadable
from aoi_des.experiments.study.campaign import Campaign, Growth, load_campaign
from aoi_des.experiments.study.limits import check_campaign, check_plan, check_summary_store
from aoi_des.experiments.study.options import RunOptions
from aoi_des.planning.transmission_cache import TransmissionCache, sharing_key

__all__ = ["RunRecord", "run_campaign"]


# ---------------------------------------------------------------------------
# planning (a worker task: module level, pickled by reference)
# ---------------------------------------------------------------------------
PointPlans = list[tuple[str, Work | None, dict[str, Any] | None, str | None, dict[int, bytes],
                        SamplingBasis | None]]
"""Per policy of a point: (policy, work, its description for the store, error, the payloads
encoded for the store, its sampling basis), made on the worker."""


def _plan_points(group: Sequence[tuple[int, Scenario, Sequence[str]]], options: RunOptions,
                 n_orders: int, first_checkpoint: int) -> list[tuple[int, PointPlans]]:
    """Plan every policy of some points on a worker: what their chunks will run.

    The points of a group differ at most in their horizon (:func:`_planning_groups`),
    so they share one :class:`~aoi_des.planning.transmission_cache.TransmissionCache`:
    the flights, flight times and sensing geometry of one horizon serve the
    others (the plans are those of a fresh cache per point). A randomized
    policy's first ``n_orders`` orders are planned with its point. Each work's
    :meth:`~aoi_des.engines.work.Work.basis` for the estimator's choice (its
    all-success run and tilt, at ``first_checkpoint``) is computed here too,
    where the engine's kernels are loaded already, rather than by the parent
    between the planning and the first chunks.
    """
    cache = TransmissionCache()
    target = sampling_target(options.tilt)
    out = []
    for point, scenario, policies in group:
        plans: PointPlans = []
        for policy, got in planned_or_error(scenario, policies, options, orders_ahead=n_orders,
                                            cache=cache).items():
            if isinstance(got, BaseException):  # one bad policy never stops the others
                plans.append((policy, None, None, error_text(got), {}, None))
                continue
            try:
                plans.append((policy, got, got.describe(), None, got.encode(),
                               got.basis(target, first_checkpoint)))
            except Exception as e:
                plans.append((policy, None, None, error_text(e), {}, None))
        out.append((point, plans))
    return out


def _planning_groups(todo: Mapping[int, list[str]], scenarios: Mapping[int, Scenario],
                     workers: int) -> list[list[tuple[int, Scenario, list[str]]]]:
    """The planning tasks: points whose scenarios differ at most in the horizon, together.

    Such points share their planning caches (:func:`_plan_points`): 78
    atlas points planned in 30% less time grouped than alone. A group is cut
    into pieces of at most ``ceil(points / (4 workers))`` points, so that a
    campaign along T alone (one scenario at several horizons) still keeps
    every worker busy.
    """
    cap = max(1, -(-len(todo) // (4 * max(1, workers))))
    groups: dict[Any, list[tuple[int, Scenario, list[str]]]] = {}
    for i, pols in todo.items():
        groups.setdefault(sharing_key(scenarios[i]), []).append((i, scenarios[i], pols))
    return [g[j:j + cap] for g in groups.values() for j in range(0, len(g), cap)]


def _decoded(options: RunOptions, scenario: Scenario, policy: str, blobs: dict[int, bytes]
             ) -> Work | None:
    """The work of stored payloads; None when they cannot serve (plan again)."""
    try:
        return KINDS[policy].decode(policy, blobs, planning(scenario, options, [policy]))
    except SimulationError:  # a store continued with --force by another code version
        return None


# ---------------------------------------------------------------------------
# progress
# ---------------------------------------------------------------------------
def _want_progress(progress: bool | None) -> bool:
    if progress is not None:
        return bool(progress)
    try:
        return sys.stderr.isatty()
    except (AttributeError, ValueError):
        return False


# ---------------------------------------------------------------------------
# the run
# ---------------------------------------------------------------------------
@dataclass
class RunRecord:
    """What one :func:`run_campaign` call did (also stored in ``runs.record``).

    Attributes
    ----------
    campaign_id : str
        ``name-<12 hex digits of the definition hash>``.
    status : str
        ``complete`` (every point and policy done), ``partial`` (some failed),
        ``interrupted`` or ``error``.
    points_done, points_failed : int
        Points whose every policy is done / with a failed policy or scenario.
    replications_run : int
        Replications simulated and stored by this call.
    replications_stored : int
        Rows in the store at the end.
    wall_time_s : float
        Wall-clock duration of the call [s].
    failures : list of dict
        ``{"point", "policy", "error"}`` of every failed (point, policy).
    grown : list of str
        What this call grew the store's campaign by (empty: the same
        campaign), e.g. ``"replications count = 500 -> count = 1000"``.
    """

    campaign_id: str
    campaign_name: str
    store: str
    run: int
    status: str
    backend: str
    n_jobs: int
    points_total: int
    points_done: int = 0
    points_failed: int = 0
    pairs_total: int = 0
    pairs_done: int = 0
    pairs_failed: int = 0
    replications_run: int = 0
    replications_stored: int = 0
    planning_time_s: float = 0.0
    wall_time_s: float = 0.0
    started_at: str = ""
    ended_at: str = ""
    failures: list[dict[str, Any]] = field(default_factory=list)
    grown: list[str] = field(default_factory=list)

    def to_dict(self) -> dict[str, Any]:
        """The record as a plain dict (JSON)."""
        return asdict(self)


def run_campaign(
    campaign: Campaign | str | Path,
    store_path: str | Path,
    n_jobs: int | None = None,
    backend: str = "loky",
    scheduler_address: str | None = None,
    progress: bool | None = None,
    force: bool = False,
) -> RunRecord:
    """Run (or resume) a campaign into a store.

    Parameters
    ----------
    campaign : Campaign, str or Path
        A loaded campaign, or a path / bundled name for :func:`load_campaign`.
    store_path : str or Path
        SQLite file; created when missing, resumed when it holds this campaign.
    n_jobs : int, optional
        Worker processes for loky (default: all cores); for Dask the size of
        the local cluster (ignored with ``scheduler_address``).
    backend : {"loky", "dask"}
    scheduler_address : str, optional
        ``tcp://host:port`` of a running Dask scheduler (backend ``dask``).
    progress : bool, optional
        tqdm progress bars; default: on when stderr is a terminal.
    force : bool
        Continue a store written by another code version.

    Returns
    -------
    RunRecord

    Raises
    ------
    FieldError
        Bad arguments, a store that cannot be used, an unreachable or
        mismatched Dask cluster. Failures of single points are recorded,
        not raised.
    """
    if not isinstance(campaign, Campaign):
        check_path(CampaignError, "campaign", campaign)
        campaign = load_campaign(campaign)
    check_path(StoreError, "store_path", store_path)
    t_start = time.perf_counter()

    # An existing store is checked and claimed before a cluster is started;
    # a new one is created only once the backend is up (a bad scheduler
    # leaves no file).
    path = Path(store_path)
    kind = check_file(path)
    scenarios = _check_resources(campaign, path)

    grown: list[str] = []

    def grow(old: Mapping[str, Any], points: list[dict[str, Any]], name: str | None
             ) -> Growth:
        try:
            g = campaign.growth_from(old, points, scenarios)
        except CampaignError as e:  # the store is the argument: name it, and the key
            raise StoreError("store", str(store_path), f"holds campaign {name!r}, which this "
                             f"definition cannot grow: {e}") from None
        grown.extend(g.changes)
        return g

    def open_() -> CampaignStore:
        return open_for_run(store_path, name=campaign.name, source=campaign.source,
                            text=campaign.text, definition_hash=campaign.definition_hash,
                            definition=campaign.definition(), seed=campaign.seed, force=force,
                            grow=grow)

    if campaign.keep == "summary":
        check_summary_store(path, resolve_jobs(-1 if n_jobs is None else n_jobs)
                            if backend == "loky" else 1, "replications.keep", "summary")
    store = open_() if kind != "missing" else None
    rec = RunRecord(campaign.id, campaign.name, str(store_path), 0, "error", backend,
                    n_jobs or 0, len(campaign.points), pairs_total=campaign.n_pairs,
                    started_at=now())
    status, done = "error", False
    try:
        with open_backend(backend, -1 if n_jobs is None else n_jobs, scheduler_address) as be:
            if store is None:
                store = open_()
            rec.backend, rec.n_jobs, rec.grown = backend, be.workers, grown
            store.insert_points(
                [{"point": p.index, "origin": p.origin, "overrides": p.overrides,
                  "grid": p.grid} for p in campaign.points], campaign.policies)
            rec.run = store.begin_run(backend, be.workers, force)
            _execute(campaign, store, be, rec, _want_progress(progress), scenarios)
            status = "ok"  # complete or partial, decided from the store
        done = True
    except KeyboardInterrupt:  # Ctrl-C, and SIGTERM in the CLI
        status = "interrupted"
        raise
    except (sqlite3.Error, json.JSONDecodeError) as e:
        raise unreadable(path, e) from None
    finally:
        if store is not None:
            _close(store, rec, status, t_start, raise_errors=done)
    return rec


def _check_resources(campaign: Campaign, path: Path) -> dict[int, Scenario]:
    """Refuse, before any work, a campaign that would not fit in memory or on disk.

    Returns the points' valid scenarios (built once: validating a scenario
    searches its envelope for the best SNR, which the scenario then carries
    to the workers). Built in this process: built on the two loky workers
    instead, the 3000 points of the claims atlas took longer (16 s against
    11 s, the workers' start and the transfers included).
    """
    built: dict[int, Scenario] = {}
    for p in campaign.points:
        try:
            built[p.index] = campaign.scenario_for(p)
        except Exception:  # recorded as a failed point by the run
            continue
    scenarios = list(built.values())
    rule = campaign.rule
    if campaign.keep == "summary":  # memory and store independent of the replication count
        for sc in scenarios:
            check_plan(sc, campaign.policies)
        return built
    check_campaign(path, scenarios, campaign.policies, rule.most,
                   "replications.max" if rule.sequential else "replications.count")
    return built


def _close(store: CampaignStore, rec: RunRecord, status: str, t_start: float,
           raise_errors: bool) -> None:
    """Record the run's end (releasing its claim) and close the store.

    ``raise_errors``: the run ended normally, so a store that cannot be
    read at the end is the error to report; otherwise the first error wins.
    """
    try:
        rec.run = rec.run or store.run
        _finish(store, rec, status, t_start)
    except (sqlite3.Error, json.JSONDecodeError) as e:
        if raise_errors:
            raise unreadable(store.path, e) from None
    finally:
        store.close()


def _finish(store: CampaignStore, rec: RunRecord, status: str, t_start: float) -> None:
    plans = store.plans()
    if status == "ok":
        status = "complete" if all(p.status == "done" for p in plans) else "partial"
    rec.status = status
    rec.pairs_done = sum(p.status == "done" for p in plans)
    rec.pairs_failed = sum(p.status == "failed" for p in plans)
    done_pts = {p.point for p in plans} - {p.point for p in plans if p.status != "done"}
    failed_pts = {p.point for p in plans if p.status == "failed"}
    rec.points_done, rec.points_failed = len(done_pts), len(failed_pts)
    rec.failures = [{"point": p.point, "policy": p.policy, "error": p.error}
                    for p in plans if p.status == "failed"]
    rec.replications_stored = store.count()
    rec.wall_time_s = time.perf_counter() - t_start
    rec.ended_at = now()
    if rec.run:
        store.end_run(rec.run, status, rec.replications_run, rec.to_dict())


def _scenarios(campaign: Campaign, store: CampaignStore, todo: list[int],
               built: dict[int, Scenario]) -> dict[int, Scenario]:
    """The scenarios of the points still to do (``built``: those already made);
    per-point errors are recorded."""
    stored = {p["point"]: p for p in store.points()}
    out: dict[int, Scenario] = {}
    with store.batch():  # one commit for the points' scenarios
        for i in todo:
            try:
                sc = built[i] if i in built else campaign.scenario_for(campaign.points[i])
            except Exception as e:  # one bad point never stops the others
                store.set_point(i, "failed", error=error_text(e))
                continue
            out[i] = sc
            if stored[i]["status"] != "ok":
                store.set_point(i, "ok", error=None, scenario=sc.to_dict())
    return out


def _orders_to_plan(campaign: Campaign) -> int:
    """Orders of a randomized policy planned with its point: those of the first checkpoint."""
    first = campaign.rule.first_checkpoint()
    return max(1, -(-first // campaign.options.replications_per_order))


Key = tuple[int, str]


def _plan_all(campaign: Campaign, store: CampaignStore, be: Backend, keys: list[Key],
              scenarios: dict[int, Scenario], show: bool
              ) -> tuple[dict[Key, Work], dict[Key, dict[str, Any]], dict[Key, SamplingBasis]]:
    """The works of every pending (point, policy): read from the store when a
    previous run planned them, else planned on the backend (one task per group
    of points) and stored. Failures are recorded.

    Returns the works, their stored descriptions and the sampling bases of
    those planned here.
    """
    rows = {(p.point, p.policy): p for p in store.plans()}
    works: dict[Key, Work] = {}
    summaries: dict[Key, dict[str, Any]] = {}
    bases: dict[Key, SamplingBasis] = {}
    for key in keys:
        row = rows[key]
        if row.status != "planned" or row.plan is None:
            continue
        w = _decoded(campaign.options, scenarios[key[0]], key[1], store.payloads(*key))
        if w is not None:
            works[key] = w
            summaries[key] = {k: v for k, v in row.plan.items() if k != "sampling"}
    todo: dict[int, list[str]] = {}
    for key in keys:
        if key not in works:
            todo.setdefault(key[0], []).append(key[1])
    bar = ProgressBar(show, "planning", len(todo), unit="point")
    n_orders = _orders_to_plan(campaign)
    try:
        groups = _planning_groups(todo, scenarios, be.workers)
        # The costliest first (planning grows with the horizon and the policies), so
        # that the tasks that end the planning are short ones and no worker waits long.
        groups.sort(key=lambda g: -sum(sc.horizon_slots * len(pols) for _, sc, pols in g))
        tasks = [(group, campaign.options, n_orders, campaign.rule.first_checkpoint())
                 for group in groups]
        for group in be.map(_plan_points, tasks):
            with store.batch():  # one transaction per task: a "planned" row has its payloads
                for point, results in group:
                    bar.update(1)
                    for policy, work, summary, err, blobs, basis in results:
                        if err is not None or work is None or summary is None:
                            store.set_plan(point, policy, "failed",
                                           error=f"planning failed: {err}")
                            continue
                        store.set_payloads(point, policy, blobs)
                        summary = dict(summary)
                        store.set_plan(point, policy, "planned",
                                       expected_exact=summary.pop("expected_exact"),
                                       expected_approx=summary.pop("expected_approx"),
                                       plan=summary)
                        works[(point, policy)] = work
                        summaries[(point, policy)] = summary
                        if basis is not None:
                            bases[(point, policy)] = basis
    finally:
        bar.close()
    return works, summaries, bases


def _jobs(campaign: Campaign, store: CampaignStore, works: dict[Key, Work],
          summaries: dict[Key, dict[str, Any]], bases: Mapping[Key, SamplingBasis]
          ) -> tuple[list[Job], dict[Key, Any]]:
    """The driver's jobs, with each point's sampling (estimator, tilt) chosen and stored,
    and each job's per-task all-success totals (for its accumulators); ``bases``: the
    sampling bases computed with the plans."""
    by_point: dict[int, dict[str, Work]] = {}
    for (point, policy), w in sorted(works.items()):
        by_point.setdefault(point, {})[policy] = w
    rule, options = campaign.rule, campaign.options
    runs = store.done_runs()
    drawn = _drawn_estimators(store, runs)
    jobs: list[Job] = []
    baselines: dict[Key, Any] = {}
    with store.batch():  # bookkeeping of every job: one commit
        for point, ws in by_point.items():
            sampling: dict[str, Sampling] = sampling_for(
                ws, drawn.get(point, options.estimator), rule.first_checkpoint(),
                rule.confidence, options.tilt,
                {p: bases[(point, p)] for p in ws if (point, p) in bases})
            for policy, s in sampling.items():
                store.set_plan(point, policy, "planned",
                               plan={**summaries[(point, policy)], "sampling": s.record()})
                baselines[(point, policy)] = s.task_baselines
            jobs += point_jobs(point, ws, sampling,
                               {p: runs.get((point, p), ()) for p in ws})
    return jobs, baselines


def _drawn_estimators(store: CampaignStore, runs: Mapping[Key, Any]) -> dict[int, str]:
    """Per point with stored replications, the estimator they were drawn with.

    A point's policies share one estimator (their paired differences need
    it). ``auto`` chooses it from the expected failures at the first
    checkpoint of the policies being planned, so a run that resumes some of
    a point's policies (or grows the point by a policy or a count) keeps the
    estimator of the replications already stored rather than choosing
    again from fewer policies or another checkpoint.
    """
    out: dict[int, str] = {}
    for p in store.plans():
        name = ((p.plan or {}).get("sampling") or {}).get("estimator")
        if name and runs.get((p.point, p.policy)):
            out.setdefault(p.point, str(name))
    return out


def _replay_for_pairs(campaign: Campaign, store: CampaignStore, be: Backend, jobs: list[Job],
                      scenarios: Mapping[int, Scenario]
                      ) -> dict[int, list[tuple[str, int | None, Any]]]:
    """The scores that pairs with a new policy need from replications stored without them.

    In summary mode a store keeps no scores once a point's pairs are folded.
    When a grown campaign adds a policy to a point whose other policies hold
    replications, the pairs of the new policy with them need those
    replications' scores again: they are computed anew (replication ``r``
    depends on ``(seed, r)`` only, so they are the scores that were
    accumulated) and stored as waiting scores, which the sink folds as the
    new policy's chunks arrive. Returns, per point, the stored policies
    without a job of their own (they join the pairing as members: policy,
    replications per order, the runs they hold).
    """
    job_keys = {j.key for j in jobs}
    points = {int(j.key[0]) for j in jobs}  # type: ignore[index]
    runs = store.done_runs()
    rows = {(p.point, p.policy): p for p in store.plans()}
    members: dict[int, list[tuple[str, int | None, Any]]] = {}
    tasks = []
    for point in sorted(points):
        progress = store.accumulators.pair_progress(point)
        waiting = {(pol, a): (a + len(y)) for pol, a, _, y in store.accumulators.pending(point)}
        stored = [pol for pol in campaign.policies if runs.get((point, pol))]
        for pol in stored:
            end = _prefix_end(runs[(point, pol)])
            others = [q for q in campaign.policies if q != pol and (point, q) in rows]
            starts = [progress.get(_ordered(campaign, pol, q), 0) for q in others]
            start = min(starts, default=end)
            if start >= end or _covered(waiting, pol, start, end):
                continue
            row = rows[(point, pol)]
            work = _decoded(campaign.options, scenarios[point], pol,
                            store.payloads(point, pol)) if point in scenarios else None
            sampling = (row.plan or {}).get("sampling") or {}
            if work is None or not sampling:
                continue  # the pair keeps what was folded before (the sink cuts it)
            s = sampling_for({pol: work}, str(sampling["estimator"]),
                             campaign.rule.first_checkpoint(), campaign.rule.confidence,
                             campaign.options.tilt)[pol]
            tasks += [(point, pol, work, s, a, min(end, a + REPLAY_CHUNK))
                      for a in range(start, end, REPLAY_CHUNK)]
            if (point, pol) not in job_keys:
                members.setdefault(point, []).append((pol, work.per_order, runs[(point, pol)]))
    results = be.map(_replay_chunk, [(point, pol, work, s, a, b, campaign.seed)
                                     for point, pol, work, s, a, b in tasks])
    for point, pol, a, y, shift in results:  # each chunk's scores, one transaction each
        store.accumulators.wait(point, pol, a, y, shift)
    return members


#: Replications per chunk of a replay of stored replications for new pairs.
REPLAY_CHUNK = 50_000


def _replay_chunk(point: int, policy: str, work: Work, sampling: Sampling, start: int,
                  stop: int, seed: int) -> tuple[int, str, int, Any, float]:
    """Worker task: the scores of replications ``start..stop-1`` of a stored policy."""
    chunk = work.run(seed, start, stop, False, sampling.tilt)
    summary, y = job_summary(chunk, sampling.estimator, sampling.task_baselines,
                             work.per_order)
    return point, policy, start, y, summary.total.shift


def _prefix_end(runs: Sequence[tuple[int, int]]) -> int:
    return runs[0][1] if runs and runs[0][0] == 0 else 0


def _ordered(campaign: Campaign, a: str, b: str) -> tuple[str, str]:
    """A pair of policies in the campaign's order (``a`` before ``b``)."""
    order = {p: i for i, p in enumerate(campaign.policies)}
    return (a, b) if order[a] < order[b] else (b, a)


def _covered(waiting: Mapping[tuple[str, int], int], policy: str, start: int, end: int
             ) -> bool:
    """Whether waiting scores of ``policy`` cover ``start..end-1``."""
    at = start
    while at < end:
        nxt = next((b for (p, a), b in waiting.items() if p == policy and a <= at < b), None)
        if nxt is None:
            return False
        at = nxt
    return True


def _execute(campaign: Campaign, store: CampaignStore, be: Backend, rec: RunRecord,
             show: bool, built: dict[int, Scenario]) -> None:
    rows = {(p.point, p.policy): p for p in store.plans()}
    todo = sorted({k[0] for k, p in rows.items() if p.status != "done"})
    scenarios = _scenarios(campaign, store, todo, built)
    keys = [(i, pol) for i in todo if i in scenarios for pol in campaign.policies
            if rows[(i, pol)].status != "done"]
    if not keys:
        return
    t0 = time.perf_counter()
    works, summaries, bases = _plan_all(campaign, store, be, keys, scenarios, show)
    rec.planning_time_s = time.perf_counter() - t0
    jobs, task_baselines = _jobs(campaign, store, works, summaries, bases)
    members = _replay_for_pairs(campaign, store, be, jobs, scenarios) \
        if campaign.keep == "summary" else {}
    sink = StoreSink(store, campaign.keep, campaign.policies, task_baselines, members)
    bar = ProgressBar(show, "replications", 0)
    try:
        out = run_replications(jobs, campaign.rule, seed=campaign.seed, backend=be, sink=sink,
                               progress=bar)
    finally:
        bar.close()
    rec.replications_run += out.replications_run

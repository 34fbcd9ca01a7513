"""Executing a campaign into its store, and reading the results back.

:func:`run_campaign` resolves every point's scenario (a point that fails
validation is recorded as failed, the others go on), plans each
(point, policy) once -- in parallel over points -- and dispatches chunks of
replications to joblib workers (loky processes by default, or a Dask
cluster with ``backend="dask"``). Each chunk is committed to the store as
it arrives, one transaction per chunk. A rerun against the same store runs
only what is missing and ends with the same rows as an uninterrupted run:
replication r's random streams derive from ``(seed, r)`` only, and the
sequential stopping rule is judged on the stored prefix 0..c-1 at fixed
checkpoints c (:class:`~aoi_des.campaign.Replications`).

:func:`campaign_status`, :func:`campaign_summary` and :func:`export` read a
store (they work while a run is writing it: WAL mode).
"""

from __future__ import annotations

import contextlib
import logging
import math
import sys
import time
import traceback
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from aoi_des.experiments.campaign import Campaign, Replications, load_campaign
from aoi_des.errors import AoiDesError
from aoi_des.experiments.store import CampaignStore, code_versions, open_for_run, open_store

BACKENDS = ("loky", "dask")
#: Chunk durations [s]: at least ``min`` (dispatch and commit overhead stay
#: small), about ``target`` when there is enough work to keep every worker busy.
CHUNK_SECONDS = {"loky": {"min": 0.01, "target": 0.2}, "dask": {"min": 0.5, "target": 1.0}}
PILOT_REPLICATIONS = 8
DASK_CONNECT_TIMEOUT_S = 5.0
DASK_PROBE_TIMEOUT_S = 20.0


# ---------------------------------------------------------------------------
# statistics
# ---------------------------------------------------------------------------
def mean_ci(x: Sequence[float] | np.ndarray, confidence: float = 0.95
            ) -> tuple[float, float, float]:
    """Mean, standard error and t-based CI half-width of a sample.

    ``half_width = t_{(1+confidence)/2, n-1} s / sqrt(n)``; NaN for fewer
    than 2 values.
    """
    from scipy import stats

    a = np.asarray(x, dtype=float)
    n = a.size
    if n == 0:
        return math.nan, math.nan, math.nan
    m = float(a.mean())
    if n < 2:
        return m, math.nan, math.nan
    se = float(a.std(ddof=1) / math.sqrt(n))
    hw = float(stats.t.ppf(0.5 + confidence / 2, n - 1) * se)
    return m, se, hw


def stop_rule(total_aoi: np.ndarray, reps: Replications) -> tuple[bool, bool, int]:
    """Judge sequential stopping at the checkpoint ``c = len(total_aoi)``.

    Returns
    -------
    stop, target_met, next_checkpoint : bool, bool, int
    """
    c = int(total_aoi.size)
    if not reps.sequential:
        count = int(reps.count or 0)
        return c >= count, True, count
    m, _, hw = mean_ci(total_aoi, reps.confidence)
    rhw = hw / abs(m) if m else math.inf
    target = float(reps.relative_half_width)  # type: ignore[arg-type]
    if c >= reps.min and rhw <= target:
        return True, True, c
    if c >= reps.max:
        return True, False, c
    need = c * (rhw / target) ** 2 * 1.2 if math.isfinite(rhw) else 4 * c
    nxt = max(c + reps.batch, min(4 * c, math.ceil(need)))
    return False, False, int(min(reps.max, max(nxt, reps.min)))


def _contiguous(indices: np.ndarray) -> int:
    """Length of the prefix 0..k-1 present in sorted unique indices."""
    if indices.size == 0:
        return 0
    ok = indices == np.arange(indices.size)
    return int(indices.size if ok.all() else np.argmin(ok))


def replay(total_prefix: np.ndarray, reps: Replications) -> tuple[bool, bool, int]:
    """Replay the checkpoints on the stored prefix: ``(done, target_met, n)``.

    ``n`` is the final count when done, else the next checkpoint to reach.
    """
    c = reps.min if reps.sequential else int(reps.count)  # type: ignore[arg-type]
    while c <= total_prefix.size:
        stop, met, nxt = stop_rule(total_prefix[:c], reps)
        if stop:
            return True, met, c
        c = nxt
    return False, False, c


# ---------------------------------------------------------------------------
# worker tasks (module level: pickled by reference)
# ---------------------------------------------------------------------------
def _error_text(e: BaseException) -> str:
    if isinstance(e, AoiDesError):
        return str(e)
    tb = traceback.extract_tb(e.__traceback__)
    where = f" (at {Path(tb[-1].filename).name}:{tb[-1].lineno})" if tb else ""
    return f"{type(e).__name__}: {e}{where}"


def plan_summary(p: Any) -> dict[str, Any]:
    """The plan's JSON summary kept in the store."""
    from aoi_des.planning.policies import expected_total_aoi

    split = p.time_split()
    sens = split["flight_slots"] + split["attempt_slots"]
    tx = split["transmission_slots"]
    return {
        "n_cycles": len(p),
        "sequence": [int(c.task) for c in p.cycles],
        "dropped_cycles": p.dropped_cycles,
        "reason": p.reason,
        "planning_time_s": p.planning_time_s,
        "time_split": split,
        "sensing_to_transmission_ratio": sens / tx if tx else None,
        "expected_task_aoi_exact": np.asarray(
            expected_total_aoi(p, "exact", per_task=True), dtype=float).tolist(),
        "seed": p.seed,
    }


def _plan_task(key: tuple[int, str], scenario: Any, policy: str, seed: int
               ) -> tuple[tuple[int, str], Any, dict[str, Any] | None, str | None]:
    from aoi_des.planning.policies import expected_total_aoi, plan

    try:
        p = plan(scenario, policy, seed=seed)
        s = plan_summary(p)
        s["expected_exact"] = float(expected_total_aoi(p, "exact"))
        s["expected_approx"] = float(expected_total_aoi(p, "approx"))
        return key, p, s, None
    except Exception as e:
        return key, None, None, _error_text(e)


def _simulate_task(key: tuple[int, str], plan: Any, seed: int, start: int, stop: int, link: str,
                   engine: str) -> tuple[tuple[int, str], int, int, Any, float, str | None]:
    from aoi_des.experiments.montecarlo import simulate_chunk

    t0 = time.perf_counter()
    try:
        res = simulate_chunk(plan, seed, start, stop, link=link, engine=engine)
    except Exception as e:
        return key, start, stop, None, time.perf_counter() - t0, _error_text(e)
    return key, start, stop, res, time.perf_counter() - t0, None


def probe_versions() -> dict[str, str]:
    """Run on a Dask worker: the versions it would compute with."""
    import platform

    from aoi_des.experiments.store import code_versions as cv

    return {**cv(), "python_version": platform.python_version()}


# ---------------------------------------------------------------------------
# backends
# ---------------------------------------------------------------------------
@dataclass
class _Backend:
    name: str
    n_jobs: int
    chunk_min_s: float
    chunk_target_s: float
    client: Any = None

    def parallel(self, n_tasks: int) -> Any:
        from joblib import Parallel

        if self.name == "dask":
            return Parallel(n_jobs=-1, return_as="generator_unordered")
        n = max(1, min(self.n_jobs, n_tasks))
        return Parallel(n_jobs=n, backend="loky" if n > 1 else "sequential",
                        return_as="generator_unordered")


@contextlib.contextmanager
def _loky(n_jobs: int) -> Iterator[_Backend]:
    c = CHUNK_SECONDS["loky"]
    yield _Backend("loky", n_jobs, c["min"], c["target"])


@contextlib.contextmanager
def _dask(n_jobs: int, address: str | None) -> Iterator[_Backend]:
    try:
        import joblib
        from dask.distributed import Client, LocalCluster
    except ImportError:
        raise AoiDesError("--backend dask needs dask.distributed: pip install "
                          "'aoi-des[dask]'") from None
    cluster = None
    client = None
    try:
        if address is None:
            try:
                cluster = LocalCluster(n_workers=n_jobs, threads_per_worker=1, processes=True,
                                       host="127.0.0.1", dashboard_address=None,
                                       silence_logs=logging.ERROR)
                client = Client(cluster, timeout=f"{DASK_CONNECT_TIMEOUT_S}s")
            except Exception as e:
                raise AoiDesError(f"cannot start a local Dask cluster of {n_jobs} workers on "
                                  f"127.0.0.1: {type(e).__name__}: {e}") from None
        else:
            try:
                client = Client(address, timeout=f"{DASK_CONNECT_TIMEOUT_S}s")
            except (OSError, TimeoutError, ValueError) as e:
                raise AoiDesError(f"cannot reach the Dask scheduler at {address!r} within "
                                  f"{DASK_CONNECT_TIMEOUT_S:g} s ({e})") from None
        _probe(client, address or "the local cluster")
        workers = max(1, sum(client.nthreads().values()))
        c = CHUNK_SECONDS["dask"]
        with joblib.parallel_config(backend="dask"):
            yield _Backend("dask", workers, c["min"], c["target"], client)
    finally:
        if client is not None:
            with contextlib.suppress(Exception):
                client.close(timeout=5)
        if cluster is not None:
            with contextlib.suppress(Exception):
                cluster.close(timeout=5)


def _probe(client: Any, where: str) -> None:
    """One small timed task: the workers import aoi_des and report their versions."""
    try:
        fut = client.submit(probe_versions, pure=False)
        remote = fut.result(timeout=DASK_PROBE_TIMEOUT_S)
    except TimeoutError:
        raise AoiDesError(f"no Dask worker of {where} answered a probe task within "
                          f"{DASK_PROBE_TIMEOUT_S:g} s (does the cluster have workers?)") from None
    except Exception as e:
        raise AoiDesError(f"the probe task failed on the Dask workers of {where} (can they "
                          f"import aoi_des?): {type(e).__name__}: {e}") from None
    local = code_versions()
    diff = [f"{k} {remote.get(k)!s:.12} (workers) != {v:.12} (client)"
            for k, v in local.items() if remote.get(k) != v]
    if diff:
        raise AoiDesError(f"the Dask workers of {where} run other code: " + "; ".join(diff))


def _resolve_jobs(n_jobs: int | None) -> int:
    import joblib

    if n_jobs is None or n_jobs == -1:
        return max(1, int(joblib.cpu_count()))
    if isinstance(n_jobs, bool) or not isinstance(n_jobs, int) or n_jobs < 1:
        raise AoiDesError(f"--jobs {n_jobs!r}: must be an integer >= 1 (or -1 for all cores)")
    return n_jobs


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

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


@dataclass
class _Pair:
    key: tuple[int, str]
    plan: Any
    indices: set[int]
    target: int
    spr: float | None = None  # seconds per replication, measured by the workers


def _want_progress(progress: bool | None) -> bool:
    if progress is not None:
        return bool(progress)
    try:
        return sys.stderr.isatty()
    except (AttributeError, ValueError):
        return False


class _Progress:
    """A tqdm bar over replications (no-op without tqdm or when disabled)."""

    def __init__(self, enabled: bool, desc: str, total: int, initial: int = 0,
                 unit: str = "rep") -> None:
        self.bar = None
        if enabled:
            try:
                from tqdm.auto import tqdm
            except ImportError:  # pragma: no cover - tqdm is optional
                return
            self.bar = tqdm(total=total, initial=initial, desc=desc, unit=unit,
                            dynamic_ncols=True, leave=True, file=sys.stderr)

    def update(self, n: int) -> None:
        if self.bar is not None:
            self.bar.update(n)

    def set_total(self, total: int) -> None:
        if self.bar is not None and total != self.bar.total:
            self.bar.total = total
            self.bar.refresh()

    def postfix(self, **kw: Any) -> None:
        if self.bar is not None:
            self.bar.set_postfix(kw, refresh=False)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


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
    AoiDesError
        Bad arguments, a store that cannot be used, an unreachable or
        mismatched Dask cluster. Failures of single points are recorded,
        not raised.
    """
    if not isinstance(campaign, Campaign):
        campaign = load_campaign(campaign)
    if backend not in BACKENDS:
        raise AoiDesError(f"--backend {backend!r}: must be one of {', '.join(BACKENDS)}")
    if scheduler_address is not None and backend != "dask":
        raise AoiDesError("--scheduler-address needs --backend dask")
    jobs = _resolve_jobs(n_jobs)
    t_start = time.perf_counter()
    from aoi_des.experiments.store import check_file, now

    def open_() -> CampaignStore:
        return open_for_run(store_path, name=campaign.name, source=campaign.source,
                            text=campaign.text, definition_hash=campaign.definition_hash,
                            definition=campaign.definition(), seed=campaign.seed, force=force)

    # An existing store is checked before a cluster is started; a new one is
    # created only once the backend is up (a bad scheduler leaves no file).
    store = open_() if check_file(Path(store_path)) != "missing" else None
    rec = RunRecord(campaign.id, campaign.name, str(store_path), 0, "error", backend, jobs,
                    len(campaign.points), pairs_total=campaign.n_pairs, started_at=now())
    try:
        ctx = _dask(jobs, scheduler_address) if backend == "dask" else _loky(jobs)
        with ctx as be:
            if store is None:
                store = open_()
            rec.n_jobs = be.n_jobs
            store.insert_points(
                [{"point": p.index, "origin": p.origin, "overrides": p.overrides,
                  "grid": p.grid} for p in campaign.points], campaign.policies)
            rec.run = store.begin_run(backend, be.n_jobs, force)
            status = "error"
            try:
                _execute(campaign, store, be, rec, _want_progress(progress))
                status = "ok"  # complete or partial, decided from the store
            except KeyboardInterrupt:
                status = "interrupted"
                raise
            finally:
                _finish(campaign, store, rec, status, t_start)
    finally:
        if store is not None:
            store.close()
    return rec


def _finish(campaign: Campaign, store: CampaignStore, rec: RunRecord, status: str,
            t_start: float) -> None:
    from aoi_des.experiments.store import now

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


def _execute(campaign: Campaign, store: CampaignStore, be: _Backend, rec: RunRecord,
             show: bool) -> None:
    reps = campaign.replications
    plans = {(p.point, p.policy): p for p in store.plans()}
    stored_points = {p["point"]: p for p in store.points()}
    todo_points = sorted({k[0] for k, p in plans.items() if p.status != "done"})

    # 1. Resolve the scenarios (cheap; per-point errors are recorded).
    scenarios: dict[int, Any] = {}
    for i in todo_points:
        point = campaign.points[i]
        try:
            sc = campaign.scenario_for(point)
        except Exception as e:  # one bad point never stops the others
            store.set_point(i, "failed", error=_error_text(e))
            continue
        scenarios[i] = sc
        if stored_points[i]["status"] != "ok":
            store.set_point(i, "ok", error=None, scenario=sc.to_dict())
    keys = [(i, pol) for i in todo_points if i in scenarios for pol in campaign.policies
            if plans[(i, pol)].status != "done"]
    if not keys:
        return

    # 2. Plan every pending (point, policy), in parallel over points.
    bar = _Progress(show, "planning", len(keys), unit="plan")
    t0 = time.perf_counter()
    planned: dict[tuple[int, str], Any] = {}
    with be.parallel(len(keys)) as par:
        from joblib import delayed

        for key, p, summary, err in par(delayed(_plan_task)(k, scenarios[k[0]], k[1],
                                                           campaign.seed) for k in keys):
            bar.update(1)
            if err is not None:
                store.set_plan(key[0], key[1], "failed", error=f"planning failed: {err}")
                continue
            assert summary is not None
            store.set_plan(key[0], key[1], "planned", expected_exact=summary.pop("expected_exact"),
                           expected_approx=summary.pop("expected_approx"), plan=summary)
            planned[key] = p
    bar.close()
    rec.planning_time_s = time.perf_counter() - t0

    # 3. Replications: rounds of chunks, the stopping rule judged between rounds.
    indices = store.all_indices()
    pairs: dict[tuple[int, str], _Pair] = {}
    for key in sorted(planned):
        idx = indices.get(key, np.zeros(0, dtype=np.int64))
        prefix = _contiguous(idx)
        done, met, n = replay(store.total_aoi(key[0], key[1], stop=prefix), reps)
        if done:
            store.set_plan(key[0], key[1], "done", replications=n, target_met=met)
            continue
        pairs[key] = _Pair(key, planned[key], {int(x) for x in idx}, n)
    n_points_left = len({k[0] for k in pairs})
    closed = 0  # replications of the pairs that finished or failed during this run
    have = sum(len([i for i in p.indices if i < p.target]) for p in pairs.values())
    bar = _Progress(show, "replications", sum(p.target for p in pairs.values()), initial=have)
    bar.postfix(points=f"0/{n_points_left}")
    try:
        while pairs:
            tasks = _chunks(pairs, be)
            failed: set[tuple[int, str]] = set()
            with be.parallel(len(tasks)) as par:
                from joblib import delayed

                gen = par(delayed(_simulate_task)(key, pairs[key].plan, campaign.seed, a, b,
                                                  campaign.link, campaign.engine)
                          for key, a, b in tasks)
                for key, a, b, res, elapsed, err in gen:
                    if key in failed:
                        continue
                    if err is not None:
                        failed.add(key)
                        store.set_plan(key[0], key[1], "failed",
                                       error=f"simulation of replications {a}..{b - 1} "
                                             f"failed: {err}")
                        continue
                    store.add_chunk(key[0], key[1], res)
                    rec.replications_run += b - a
                    pr = pairs[key]
                    pr.indices.update(range(a, b))
                    spr = elapsed / max(1, b - a)
                    pr.spr = spr if pr.spr is None else 0.5 * (pr.spr + spr)
                    bar.update(b - a)
            for key in failed:
                pr = pairs.pop(key)
                closed += len([i for i in pr.indices if i < pr.target])
            for key in list(pairs):
                pr = pairs[key]
                if any(i not in pr.indices for i in range(pr.target)):
                    continue  # after a pilot chunk: the rest of the batch comes next round
                done, met, n = replay(store.total_aoi(key[0], key[1], stop=pr.target), reps)
                if done:
                    store.set_plan(key[0], key[1], "done", replications=n, target_met=met)
                    pairs.pop(key)
                    closed += n
                else:
                    pr.target = n
            bar.set_total(closed + sum(p.target for p in pairs.values()))
            left = {k[0] for k in pairs}
            bar.postfix(points=f"{n_points_left - len(left)}/{n_points_left}",
                        failed=sum(1 for p in store.plans() if p.status == "failed"))
    finally:
        bar.close()


def _chunks(pairs: Mapping[tuple[int, str], _Pair], be: _Backend) -> list[tuple[Any, int, int]]:
    """The chunks of this round: the missing replications below each pair's checkpoint.

    A pair without a time estimate gets one small pilot chunk; the others
    get chunks of about ``chunk_target_s`` (at least ``chunk_min_s``), split
    finer when a single pair would otherwise leave workers idle.
    """
    out: list[tuple[Any, int, int]] = []
    missing_total = sum(sum(1 for i in range(p.target) if i not in p.indices)
                        for p in pairs.values())
    for key, p in pairs.items():
        missing = [i for i in range(p.target) if i not in p.indices]
        if not missing:
            continue
        runs = _runs(missing)
        if p.spr is None:
            a, b = runs[0]
            out.append((key, a, min(b, a + PILOT_REPLICATIONS)))
            continue
        spr = max(p.spr, 1e-7)
        n_min = math.ceil(be.chunk_min_s / spr)
        n_target = math.ceil(be.chunk_target_s / spr)
        share = math.ceil(missing_total / be.n_jobs / max(1, len(pairs)))
        size = max(1, n_min, min(n_target, max(share, 1)))
        for a, b in runs:
            for s in range(a, b, size):
                out.append((key, s, min(b, s + size)))
    return out


def _runs(sorted_idx: Sequence[int]) -> list[tuple[int, int]]:
    out: list[tuple[int, int]] = []
    start = prev = sorted_idx[0]
    for i in sorted_idx[1:]:
        if i != prev + 1:
            out.append((start, prev + 1))
            start = i
        prev = i
    out.append((start, prev + 1))
    return out


# ---------------------------------------------------------------------------
# reading results
# ---------------------------------------------------------------------------
def _used_counts(store: CampaignStore) -> dict[tuple[int, str], int]:
    """Replications that count per (point, policy): the final count, or the stored prefix."""
    idx = store.all_indices()
    out = {}
    for p in store.plans():
        k = (p.point, p.policy)
        prefix = _contiguous(idx.get(k, np.zeros(0, dtype=np.int64)))
        out[k] = int(p.replications) if p.status == "done" and p.replications else prefix
    return out


def campaign_status(store_path: str | Path) -> dict[str, Any]:
    """What is done, missing and failed in a store, per point and policy.

    Returns
    -------
    dict
        ``campaign`` (name, hash, code version, seed, created/started/ended),
        ``runs`` (one dict per run), ``counts`` (pairs by status,
        replications stored) and ``pairs``: one dict per (point, policy)
        with ``grid``, ``status``, ``stored``, ``contiguous``, ``needed``
        (the final count when done, else the least still needed) and ``error``.
    """
    from aoi_des.experiments.campaign import Replications

    with open_store(store_path) as st:
        meta = st.meta()
        import json

        definition = json.loads(meta.get("campaign_definition") or "{}")
        reps = Replications(**definition.get("replications", {}))
        idx = st.all_indices()
        points = {p["point"]: p for p in st.points()}
        rows = []
        for p in st.plans():
            k = (p.point, p.policy)
            got = idx.get(k, np.zeros(0, dtype=np.int64))
            prefix = _contiguous(got)
            if p.status == "done":
                needed = p.replications
            else:
                needed = reps.count if not reps.sequential else max(reps.min, prefix)
            pt = points[p.point]
            rows.append({
                "point": p.point, "policy": p.policy, "grid": pt["grid"],
                "status": p.status, "stored": int(got.size), "contiguous": prefix,
                "needed": needed, "target_met": p.target_met,
                "error": p.error or (pt["error"] if pt["status"] == "failed" else None),
            })
        counts: dict[str, int] = {}
        for r in rows:
            counts[r["status"]] = counts.get(r["status"], 0) + 1
        return {
            "store": str(store_path),
            "campaign": {k: meta.get(k) for k in (
                "campaign_name", "campaign_source", "campaign_hash", "code_version",
                "source_hash", "numpy_version", "simpy_version", "root_seed", "created_at",
                "started_at", "ended_at")},
            "replications_rule": reps.record(),
            "runs": [{k: v for k, v in r.items() if k != "record"} for r in st.runs()],
            "counts": {"pairs": len(rows), **counts, "replications_stored": st.count(),
                       "points": len(points),
                       "points_failed": sum(p["status"] == "failed" for p in points.values())},
            "pairs": rows,
        }


def campaign_summary(store_path: str | Path, reference: str = "dp") -> Any:
    """One row per point and policy: statistics of the total AoI.

    Parameters
    ----------
    store_path : str or Path
    reference : str
        Policy the others are compared with (paired by replication index);
        when the default ``"dp"`` is not in the campaign, its first policy.

    Returns
    -------
    pandas.DataFrame
        Columns: ``point``, the grid columns, ``policy``, ``status``,
        ``replications``, ``mean`` [slots] (mean total AoI), ``std``, ``se``,
        ``ci_low``, ``ci_high``, ``half_width``, ``relative_half_width``
        (95% t-based), ``target_met``, ``expected_exact``,
        ``expected_approx`` [slots] (the plan's expectations),
        ``dev_exact_se`` and ``dev_approx_se`` ((mean - expected) / se),
        ``n_cycles``, ``sensing_to_transmission_ratio``, ``reference``,
        ``diff_mean``, ``diff_ci_low``, ``diff_ci_high`` (policy minus
        reference, paired, over the common replications ``diff_n``),
        ``reduction_by_reference_pct`` (``100 (mean - ref) / mean``:
        how much lower the reference's total AoI is), ``error``.
    """
    import pandas as pd

    with open_store(store_path) as st:
        import json

        meta = st.meta()
        definition = json.loads(meta.get("campaign_definition") or "{}")
        policies = list(definition.get("policies", []))
        if reference not in policies:
            if reference == "dp" and policies:
                reference = policies[0]
            else:
                raise AoiDesError(f"--reference {reference!r}: not a policy of this campaign "
                                  f"({', '.join(policies)})")
        conf = float(definition.get("replications", {}).get("confidence", 0.95))
        used = _used_counts(st)
        points = {pt["point"]: pt for pt in st.points()}
        cols: list[str] = []
        for pt in points.values():
            cols += [c for c in pt["grid"] if c not in cols]
        data = {k: st.total_aoi(k[0], k[1], stop=n) for k, n in used.items()}
        rows = []
        for p in st.plans():
            k = (p.point, p.policy)
            x = data[k].astype(float)
            m, se, hw = mean_ci(x, conf)
            pt = points[p.point]
            row: dict[str, Any] = {"point": p.point}
            row.update({c: pt["grid"].get(c) for c in cols})
            plan = p.plan or {}
            row.update({
                "policy": p.policy, "status": p.status, "replications": int(x.size),
                "mean": m, "std": float(x.std(ddof=1)) if x.size > 1 else math.nan, "se": se,
                "ci_low": m - hw, "ci_high": m + hw, "half_width": hw,
                "relative_half_width": hw / abs(m) if m else math.nan,
                "target_met": p.target_met,
                "expected_exact": p.expected_exact, "expected_approx": p.expected_approx,
                "dev_exact_se": (m - p.expected_exact) / se
                if p.expected_exact is not None and se else math.nan,
                "dev_approx_se": (m - p.expected_approx) / se
                if p.expected_approx is not None and se else math.nan,
                "n_cycles": plan.get("n_cycles"),
                "sensing_to_transmission_ratio": plan.get("sensing_to_transmission_ratio"),
                "reference": reference,
            })
            ref = data.get((p.point, reference), np.zeros(0))
            n = min(x.size, ref.size)
            d = x[:n] - ref[:n].astype(float)
            dm, _, dhw = mean_ci(d, conf) if n else (math.nan, math.nan, math.nan)
            if p.policy == reference and n:
                dm, dhw = 0.0, 0.0
            rm = float(ref[:n].mean()) if n else math.nan
            pm = float(x[:n].mean()) if n else math.nan
            row.update({
                "diff_mean": dm, "diff_ci_low": dm - dhw, "diff_ci_high": dm + dhw,
                "diff_n": int(n),
                "reduction_by_reference_pct": 100 * (pm - rm) / pm if n and pm else math.nan,
                "error": p.error or (pt["error"] if pt["status"] == "failed" else None),
            })
            rows.append(row)
        return pd.DataFrame(rows)


def replications_frame(store_path: str | Path) -> Any:
    """Tidy per-replication data: one row per point, policy and replication.

    Columns: ``point``, the grid columns, ``policy``, ``replication``,
    ``total_aoi``, ``task_aoi_<task>`` and ``peak_aoi_<task>`` per task
    [slots], ``attempted``, ``successful``, ``delivered``, ``engine``.
    """
    import pandas as pd

    with open_store(store_path) as st:
        df = st.replications_frame()
        points = {p["point"]: p for p in st.points()}
    cols: list[str] = []
    for p in points.values():
        cols += [c for c in p["grid"] if c not in cols]
    names: list[str] | None = None
    for p in points.values():
        if p["scenario"]:
            tasks = p["scenario"].get("tasks", [])
            names = [t.get("name") or f"task{i}" for i, t in enumerate(tasks)]
            break
    width = len(df["task_aoi"].iloc[0]) if len(df) else len(names or [])
    if names is None or len(names) != width:
        names = [f"task{i}" for i in range(width)]
    grid = pd.DataFrame([{"point": i, **{c: p["grid"].get(c) for c in cols}}
                         for i, p in points.items()], columns=["point", *cols])
    task = pd.DataFrame(df["task_aoi"].tolist(), columns=[f"task_aoi_{n}" for n in names],
                        index=df.index) if len(df) else pd.DataFrame(
        columns=[f"task_aoi_{n}" for n in names])
    peak = pd.DataFrame(df["peak_aoi"].tolist(), columns=[f"peak_aoi_{n}" for n in names],
                        index=df.index) if len(df) else pd.DataFrame(
        columns=[f"peak_aoi_{n}" for n in names])
    base = df.drop(columns=["task_aoi", "peak_aoi"])
    out = pd.concat([base[["point", "policy", "replication", "total_aoi"]], task, peak,
                     base[["attempted", "successful", "delivered", "engine"]]], axis=1)
    out = grid.merge(out, on="point", how="right")
    return out[["point", *cols, *[c for c in out.columns if c not in ("point", *cols)]]]


def export(store_path: str | Path, fmt: str, out: str | Path) -> int:
    """Write the tidy per-replication data (:func:`replications_frame`) to a file.

    Parameters
    ----------
    fmt : {"csv", "parquet"}
    out : str or Path

    Returns
    -------
    int
        Rows written.
    """
    if fmt not in ("csv", "parquet"):
        raise AoiDesError(f"--format {fmt!r}: must be csv or parquet")
    df = replications_frame(store_path)
    out = Path(out)
    try:
        if fmt == "csv":
            df.to_csv(out, index=False)
        else:
            try:
                import pyarrow  # noqa: F401
            except ImportError:
                raise AoiDesError("--format parquet needs pyarrow: pip install "
                                  "'aoi-des[parquet]'") from None
            df.to_parquet(out, index=False)
    except OSError as e:
        raise AoiDesError(f"--out {str(out)!r}: cannot be written ({e.strerror})") from None
    return len(df)


__all__ = ["BACKENDS", "RunRecord", "campaign_status", "campaign_summary", "export",
           "mean_ci", "replications_frame", "run_campaign"]


"""The results store of a campaign: one SQLite file (WAL mode).

Tables
------
``meta`` (key, value)
    ``format`` (always ``aoi-des-campaign-store``), ``schema_version``,
    ``campaign_name``, ``campaign_source``, ``campaign_text`` (the file,
    verbatim), ``campaign_hash`` (SHA-256 of the campaign definition),
    ``campaign_definition`` (its JSON), ``code_version``
    (``aoi_des.__version__``), ``source_hash`` (SHA-256 of the package's
    ``.py`` files), ``numpy_version``, ``scipy_version``, ``simpy_version``,
    ``python_version``, ``root_seed``, ``created_at``, ``started_at`` (first
    run) and ``ended_at`` (last run).
``points``
    One row per parameter point: ``overrides`` (JSON of its own values),
    ``grid`` (JSON of every grid column), ``scenario`` (JSON of the resolved
    scenario), ``status`` (``pending``, ``ok``, ``failed``), ``error``.
``plans``
    One row per (point, policy): ``status`` (``pending``, ``planned``,
    ``done``, ``failed``), ``error``, ``expected_exact`` and
    ``expected_approx`` [slots], ``plan`` (JSON summary: cycles, time split,
    sensing/transmission ratio, planning time), ``replications`` (the final
    count when done) and ``target_met``.
``replications``
    One row per (point, policy, replication): ``total_aoi`` [slots],
    ``task_aoi`` and ``peak_aoi`` (JSON lists, one value per task [slots]),
    ``attempted``, ``successful``, ``delivered``, ``engine`` and
    ``log_weight`` (the replication's log likelihood ratio under importance
    sampling, 0 for naive sampling). Schema version 2 added ``log_weight``.
``orders``
    One row per (point, policy, order) of a randomized policy: ``record``
    (JSON of its :class:`~aoi_des.engines.records.OrderInfo`: the task
    order, its exact and approximate expectations, all-success totals).
    Schema version 3 added the table.
``payloads``
    One row per (point, policy, order): ``data``, the planned payload the
    workers run (:mod:`aoi_des.engines.codec`; ``order`` -1 for the plan of
    a deterministic policy, ``k`` for order ``k`` of a randomized one), so
    that a resumed campaign does not plan again. Schema version 4 added the
    table (and the replication streams of this version differ from version
    3's).
``accumulators``
    Summary mode (``[replications] keep = "summary"``, the default): one row
    per (point, policy, chunk) -- ``start``, ``stop`` (the replications
    ``start..stop-1`` it covers), ``engine`` and ``state``, the JSON of the
    chunk's :class:`~aoi_des.experiments.summary.JobSummary` (the total's
    and each task's accumulators: exact integer sums for naive sampling).
    The rows of a (point, policy) are merged into one ``0..n-1`` row when it
    is done. Schema version 5 added the table.
``pairs``
    Summary mode: one row per (point, ``policy_a``, ``policy_b``, range) --
    the accumulators (``state``, the JSON of a
    :class:`~aoi_des.experiments.summary.Quantity`) of the paired difference
    ``a - b`` over the replications ``start..stop-1`` (``a`` before ``b`` in
    the campaign's policy order). Schema version 5.
``pending``
    Summary mode: the per-replication scores (``data``, ``dtype``) of a
    chunk whose pairs are not folded yet, because another policy of the
    point has not reached its indices; deleted once they are. A resumed run
    reads them back, so a pair is folded once. Schema version 5.
``runs``
    One row per execution: start and end times [UTC ISO 8601], status
    (``running``, ``complete``, ``partial``, ``interrupted``, ``error``),
    backend, jobs, code version and source hash, ``forced``, pid, host. A
    ``running`` row is the claim of the one writer
    (:mod:`aoi_des.experiments.claims`).

Resuming needs the code version, source hash and the numpy, scipy and
simpy versions of the store, or ``force``. Each chunk of replications is one
transaction, so a run stopped in any way (Ctrl-C, ``kill -9``, a crash)
loses at most the chunks in flight (``synchronous = FULL``: a committed
chunk survives a power loss too). The file-level checks (paths, integrity,
the ``-wal`` file) are in :mod:`aoi_des.experiments.storefile`.
"""

from __future__ import annotations

import datetime as _dt
import json
import sqlite3
import sys
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from aoi_des.engines.records import OrderInfo
from aoi_des.errors import StoreError
from aoi_des.experiments import claims
from aoi_des.experiments.storefile import (
    check_file,
    connect,
    damaged,
    explain,
    integrity,
)
from aoi_des.experiments.summary import (
    JobSummary,
    Quantity,
    quantity_from_record,
    quantity_record,
    summary_from_record,
    summary_record,
)
from aoi_des.experiments.versions import code_versions

FORMAT = "aoi-des-campaign-store"
SCHEMA_VERSION = "5"
#: Schema versions :func:`open_store` reads (a version-3 store has no stored
#: payloads and was made with the replication streams of its version; versions
#: 3 and 4 have rows only: they can be summarized and exported, not resumed).
READABLE_VERSIONS = ("3", "4", SCHEMA_VERSION)
#: Tables of schema version 5 (summary mode).
SUMMARY_TABLES = ("accumulators", "pairs", "pending")

_SCHEMA = """
CREATE TABLE meta (key TEXT PRIMARY KEY, value TEXT) WITHOUT ROWID;
CREATE TABLE points (
    point INTEGER PRIMARY KEY,
    origin TEXT NOT NULL,
    overrides TEXT NOT NULL,
    grid TEXT NOT NULL,
    scenario TEXT,
    status TEXT NOT NULL DEFAULT 'pending',
    error TEXT,
    updated_at TEXT
);
CREATE TABLE plans (
    point INTEGER NOT NULL REFERENCES points(point),
    policy TEXT NOT NULL,
    status TEXT NOT NULL DEFAULT 'pending',
    error TEXT,
    expected_exact REAL,
    expected_approx REAL,
    plan TEXT,
    replications INTEGER,
    target_met INTEGER,
    updated_at TEXT,
    PRIMARY KEY (point, policy)
) WITHOUT ROWID;
CREATE TABLE replications (
    point INTEGER NOT NULL,
    policy TEXT NOT NULL,
    replication INTEGER NOT NULL,
    total_aoi INTEGER NOT NULL,
    task_aoi TEXT NOT NULL,
    peak_aoi TEXT NOT NULL,
    attempted INTEGER NOT NULL,
    successful INTEGER NOT NULL,
    delivered INTEGER NOT NULL,
    engine TEXT,
    log_weight REAL NOT NULL DEFAULT 0,
    PRIMARY KEY (point, policy, replication)
) WITHOUT ROWID;
CREATE TABLE orders (
    point INTEGER NOT NULL,
    policy TEXT NOT NULL,
    "order" INTEGER NOT NULL,
    record TEXT NOT NULL,
    PRIMARY KEY (point, policy, "order")
) WITHOUT ROWID;
CREATE TABLE payloads (
    point INTEGER NOT NULL,
    policy TEXT NOT NULL,
    "order" INTEGER NOT NULL,
    data BLOB NOT NULL,
    PRIMARY KEY (point, policy, "order")
) WITHOUT ROWID;
CREATE TABLE accumulators (
    point INTEGER NOT NULL,
    policy TEXT NOT NULL,
    start INTEGER NOT NULL,
    stop INTEGER NOT NULL,
    engine TEXT,
    state TEXT NOT NULL,
    PRIMARY KEY (point, policy, start)
) WITHOUT ROWID;
CREATE TABLE pairs (
    point INTEGER NOT NULL,
    policy_a TEXT NOT NULL,
    policy_b TEXT NOT NULL,
    start INTEGER NOT NULL,
    stop INTEGER NOT NULL,
    state TEXT NOT NULL,
    PRIMARY KEY (point, policy_a, policy_b, start)
) WITHOUT ROWID;
CREATE TABLE pending (
    point INTEGER NOT NULL,
    policy TEXT NOT NULL,
    start INTEGER NOT NULL,
    stop INTEGER NOT NULL,
    shift REAL NOT NULL,
    dtype TEXT NOT NULL,
    data BLOB NOT NULL,
    PRIMARY KEY (point, policy, start)
) WITHOUT ROWID;
CREATE TABLE runs (
    run INTEGER PRIMARY KEY AUTOINCREMENT,
    started_at TEXT NOT NULL,
    ended_at TEXT,
    status TEXT NOT NULL,
    backend TEXT,
    n_jobs INTEGER,
    code_version TEXT,
    source_hash TEXT,
    forced INTEGER NOT NULL DEFAULT 0,
    pid INTEGER,
    host TEXT,
    replications_run INTEGER NOT NULL DEFAULT 0,
    record TEXT
);
"""


def _runs(idx: np.ndarray) -> list[tuple[int, int]]:
    """Sorted unique indices as maximal runs ``[a, b)``."""
    if idx.size == 0:
        return []
    breaks = np.flatnonzero(np.diff(idx) != 1) + 1
    starts = np.concatenate([[0], breaks])
    ends = np.concatenate([breaks, [idx.size]])
    return [(int(idx[a]), int(idx[b - 1]) + 1) for a, b in zip(starts, ends, strict=True)]


def now() -> str:
    """UTC time, ISO 8601 with milliseconds."""
    return _dt.datetime.now(_dt.UTC).isoformat(timespec="milliseconds")


def _dumps(x: Any) -> str:
    return json.dumps(x, separators=(",", ":"), default=_json_default)


def _json_default(x: Any) -> Any:
    if isinstance(x, np.integer):
        return int(x)
    if isinstance(x, np.floating):
        return float(x)
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, tuple):
        return list(x)
    raise TypeError(f"not JSON serializable: {type(x).__name__}")


@dataclass
class PlanRow:
    point: int
    policy: str
    status: str
    error: str | None
    expected_exact: float | None
    expected_approx: float | None
    plan: dict[str, Any] | None
    replications: int | None
    target_met: bool | None


class CampaignStore:
    """An open campaign store (use :func:`open_for_run` or :func:`open_store`)."""

    def __init__(self, path: Path, con: sqlite3.Connection, run: int = 0) -> None:
        self.path = path
        self.con = con
        #: The run that claimed the store (:func:`open_for_run`), 0 for a reader.
        self.run = run
        self._tables: set[str] | None = None

    # -- life cycle ---------------------------------------------------------
    def close(self) -> None:
        self.con.close()

    def __enter__(self) -> CampaignStore:
        return self

    def __exit__(self, et: object, ev: object, tb: object) -> None:
        self.close()
        if isinstance(ev, sqlite3.Error | json.JSONDecodeError):
            raise unreadable(self.path, ev) from None

    def journal_mode(self) -> str:
        return str(self.con.execute("PRAGMA journal_mode").fetchone()[0])

    # -- metadata -----------------------------------------------------------
    def meta(self) -> dict[str, str]:
        return {k: v for k, v in self.con.execute("SELECT key, value FROM meta")}

    def set_meta(self, values: Mapping[str, Any]) -> None:
        with self._tx():
            self.con.executemany("INSERT OR REPLACE INTO meta (key, value) VALUES (?, ?)",
                                 [(k, None if v is None else str(v)) for k, v in values.items()])

    # -- transactions -------------------------------------------------------
    class _Tx:
        def __init__(self, con: sqlite3.Connection) -> None:
            self.con = con

        def __enter__(self) -> None:
            self.con.execute("BEGIN IMMEDIATE")

        def __exit__(self, et: object, ev: object, tb: object) -> None:
            if et is None:
                self.con.execute("COMMIT")
            else:
                self.con.execute("ROLLBACK")

    def _tx(self) -> CampaignStore._Tx:
        return CampaignStore._Tx(self.con)

    # -- points and plans ---------------------------------------------------
    def insert_points(self, points: Iterable[Mapping[str, Any]], policies: Iterable[str]) -> None:
        """Rows of the points (``point``, ``origin``, ``overrides``, ``grid``) and their plans."""
        pols = list(policies)
        with self._tx():
            for p in points:
                self.con.execute(
                    "INSERT OR IGNORE INTO points (point, origin, overrides, grid, status, "
                    "updated_at) VALUES (?, ?, ?, ?, 'pending', ?)",
                    (p["point"], p["origin"], _dumps(p["overrides"]), _dumps(p["grid"]), now()))
                self.con.executemany(
                    "INSERT OR IGNORE INTO plans (point, policy, status) VALUES (?, ?, 'pending')",
                    [(p["point"], pol) for pol in pols])

    def set_point(self, point: int, status: str, error: str | None = None,
                  scenario: Mapping[str, Any] | None = None) -> None:
        with self._tx():
            self.con.execute(
                "UPDATE points SET status = ?, error = ?, scenario = COALESCE(?, scenario), "
                "updated_at = ? WHERE point = ?",
                (status, error, None if scenario is None else _dumps(scenario), now(), point))
            if status == "failed":
                self.con.execute(
                    "UPDATE plans SET status = 'failed', error = ?, updated_at = ? "
                    "WHERE point = ? AND status != 'done'", (error, now(), point))

    def set_plan(self, point: int, policy: str, status: str, *, error: str | None = None,
                 expected_exact: float | None = None, expected_approx: float | None = None,
                 plan: Mapping[str, Any] | None = None, replications: int | None = None,
                 target_met: bool | None = None) -> None:
        with self._tx():
            self.con.execute(
                "UPDATE plans SET status = ?, error = ?, "
                "expected_exact = COALESCE(?, expected_exact), "
                "expected_approx = COALESCE(?, expected_approx), plan = COALESCE(?, plan), "
                "replications = ?, target_met = ?, updated_at = ? "
                "WHERE point = ? AND policy = ?",
                (status, error, expected_exact, expected_approx,
                 None if plan is None else _dumps(plan), replications,
                 None if target_met is None else int(target_met), now(), point, policy))

    def set_payloads(self, point: int, policy: str, payloads: Mapping[int, bytes]) -> None:
        """Keep the planned payloads of a (point, policy) (:mod:`aoi_des.engines.codec`).

        Key ``-1``: the plan of a deterministic policy; ``k >= 0``: order
        ``k`` of a randomized policy. Replaces what was stored before.
        """
        with self._tx():
            self.con.execute('DELETE FROM payloads WHERE point = ? AND policy = ?',
                             (point, policy))
            self.con.executemany(
                'INSERT INTO payloads (point, policy, "order", data) VALUES (?, ?, ?, ?)',
                [(point, policy, int(k), sqlite3.Binary(v)) for k, v in payloads.items()])

    def payloads(self, point: int, policy: str) -> dict[int, bytes]:
        """The stored payloads of a (point, policy), by order (``-1``: a plan)."""
        if self.meta().get("schema_version") == "3":  # before the table
            return {}
        rows = self.con.execute(
            'SELECT "order", data FROM payloads WHERE point = ? AND policy = ? ORDER BY "order"',
            (point, policy)).fetchall()
        return {int(k): bytes(v) for k, v in rows}

    def points(self) -> list[dict[str, Any]]:
        rows = self.con.execute(
            "SELECT point, origin, overrides, grid, scenario, status, error FROM points "
            "ORDER BY point").fetchall()
        return [{"point": r[0], "origin": r[1], "overrides": json.loads(r[2]),
                 "grid": json.loads(r[3]), "scenario": json.loads(r[4]) if r[4] else None,
                 "status": r[5], "error": r[6]} for r in rows]

    def plans(self) -> list[PlanRow]:
        rows = self.con.execute(
            "SELECT point, policy, status, error, expected_exact, expected_approx, plan, "
            "replications, target_met FROM plans ORDER BY point, policy").fetchall()
        return [PlanRow(r[0], r[1], r[2], r[3], r[4], r[5], json.loads(r[6]) if r[6] else None,
                        r[7], None if r[8] is None else bool(r[8])) for r in rows]

    # -- replications -------------------------------------------------------
    def add_chunk(self, point: int, policy: str, result: Any) -> int:
        """Store one chunk (a ChunkResult) in one transaction; returns the rows added."""
        rep = np.asarray(result.replication, dtype=np.int64)
        task = np.asarray(result.task_aoi, dtype=np.int64)
        peak = np.asarray(result.peak_aoi, dtype=np.int64)
        tot = np.asarray(result.total_aoi, dtype=np.int64)
        att = np.asarray(result.attempted, dtype=np.int64)
        suc = np.asarray(result.successful, dtype=np.int64)
        dlv = np.asarray(result.delivered, dtype=np.int64)
        lw = np.asarray(result.log_weight, dtype=float)
        engine = str(getattr(result, "engine", ""))
        # JSON lists of integers, written directly (json.dumps costs 5x more).
        task_txt = ["[" + ",".join(map(str, r)) + "]" for r in task.tolist()]
        peak_txt = ["[" + ",".join(map(str, r)) + "]" for r in peak.tolist()]
        rows = list(zip([point] * len(rep), [policy] * len(rep), rep.tolist(), tot.tolist(),
                        task_txt, peak_txt, att.tolist(), suc.tolist(), dlv.tolist(),
                        [engine] * len(rep), lw.tolist(), strict=True))
        orders = [(point, policy, o.order, _dumps(o.record()))
                  for o in (getattr(result, "orders", None) or ())]
        with self._tx():
            self.con.executemany(
                'INSERT OR IGNORE INTO orders (point, policy, "order", record) '
                "VALUES (?, ?, ?, ?)", orders)
            before = self.con.total_changes
            self.con.executemany(
                "INSERT OR IGNORE INTO replications (point, policy, replication, total_aoi, "
                "task_aoi, peak_aoi, attempted, successful, delivered, engine, log_weight) "
                "VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)", rows)
            return self.con.total_changes - before

    def orders(self, point: int, policy: str) -> dict[int, OrderInfo]:
        """The stored orders of a randomized policy at a point, by index."""
        rows = self.con.execute(
            'SELECT "order", record FROM orders WHERE point = ? AND policy = ? ORDER BY "order"',
            (point, policy)).fetchall()
        return {int(k): OrderInfo.from_record(json.loads(r)) for k, r in rows}

    def replication_indices(self, point: int, policy: str) -> np.ndarray:
        rows = self.con.execute(
            "SELECT replication FROM replications WHERE point = ? AND policy = ? "
            "ORDER BY replication", (point, policy)).fetchall()
        return np.array([r[0] for r in rows], dtype=np.int64)

    def all_indices(self) -> dict[tuple[int, str], np.ndarray]:
        """Stored replication indices of every (point, policy), sorted."""
        out: dict[tuple[int, str], list[int]] = {}
        for p, pol, r in self.con.execute(
                "SELECT point, policy, replication FROM replications "
                "ORDER BY point, policy, replication"):
            out.setdefault((p, pol), []).append(r)
        return {k: np.array(v, dtype=np.int64) for k, v in out.items()}

    def samples(self, point: int, policy: str, stop: int | None = None
                ) -> tuple[np.ndarray, np.ndarray]:
        """Total AoI [slots] and log-weight of the stored replications ``0..stop-1``, in order."""
        q = "SELECT total_aoi, log_weight FROM replications WHERE point = ? AND policy = ?"
        args: tuple[Any, ...] = (point, policy)
        if stop is not None:
            q += " AND replication < ?"
            args = (*args, int(stop))
        rows = self.con.execute(q + " ORDER BY replication", args).fetchall()
        return (np.array([r[0] for r in rows], dtype=np.int64),
                np.array([r[1] for r in rows], dtype=float))

    def total_aoi(self, point: int, policy: str, stop: int | None = None) -> np.ndarray:
        """Total AoI of replications 0..stop-1 that are stored, in index order [slots]."""
        return self.samples(point, policy, stop)[0]

    def task_samples(self, point: int, policy: str, stop: int | None = None) -> np.ndarray:
        """Per-task total AoI of the stored replications ``0..stop-1``, shape (n, N) [slots]."""
        q = "SELECT task_aoi FROM replications WHERE point = ? AND policy = ?"
        args: tuple[Any, ...] = (point, policy)
        if stop is not None:
            q += " AND replication < ?"
            args = (*args, int(stop))
        rows = self.con.execute(q + " ORDER BY replication", args).fetchall()
        return np.array([json.loads(r[0]) for r in rows], dtype=np.int64)

    def count(self) -> int:
        """Replications stored: rows, or replications accumulated (summary mode)."""
        n = int(self.con.execute("SELECT COUNT(*) FROM replications").fetchone()[0])
        if self.has_table("accumulators"):
            n += int(self.con.execute(
                "SELECT COALESCE(SUM(stop - start), 0) FROM accumulators").fetchone()[0])
        return n

    def done_runs(self) -> dict[tuple[int, str], list[tuple[int, int]]]:
        """Per (point, policy) the replications stored, as sorted runs ``[a, b)``
        (of the rows, or of the accumulators' ranges)."""
        out: dict[tuple[int, str], list[tuple[int, int]]] = {}
        for key, idx in self.all_indices().items():
            out[key] = _runs(idx)
        if self.has_table("accumulators"):
            for p, pol, a, b in self.con.execute(
                    "SELECT point, policy, start, stop FROM accumulators "
                    "ORDER BY point, policy, start"):
                runs = out.setdefault((p, pol), [])
                if runs and runs[-1][1] == a:
                    runs[-1] = (runs[-1][0], b)
                else:
                    runs.append((a, b))
        return out

    # -- summary mode -------------------------------------------------------
    def has_table(self, name: str) -> bool:
        if self._tables is None:
            self._tables = {r[0] for r in self.con.execute(
                "SELECT name FROM sqlite_master WHERE type='table'")}
        return name in self._tables

    @property
    def keep(self) -> str:
        """``"summary"`` or ``"rows"``: what the campaign's definition keeps (rows before
        schema version 5)."""
        if not self.has_table("accumulators"):
            return "rows"
        definition = json.loads(self.meta().get("campaign_definition") or "{}")
        return str(definition.get("keep", "rows"))

    def add_summary(self, point: int, policy: str, start: int, stop: int, engine: str,
                    summary: JobSummary, orders: Iterable[Any] = (),
                    pairs: Iterable[tuple[str, str, int, int, Quantity]] = (),
                    pending: tuple[np.ndarray, float] | None = None,
                    released: Iterable[tuple[str, int]] = ()) -> None:
        """Store one chunk's accumulators in one transaction.

        With them: the chunk's orders (a randomized policy), the paired
        differences folded by its arrival (``(a, b, start, stop, quantity)``),
        its scores when they wait for another policy (``pending``: scores
        and shift) and the waiting chunks it released (``(policy, start)``).
        """
        rows = [(point, policy, o.order, _dumps(o.record())) for o in orders]
        with self._tx():
            self.con.executemany(
                'INSERT OR IGNORE INTO orders (point, policy, "order", record) '
                "VALUES (?, ?, ?, ?)", rows)
            self.con.execute(
                "INSERT INTO accumulators (point, policy, start, stop, engine, state) "
                "VALUES (?, ?, ?, ?, ?, ?)",
                (point, policy, start, stop, engine, _dumps(summary_record(summary))))
            self.con.executemany(
                "INSERT INTO pairs (point, policy_a, policy_b, start, stop, state) "
                "VALUES (?, ?, ?, ?, ?, ?)",
                [(point, a, b, s0, s1, _dumps(quantity_record(q))) for a, b, s0, s1, q in pairs])
            if pending is not None:
                y, shift = pending
                self.con.execute(
                    "INSERT INTO pending (point, policy, start, stop, shift, dtype, data) "
                    "VALUES (?, ?, ?, ?, ?, ?, ?)",
                    (point, policy, start, start + len(y), float(shift), y.dtype.str,
                     sqlite3.Binary(np.ascontiguousarray(y).tobytes())))
            self.con.executemany("DELETE FROM pending WHERE point = ? AND policy = ? "
                                 "AND start = ?", [(point, pol, a) for pol, a in released])

    def release(self, point: int, released: Iterable[tuple[str, int]]) -> None:
        """Delete waiting scores no pair needs any more (``(policy, start)``)."""
        with self._tx():
            self.con.executemany("DELETE FROM pending WHERE point = ? AND policy = ? "
                                 "AND start = ?", [(point, pol, a) for pol, a in released])

    def summary(self, point: int, policy: str, stop: int | None = None) -> JobSummary:
        """The accumulators of the stored replications below ``stop``, merged by range."""
        q = "SELECT state FROM accumulators WHERE point = ? AND policy = ?"
        args: tuple[Any, ...] = (point, policy)
        if stop is not None:
            q += " AND stop <= ?"
            args = (*args, int(stop))
        out = JobSummary()
        if not self.has_table("accumulators"):
            return out
        for (state,) in self.con.execute(q + " ORDER BY start", args):
            out = out.merge(summary_from_record(json.loads(state)))
        return out

    def pairs(self, point: int, stop: int | None = None
              ) -> dict[tuple[str, str], Quantity]:
        """The paired differences ``a - b`` at a point, merged by range (below ``stop``)."""
        out: dict[tuple[str, str], Quantity] = {}
        if not self.has_table("pairs"):
            return out
        for a, b, s1, state in self.con.execute(
                "SELECT policy_a, policy_b, stop, state FROM pairs WHERE point = ? "
                "ORDER BY policy_a, policy_b, start", (point,)):
            if stop is not None and s1 > stop:
                continue
            q = quantity_from_record(json.loads(state))
            out[(a, b)] = out[(a, b)].merge(q) if (a, b) in out else q
        return out

    def pair_progress(self, point: int) -> dict[tuple[str, str], int]:
        """Per pair of policies at a point, the end of its folded replications."""
        return {(a, b): int(s) for a, b, s in self.con.execute(
            "SELECT policy_a, policy_b, MAX(stop) FROM pairs WHERE point = ? "
            "GROUP BY policy_a, policy_b", (point,))}

    def pending(self, point: int) -> list[tuple[str, int, float, np.ndarray]]:
        """The waiting scores at a point: ``(policy, start, shift, scores)``."""
        return [(pol, int(a), float(sh), np.frombuffer(bytes(d), dtype=np.dtype(dt)))
                for pol, a, sh, dt, d in self.con.execute(
                    "SELECT policy, start, shift, dtype, data FROM pending WHERE point = ? "
                    "ORDER BY policy, start", (point,))]

    def compact(self, point: int, policies: Iterable[str], stop: int) -> None:
        """Merge the accumulators of finished (point, policy) pairs into one
        ``0..stop-1`` row each, and their paired differences into one row per pair
        (the same merge, in the same order, as :meth:`summary` and :meth:`pairs`)."""
        pols = list(policies)
        merged = {p: self.summary(point, p, stop) for p in pols}
        pairs = {k: q for k, q in self.pairs(point).items() if k[0] in pols or k[1] in pols}
        spans = {k: self.con.execute(
            "SELECT MIN(start), MAX(stop) FROM pairs WHERE point = ? AND policy_a = ? "
            "AND policy_b = ?", (point, *k)).fetchone() for k in pairs}
        engines = {p: self.con.execute(
            "SELECT engine FROM accumulators WHERE point = ? AND policy = ? LIMIT 1",
            (point, p)).fetchone() for p in pols}
        with self._tx():
            for p, s in merged.items():
                if s.n != stop:
                    continue
                self.con.execute("DELETE FROM accumulators WHERE point = ? AND policy = ? "
                                 "AND stop <= ?", (point, p, stop))
                self.con.execute(
                    "INSERT INTO accumulators (point, policy, start, stop, engine, state) "
                    "VALUES (?, ?, 0, ?, ?, ?)",
                    (point, p, stop, (engines[p] or [None])[0], _dumps(summary_record(s))))
                self.con.execute("DELETE FROM pending WHERE point = ? AND policy = ?",
                                 (point, p))
            for (a, b), q in pairs.items():
                lo, hi = spans[(a, b)]
                if lo != 0 or hi - lo != q.n:
                    continue
                self.con.execute("DELETE FROM pairs WHERE point = ? AND policy_a = ? AND "
                                 "policy_b = ?", (point, a, b))
                self.con.execute(
                    "INSERT INTO pairs (point, policy_a, policy_b, start, stop, state) "
                    "VALUES (?, ?, ?, 0, ?, ?)", (point, a, b, hi, _dumps(quantity_record(q))))

    def replications_frame(self) -> pd.DataFrame:
        """All rows of ``replications`` as a DataFrame (JSON columns decoded to lists)."""
        df = pd.read_sql_query(
            "SELECT point, policy, replication, total_aoi, task_aoi, peak_aoi, attempted, "
            "successful, delivered, engine, log_weight FROM replications "
            "ORDER BY point, policy, replication",
            self.con)
        df["task_aoi"] = [json.loads(x) for x in df["task_aoi"]]
        df["peak_aoi"] = [json.loads(x) for x in df["peak_aoi"]]
        return df

    # -- runs ---------------------------------------------------------------
    def begin_run(self, backend: str, n_jobs: int, forced: bool) -> int:
        """Record the run's backend on its claim (a new ``running`` row if unclaimed)."""
        with self._tx():
            if self.run:
                self.con.execute("UPDATE runs SET backend = ?, n_jobs = ?, forced = ? "
                                 "WHERE run = ?", (backend, n_jobs, int(forced), self.run))
            else:
                self.run = claims.claim(self.con, self.path, forced,
                                        lambda rec: _insert_run(self.con, rec, forced))
                self.con.execute("UPDATE runs SET backend = ?, n_jobs = ? WHERE run = ?",
                                 (backend, n_jobs, self.run))
        m = self.meta()
        if not m.get("started_at"):
            self.set_meta({"started_at": now()})
        return self.run

    def end_run(self, run: int, status: str, replications_run: int,
                record: Mapping[str, Any] | None = None) -> None:
        t = now()
        with self._tx():
            self.con.execute(
                "UPDATE runs SET ended_at = ?, status = ?, replications_run = ?, record = ? "
                "WHERE run = ?",
                (t, status, replications_run, None if record is None else _dumps(record), run))
            self.con.execute("INSERT OR REPLACE INTO meta (key, value) VALUES ('ended_at', ?)",
                             (t,))
        if self.keep == "summary":
            # The waiting scores of a summary store come and go chunk by chunk: give
            # their pages back (a few MB at most; the rows of a rows store never go).
            try:
                self.con.execute("VACUUM")
            except sqlite3.OperationalError:  # a reader holds it: only larger, not wrong
                pass

    def runs(self) -> list[dict[str, Any]]:
        cur = self.con.execute("SELECT * FROM runs ORDER BY run")
        cols = [c[0] for c in cur.description]
        return [dict(zip(cols, r, strict=True)) for r in cur.fetchall()]


# ---------------------------------------------------------------------------
# opening
# ---------------------------------------------------------------------------
def unreadable(path: Path, e: BaseException) -> StoreError:
    """The error of a store whose rows or records cannot be read."""
    if isinstance(e, json.JSONDecodeError):
        return damaged(path, f"a stored record is not valid JSON ({e})")
    if isinstance(e, sqlite3.Error):
        return explain(path, e)
    return damaged(path, e)


def _insert_run(con: sqlite3.Connection, record: Mapping[str, Any], forced: bool) -> int:
    v = code_versions()
    claim = record["claim"]
    cur = con.execute(
        "INSERT INTO runs (started_at, status, code_version, source_hash, forced, pid, host, "
        "record) VALUES (?, 'running', ?, ?, ?, ?, ?, ?)",
        (now(), v["code_version"], v["source_hash"], int(forced), claim["pid"], claim["host"],
         _dumps(record)))
    return int(cur.lastrowid or 0)


def _check_is_store(path: Path, con: sqlite3.Connection, run: bool) -> dict[str, str]:
    tables = {r[0] for r in con.execute("SELECT name FROM sqlite_master WHERE type='table'")}
    if "meta" not in tables:
        raise StoreError("store", str(path), "is an SQLite database but not an aoi-des "
                         "campaign store (no meta table; a copy without its -wal file?); give "
                         "another store path")
    meta = {k: v for k, v in con.execute("SELECT key, value FROM meta")}
    if meta.get("format") != FORMAT:
        raise StoreError("store", str(path), "is an SQLite database but not an aoi-des "
                         "campaign store; give another store path")
    version = meta.get("schema_version")
    if version != SCHEMA_VERSION and (run or version not in READABLE_VERSIONS):
        raise StoreError("store", str(path), f"has schema version {version}, this aoi-des "
                         + (f"continues version {SCHEMA_VERSION} only (versions "
                            f"{', '.join(READABLE_VERSIONS)} can be read: campaign status, "
                            "summary, export); run the campaign into a new store"
                            if version in READABLE_VERSIONS else
                            f"reads versions {', '.join(READABLE_VERSIONS)}"))
    missing = {"points", "plans", "replications", "orders", "runs",
               *(SUMMARY_TABLES if version == "5" else ())} - tables
    if missing:
        raise damaged(path, f"the tables {', '.join(sorted(missing))} are missing")
    try:
        json.loads(meta.get("campaign_definition") or "{}")
    except json.JSONDecodeError as e:
        raise damaged(path, f"the campaign definition in its meta table is not valid JSON "
                      f"({e})") from None
    return meta


def _checked(path: Path, con: sqlite3.Connection, run: bool = False) -> dict[str, str]:
    integrity(con, path)
    try:
        return _check_is_store(path, con, run)
    except sqlite3.Error as e:
        raise explain(path, e) from None


def open_store(path: str | Path) -> CampaignStore:
    """Open an existing store for reading (status, summary, export).

    The store must pass ``PRAGMA quick_check``; a folder that cannot be
    written gives a read-only connection.
    """
    p = Path(path)
    kind = check_file(p)
    if kind == "missing":
        raise StoreError("store", str(p), "no such file" if p.parent.is_dir() else
                         f"no such file (its folder {str(p.parent)!r} does not exist)")
    if kind == "empty":
        raise StoreError("store", str(p), "is an empty file, not a campaign store")
    con = connect(p, write=False)
    try:
        _checked(p, con)
    except BaseException:
        con.close()
        raise
    return CampaignStore(p, con)


def _create(con: sqlite3.Connection, *, name: str, source: str, text: str,
            definition_hash: str, definition: Mapping[str, Any], seed: int) -> None:
    for stmt in _SCHEMA.strip().split(";"):
        if stmt.strip():
            con.execute(stmt)
    meta = {
        "format": FORMAT, "schema_version": SCHEMA_VERSION,
        "campaign_name": name, "campaign_source": source, "campaign_text": text,
        "campaign_hash": definition_hash, "campaign_definition": _dumps(definition),
        **code_versions(), "python_version": sys.version.split()[0], "root_seed": str(seed),
        "created_at": now(),
    }
    con.executemany("INSERT INTO meta (key, value) VALUES (?, ?)", list(meta.items()))


def _check_versions(p: Path, meta: Mapping[str, str]) -> None:
    """The code and library versions of the store must be this process's."""
    v = code_versions()
    if (meta.get("code_version"), meta.get("source_hash")) != (v["code_version"],
                                                               v["source_hash"]):
        raise StoreError(
            "store", str(p), f"was written by aoi-des {meta.get('code_version')} (source "
            f"{str(meta.get('source_hash'))[:12]}), this is {v['code_version']} (source "
            f"{v['source_hash'][:12]}); results would mix code versions; `force` continues "
            "anyway")
    # Stores older than a recorded library have no key for it: not compared.
    diff = [f"{k.removesuffix('_version')} {meta[k]} (store) != {v[k]} (here)"
            for k in sorted(v) if k.endswith("_version") and k != "code_version"
            and meta.get(k) is not None and meta[k] != v[k]]
    if diff:
        raise StoreError("store", str(p), f"was written with other libraries: {'; '.join(diff)}"
                         "; results would mix library versions; `force` continues anyway")


def open_for_run(path: str | Path, *, name: str, source: str, text: str, definition_hash: str,
                 definition: Mapping[str, Any], seed: int, force: bool = False
                 ) -> CampaignStore:
    """Create a store, or reopen one made by the same campaign definition, and claim it.

    In one ``BEGIN IMMEDIATE`` transaction (one process at a time): the
    tables are created if the file is new; the store must hold this
    campaign definition, and (unless ``force``) the code and library
    versions of this process; no live run may hold a claim
    (:mod:`aoi_des.experiments.claims`); then this run's claim is inserted
    (``CampaignStore.run``).
    """
    p = Path(path)
    check_file(p)
    con = connect(p, write=True)
    try:
        try:
            con.execute("BEGIN IMMEDIATE")
        except sqlite3.Error as e:
            raise explain(p, e) from None
        try:
            st = _open_in_tx(p, con, name=name, source=source, text=text,
                             definition_hash=definition_hash, definition=definition, seed=seed,
                             force=force)
            con.execute("COMMIT")
        except sqlite3.Error as e:
            raise explain(p, e) from None
        return st
    except BaseException:
        if con.in_transaction:
            con.execute("ROLLBACK")
        con.close()
        raise


def _open_in_tx(p: Path, con: sqlite3.Connection, *, name: str, source: str, text: str,
                definition_hash: str, definition: Mapping[str, Any], seed: int, force: bool
                ) -> CampaignStore:
    tables = {r[0] for r in con.execute("SELECT name FROM sqlite_master WHERE type='table'")}
    if not tables:
        _create(con, name=name, source=source, text=text, definition_hash=definition_hash,
                definition=definition, seed=seed)
    else:
        meta = _checked(p, con, run=True)
        if meta.get("campaign_hash") != definition_hash:
            raise StoreError(
                "store", str(p), f"holds another campaign definition (campaign "
                f"{meta.get('campaign_name')!r}, hash {str(meta.get('campaign_hash'))[:12]}; "
                f"this is {name!r}, hash {definition_hash[:12]}); give another store path")
        if not force:
            _check_versions(p, meta)
    run = claims.claim(con, p, force, lambda rec: _insert_run(con, rec, force))
    return CampaignStore(p, con, run)


__all__ = ["FORMAT", "CampaignStore", "StoreError", "check_file", "open_for_run", "open_store",
           "unreadable"]

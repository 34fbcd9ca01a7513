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
``accumulators``, ``pairs``, ``pending``
    Summary mode (``[replications] keep = "summary"``, the default): the
    accumulators per chunk of a (point, policy), the paired differences per
    pair of policies and the scores waiting for their pairs
    (:mod:`aoi_des.experiments.store.accumulator_tables`). Schema version 5
    added them.
``runs``
    One row per execution: start and end times [UTC ISO 8601], status
    (``running``, ``complete``, ``partial``, ``interrupted``, ``error``),
    backend, jobs, code version and source hash, ``forced``, pid, host. A
    ``running`` row is the claim of the one writer
    (:mod:`aoi_des.experiments.store.claims`).

Resuming needs the code version, source hash and the numpy, scipy and
simpy versions of the store, or ``force``. Each chunk of replications is
committed as it is handed over (a chunk of rows alone; the accumulators of
the chunks that completed together, up to
:data:`~aoi_des.experiments.run.driver.BATCH_CHUNKS`, in one transaction),
so a run stopped in any way (Ctrl-C, ``kill -9``, a crash) loses at most the
chunks in flight (``synchronous = FULL``: a committed chunk survives a power
loss too). The file-level checks (paths, integrity,
the ``-wal`` file) are in :mod:`aoi_des.experiments.store.file`.

A :class:`CampaignStore` is composed of parts that receive its connection
and its transaction: :attr:`CampaignStore.rows`
(:class:`~aoi_des.experiments.store.row_tables.RowTables`, the
``replications`` table) and :attr:`CampaignStore.accumulators`
(:class:`~aoi_des.experiments.store.accumulator_tables.AccumulatorTables`);
the points, plans, orders, payloads and runs are its own.
"""

from __future__ import annotations

import json
import sqlite3
import sys
from collections.abc import Callable, Iterable, Iterator, Mapping
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from aoi_des.engines.records import OrderInfo
from aoi_des.errors import StoreError, check_path
from aoi_des.experiments.provenance import code_versions, now
from aoi_des.experiments.store import claims
from aoi_des.experiments.store.accumulator_tables import (
    ACCUMULATOR_SCHEMA,
    ACCUMULATOR_TABLES,
    AccumulatorTables,
)
from aoi_des.experiments.store.file import (
    check_file,
    connect,
    connect_reader,
    damaged,
    dumps,
    explain,
    integrity,
)
from aoi_des.experiments.store.row_tables import RowTables

FORMAT = "aoi-des-campaign-store"
SCHEMA_VERSION = "5"
#: Schema versions :func:`open_store` reads (a version-3 store has no stored
#: payloads and was made with the replication streams of its version; versions
#: 3 and 4 have rows only: they can be summarized and exported, not resumed).
READABLE_VERSIONS = ("3", "4", SCHEMA_VERSION)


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


def index_runs(indices: Iterable[int] | np.ndarray) -> list[tuple[int, int]]:
    """Sorted unique replication indices as maximal runs ``[a, b)``."""
    idx = np.unique(np.asarray(list(indices) if not isinstance(indices, np.ndarray)
                               else indices, dtype=np.int64))
    if idx.size == 0:
        return []
    breaks = np.flatnonzero(np.diff(idx) != 1) + 1
    starts = np.concatenate([[0], breaks])
    ends = np.concatenate([breaks, [idx.size]])
    return [(int(idx[a]), int(idx[b - 1]) + 1) for a, b in zip(starts, ends, strict=True)]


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
    """An open campaign store (use :func:`open_for_run` or :func:`open_store`).

    Attributes
    ----------
    path : Path
    con : sqlite3.Connection
    run : int
        The run that claimed the store (:func:`open_for_run`), 0 for a reader.
    rows : RowTables
        The per-replication rows.
    accumulators : AccumulatorTables
        The summary-mode accumulators, pairs and waiting scores.
    """

    def __init__(self, path: Path, con: sqlite3.Connection, run: int = 0) -> None:
        self.path = path
        self.con = con
        self.run = run
        self._tables: set[str] | None = None
        self._depth = 0  # nesting of batch(): only the outermost commits
        self.rows = RowTables(con, self.batch)
        self.accumulators = AccumulatorTables(con, self.batch, self.has_table("accumulators"))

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

    def has_table(self, name: str) -> bool:
        """Whether the store has the table ``name`` (older schemas lack some)."""
        if self._tables is None:
            self._tables = {r[0] for r in self.con.execute(
                "SELECT name FROM sqlite_master WHERE type='table'")}
        return name in self._tables

    # -- metadata -----------------------------------------------------------
    def meta(self) -> dict[str, str]:
        return {k: v for k, v in self.con.execute("SELECT key, value FROM meta")}

    def set_meta(self, values: Mapping[str, Any]) -> None:
        with self.batch():
            self.con.executemany("INSERT OR REPLACE INTO meta (key, value) VALUES (?, ?)",
                                 [(k, None if v is None else str(v)) for k, v in values.items()])

    def definition(self) -> dict[str, Any]:
        """The campaign definition the store was made for (its JSON in ``meta``)."""
        return dict(json.loads(self.meta().get("campaign_definition") or "{}"))

    @property
    def keep(self) -> str:
        """``"summary"`` or ``"rows"``: what the campaign's definition keeps (rows before
        schema version 5)."""
        if not self.accumulators.present:
            return "rows"
        return str(self.definition().get("keep", "rows"))

    # -- transactions -------------------------------------------------------
    @contextmanager
    def batch(self) -> Iterator[None]:
        """A context in which the writes are one transaction (one commit, one sync).

        For many small writes that belong together (the plans of one planning
        task): all of them are stored, or none if the block raises. Every
        write method opens one too, which inside a batch is part of it.
        """
        if self._depth == 0:
            self.con.execute("BEGIN IMMEDIATE")
        self._depth += 1
        ok = False
        try:
            yield
            ok = True
        finally:
            self._depth -= 1
            if self._depth == 0:
                self.con.execute("COMMIT" if ok else "ROLLBACK")

    # -- what is done -------------------------------------------------------
    def done_runs(self) -> dict[tuple[int, str], list[tuple[int, int]]]:
        """Per (point, policy) the replications stored, as sorted runs ``[a, b)``
        (of the rows, or of the accumulators' ranges)."""
        out = {key: index_runs(idx) for key, idx in self.rows.all_indices().items()}
        for key, ranges in self.accumulators.ranges().items():
            have = out.setdefault(key, [])
            for a, b in ranges:  # sorted, disjoint: adjacent ranges join
                if have and have[-1][1] == a:
                    have[-1] = (have[-1][0], b)
                else:
                    have.append((a, b))
        return out

    def count(self) -> int:
        """Replications stored: rows, or replications accumulated (summary mode)."""
        n = int(self.con.execute("SELECT COUNT(*) FROM replications").fetchone()[0])
        return n + self.accumulators.count()

    # -- points and plans ---------------------------------------------------
    def insert_points(self, points: Iterable[Mapping[str, Any]], policies: Iterable[str]) -> None:
        """Rows of the points (``point``, ``origin``, ``overrides``, ``grid``) and their plans.

        A point the store holds keeps its status and scenario and takes the
        given origin, overrides and grid values (those of a grown definition).
        """
        pols = list(policies)
        with self.batch():
            for p in points:
                self.con.execute(
                    "INSERT INTO points (point, origin, overrides, grid, status, updated_at) "
                    "VALUES (?, ?, ?, ?, 'pending', ?) ON CONFLICT (point) DO UPDATE SET "
                    "origin = excluded.origin, overrides = excluded.overrides, "
                    "grid = excluded.grid",
                    (p["point"], p["origin"], dumps(p["overrides"]), dumps(p["grid"]), now()))
                self.con.executemany(
                    "INSERT OR IGNORE INTO plans (point, policy, status) VALUES (?, ?, 'pending')",
                    [(p["point"], pol) for pol in pols])

    def set_point(self, point: int, status: str, error: str | None = None,
                  scenario: Mapping[str, Any] | None = None) -> None:
        with self.batch():
            self.con.execute(
                "UPDATE points SET status = ?, error = ?, scenario = COALESCE(?, scenario), "
                "updated_at = ? WHERE point = ?",
                (status, error, None if scenario is None else dumps(scenario), now(), point))
            if status == "failed":
                self.con.execute(
                    "UPDATE plans SET status = 'failed', error = ?, updated_at = ? "
                    "WHERE point = ? AND status != 'done'", (error, now(), point))

    def set_plan(self, point: int, policy: str, status: str, *, error: str | None = None,
                 expected_exact: float | None = None, expected_approx: float | None = None,
                 plan: Mapping[str, Any] | None = None, replications: int | None = None,
                 target_met: bool | None = None) -> None:
        with self.batch():
            self.con.execute(
                "UPDATE plans SET status = ?, error = ?, "
                "expected_exact = COALESCE(?, expected_exact), "
                "expected_approx = COALESCE(?, expected_approx), plan = COALESCE(?, plan), "
                "replications = ?, target_met = ?, updated_at = ? "
                "WHERE point = ? AND policy = ?",
                (status, error, expected_exact, expected_approx,
                 None if plan is None else dumps(plan), replications,
                 None if target_met is None else int(target_met), now(), point, policy))

    def set_payloads(self, point: int, policy: str, payloads: Mapping[int, bytes]) -> None:
        """Keep the planned payloads of a (point, policy) (:mod:`aoi_des.engines.codec`).

        Key ``-1``: the plan of a deterministic policy; ``k >= 0``: order
        ``k`` of a randomized policy. Replaces what was stored before.
        """
        with self.batch():
            self.con.execute('DELETE FROM payloads WHERE point = ? AND policy = ?',
                             (point, policy))
            self.con.executemany(
                'INSERT INTO payloads (point, policy, "order", data) VALUES (?, ?, ?, ?)',
                [(point, policy, int(k), sqlite3.Binary(v)) for k, v in payloads.items()])

    def payloads(self, point: int, policy: str) -> dict[int, bytes]:
        """The stored payloads of a (point, policy), by order (``-1``: a plan)."""
        if not self.has_table("payloads"):  # a schema-3 store (read only)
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

    def orders(self, point: int, policy: str) -> dict[int, OrderInfo]:
        """The stored orders of a randomized policy at a point, by index."""
        rows = self.con.execute(
            'SELECT "order", record FROM orders WHERE point = ? AND policy = ? ORDER BY "order"',
            (point, policy)).fetchall()
        return {int(k): OrderInfo.from_record(json.loads(r)) for k, r in rows}

    # -- runs ---------------------------------------------------------------
    def begin_run(self, backend: str, n_jobs: int, forced: bool) -> int:
        """Record the run's backend on its claim (a new ``running`` row if unclaimed)."""
        with self.batch():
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
        with self.batch():
            self.con.execute(
                "UPDATE runs SET ended_at = ?, status = ?, replications_run = ?, record = ? "
                "WHERE run = ?",
                (t, status, replications_run, None if record is None else dumps(record), run))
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
         dumps(record)))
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
               *(ACCUMULATOR_TABLES if version == "5" else ())} - tables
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

    The store must pass ``PRAGMA quick_check``; a store or folder that
    cannot be written is read without writing anything beside it
    (:func:`~aoi_des.experiments.store.file.connect_reader`).
    """
    check_path(StoreError, "store_path", path)
    p = Path(path)
    kind = check_file(p)
    if kind == "missing":
        raise StoreError("store", str(p), "no such file" if p.parent.is_dir() else
                         f"no such file (its folder {str(p.parent)!r} does not exist)")
    if kind == "empty":
        raise StoreError("store", str(p), "is an empty file, not a campaign store")
    con = connect_reader(p)
    try:
        _checked(p, con)
    except BaseException:
        con.close()
        raise
    return CampaignStore(p, con)


def _create(con: sqlite3.Connection, *, name: str, source: str, text: str,
            definition_hash: str, definition: Mapping[str, Any], seed: int) -> None:
    for stmt in (_SCHEMA + ACCUMULATOR_SCHEMA).strip().split(";"):
        if stmt.strip():
            con.execute(stmt)
    meta = {
        "format": FORMAT, "schema_version": SCHEMA_VERSION,
        "campaign_name": name, "campaign_source": source, "campaign_text": text,
        "campaign_hash": definition_hash, "campaign_definition": dumps(definition),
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


Grow = Callable[[Mapping[str, Any], list[dict[str, Any]], str | None], Any]
"""``grow(stored_definition, stored_points, stored_name)``: how a campaign grows the
store's, as a :class:`~aoi_des.experiments.study.campaign.Growth` (``points``: stored
index -> new index, ``more_replications``, ``changes``), or a raised error naming what
changed."""

#: Tables with a ``point`` column (renumbered when a campaign grows).
POINT_TABLES = ("points", "plans", "replications", "orders", "payloads", *ACCUMULATOR_TABLES)


def open_for_run(path: str | Path, *, name: str, source: str, text: str, definition_hash: str,
                 definition: Mapping[str, Any], seed: int, force: bool = False,
                 grow: Grow | None = None) -> CampaignStore:
    """Create a store, or reopen one made by the same campaign definition, and claim it.

    In one ``BEGIN IMMEDIATE`` transaction (one process at a time): the
    tables are created if the file is new; the store must hold this
    campaign definition -- or one that ``grow`` accepts: then the store
    takes the grown definition, its points are renumbered to the grown
    expansion (so that the store is the one a fresh run of it makes) and, if
    the replication rule changed, its finished (point, policy) pairs are
    reopened -- and (unless ``force``) the code and library versions of this
    process; no live run may hold a claim
    (:mod:`aoi_des.experiments.store.claims`); then this run's claim is
    inserted (``CampaignStore.run``).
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
                             force=force, grow=grow)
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
                definition_hash: str, definition: Mapping[str, Any], seed: int, force: bool,
                grow: Grow | None = None) -> CampaignStore:
    tables = {r[0] for r in con.execute("SELECT name FROM sqlite_master WHERE type='table'")}
    if not tables:
        _create(con, name=name, source=source, text=text, definition_hash=definition_hash,
                definition=definition, seed=seed)
    else:
        meta = _checked(p, con, run=True)
        if not force:
            _check_versions(p, meta)
        if meta.get("campaign_hash") != definition_hash:
            if grow is None:
                raise StoreError(
                    "store", str(p), f"holds another campaign definition (campaign "
                    f"{meta.get('campaign_name')!r}, hash "
                    f"{str(meta.get('campaign_hash'))[:12]}; this is {name!r}, hash "
                    f"{definition_hash[:12]}); give another store path")
            run = claims.claim(con, p, force, lambda rec: _insert_run(con, rec, force))
            store = CampaignStore(p, con, run)
            growth = grow(json.loads(meta.get("campaign_definition") or "{}"), store.points(),
                          meta.get("campaign_name"))
            _grow(con, meta, growth, name=name, source=source, text=text,
                  definition_hash=definition_hash, definition=definition)
            return store
    run = claims.claim(con, p, force, lambda rec: _insert_run(con, rec, force))
    return CampaignStore(p, con, run)


def _grow(con: sqlite3.Connection, meta: Mapping[str, str], growth: Any, *, name: str,
          source: str, text: str, definition_hash: str, definition: Mapping[str, Any]) -> None:
    """Take a grown definition (in the open transaction): renumber, reopen, record."""
    tables = {r[0] for r in con.execute("SELECT name FROM sqlite_master WHERE type='table'")}
    present = [t for t in POINT_TABLES if t in tables]
    mapping = {int(a): int(b) for a, b in growth.points.items()}
    if any(a != b for a, b in mapping.items()):
        # Through negative indices, so that no two rows share a key on the way; the
        # plans' reference to their point is checked at the commit.
        con.execute("PRAGMA defer_foreign_keys = ON")
        for t in present:
            con.execute(f"UPDATE {t} SET point = -1 - point")  # table names, not input
        for t in present:
            con.executemany(f"UPDATE {t} SET point = ? WHERE point = ?",
                            [(b, -1 - a) for a, b in mapping.items()])
    if growth.more_replications:
        con.execute("UPDATE plans SET status = 'planned', target_met = NULL, updated_at = ? "
                    "WHERE status = 'done'", (now(),))
    history = json.loads(meta.get("campaign_history") or "[]")
    history.append({"hash": meta.get("campaign_hash"), "name": meta.get("campaign_name"),
                    "until": now(), "grown_by": list(growth.changes)})
    values = {"campaign_name": name, "campaign_source": source, "campaign_text": text,
              "campaign_hash": definition_hash, "campaign_definition": dumps(definition),
              "campaign_history": dumps(history)}
    con.executemany("INSERT OR REPLACE INTO meta (key, value) VALUES (?, ?)",
                    list(values.items()))


__all__ = ["FORMAT", "READABLE_VERSIONS", "SCHEMA_VERSION", "CampaignStore", "PlanRow",
           "index_runs", "open_for_run", "open_store", "unreadable"]

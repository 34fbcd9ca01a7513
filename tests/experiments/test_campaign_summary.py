"""Campaigns in summary mode (``[replications] keep = "summary"``, the default).

Kinds:

* agreement with the rows: a campaign run with ``keep = "rows"`` and with
  ``keep = "summary"`` gives the same ``campaign_summary``,
  ``campaign_paired`` and ``campaign_status`` tables -- means, intervals and
  paired intervals to 1e-12 relative, the deviations in SE to 1e-9 (a
  difference of near-equal means over an SE amplifies their rounding) --
  with naive and importance sampling and a randomized policy;
* resume: a run stopped after any chunk (and one killed with SIGKILL) and
  resumed gives the accumulators of an uninterrupted run, no chunk and no
  pair counted twice;
* the sequential rule stops at the same counts in both modes;
* the file key (default, refusals), the export refusal, the store layout
  (schema 5 tables, one row per finished (point, policy)).
"""

from __future__ import annotations

import json
import sqlite3
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pytest
from test_store import kill_9_after  # tests/experiments/ is on sys.path

from aoi_des.errors import CampaignError, StoreError
from aoi_des.experiments.run.runner import run_campaign
from aoi_des.experiments.store.accumulator_tables import AccumulatorTables
from aoi_des.experiments.store.store import SCHEMA_VERSION, open_store
from aoi_des.experiments.study.campaign import DEFINITION_VERSION, campaign_from_dict, load_campaign
from aoi_des.experiments.tables.reports import (
    campaign_paired,
    campaign_status,
    campaign_summary,
    export,
    replications_frame,
)

REL = 1e-12
STATS = ["mean", "std", "se", "ci_low", "ci_high", "half_width", "relative_half_width",
         "events", "effective_sample_size", "expected_exact", "expected_approx",
         "diff_mean", "diff_std", "diff_se", "diff_ci_low", "diff_ci_high",
         "reduction_by_reference_pct"]
DEVIATIONS = ["dev_exact_se", "dev_approx_se"]
EXACT = ["point", "policy", "replications", "confidence", "estimator", "reliable", "note",
         "orders", "target_met", "status", "n_cycles", "reference", "diff_n", "diff_orders",
         "error"]
PAIRED = ["diff_mean", "diff_std", "diff_se", "diff_ci_low", "diff_ci_high"]

#: quick_campaign (p_th 0.9 and 0.99) with a randomized policy in orders of 20 replications.
QUICK = {"policies": ["dp", "greedy", "random"], "replications_per_order": 20,
         "replications.count": 300}


def campaign(keep: str | None = None, **over: Any) -> Any:
    o = {**QUICK, **over}
    if keep is not None:
        o["replications.keep"] = keep
    return load_campaign("quick_campaign", o)


def run_both(tmp_path: Path, **over: Any) -> tuple[Path, Path]:
    paths = []
    for keep in ("rows", "summary"):
        p = tmp_path / f"{keep}.sqlite"
        rec = run_campaign(campaign(keep, **over), p, n_jobs=2, progress=False)
        assert rec.status == "complete"
        paths.append(p)
    return paths[0], paths[1]


def assert_close(a: pd.DataFrame, b: pd.DataFrame, cols: list[str], rel: float = REL) -> None:
    x, y = a[cols].to_numpy(float), b[cols].to_numpy(float)
    assert (np.isnan(x) == np.isnan(y)).all()
    ok = ~np.isnan(x)
    np.testing.assert_allclose(y[ok], x[ok], rtol=rel, atol=0)


def assert_same_summaries(rows: Path, summ: Path) -> None:
    a, b = campaign_summary(rows), campaign_summary(summ)
    assert list(a.columns) == list(b.columns)
    assert_close(a, b, STATS)
    assert_close(a, b, DEVIATIONS, 1e-9)
    pd.testing.assert_frame_equal(a[EXACT].astype(object), b[EXACT].astype(object))
    pa, pb = campaign_paired(rows), campaign_paired(summ)
    assert list(pa.columns) == list(pb.columns)
    assert_close(pa, pb, PAIRED)
    same = ["point", "policy_a", "policy_b", "diff_n", "estimator", "diff_orders"]
    pd.testing.assert_frame_equal(pa[same], pb[same])


def accumulated(path: Path) -> dict[Any, Any]:
    """Every (point, policy)'s merged accumulators and every pair's, as plain records."""
    from aoi_des.experiments.stats.accumulators import quantity_record, summary_record
    with open_store(path) as st:
        out: dict[Any, Any] = {
            (p.point, p.policy): summary_record(st.accumulators.summary(p.point, p.policy))
            for p in st.plans()}
        for pt in {p.point for p in st.plans()}:
            out.update({(pt, *k): quantity_record(q) for k, q in st.accumulators.pairs(pt).items()})
    return out


def assert_same_records(a: Any, b: Any) -> None:
    """Equal, floats to 1e-12 relative (importance sampling merges chunks by range)."""
    if isinstance(a, dict):
        assert a.keys() == b.keys()
        for k in a:
            assert_same_records(a[k], b[k])
    elif isinstance(a, list):
        assert len(a) == len(b)
        for x, y in zip(a, b, strict=True):
            assert_same_records(x, y)
    elif isinstance(a, float):
        assert a == pytest.approx(b, rel=REL, abs=1e-300, nan_ok=True)
    else:
        assert a == b


# --------------------------------------------------------------------------- #
# the file key
# --------------------------------------------------------------------------- #
def test_summary_is_the_default_and_part_of_the_definition() -> None:
    c = load_campaign("quick_campaign")
    assert c.keep == "summary"
    d = c.definition()
    assert d["keep"] == "summary" and d["definition_version"] == DEFINITION_VERSION == 5
    assert c.record()["replications"]["keep"] == "summary"
    rows = load_campaign("quick_campaign", {"replications.keep": "rows"})
    assert rows.keep == "rows" and rows.definition_hash != c.definition_hash


@pytest.mark.parametrize("value", ["row", 3, "all"])
def test_an_unknown_keep_is_one_line_naming_the_key(value: Any) -> None:
    with pytest.raises(CampaignError) as e:
        load_campaign("quick_campaign", {"replications.keep": value})
    msg = str(e.value)
    assert "replications.keep" in msg and str(value) in msg and "\n" not in msg
    assert "summary" in msg and "rows" in msg


def test_campaign_show_shows_keep(capsys: pytest.CaptureFixture[str]) -> None:
    from aoi_des.cli import main as cli
    assert cli.main(["campaign", "show", "quick_campaign", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["replications"]["keep"] == "summary"
    assert cli.main(["campaign", "show", "quick_campaign", "--set",
                     "replications.keep=rows"]) == 0
    assert "the store keeps rows" in capsys.readouterr().out


# --------------------------------------------------------------------------- #
# summary mode = row mode
# --------------------------------------------------------------------------- #
@pytest.mark.parametrize("estimator", ["naive", "importance"])
def test_a_campaign_gives_the_same_tables_both_ways(tmp_path: Path, estimator: str) -> None:
    rows, summ = run_both(tmp_path, estimator=estimator)
    s = campaign_summary(summ)
    assert set(s.estimator) == {estimator}
    assert s[s.policy == "random"].orders.tolist() == [15, 15]
    assert (campaign_paired(summ).diff_n == 300).all()
    assert_same_summaries(rows, summ)
    for ref in ("greedy", "random"):  # paired the other way round, and against a pool
        a, b = campaign_summary(rows, reference=ref), campaign_summary(summ, reference=ref)
        assert_close(a, b, STATS)
        pd.testing.assert_frame_equal(a[EXACT].astype(object), b[EXACT].astype(object))
    sa, sb = campaign_status(rows), campaign_status(summ)
    assert sa["pairs"] == sb["pairs"]
    assert sa["counts"] == sb["counts"] and sb["counts"]["replications_stored"] == 1800
    assert (sa["keep"], sb["keep"]) == ("rows", "summary")


def test_the_summary_store_layout(tmp_path: Path) -> None:
    path = tmp_path / "s.sqlite"
    run_campaign(campaign(), path, n_jobs=1, progress=False)
    with open_store(path) as st:
        assert st.meta()["schema_version"] == SCHEMA_VERSION == "5"
        assert st.keep == "summary"
        con = st.con
        assert con.execute("SELECT COUNT(*) FROM replications").fetchone()[0] == 0
        # finished: one accumulator row per (point, policy), one row per pair, nothing waiting
        assert con.execute("SELECT point, policy, start, stop FROM accumulators ORDER BY "
                           "point, policy").fetchall() == [
            (p, pol, 0, 300) for p in (0, 1) for pol in ("dp", "greedy", "random")]
        assert con.execute("SELECT point, policy_a, policy_b, start, stop FROM pairs ORDER BY "
                           "point, policy_a, policy_b").fetchall() == [
            (p, a, b, 0, 300) for p in (0, 1)
            for a, b in (("dp", "greedy"), ("dp", "random"), ("greedy", "random"))]
        assert con.execute("SELECT COUNT(*) FROM pending").fetchone()[0] == 0
        assert len(st.orders(0, "random")) == 15  # kept: the figures read the orders' values


def test_export_of_a_summary_store_is_refused_in_one_line(tmp_path: Path) -> None:
    path = tmp_path / "s.sqlite"
    run_campaign(campaign(**{"replications.count": 20}), path, n_jobs=1, progress=False)
    for call in (lambda: export(path, "csv", tmp_path / "out.csv"),
                 lambda: replications_frame(path)):
        with pytest.raises(StoreError) as e:
            call()
        msg = str(e.value)
        assert str(path) in msg and 'keep = "rows"' in msg and "\n" not in msg
    assert not (tmp_path / "out.csv").exists()


# --------------------------------------------------------------------------- #
# resume
# --------------------------------------------------------------------------- #
@pytest.mark.parametrize("after", [pytest.param(1, marks=pytest.mark.slow), 4,
                                   pytest.param(5, marks=pytest.mark.slow),
                                   pytest.param(8, marks=pytest.mark.slow)])
def test_a_run_stopped_after_any_chunk_resumes_to_the_same_accumulators(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch, after: int) -> None:
    over = {"replications.count": 6000, "policies": ["dp", "greedy", "random"]}
    ref = tmp_path / "ref.sqlite"
    run_campaign(campaign(**over), ref, n_jobs=1, progress=False)

    path = tmp_path / "stopped.sqlite"
    orig = AccumulatorTables.add_summary
    calls = {"n": 0, "pending": 0}

    def add(self: Any, *a: Any, **kw: Any) -> None:
        if calls["n"] == after:  # the chunk in flight when the run stops is lost
            calls["pending"] = self.con.execute("SELECT COUNT(*) FROM pending").fetchone()[0]
            raise KeyboardInterrupt
        calls["n"] += 1
        orig(self, *a, **kw)

    monkeypatch.setattr(AccumulatorTables, "add_summary", add)
    with pytest.raises(KeyboardInterrupt):
        run_campaign(campaign(**over), path, n_jobs=1, progress=False)
    monkeypatch.setattr(AccumulatorTables, "add_summary", orig)
    with open_store(path) as st:
        stopped = st.count()
    assert 0 < stopped < 6 * 6000
    rec = run_campaign(campaign(**over), path, n_jobs=1, progress=False)
    assert rec.status == "complete" and rec.replications_run == 6 * 6000 - stopped
    assert_same_records(accumulated(path), accumulated(ref))
    a, b = campaign_summary(ref), campaign_summary(path)
    assert_close(a, b, STATS)
    pd.testing.assert_frame_equal(a[EXACT].astype(object), b[EXACT].astype(object))
    if after == 4:  # the policies were out of step: scores waited in the store
        assert calls["pending"] > 0


@pytest.mark.slow
def test_kill_9_then_resume_equals_an_uninterrupted_run(tmp_path: Path) -> None:
    store = tmp_path / "killed.sqlite"
    total = 4 * 600
    kill_9_after(store, ["--set", "link=los-nlos", "--set", "replications.count=600"],
                 "SELECT COALESCE(SUM(stop - start), 0) FROM accumulators")
    with open_store(store) as st:
        killed = st.count()
    assert 300 <= killed < total

    c = load_campaign("quick_campaign", {"link": "los-nlos", "replications.count": 600})
    rec = run_campaign(c, store, n_jobs=2, progress=False)
    assert rec.status == "complete" and rec.replications_run == total - killed
    ref = tmp_path / "ref.sqlite"
    run_campaign(c, ref, n_jobs=2, progress=False)
    assert accumulated(store) == accumulated(ref)  # naive sampling: exact integer sums


# --------------------------------------------------------------------------- #
# sequential stopping
# --------------------------------------------------------------------------- #
@pytest.mark.slow
def test_a_sequential_campaign_stops_at_the_same_counts_both_ways(tmp_path: Path) -> None:
    paths = []
    for keep in ("rows", "summary"):
        doc = {"scenario": "paper", "policies": ["dp", "greedy", "random"], "seed": 12345,
               "replications_per_order": 20, "overrides": {"timing.horizon_slots": 6000},
               "grid": {"sensing.p_th": [0.9, 0.99]},
               "replications": {"relative_half_width": 0.002, "min": 200, "max": 40000,
                                "batch": 200, "keep": keep}}
        c = campaign_from_dict(doc)
        p = tmp_path / f"{keep}.sqlite"
        run_campaign(c, p, n_jobs=2, progress=False)
        paths.append(p)
    rows, summ = paths
    n = campaign_summary(rows).replications
    assert (n > 200).all() and (n < 40000).all()
    assert campaign_summary(summ).replications.tolist() == n.tolist()
    assert_same_summaries(rows, summ)


# --------------------------------------------------------------------------- #
# older stores
# --------------------------------------------------------------------------- #
def test_a_schema_4_store_is_read_as_rows(tmp_path: Path) -> None:
    path = tmp_path / "old.sqlite"
    c = campaign("rows", **{"replications.count": 20})
    run_campaign(c, path, n_jobs=1, progress=False)
    con = sqlite3.connect(path)
    with con:
        for t in ("accumulators", "pairs", "pending"):
            con.execute(f"DROP TABLE {t}")
        d = json.loads(con.execute("SELECT value FROM meta WHERE key = "
                                   "'campaign_definition'").fetchone()[0])
        del d["keep"]
        con.execute("UPDATE meta SET value = ? WHERE key = 'campaign_definition'",
                    (json.dumps(d),))
        con.execute("UPDATE meta SET value = '4' WHERE key = 'schema_version'")
    con.close()
    with open_store(path) as st:
        assert st.keep == "rows" and st.count() == 120
    assert campaign_status(path)["keep"] == "rows"
    assert campaign_summary(path).replications.tolist() == [20] * 6
    assert (campaign_paired(path).diff_n == 20).all()
    assert export(path, "csv", tmp_path / "old.csv") == 120
    with pytest.raises(StoreError, match="has schema version 4, this aoi-des continues "
                                         "version 5 only"):
        run_campaign(c, path, n_jobs=1, progress=False)

"""Campaign files: grid expansion, validation, per-point failures, and the CLI.

Exact-value tests of the expansion on fixed inputs; validation tests check
the one-line message names the key (and the suggestion); the run tests use
the real planner and Monte Carlo engine on short horizons.
"""

from __future__ import annotations

import copy
import csv
import json
import math
import textwrap
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import aoi_des
from aoi_des.cli import main as cli
from aoi_des.errors import AoiDesError, CampaignError, UnknownKeyError
from aoi_des.experiments.run import runner
from aoi_des.experiments.run.runner import run_campaign
from aoi_des.experiments.stats.estimators import sampling_target
from aoi_des.experiments.study.campaign import bundled_campaigns, campaign_from_dict, load_campaign
from aoi_des.experiments.study.grid import expand_values
from aoi_des.experiments.tables.reports import campaign_status, campaign_summary, replications_frame

BASE: dict[str, Any] = {
    "scenario": "paper",
    "policies": ["dp"],
    "seed": 7,
    "replications": {"count": 20},
}


def doc(**kw: Any) -> dict[str, Any]:
    d = copy.deepcopy(BASE)
    d.update(kw)
    return d


# ---------------------------------------------------------------------------
# grid expansion
# ---------------------------------------------------------------------------
def test_lists_expand_as_cartesian_product_last_key_fastest() -> None:
    c = campaign_from_dict(doc(grid={"radio.snr_threshold_db": [10.0, 20.0],
                                     "sensing.p_th": [0.9, 0.99, 0.999]}))
    got = [(p.grid["radio.snr_threshold_db"], p.grid["sensing.p_th"]) for p in c.points]
    assert got == [(10.0, 0.9), (10.0, 0.99), (10.0, 0.999),
                   (20.0, 0.9), (20.0, 0.99), (20.0, 0.999)]
    assert [p.index for p in c.points] == list(range(6))
    assert c.n_pairs == 6


def test_nested_and_quoted_keys_are_the_same_key() -> None:
    a = campaign_from_dict(doc(grid={"sensing": {"p_th": [0.9, 0.99]}},
                               overrides={"timing": {"horizon_slots": 3000}}))
    b = campaign_from_dict(doc(grid={"sensing.p_th": [0.9, 0.99]},
                               overrides={"timing.horizon_slots": 3000}))
    assert a.points == b.points
    assert a.overrides == b.overrides == {"timing.horizon_slots": 3000}
    assert a.definition_hash == b.definition_hash


def test_linear_range_with_num_and_with_step() -> None:
    assert expand_values("g", {"start": 10, "stop": 40, "num": 4}, float) == [10.0, 20.0, 30.0,
                                                                              40.0]
    # stop is included when the step lands on it; integer fields stay ints.
    v = expand_values("g", {"start": 10000, "stop": 60000, "step": 10000}, int)
    assert v == [10000, 20000, 30000, 40000, 50000, 60000]
    assert all(type(x) is int for x in v)
    assert expand_values("g", {"start": 0.1, "stop": 0.35, "step": 0.1}, float) == [0.1, 0.2, 0.3]


def test_log_range() -> None:
    v = expand_values("g", {"start": 1e-3, "stop": 1e-1, "num": 3, "scale": "log"}, float)
    assert v == [0.001, 0.01, 0.1]


def test_log1m_range_is_even_in_log10_of_one_minus_x() -> None:
    v = expand_values("g", {"start": 0.9, "stop": 0.9999, "num": 7, "scale": "log1m"}, float)
    assert v[0] == 0.9 and v[2] == 0.99 and v[4] == 0.999 and v[-1] == 0.9999
    np.testing.assert_allclose(np.log10(1 - np.array(v)), np.linspace(-1, -4, 7), atol=1e-9)


def test_integer_field_rounds_log_values() -> None:
    v = expand_values("g", {"start": 1000, "stop": 100000, "num": 3, "scale": "log"}, int)
    assert v == [1000, 10000, 100000]


def test_extra_points_are_appended_and_take_base_values_for_missing_columns() -> None:
    c = campaign_from_dict(doc(
        overrides={"radio.snr_threshold_db": 15.0},
        grid={"sensing.p_th": [0.9, 0.99]},
        points=[{"sensing.p_th": 0.5}, {"sensing.xi_per_m": 0.02}]))
    assert [p.origin for p in c.points] == ["grid", "grid", "points[0]", "points[1]"]
    assert c.grid_columns == ["sensing.p_th", "sensing.xi_per_m"]
    # paper.toml: p_th = 0.99, xi = 0.01
    assert c.points[2].grid == {"sensing.p_th": 0.5, "sensing.xi_per_m": 0.01}
    assert c.points[3].grid == {"sensing.p_th": 0.99, "sensing.xi_per_m": 0.02}
    assert c.points[3].overrides == {"sensing.xi_per_m": 0.02}
    sc = c.scenario_for(3)
    assert sc.sensing.xi_per_m == 0.02 and sc.radio.snr_threshold_db == 15.0


def test_only_extra_points_is_a_campaign() -> None:
    c = campaign_from_dict(doc(points=[{}]))
    assert len(c.points) == 1 and c.points[0].grid == {}


def test_definition_hash_ignores_name_and_description_but_not_the_seed() -> None:
    a = campaign_from_dict(doc(grid={"sensing.p_th": [0.9]}, name="a", description="x"))
    b = campaign_from_dict(doc(grid={"sensing.p_th": [0.9]}, name="b"))
    c = campaign_from_dict(doc(grid={"sensing.p_th": [0.9]}, seed=8))
    assert a.definition_hash == b.definition_hash != c.definition_hash
    assert a.id.startswith("a-") and len(a.definition_hash) == 64


def test_base_scenario_path_is_relative_to_the_campaign_file(tmp_path: Path) -> None:
    from aoi_des.config.schema import bundled_dir

    (tmp_path / "sub").mkdir()
    (tmp_path / "sub" / "mine.toml").write_text((bundled_dir() / "paper.toml").read_text())
    f = tmp_path / "c.toml"
    f.write_text('scenario = "sub/mine.toml"\n[grid]\n"sensing.p_th" = [0.9]\n'
                 "[replications]\ncount = 5\n")
    c = load_campaign(f)
    assert c.scenario_source.endswith("sub/mine.toml")
    assert c.name == "c" and c.text == f.read_text()


def test_set_overrides_on_a_campaign() -> None:
    c = load_campaign("quick_campaign", {"replications.count": 50, "seed": 3,
                                         "overrides.timing.horizon_slots": 3000,
                                         "grid.sensing.p_th": [0.95]})
    assert c.rule.count == 50 and c.seed == 3
    assert c.overrides["timing.horizon_slots"] == 3000
    assert [p.grid for p in c.points] == [{"sensing.p_th": 0.95}]


# ---------------------------------------------------------------------------
# validation
# ---------------------------------------------------------------------------
def one_line(e: BaseException) -> str:
    msg = str(e)
    assert "\n" not in msg
    return msg


@pytest.mark.parametrize("d, key, hint", [
    (doc(polices=["dp"]), "polices", "policies"),
    (doc(replications={"cout": 5}), "replications.cout", "replications.count"),
    (doc(grid={"sensing.pth": [0.9]}), "grid.sensing.pth", "grid.sensing.p_th"),
    (doc(grid={"sensing": {"pth": [0.9]}}), "grid.sensing.pth", "grid.sensing.p_th"),
    (doc(grid={"sensin.p_th": [0.9]}), "grid.sensin.p_th", "grid.sensing.p_th"),
    (doc(grid={"sensing.p_th": {"start": 0.9, "stop": 0.99, "nun": 3}}),
     "grid.sensing.p_th.nun", "grid.sensing.p_th.num"),
    (doc(overrides={"timing.horizon_slot": 10}, grid={"sensing.p_th": [0.9]}),
     "overrides.timing.horizon_slot", "overrides.timing.horizon_slots"),
    (doc(grid={"sensing.p_th": [0.9]}, points=[{"radio.snr_treshold_db": 3.0}]),
     "points[0].radio.snr_treshold_db", "points[0].radio.snr_threshold_db"),
])
def test_unknown_keys_are_rejected_with_the_closest_key(d: dict[str, Any], key: str,
                                                        hint: str) -> None:
    with pytest.raises(UnknownKeyError) as ei:
        campaign_from_dict(d)
    msg = one_line(ei.value)
    assert msg.startswith(f"{key}: unknown key")
    assert f"did you mean {hint!r}" in msg


@pytest.mark.parametrize("d, fragment", [
    (doc(grid={"sensing.p_th": []}), "grid.sensing.p_th = []: empty list"),
    (doc(), "the campaign has no points"),
    (doc(grid={}), "the campaign has no points"),
    (doc(grid={"sensing.p_th": [0.9, 0.9]}), "appears twice"),
    (doc(grid={"timing.horizon_slots": {"start": 1000, "stop": 1002, "num": 5}}),
     "after rounding to an integer"),
    (doc(grid={"sensing.p_th": {"start": 0.9, "stop": 1.0, "num": 3, "scale": "log1m"}}),
     "needs start and stop < 1"),
    (doc(grid={"sensing.p_th": {"start": 0.9, "stop": 0.99, "num": 3, "step": 0.1}}),
     "exactly one of 'num' and 'step'"),
    (doc(grid={"sensing.p_th": {"start": 0.9, "stop": 0.99, "num": 3, "scale": "lg"}}),
     "scale = 'lg'"),
    (doc(grid={"sensing.p_th": 0.9}), "must be a list of values or a range table"),
    (doc(grid={"sensing.p_th": [0.9]}, overrides={"sensing.p_th": 0.99}), "also set in"),
    (doc(grid={"sensing.p_th": [0.9]}, policies=["dp", "gredy"]), "did you mean 'greedy'"),
    (doc(grid={"sensing.p_th": [0.9]}, policies=[]), "non-empty list"),
    (doc(grid={"sensing.p_th": [0.9]}, link="los"), "link = 'los'"),
    (doc(grid={"sensing.p_th": [0.9]}, link="los-nlos", engine="vectorized"),
     "engine = 'vectorized'"),
    (doc(grid={"sensing.p_th": [0.9]}, seed=-1), "seed = -1"),
    (doc(grid={"sensing.p_th": [0.9]}, replications={"count": 5, "relative_half_width": 0.1}),
     "replications.count = 5: has no effect with a precision target"),
    (doc(grid={"sensing.p_th": [0.9]}, replications={"precision": 0.1,
                                                     "relative_half_width": 0.1}),
     "is the former name of replications.precision"),
    (doc(grid={"sensing.p_th": [0.9]}, replications={"precision": 1.5}),
     "replications.precision = 1.5: must be a number in (0, 1)"),
    (doc(grid={"sensing.p_th": [0.9]},
         replications={"relative_half_width": 0.1, "min": 50, "max": 10}),
     "must be an integer >= 50"),
    (doc(grid={"sensing.p_th": [0.9]}, replications={}), "give 'count'"),
    (doc(grid={"sensing.p_th": [0.9]}, points=[{"sensing.p_th": 0.9}]), "duplicates point 0"),
    (doc(grid={"sensing.p_th": [0.9]}, scenario="nosuch"), "no such bundled scenario"),
    (doc(grid={"sensing.p_th": [0.9]}, estimator="naive", tilt=2.0),
     "tilt = 2.0: has no effect with the naive estimator"),
    (doc(grid={"sensing.p_th": [0.9]}, link="los-nlos", tilt=2.0), "tilt = 2.0: has no effect"),
    (doc(grid={"sensing.p_th": [0.9]}, link="los-nlos", estimator="importance"),
     "importance sampling needs the 'mean' link"),
    (doc(grid={"sensing.p_th": [0.9]}, replications_per_order=0),
     "replications_per_order = 0: must be an integer >= 1"),
    ({"tasks": [{"position_m": [1.0, 2.0]}]}, "this is a scenario file"),
])
def test_invalid_campaigns_are_rejected_in_one_line(d: dict[str, Any], fragment: str) -> None:
    with pytest.raises(AoiDesError) as ei:
        campaign_from_dict(d)
    assert fragment in one_line(ei.value)


def test_campaign_replication_rules_have_the_defaults_and_limits_of_simulate() -> None:
    # One set of names, defaults and limits (aoi_des.experiments.study.options): a precision
    # target alone takes simulate's bounds, and the former key name gives the same rule.
    new = campaign_from_dict(doc(grid={"sensing.p_th": [0.9]},
                                 replications={"precision": 0.02})).rule
    old = campaign_from_dict(doc(grid={"sensing.p_th": [0.9]},
                                 replications={"relative_half_width": 0.02})).rule
    api = aoi_des.run_options(precision=0.02).rule
    assert new == old == api
    assert (new.min, new.max, new.batch) == (100, 100_000, 100)
    one = campaign_from_dict(doc(grid={"sensing.p_th": [0.9]}, replications={"count": 1})).rule
    assert one == aoi_des.run_options(replications=1).rule


def test_invalid_campaign_overrides_fail_at_load_time() -> None:
    # The base plus [overrides] is itself a scenario: checked once, up front.
    with pytest.raises(AoiDesError, match=r"sensing\.p_th = 1\.5"):
        campaign_from_dict(doc(grid={"radio.snr_threshold_db": [10.0]},
                               overrides={"sensing.p_th": 1.5}))


def test_grid_values_are_not_validated_at_load_time() -> None:
    # An invalid value is a per-point failure at run time, not a load error.
    c = campaign_from_dict(doc(grid={"sensing.p_th": [0.9, 1.5]}))
    assert len(c.points) == 2
    with pytest.raises(AoiDesError, match=r"sensing.p_th = 1.5: must be in \(0, 1\)"):
        c.scenario_for(1)


def test_load_campaign_errors() -> None:
    with pytest.raises(CampaignError, match="did you mean 'quick_campaign'"):
        load_campaign("quick_campaing")
    with pytest.raises(CampaignError, match="no such file"):
        load_campaign("/nonexistent/c.toml")


def test_toml_syntax_error_is_one_line(tmp_path: Path) -> None:
    f = tmp_path / "bad.toml"
    f.write_text("seed = = 3\n")
    with pytest.raises(CampaignError) as ei:
        load_campaign(f)
    assert "TOML syntax error" in one_line(ei.value)


# ---------------------------------------------------------------------------
# the bundled campaigns
# ---------------------------------------------------------------------------
def test_bundled_campaigns_are_listed_apart_from_scenarios() -> None:
    from aoi_des.config.schema import bundled_names

    assert set(bundled_campaigns()) >= {"fig1_total_time", "fig6_thresholds", "approximation",
                                        "quick_campaign"}
    assert not set(bundled_campaigns()) & set(bundled_names())


def test_fig1_sweeps_the_horizon_for_dp_greedy_and_both_random_readings() -> None:
    c = load_campaign("fig1_total_time")
    assert c.policies == ("dp", "greedy", "random", "random-round")
    assert c.options.replications_per_order == 50
    assert [p.grid["timing.horizon_slots"] for p in c.points] == list(range(10000, 60001, 10000))
    assert c.rule.precision == 0.01


def test_fig6_thresholds_are_reachable_and_log_spaced() -> None:
    from aoi_des.config.link import best_snr_in_envelope

    c = load_campaign("fig6_thresholds")
    gammas = sorted({p.grid["radio.snr_threshold_db"] for p in c.points})
    pths = sorted({p.grid["sensing.p_th"] for p in c.points})
    assert gammas == [10.0, 20.0, 30.0, 40.0]
    assert pths[0] == 0.9 and pths[-1] == 0.9999 and len(pths) == 7
    best, _ = best_snr_in_envelope(c.base_scenario())
    assert 65 < best < 66 and max(gammas) < best
    for p in c.points:  # every point is a valid scenario (reachability included)
        c.scenario_for(p)


def test_approximation_campaign_spans_half_to_four_nines() -> None:
    c = load_campaign("approximation")
    pths = [p.grid["sensing.p_th"] for p in c.points]
    assert pths[0] == 0.5 and pths[-1] == 0.9999 and pths == sorted(pths)
    assert c.policies == ("dp",)


def test_quick_campaign_is_tiny() -> None:
    c = load_campaign("quick_campaign")
    assert len(c.points) == 2 and len(c.policies) == 2
    assert c.base_scenario().horizon_slots <= 6000
    assert c.rule.count is not None and c.rule.count <= 500


# ---------------------------------------------------------------------------
# runs: per-point failures
# ---------------------------------------------------------------------------
def test_points_that_differ_only_in_the_horizon_are_planned_together() -> None:
    # Their planning shares one cache (runner._plan_points); a campaign along
    # T alone is still cut into tasks enough for every worker.
    c = load_campaign("claims_atlas_subset")
    todo = {i: ["dp"] for i in range(12)}  # 4 layouts x 3 horizons
    scs = {i: c.scenario_for(c.points[i]) for i in todo}
    groups = runner._planning_groups(todo, scs, workers=1)
    assert [[i for i, _, _ in g] for g in groups] == [[0, 1, 2], [3, 4, 5], [6, 7, 8],
                                                      [9, 10, 11]]
    assert all(len({(scs[i].layout.family, scs[i].layout.seed) for i, _, _ in g}) == 1
               for g in groups)
    # 12 points on 2 workers: 8 tasks wanted, so pieces of at most 2 points.
    assert [len(g) for g in runner._planning_groups(todo, scs, workers=2)] == [2, 1] * 4
    along_t = {i: ["dp"] for i in (0, 1, 2)}
    assert len(runner._planning_groups(along_t, scs, workers=2)) == 3
    # A grouped point's plans are those of the point planned alone.
    first = c.rule.first_checkpoint()
    (_, alone), = runner._plan_points([(1, scs[1], ["dp", "random"])], c.options, 2, first)
    grouped = dict(runner._plan_points([(i, scs[i], ["dp", "random"]) for i in (0, 1, 2)],
                                       c.options, 2, first))
    for (_, w1, s1, e1, b1, k1), (_, _, s2, e2, b2, k2) in zip(alone, grouped[1], strict=True):
        assert e1 is None and e2 is None
        # The sampling basis made with the plan is the one the parent would make.
        assert k1 is not None and k2 is not None and w1 is not None
        assert k1.expected_events == k2.expected_events == w1.basis(
            sampling_target(c.options.tilt), first).expected_events
        assert s1["expected_exact"] == s2["expected_exact"] and s1["sequence"] == s2["sequence"]
        assert b1 == b2 and len(b1) >= 1  # the same payloads, encoded on the worker


def test_a_pickled_scenario_keeps_its_best_snr() -> None:
    import pickle

    from aoi_des.config.link import best_snr_in_envelope

    sc = aoi_des.load_scenario("paper")
    copy_ = pickle.loads(pickle.dumps(sc))
    assert copy_ == sc and "_best_snr" in copy_.__dict__
    assert best_snr_in_envelope(copy_)[0] == best_snr_in_envelope(sc)[0]
    # What a caller gets is its own copy of the point.
    best_snr_in_envelope(copy_)[1][0] = -1.0
    assert best_snr_in_envelope(copy_)[1][0] != -1.0


def test_invalid_points_are_recorded_as_failed_while_the_others_complete(tmp_path: Path
                                                                         ) -> None:
    c = campaign_from_dict(doc(
        overrides={"timing.horizon_slots": 2000},
        # 80 dB is above the best SNR of the envelope (~65.5 dB): unreachable.
        grid={"radio.snr_threshold_db": [10.0, 80.0, "x"]}))
    store = tmp_path / "s.sqlite"
    rec = run_campaign(c, store, n_jobs=1, progress=False)
    assert rec.status == "partial"
    assert (rec.points_done, rec.points_failed, rec.points_total) == (1, 2, 3)
    errors = {f["point"]: f["error"] for f in rec.failures}
    assert "unreachable" in errors[1] and "radio.snr_threshold_db = 80.0" in errors[1]
    assert "must be a number" in errors[2]
    st = campaign_status(store)
    assert [r["status"] for r in st["pairs"]] == ["done", "failed", "failed"]
    assert st["pairs"][0]["stored"] == 20
    df = campaign_summary(store)
    assert df.loc[0, "replications"] == 20 and df.loc[1, "replications"] == 0
    assert "unreachable" in df.loc[1, "error"]


# ---------------------------------------------------------------------------
# CLI end to end on quick_campaign
# ---------------------------------------------------------------------------
@pytest.fixture(scope="module")
def quick_store(tmp_path_factory: pytest.TempPathFactory) -> Path:
    store = tmp_path_factory.mktemp("quick") / "quick.sqlite"
    assert cli.main(["campaign", "run", "quick_campaign", "--store", str(store), "--jobs", "2",
                     "--quiet", "--set", "replications.keep=rows"]) == 0  # export reads rows
    return store


def test_cli_run_then_status(quick_store: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main(["campaign", "status", "--store", str(quick_store), "--json"]) == 0
    st = json.loads(capsys.readouterr().out)
    assert st["counts"]["pairs"] == 4 and st["counts"]["done"] == 4
    assert st["counts"]["replications_stored"] == 4 * 300
    assert {(r["point"], r["policy"]) for r in st["pairs"]} == {
        (0, "dp"), (0, "greedy"), (1, "dp"), (1, "greedy")}
    assert all(r["stored"] == r["needed"] == 300 for r in st["pairs"])
    assert cli.main(["campaign", "status", "--store", str(quick_store)]) == 0
    out = capsys.readouterr().out
    assert "4 done, 0 failed, 0 missing" in out and "sensing.p_th=0.9" in out


def test_cli_rerun_runs_nothing(quick_store: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main(["campaign", "run", "quick_campaign", "--store", str(quick_store),
                     "--json", "--set", "replications.keep=rows"]) == 0
    rec = json.loads(capsys.readouterr().out)
    assert rec["replications_run"] == 0 and rec["status"] == "complete"
    assert rec["replications_stored"] == 1200


def test_cli_summary(quick_store: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main(["campaign", "summary", "--store", str(quick_store), "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert len(rows) == 4
    by = {(r["point"], r["policy"]): r for r in rows}
    for r in rows:
        assert r["replications"] == 300
        assert r["ci_low"] < r["mean"] < r["ci_high"]
        assert r["sensing.p_th"] in (0.9, 0.99)
        assert r["expected_exact"] > 0 and r["expected_approx"] > 0
        # Checked against the exact expectation: a generous 5 standard errors.
        assert abs(r["dev_exact_se"]) < 5
    for pt in (0, 1):
        dp, gr = by[(pt, "dp")], by[(pt, "greedy")]
        assert dp["diff_mean"] == 0
        assert math.isclose(gr["diff_mean"], gr["mean"] - dp["mean"], rel_tol=1e-9)
        assert gr["diff_ci_low"] <= gr["diff_mean"] <= gr["diff_ci_high"]
        assert gr["diff_n"] == 300
    # The paired CI is narrower than that of independent samples (common random
    # numbers correlate the two policies' totals); a seeded observation.
    dp, gr = by[(0, "dp")], by[(0, "greedy")]
    unpaired = math.hypot(dp["ci_high"] - dp["ci_low"], gr["ci_high"] - gr["ci_low"])
    assert gr["diff_ci_high"] - gr["diff_ci_low"] < unpaired

    assert cli.main(["campaign", "summary", "--store", str(quick_store), "--csv",
                     "--reference", "greedy"]) == 0
    lines = capsys.readouterr().out.splitlines()
    rows2 = list(csv.DictReader(lines))
    assert len(rows2) == 4 and {r["reference"] for r in rows2} == {"greedy"}
    assert cli.main(["campaign", "summary", "--store", str(quick_store)]) == 0
    assert "paired difference with dp" in capsys.readouterr().out
    assert cli.main(["campaign", "summary", "--store", str(quick_store), "--wide"]) == 0
    assert "diff = policy - dp" in capsys.readouterr().out


def test_cli_export_csv_and_parquet(quick_store: Path, tmp_path: Path,
                                    capsys: pytest.CaptureFixture[str]) -> None:
    import pandas as pd

    out = tmp_path / "reps.csv"
    assert cli.main(["campaign", "export", "--store", str(quick_store), "--format", "csv",
                     "--out", str(out)]) == 0
    assert "1200 rows" in capsys.readouterr().out
    df = pd.read_csv(out)
    assert len(df) == 1200
    assert list(df.columns[:5]) == ["point", "sensing.p_th", "policy", "replication",
                                    "total_aoi"]
    assert {f"task_aoi_{n}" for n in "ABCDE"} <= set(df.columns)
    assert {f"peak_aoi_{n}" for n in "ABCDE"} <= set(df.columns)
    assert not df.duplicated(["point", "policy", "replication"]).any()
    # Per-task totals add up to the total.
    np.testing.assert_array_equal(df[[f"task_aoi_{n}" for n in "ABCDE"]].sum(axis=1),
                                  df["total_aoi"])
    pq = tmp_path / "reps.parquet"
    assert cli.main(["campaign", "export", "--store", str(quick_store), "--format", "parquet",
                     "--out", str(pq)]) == 0
    pd.testing.assert_frame_equal(pd.read_parquet(pq), replications_frame(quick_store),
                                  check_dtype=False)


def test_cli_show(capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main(["campaign", "show", "fig6_thresholds", "--json"]) == 0
    rec = json.loads(capsys.readouterr().out)
    assert len(rec["points"]) == 28 and rec["policies"] == ["dp"]


@pytest.mark.parametrize("argv, fragment", [
    (["campaign", "run", "nosuch_campaign", "--store", "{tmp}/x.sqlite"], "no such file"),
    (["campaign", "run", "quick_campaign", "--store", "{tmp}/x.sqlite", "--set",
      "replications.cont=3"], "replications.cont: unknown key; did you mean"),
    (["campaign", "run", "quick_campaign", "--store", "{tmp}/x.sqlite", "--jobs", "0"],
     "--jobs 0"),
    (["campaign", "run", "quick_campaign", "--store", "{tmp}/x.sqlite",
      "--scheduler-address", "tcp://127.0.0.1:1"], "needs --backend 'dask'"),
    (["campaign", "status", "--store", "{tmp}/missing.sqlite"], "no such file"),
    (["campaign", "summary", "--store", "{tmp}/notastore.txt"], "not a campaign store"),
    (["campaign", "export", "--store", "{tmp}/missing.sqlite", "--format", "csv", "--out",
      "{tmp}/o.csv"], "no such file"),
    (["campaign", "run", "{tmp}/bad.toml", "--store", "{tmp}/x.sqlite"],
     "policies = 'dpp': unknown policy"),
])
def test_cli_bad_input_exit_2_one_line(argv: list[str], fragment: str, tmp_path: Path,
                                       capsys: pytest.CaptureFixture[str]) -> None:
    (tmp_path / "notastore.txt").write_text("hello\n")
    (tmp_path / "bad.toml").write_text(textwrap.dedent("""\
        policies = ["dpp"]
        [grid]
        "sensing.p_th" = [0.9]
        [replications]
        count = 3
        """))
    argv = [a.replace("{tmp}", str(tmp_path)) for a in argv]
    assert cli.main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("aoi-des: error: ")
    assert fragment in err
    assert not (tmp_path / "x.sqlite").exists()


def test_cli_summary_bad_reference(quick_store: Path, capsys: pytest.CaptureFixture[str]
                                   ) -> None:
    assert cli.main(["campaign", "summary", "--store", str(quick_store), "--reference",
                     "random"]) == 2
    assert "--reference 'random': unknown policy of this campaign" in capsys.readouterr().err

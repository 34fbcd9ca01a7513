"""Does the paper's claim hold? Fig. 1 and Fig. 6 over random layouts and radio values.

Campaign claims_atlas (dp, greedy, random on 500 random layouts of N = 5
tasks x T = 100..600 s) and campaign claims_atlas_fig6 (dp over P_T - noise,
gamma_th, bandwidth and the layout radius x p_th), and a small exhaustive
study. Figures:

* claims_atlas_gaps.png -- (a) the distribution (ECDF over layouts) of dp's
  reduction against greedy and against random per T, from the exact
  expectations (random: the mean over its sampled orders), with the paper's
  15% and 40% marked;
* claims_atlas_features.png -- (b) which layouts give dp at least 15% over
  greedy: the spread of the task distances (coefficient of variation)
  against the share of far tasks, by family, with a logistic summary printed;
* claims_atlas_fig6.png -- (c) where the Fig. 6 narrative holds (ratio of
  sensing to transmission time below 1 for every p_th < 0.99, and within 10%
  of its value at 0.99 up to 0.9999) over (P_T - noise, gamma_th) per radius
  and bandwidth;
* (d) printed: the share of layouts where greedy beats dp, and for N = 3 the
  gaps of dp and greedy to the exhaustive optimum over task orders.

Usage: python analysis/claims_atlas.py [--quick] [--out DIR] [--campaign claims_atlas|
       claims_atlas_subset] [--store S] [--store6 S6] [--exhaustive K] [--jobs J]
"""

from __future__ import annotations

import math
import time

import numpy as np
import pandas as pd
from _common import (
    campaign_store,
    out_dir,
    parser,
    point_units,
    pyplot,
    reduction_ci,
    save_csv,
    save_png,
)
from scipy.optimize import minimize

import aoi_des

T = "timing.horizon_slots"
PAPER_GREEDY, PAPER_RANDOM = 15.0, 40.0
FAMILIES = ("spread", "clustered", "near-far", "line")
FEATURES = ("distance_cv", "far_share", "distance_mean_m", "angular_spread")
QUICK = {"grid.layout.family": ["spread", "near-far"], "grid.layout.seed": [0, 1],
         "grid.timing.horizon_slots": [6000, 10000], "replications.count": 40,
         "replications_per_order": 4}
QUICK6 = {"grid.radio.tx_power_dbm": [13.0, 23.0], "grid.radio.snr_threshold_db": [10.0],
          "grid.radio.bandwidth_hz": [1e6], "grid.layout.r_max_m": [250.0, 500.0],
          "grid.layout.seed": [0], "grid.sensing.p_th": [0.9, 0.99, 0.9999],
          "replications.count": 20}
#: Fewest layouts in each class (reaching 15% or not) for the logistic summary.
MIN_CLASS = 10
#: Fig. 6 narrative: "little change above 0.99" read as within this share of the 0.99 ratio.
FLAT = 0.10


def gaps(store: str) -> pd.DataFrame:
    """One row per point: layout, T, the three expectations, dp's reductions, the paired CIs."""
    s = aoi_des.campaign_summary(store)
    lay = aoi_des.campaign_layouts(store).set_index("point")
    wide = s.pivot(index="point", columns="policy", values="expected_exact")
    mean = s.pivot(index="point", columns="policy", values="mean")
    units = point_units(store).set_index("point")
    df = pd.DataFrame({"T_s": s.groupby("point")[T].first() * units["slot_s"]})
    for pol, col in (("greedy", "vs_greedy"), ("random", "vs_random")):
        df[f"{col}_pct"] = 100 * (1 - wide["dp"] / wide[pol])
        sub = s[s.policy == pol].set_index("point")
        _, lo, hi = reduction_ci(sub["diff_mean"], sub["diff_ci_low"], sub["diff_ci_high"],
                                 mean["dp"])
        df[f"{col}_sim_ci_low_pct"], df[f"{col}_sim_ci_high_pct"] = lo, hi
    df["random_orders"] = s[s.policy == "random"].set_index("point")["orders"]
    df["random_exact_se"] = s[s.policy == "random"].set_index("point")["expected_exact_se"]
    for pol in ("dp", "greedy", "random"):
        df[f"expected_{pol}"] = wide[pol]
    df = df.join(lay[["family", "layout_seed", "positions_m", *FEATURES, "distance_min_m",
                      "distance_max_m", "spacing_min_m"]])
    df.index.name = "point"
    return df.reset_index()


def logistic(x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, float]:
    """Coefficients (intercept first) of a logistic regression of ``y`` on standardized ``x``.

    Maximum likelihood with a small ridge penalty (1e-3) so that a separable
    sample still has finite coefficients; returns them and the share the
    fitted model classifies right.
    """
    z = (x - x.mean(axis=0)) / np.where(x.std(axis=0) > 0, x.std(axis=0), 1.0)
    a = np.column_stack([np.ones(len(z)), z])

    def nll(b: np.ndarray) -> float:
        eta = a @ b
        return float(np.sum(np.logaddexp(0.0, eta) - y * eta) + 1e-3 * b[1:] @ b[1:])

    b = minimize(nll, np.zeros(a.shape[1]), method="BFGS").x
    return b, float(np.mean((a @ b > 0) == (y > 0.5)))


def exhaustive_study(k: int, seed0: int = 0) -> pd.DataFrame:
    """(d) For N = 3 (spread layouts, T = 30 s): dp and greedy against the best task order."""
    rows = []
    for seed in range(seed0, seed0 + k):
        sc = aoi_des.load_scenario("paper", {"layout.family": "spread", "layout.seed": seed,
                                             "layout.n_tasks": 3, "timing.horizon_slots": 3000})
        _, best, n_orders = aoi_des.exhaustive_search(sc)
        v = {p: aoi_des.expected_total_aoi(aoi_des.plan(sc, p)) for p in ("dp", "greedy")}
        rows.append({"layout_seed": seed, "orders": n_orders, "optimum": best,
                     "dp_gap_pct": 100 * (v["dp"] / best - 1),
                     "greedy_gap_pct": 100 * (v["greedy"] / best - 1)})
    return pd.DataFrame(rows)


def fig6_region(store: str) -> pd.DataFrame:
    """(c) Per radio cell and layout: the ratio at each p_th and whether the narrative holds."""
    s = aoi_des.campaign_summary(store)
    keys = ["radio.tx_power_dbm", "radio.snr_threshold_db", "radio.bandwidth_hz",
            "layout.r_max_m", "layout.seed"]
    # The campaign varies P_T only; the noise power is the base scenario's.
    noise_dbm = aoi_des.load_campaign("claims_atlas_fig6").base_scenario().radio.noise_dbm
    rows = []
    for cell, sub in s.groupby(keys):
        r = sub.set_index("sensing.p_th")["sensing_to_transmission_ratio"].sort_index()
        low = r[r.index < 0.99]
        at99 = r.get(0.99, math.nan)
        high = r[r.index > 0.99]
        below = bool((low < 1).all()) if len(low) else False
        flat = bool((abs(high / at99 - 1) <= FLAT).all()) if len(high) and at99 > 0 else False
        rows.append({**dict(zip(keys, cell, strict=True)),
                     "snr_budget_db": cell[0] - noise_dbm,
                     "ratio_min": float(r.min()), "ratio_max": float(r.max()),
                     "ratio_at_0.99": float(at99), "below_1_under_099": below,
                     "flat_above_099": flat, "holds": below and flat})
    return pd.DataFrame(rows)


def main() -> None:
    ap = parser(__doc__.splitlines()[0])
    ap.add_argument("--campaign", default="claims_atlas",
                    choices=["claims_atlas", "claims_atlas_subset"],
                    help="the Fig. 1 atlas campaign (default claims_atlas; claims_atlas_subset: "
                         "100 of its layouts at 3 horizons)")
    ap.add_argument("--store", default=None, help="its store (default: run it)")
    ap.add_argument("--store6", default=None, help="claims_atlas_fig6 store (default: run it)")
    ap.add_argument("--exhaustive", type=int, default=None,
                    help="N = 3 layouts of the exhaustive study (default 40; --quick 3)")
    ap.add_argument("--jobs", type=int, default=None, help="worker processes (default: all)")
    args = ap.parse_args()
    out = out_dir(args.out)
    t0 = time.perf_counter()
    store = str(campaign_store(args.campaign, args.store, out, args.quick, QUICK, args.jobs,
                               quiet=args.quiet))
    t1 = time.perf_counter()
    store6 = str(campaign_store("claims_atlas_fig6", args.store6, out, args.quick, QUICK6,
                                args.jobs, quiet=args.quiet))
    t2 = time.perf_counter()
    meta = {args.campaign: aoi_des.campaign_metadata(store),
            "claims_atlas_fig6": aoi_des.campaign_metadata(store6)}
    df = gaps(store)
    save_csv(df.drop(columns=["positions_m"]), out, "claims_atlas", meta)
    n_layouts = df[["family", "layout_seed"]].drop_duplicates().shape[0]
    print(f"(a) {n_layouts} layouts x {df['T_s'].nunique()} horizons; dp's reduction from "
          "the exact expectations (random: mean over its orders), median [10%, 90%] over layouts")
    for t, sub in df.groupby("T_s"):
        g, r = sub["vs_greedy_pct"], sub["vs_random_pct"]
        print(f"  T = {t:g} s: vs greedy {g.median():.2f}% [{g.quantile(0.1):.2f}, "
              f"{g.quantile(0.9):.2f}], >= 15% in {100 * (g >= PAPER_GREEDY).mean():.1f}%; "
              f"vs random {r.median():.2f}% [{r.quantile(0.1):.2f}, {r.quantile(0.9):.2f}], "
              f">= 40% in {100 * (r >= PAPER_RANDOM).mean():.1f}%; both in "
              f"{100 * ((g >= PAPER_GREEDY) & (r >= PAPER_RANDOM)).mean():.1f}%")
    every_t = df.groupby(["family", "layout_seed"])["vs_greedy_pct"].min()
    resolved = (df.vs_greedy_sim_ci_low_pct > 0) | (df.vs_greedy_sim_ci_high_pct < 0)
    print(f"  layouts with dp >= 15% below greedy at every T: {(every_t >= 15).sum()} of "
          f"{len(every_t)}; the paired simulated CI of dp vs greedy excludes 0 at "
          f"{100 * resolved.mean():.1f}% of the points")
    # (b) which layouts give >= 15% against greedy, at any T.
    per = df.groupby(["family", "layout_seed"]).agg(
        best_vs_greedy_pct=("vs_greedy_pct", "max"), mean_vs_greedy_pct=("vs_greedy_pct", "mean"),
        **{f: (f, "first") for f in FEATURES}).reset_index()
    per["reaches_15"] = per["best_vs_greedy_pct"] >= PAPER_GREEDY
    print("(b) share of layouts with dp >= 15% below greedy at some T, by family: " + ", ".join(
        f"{f} {100 * per[per.family == f].reaches_15.mean():.1f}%"
        for f in FAMILIES if f in set(per.family)))
    k15 = int(per.reaches_15.sum())
    if min(k15, len(per) - k15) >= MIN_CLASS:
        b, acc = logistic(per[list(FEATURES)].to_numpy(float), per.reaches_15.to_numpy(float))
        print("    logistic summary (standardized features; odds of >= 15%): " + ", ".join(
            f"{f} {c:+.2f}" for f, c in zip(FEATURES, b[1:], strict=True))
            + f"; {100 * acc:.1f}% classified right")
    else:
        print(f"    {k15} of {len(per)} layouts reach 15%: too few (< {MIN_CLASS} in a class) "
              "for a logistic summary; their features: " + "; ".join(
                  f"{r.family} seed {r.layout_seed}: distance cv {r.distance_cv:.2f}, far share "
                  f"{r.far_share:.2f}, mean distance {r.distance_mean_m:.0f} m"
                  for r in per[per.reaches_15].itertuples()))
    # (d) greedy beats dp.
    print("(d) greedy beats dp (exact expectations) at "
          f"{100 * (df.vs_greedy_pct < 0).mean():.1f}% of the points; by T: " + ", ".join(
              f"{t:g} s {100 * (sub.vs_greedy_pct < 0).mean():.1f}%"
              for t, sub in df.groupby("T_s")))
    k = args.exhaustive if args.exhaustive is not None else (3 if args.quick else 40)
    ex = exhaustive_study(k)
    save_csv(ex, out, "claims_atlas_exhaustive", meta)
    print(f"    N = 3, T = 30 s, {k} spread layouts: dp {ex.dp_gap_pct.mean():.3f}% (max "
          f"{ex.dp_gap_pct.max():.3f}%) and greedy {ex.greedy_gap_pct.mean():.3f}% (max "
          f"{ex.greedy_gap_pct.max():.3f}%) above the exhaustive optimum; greedy better than "
          f"dp in {100 * (ex.greedy_gap_pct < ex.dp_gap_pct - 1e-9).mean():.1f}%, dp optimal "
          f"in {100 * (ex.dp_gap_pct < 1e-9).mean():.1f}%")
    # (c) Fig. 6.
    f6 = fig6_region(store6)
    save_csv(f6, out, "claims_atlas_fig6", meta)
    print(f"(c) Fig. 6 narrative (ratio < 1 below p_th 0.99 and within {100 * FLAT:g}% of its "
          f"0.99 value above) holds in {f6.holds.sum()} of {len(f6)} (radio values, layout) "
          f"cells; ratio < 1 below 0.99 in {f6.below_1_under_099.sum()}, flat above in "
          f"{f6.flat_above_099.sum()}")
    for (r, w), sub in f6.groupby(["layout.r_max_m", "radio.bandwidth_hz"]):
        print(f"    radius {r:g} m, W {w / 1e6:g} MHz: holds in {sub.holds.sum()} of {len(sub)};"
              f" ratio at 0.99 from {sub['ratio_at_0.99'].min():.3g} to "
              f"{sub['ratio_at_0.99'].max():.3g}")
    print(f"runtime: {args.campaign} {t1 - t0:.1f} s, claims_atlas_fig6 {t2 - t1:.1f} s, "
          f"the rest {time.perf_counter() - t2:.1f} s")
    plot(df, per, f6, out, meta)


def plot(df: pd.DataFrame, per: pd.DataFrame, f6: pd.DataFrame, out: object,
         meta: dict) -> None:
    plt = pyplot()
    fig, ax = plt.subplots(1, 2, figsize=(12, 4.5), sharey=True)
    cmap = plt.get_cmap("viridis")
    ts = sorted(df["T_s"].unique())
    for col, a, paper, name in (("vs_greedy_pct", ax[0], PAPER_GREEDY, "greedy"),
                                ("vs_random_pct", ax[1], PAPER_RANDOM, "random")):
        for i, t in enumerate(ts):
            v = np.sort(df[df["T_s"] == t][col].to_numpy())
            a.step(v, np.arange(1, len(v) + 1) / len(v), where="post",
                   color=cmap(i / max(len(ts) - 1, 1)), label=f"T = {t:g} s")
        a.axvline(paper, color="k", ls="--", lw=0.8)
        a.annotate(f"paper: {'~' if name == 'greedy' else '>'}{paper:g}%", (paper, 0.02),
                   textcoords="offset points", xytext=(3, 0), fontsize=8)
        a.axvline(0, color="grey", lw=0.6)
        a.set(xlabel=f"dp below {name} [%] (exact expectations)",
              title=f"dp vs {name} over {len(df) // max(len(ts), 1)} layouts")
    ax[0].set_ylabel("share of layouts (ECDF)")
    ax[0].legend(fontsize=8, loc="lower right")
    fig.tight_layout()
    save_png(fig, out, "claims_atlas_gaps", meta)

    fig, a = plt.subplots(figsize=(7, 5))
    markers = dict(zip(FAMILIES, "osD^", strict=True))
    sc = None
    for fam, sub in per.groupby("family"):
        sc = a.scatter(sub["distance_cv"], sub["far_share"] + np.linspace(-0.02, 0.02, len(sub)),
                       c=sub["best_vs_greedy_pct"], cmap="coolwarm", vmin=0, vmax=25,
                       marker=markers.get(str(fam), "o"), s=22, edgecolors=np.where(
                           sub["reaches_15"], "k", "none"), label=str(fam))
    if sc is not None:
        fig.colorbar(sc, ax=a, label="dp below greedy, best T [%]")
    a.set(xlabel="spread of the task distances (coefficient of variation)",
          ylabel="share of far tasks (> 0.75 of the largest distance; jittered)",
          title="(b) layouts with dp >= 15% below greedy (black edge)")
    a.legend(fontsize=8)
    fig.tight_layout()
    save_png(fig, out, "claims_atlas_features", meta)

    cells = f6.groupby(["layout.r_max_m", "radio.bandwidth_hz"])
    fig, axs = plt.subplots(1, cells.ngroups, figsize=(3.6 * cells.ngroups, 3.6), squeeze=False)
    for a, ((r, w), sub) in zip(axs[0], cells, strict=True):
        share = sub.pivot_table(index="radio.snr_threshold_db", columns="snr_budget_db",
                                values="holds", aggfunc="mean")
        im = a.imshow(share.to_numpy(float), origin="lower", vmin=0, vmax=1, cmap="Greens",
                      aspect="auto")
        a.set_xticks(range(share.shape[1]), [f"{c:g}" for c in share.columns])
        a.set_yticks(range(share.shape[0]), [f"{c:g}" for c in share.index])
        a.set(xlabel="P_T - noise [dB]", ylabel="gamma_th [dB]",
              title=f"radius {r:g} m, W {w / 1e6:g} MHz", )
    fig.colorbar(im, ax=axs[0, -1], label="share of layouts where Fig. 6's narrative holds")
    fig.suptitle("(c) Fig. 6: ratio < 1 below p_th 0.99 and flat above", fontsize=10)
    fig.tight_layout()
    save_png(fig, out, "claims_atlas_fig6", meta)


if __name__ == "__main__":
    main()

"""Resolution of the P~1 approximation: does the simulation tell it apart from the exact AoI?

For the dp plan of the paper scenario at K values of p_th from 0.5 to
0.99999, the simulated mean total AoI minus the paper's P~1 approximation,
with its confidence interval (default estimator: naive or importance
sampling, chosen per point), is set against the exact expectation minus
the approximation. Both are negative (the approximation is an upper bound)
and shrink from ~2e8 to ~1e3 slots over the range. A point is resolved when
its interval excludes 0 and covers exact - approx, within at most 10^4
replications.

Simultaneous intervals. "Resolved at every point" is a claim about K
intervals at once: K independent 95% intervals all cover with probability
0.95^K only (0.66 for K = 8). Each point's interval therefore has the
Bonferroni level 1 - 0.05/K (99.375% for the K = 8 points of the full run,
98.33% for the 3 of ``--quick``), so the family covers every exact - approx
with probability at least 95% (Bonferroni needs no independence; the points
use independent streams anyway, which makes the family level
(1 - 0.05/K)^K, 95.1% for K = 8).

Fixed replication counts. Every point runs the same fixed number of
replications (10^4, the budget per point), chosen before seeing any
result. An earlier version stopped each point sequentially once the
half-width was at most half of |exact - approx|. That rule read the exact
value, and on right-skewed totals (rare failed updates add large ages)
sequential stopping biases the mean down: a sample that happens to be
narrow early also tends to be low, and stopping at the first narrow-enough
checkpoint keeps it. Measured over many seeds, the mean of sim - approx lay
3-4% of |exact - approx| below exact - approx at the importance-sampled
points (t about -3); with a fixed count the shift vanished. Simulation is
cheap here (most of the runtime is planning), so the fixed count costs
nothing that matters.

Weakest point. ``auto`` picks the estimator for the run's count: with 10^4
replications it expects at least 100 with a failed update up to p_th = 0.99
and samples naively there. At 0.99 the half-width is then about 0.6-0.7
|exact - approx|, and over 1000 other seeds the interval excluded 0 in 91%
of them (importance sampling at 0.99 gives about 0.15 |exact - approx|).
The points from 0.999 up use importance sampling (0.2-0.3 |exact - approx|).

Usage: python analysis/resolution.py [--quick] [--out out/] [--seed S] [--jobs J]
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np
import pandas as pd
from _common import out_dir, parser, pyplot, save_csv, save_png

import aoi_des

# The dp plan is a step function of p_th (sensing attempts are whole): these
# eight thresholds hit each of the eight distinct plans in [0.5, 0.99999]
# once (1 - p_th = 0.5 and 0.3 share a plan, as do 0.1 and 0.2, 0.01 and
# 0.003, 1e-4 and 3e-5), so no point repeats another.
POINTS = (0.5, 0.9, 0.97, 0.99, 0.999, 0.9997, 0.9999, 0.99999)
QUICK = (0.9, 0.999, 0.99999)
#: Replications of every point, full run and ``--quick`` alike (fixed, no stopping).
REPLICATIONS = 10_000
#: Most replications a resolved point may use (the budget per point).
MAX_REPLICATIONS = 10_000
#: Simultaneous level of the family of the run's K intervals.
FAMILY_CONFIDENCE = 0.95


def point_confidence(k: int) -> float:
    """Bonferroni level of each of ``k`` intervals: ``1 - (1 - FAMILY_CONFIDENCE) / k``."""
    return 1.0 - (1.0 - FAMILY_CONFIDENCE) / k


def point_seed(seed: int, p_th: float) -> int:
    """Root seed of one point: ``seed`` plus the point's index in :data:`POINTS`.

    Independent streams per point make "every point covers" that many
    independent checks (with one seed the points would err together), and
    a ``--quick`` point has the full run's mean at the same p_th (same seed,
    same count; only its interval, at the quick run's level, differs).
    """
    return seed + POINTS.index(p_th)


def resolve(p_th: float, seed: int, jobs: int, confidence: float) -> tuple[dict, dict]:
    """One point's row of the table and its metadata record."""
    sc = aoi_des.load_scenario("paper", {"sensing.p_th": p_th})
    pl = aoi_des.plan(sc, "dp")
    exact = aoi_des.expected_total_aoi(pl, "exact")
    approx = aoi_des.expected_total_aoi(pl, "approx")
    gap = exact - approx
    s = point_seed(seed, p_th)
    res = aoi_des.simulate(sc, "dp", plans={"dp": pl}, seed=s, n_jobs=jobs,
                           replications=REPLICATIONS, confidence=confidence)
    r = res.summary.iloc[0]
    lo, hi = r.ci_low - approx, r.ci_high - approx
    row = {"sensing.p_th": p_th, "one_minus_p_th": 1 - p_th, "seed": s, "cycles": len(pl),
           "worst_failure_probability": float(1 - pl.arrays()["success_probability"].min()),
           "expected_exact": exact, "expected_approx": approx, "exact_minus_approx": gap,
           "mean": r["mean"], "se": r.se, "sim_minus_approx": r["mean"] - approx,
           "confidence": float(r.confidence), "family_confidence": FAMILY_CONFIDENCE,
           "ci_low_minus_approx": lo, "ci_high_minus_approx": hi,
           "half_width": r.half_width, "half_width_over_gap": r.half_width / abs(gap),
           "ratio": (r["mean"] - approx) / gap, "ratio_ci_low": hi / gap,
           "ratio_ci_high": lo / gap, "dev_exact_se": r.dev_exact_se,
           "replications": int(r.replications), "estimator": r.estimator,
           "events": r.events, "effective_sample_size": r.effective_sample_size,
           "reliable": bool(r.reliable),
           "covered": bool(lo <= gap <= hi), "excludes_zero": bool(hi < 0),
           "runtime_s": res.runtime_s,
           # totals -> the mean age of a task [s] (the figures' time unit; linear)
           "age_s_per_total": aoi_des.mean_age_s(1.0, sc.horizon_slots, sc.n_tasks,
                                                 sc.timing.slot_s)}
    row["resolved"] = row["covered"] and row["excludes_zero"] \
        and row["replications"] <= MAX_REPLICATIONS
    meta = {"sensing.p_th": p_th, "seed": s, "scenario_digest":
            res.metadata["scenario"]["digest"], "engine": res.engine,
            "replications": res.rule.record(), "sampling": res.metadata["plans"]["dp"]["sampling"]}
    return row, meta


def levels(df: pd.DataFrame) -> str:
    """``simultaneous 95% CIs (Bonferroni, 99.375% per point)`` for the table's K points."""
    return (f"simultaneous {100 * FAMILY_CONFIDENCE:g}% CIs (Bonferroni over {len(df)} "
            f"points: {100 * point_confidence(len(df)):.5g}% each)")


def report(df: pd.DataFrame) -> None:
    print(f"intervals: {levels(df)}; {REPLICATIONS} replications per point, fixed")
    ci_head = f"sim-approx [{100 * point_confidence(len(df)):.5g}% CI]"
    print(f"{'p_th':>8} {'exact-approx':>13} {ci_head:>38} {'hw/|gap|':>8} {'reps':>6} "
          f"{'estimator':>10} {'covered':>8} {'excl. 0':>8}")
    yes = {True: "yes", False: "NO"}
    for r in df.to_dict("records"):
        ci = (f"{r['sim_minus_approx']:.4g} [{r['ci_low_minus_approx']:.4g}, "
              f"{r['ci_high_minus_approx']:.4g}]")
        print(f"{r['sensing.p_th']:>8.6g} {r['exact_minus_approx']:>13.4g} {ci:>38} "
              f"{r['half_width_over_gap']:>8.3f} {r['replications']:>6} {r['estimator']:>10} "
              f"{yes[r['covered']]:>8} {yes[r['excludes_zero']]:>8}")
    bad = df[~df.resolved]
    print(f"{len(df) - len(bad)} of {len(df)} points resolved ({levels(df)} exclude 0 and "
          f"cover exact - approx, at most {MAX_REPLICATIONS} replications)")
    for r in bad.to_dict("records"):
        print(f"NOT resolved at p_th = {r['sensing.p_th']:.6g}: sim - approx "
              f"{r['sim_minus_approx']:.4g} [{r['ci_low_minus_approx']:.4g}, "
              f"{r['ci_high_minus_approx']:.4g}], exact - approx "
              f"{r['exact_minus_approx']:.4g}, {r['replications']} replications")
    for r in df[~df.reliable].to_dict("records"):
        print(f"unreliable interval at p_th = {r['sensing.p_th']:.6g}: {r['events']} "
              f"replications with a failed update")


def figure(df: pd.DataFrame) -> Any:
    plt = pyplot()
    fig, (a1, a2, a3) = plt.subplots(1, 3, figsize=(15, 4.6), sharex=True)
    x = df.one_minus_p_th.to_numpy()
    lvl = f"{100 * point_confidence(len(df)):.5g}%"
    style = {"naive": ("o", "C0"), "importance": ("s", "C1")}
    for est, sub in df.groupby("estimator"):
        m, c = style[str(est)]
        xs = sub.one_minus_p_th
        # approx - X > 0 on log axes: the CI of sim - approx lies below 0, so
        # its bounds map to positive numbers (a symlog axis would flatten the
        # five decades the gap spans).
        f = sub.age_s_per_total
        yerr = [f * (sub.ci_high_minus_approx - sub.sim_minus_approx),
                f * (sub.sim_minus_approx - sub.ci_low_minus_approx)]
        a1.errorbar(xs, -f * sub.sim_minus_approx, yerr=yerr, fmt=m, color=c, capsize=3,
                    label=f"approx - simulated, {lvl} CI ({est})")
        a2.errorbar(xs, sub.ratio, yerr=[sub.ratio - sub.ratio_ci_low,
                                         sub.ratio_ci_high - sub.ratio],
                    fmt=m, color=c, capsize=3, label=f"simulated, {lvl} CI ({est})")
        a3.bar(xs, sub.replications, width=0.4 * xs, color=c, label=str(est))
    for r in df[~df.resolved].to_dict("records"):
        a2.annotate("not resolved", (r["one_minus_p_th"], r["ratio_ci_high"]), ha="center",
                    va="bottom", fontsize=8, color="r")
    a1.plot(x, -df.age_s_per_total * df.exact_minus_approx, "k-", lw=1, label="approx - exact")
    a1.set_xscale("log")
    a1.set_yscale("log")
    a1.set(xlabel="1 - p_th", ylabel="approx - AoI, as the mean age of a task [s], log scale",
           title="excess of the P~1 upper bound, log-log\n(sim - approx and exact - approx "
                 "are < 0: plotted negated)")
    a1.legend(fontsize=8)
    a2.axhline(1, color="k", lw=1, label="1: exact - approx")
    a2.axhline(0, color="r", lw=1, ls="--", label="0: not told apart from approx")
    a2.set_xscale("log")
    a2.set(xlabel="1 - p_th", ylabel="(sim - approx) / (exact - approx)",
           title="resolved: the CI covers 1 and excludes 0")
    # Room for the legend above the intervals (they all reach up to about 1).
    lo = min(-0.15, float(df.ratio_ci_low.min()) - 0.1)
    hi = max(1.2, float(df.ratio_ci_high.max()))
    a2.set_ylim(lo, hi + 0.45 * (hi - lo))
    a2.legend(fontsize=8, loc="upper right")
    a3.axhline(MAX_REPLICATIONS, color="r", lw=1, ls="--", label="at most 10^4")
    for r in df.to_dict("records"):
        a3.annotate(f"{r['half_width_over_gap']:.2f}", (r["one_minus_p_th"], r["replications"]),
                    ha="center", va="bottom", fontsize=8)
    a3.set_xscale("log")
    a3.set_ylim(0, 1.25 * MAX_REPLICATIONS)
    a3.set(xlabel="1 - p_th", ylabel="replications used",
           title="replications (fixed, no stopping) and estimator per point\n"
                 "(numbers: CI half-width / |exact - approx|)")
    a3.legend(fontsize=8, loc="upper center", ncol=3)
    a1.invert_xaxis()  # shared by the three panels
    fig.suptitle(f"Resolution of the P~1 approximation (paper scenario, dp plan; p_th rises "
                 f"to the right, 0.5 to 0.99999): {int(df.resolved.sum())} of {len(df)} "
                 f"points resolved\n{levels(df)}: together they cover every "
                 f"exact - approx with probability >= {100 * FAMILY_CONFIDENCE:g}%",
                 fontsize=11)
    fig.tight_layout()
    return fig


def main() -> None:
    ap = parser(__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=0, help="root seed (point k uses seed + k)")
    ap.add_argument("--jobs", type=int, default=1,
                    help="worker processes (default 1: a point's replications take "
                         "milliseconds, less than starting workers)")
    args = ap.parse_args()
    out = out_dir(args.out)
    t0 = time.perf_counter()
    grid = QUICK if args.quick else POINTS
    level = point_confidence(len(grid))
    rows, points = zip(*(resolve(p, args.seed, args.jobs, level) for p in grid), strict=True)
    df = pd.DataFrame(rows)
    meta = aoi_des.run_metadata(
        aoi_des.load_scenario("paper"), policies=["dp"], link="mean", estimator="auto",
        seed=args.seed, grid={"sensing.p_th": list(df["sensing.p_th"])},
        replications={"count": REPLICATIONS}, intervals={
            "family_confidence": FAMILY_CONFIDENCE, "points": len(grid),
            "point_confidence": level, "method": "Bonferroni"}, points=list(points))
    save_csv(df, out, "resolution", meta)
    report(df)
    save_png(figure(df), out, "resolution", meta)
    print(f"runtime {time.perf_counter() - t0:.1f} s (simulation "
          f"{float(np.sum(df.runtime_s)):.2f} s, the rest planning)")


if __name__ == "__main__":
    main()

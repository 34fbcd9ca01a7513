"""The paper's analytical claims, checked on the paper scenario with the optimizer.

Prints (and writes CSV/PNG for):

* Remark 1 -- for a fixed transmission time T_t, the average AoI gain G_avg
  first increases then decreases in the sensing time T_s (one optimum);
* Proposition 2 -- the sensing time grows logarithmically with p_th, i.e.
  linearly in -ln(1 - p_th);
* Fig. 1 ordering -- exact expected total AoI of dp, greedy and the two
  readings of random for several horizons T, with the reductions the paper
  reports (about 15 % vs greedy, over 40 % vs random). A randomized policy
  (random: a uniformly random task each cycle; random-round: a random
  permutation of the tasks each round) is a distribution over task orders:
  its expected total AoI is the mean of the exact expectations of sampled
  orders (those of the Fig. 1 campaign: orders 0..K-1 of its seed), with
  the t-interval over the orders;
* Fig. 6 -- ratio of the sensing time (flight + attempts) to the transmission
  time against p_th, one curve per gamma_th.

Usage: python analysis/paper_claims.py [--quick] [--out out/]
"""

from __future__ import annotations

import math
import time

import numpy as np
import pandas as pd
from _common import out_dir, parser, pyplot, save_csv, save_png

import aoi_des
from aoi_des import sensing_attempts_needed
from aoi_des.planning.randomized import RANDOMIZED, OrderCache

#: Sampled orders per randomized policy and horizon (the first of the Fig. 1 campaign's).
ORDERS = 200
QUICK_ORDERS = 10
COLOURS = {"greedy": "tab:orange", "random": "tab:red", "random-round": "tab:purple"}


def remark1(sc: aoi_des.Scenario) -> pd.DataFrame:
    """G_avg(T_s) with T_t fixed, flight time from the transcendental equation.

    A cycle of task 0 from the start position, starting mid-horizon
    (t = T/3) with the task's age A_n(t) = T/6: the first cycle (age 0) is
    degenerate, its age drop being T_s itself.
    """
    start = np.asarray(sc.uav.start_m)
    t_start = sc.horizon_slots // 3
    g_prev = float(t_start - sc.horizon_slots // 6)
    c = aoi_des.optimize_cycle(sc, 0, start, t_start, g_prev, method="brute-force")
    assert c is not None
    target = sc.task_positions_m[0]
    d0 = float(np.linalg.norm(start - target))
    Tt = c.transmission_slots
    t0 = sc.sensing.attempt_slots
    Ts = np.arange(t0, sc.horizon_slots - t_start - Tt, dtype=float)
    x = aoi_des.optimal_flight_time(Ts, d0, sc.sensing.xi_per_m, sc.step_m)
    # The paper's linear-distance model, continuous omega = (T_s - x) / t0.
    d = np.maximum(d0 - sc.step_m * x, 0.0)
    omega = (Ts - x) / t0
    P = 1 - (1 - np.exp(-sc.sensing.xi_per_m * d)) ** omega
    G = np.asarray(aoi_des.average_gain(P, Ts, Ts + Tt, t_start, g_prev, sc.horizon_slots))
    df = pd.DataFrame({"sensing_slots": Ts, "flight_slots": x, "attempts": omega,
                       "success_probability": P, "average_gain": G})
    dG = np.sign(np.diff(G[np.isfinite(G)]))
    dG = dG[dG != 0]
    changes = int(np.sum(dG[1:] != dG[:-1]))
    i = int(np.nanargmax(G))
    print(f"Remark 1: T_t = {Tt} slots fixed; G_avg(T_s) has its maximum {G[i]:.6g} at "
          f"T_s = {Ts[i]:.0f} slots (T_s^f = {x[i]:.1f}); sign changes of dG/dT_s: {changes} "
          f"({'unimodal' if changes <= 1 else 'NOT unimodal'})")
    return df


def proposition2(sc: aoi_des.Scenario, quick: bool) -> pd.DataFrame:
    """Sensing time of the optimized first cycle against -ln(1 - p_th)."""
    pths = 1 - np.logspace(-1, -4, 4 if quick else 10)
    rows = []
    for p in pths:
        s = sc.with_overrides({"sensing.p_th": float(p)})
        c = aoi_des.optimize_cycle(s, 0, np.asarray(s.uav.start_m), 0, 0.0)
        w_close = int(sensing_attempts_needed(s, s.uav.min_height_m))
        rows.append({"p_th": p, "minus_log_one_minus_p_th": -math.log1p(-p),
                     "sensing_slots": c.sensing_slots, "flight_slots": c.flight_slots,
                     "attempts": c.attempts, "attempts_at_h_min": w_close,
                     "transmission_slots": c.transmission_slots})
    df = pd.DataFrame(rows)
    X = df["minus_log_one_minus_p_th"].to_numpy()
    y = df["sensing_slots"].to_numpy(dtype=float)
    slope, icpt = np.polyfit(X, y, 1)
    resid = y - (slope * X + icpt)
    p_close = math.exp(-sc.sensing.xi_per_m * sc.uav.min_height_m)
    theory = sc.sensing.attempt_slots / -math.log1p(-p_close)
    print(f"Proposition 2: T_s = {slope:.3f} * (-ln(1 - p_th)) + {icpt:.1f} slots, max residual "
          f"{np.max(np.abs(resid)):.2f} slots (omega is an integer: residuals up to one "
          f"attempt, {sc.sensing.attempt_slots} slots, are rounding); slope for sensing at "
          f"h_min above the target: t0 / -ln(1 - p) = {theory:.3f}")
    return df


def order_expectations(sc: aoi_des.Scenario, policy: str, seed: int, k: int) -> np.ndarray:
    """Exact expected total AoI of orders ``0..k-1`` of a randomized policy (root seed ``seed``)."""
    oc = OrderCache()
    return np.array([aoi_des.expected_total_aoi(
        aoi_des.plan(sc, policy, seed=seed, order=i, order_cache=oc), "exact")
        for i in range(k)])


def fig1(sc: aoi_des.Scenario, quick: bool, seed: int) -> pd.DataFrame:
    horizons = [10000, 20000] if quick else [10000, 20000, 30000, 40000, 50000, 60000]
    k = QUICK_ORDERS if quick else ORDERS
    rows = []
    for T in horizons:
        s = sc.with_overrides({"timing.horizon_slots": T})
        for pol in ("dp", "greedy"):
            t = time.perf_counter()
            p = aoi_des.plan(s, pol)
            ex = aoi_des.expected_total_aoi(p, "exact")
            rows.append({"horizon_slots": T, "policy": pol, "orders": np.nan, "cycles": len(p),
                         "expected_exact": ex, "expected_exact_se": 0.0, "ci_low": ex,
                         "ci_high": ex, "expected_approx": aoi_des.expected_total_aoi(p, "approx"),
                         "planning_s": time.perf_counter() - t})
        for pol in RANDOMIZED:
            t = time.perf_counter()
            ex = order_expectations(s, pol, seed, k)
            e = aoi_des.estimate(ex)
            rows.append({"horizon_slots": T, "policy": pol, "orders": k, "cycles": np.nan,
                         "expected_exact": e.mean, "expected_exact_se": e.se,
                         "ci_low": e.ci_low, "ci_high": e.ci_high, "expected_approx": np.nan,
                         "order_exact_std": float(np.std(ex, ddof=1)),
                         "order_exact_min": float(ex.min()), "order_exact_max": float(ex.max()),
                         "planning_s": (time.perf_counter() - t) / k})
    df = pd.DataFrame(rows)
    dp = df[df.policy == "dp"].set_index("horizon_slots")["expected_exact"]
    ref = df["horizon_slots"].map(dp)
    # dp's exact value is a constant: the interval of 1 - dp / mean maps the mean's.
    df["dp_reduction_pct"] = 100 * (1 - ref / df["expected_exact"])
    df["dp_reduction_ci_low_pct"] = 100 * (1 - ref / df["ci_low"])
    df["dp_reduction_ci_high_pct"] = 100 * (1 - ref / df["ci_high"])
    for T, sub in df.groupby("horizon_slots"):
        r = sub.set_index("policy")
        parts = [f"Fig. 1, T = {T}: dp {r.loc['dp', 'expected_exact']:.5g}, greedy "
                 f"{r.loc['greedy', 'expected_exact']:.5g}: dp "
                 f"{r.loc['greedy', 'dp_reduction_pct']:.2f}% below greedy (paper: ~15%)"]
        for pol in RANDOMIZED:
            q = r.loc[pol]
            parts.append(f"{pol} {q['expected_exact']:.5g} [{q['ci_low']:.5g}, "
                         f"{q['ci_high']:.5g}] (mean over {k} orders, 95% CI; orders from "
                         f"{q['order_exact_min']:.4g} to {q['order_exact_max']:.4g}): dp "
                         f"{q['dp_reduction_pct']:.2f}% [{q['dp_reduction_ci_low_pct']:.2f}, "
                         f"{q['dp_reduction_ci_high_pct']:.2f}] below {pol}")
        print("; ".join(parts) + " (paper: >40% below random)")
    return df


def fig6(sc: aoi_des.Scenario, quick: bool) -> pd.DataFrame:
    pths = 1 - np.logspace(-1, -4, 3 if quick else 7)
    gammas = [10.0, 40.0] if quick else [10.0, 20.0, 30.0, 40.0, 50.0]
    base = sc.with_overrides({"timing.horizon_slots": 10000 if quick else 30000})
    rows = []
    for g in gammas:
        for p in pths:
            s = base.with_overrides({"sensing.p_th": float(p), "radio.snr_threshold_db": g})
            pl = aoi_des.plan(s, "dp")
            split = pl.time_split()
            sens = split["flight_slots"] + split["attempt_slots"]
            rows.append({"snr_threshold_db": g, "p_th": p, "one_minus_p_th": 1 - p,
                         "sensing_slots": sens, "transmission_slots": split["transmission_slots"],
                         "ratio": sens / split["transmission_slots"], "cycles": len(pl)})
    df = pd.DataFrame(rows)
    for g, sub in df.groupby("snr_threshold_db"):
        print(f"Fig. 6, gamma_th = {g:g} dB: sensing/transmission = "
              + ", ".join(f"{r:.3f}" for r in sub["ratio"]) + " for 1 - p_th = "
              + ", ".join(f"{v:.0e}" for v in sub["one_minus_p_th"]))
    return df


def main() -> None:
    args = parser(__doc__.splitlines()[0]).parse_args()
    out = out_dir(args.out)
    sc = aoi_des.load_scenario("paper")
    seed = aoi_des.load_campaign("fig1_total_time").seed
    k = QUICK_ORDERS if args.quick else ORDERS
    meta = aoi_des.run_metadata(sc, random_order_seed=seed, random_orders=k,
                                quick=bool(args.quick))
    plt = pyplot()
    r1 = remark1(sc)
    save_csv(r1, out, "remark1_gain_vs_sensing_time", meta)
    p2 = proposition2(sc, args.quick)
    save_csv(p2, out, "proposition2_sensing_time", meta)
    f1 = fig1(sc, args.quick, seed)
    save_csv(f1, out, "fig1_expected", meta)
    f6 = fig6(sc, args.quick)
    save_csv(f6, out, "fig6_ratio", meta)

    fig, ax = plt.subplots(2, 2, figsize=(10, 7.5))
    # Times on the axes in seconds, as in every figure (the CSVs keep slots).
    slot_s = sc.timing.slot_s
    ax[0, 0].plot(r1["sensing_slots"] * slot_s, r1["average_gain"] * slot_s)
    ax[0, 0].set(xlabel="sensing time T_s [s]", ylabel="G_avg [s] (eq. (13), ages in s)",
                 title="Remark 1: one optimum in T_s")
    ax[0, 1].plot(p2["minus_log_one_minus_p_th"], p2["sensing_slots"] * slot_s, "o-")
    ax[0, 1].set(xlabel="-ln(1 - p_th)", ylabel="T_s [s]", title="Proposition 2")
    for pol in ("greedy", *RANDOMIZED):
        sub = f1[f1.policy == pol]
        y = sub["dp_reduction_pct"]
        ax[1, 0].errorbar(sub["horizon_slots"] * sc.timing.slot_s, y,
                          yerr=[y - sub["dp_reduction_ci_low_pct"],
                                sub["dp_reduction_ci_high_pct"] - y],
                          fmt="o-", capsize=3, color=COLOURS[pol], label=f"vs {pol}"
                          + (f" ({k} orders, 95% CI)" if pol in RANDOMIZED else ""))
    for v, lab in ((15, "paper: ~15% vs greedy"), (40, "paper: >40% vs random")):
        ax[1, 0].axhline(v, color="grey", ls="--", lw=0.8)
        ax[1, 0].annotate(lab, (f1["horizon_slots"].min() * sc.timing.slot_s, v),
                          textcoords="offset points", xytext=(0, 3), fontsize=8, color="grey")
    ax[1, 0].set(xlabel="T [s]", ylabel="dp below the baseline [%]", ylim=(0, 45),
                 title="Fig. 1 (exact expectations)")
    ax[1, 0].legend(fontsize=8, loc="center right")
    for g, sub in f6.groupby("snr_threshold_db"):
        ax[1, 1].semilogx(sub["one_minus_p_th"], sub["ratio"], "o-", label=f"{g:g} dB")
    ax[1, 1].invert_xaxis()
    ax[1, 1].set(xlabel="1 - p_th", ylabel="sensing / transmission time", title="Fig. 6")
    ax[1, 1].legend(title="gamma_th")
    fig.tight_layout()
    save_png(fig, out, "paper_claims", meta)


if __name__ == "__main__":
    main()

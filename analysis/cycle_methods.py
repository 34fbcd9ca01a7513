"""The paper's one-cycle optimization against the brute-force optimum (Section IV).

For every task of the paper scenario, from the UAV start and from the point
of best SNR (where transmission flights end), at t = T/3 with age T/6, and
for several p_th: the design (flight slots, attempts, P) and the average AoI
gain G_avg found by the paper's iteration and by exhaustive search over
(flight slots, attempts) on the slot grid, and the gap.

Why they differ (printed at the end): the paper's sensing step holds T_t
fixed, so an extra attempt costs it t0 = 2 slots, while with Table I's
values (20 Mb per attempt, ~20 Mb/s at best) it really costs about a second
of upload; and its flight-time equation assumes the distance shrinks
linearly at v_max, which fails once the UAV is down at h_min and flies
horizontally (the distance then shrinks more slowly and stops at h_min). The
brute force therefore stops the flight where the fewest attempts just reach
p_th, short of the point above the target.

Usage: python analysis/cycle_methods.py [--quick] [--out out/]
"""

from __future__ import annotations

import math
import time

import numpy as np
import pandas as pd
from _common import out_dir, parser, save_csv

import aoi_des
from aoi_des.config.link import best_snr_in_envelope
from aoi_des.planning.cycle import (
    optimize_cycle_brute_force,
    optimize_cycle_paper,
    optimize_cycle_threshold,
)


def main() -> None:
    args = parser(__doc__.splitlines()[0]).parse_args()
    out = out_dir(args.out)
    base = aoi_des.load_scenario("paper")
    meta = aoi_des.run_metadata(base, quick=bool(args.quick))
    pths = [0.99] if args.quick else [0.9, 0.99, 0.999, 0.9999]
    tasks = range(2) if args.quick else range(base.n_tasks)
    rows = []
    for p_th in pths:
        sc = base.with_overrides({"sensing.p_th": p_th})
        _, best = best_snr_in_envelope(sc)
        t = sc.horizon_slots // 3
        g_prev = float(t - sc.horizon_slots // 6)
        for where, x0 in (("start", np.asarray(sc.uav.start_m)), ("best-snr", best)):
            for n in tasks:
                t1 = time.perf_counter()
                a = optimize_cycle_paper(sc, n, x0, t, g_prev)
                t2 = time.perf_counter()
                b = optimize_cycle_brute_force(sc, n, x0, t, g_prev)
                t3 = time.perf_counter()
                c = optimize_cycle_threshold(sc, n, x0, t, g_prev)
                t4 = time.perf_counter()
                assert a is not None and b is not None and c is not None
                # Distance at which the brute force's attempts just reach p_th.
                d_star = -math.log(1 - (1 - p_th) ** (1 / b.attempts)) / sc.sensing.xi_per_m
                rows.append({
                    "p_th": p_th, "start": where, "task": n,
                    "paper_flight_slots": a.flight_slots, "paper_attempts": a.attempts,
                    "paper_P": a.success_probability, "paper_G_avg": a.average_gain,
                    "paper_iterations": a.iterations, "paper_s": t2 - t1,
                    "brute_flight_slots": b.flight_slots, "brute_attempts": b.attempts,
                    "brute_P": b.success_probability, "brute_G_avg": b.average_gain,
                    "brute_s": t3 - t2,
                    "threshold_flight_slots": c.flight_slots, "threshold_attempts": c.attempts,
                    "threshold_G_avg": c.average_gain, "threshold_s": t4 - t3,
                    "threshold_gap_percent": 100 * (1 - c.average_gain / b.average_gain),
                    "gap_percent": 100 * (1 - a.average_gain / b.average_gain),
                    "distance_where_attempts_reach_p_th_m": d_star,
                })
    df = pd.DataFrame(rows)
    save_csv(df, out, "cycle_methods", meta)
    with pd.option_context("display.width", 200, "display.max_columns", 30):
        cols = ["p_th", "start", "task", "paper_flight_slots", "paper_attempts", "paper_P",
                "brute_flight_slots", "brute_attempts", "brute_P", "gap_percent",
                "paper_iterations", "threshold_gap_percent"]
        print(df[cols].to_string(index=False, float_format=lambda v: f"{v:.4g}"))
    print(f"gap of the paper's method to the brute-force optimum: median "
          f"{df['gap_percent'].median():.2f}%, max {df['gap_percent'].max():.2f}% "
          f"(never negative: min {df['gap_percent'].min():.2e}%)")
    print(f"gap of aoi-des's threshold method: median {df['threshold_gap_percent'].median():.3f}%, "
          f"max {df['threshold_gap_percent'].max():.3f}%")
    print(f"time per cycle: paper {df['paper_s'].median() * 1e3:.0f} ms, threshold "
          f"{df['threshold_s'].median() * 1e3:.0f} ms, brute force "
          f"{df['brute_s'].median() * 1e3:.0f} ms (medians)")


if __name__ == "__main__":
    main()

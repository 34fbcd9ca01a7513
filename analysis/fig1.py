"""Fig. 1 of the paper: total time T vs total AoI for dp, greedy and random.

Simulated means with 95% CI bars (campaign fig1_total_time, common random
numbers across T and policies) and the exact expected total AoI as lines;
prints the dp vs greedy and dp vs random reductions with the paper's
(about 15% and over 40%).

Usage: python analysis/fig1.py [--store fig1.sqlite] [--quick] [--out out/]
"""

from __future__ import annotations

from _common import campaign_figure, pyplot, save_csv, save_png

QUICK = {"grid.timing.horizon_slots": [6000, 10000], "replications.min": 200,
         "replications.max": 400, "replications.batch": 200}


def main() -> None:
    _, out, df, meta = campaign_figure("fig1_total_time", __doc__, QUICK)
    T = "timing.horizon_slots"
    df = df.sort_values([T, "policy"])
    save_csv(df, out, "fig1", meta)
    for t, sub in df.groupby(T):
        s = sub.set_index("policy")
        msg = [f"T = {int(t)} slots ({int(t) / 100:g} s):"]
        for pol in ("greedy", "random"):
            if pol in s.index:
                r = s.loc[pol]
                msg.append(f"dp {r['reduction_by_reference_pct']:.2f}% below {pol} "
                           f"(paired diff {r['diff_mean']:.4g} [{r['diff_ci_low']:.4g}, "
                           f"{r['diff_ci_high']:.4g}])")
        print(" ".join(msg) + "; paper: ~15% vs greedy, >40% vs random")
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(7, 4.5))
    for pol, sub in df.groupby("policy"):
        x = sub[T] * 0.01
        line = ax.plot(x, sub["expected_exact"], "-", lw=1)[0]
        ax.errorbar(x, sub["mean"], yerr=sub["half_width"], fmt="o", ms=4, capsize=3,
                    color=line.get_color(), label=f"{pol}: simulated (95% CI)")
        ax.plot([], [], "-", color=line.get_color(), label=f"{pol}: exact expectation")
    ax.set(xlabel="total time T [s]", ylabel="total AoI [slots]",
           title="Fig. 1: total AoI vs T (paper scenario)")
    ax.legend(fontsize=8)
    fig.tight_layout()
    save_png(fig, out, "fig1", meta)


if __name__ == "__main__":
    main()

"""AoI under the stochastic link models relative to the paper's mean-pathloss link.

For each policy, the same replications (common random numbers: the sensing
outcomes are identical across link models) are simulated with the `mean`,
`los-nlos` and `los-nlos-shadowing` links; the table gives the relative
increase of the mean total AoI with its paired 95% CI.

Usage: python analysis/stochastic_links.py [--quick] [--out out/] [--replications R]
"""

from __future__ import annotations

import numpy as np
import pandas as pd
from _common import out_dir, parser, pyplot, save_csv, save_png

import aoi_des

LINKS = ("los-nlos", "los-nlos-shadowing")


def main() -> None:
    ap = parser(__doc__.splitlines()[0])
    ap.add_argument("--replications", type=int, default=None)
    ap.add_argument("--jobs", type=int, default=-1)
    args = ap.parse_args()
    out = out_dir(args.out)
    T = 8000 if args.quick else 30000
    R = args.replications or (40 if args.quick else 1000)
    sc = aoi_des.load_scenario("paper", {"timing.horizon_slots": T})
    plans = {p: aoi_des.plan(sc, p) for p in ("dp", "greedy", "random")}
    base = aoi_des.simulate(sc, policy=list(plans), plans=plans, replications=R, seed=0,
                            engine="des", n_jobs=args.jobs).replications
    rows = []
    for link in LINKS:
        res = aoi_des.simulate(sc, policy=list(plans), plans=plans, replications=R, seed=0,
                               link=link, n_jobs=args.jobs).replications
        for pol in plans:
            a = res[res.policy == pol].sort_values("replication")["total_aoi"].to_numpy(float)
            b = base[base.policy == pol].sort_values("replication")["total_aoi"].to_numpy(float)
            d = aoi_des.paired_difference(a, b)
            m, h = d.mean, d.half_width
            rows.append({"link": link, "policy": pol, "replications": d.n,
                         "mean_mean_link": b.mean(), "mean": a.mean(),
                         "increase_percent": 100 * m / b.mean(),
                         "ci95_low_percent": 100 * (m - h) / b.mean(),
                         "ci95_high_percent": 100 * (m + h) / b.mean()})
    df = pd.DataFrame(rows)
    meta = aoi_des.run_metadata(sc, seed=0, engine="des", link=["mean", *LINKS],
                                policies=list(plans), replications=R)
    save_csv(df, out, "stochastic_links", meta)
    for r in df.itertuples(index=False):
        print(f"{r.link:<19} {r.policy:<7} AoI {r.increase_percent:+.3f}% vs the mean link, "
              f"95% CI [{r.ci95_low_percent:+.3f}, {r.ci95_high_percent:+.3f}]% "
              f"(n = {r.replications}, T = {T})")
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(7, 4))
    pols = list(plans)
    x = np.arange(len(pols))
    for k, link in enumerate(LINKS):
        sub = df[df.link == link].set_index("policy").loc[pols]
        err = [sub.increase_percent - sub.ci95_low_percent,
               sub.ci95_high_percent - sub.increase_percent]
        ax.bar(x + (k - 0.5) * 0.35, sub.increase_percent, 0.35, yerr=err, capsize=4, label=link)
    ax.set_xticks(x, pols)
    ax.axhline(0, color="k", lw=0.8)
    ax.set(ylabel="total AoI increase vs mean link [%]",
           title=f"stochastic links, paired 95% CI, T = {T}")
    ax.legend()
    fig.tight_layout()
    save_png(fig, out, "stochastic_links", meta)


if __name__ == "__main__":
    main()

"""One realization's AoI sample path per task against the expected AoI path.

Plans the paper scenario with the DP, simulates one replication with the
SimPy engine (trace on) and plots A_n(t) of every task with E[A_n(t)] (the
exact recursion of Section II-D), marking the deliveries whose sensing
failed.

Usage: python analysis/sample_path.py [--quick] [--out out/] [--seed S] [--replication R]
"""

from __future__ import annotations

import numpy as np
import pandas as pd
from _common import out_dir, parser, pyplot, save_csv, save_png

import aoi_des


def main() -> None:
    ap = parser(__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--replication", type=int, default=None,
                    help="replication to show (default: the first of 0..49 with a failed "
                         "sensing, so that both kinds of delivery show)")
    ap.add_argument("--p-th", type=float, default=0.9,
                    help="p_th (default 0.9, low enough for failures to show)")
    args = ap.parse_args()
    out = out_dir(args.out)
    T = 10000 if args.quick else 30000
    sc = aoi_des.load_scenario("paper", {"timing.horizon_slots": T, "sensing.p_th": args.p_th})
    pl = aoi_des.plan(sc, "dp")
    n_rep = 50 if args.replication is None else args.replication + 1
    res = aoi_des.simulate(sc, plans={"dp": pl}, replications=n_rep, seed=args.seed,
                           engine="des", trace=True, n_jobs=1)
    traces = res.traces["dp"]
    if args.replication is None:
        has_failure = [any(e.kind == "deliver" and not e.value for e in tr.events)
                       for tr in traces]
        args.replication = has_failure.index(True) if any(has_failure) else 0
    tr = traces[args.replication]
    expected = aoi_des.expected_aoi_path(pl)
    t = np.arange(1, T + 1)
    rows = {"slot": t}
    for n, name in enumerate(sc.task_names):
        rows[f"sample_{name}"] = tr.aoi[n]
        rows[f"expected_{name}"] = expected[n]
    meta = {**res.metadata, "replication_shown": args.replication}
    save_csv(pd.DataFrame(rows), out, "sample_path", meta)
    failed = [e for e in tr.events if e.kind == "deliver" and not e.value]
    print(f"replication {args.replication} of seed {args.seed}: {len(pl)} cycles, "
          f"{len(failed)} delivered updates whose sensing failed; total AoI "
          f"{int(tr.aoi.sum())} slots (expected {aoi_des.expected_total_aoi(pl):.6g})")
    plt = pyplot()
    fig, axes = plt.subplots(sc.n_tasks, 1, figsize=(9, 1.8 * sc.n_tasks), sharex=True)
    sec = sc.timing.slot_s
    for n, ax in enumerate(np.atleast_1d(axes)):
        ax.plot(t * sec, tr.aoi[n] * sec, lw=1, label="sample path")
        ax.plot(t * sec, expected[n] * sec, lw=1, ls="--", label="E[A(t)]")
        for e in failed:
            if e.task == n:
                ax.axvline(e.slot * sec, color="red", lw=0.8, alpha=0.6)
        ax.set_ylabel(f"{sc.task_names[n]}: AoI [s]")
    np.atleast_1d(axes)[0].legend(loc="upper left", fontsize=8)
    np.atleast_1d(axes)[-1].set_xlabel("time [s]  (red: delivery of a failed sensing)")
    fig.suptitle(f"AoI sample path vs expectation, dp plan, p_th = {args.p_th}")
    fig.tight_layout()
    save_png(fig, out, "sample_path", meta)


if __name__ == "__main__":
    main()

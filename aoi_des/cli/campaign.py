"""``aoi-des campaign``: run, inspect, summarize and export simulation campaigns.

::

    aoi-des campaign list [--json]
    aoi-des campaign show FILE [--json]
    aoi-des campaign run FILE --store PATH [--jobs J] [--backend loky|dask]
                         [--scheduler-address ADDR] [--quiet] [--force] [--set KEY=VALUE]
    aoi-des campaign status --store PATH [--json]
    aoi-des campaign summary --store PATH [--json | --csv] [--reference POLICY]
    aoi-des campaign export --store PATH --format csv|parquet --out FILE

A thin layer over :mod:`aoi_des.campaign` and :mod:`aoi_des.runner`.
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Callable
from typing import Any


def _overrides(items: list[str] | None) -> dict[str, Any]:
    from aoi_des.config.schema import parse_override

    out: dict[str, Any] = {}
    for it in items or []:
        k, v = parse_override(it)
        out[k] = v
    return out


def _print_json(obj: Any) -> None:
    from aoi_des.cli.main import _print_json as pj

    pj(obj)


def _fmt(v: Any) -> str:
    if v is None:
        return "-"
    if isinstance(v, float):
        return "-" if math.isnan(v) else f"{v:.6g}"
    return str(v)


def cmd_list(args: argparse.Namespace) -> int:
    from aoi_des.experiments.campaign import bundled_campaigns
    from aoi_des.config.schema import bundled_dir

    names = bundled_campaigns()
    if args.json:
        _print_json({"bundled": names, "folder": str(bundled_dir())})
    else:
        print("\n".join(names))
    return 0


def cmd_show(args: argparse.Namespace) -> int:
    from aoi_des.experiments.campaign import load_campaign

    c = load_campaign(args.file, _overrides(args.set))
    rec = c.record()
    if args.json:
        _print_json(rec)
        return 0
    r = c.replications
    rule = (f"{r.count} each" if not r.sequential else
            f"until the {100 * r.confidence:g}% CI half-width <= "
            f"{100 * (r.relative_half_width or 0):g}% of the mean, {r.min}..{r.max}")
    print(f"campaign {c.name!r} ({c.id})" + (f": {c.description}" if c.description else ""))
    print(f"  scenario {c.scenario_source}, overrides {c.overrides or '{}'}")
    print(f"  policies {', '.join(c.policies)}; link {c.link}; engine {c.engine}; "
          f"seed {c.seed}; replications {rule}")
    print(f"  {len(c.points)} points x {len(c.policies)} policies:")
    for p in c.points:
        print(f"    {p.index:>3}  {p.label()}" + ("" if p.origin == "grid" else f"  [{p.origin}]"))
    return 0


def cmd_run(args: argparse.Namespace) -> int:
    from aoi_des.experiments.campaign import load_campaign
    from aoi_des.experiments.runner import run_campaign

    c = load_campaign(args.file, _overrides(args.set))
    rec = run_campaign(c, args.store, n_jobs=args.jobs, backend=args.backend,
                       scheduler_address=args.scheduler_address,
                       progress=False if args.quiet else None, force=args.force)
    if args.json:
        _print_json(rec.to_dict())
    elif not args.quiet or rec.failures:
        print(f"campaign {rec.campaign_id}: {rec.status}; points {rec.points_done} done, "
              f"{rec.points_failed} failed of {rec.points_total}; {rec.replications_run} "
              f"replications run ({rec.replications_stored} stored) in {rec.wall_time_s:.1f} s "
              f"[{rec.backend}, {rec.n_jobs} jobs] -> {rec.store}")
        for f in rec.failures:
            print(f"  failed: point {f['point']} {f['policy']}: {f['error']}")
    return 0


def cmd_status(args: argparse.Namespace) -> int:
    from aoi_des.experiments.reports import campaign_status

    st = campaign_status(args.store)
    if args.json:
        _print_json(st)
        return 0
    c, n = st["campaign"], st["counts"]
    print(f"store {st['store']}: campaign {c['campaign_name']!r} "
          f"(hash {str(c['campaign_hash'])[:12]}), aoi-des {c['code_version']} "
          f"(source {str(c['source_hash'])[:12]}), seed {c['root_seed']}")
    print(f"  created {c['created_at']}, last run ended {c['ended_at'] or '-'}; "
          f"{len(st['runs'])} run(s), last: "
          + (st["runs"][-1]["status"] if st["runs"] else "-"))
    print(f"  {n['pairs']} (point, policy) pairs: {n.get('done', 0)} done, "
          f"{n.get('failed', 0)} failed, "
          f"{n['pairs'] - n.get('done', 0) - n.get('failed', 0)} missing; "
          f"{n['replications_stored']} replications stored")
    print(f"  {'point':>5}  {'policy':<7} {'status':<8} {'stored':>7} {'needed':>7}  grid / error")
    for r in st["pairs"]:
        grid = ", ".join(f"{k}={v}" for k, v in r["grid"].items())
        tail = grid + (f"  ERROR: {r['error']}" if r["error"] else "")
        print(f"  {r['point']:>5}  {r['policy']:<7} {r['status']:<8} {r['stored']:>7} "
              f"{_fmt(r['needed']):>7}  {tail}")
    return 0


SUMMARY_COLUMNS = ["policy", "status", "replications", "mean", "ci_low", "ci_high",
                   "expected_exact", "expected_approx", "dev_exact_se", "dev_approx_se",
                   "diff_mean", "diff_ci_low", "diff_ci_high", "reduction_by_reference_pct",
                   "sensing_to_transmission_ratio"]


def cmd_summary(args: argparse.Namespace) -> int:
    from aoi_des.experiments.reports import campaign_summary

    df = campaign_summary(args.store, reference=args.reference or "dp")
    if args.csv:
        df.to_csv(sys.stdout, index=False)
        return 0
    if args.json:
        _print_json(df.astype(object).where(df.notna(), None).to_dict(orient="records"))
        return 0
    if not len(df):
        print("no points")
        return 0
    ref = df["reference"].iloc[0]
    grid = [c for c in df.columns if "." in c]
    cols = ["point", *grid, *SUMMARY_COLUMNS]
    out = df[cols].copy()
    print(f"total AoI [slots] per point and policy; 95% t-based CI; diff = policy - {ref} "
          f"(paired by replication); reduction = 100 (policy - {ref}) / policy")
    print(out.to_string(index=False, float_format=lambda v: f"{v:.6g}"))
    errs = df[df["error"].notna()]
    for _, r in errs.iterrows():
        print(f"point {r['point']} {r['policy']}: {r['error']}")
    return 0


def cmd_export(args: argparse.Namespace) -> int:
    from aoi_des.experiments.reports import export

    n = export(args.store, args.format, args.out)
    if args.json:
        _print_json({"rows": n, "out": args.out, "format": args.format})
    else:
        print(f"{n} rows -> {args.out}")
    return 0


def register(sub: Any, add_common: Callable[..., None]) -> None:
    """Add the ``campaign`` command to the ``aoi-des`` subparsers.

    ``add_common`` (the scenario commands' positional scenario, ``--set`` and
    ``--json``) is not used: a campaign's ``--set`` takes campaign keys.
    """
    sp = sub.add_parser("campaign", help="run and inspect simulation campaigns (grids of points)")
    csub = sp.add_subparsers(dest="action", metavar="ACTION", parser_class=type(sp))

    def campaign_args(p: argparse.ArgumentParser) -> None:
        p.add_argument("file", help="campaign TOML file or bundled name (e.g. fig1_total_time)")
        p.add_argument("--set", action="append", metavar="KEY=VALUE",
                       help="override a campaign key (repeatable), e.g. seed=3, "
                            "replications.count=100, overrides.timing.horizon_slots=3000, "
                            "grid.sensing.p_th=[0.9,0.99]; part of the campaign definition, "
                            "so resume a store with the same --set")
        p.add_argument("--json", action="store_true", help="machine-readable output")

    def store_arg(p: argparse.ArgumentParser) -> None:
        p.add_argument("--store", required=True, metavar="PATH",
                       help="SQLite results store (WAL mode)")

    p = csub.add_parser("list", help="bundled campaigns")
    p.add_argument("--json", action="store_true", help="machine-readable output")
    p.set_defaults(func=cmd_list)

    p = csub.add_parser("show", help="the campaign's expanded points")
    campaign_args(p)
    p.set_defaults(func=cmd_show)

    p = csub.add_parser("run", help="run or resume a campaign into a store")
    campaign_args(p)
    store_arg(p)
    p.add_argument("--jobs", type=int, default=None, metavar="J",
                   help="worker processes (default: all cores; Dask: local cluster size)")
    p.add_argument("--backend", choices=["loky", "dask"], default="loky",
                   help="joblib backend (default loky)")
    p.add_argument("--scheduler-address", default=None, metavar="ADDR",
                   help="Dask scheduler, e.g. tcp://127.0.0.1:8786 (default: a local cluster)")
    p.add_argument("--quiet", action="store_true", help="no progress bar, no summary line")
    p.add_argument("--force", action="store_true",
                   help="continue a store written by another code version")
    p.set_defaults(func=cmd_run)

    p = csub.add_parser("status", help="what is done, missing and failed")
    store_arg(p)
    p.add_argument("--json", action="store_true", help="machine-readable output")
    p.set_defaults(func=cmd_status)

    p = csub.add_parser("summary", help="statistics per point and policy")
    store_arg(p)
    g = p.add_mutually_exclusive_group()
    g.add_argument("--json", action="store_true", help="machine-readable output")
    g.add_argument("--csv", action="store_true", help="CSV on stdout")
    p.add_argument("--reference", default=None, metavar="POLICY",
                   help="policy for the paired differences (default dp)")
    p.set_defaults(func=cmd_summary)

    p = csub.add_parser("export", help="tidy per-replication data to CSV or Parquet")
    store_arg(p)
    p.add_argument("--format", required=True, choices=["csv", "parquet"])
    p.add_argument("--out", required=True, metavar="FILE")
    p.add_argument("--json", action="store_true", help="machine-readable output")
    p.set_defaults(func=cmd_export)

    def missing(a: argparse.Namespace) -> int:
        sp.print_help(sys.stderr)
        return 2

    sp.set_defaults(func=missing)

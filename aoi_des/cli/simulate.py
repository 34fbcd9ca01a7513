"""``aoi-des simulate``: plan and simulate a scenario, print the AoI with its CI."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from aoi_des.errors import AoiDesError

LINKS = ("mean", "los-nlos", "los-nlos-shadowing")
ENGINES = ("auto", "des", "vectorized")


def _policy_list(text: str) -> list[str] | str:
    if text == "all":
        return "all"
    return [p.strip() for p in text.split(",") if p.strip()]


def cmd_simulate(args: argparse.Namespace) -> int:
    from aoi_des.cli import main as cli
    from aoi_des.experiments.montecarlo import simulate

    sc = cli._load(args)
    plans = None
    if args.cycle_method:
        from aoi_des.planning.policies import plan

        names = ["dp", "greedy", "random"] if args.policy == "all" else _policy_list(args.policy)
        plans = {p: plan(sc, p, seed=args.seed, cycle_method=args.cycle_method) for p in names}
    res = simulate(
        sc, policy=_policy_list(args.policy), replications=args.replications, seed=args.seed,
        n_jobs=args.jobs, engine=args.engine, link=args.link,
        target_rel_halfwidth=args.precision, min_replications=args.min_replications,
        max_replications=args.max_replications, plans=plans,
    )
    if args.out:
        _write(res, Path(args.out))
    if args.json:
        cli._print_json(res.to_json_dict() | {"scenario": sc.name})
        return 0
    print(f"scenario {sc.name!r}: T = {sc.horizon_slots} slots, N = {sc.n_tasks} tasks, "
          f"link {res.link}, engine {res.engine}, seed {res.seed}, "
          f"{res.runtime_s:.2f} s simulating")
    for r in res.summary.itertuples(index=False):
        print(f"  {r.policy:<7} total AoI {r.mean:.6g} slots, 95% CI [{r.ci_low:.6g}, "
              f"{r.ci_high:.6g}] (+-{100 * r.relative_half_width:.3f}%), {r.replications} "
              "replications")
        print(f"          expected: exact {r.expected_exact:.6g} ({r.dev_exact_se:+.2f} SE), "
              f"approx {r.expected_approx:.6g} ({r.dev_approx_se:+.2f} SE)")
    for r in res.paired.itertuples(index=False):
        print(f"  {r.policy_a} - {r.policy_b}: {r.diff_mean:.6g} slots, 95% CI "
              f"[{r.diff_ci_low:.6g}, {r.diff_ci_high:.6g}] (paired by replication)")
    if args.out:
        print(f"wrote {args.out}")
    return 0


def _write(res: Any, out: Path) -> None:
    res.write(out, argument="--out")


def _checked(convert: Any, ok: Any, kind: str, rule: str) -> Any:
    """An argparse ``type``: convert the text, then check it against ``rule``."""

    def parse(text: str) -> Any:
        try:
            v = convert(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be {kind}, not {text!r}") from None
        if not ok(v):
            raise argparse.ArgumentTypeError(f"must be {rule}, not {v}")
        return v

    return parse


_positive_int = _checked(int, lambda v: v > 0, "an integer", "> 0")
_precision = _checked(float, lambda v: 0 < v < 1, "a number in (0, 1)", "in (0, 1)")
_jobs = _checked(int, lambda v: v >= 1 or v == -1, "an integer", ">= 1 or -1 (all cores)")


def register(sub: Any, add_common: Any) -> None:
    p = sub.add_parser(
        "simulate", help="plan and simulate: Monte Carlo AoI with confidence intervals",
        description="Plan the scenario with the given policies and simulate the plans over "
                    "many sampled realizations; prints the mean total AoI with its 95% CI, "
                    "the exact and approximate expectations and paired differences.")
    add_common(p)
    p.add_argument("--policy", default="dp", help="dp, greedy, random, a comma list, or all")
    p.add_argument("--replications", type=_positive_int, default=2000,
                   help="number of replications (default 2000)")
    p.add_argument("--seed", type=int, default=0, help="root seed (default 0)")
    p.add_argument("--jobs", type=_jobs, default=-1, help="worker processes (-1: all cores)")
    p.add_argument("--engine", choices=ENGINES, default="auto",
                   help="auto (vectorized for the mean link), des (SimPy) or vectorized")
    p.add_argument("--link", choices=LINKS, default="mean", help="BS link model")
    p.add_argument("--precision", type=_precision, default=None,
                   help="sequential stopping: target relative CI half-width, e.g. 0.005")
    p.add_argument("--min-replications", type=_positive_int, default=100)
    p.add_argument("--max-replications", type=_positive_int, default=100_000)
    p.add_argument("--cycle-method", choices=["paper", "threshold", "brute-force"], default=None,
                   help="one-cycle optimizer (default: the scenario's planner.cycle_method)")
    p.add_argument("--out", default=None, metavar="FILE",
                   help="write results: .csv / .parquet (per replication, plus *_summary) or "
                        ".json")
    p.set_defaults(func=cmd_simulate)

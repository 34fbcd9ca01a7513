"""``aoi-des bench``: the benchmark suite (:mod:`aoi_des.bench`) as a command.

::

    aoi-des bench [--quick] [--json] [--out FILE] [--only NAME[,NAME...]] [--profile N]

Prints a table (name, a, b, ratio, target, met) or, with ``--json``, the
whole record; ``--out`` also writes the JSON to a file. Progress lines go to
stderr. A missed row prints what limits it and the command that profiles
it: ``--profile N`` runs the rows under :mod:`cProfile` and prints the ``N``
functions with the most own time in this process (a campaign's workers run
in processes of their own: the ``end_to_end`` and ``parallel_*`` rows'
worker time is not in it).
"""

from __future__ import annotations

import argparse
import cProfile
import io
import json
import pstats
import sys
from pathlib import Path
from typing import Any

from aoi_des.bench.suite import MEASUREMENTS, run_benchmarks
from aoi_des.errors import AoiDesError
from aoi_des.experiments.tables.files import jsonable


def _side(s: dict[str, Any]) -> str:
    if "median" in s:
        med, lo, hi = s["median"], s["min"], s["max"]
        rng = "" if lo == hi else f" [{lo:.4g}, {hi:.4g}]"
        return f"{med:.4g}{rng} {s['unit']}"
    if "bytes_per_replication" in s:
        return f"{s['bytes_per_replication']:.4g} {s['unit']}"
    return "-"


def _parallel_lines(m: dict[str, Any]) -> list[str]:
    raw, f = m["raw_machine_scaling"], m["fraction_of_ceiling_samples"]
    return [f"  fraction of the ceiling (speedup / parallel_ceiling, per repeat): "
            f"{m['fraction_of_ceiling']:.3g} [{min(f):.3g}, {max(f):.3g}] (target >= 0.95); "
            f"ceiling {m['ceiling']:.3g}",
            f"  driver / the ceiling's processes: {m['driver_overhead']['one_worker']:.3f} "
            f"(1 worker), {m['driver_overhead']['two_workers']:.3f} (2 workers)",
            f"  raw machine scaling (2 busy loops vs 1): {raw['ratio']:.3g} "
            f"[{raw['ratio_min']:.3g}, {raw['ratio_max']:.3g}]; speedup / raw "
            f"scaling = {m['speedup_over_raw_scaling']:.3g}"]


def _rng_floor_lines(m: dict[str, Any]) -> list[str]:
    pg = m["per_generator_floor"]
    bd = m["breakdown"]
    return [f"  per-replication-Generator floor: {pg['median']:.4g} {pg['unit']} "
            f"(engine / it = {m['ratio_vs_per_generator_floor']:.3g}); engine split: "
            f"uniforms {bd['sensing_uniforms']['median']:.3g}, AoI "
            f"{bd['simulate_uniforms']['median']:.3g} {bd['unit']}"]


def _planner_lines(m: dict[str, Any]) -> list[str]:
    pp = m["a"]["per_policy"]
    return ["  paper scenario per policy: " + ", ".join(
        f"{p} {v['median']:.3g} s" for p, v in pp.items())]


def _memory_lines(m: dict[str, Any]) -> list[str]:
    return [f"  {s['label']}: {s['peak_rss_small_bytes'] / 2**20:.1f} -> "
            f"{s['peak_rss_large_bytes'] / 2**20:.1f} MiB, "
            f"{s['bytes_per_replication']:.1f} bytes/replication; result table "
            f"{s['result_table_bytes_per_replication']:.0f} bytes/replication "
            f"({s['ratio_to_record']:.3g}x)" for s in (m["a"], m["b"])]


def _transmission_lines(m: dict[str, Any]) -> list[str]:
    gap = m["max_bits_difference_relative"]
    start = ", ".join(f"{x:g}" for x in m["start_m"])
    return [f"  flight from ({start}) m carrying {m['need_bits']:g} bits: "
            f"{m['a']['slots']} slots (scalar), {m['b']['slots']} (vectorised); carried bits "
            f"differ by at most {'-' if gap is None else f'{gap:.2g}'} of the need"]


def _g(x: float | None, fmt: str = ".3g") -> str:
    return "-" if x is None else format(x, fmt)


def _importance_lines(m: dict[str, Any]) -> list[str]:
    nv, im, ex = m["naive"], m["importance"], m["exact"]
    return [f"  variance-reduction factor at p_th {m['p_th']:g}: "
            f"{_g(m['variance_reduction_factor'])} sampled (naive {nv['replications']} "
            f"replications, {nv['events']} failing; importance {im['replications']}, "
            f"{im['events']} failing, effective sample size "
            f"{_g(im['effective_sample_size'])}), {_g(m['variance_reduction_factor_exact'])} "
            f"exact",
            f"  efficiency per second (factor / cost ratio): "
            f"{_g(m['efficiency_per_second'])} sampled, "
            f"{_g(m['efficiency_per_second_exact'])} exact; mean total AoI: naive "
            f"{nv['mean']:.10g} +- {_g(nv['se'])}, importance {im['mean']:.10g} +- "
            f"{_g(im['se'])}" + ("" if ex is None else f", exact {ex['mean']:.10g}")]


def _fleet_planning_lines(m: dict[str, Any]) -> list[str]:
    aw = m["aware"]
    return [f"  the fleet / its UAVs planned alone: {m['fleet_over_uavs']:.3g}; the "
            f"contention-aware plan (fleet.planning = 'aware', once): {aw['planning_s']:.3g} s, "
            f"expected total AoI {aw['reduction_pct']:.3g}% below the independent plan's"]


def _fleet_vectorized_lines(m: dict[str, Any]) -> list[str]:
    return [f"  engine / the floor of drawing its uniforms: {m['engine_over_floor']:.3g}"]


#: Extra lines of the measurements that have more than two sides to show.
_DETAILS = {"parallel_speedup": _parallel_lines, "vectorized_vs_rng_floor": _rng_floor_lines,
            "planner": _planner_lines, "memory_per_replication": _memory_lines,
            "scalar_transmission": _transmission_lines, "importance_sampling": _importance_lines,
            "fleet_planning": _fleet_planning_lines, "fleet_vectorized": _fleet_vectorized_lines}


def _load_line(m: dict[str, Any]) -> str:
    q = m["ratio_quiet"]
    return (f"  other processes' load: up to {m['other_load_max_cores']:.2f} cores; "
            f"{m['disturbed_repeats']}/{m['repeats']} repeats disturbed (> "
            f"0.25 cores); ratio over the quiet repeats: {'-' if q is None else f'{q:.3g}'}")


def _loads(x: list[float] | None) -> str:
    """Load averages (1, 5, 15 min) with 2 decimals, ``-`` where the platform has none."""
    return "-" if x is None else "[" + ", ".join(f"{v:.2f}" for v in x) + "]"


def _summary(result: dict[str, Any]) -> str:
    rows = [("name", "a (median [min, max])", "b (median [min, max])", "ratio [min, max]",
             "target", "met")]
    for m in result["measurements"]:
        rng = "" if m["ratio_min"] == m["ratio_max"] else \
            f" [{m['ratio_min']:.3g}, {m['ratio_max']:.3g}]"
        rows.append((m["name"], _side(m["a"]), _side(m["b"]), f"{m['ratio']:.3g}{rng}",
                     f"{m['direction']} {m['target']:.3g} {m['unit']}",
                     "yes" if m["met"] else "NO"))
    w = [max(len(r[k]) for r in rows) for k in range(len(rows[0]))]
    lines = ["  ".join(c.ljust(w[k]) for k, c in enumerate(r)).rstrip() for r in rows]
    lines.insert(1, "  ".join("-" * x for x in w))
    return "\n".join(lines)


def table(result: dict[str, Any]) -> str:
    """The readable table of a :func:`aoi_des.bench.suite.run_benchmarks` result."""
    out = [_summary(result), ""]
    for m in result["measurements"]:
        out.append(f"{m['name']}:")
        out.append(f"  a: {m['a']['label']}")
        out.append(f"  b: {m['b']['label']}")
        out.extend(_DETAILS.get(m["name"], lambda _: [])(m))
        if "other_load_max_cores" in m:
            out.append(_load_line(m))
        if m.get("notes"):
            out.append(f"  {m['notes']}")
        if m.get("limits"):
            out.append(f"  MISSED; what limits it: {m['limits']}; profile: "
                       f"{m['profile_command']}")
    mc = result["machine"]
    out.append("")
    out.append(f"machine: {mc['cpu_model']}, {mc['cpu_count']} CPUs, {mc['platform']}, "
               f"Python {mc['python']}, numpy {mc['numpy']}, simpy {mc['simpy']}; load "
               f"average {_loads(mc['load_average'])} -> {_loads(mc['load_average_end'])}")
    out.append(f"{'QUICK run (small sizes): not the figures to quote; ' if result['quick'] else ''}"
               f"{result['wall_time_s']:.1f} s in all")
    return "\n".join(out)


def cmd_bench(args: argparse.Namespace) -> int:
    only = None
    if args.only:
        only = [x.strip() for x in args.only.split(",") if x.strip()]
        bad = [x for x in only if x not in MEASUREMENTS]
        if bad:
            raise AoiDesError(f"--only {bad[0]!r}: unknown measurement (choose from "
                              f"{', '.join(MEASUREMENTS)})")

    def progress(line: str) -> None:
        print(f"bench: {line}", file=sys.stderr, flush=True)

    if args.profile is not None and args.profile < 1:
        raise AoiDesError(f"--profile {args.profile}: the number of functions to print must "
                          f"be at least 1")
    prof = cProfile.Profile() if args.profile is not None else None
    if prof is not None:
        prof.enable()
    try:
        res = run_benchmarks(quick=args.quick, progress=None if args.quiet else progress,
                             only=only)
    finally:
        if prof is not None:
            prof.disable()
    text = json.dumps(jsonable(res), indent=2)
    if args.out:
        out = Path(args.out)
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(text + "\n")
    print(text if args.json else table(res))
    if args.out and not args.json:
        print(f"wrote {args.out}")
    if prof is not None:
        print(profile_table(prof, args.profile), file=sys.stderr if args.json else sys.stdout)
    return 0


def profile_table(prof: cProfile.Profile, n: int) -> str:
    """The ``n`` functions of ``prof`` with the most own time, as :mod:`pstats` prints them."""
    buf = io.StringIO()
    buf.write(f"profile (this process; the {n} functions with the most own time):\n")
    pstats.Stats(prof, stream=buf).strip_dirs().sort_stats("tottime").print_stats(n)
    return buf.getvalue().rstrip()


def register(sub: Any, add_common: Any) -> None:
    p = sub.add_parser(
        "bench", help="benchmark suite: each figure a ratio of two things timed side by side",
        description="Measure the engines, the planner and the campaigns on this machine. Each "
                    "figure is the ratio of two things timed interleaved (a, b, a, b, ...; "
                    "median of at least 5, min and max shown), so the machine's noise "
                    "cancels. The full run takes several minutes.")
    p.add_argument("--quick", action="store_true",
                   help="small sizes, under a minute (checks the suite; not figures to quote)")
    p.add_argument("--json", action="store_true", help="machine-readable output")
    p.add_argument("--out", default=None, metavar="FILE", help="also write the JSON to FILE")
    p.add_argument("--only", default=None, metavar="NAMES",
                   help="comma list of measurements to run (default: all)")
    p.add_argument("--quiet", action="store_true", help="no progress lines on stderr")
    p.add_argument("--profile", type=int, default=None, metavar="N",
                   help="run under cProfile and print the N functions with the most own time "
                        "(this process only: a campaign's workers are not in it); on stderr "
                        "with --json")
    p.set_defaults(func=cmd_bench)

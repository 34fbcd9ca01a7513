"""Command-line interface: a thin layer over the public API.

Every command has ``--help`` and ``--json``; scenario commands take
``--set KEY=VALUE`` overrides (repeatable). User errors print one line
``aoi-des: error: ...`` on stderr and exit with status 2, without a
traceback.
"""

from __future__ import annotations

import argparse
import json
import math
import re
import sys
from collections.abc import Callable, Sequence
from typing import Any, NoReturn

import numpy as np

from aoi_des.errors import NO_VALUE, AoiDesError, FieldError, ScenarioError, format_field

EXIT_USAGE = 2


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:  # one line, exit 2 (argparse's convention)
        self.exit(EXIT_USAGE, f"{self.prog}: error: {message}\n")


def _jsonable(x: Any) -> Any:
    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return _jsonable(x.tolist())
    if isinstance(x, np.integer):
        return int(x)
    if isinstance(x, np.floating | float):
        v = float(x)
        return v if math.isfinite(v) else None
    if isinstance(x, np.bool_):
        return bool(x)
    return x


def _print_json(obj: Any) -> None:
    print(json.dumps(_jsonable(obj), indent=2))


def _overrides(items: Sequence[str] | None) -> dict[str, Any]:
    from aoi_des.config.schema import parse_override

    out: dict[str, Any] = {}
    for it in items or []:
        k, v = parse_override(it)
        out[k] = v
    return out


def _load(args: argparse.Namespace) -> Any:
    from aoi_des.config.schema import load_scenario

    return load_scenario(getattr(args, "scenario", None), _overrides(getattr(args, "set", None)))


def _table(rows: Sequence[tuple[str, Any]], title: str | None = None) -> str:
    w = max((len(k) for k, _ in rows), default=0)
    lines = [title] if title else []
    for k, v in rows:
        lines.append(f"  {k:<{w}}  {v}")
    return "\n".join(lines)


def _fmt(v: Any) -> str:
    if isinstance(v, float):
        return f"{v:.6g}"
    if isinstance(v, list | tuple):
        return "[" + ", ".join(_fmt(x) for x in v) + "]"
    return str(v)


# ---------------------------------------------------------------------------
# scenario
# ---------------------------------------------------------------------------
def scenario_derived(sc: Any) -> dict[str, Any]:
    """Derived values shown by ``scenario show``."""
    from aoi_des import sensing_attempts_needed
    from aoi_des.config.link import best_snr_in_envelope

    best, where = best_snr_in_envelope(sc)
    w_min = int(sensing_attempts_needed(sc, sc.uav.min_height_m))
    return {
        "travel_per_slot_m": sc.step_m,
        "horizon_s": sc.horizon_slots * sc.timing.slot_s,
        "attempts_at_h_min_above_target": w_min,
        "data_per_update_at_h_min_bits": w_min * sc.sensing.data_per_attempt_bits,
        "best_snr_db": best,
        "best_snr_position_m": [round(float(x), 3) + 0.0 for x in where],
    }


def cmd_scenario_show(args: argparse.Namespace) -> int:
    sc = _load(args)
    d = sc.to_dict()
    derived = scenario_derived(sc)
    if args.json:
        _print_json({"scenario": d, "derived": derived})
        return 0
    print(f"scenario {sc.name!r}" + (f": {sc.description}" if sc.description else ""))
    for sec in ("timing", "bs", "uav", "sensing", "radio", "channel", "planner", "link"):
        print(_table([(k, _fmt(v)) for k, v in d[sec].items()], f"[{sec}]"))
    print(_table([(f"{name}", _fmt(list(t.position_m)))
                  for name, t in zip(sc.task_names, sc.tasks, strict=True)],
                 f"[tasks] N = {sc.n_tasks}"))
    print(_table([(k, _fmt(v)) for k, v in derived.items()], "derived"))
    return 0


def cmd_scenario_validate(args: argparse.Namespace) -> int:
    sc = _load(args)
    if args.json:
        _print_json({"valid": True, "name": sc.name, "tasks": sc.n_tasks})
    else:
        print(f"{args.scenario}: valid scenario {sc.name!r} with {sc.n_tasks} tasks")
    return 0


def cmd_scenario_list(args: argparse.Namespace) -> int:
    from aoi_des.config.schema import bundled_dir, bundled_names

    names = bundled_names()
    if args.json:
        _print_json({"bundled": names, "folder": str(bundled_dir())})
    else:
        print("\n".join(names))
    return 0


# ---------------------------------------------------------------------------
# link
# ---------------------------------------------------------------------------
def _parse_point(text: str) -> np.ndarray:
    try:
        vals = [float(v) for v in text.split(",")]
    except ValueError:
        raise ScenarioError("--uav", text, "must be X,Y,Z in metres") from None
    if len(vals) != 3 or not all(math.isfinite(v) for v in vals):
        raise ScenarioError("--uav", text, "must be three finite numbers X,Y,Z in metres")
    return np.array(vals)


def cmd_link(args: argparse.Namespace) -> int:
    from aoi_des.config.link import link_budget

    sc = _load(args)
    p = _parse_point(args.uav)
    sep = float(np.linalg.norm(p - sc.bs_position_m))
    if sep == 0.0:
        raise ScenarioError("--uav", args.uav, "is the BS antenna position: the pathloss is "
                            "not defined at distance 0")
    lb = link_budget(sc, p)
    rec = {
        "uav_m": p.tolist(),
        "distance_m": float(lb.distance_m),
        "elevation_deg": float(lb.elevation_deg),
        "los_probability": float(lb.los_probability),
        "pathloss_db": float(lb.pathloss_db),
        "snr_db": float(lb.snr_db),
        "rate_bps": float(lb.rate_bps),
        "meets_snr_threshold": bool(lb.snr_db >= sc.radio.snr_threshold_db),
        "bits_per_slot": float(lb.rate_bps * sc.timing.slot_s),
        "inside_min_separation": bool(sep < sc.bs.min_separation_m),
    }
    if args.json:
        _print_json({"scenario": sc.name, "channel": sc.channel.model, **rec})
    else:
        print(_table([(k, _fmt(v)) for k, v in rec.items()],
                     f"link budget, scenario {sc.name!r}, channel {sc.channel.model}"))
    return 0


# ---------------------------------------------------------------------------
# plan
# ---------------------------------------------------------------------------
def _policies(name: str) -> list[str]:
    from aoi_des.planning.policies import POLICIES

    if name == "all":
        return list(POLICIES)
    if name not in POLICIES:
        raise AoiDesError(f"--policy {name!r}: unknown policy (choose from "
                          f"{', '.join(POLICIES)}, all)")
    return [name]


def plan_record(p: Any) -> dict[str, Any]:
    """JSON record of a plan: cycles, expected totals and time split."""
    from aoi_des.planning.policies import expected_total_aoi

    split = p.time_split()
    sens = split["flight_slots"] + split["attempt_slots"]
    tx = split["transmission_slots"]
    return {
        "cycles": [c.record() | {"assumed_delivery_slot": a}
                   for c, a in zip(p.cycles, p.assumed_delivery_slots, strict=True)],
        "expected_total_aoi": {"exact": expected_total_aoi(p, "exact"),
                               "approx": expected_total_aoi(p, "approx")},
        "expected_task_aoi": dict(zip(p.scenario.task_names,
                                      np.asarray(expected_total_aoi(p, "exact", per_task=True))
                                      .tolist(),
                                      strict=True)),
        "time_split": split | {"sensing_to_transmission_ratio": sens / tx if tx else None},
        "planning_time_s": p.planning_time_s,
        "dropped_cycles": p.dropped_cycles,
        "reason": p.reason,
        "seed": p.seed,
    }


def cmd_plan(args: argparse.Namespace) -> int:
    from aoi_des.planning.policies import plan

    sc = _load(args)
    out: dict[str, Any] = {}
    for pol in _policies(args.policy):
        p = plan(sc, pol, seed=args.seed, cycle_method=args.cycle_method)
        out[pol] = (p, plan_record(p))
    if args.json:
        _print_json({"scenario": sc.name, "horizon_slots": sc.horizon_slots,
                     "policies": {k: v[1] for k, v in out.items()}})
        return 0
    cols = ["task", "start_slot", "sensing_start_slot", "attempts", "generation_slot",
            "transmission_start_slot", "delivery_slot", "success_probability",
            "flight_slots", "transmission_slots"]
    for pol, (p, rec) in out.items():
        print(f"== policy {pol}: {len(p)} cycles, planned in {p.planning_time_s:.2f} s")
        if p.reason:
            print(f"   note: {p.reason}")
        if len(p):
            df = p.to_frame()[cols]
            print(df.to_string(index=False))
        e = rec["expected_total_aoi"]
        ts = rec["time_split"]
        ratio = ts["sensing_to_transmission_ratio"]
        print(f"   expected total AoI: exact {e['exact']:.6g} slots, approx {e['approx']:.6g} "
              f"slots (approx - exact = {e['approx'] - e['exact']:.4g})")
        ratio_text = f"{ratio:.4g}" if ratio is not None else "n/a"
        print(f"   time split [slots]: flight {ts['flight_slots']}, attempts "
              f"{ts['attempt_slots']}, transmission {ts['transmission_slots']}, idle "
              f"{ts['idle_slots']}; sensing/transmission = {ratio_text}")
    if len(out) > 1:
        ref = out["dp"][1]["expected_total_aoi"]["exact"] if "dp" in out else None
        if ref is not None:
            for pol, (_, rec) in out.items():
                if pol != "dp":
                    v = rec["expected_total_aoi"]["exact"]
                    print(f"dp vs {pol}: {100 * (v - ref) / v:.2f}% lower expected total AoI")
    return 0


# ---------------------------------------------------------------------------
# parser
# ---------------------------------------------------------------------------
def _add_common(p: argparse.ArgumentParser, scenario: bool = True) -> None:
    if scenario:
        p.add_argument("scenario", nargs="?", default=None,
                       help="bundled scenario name or path to a TOML file (default: paper)")
    p.add_argument("--set", action="append", metavar="KEY=VALUE",
                   help="override a scenario key, e.g. --set sensing.p_th=0.999 (repeatable)")
    p.add_argument("--json", action="store_true", help="machine-readable output")


def build_parser() -> argparse.ArgumentParser:
    ap = _Parser(prog="aoi-des", description=(
        "Discrete-event Monte Carlo simulation of the Age of Information in a cellular "
        "Internet of UAVs (Zhang et al., sensing/communication trade-off)."))
    from aoi_des import __version__

    ap.add_argument("--version", action="version", version=f"aoi-des {__version__}")
    sub = ap.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)

    sp = sub.add_parser("scenario", help="show, validate or list scenarios")
    ssub = sp.add_subparsers(dest="action", metavar="ACTION", parser_class=_Parser)
    p = ssub.add_parser("show", help="the resolved scenario with derived values")
    _add_common(p)
    p.set_defaults(func=cmd_scenario_show)
    p = ssub.add_parser("validate", help="check a scenario file")
    p.add_argument("scenario", help="path to a TOML file (or a bundled name)")
    p.add_argument("--set", action="append", metavar="KEY=VALUE", help="override a key")
    p.add_argument("--json", action="store_true", help="machine-readable output")
    p.set_defaults(func=cmd_scenario_validate)
    p = ssub.add_parser("list", help="bundled scenarios")
    p.add_argument("--json", action="store_true", help="machine-readable output")
    p.set_defaults(func=cmd_scenario_list)
    sp.set_defaults(func=lambda a: _missing(sp))

    p = sub.add_parser("link", help="link budget at one UAV position")
    _add_common(p)
    p.add_argument("--uav", required=True, metavar="X,Y,Z", help="UAV position [m]")
    p.set_defaults(func=cmd_link)

    p = sub.add_parser("plan", help="plan the update cycles (DP, greedy, random)")
    _add_common(p)
    p.add_argument("--policy", default="dp", help="dp, greedy, random or all (default dp)")
    p.add_argument("--seed", type=int, default=0, help="seed of the random policy (default 0)")
    p.add_argument("--cycle-method", choices=["paper", "threshold", "brute-force"], default=None,
                   help="one-cycle optimizer (default: the scenario's planner.cycle_method)")
    p.set_defaults(func=cmd_plan)

    _register_extra(sub)
    return ap


def _register_extra(sub: Any) -> None:
    """Commands of the simulator layers (added when their modules exist)."""
    from aoi_des.cli import bench, campaign, simulate

    for m in (simulate, campaign, bench):
        m.register(sub, _add_common)


def _missing(p: argparse.ArgumentParser) -> int:
    p.print_help(sys.stderr)
    return EXIT_USAGE


#: Library parameter names and the command-line flags that set them.
FLAGS = {"n_jobs": "--jobs", "target_rel_halfwidth": "--precision", "store": "--store",
         "store_path": "--store", "fmt": "--format", "out": "--out", "backend": "--backend",
         "scheduler_address": "--scheduler-address", "force": "--force",
         "reference": "--reference", "replications": "--replications",
         "min_replications": "--min-replications", "max_replications": "--max-replications",
         "seed": "--seed", "engine": "--engine", "link": "--link", "policy": "--policy",
         "cycle_method": "--cycle-method", "override": "--set", "chunk_size": "--chunk-size",
         "confidence": "--confidence", "batch": "--batch"}


def cli_message(e: AoiDesError) -> str:
    """The one-line text of a user error, with parameter names replaced by flags."""
    if not isinstance(e, FieldError):
        return str(e)
    reason = re.sub(r"`(\w+)`", lambda m: FLAGS.get(m.group(1), m.group(1)), e.reason)
    flag = FLAGS.get(e.field)
    if flag is None:
        return format_field(e.field, e.value, reason)
    if e.value is NO_VALUE:
        return f"{flag}: {reason}"
    value = e.value if isinstance(e.value, int | float) and not isinstance(e.value, bool) \
        else repr(e.value)
    return f"{flag} {value}: {reason}"


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``aoi-des`` console script."""
    ap = build_parser()
    args = ap.parse_args(argv)
    func: Callable[[argparse.Namespace], int] | None = getattr(args, "func", None)
    if func is None:
        ap.print_help(sys.stderr)
        return EXIT_USAGE
    try:
        return int(func(args) or 0)
    except AoiDesError as e:
        print(f"aoi-des: error: {cli_message(e)}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print("aoi-des: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())

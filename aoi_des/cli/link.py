"""``aoi-des link``: the link budget at one UAV position.

Any position gets its numbers (it is a link computation), but one the
channel model is not valid at (the 3GPP models' heights and distances) or
the UAV never reaches (outside ``[uav.min_height_m, uav.max_height_m]``, or
closer to the antenna than ``bs.min_separation_m``) gets one line
``warning: ...`` on stderr, and the reasons under ``warnings`` in the JSON;
the exit status stays 0.
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Callable
from typing import Any

import numpy as np

from aoi_des import Scenario, link_budget
from aoi_des.cli.arguments import load
from aoi_des.cli.output import SET_FLAGS, print_json, table
from aoi_des.errors import ArgumentError
from aoi_des.model.channel import ChannelRangeError

FLAGS = {**SET_FLAGS, "uav_positions_m": "--uav"}


def parse_point(text: str) -> np.ndarray:
    """``X,Y,Z`` [m] as an array of three finite numbers."""
    try:
        vals = [float(v) for v in text.split(",")]
    except ValueError:
        raise ArgumentError("uav_positions_m", text, "must be X,Y,Z in metres") from None
    if len(vals) != 3 or not all(math.isfinite(v) for v in vals):
        raise ArgumentError("uav_positions_m", text,
                            "must be three finite numbers X,Y,Z in metres")
    return np.array(vals)


def position_warnings(sc: Scenario, p: np.ndarray) -> list[str]:
    """Why the numbers at ``p`` [m] are not ones a plan uses: the channel's range, the envelope."""
    out = []
    try:
        sc.channel_model.validate(p, sc.bs_position_m)
    except ChannelRangeError as e:
        out.append(f"{e}: the figures are extrapolated")
    u = sc.uav
    if not u.min_height_m <= p[2] <= u.max_height_m:
        out.append(f"height {p[2]:g} m is outside the UAV's flight envelope [uav.min_height_m, "
                   f"uav.max_height_m] = [{u.min_height_m:g}, {u.max_height_m:g}] m")
    sep = float(np.linalg.norm(p - sc.bs_position_m))
    if sep < sc.bs.min_separation_m:
        out.append(f"{sep:.3g} m from the antenna, inside bs.min_separation_m = "
                   f"{sc.bs.min_separation_m:g} m, where the UAV never flies")
    return out


def cmd_link(args: argparse.Namespace) -> int:
    sc = load(args)
    p = parse_point(args.uav)
    sep = float(np.linalg.norm(p - sc.bs_position_m))
    if sep == 0.0:
        raise ArgumentError("uav_positions_m", args.uav, "is the BS antenna position: the "
                            "pathloss is not defined at distance 0")
    warnings = position_warnings(sc, p)
    if warnings:
        sys.stderr.write(f"warning: --uav {args.uav}: {'; '.join(warnings)}\n")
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
        print_json({"scenario": sc.name, "channel": sc.channel.model, **rec,
                    "warnings": warnings})
    else:
        print(table(list(rec.items()),
                    f"link budget, scenario {sc.name!r}, channel {sc.channel.model}"))
    return 0


def register(sub: Any, add_common: Callable[..., None]) -> None:
    """Add the ``link`` command to the ``aoi-des`` subparsers."""
    p = sub.add_parser("link", help="link budget at one UAV position")
    add_common(p)
    p.add_argument("--uav", required=True, metavar="X,Y,Z", help="UAV position [m]")
    p.set_defaults(func=cmd_link, flags=FLAGS)

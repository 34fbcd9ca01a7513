"""``aoi-des link``: the link budget at one UAV position."""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable
from typing import Any

import numpy as np

from aoi_des import link_budget
from aoi_des.cli.arguments import load
from aoi_des.cli.output import SET_FLAGS, print_json, table
from aoi_des.errors import ArgumentError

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


def cmd_link(args: argparse.Namespace) -> int:
    sc = load(args)
    p = parse_point(args.uav)
    sep = float(np.linalg.norm(p - sc.bs_position_m))
    if sep == 0.0:
        raise ArgumentError("uav_positions_m", args.uav, "is the BS antenna position: the "
                            "pathloss is not defined at distance 0")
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
        print_json({"scenario": sc.name, "channel": sc.channel.model, **rec})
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

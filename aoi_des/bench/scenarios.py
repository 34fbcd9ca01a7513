"""The scenarios the benchmark suite plans and simulates: the paper's, cut or enlarged."""

from __future__ import annotations

import math
from typing import Any

from aoi_des import Scenario, load_scenario

__all__ = ["large_scenario", "paper_scenario"]


def large_scenario(n_tasks: int = 20, horizon_slots: int = 100_000,
                   radius_m: float = 500.0) -> Scenario:
    """The paper scenario with ``n_tasks`` tasks and horizon ``horizon_slots``.

    Task k sits at radius ``radius_m sqrt((k + 0.5) / n)`` and angle ``k``
    times the golden angle around the BS: fixed, distinct positions spread
    evenly over the disc (like pseudo-random ones, without a seed to keep).
    """
    golden = math.pi * (3.0 - math.sqrt(5.0))
    tasks = []
    for k in range(n_tasks):
        r = radius_m * math.sqrt((k + 0.5) / n_tasks)
        tasks.append({"name": f"T{k:02d}",
                      "position_m": [round(r * math.cos(k * golden), 1),
                                     round(r * math.sin(k * golden), 1)]})
    return load_scenario("paper", {"tasks": tasks, "timing.horizon_slots": horizon_slots,
                                   "name": f"large_{n_tasks}_tasks"})


def paper_scenario(horizon: int | None = None, tasks: int | None = None) -> Scenario:
    """The paper scenario, optionally with another horizon or only its first ``tasks`` tasks.

    Built afresh on every call, so that a timed plan finds nothing a
    previous one left on the scenario object.
    """
    overrides: dict[str, Any] = {}
    if tasks is not None:
        overrides["tasks"] = load_scenario("paper").to_dict()["tasks"][:tasks]
    if horizon:
        overrides["timing.horizon_slots"] = horizon
    return load_scenario("paper", overrides or None)

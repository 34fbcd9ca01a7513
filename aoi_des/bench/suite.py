"""The benchmark runner: :func:`run_benchmarks` and the table of measurements.

What each measurement times is in :mod:`aoi_des.bench` and in the module of
each measurement.
"""

from __future__ import annotations

import tempfile
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from aoi_des import Plan
from aoi_des import plan as make_plan

from .closed_loop import closed_loop_cost
from .end_to_end import end_to_end
from .fleet import ROWS as FLEET_ROWS
from .fleet import fleet_cost
from .importance import importance_sampling
from .machine import load_average, machine_info
from .memory import memory_per_replication
from .parallel import ROWS as PARALLEL_ROWS
from .parallel import parallel_speedup
from .planner import planner, scalar_transmission
from .randomized import randomized_policy
from .scenarios import fleet_scenario, large_scenario, paper_scenario
from .simpy_engine import bare_timeouts, count_events, event_vs_slot, simpy_overhead, slot_reference
from .sizes import FULL, QUICK, Sizes
from .vectorized import vectorized_vs_rng_floor, vectorized_vs_simpy

__all__ = [
    "FULL",
    "LIMITS",
    "MEASUREMENTS",
    "QUICK",
    "Sizes",
    "bare_timeouts",
    "count_events",
    "fleet_scenario",
    "large_scenario",
    "machine_info",
    "run_benchmarks",
    "slot_reference",
]

#: The measurements that do not simulate the paper scenario's dp plan (importance_sampling
#: plans its own, at p_th 0.9999; randomized_policy plans random orders).
_WITHOUT_PLAN = ("importance_sampling", "randomized_policy", "closed_loop", "planner",
                 "scalar_transmission", "fleet_planning", "end_to_end")

_Runner = Callable[[Plan, Sizes, Path], dict[str, Any] | list[dict[str, Any]]]

#: Each measurement, in the order they run: (the dp plan, the sizes, a temporary folder) ->
#: its record, or the records of the rows it measures together (see :data:`_ROWS`).
_RUNNERS: dict[str, _Runner] = {
    "simpy_overhead": lambda plan, s, tmp: simpy_overhead(plan, s),
    "event_vs_slot": lambda plan, s, tmp: event_vs_slot(plan, s),
    "vectorized_vs_simpy": lambda plan, s, tmp: vectorized_vs_simpy(plan, s),
    "vectorized_vs_rng_floor": lambda plan, s, tmp: vectorized_vs_rng_floor(plan, s),
    "importance_sampling": lambda plan, s, tmp: importance_sampling(s),
    "randomized_policy": lambda plan, s, tmp: randomized_policy(s),
    "closed_loop": lambda plan, s, tmp: closed_loop_cost(s),
    "parallel_speedup": parallel_speedup,
    "memory_per_replication": memory_per_replication,
    "planner": lambda plan, s, tmp: planner(s),
    "scalar_transmission": lambda plan, s, tmp: scalar_transmission(s),
    "fleet_planning": lambda plan, s, tmp: fleet_cost(s),
    "end_to_end": lambda plan, s, tmp: end_to_end(s, tmp),
}

#: The runners that time several rows in one interleaved sequence, and their rows.
_ROWS: dict[str, tuple[str, ...]] = {"parallel_speedup": PARALLEL_ROWS,
                                     "fleet_planning": FLEET_ROWS}

MEASUREMENTS = tuple(row for n in _RUNNERS for row in _ROWS.get(n, (n,)))
"""Names of the measurements (the rows of the output), in the order they run."""

#: What limits each measurement, from its last profile on the project's 2-core machine: a
#: missed row's record carries it (``limits``) with the command that profiles the row
#: again (``profile_command``), and the table prints both. A row's module docstring
#: says what it times; ``docs/performance.md`` gives the profiles' figures.
LIMITS: dict[str, str] = {
    "simpy_overhead": "SimPy's own event machinery (step, schedule, the generator resumes): "
                      "one event per cycle's attempts is the model's floor",
    "event_vs_slot": "the engine's events per replication (one per flight, sensing block "
                     "and upload)",
    "vectorized_vs_simpy": "the SimPy side's events (see simpy_overhead)",
    "vectorized_vs_rng_floor": "reading each uniform once and the AoI table look-ups per "
                               "task",
    "importance_sampling": "the tilted streams' extra uniforms and the log weights",
    "randomized_policy": "planning the task orders (one per replications_per_order "
                         "replications)",
    "closed_loop": "rolling-dp's DP re-solves for the histories no earlier replication met "
                   "(about 0.4 ms each, 0.75-0.8x of an open-loop replication in all; a "
                   "replication whose every history was met before costs 1.0-1.1x)",
    "parallel_speedup": "the machine's own scaling of two busy processes "
                        "(parallel_ceiling) and the driver's chunks",
    "parallel_ceiling": "the virtual machine's second core under load",
    "memory_per_replication": "the result table's columns and one chunk's working memory",
    "planner": "Python around the compiled kernels per cycle (building each cycle and its "
               "records) and, for N = 20, the DP fill's memory traffic",
    "scalar_transmission": "the compiled flight's per-slot link functions",
    "fleet_planning": "the members' single-UAV plans (the paper's planner per UAV)",
    "fleet_vectorized": "drawing the members' sensing uniforms",
    "fleet_simpy_overhead": "SimPy's event machinery and the uplink's grant events",
    "end_to_end": "planning the randomized policies' task orders that the sequential "
                  "stopping rule asks for, on the workers",
}


def _with_limits(rec: dict[str, Any]) -> dict[str, Any]:
    """``rec`` with ``limits`` and ``profile_command`` when its target is missed."""
    if not rec["met"]:
        rec["limits"] = LIMITS[rec["name"]]
        rec["profile_command"] = f"aoi-des bench --only {rec['name']} --profile 30"
    return rec


def _check_names(only: Sequence[str] | None) -> list[str]:
    """The runners to run for ``only`` (a row measured with others brings them along)."""
    names = list(MEASUREMENTS if only is None else only)
    for n in names:
        if n not in MEASUREMENTS:
            raise ValueError(f"unknown measurement {n!r} (choose from {', '.join(MEASUREMENTS)})")
    return [r for r in _RUNNERS if any(row in names for row in _ROWS.get(r, (r,)))]


def run_benchmarks(quick: bool = False, progress: Callable[[str], None] | None = None,
                   only: Sequence[str] | None = None) -> dict[str, Any]:
    """Run the benchmark suite on this machine.

    Parameters
    ----------
    quick : bool
        Small sizes (under a minute): checks that the suite runs; its
        ratios are not the figures to quote.
    progress : callable, optional
        Called with a short line before each measurement (the CLI prints
        it on stderr).
    only : sequence of str, optional
        Run only these measurements (names of :data:`MEASUREMENTS`);
        ``parallel_speedup`` and ``parallel_ceiling`` are measured together,
        so either gives both, and so are the three ``fleet_*`` rows.

    Returns
    -------
    dict
        ``{"measurements": [record, ...], "machine": {...}, "quick": bool,
        "sizes": {...}, "wall_time_s": float}``; each record has ``name``,
        ``ratio`` (median of the per-repeat ratios), ``ratio_min``,
        ``ratio_max``, ``target``, ``direction`` (``">="`` or ``"<="``: how
        the ratio must compare with the target), ``unit``, ``met``, ``a``
        and ``b`` (each with ``label``, ``unit``, ``median``, ``min``,
        ``max``) and measurement-specific fields; a missed row also has
        ``limits`` (what limits it, :data:`LIMITS`) and ``profile_command``.
    """
    names = _check_names(only)
    s = QUICK if quick else FULL
    say = progress or (lambda _: None)
    t_start = time.perf_counter()
    machine = machine_info()
    out: list[dict[str, Any]] = []
    plan: Plan | None = None
    if any(n not in _WITHOUT_PLAN for n in names):
        say("planning the paper scenario (dp)")
        plan = make_plan(paper_scenario(), "dp")
    with tempfile.TemporaryDirectory(prefix="aoi-des-bench-") as tmpdir:
        for n in names:
            say(f"{n} ...")
            t = time.perf_counter()
            got = _RUNNERS[n](plan, s, Path(tmpdir))  # type: ignore[arg-type]
            wall = time.perf_counter() - t
            for rec in [got] if isinstance(got, dict) else got:
                rec["wall_time_s"] = wall
                out.append(_with_limits(rec))
                say(f"{rec['name']}: ratio {rec['ratio']:.3g} (target {rec['direction']} "
                    f"{rec['target']:.3g}) {'met' if rec['met'] else 'MISSED'} [{wall:.1f} s]")
    machine["load_average_end"] = load_average()
    return {"measurements": out, "machine": machine, "quick": bool(quick),
            "sizes": dict(s.__dict__), "wall_time_s": time.perf_counter() - t_start}

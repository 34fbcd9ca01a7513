"""Closed-loop policies: their cost per replication against open-loop SimPy.

``closed_loop``
    Per closed-loop policy (:data:`~aoi_des.planning.closed_loop.CLOSED_LOOP`),
    the SimPy engine's time per replication (its work's ``run``, replications
    ``0..R-1``, mean link) over the SimPy engine executing the open-loop dp
    plan (``des_chunk``) on the same replications, paper scenario at ``p_th
    =`` :data:`P_TH` (a failed update in about one cycle in six: feedback is
    used). The cycle designs are built once, untimed (their build time is
    in the record). Each sample runs the next ``R`` replication indices
    (the same for every side), so that the process caches -- rolling-dp's
    memoized DP solutions, the policies' shifted cycles and decisions, the
    end-of-horizon designs, the decisions by history -- serve what they would serve in a long run
    (the histories that replications share) and no more; they are emptied
    before the measurement and after it.
    The record's ratio is the slowest policy's; ``policies`` holds every
    policy's time and ratio. Target: the slowest at most :data:`TARGET`
    times open-loop SimPy (a closed-loop study costs about what an
    open-loop one does; the first target, 100x, was thousands of
    replications of every policy in minutes). The quick run uses the short horizon of
    ``Sizes.paper_horizon``.
"""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable
from typing import Any

from aoi_des import caches, load_scenario
from aoi_des import plan as make_plan
from aoi_des.engines.chunk import des_chunk
from aoi_des.engines.work import Work
from aoi_des.experiments.run.works import plan_works
from aoi_des.experiments.study.options import run_options
from aoi_des.planning import closed_loop, designs  # noqa: F401  (registers their caches)

from .sizes import SEED, Sizes
from .timing import interleave, ratios, record, side, stats

__all__ = ["P_TH", "TARGET", "clear_process_caches", "closed_loop_cost"]

#: Sensing threshold of the measurement.
P_TH = 0.9
#: Most the slowest closed-loop policy may cost per replication, in open-loop SimPy replications.
TARGET = 2.0


#: The closed-loop process caches (:mod:`aoi_des.caches`): rolling-dp's memo, the policies'
#: shifted cycles and decisions, exact designs, the decisions by history.
CLOSED_LOOP_CACHES = ("planning.closed_loop.rolling_dp", "planning.closed_loop.cycles",
                      "planning.closed_loop.decisions", "planning.designs.exact",
                      "engines.epochs.histories")


def clear_process_caches() -> None:
    """Empty the closed-loop process caches (a fresh worker's state)."""
    caches.clear(CLOSED_LOOP_CACHES)


def _timer(work: Work | None, plan: Any, n: int) -> Callable[[], float]:
    """Seconds per replication of the next ``n`` replication indices (a run's steady state)."""
    start = [0]

    def run() -> float:
        a = start[0]
        start[0] += n
        t = time.perf_counter()
        if work is None:
            des_chunk(plan, SEED, a, a + n, "mean", False)
        else:
            work.run(SEED, a, a + n)
        return (time.perf_counter() - t) / n
    return run


def closed_loop_cost(s: Sizes) -> dict[str, Any]:
    """The ``closed_loop`` record (the module docstring)."""
    over: dict[str, Any] = {"sensing.p_th": P_TH}
    if s.paper_horizon is not None:  # the quick run's short horizon
        over["timing.horizon_slots"] = s.paper_horizon
    sc = load_scenario("paper", over)
    dp = make_plan(sc, "dp")
    t0 = time.perf_counter()
    works = plan_works(sc, list(closed_loop.CLOSED_LOOP), run_options())
    build_s = time.perf_counter() - t0
    n = s.closed_loop_replications
    names = list(works)
    clear_process_caches()
    samples = interleave([_timer(None, dp, n), *(_timer(works[k], dp, n) for k in names)],
                         s.repeats)
    base, per = samples[0], dict(zip(names, samples[1:], strict=True))
    ratio = {k: statistics.median(ratios(v, base)) for k, v in per.items()}
    policies = {k: {"ms_per_replication": stats(v, 1e3), "ratio": ratio[k]}
                for k, v in per.items()}
    slowest = max(names, key=lambda k: ratio[k])
    clear_process_caches()
    return record(
        "closed_loop", f"time per replication: slowest closed-loop policy ({slowest}) / the "
                       f"open-loop dp plan, both SimPy, paper scenario at p_th {P_TH:g}",
        side(f"{slowest} (closed-loop work)", "ms/replication", per[slowest], 1e3,
             replications=n),
        side("dp plan (des_chunk)", "ms/replication", base, 1e3, replications=n),
        ratios(per[slowest], base), TARGET, "<=", "x",
        p_th=P_TH, policies=policies, design_build_s=build_s,
        notes="each sample runs the next replication indices with the process caches of "
              "the samples before it (a long run's steady state); the designs are built "
              "once, untimed")

"""Peak resident memory per replication of a Monte Carlo run.

``memory_per_replication``
    Peak resident memory (``VmHWM``) of fresh subprocesses running
    :func:`aoi_des.simulate` with 10^4 and 10^6 replications (vectorized)
    and 10^4 and 10^5 (SimPy: both past its bounded cache of sensing
    blocks), ``n_jobs=1``; the ratio is the larger of the two engines'
    marginal bytes per replication,
    ``(peak_large - peak_small) / (R_large - R_small)``, which removes the
    fixed baseline (interpreter, imports, plan), over the bytes per
    replication of the result table itself (the record kept: int64 index,
    total and per-task totals; int32 peaks and counters; a categorical
    policy). Target: at most :data:`RECORD_RATIO_TARGET` (1.2) times the
    record, for each engine.
    The summary side (``keep="summary"``, vectorized, at a tenth of the
    large count and at the large count) must be constant: its peak may grow
    by at most one chunk's uniforms (``MAX_CHUNK_DRAWS`` float64: chunks
    grow with the run until that cap), whatever the replication count.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from aoi_des import Plan
from aoi_des.engines.work import MAX_CHUNK_DRAWS

from .processes import memory_child, plan_file
from .sizes import Sizes
from .timing import record

__all__ = ["RECORD_RATIO_TARGET", "memory_per_replication"]


def _engine_side(plan_path: Path, engine: str, sizes: tuple[int, int]) -> dict[str, Any]:
    """One engine's marginal bytes per replication, from one child per size."""
    small, large = sizes
    lo = memory_child(plan_path, small, engine)
    hi = memory_child(plan_path, large, engine)
    per = (hi["hwm"] - lo["hwm"]) / (large - small)
    kept = hi["result_table_bytes"] / large
    return {
        "label": f"{engine}: peak RSS at {small} vs {large} replications",
        "unit": "bytes/replication", "bytes_per_replication": per,
        "peak_rss_small_bytes": lo["hwm"], "peak_rss_large_bytes": hi["hwm"],
        "baseline_rss_bytes": lo["hwm_before"],
        "result_table_bytes_per_replication": kept, "ratio_to_record": per / kept,
        "replications": [small, large]}


#: Most the peak may grow per replication, in bytes of the result table's own record [x].
RECORD_RATIO_TARGET = 1.2


#: Most the summary side's peak may grow between its two counts [bytes]: one chunk's uniforms.
SUMMARY_GROWTH_BYTES = 8 * MAX_CHUNK_DRAWS


def _summary_side(plan_path: Path, large: int) -> dict[str, Any]:
    """Summary mode (vectorized): peak RSS at ``large // 10`` and ``large`` replications."""
    small = max(1, large // 10)
    lo = memory_child(plan_path, small, "vectorized", "summary")
    hi = memory_child(plan_path, large, "vectorized", "summary")
    growth = hi["hwm"] - lo["hwm"]
    return {
        "label": f"summary (vectorized): peak RSS at {small} vs {large} replications",
        "unit": "bytes", "peak_rss_small_bytes": lo["hwm"], "peak_rss_large_bytes": hi["hwm"],
        "baseline_rss_bytes": lo["hwm_before"], "growth_bytes": growth,
        "bytes_per_replication": growth / (large - small), "replications": [small, large],
        "growth_limit_bytes": SUMMARY_GROWTH_BYTES, "met": growth <= SUMMARY_GROWTH_BYTES}


def memory_per_replication(plan: Plan, s: Sizes, tmp: Path) -> dict[str, Any]:
    """The ``memory_per_replication`` record (one child process per engine and size)."""
    plan_path = plan_file(plan, tmp)
    vec = _engine_side(plan_path, "vectorized", s.memory_vectorized)
    sim = _engine_side(plan_path, "des", s.memory_des)
    summ = _summary_side(plan_path, s.memory_vectorized[1])
    worst = max(vec["ratio_to_record"], sim["ratio_to_record"])
    return record(
        "memory_per_replication", "peak resident memory per replication beyond the fixed "
                                  "baseline, over the result table's own bytes per "
                                  "replication (larger of the two engines); constant in "
                                  "summary mode",
        vec, sim, [worst], RECORD_RATIO_TARGET, "<=", "x record", extra_ok=bool(summ["met"]),
        summary=summ,
        notes=("fresh subprocess per run (simulate, one policy, n_jobs=1, no trace), VmHWM; "
               "the result table itself is measured as result_table_bytes_per_replication "
               "(int64 index, total and per-task totals; int32 peaks and counters; a "
               "categorical policy), the ratio is each engine's bytes_per_replication over "
               "it; the table takes the sink's preallocated columns without a copy, so the "
               "rest of the peak is one chunk's working memory and the estimate's one float "
               "copy of the totals; one run per size (memory is not timing noise); "
               "summary: simulate(keep='summary'), met when its peak grows by at most one "
               "chunk's uniforms between its two counts"))

"""The child processes of the benchmark suite, run as ``python -m aoi_des.bench.children``.

::

    python -m aoi_des.bench.children engine PLAN_FILE REPLICATIONS [--start START]
    python -m aoi_des.bench.children memory PLAN_FILE REPLICATIONS ENGINE [--keep summary]

``engine``
    Loads the pickled plan, warms up with 20 SimPy replications, prints
    ``ready``, waits for ``go`` on stdin, runs replications ``START`` (default
    0) to ``START + REPLICATIONS - 1`` of
    :func:`aoi_des.engines.chunk.simulate_chunk` (``engine="des"``) and
    prints their duration [s] (the machine's ceiling of ``parallel_speedup``).
``memory``
    Runs :func:`aoi_des.simulate` on the pickled plan (``n_jobs=1``) and
    prints one JSON line: the peak resident memory (``VmHWM``) before and
    after [bytes], the size of the result table [bytes] and the replication
    count (``memory_per_replication``).

The parent side of each protocol is :mod:`aoi_des.bench.processes`; the
busy loop of ``parallel_speedup`` is :mod:`aoi_des.bench.busy`. These
children import the package's engines, so their interpreter starts in
about a second; the engine runs therefore start on a signal sent once every
child is ready.
"""

from __future__ import annotations

import argparse
import json
import pickle
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from aoi_des import Plan, simulate
from aoi_des.engines.chunk import simulate_chunk

from .sizes import SEED

try:
    import resource
except ImportError:  # pragma: no cover - not on Unix
    resource = None  # type: ignore[assignment]

__all__ = ["main", "peak_rss_bytes"]


def _ready() -> str:
    """Say ``ready`` on stdout; the parent's answer (one line of stdin)."""
    print("ready", flush=True)
    return sys.stdin.readline().strip()


def _load_plan(path: Path) -> Plan:
    with open(path, "rb") as f:
        plan: Plan = pickle.load(f)
    return plan


def engine(plan_file: Path, replications: int, start: int = 0) -> float:
    """Replications ``start..start+replications-1`` (SimPy) after ``go``: their duration [s]."""
    plan = _load_plan(plan_file)
    simulate_chunk(plan, SEED, 0, 20, engine="des")
    _ready()
    t = time.perf_counter()
    simulate_chunk(plan, SEED, start, start + replications, engine="des")
    return time.perf_counter() - t


def peak_rss_bytes() -> int:
    """This process's peak resident memory so far (``VmHWM``, else ``ru_maxrss``) [bytes]."""
    try:
        with open("/proc/self/status") as f:
            for line in f:
                if line.startswith("VmHWM:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    if resource is None:  # pragma: no cover - neither Linux nor Unix
        return 0
    return int(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss) * 1024


def memory(plan_file: Path, replications: int, engine_name: str, keep: str = "rows"
           ) -> dict[str, Any]:
    """Peak memory around one ``simulate`` run of the pickled plan (``keep``: rows or summary)."""
    plan = _load_plan(plan_file)
    before = peak_rss_bytes()
    res = simulate(plan.scenario, "dp", replications=replications, seed=SEED, n_jobs=1,
                   engine=engine_name, plans={"dp": plan}, keep=keep)
    kept = int(res.replications.memory_usage(deep=True).sum())
    return {"hwm_before": before, "hwm": peak_rss_bytes(), "result_table_bytes": kept,
            "replications": replications}


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="python -m aoi_des.bench.children",
                                 description="child processes of the benchmark suite")
    sub = ap.add_subparsers(dest="command", required=True)
    p = sub.add_parser("engine", help="SimPy replications of a pickled plan, after 'go'")
    p.add_argument("plan_file", type=Path)
    p.add_argument("replications", type=int)
    p.add_argument("--start", type=int, default=0, help="first replication index (default 0)")
    p = sub.add_parser("memory", help="peak memory of one simulate run (JSON)")
    p.add_argument("plan_file", type=Path)
    p.add_argument("replications", type=int)
    p.add_argument("engine", choices=["vectorized", "des"])
    p.add_argument("--keep", choices=["rows", "summary"], default="rows")
    return ap


def main(argv: Sequence[str] | None = None) -> int:
    """Run one child; its result goes to stdout (seconds, or a JSON line)."""
    args = _parser().parse_args(argv)
    if args.command == "engine":
        print(engine(args.plan_file, args.replications, args.start), flush=True)
    else:
        print(json.dumps(memory(args.plan_file, args.replications, args.engine, args.keep)),
              flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())

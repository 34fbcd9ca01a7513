"""The parent side of the suite's child processes (:mod:`aoi_des.bench.children`).

The children run in fresh interpreters (``python -m
aoi_des.bench.children``): the machine-scaling baselines of
``parallel_speedup`` need processes the suite does not share its
interpreter with, and the memory measurement needs a fresh peak-RSS mark.
"""

from __future__ import annotations

import itertools
import json
import pickle
import subprocess
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from aoi_des import Plan

__all__ = ["START_DELAY_S", "busy_loops", "child_command", "memory_child", "plan_file",
           "split_engine_processes"]

#: The child modules (not imported here: running one with ``-m`` must find it unimported).
CHILDREN = "aoi_des.bench.children"
BUSY = "aoi_des.bench.busy"

#: Busy loops start this long after the last child said it was ready [s].
START_DELAY_S = 0.05


def child_command(*args: str, module: str = CHILDREN) -> list[str]:
    """The command line of one child: ``python -m aoi_des.bench.children ARGS...``."""
    return [sys.executable, "-m", module, *args]


def plan_file(plan: Plan, tmp: Path) -> Path:
    """The plan pickled once (in ``tmp``) for the children."""
    path = tmp / "plan.pkl"
    if not path.exists():
        with open(path, "wb") as f:
            pickle.dump(plan, f)
    return path


def _started_together(children: Sequence[tuple[str, ...]], signal: Callable[[], str], what: str,
                      module: str = CHILDREN) -> tuple[list[float], float]:
    """Start one child per argument tuple, release them at once.

    Each child says ``ready`` when it is up; once all are, each gets the line
    ``signal()`` on stdin and later prints the seconds its work took.

    Returns
    -------
    times : list of float
        Each child's own figure [s].
    span_s : float
        Wall time [s] from just before the first release to the last
        child's result line (read as it is printed: the interpreters'
        shutdown is not counted).
    """
    procs = [subprocess.Popen(child_command(*args, module=module), stdin=subprocess.PIPE,
                              stdout=subprocess.PIPE, text=True) for args in children]
    try:
        for p in procs:
            assert p.stdout is not None
            if p.stdout.readline().strip() != "ready":
                raise RuntimeError(f"{what} failed to start")
        line = signal()
        t0 = time.perf_counter()
        for p in procs:
            assert p.stdin is not None
            p.stdin.write(line + "\n")
            p.stdin.flush()
        results = []
        for p in procs:
            assert p.stdout is not None
            results.append(p.stdout.readline())
        span = time.perf_counter() - t0
        times = []
        for p, result in zip(procs, results, strict=True):
            p.communicate()
            if p.returncode != 0 or not result.strip():
                raise RuntimeError(f"{what} exited with status {p.returncode}")
            times.append(float(result))
    finally:
        for p in procs:
            if p.poll() is None:
                p.kill()
                p.wait()
    return times, span


def busy_loops(processes: int, iterations: int) -> float:
    """Wall time [s] of ``processes`` pure-Python loops started together: the slowest one.

    The loops start at one wall time, :data:`START_DELAY_S` after every
    child is up.
    """
    times, _ = _started_together([(str(iterations),)] * processes,
                                 lambda: repr(time.time() + START_DELAY_S), "busy loop", BUSY)
    return max(times)


def split_engine_processes(processes: int, plan_path: Path, replications: int) -> float:
    """Wall time [s] of ``replications`` SimPy replications split over independent processes.

    Process ``k`` of ``processes`` runs the ``k``-th contiguous share of
    replications ``0..replications-1`` (``simulate_chunk``, ``engine="des"``,
    the chunks the driver's workers run): no joblib, no chunking, no
    dispatch. Each process imports the package and warms up, says it is
    ready, and starts when told; the figure is the parent's wall time from
    the release to the last process's result: the work done by the
    processes together, as the driver's run is timed.
    """
    cuts = [replications * k // processes for k in range(processes + 1)]
    children = [("engine", str(plan_path), str(b - a), "--start", str(a))
                for a, b in itertools.pairwise(cuts)]
    _, span = _started_together(children, lambda: "go", "engine process")
    return span


def memory_child(plan_path: Path, replications: int, engine: str, keep: str = "rows"
                 ) -> dict[str, Any]:
    """The JSON record of one ``memory`` child (peak RSS before and after ``simulate``)."""
    out = subprocess.run(child_command("memory", str(plan_path), str(replications), engine,
                                       "--keep", keep),
                         capture_output=True, text=True, check=False)
    if out.returncode != 0:
        raise RuntimeError(f"memory subprocess ({engine}, {replications}) failed: "
                           f"{out.stderr.strip().splitlines()[-1:]}")
    rec: dict[str, Any] = json.loads(out.stdout.strip().splitlines()[-1])
    return rec

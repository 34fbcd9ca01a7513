"""The parent side of the suite's child processes (:mod:`aoi_des.bench.children`).

The children run in fresh interpreters (``python -m
aoi_des.bench.children``): the machine-scaling baselines of
``parallel_speedup`` need processes the suite does not share its
interpreter with, and the memory measurement needs a fresh peak-RSS mark.
"""

from __future__ import annotations

import json
import pickle
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from aoi_des import Plan

__all__ = ["START_DELAY_S", "busy_loops", "child_command", "engine_processes", "memory_child",
           "plan_file"]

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


def _started_together(processes: int, args: tuple[str, ...], signal: Callable[[], str],
                      what: str, module: str = CHILDREN) -> float:
    """Start ``processes`` identical children, release them at once; the slowest one's seconds.

    Each child says ``ready`` when it is up; once all are, each gets the line
    ``signal()`` on stdin and later prints the seconds its work took.
    """
    procs = [subprocess.Popen(child_command(*args, module=module), stdin=subprocess.PIPE,
                              stdout=subprocess.PIPE, text=True) for _ in range(processes)]
    try:
        for p in procs:
            assert p.stdout is not None
            if p.stdout.readline().strip() != "ready":
                raise RuntimeError(f"{what} failed to start")
        line = signal()
        for p in procs:
            assert p.stdin is not None
            p.stdin.write(line + "\n")
            p.stdin.flush()
        times = []
        for p in procs:
            out, _ = p.communicate()
            if p.returncode != 0:
                raise RuntimeError(f"{what} exited with status {p.returncode}")
            times.append(float(out))
    finally:
        for p in procs:
            if p.poll() is None:
                p.kill()
                p.wait()
    return max(times)


def busy_loops(processes: int, iterations: int) -> float:
    """Wall time [s] of ``processes`` pure-Python loops started together: the slowest one.

    The loops start at one wall time, :data:`START_DELAY_S` after every
    child is up.
    """
    return _started_together(processes, (str(iterations),),
                             lambda: repr(time.time() + START_DELAY_S), "busy loop", BUSY)


def engine_processes(processes: int, plan_path: Path, replications: int) -> float:
    """Wall time [s] of ``processes`` independent SimPy runs started together: the slowest.

    Each process imports the package and warms up, says it is ready, and
    starts ``simulate_chunk`` when told: no loky, no chunking, no dispatch.
    """
    return _started_together(processes, ("engine", str(plan_path), str(replications)),
                             lambda: "go", "engine-scaling process")


def memory_child(plan_path: Path, replications: int, engine: str) -> dict[str, Any]:
    """The JSON record of one ``memory`` child (peak RSS before and after ``simulate``)."""
    out = subprocess.run(child_command("memory", str(plan_path), str(replications), engine),
                         capture_output=True, text=True, check=False)
    if out.returncode != 0:
        raise RuntimeError(f"memory subprocess ({engine}, {replications}) failed: "
                           f"{out.stderr.strip().splitlines()[-1:]}")
    rec: dict[str, Any] = json.loads(out.stdout.strip().splitlines()[-1])
    return rec

"""The busy-loop child of ``parallel_speedup``: ``python -m aoi_des.bench.busy ITERATIONS``.

A pure-Python loop of ``ITERATIONS`` iterations, the machine's raw scaling
of two CPU-bound processes. It prints ``ready``, reads a wall time
(``time.time()``) from stdin, starts at that instant and prints the loop's
duration [s]. It imports only the standard library (and the package's
light ``__init__`` modules, which ``python -m`` loads first), so the
interpreter is up in a few tens of milliseconds and the loop's working set
is two integers.
"""

from __future__ import annotations

import sys
import time

__all__ = ["busy", "main"]


def busy(iterations: int) -> float:
    """The busy loop: wait for the start time on stdin; the loop's duration [s]."""
    print("ready", flush=True)
    start_at = float(sys.stdin.readline())
    time.sleep(max(0.0, start_at - time.time()))
    t = time.perf_counter()
    x = 0
    for i in range(iterations):
        x += i * i
    return time.perf_counter() - t


def main(argv: list[str] | None = None) -> int:
    """Run the loop of ``argv[0]`` iterations; print its duration [s]."""
    args = sys.argv[1:] if argv is None else argv
    if len(args) != 1 or not args[0].isdigit():
        print("usage: python -m aoi_des.bench.busy ITERATIONS", file=sys.stderr)
        return 2
    print(busy(int(args[0])), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Interleaved timing, the load meter and the record of one measurement.

Each measurement times two things (or more) in turn, ``a, b, a, b, ...``
(:func:`interleave`), so that slow drifts of the machine's speed hit both
sides of a pair alike and cancel in their ratio. What does not cancel is
another program taking a core during one side of a pair, so every sample
also records the load other processes put on the machine meanwhile
(:class:`CpuMeter`, from psutil when installed); :func:`record` then gives
``disturbed_repeats`` and ``ratio_quiet``, the median ratio over the
undisturbed repeats.
"""

from __future__ import annotations

import contextlib
import gc
import statistics
import time
from collections.abc import Callable, Sequence
from typing import Any

try:
    import psutil
except ImportError:  # pragma: no cover - psutil is a test dependency, optional here
    psutil = None

__all__ = ["DISTURBED_CORES", "CpuMeter", "Samples", "interleave", "ratios", "record", "side",
           "stats"]

#: A sample is *disturbed* when other processes took more than this many cores.
DISTURBED_CORES = 0.25


def stats(xs: Sequence[float], scale: float = 1.0) -> dict[str, Any]:
    """Median, minimum, maximum and the samples of ``xs``, each times ``scale``."""
    v = [float(x) * scale for x in xs]
    return {"median": statistics.median(v), "min": min(v), "max": max(v), "samples": v}


def ratios(num: Sequence[float], den: Sequence[float], factor: float = 1.0) -> list[float]:
    """Per-repeat ratios ``factor * num[i] / den[i]``."""
    return [factor * x / y for x, y in zip(num, den, strict=True)]


class CpuMeter:
    """CPU used by *other* processes (not this one, not its descendants) during a sample.

    ``other = system busy CPU-seconds - this process tree's CPU-seconds``,
    divided by the wall time: the number of cores other programs took,
    hypervisor steal included. Needs psutil (a test dependency, optional
    here): without it, :meth:`measure` returns None. The resolution is the
    kernel's tick (10 ms), so samples shorter than :attr:`MIN_WALL_S` get
    None too.
    """

    MIN_WALL_S = 0.1

    _NOT_BUSY = ("idle", "iowait", "guest", "guest_nice")  # guest is inside user on Linux

    def __init__(self) -> None:
        self._me = psutil.Process() if psutil is not None else None

    def _snapshot(self) -> tuple[float, float, dict[int, float], float]:
        assert psutil is not None and self._me is not None
        t = psutil.cpu_times()
        busy = sum(getattr(t, f) for f in t._fields if f not in self._NOT_BUSY)
        m = self._me.cpu_times()
        own = m.user + m.system + m.children_user + m.children_system
        kids: dict[int, float] = {}
        for c in self._me.children(recursive=True):
            with contextlib.suppress(psutil.Error):
                ct = c.cpu_times()
                kids[c.pid] = ct.user + ct.system
        return busy, own, kids, time.perf_counter()

    def measure(self, f: Callable[[], float]) -> tuple[float, float | None]:
        """Run ``f``; return its figure and the other processes' load [cores]."""
        if self._me is None:
            return f(), None
        b0, o0, k0, w0 = self._snapshot()
        value = f()
        b1, o1, k1, w1 = self._snapshot()
        if w1 - w0 < self.MIN_WALL_S:
            return value, None
        own = (o1 - o0) + sum(v - k0.get(pid, 0.0) for pid, v in k1.items())
        return value, max(0.0, (b1 - b0) - own) / (w1 - w0)


class Samples(list[float]):
    """Figures of one timed function, with the other processes' load of each sample."""

    other_load: list[float | None]


def interleave(funcs: Sequence[Callable[[], float]], repeats: int, warmup: bool = True
               ) -> list[Samples]:
    """Run ``funcs`` in turn ``repeats`` times (after one untimed warm-up round).

    Each function does its own timing (so that setup, e.g. building random
    streams, stays outside) and returns its figure; the load that other
    processes put on the machine during each call is kept too
    (:class:`CpuMeter`).
    """
    if warmup:
        for f in funcs:
            f()
    meter = CpuMeter()
    out = [Samples() for _ in funcs]
    for s in out:
        s.other_load = []
    for _ in range(repeats):
        for k, f in enumerate(funcs):
            gc.collect()
            value, load = meter.measure(f)
            out[k].append(value)
            out[k].other_load.append(load)
    return out


def _loads(*sides: dict[str, Any]) -> list[list[float]]:
    return [s["other_load_cores"] for s in sides if s.get("other_load_cores")]


def record(name: str, description: str, a: dict[str, Any], b: dict[str, Any],
           ratio_samples: Sequence[float], target: float, direction: str, unit: str,
           extra_ok: bool = True, **fields: Any) -> dict[str, Any]:
    """A measurement record; ``direction`` is ``">="`` or ``"<="`` (the ratio vs the target).

    With per-sample loads on both sides, ``ratio_quiet`` is the median ratio
    over the repeats whose samples all saw at most :data:`DISTURBED_CORES`
    of other load (None when none did).
    """
    r = [float(x) for x in ratio_samples]
    ratio = statistics.median(r)
    met = (ratio >= target if direction == ">=" else ratio <= target) and extra_ok
    rec = {"name": name, "description": description, "ratio": ratio, "ratio_min": min(r),
           "ratio_max": max(r), "target": float(target), "direction": direction,
           "unit": unit, "met": bool(met), "repeats": len(r), "a": a, "b": b}
    loads = _loads(a, b)
    if loads and all(len(x) == len(r) for x in loads):
        worst = [max(x[i] for x in loads) for i in range(len(r))]
        quiet = [v for v, w in zip(r, worst, strict=True) if w <= DISTURBED_CORES]
        rec["other_load_max_cores"] = max(worst)
        rec["disturbed_repeats"] = sum(w > DISTURBED_CORES for w in worst)
        rec["ratio_quiet"] = statistics.median(quiet) if quiet else None
    rec.update(fields)
    return rec


def side(label: str, unit: str, xs: Sequence[float], scale: float = 1.0,
         load: Sequence[float | None] | None = None, **fields: Any) -> dict[str, Any]:
    """One side of a record: its label, unit, :func:`stats` and the other load per sample."""
    out = {"label": label, "unit": unit, **stats(xs, scale)}
    load = load if load is not None else getattr(xs, "other_load", None)
    if load and all(x is not None for x in load):
        out["other_load_cores"] = [float(x) for x in load if x is not None]
    out.update(fields)
    return out

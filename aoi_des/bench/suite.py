"""Benchmark suite: every figure is a ratio of two things timed side by side.

A benchmark number in seconds says more about the machine and its load
than about the code. Each measurement here therefore times two things on the
same machine in the same run, interleaved ``a, b, a, b, ...`` (at least five
repeats of each), and reports their ratio: the median of the per-repeat
ratios, with the smallest and largest, next to the medians, minima and
maxima of ``a`` and ``b``. Slow drifts of the machine's speed hit both sides
of a pair alike and cancel in the ratio. What does not cancel is another
program taking a core during one side of a pair (the two-worker run above
all), so every timed sample also records the load other processes put on the
machine meanwhile (``other_load_cores``, from psutil when installed); a
record then gives ``disturbed_repeats`` and ``ratio_quiet``, the median
ratio over the undisturbed repeats.

The eight measurements (names as in the output):

``simpy_overhead``
    Cost per processed event of the SimPy engine
    (:func:`aoi_des.des.simulate_replication` on the paper scenario's dp
    plan) over the cost per event of :func:`bare_timeouts`, a bare SimPy
    process yielding plain timeouts, run for the same number of events.
    The engine's events are counted by :func:`count_events`, which wraps
    ``simpy.Environment.step`` during one extra, untimed replication (the
    ``mean`` link's timeline is the plan's, so every replication processes
    the same number). Target: at most 3.
``event_vs_slot``
    The engine against :func:`slot_reference`, the model a researcher would
    typically write first: one SimPy process that ticks every slot, adds one
    to every age and checks the UAV's phase for completions. Same plan, same
    random numbers; the per-task totals, peaks and counters must be
    identical (checked on several replications). Target: at least 100 times
    faster, with identical results.
``vectorized_vs_simpy``
    Replications per second of the vectorized engine over the SimPy engine
    (both through :func:`aoi_des.montecarlo.simulate_chunk`, random streams
    included). Target: at least 200.
``vectorized_vs_rng_floor``
    Time per replication of the vectorized engine over the floor: one
    PCG64 Generator drawing the same ``R x n_draws`` uniforms in one call.
    That floor ignores the per-replication streams the engine must honour
    (results independent of chunking), so the per-replication-Generator
    floor (``R`` Generators, each drawing ``n_draws``) is reported too, with
    the engine's split between computing the uniforms and the AoI. Target:
    at most 3 times the single-Generator floor.
``parallel_speedup``
    Wall time of a SimPy Monte Carlo run (:func:`aoi_des.montecarlo.simulate`,
    ``engine="des"``) on one worker over two loky workers, sized to about
    20 s of work on one worker. Reported with the machine's raw scaling:
    two pure-Python busy loops in two processes against one, started
    together, timed in the same interleaved sequence (busy 1, busy 2,
    run 1, run 2, ...). Target: at least 1.8.
``memory_per_replication``
    Peak resident memory (``VmHWM``) of fresh subprocesses running
    :func:`~aoi_des.montecarlo.simulate` with 10^4 and 10^6 replications
    (vectorized) and 10^3 and 10^5 (SimPy), ``n_jobs=1``; the ratio is the
    larger of the two engines' marginal bytes per replication,
    ``(peak_large - peak_small) / (R_large - R_small)``, which removes the
    fixed baseline (interpreter, imports, plan). Target: at most 100 bytes.
``planner``
    Planning time of the paper scenario with dp, greedy and random (each
    against 2 s), and of dp on a large case, N = 20 tasks and T = 10^5 slots
    (against 60 s). Each repeat plans on freshly built scenarios (the
    planner caches transmission profiles on the scenario object). The ratio
    is the largest measured / target. Target: at most 1.
``end_to_end``
    The bundled Fig. 1 and Fig. 6 campaigns at 0.5 % relative CI
    half-width on two workers (:func:`aoi_des.runner.run_campaign`, into a
    temporary store), against 5 minutes together; run once (a repeat
    would take minutes). Target: at most 1.

``quick=True`` runs every measurement at a small size (under a minute in
all; the planner and the campaigns then run on reduced horizons and grids,
as the output says): it checks that the suite works, its ratios are not the
figures to quote.

This module sits at the top of the package, next to the CLI: it imports the
public engines and writes only temporary files (a pickled plan for the
memory subprocesses, the campaign stores), removed when it ends.
"""

from __future__ import annotations

import contextlib
import copy
import gc
import json
import math
import os
import pickle
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Iterator, Sequence
from collections.abc import Generator as PyGenerator
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import simpy

from aoi_des.engines import des

if TYPE_CHECKING:
    from aoi_des.planning.schedule import Plan
    from aoi_des.config.scenario import Scenario

__all__ = [
    "MEASUREMENTS",
    "Sizes",
    "bare_timeouts",
    "count_events",
    "large_scenario",
    "machine_info",
    "run_benchmarks",
    "slot_reference",
]

MEASUREMENTS = ("simpy_overhead", "event_vs_slot", "vectorized_vs_simpy",
                "vectorized_vs_rng_floor", "parallel_speedup", "memory_per_replication",
                "planner", "end_to_end")
"""Names of the measurements, in the order they run."""

#: Root seed of every benchmark's replication streams.
SEED = 0


# --------------------------------------------------------------------------- #
# Sizes
# --------------------------------------------------------------------------- #
@dataclass(frozen=True)
class Sizes:
    """How big each measurement is (one set for the full run, one for ``quick``).

    Attributes
    ----------
    repeats : int
        Interleaved repeats of each side (>= 5).
    engine_replications : int
        SimPy replications per sample of ``simpy_overhead`` / ``event_vs_slot``.
    reference_replications : int
        Slot-ticking replications per sample of ``event_vs_slot``.
    check_replications : int
        Replications on which the slot reference and the engine are compared.
    vectorized_replications, des_replications : int
        Per sample of ``vectorized_vs_simpy`` and ``vectorized_vs_rng_floor``.
    per_generator_replications : int
        Per sample of the per-replication-Generator floor.
    parallel_work_s : float
        Work of one ``parallel_speedup`` run on one worker [s].
    busy_loop_s : float
        Duration of one raw-scaling busy loop alone [s].
    engine_scaling_s : float
        Work of one engine-scaling process (``simulate_chunk``, SimPy) alone [s].
    memory_vectorized, memory_des : tuple of int
        (small, large) replication counts of ``memory_per_replication``.
    paper_horizon, paper_tasks : int or None
        Horizon and number of tasks (the first ones) of the paper scenario in
        ``planner`` (None: the scenario's).
    large_tasks, large_horizon : int
        The large planning case.
    campaign_overrides : dict or None
        ``load_campaign`` overrides per campaign (None: the bundled files as they are).
    """

    repeats: int
    engine_replications: int
    reference_replications: int
    check_replications: int
    vectorized_replications: int
    des_replications: int
    per_generator_replications: int
    parallel_work_s: float
    busy_loop_s: float
    engine_scaling_s: float
    memory_vectorized: tuple[int, int]
    memory_des: tuple[int, int]
    paper_horizon: int | None
    paper_tasks: int | None
    large_tasks: int
    large_horizon: int
    campaign_overrides: dict[str, dict[str, Any]] | None


FULL = Sizes(
    repeats=5, engine_replications=500, reference_replications=3, check_replications=5,
    vectorized_replications=100_000, des_replications=500, per_generator_replications=2000,
    parallel_work_s=20.0, busy_loop_s=1.0, engine_scaling_s=5.0,
    memory_vectorized=(10_000, 1_000_000), memory_des=(1_000, 100_000), paper_horizon=None,
    paper_tasks=None, large_tasks=20, large_horizon=100_000, campaign_overrides=None,
)

_QUICK_REPS = {"replications.relative_half_width": 0.02, "replications.min": 200,
               "replications.max": 2000, "replications.batch": 100}
QUICK = Sizes(
    repeats=5, engine_replications=20, reference_replications=1, check_replications=2,
    vectorized_replications=10_000, des_replications=50, per_generator_replications=300,
    parallel_work_s=0.3, busy_loop_s=0.1, engine_scaling_s=0.2, memory_vectorized=(1_000, 100_000),
    memory_des=(100, 1_000), paper_horizon=3000, paper_tasks=2, large_tasks=3,
    large_horizon=3000,
    campaign_overrides={
        "fig1_total_time": {"grid.timing.horizon_slots": [10_000], **_QUICK_REPS},
        "fig6_thresholds": {"grid.radio.snr_threshold_db": [20.0], "grid.sensing.p_th": [0.99],
                            **_QUICK_REPS},
    },
)


# --------------------------------------------------------------------------- #
# Timing helpers
# --------------------------------------------------------------------------- #
def _stats(xs: Sequence[float], scale: float = 1.0) -> dict[str, Any]:
    v = [float(x) * scale for x in xs]
    return {"median": statistics.median(v), "min": min(v), "max": max(v), "samples": v}


class _CpuMeter:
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
        try:
            import psutil
        except ImportError:  # pragma: no cover - psutil is a test dependency
            self._ps: Any = None
            return
        self._ps = psutil
        self._me = psutil.Process()

    def _snapshot(self) -> tuple[float, float, dict[int, float], float]:
        ps = self._ps
        t = ps.cpu_times()
        busy = sum(getattr(t, f) for f in t._fields if f not in self._NOT_BUSY)
        m = self._me.cpu_times()
        own = m.user + m.system + m.children_user + m.children_system
        kids: dict[int, float] = {}
        for c in self._me.children(recursive=True):
            with contextlib.suppress(ps.Error):
                ct = c.cpu_times()
                kids[c.pid] = ct.user + ct.system
        return busy, own, kids, time.perf_counter()

    def measure(self, f: Callable[[], float]) -> tuple[float, float | None]:
        """Run ``f``; return its figure and the other processes' load [cores]."""
        if self._ps is None:
            return f(), None
        b0, o0, k0, w0 = self._snapshot()
        value = f()
        b1, o1, k1, w1 = self._snapshot()
        if w1 - w0 < self.MIN_WALL_S:
            return value, None
        own = (o1 - o0) + sum(v - k0.get(pid, 0.0) for pid, v in k1.items())
        return value, max(0.0, (b1 - b0) - own) / (w1 - w0)


#: A sample is *disturbed* when other processes took more than this many cores.
DISTURBED_CORES = 0.25


class _Samples(list[float]):
    """Figures of one timed function, with the other processes' load of each sample."""

    other_load: list[float | None]


def _interleave(funcs: Sequence[Callable[[], float]], repeats: int, warmup: bool = True
                ) -> list[_Samples]:
    """Run ``funcs`` in turn ``repeats`` times (after one untimed warm-up round).

    Each function does its own timing (so that setup, e.g. building random
    streams, stays outside) and returns its figure; the load that other
    processes put on the machine during each call is kept too
    (:class:`_CpuMeter`).
    """
    if warmup:
        for f in funcs:
            f()
    meter = _CpuMeter()
    out = [_Samples() for _ in funcs]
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


def _record(name: str, description: str, a: dict[str, Any], b: dict[str, Any],
            ratios: Sequence[float], target: float, direction: str, unit: str,
            extra_ok: bool = True, **fields: Any) -> dict[str, Any]:
    """A measurement record; ``direction`` is ``">="`` or ``"<="`` (the ratio vs the target).

    With per-sample loads on both sides, ``ratio_quiet`` is the median ratio
    over the repeats whose samples all saw at most :data:`DISTURBED_CORES`
    of other load (None when none did).
    """
    r = [float(x) for x in ratios]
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


def _side(label: str, unit: str, xs: Sequence[float], scale: float = 1.0,
          load: Sequence[float | None] | None = None, **fields: Any) -> dict[str, Any]:
    out = {"label": label, "unit": unit, **_stats(xs, scale)}
    load = load if load is not None else getattr(xs, "other_load", None)
    if load and all(x is not None for x in load):
        out["other_load_cores"] = [float(x) for x in load if x is not None]
    out.update(fields)
    return out


# --------------------------------------------------------------------------- #
# Bare SimPy and event counting
# --------------------------------------------------------------------------- #
@contextlib.contextmanager
def count_events() -> Iterator[list[int]]:
    """Count the events every ``simpy.Environment`` processes inside the block.

    Wraps ``simpy.Environment.step`` for the duration of the block (the
    timed runs never run under it). A call of ``step`` that finds the queue
    empty processes nothing and is not counted; the event whose callback
    stops ``env.run(until=...)`` is.

    Yields
    ------
    list of int
        One element, the running count.
    """
    original = simpy.Environment.step
    counter = [0]

    def counted(env: simpy.Environment) -> None:
        try:
            original(env)  # raises EmptySchedule before processing anything
        except simpy.core.StopSimulation:
            counter[0] += 1
            raise
        counter[0] += 1

    simpy.Environment.step = counted  # type: ignore[method-assign,assignment]
    try:
        yield counter
    finally:
        simpy.Environment.step = original  # type: ignore[method-assign]


def bare_timeouts(n_events: int) -> int:
    """A bare SimPy loop that processes exactly ``n_events`` events (``>= 2``).

    One process yields ``n_events - 2`` plain one-slot timeouts; with its
    initialization and its termination event that is ``n_events`` events.
    Nothing else happens: this is the cost floor of an event in SimPy.

    Returns
    -------
    int
        ``n_events``.
    """
    if n_events < 2:
        raise ValueError(f"n_events = {n_events}: must be >= 2")
    env = simpy.Environment()
    timeout = env.timeout
    k = n_events - 2

    def loop() -> PyGenerator[simpy.events.Event, Any, None]:
        for _ in range(k):
            yield timeout(1)

    env.process(loop())
    env.run()
    return n_events


# --------------------------------------------------------------------------- #
# The slot-ticking reference model
# --------------------------------------------------------------------------- #
def slot_reference(plan: Plan, sensing_rng: np.random.Generator) -> des.ReplicationResult:
    """One replication of a plan under the ``mean`` link, one SimPy timeout per slot.

    The straightforward model: a single process ticks every slot; at each
    instant it adds one to every task's age, moves the UAV through its
    phases (wait for the planned start, sensing flight, attempts of ``t0``
    slots each drawing one uniform when they end, upload of the planned
    ``d - g`` slots) with countdown counters, lets a completed successful
    upload reset its task's age to ``t - g``, and adds the ages to the
    totals. It follows the rules of :mod:`aoi_des.des` (cycles starting at
    or after T are not executed, a delivery at t counts in ``A(t)``, the
    next cycle starts at ``max(d', F_next + delay)``) and draws the same
    uniforms in the same order, so its results are identical to
    :func:`aoi_des.des.simulate_replication` for the same stream; it costs
    O(T N) instead of O(events). Benchmark reference only.

    Parameters
    ----------
    plan : Plan
    sensing_rng : numpy.random.Generator
        The replication's sensing stream.

    Returns
    -------
    aoi_des.des.ReplicationResult
        Without trace.
    """
    sc = plan.scenario
    T, N = sc.horizon_slots, sc.n_tasks
    t0 = sc.sensing.attempt_slots
    cycles = plan.cycles
    env = simpy.Environment()
    res: dict[str, Any] = {}

    def ticker() -> PyGenerator[simpy.events.Event, Any, None]:
        age = [sc.timing.initial_age_slots] * N
        total = [0] * N
        peak = [-1] * N
        attempted = successful = delivered = 0
        i, phase = 0, ("wait" if cycles else "done")
        left = cycles[0].start_slot if cycles else 0  # slots until the phase ends
        delay = done = g = 0
        success = False
        t = 0
        while True:
            # Phase ends at instant t (several when phases last zero slots).
            while phase != "done" and left == 0:
                c = cycles[i]
                if phase == "wait":
                    if t >= T:
                        phase = "done"
                        break
                    delay = t - c.start_slot
                    phase, left, done, success = "flight", c.flight_slots, 0, False
                elif phase == "flight":
                    phase, left = "sense", (t0 if c.attempts else 0)
                elif phase == "sense":
                    if done < c.attempts:
                        success = bool(sensing_rng.random() < c.attempt_probability) or success
                        done += 1
                    if done < c.attempts:
                        left = t0
                    else:
                        g = t
                        attempted += 1
                        successful += success
                        phase, left = "upload", c.delivery_slot - c.generation_slot
                else:  # upload complete
                    if success:
                        delivered += 1
                        age[c.task] = min(age[c.task], t - g)
                    i += 1
                    if i < len(cycles):
                        phase, left = "wait", max(0, cycles[i].start_slot + delay - t)
                    else:
                        phase = "done"
            if t >= 1:
                for n in range(N):
                    total[n] += age[n]
                    if age[n] > peak[n]:
                        peak[n] = age[n]
            if t >= T:
                break
            yield env.timeout(1)
            t += 1
            if phase != "done":
                left -= 1
            for n in range(N):
                age[n] += 1
        res.update(total=total, peak=peak, counts=(attempted, successful, delivered))

    env.process(ticker())
    env.run()
    total = np.asarray(res["total"], dtype=np.int64)
    return des.ReplicationResult(int(total.sum()), total, np.asarray(res["peak"], dtype=np.int64),
                                 *res["counts"])


# --------------------------------------------------------------------------- #
# Scenarios
# --------------------------------------------------------------------------- #
def large_scenario(n_tasks: int = 20, horizon_slots: int = 100_000,
                   radius_m: float = 500.0) -> Scenario:
    """The paper scenario with ``n_tasks`` tasks and horizon ``horizon_slots``.

    Task k sits at radius ``radius_m sqrt((k + 0.5) / n)`` and angle ``k``
    times the golden angle around the BS: fixed, distinct positions spread
    evenly over the disc (like pseudo-random ones, without a seed to keep).
    """
    from aoi_des.config.schema import resolve_source, scenario_from_dict

    doc, src = resolve_source("paper")
    doc = copy.deepcopy(doc)
    golden = math.pi * (3.0 - math.sqrt(5.0))
    tasks = []
    for k in range(n_tasks):
        r = radius_m * math.sqrt((k + 0.5) / n_tasks)
        tasks.append({"name": f"T{k:02d}",
                      "position_m": [round(r * math.cos(k * golden), 1),
                                     round(r * math.sin(k * golden), 1)]})
    doc["tasks"] = tasks
    doc["name"] = f"large_{n_tasks}_tasks"
    return scenario_from_dict(doc, {"timing.horizon_slots": horizon_slots}, source=src)


def _paper(horizon: int | None = None, tasks: int | None = None) -> Scenario:
    """The paper scenario, optionally with another horizon or only its first ``tasks`` tasks."""
    from aoi_des.config.schema import resolve_source, scenario_from_dict

    doc, src = resolve_source("paper")
    doc = copy.deepcopy(doc)
    if tasks is not None:
        doc["tasks"] = doc["tasks"][:tasks]
    return scenario_from_dict(doc, {"timing.horizon_slots": horizon} if horizon else None,
                              source=src)


# --------------------------------------------------------------------------- #
# Machine
# --------------------------------------------------------------------------- #
def machine_info() -> dict[str, Any]:
    """CPU count and model, platform, Python and library versions, load average."""
    import joblib

    from aoi_des import __version__

    model = ""
    with contextlib.suppress(OSError):
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.lower().startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    try:
        affinity = len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        affinity = os.cpu_count() or 1
    load = list(os.getloadavg()) if hasattr(os, "getloadavg") else None
    return {"cpu_count": os.cpu_count(), "cpus_usable": affinity, "cpu_model": model or
            platform.processor(), "platform": platform.platform(),
            "python": platform.python_version(), "implementation": platform.python_implementation(),
            "numpy": np.__version__, "simpy": simpy.__version__, "joblib": joblib.__version__,
            "aoi_des": __version__, "load_average": load}


# --------------------------------------------------------------------------- #
# 1-4: engines
# --------------------------------------------------------------------------- #
def _streams(start: int, n: int) -> list[np.random.Generator]:
    from aoi_des.engines.streams import replication_streams

    return [replication_streams(SEED, r, (0,))[0] for r in range(start, start + n)]


def _engine_per_replication(plan: Plan, n: int) -> Callable[[], float]:
    """Timer: seconds per replication of ``des.simulate_replication`` (streams built outside)."""
    def run() -> float:
        rngs = _streams(0, n)
        t = time.perf_counter()
        for rng in rngs:
            des.simulate_replication(plan, rng, checked=True)
        return (time.perf_counter() - t) / n
    return run


def _simpy_overhead(plan: Plan, s: Sizes) -> dict[str, Any]:
    with count_events() as cnt:
        des.simulate_replication(plan, _streams(0, 1)[0])
    per_rep = cnt[0]
    n_events = per_rep * s.engine_replications
    with count_events() as bare_cnt:
        bare_timeouts(n_events)
    engine = _engine_per_replication(plan, s.engine_replications)

    def bare() -> float:
        t = time.perf_counter()
        bare_timeouts(n_events)
        return (time.perf_counter() - t) / n_events

    a, b = _interleave([lambda: engine() / per_rep, bare], s.repeats)
    return _record(
        "simpy_overhead", "cost per event: our SimPy engine / a bare SimPy timeout loop",
        _side("engine (simulate_replication, dp plan)", "us/event", a, 1e6,
              events_per_replication=per_rep, replications=s.engine_replications),
        _side("bare timeouts", "us/event", b, 1e6, events=n_events,
              events_counted=bare_cnt[0]),
        [x / y for x, y in zip(a, b, strict=True)], 3.0, "<=", "x",
        notes=(f"engine events counted by wrapping simpy.Environment.step during one untimed "
               f"replication: {per_rep} per replication (every replication of the mean link "
               "has the plan's timeline); the bare loop processes the same number of events "
               "per sample"))


def _event_vs_slot(plan: Plan, s: Sizes) -> dict[str, Any]:
    mismatches = []
    for r in range(s.check_replications):
        e = des.simulate_replication(plan, _streams(r, 1)[0])
        f = slot_reference(plan, _streams(r, 1)[0])
        same = (np.array_equal(e.task_aoi, f.task_aoi) and np.array_equal(e.peak_aoi, f.peak_aoi)
                and (e.attempted, e.successful, e.delivered)
                == (f.attempted, f.successful, f.delivered))
        if not same:
            mismatches.append(r)
    engine = _engine_per_replication(plan, s.engine_replications)

    def reference() -> float:
        rngs = _streams(0, s.reference_replications)
        t = time.perf_counter()
        for rng in rngs:
            slot_reference(plan, rng)
        return (time.perf_counter() - t) / s.reference_replications

    a, b = _interleave([engine, reference], s.repeats)
    identical = not mismatches
    return _record(
        "event_vs_slot", "time per replication: slot-ticking SimPy reference / our engine",
        _side("engine (event-driven)", "ms/replication", a, 1e3,
              replications=s.engine_replications),
        _side("slot-ticking reference (bench.slot_reference)", "ms/replication", b, 1e3,
              replications=s.reference_replications,
              slots_per_replication=plan.scenario.horizon_slots),
        [y / x for x, y in zip(a, b, strict=True)], 100.0, ">=", "x", extra_ok=identical,
        identical=identical, checked_replications=s.check_replications,
        mismatched_replications=mismatches,
        notes="per-task totals, peaks and counters compared on replications "
              f"0..{s.check_replications - 1} (same streams): "
              + ("identical" if identical else f"MISMATCH on {mismatches}"))


def _chunk_timer(plan: Plan, n: int, engine: str) -> Callable[[], float]:
    from aoi_des.engines.chunk import simulate_chunk

    def run() -> float:
        t = time.perf_counter()
        simulate_chunk(plan, SEED, 0, n, engine=engine)
        return (time.perf_counter() - t) / n
    return run


def _vectorized_vs_simpy(plan: Plan, s: Sizes) -> dict[str, Any]:
    a, b = _interleave([_chunk_timer(plan, s.vectorized_replications, "vectorized"),
                        _chunk_timer(plan, s.des_replications, "des")], s.repeats)
    return _record(
        "vectorized_vs_simpy", "replications per second: vectorized / SimPy (simulate_chunk, "
                               "mean link, streams included)",
        _side("vectorized", "replications/s", [1 / x for x in a], load=a.other_load,
              replications=s.vectorized_replications),
        _side("SimPy", "replications/s", [1 / x for x in b], load=b.other_load,
              replications=s.des_replications),
        [y / x for x, y in zip(a, b, strict=True)], 200.0, ">=", "x")


def _vectorized_vs_rng_floor(plan: Plan, s: Sizes) -> dict[str, Any]:
    from aoi_des.engines.streams import sensing_uniforms
    from aoi_des.engines.vectorized import compile_plan, simulate_uniforms

    cp = compile_plan(plan)
    R, n = s.vectorized_replications, cp.n_draws
    engine = _chunk_timer(plan, R, "vectorized")

    def floor() -> float:
        g = np.random.Generator(np.random.PCG64(SEED))
        t = time.perf_counter()
        g.random((R, n))
        return (time.perf_counter() - t) / R

    def per_generator() -> float:
        m = s.per_generator_replications
        t = time.perf_counter()
        for rng in _streams(0, m):
            rng.random(n)
        return (time.perf_counter() - t) / m

    def uniforms() -> float:
        t = time.perf_counter()
        sensing_uniforms(SEED, 0, R, n)
        return (time.perf_counter() - t) / R

    U = sensing_uniforms(SEED, 0, R, n)

    def aoi_part() -> float:
        t = time.perf_counter()
        simulate_uniforms(cp, U)
        return (time.perf_counter() - t) / R

    a, b, c, u, v = _interleave([engine, floor, per_generator, uniforms, aoi_part], s.repeats)
    return _record(
        "vectorized_vs_rng_floor", "time per replication: vectorized engine / one PCG64 "
                                   "Generator drawing the same R x n uniforms in one call",
        _side("vectorized (simulate_chunk)", "us/replication", a, 1e6, replications=R,
              draws_per_replication=n),
        _side("floor: one Generator, R x n in one call", "us/replication", b, 1e6),
        [x / y for x, y in zip(a, b, strict=True)], 3.0, "<=", "x",
        per_generator_floor=_side("floor: one Generator per replication (replication_streams "
                                  "+ random(n))", "us/replication", c, 1e6,
                                  replications=s.per_generator_replications),
        ratio_vs_per_generator_floor=statistics.median(
            [x / y for x, y in zip(a, c, strict=True)]),
        breakdown={"sensing_uniforms": _stats(u, 1e6), "simulate_uniforms": _stats(v, 1e6),
                   "unit": "us/replication"},
        notes="the engine must give replication r the numbers of its own stream "
              "(SeedSequence(seed, spawn_key=(r, 0))), which sensing_uniforms computes with a "
              "numpy transcription of SeedSequence and PCG64: the one-Generator floor is a "
              "bound the design cannot reach, the per-replication-Generator floor is what it "
              "replaces")


# --------------------------------------------------------------------------- #
# 5: parallel speedup
# --------------------------------------------------------------------------- #
_BUSY_LOOP = """
import sys, time
start_at, n = float(sys.argv[1]), int(sys.argv[2])
time.sleep(max(0.0, start_at - time.time()))
t = time.perf_counter()
x = 0
for i in range(n):
    x += i * i
print(time.perf_counter() - t)
"""


def _busy_loops(processes: int, iterations: int) -> float:
    """Wall time [s] of ``processes`` pure-Python loops started together: the slowest one."""
    start_at = time.time() + 0.15  # all interpreters (python -S) are up by then
    procs = [subprocess.Popen([sys.executable, "-S", "-c", _BUSY_LOOP, repr(start_at),
                               str(iterations)], stdout=subprocess.PIPE, text=True)
             for _ in range(processes)]
    times = []
    for p in procs:
        out, _ = p.communicate()
        if p.returncode != 0:
            raise RuntimeError(f"busy loop exited with status {p.returncode}")
        times.append(float(out))
    return max(times)


_ENGINE_PROCESS = """
import pickle, sys, time
from aoi_des.engines.chunk import simulate_chunk
with open(sys.argv[1], "rb") as f:
    plan = pickle.load(f)
R = int(sys.argv[2])
simulate_chunk(plan, 0, 0, 20, engine="des")
print("ready", flush=True)
sys.stdin.readline()
t = time.perf_counter()
simulate_chunk(plan, 0, 0, R, engine="des")
print(time.perf_counter() - t, flush=True)
"""


def _engine_processes(processes: int, plan_file: Path, replications: int) -> float:
    """Wall time [s] of ``processes`` independent SimPy runs started together: the slowest.

    Each process imports the package and warms up, says it is ready, and
    starts ``simulate_chunk`` when told: no loky, no chunking, no dispatch.
    """
    procs = [subprocess.Popen([sys.executable, "-c", _ENGINE_PROCESS, str(plan_file),
                               str(replications)], stdin=subprocess.PIPE,
                              stdout=subprocess.PIPE, text=True) for _ in range(processes)]
    try:
        for p in procs:
            assert p.stdout is not None
            if p.stdout.readline().strip() != "ready":
                raise RuntimeError("engine-scaling process failed to start")
        for p in procs:
            assert p.stdin is not None
            p.stdin.write("go\n")
            p.stdin.flush()
        times = []
        for p in procs:
            out, _ = p.communicate()
            if p.returncode != 0:
                raise RuntimeError(f"engine-scaling process exited with status {p.returncode}")
            times.append(float(out))
    finally:
        for p in procs:
            if p.poll() is None:
                p.kill()
                p.wait()
    return max(times)


def _plan_file(plan: Plan, tmp: Path) -> Path:
    """The plan pickled once for the subprocesses."""
    path = tmp / "plan.pkl"
    if not path.exists():
        with open(path, "wb") as f:
            pickle.dump(plan, f)
    return path


def _scaling(one: Sequence[float], two: Sequence[float]) -> list[float]:
    return [2 * x / y for x, y in zip(one, two, strict=True)]


def _parallel_speedup(plan: Plan, s: Sizes, tmp: Path) -> dict[str, Any]:
    from aoi_des.engines.chunk import simulate_chunk
    from aoi_des.experiments.montecarlo import simulate

    t = time.perf_counter()
    simulate_chunk(plan, SEED, 0, 50, engine="des")
    spr = (time.perf_counter() - t) / 50
    R = max(100, math.ceil(s.parallel_work_s / spr))
    R_engine = max(20, math.ceil(s.engine_scaling_s / spr))
    sc = plan.scenario
    plan_file = _plan_file(plan, tmp)

    def run(jobs: int) -> Callable[[], float]:
        def f() -> float:
            t = time.perf_counter()
            simulate(sc, "dp", replications=R, seed=SEED, n_jobs=jobs, engine="des",
                     plans={"dp": plan})
            return time.perf_counter() - t
        return f

    # Start the loky workers (they stay up between calls) before timing.
    simulate(sc, "dp", replications=8, seed=SEED, n_jobs=2, engine="des", plans={"dp": plan},
             chunk_size=2)
    # Two baselines, timed in the same interleaved sequence as the runs (busy 1, busy 2,
    # engine 1, engine 2, run 1, run 2, ...) so that every figure of a repeat sees the
    # same machine: pure-Python busy loops (what two cores give a tiny working set) and
    # independent SimPy processes (what they give this engine's work, without loky).
    n_it = 500_000
    n_it = max(100_000, int(n_it * s.busy_loop_s / _busy_loops(1, n_it)))
    _busy_loops(2, n_it)
    one, two, e1, e2, a, b = _interleave(
        [lambda: _busy_loops(1, n_it), lambda: _busy_loops(2, n_it),
         lambda: _engine_processes(1, plan_file, R_engine),
         lambda: _engine_processes(2, plan_file, R_engine), run(1), run(2)],
        s.repeats, warmup=False)
    raw, eng = _scaling(one, two), _scaling(e1, e2)
    ratios = [x / y for x, y in zip(a, b, strict=True)]
    raw_med, eng_med = statistics.median(raw), statistics.median(eng)
    return _record(
        "parallel_speedup", "wall time of a SimPy Monte Carlo run: 1 worker / 2 loky workers",
        _side("1 worker (simulate, engine='des', n_jobs=1)", "s", a, replications=R),
        _side("2 workers (n_jobs=2, loky)", "s", b, replications=R),
        ratios, 1.8, ">=", "x",
        raw_machine_scaling={
            "ratio": raw_med, "ratio_min": min(raw), "ratio_max": max(raw), "samples": raw,
            "one_process_s": _side("one busy loop", "s", one),
            "two_processes_s": _side("two busy loops together (slowest)", "s", two),
            "iterations": n_it,
            "definition": "2 x (one pure-Python busy loop alone) / (two identical loops "
                          "started together, the slowest): 2.0 on two free cores"},
        engine_scaling={
            "ratio": eng_med, "ratio_min": min(eng), "ratio_max": max(eng), "samples": eng,
            "one_process_s": _side("one SimPy process", "s", e1),
            "two_processes_s": _side("two SimPy processes together (slowest)", "s", e2),
            "replications": R_engine,
            "definition": "2 x (one process running simulate_chunk(engine='des') alone) / "
                          "(two identical processes started together, the slowest): the "
                          "hardware's scaling for this engine's work, without loky"},
        speedup_over_raw_scaling=statistics.median(
            [x / y for x, y in zip(ratios, raw, strict=True)]),
        speedup_over_engine_scaling=statistics.median(
            [x / y for x, y in zip(ratios, eng, strict=True)]),
        notes=f"about {s.parallel_work_s:g} s of work on one worker ({R} replications at "
              f"{spr * 1e3:.3f} ms); two CPU-bound processes scale by {raw_med:.2f}x (busy "
              f"loops) and {eng_med:.2f}x (independent SimPy processes) on this machine")


# --------------------------------------------------------------------------- #
# 6: memory
# --------------------------------------------------------------------------- #
_MEMORY_CHILD = """
import json, pickle, sys
def hwm():
    try:
        for line in open("/proc/self/status"):
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) * 1024
    except OSError:
        pass
    import resource
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
from aoi_des.experiments.montecarlo import simulate
with open(sys.argv[1], "rb") as f:
    plan = pickle.load(f)
R, engine = int(sys.argv[2]), sys.argv[3]
before = hwm()
res = simulate(plan.scenario, "dp", replications=R, seed=0, n_jobs=1, engine=engine,
               plans={"dp": plan})
kept = int(res.replications.memory_usage(deep=True).sum())
print(json.dumps({"hwm_before": before, "hwm": hwm(), "result_table_bytes": kept,
                  "replications": R}))
"""


def _memory_child(plan_file: Path, replications: int, engine: str) -> dict[str, Any]:
    out = subprocess.run([sys.executable, "-c", _MEMORY_CHILD, str(plan_file), str(replications),
                          engine], capture_output=True, text=True, check=False)
    if out.returncode != 0:
        raise RuntimeError(f"memory subprocess ({engine}, {replications}) failed: "
                           f"{out.stderr.strip().splitlines()[-1:]}")
    rec: dict[str, Any] = json.loads(out.stdout.strip().splitlines()[-1])
    return rec


def _memory(plan: Plan, s: Sizes, tmp: Path) -> dict[str, Any]:
    plan_file = _plan_file(plan, tmp)
    sides = {}
    for engine, (small, large) in (("vectorized", s.memory_vectorized),
                                   ("des", s.memory_des)):
        lo = _memory_child(plan_file, small, engine)
        hi = _memory_child(plan_file, large, engine)
        per = (hi["hwm"] - lo["hwm"]) / (large - small)
        sides[engine] = {
            "label": f"{engine}: peak RSS at {small} vs {large} replications",
            "unit": "bytes/replication", "bytes_per_replication": per,
            "peak_rss_small_bytes": lo["hwm"], "peak_rss_large_bytes": hi["hwm"],
            "baseline_rss_bytes": lo["hwm_before"],
            "result_table_bytes_per_replication": hi["result_table_bytes"] / large,
            "replications": [small, large]}
    worst = max(sides["vectorized"]["bytes_per_replication"],
                sides["des"]["bytes_per_replication"])
    return _record(
        "memory_per_replication", "peak resident memory per replication beyond the fixed "
                                  "baseline (larger of the two engines)",
        sides["vectorized"], sides["des"], [worst], 100.0, "<=", "bytes/replication",
        notes=("fresh subprocess per run (simulate, one policy, n_jobs=1, no trace), VmHWM; "
               "the result table itself is measured as result_table_bytes_per_replication "
               "(int64 index, total and per-task totals; int32 peaks and counters; a "
               "categorical policy); the rest of the peak is the chunk arrays joined while "
               "the table is built; one run per size (memory is not timing noise)"))


# --------------------------------------------------------------------------- #
# 7: planner
# --------------------------------------------------------------------------- #
def _planner(s: Sizes) -> dict[str, Any]:
    from aoi_des.planning.policies import plan as make_plan

    targets = {"paper": 2.0, "large": 60.0}

    def timer(pol: str, large: bool = False) -> Callable[[], float]:
        def f() -> float:
            # A fresh scenario each time: no transmission-profile cache from a previous plan.
            sc = large_scenario(s.large_tasks, s.large_horizon) if large \
                else _paper(s.paper_horizon, s.paper_tasks)
            t = time.perf_counter()
            make_plan(sc, pol, seed=0 if pol == "random" else None)
            return time.perf_counter() - t
        return f

    make_plan(_paper(3000, 1), "random")  # imports and first-call costs, untimed
    dp, greedy, rnd, big = _interleave([timer("dp"), timer("greedy"), timer("random"),
                                        timer("dp", large=True)], s.repeats, warmup=False)
    times = {"dp": dp, "greedy": greedy, "random": rnd, "large": big}
    paper_worst = [max(d, g, r) for d, g, r in zip(times["dp"], times["greedy"], times["random"],
                                                   strict=True)]
    ratios = [max(p / targets["paper"], q / targets["large"])
              for p, q in zip(paper_worst, times["large"], strict=True)]
    per_plan = [dp.other_load, greedy.other_load, rnd.other_load]
    paper_load: list[float | None] | None = None
    if all(x is not None for ys in per_plan for x in ys):
        paper_load = [max(float(x or 0.0) for x in xs) for xs in zip(*per_plan, strict=True)]
    ref = _paper(s.paper_horizon, s.paper_tasks)
    T, N = ref.horizon_slots, ref.n_tasks
    reduced = (s.paper_horizon, s.paper_tasks) != (None, None) \
        or (s.large_tasks, s.large_horizon) != (20, 100_000)
    return _record(
        "planner", "planning time / target (largest of: each paper-scenario policy vs 2 s, "
                   "the large dp case vs 60 s)",
        _side(f"paper scenario (N = {N}, T = {T}): slowest of dp, greedy, random", "s",
              paper_worst, load=paper_load,
              target_s=targets["paper"], per_policy={p: _stats(times[p])
                                                     for p in ("dp", "greedy", "random")}),
        _side(f"dp, N = {s.large_tasks} tasks, T = {s.large_horizon}", "s", times["large"],
              target_s=targets["large"]),
        ratios, 1.0, "<=", "measured/target",
        notes=("each plan on a freshly built scenario; interleaved dp, greedy, random, large"
               + ("; QUICK: reduced horizon and task count, ratios against the full-size "
                  "targets" if reduced else "")))


# --------------------------------------------------------------------------- #
# 8: end to end
# --------------------------------------------------------------------------- #
def _end_to_end(s: Sizes, tmp: Path) -> dict[str, Any]:
    names = ("fig1_total_time", "fig6_thresholds")
    walls: dict[str, float] = {}
    info: dict[str, Any] = {}
    try:
        from aoi_des.experiments.campaign import load_campaign
        from aoi_des.experiments.runner import run_campaign
        method = "runner.run_campaign (loky, n_jobs=2)"
    except ImportError:
        load_campaign = run_campaign = None  # type: ignore[assignment]
        method = "FALLBACK: montecarlo.simulate over the campaign grid (runner not available)"
    for name in names:
        ov = (s.campaign_overrides or {}).get(name)
        if run_campaign is not None:
            camp = load_campaign(name, ov)
            store = tmp / f"{name}.sqlite"
            t = time.perf_counter()
            rec = run_campaign(camp, store, n_jobs=2, progress=False)
            walls[name] = time.perf_counter() - t
            info[name] = {"points": len(camp.points), "policies": list(camp.policies),
                          "status": rec.status, "replications_run": rec.replications_run,
                          "planning_time_s": rec.planning_time_s,
                          "relative_half_width": camp.replications.relative_half_width}
        else:
            walls[name], info[name] = _end_to_end_fallback(name, ov)
    total = sum(walls.values())
    ok = all(i.get("status", "complete") == "complete" for i in info.values())
    return _record(
        "end_to_end", "Fig. 1 + Fig. 6 campaigns on 2 workers / 5 minutes",
        {"label": "fig1_total_time", "unit": "s", "median": walls[names[0]],
         "min": walls[names[0]], "max": walls[names[0]], **info[names[0]]},
        {"label": "fig6_thresholds", "unit": "s", "median": walls[names[1]],
         "min": walls[names[1]], "max": walls[names[1]], **info[names[1]]},
        [total / 300.0], 1.0, "<=", "measured/target", extra_ok=ok, total_s=total,
        method=method,
        notes=("run once (each run takes minutes), temporary stores"
               + ("; QUICK: reduced grids (one point each) at 2% precision and at most "
                  "2000 replications" if s.campaign_overrides else "")))


def _end_to_end_fallback(name: str, ov: dict[str, Any] | None) -> tuple[float, dict[str, Any]]:
    """The campaign's grid through ``simulate(..., target_rel_halfwidth=...)``."""
    import itertools
    import tomllib

    from aoi_des.config.schema import bundled_dir
    from aoi_des.experiments.montecarlo import simulate

    doc = tomllib.loads((bundled_dir() / f"{name}.toml").read_text())
    grid = dict(doc.get("grid", {}))
    reps = dict(doc.get("replications", {}))
    for k, v in (ov or {}).items():
        head, _, rest = k.partition(".")
        (grid if head == "grid" else reps)[rest] = v
    axes = []
    for v in grid.values():
        if isinstance(v, dict) and "step" in v:
            axes.append(list(range(v["start"], v["stop"] + 1, v["step"])))
        elif isinstance(v, dict):
            a, b, m = v["start"], v["stop"], v["num"]
            axes.append([1 - 10 ** x for x in np.linspace(math.log10(1 - a), math.log10(1 - b), m)])
        else:
            axes.append(list(v))
    t = time.perf_counter()
    n = 0
    for vals in itertools.product(*axes):
        sc = _paper_with(dict(zip(grid, vals, strict=True)))
        simulate(sc, list(doc["policies"]), seed=int(doc["seed"]), n_jobs=2,
                 target_rel_halfwidth=float(reps["relative_half_width"]),
                 min_replications=int(reps["min"]), max_replications=int(reps["max"]))
        n += 1
    return time.perf_counter() - t, {"points": n, "policies": list(doc["policies"]),
                                     "status": "complete"}


def _paper_with(overrides: dict[str, Any]) -> Scenario:
    from aoi_des.config.schema import load_scenario

    return load_scenario("paper", overrides)


# --------------------------------------------------------------------------- #
# The suite
# --------------------------------------------------------------------------- #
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
        Run only these measurements (names of :data:`MEASUREMENTS`).

    Returns
    -------
    dict
        ``{"measurements": [record, ...], "machine": {...}, "quick": bool,
        "wall_time_s": float}``; each record has ``name``, ``ratio`` (median
        of the per-repeat ratios), ``ratio_min``, ``ratio_max``, ``target``,
        ``direction`` (``">="`` or ``"<="``: how the ratio must compare with
        the target), ``unit``, ``met``, ``a`` and ``b`` (each with
        ``label``, ``unit``, ``median``, ``min``, ``max``) and
        measurement-specific fields.
    """
    from aoi_des.planning.policies import plan as make_plan

    names = list(MEASUREMENTS if only is None else only)
    for n in names:
        if n not in MEASUREMENTS:
            raise ValueError(f"unknown measurement {n!r} (choose from {', '.join(MEASUREMENTS)})")
    s = QUICK if quick else FULL
    say = progress or (lambda _: None)
    t_start = time.perf_counter()
    machine = machine_info()
    out: list[dict[str, Any]] = []
    plan = None
    if any(n not in ("planner", "end_to_end") for n in names):
        say("planning the paper scenario (dp)")
        plan = make_plan(_paper(), "dp")
    with tempfile.TemporaryDirectory(prefix="aoi-des-bench-") as tmpdir:
        tmp = Path(tmpdir)
        for n in names:
            say(f"{n} ...")
            t = time.perf_counter()
            if n == "simpy_overhead":
                rec = _simpy_overhead(plan, s)  # type: ignore[arg-type]
            elif n == "event_vs_slot":
                rec = _event_vs_slot(plan, s)  # type: ignore[arg-type]
            elif n == "vectorized_vs_simpy":
                rec = _vectorized_vs_simpy(plan, s)  # type: ignore[arg-type]
            elif n == "vectorized_vs_rng_floor":
                rec = _vectorized_vs_rng_floor(plan, s)  # type: ignore[arg-type]
            elif n == "parallel_speedup":
                rec = _parallel_speedup(plan, s, tmp)  # type: ignore[arg-type]
            elif n == "memory_per_replication":
                rec = _memory(plan, s, tmp)  # type: ignore[arg-type]
            elif n == "planner":
                rec = _planner(s)
            else:
                rec = _end_to_end(s, tmp)
            rec["wall_time_s"] = time.perf_counter() - t
            out.append(rec)
            say(f"{n}: ratio {rec['ratio']:.3g} (target {rec['direction']} {rec['target']:g}) "
                f"{'met' if rec['met'] else 'MISSED'} [{rec['wall_time_s']:.1f} s]")
    machine["load_average_end"] = list(os.getloadavg()) if hasattr(os, "getloadavg") else None
    return {"measurements": out, "machine": machine, "quick": bool(quick),
            "sizes": {k: v for k, v in s.__dict__.items()},
            "wall_time_s": time.perf_counter() - t_start}

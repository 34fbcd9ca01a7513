"""Monte Carlo runner: seeding, chunks of replications, statistics, results.

Layers: this module sits above the engines (:mod:`aoi_des.des`, the SimPy
reference, and :mod:`aoi_des.vectorized`, the fast path of the ``mean``
link) and below the campaign store and the CLI.

Seeding
-------
Replication ``r`` of root seed ``s`` has two independent streams, built by
:func:`replication_streams` (the one place where streams are made, used by
every engine)::

    sensing = Generator(PCG64(SeedSequence(s, spawn_key=(r, 0))))
    channel = Generator(PCG64(SeedSequence(s, spawn_key=(r, 1))))

A replication's numbers depend only on ``(s, r)``, never on the order or
the worker that runs it, so results are identical for any ``n_jobs`` and
chunk size. The sensing outcomes are common random numbers across link
models, policies and parameter points (the ``mean`` link draws no channel
number), which is what makes paired differences between policies (same
replication indices) much tighter than independent runs.

The vectorized engine needs only the first uniforms of many sensing streams.
Creating one Generator per replication (~16 us: SeedSequence hashing and
PCG64 seeding) would cost ten times the rest of that engine, so
:func:`sensing_uniforms` computes the very same numbers for a block of
replications at once, with a numpy transcription of numpy's SeedSequence,
PCG64 and ``Generator.random``. :func:`replication_streams` remains the
definition: every call of :func:`sensing_uniforms` checks its first row
against it (and falls back to it on a mismatch), and the tests compare the
two bit for bit over seeds of one to five 32-bit words and indices across
2^32.

Parallel runs
-------------
Replications are cut into chunks run by joblib (loky backend; ``n_jobs=-1``
uses every core). Chunk size rule, when not given: a pilot chunk (1000
replications for the vectorized engine, 2 for SimPy) is run in-process and
timed -- its results are kept -- and the rest is cut into chunks of at
least 20 ms of work each (at most 1 s), and at least four chunks per worker
when that keeps them above 20 ms. When the remaining work is estimated
below 0.3 s it runs in-process (starting workers would cost more).

Sequential stopping
-------------------
With ``target_rel_halfwidth``, replications run in batches in index order:
first ``min_replications``, then up to ``n_next = clip(1.1 n_needed,
n + max(10, n/10), 4 n)`` (``n_needed`` extrapolated from the current
relative half-width, ``n_needed = n (rel / target)^2``), capped at
``max_replications``. After each batch the rule is judged on the contiguous
prefix ``0..n-1`` of replication indices -- a batch is complete before it
is judged, so the completion order of parallel chunks cannot bias the
stopping point, and the batch boundaries depend only on the data, so the
stopping point does not depend on ``n_jobs`` or the chunk size. With several
policies the run stops when every policy meets the target (all policies
always share the same replication indices).

Statistics
----------
Mean, sample standard deviation and the t-based 95 % confidence interval
(``scipy.stats.t``) of the total AoI and of each task's AoI; the paired
difference between policies with its CI; the exact expected total AoI of the
plan (``expected_total_aoi(plan, "exact")``), the paper's ``P ~ 1``
approximation (``"approx"``), and the deviation of the simulated mean from
each in units of the standard error. Under the stochastic link models the
two expectations remain those of the plan under the paper's (mean) link, so
the deviations then measure the effect of the link model.

References
----------
.. [1] S. Zhang, H. Zhang, L. Song, Z. Han and H. V. Poor, "Sensing and
   Communication Tradeoff Design for AoI Minimization in a Cellular Internet
   of UAVs", eqs. (10)-(11).
"""

from __future__ import annotations

import math
import numbers
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from aoi_des.engines import des
from aoi_des.engines.des import LINK_MODELS, SimulationError, Trace
from aoi_des.planning.policies import POLICIES, expected_total_aoi
from aoi_des.planning.policies import plan as make_plan
from aoi_des.engines.vectorized import CompiledPlan, compile_plan, simulate_uniforms

if TYPE_CHECKING:
    import pandas as pd

    from aoi_des.planning.schedule import Plan
    from aoi_des.config.scenario import Scenario

__all__ = [
    "CHANNEL_STREAM",
    "ENGINES",
    "SENSING_STREAM",
    "ChunkResult",
    "Estimate",
    "SimulationError",
    "SimulationResult",
    "estimate",
    "paired_difference",
    "replication_streams",
    "resolve_engine",
    "sensing_uniforms",
    "simulate",
    "simulate_chunk",
]

ENGINES = ("auto", "des", "vectorized")
"""``auto``: vectorized for the ``mean`` link (without trace), SimPy otherwise."""

SENSING_STREAM = 0
"""Last ``spawn_key`` element of the sensing stream."""

CHANNEL_STREAM = 1
"""Last ``spawn_key`` element of the channel stream."""

#: Smallest and largest wall time of one dispatched chunk [s].
_CHUNK_MIN_S = 0.02
_CHUNK_MAX_S = 1.0
#: Below this estimated remaining work [s], run in-process.
_SERIAL_BELOW_S = 0.3
#: Pilot chunk sizes [replications].
_PILOT = {"vectorized": 1000, "des": 2}

IntArray = NDArray[np.int64]
UInt64Array = NDArray[np.uint64]


# --------------------------------------------------------------------------- #
# Validation
# --------------------------------------------------------------------------- #
def _integer(name: str, value: Any, minimum: int | None = None) -> int:
    if isinstance(value, bool | np.bool_) or not isinstance(value, numbers.Integral):
        raise SimulationError(name, value, "must be an integer")
    out = int(value)
    if minimum is not None and out < minimum:
        raise SimulationError(name, value, f"must be >= {minimum}")
    return out


def _check_link(link: Any) -> str:
    if link not in LINK_MODELS:
        raise SimulationError("link", link, f"unknown link model (choose from "
                                            f"{', '.join(LINK_MODELS)})")
    return str(link)


def resolve_engine(engine: str, link: str = "mean", trace: bool = False) -> str:
    """The engine that runs: ``"vectorized"`` or ``"des"``.

    ``"auto"`` picks the vectorized engine for the ``mean`` link without
    trace and SimPy otherwise. The vectorized engine with a stochastic link
    or with ``trace=True`` is a user error.

    Raises
    ------
    SimulationError
    """
    if engine not in ENGINES:
        raise SimulationError("engine", engine,
                              f"unknown engine (choose from {', '.join(ENGINES)})")
    link = _check_link(link)
    if engine == "auto":
        return "vectorized" if link == "mean" and not trace else "des"
    if engine == "vectorized" and link != "mean":
        raise SimulationError("engine", engine, f"the vectorized engine only runs the 'mean' "
                                                f"link, not link={link!r}; use engine='des'")
    if engine == "vectorized" and trace:
        raise SimulationError("engine", engine, "traces come from the SimPy model; use "
                                                "engine='des' with trace=True")
    return engine


# --------------------------------------------------------------------------- #
# Random streams
# --------------------------------------------------------------------------- #
def replication_streams(seed: int, replication: int,
                        streams: Sequence[int] = (SENSING_STREAM, CHANNEL_STREAM)
                        ) -> tuple[np.random.Generator, ...]:
    """The random streams of one replication.

    ``Generator(PCG64(SeedSequence(seed, spawn_key=(replication, k))))`` for
    each ``k`` in ``streams`` (0: sensing, 1: channel). The PCG64 is built
    from the SeedSequence directly (no ``default_rng`` indirection): creating
    the streams is the floor of the vectorized engine's cost.

    Parameters
    ----------
    seed : int
        Root seed, ``>= 0``.
    replication : int
        Replication index, ``>= 0``.
    streams : sequence of int
        Which streams, default both ``(SENSING_STREAM, CHANNEL_STREAM)``.

    Returns
    -------
    tuple of numpy.random.Generator
        In the order of ``streams``.
    """
    Generator, PCG64, SeedSequence = np.random.Generator, np.random.PCG64, np.random.SeedSequence
    return tuple([Generator(PCG64(SeedSequence(seed, spawn_key=(replication, k))))
                  for k in streams])


# The vectorized engine needs only the first n uniforms of many sensing
# streams. Creating one Generator per replication (SeedSequence hashing plus
# PCG64 seeding, ~15 us) would then dominate its cost, so the same numbers are
# computed for a whole block of replications at once by a numpy transcription
# of numpy's own algorithms: SeedSequence's entropy mixing and generate_state
# (numpy/random/bit_generator.pyx), PCG64's seeding (pcg64_set_seed) and its
# XSL-RR output with 128-bit LCG steps done on (high, low) uint64 pairs, and
# Generator.random's 53-bit double. replication_streams stays the definition:
# every call checks its first replication against it and falls back to it on
# any mismatch, and the tests compare the two exhaustively.
_M32 = 0xFFFFFFFF
_SS_INIT_A, _SS_MULT_A = 0x43B0D7E5, 0x931E8875
_SS_INIT_B, _SS_MULT_B = 0x8B51F9DD, 0x58F38DED
_SS_MIX_L, _SS_MIX_R = 0xCA01F9DD, 0x4973F715
_PCG_MULT_HI, _PCG_MULT_LO = 2549297995355413924, 4865540595714422341
_EMULATION_BLOCK = 8192  # replications per pass: keeps the uint64 work arrays in cache


def _uint32_words(n: int) -> list[int]:
    """``SeedSequence``'s little-endian 32-bit words of a non-negative integer."""
    if n == 0:
        return [0]
    out = []
    while n > 0:
        out.append(n & _M32)
        n >>= 32
    return out


class _HashMix:
    """SeedSequence's ``hashmix`` with its running constant (scalar or uint32 arrays)."""

    def __init__(self) -> None:
        self.const = _SS_INIT_A

    def __call__(self, value: Any) -> Any:
        c = self.const
        self.const = (c * _SS_MULT_A) & _M32
        if isinstance(value, np.ndarray):
            v = (value ^ np.uint32(c)) * np.uint32(self.const)
            return v ^ (v >> np.uint32(16))
        v = ((value ^ c) * self.const) & _M32
        return v ^ (v >> 16)


def _mix(x: Any, y: Any) -> Any:
    if isinstance(x, np.ndarray):
        r = np.uint32(_SS_MIX_L) * x - np.uint32(_SS_MIX_R) * y
        return r ^ (r >> np.uint32(16))
    r = (_SS_MIX_L * x - _SS_MIX_R * y) & _M32
    return r ^ (r >> 16)


class _Lcg128:
    """PCG64's 128-bit LCG on (high, low) uint64 arrays, stepped in place.

    ``state <- state * MULT + inc (mod 2^128)``; the 64 x 64 -> 128-bit
    product of the low words is assembled from 32-bit partial products.
    Work arrays are preallocated: the step is memory-bound, and allocating
    ~20 temporaries per step would double its cost.
    """

    def __init__(self, hi: UInt64Array, lo: UInt64Array, inc_hi: UInt64Array,
                 inc_lo: UInt64Array) -> None:
        self.hi, self.lo, self.inc_hi, self.inc_lo = hi, lo, inc_hi, inc_lo
        R = hi.size
        self._buf = [np.empty(R, np.uint64) for _ in range(7)]
        self._carry = np.empty(R, bool)

    def step(self) -> None:
        hi, lo = self.hi, self.lo
        a0, a1, p00, p01, p10, mid, t = self._buf
        m32, s32 = np.uint64(_M32), np.uint64(32)
        np.bitwise_and(lo, m32, out=a0)
        np.right_shift(lo, s32, out=a1)
        np.multiply(a0, np.uint64(_PCG_MULT_LO & _M32), out=p00)
        np.multiply(a0, np.uint64(_PCG_MULT_LO >> 32), out=p01)
        np.multiply(a1, np.uint64(_PCG_MULT_LO & _M32), out=p10)
        # mid = (p00 >> 32) + (p01 & m32) + (p10 & m32): bits 32..95 of lo * MULT_LO
        np.right_shift(p00, s32, out=mid)
        np.bitwise_and(p01, m32, out=t)
        mid += t
        np.bitwise_and(p10, m32, out=t)
        mid += t
        # high word: hi * MULT_LO + lo * MULT_HI + high(lo * MULT_LO)
        np.multiply(hi, np.uint64(_PCG_MULT_LO), out=hi)
        np.multiply(lo, np.uint64(_PCG_MULT_HI), out=t)
        hi += t
        np.multiply(a1, np.uint64(_PCG_MULT_LO >> 32), out=t)
        hi += t
        np.right_shift(p01, s32, out=t)
        hi += t
        np.right_shift(p10, s32, out=t)
        hi += t
        np.right_shift(mid, s32, out=t)
        hi += t
        # low word: (p00 & m32) | (mid << 32), then + inc with carry
        np.bitwise_and(p00, m32, out=lo)
        np.left_shift(mid, s32, out=t)
        lo |= t
        lo += self.inc_lo
        np.less(lo, self.inc_lo, out=self._carry)
        hi += self.inc_hi
        hi += self._carry

    def next_doubles(self, out: NDArray[np.float64]) -> None:
        """Step, then write ``Generator.random()``'s double of the XSL-RR output to ``out``."""
        self.step()
        x, rot, t = self._buf[0], self._buf[1], self._buf[2]
        np.bitwise_xor(self.hi, self.lo, out=x)
        np.right_shift(self.hi, np.uint64(58), out=rot)
        np.right_shift(x, rot, out=t)
        np.subtract(np.uint64(64), rot, out=rot)
        rot &= np.uint64(63)
        np.left_shift(x, rot, out=x)
        x |= t
        x >>= np.uint64(11)
        np.multiply(x, 1.0 / 9007199254740992.0, out=out)


def _emulated_uniforms(seed: int, replications: UInt64Array, stream: int,
                       out: NDArray[np.float64]) -> None:
    """Fill ``out`` (shape (n, R), draw-major) with the first n ``Generator.random()``
    doubles of each replication's stream (indices < 2^32): ``out[j, k]`` is draw j
    of replication ``replications[k]``.
    """
    n, R = out.shape
    if R == 0 or n == 0:
        return
    # Entropy: seed words padded to the pool size (4), then the spawn key (r, stream).
    ent = _uint32_words(seed)
    ent += [0] * (4 - len(ent))
    h = _HashMix()
    mixer = [h(ent[i]) for i in range(4)]
    for s in range(4):
        for d in range(4):
            if s != d:
                mixer[d] = _mix(mixer[d], h(mixer[s]))
    for s in range(4, len(ent)):
        for d in range(4):
            mixer[d] = _mix(mixer[d], h(ent[s]))
    # Everything so far depends on the seed only; the spawn key varies per column.
    pool = [np.full(R, m, dtype=np.uint32) for m in mixer]
    for word in (replications.astype(np.uint32), np.full(R, stream, dtype=np.uint32)):
        for d in range(4):
            pool[d] = _mix(pool[d], h(word))
    # generate_state(4, uint64): 8 words cycling over the pool, viewed little-endian.
    c = _SS_INIT_B
    words = []
    for i in range(8):
        v = pool[i % 4] ^ np.uint32(c)
        c = (c * _SS_MULT_B) & _M32
        v = v * np.uint32(c)
        words.append((v ^ (v >> np.uint32(16))).astype(np.uint64))
    val = [words[2 * j] | (words[2 * j + 1] << np.uint64(32)) for j in range(4)]
    # pcg64_set_seed: initstate = val[0]:val[1], inc = (val[2]:val[3] << 1) | 1;
    # pcg_setseq_128_srandom_r: state = 0; step; state += initstate; step.
    one = np.uint64(1)
    inc_hi = (val[2] << one) | (val[3] >> np.uint64(63))
    inc_lo = (val[3] << one) | one
    lcg = _Lcg128(np.zeros(R, np.uint64), np.zeros(R, np.uint64), inc_hi, inc_lo)
    lcg.step()
    lcg.lo += val[1]
    lcg.hi += val[0]
    lcg.hi += lcg.lo < val[1]
    lcg.step()
    for j in range(n):
        lcg.next_doubles(out[j])


def sensing_uniforms(seed: int, start: int, stop: int, n: int, stream: int = SENSING_STREAM,
                     method: str = "auto") -> NDArray[np.float64]:
    """First ``n`` uniforms of the streams of replications ``start..stop-1``.

    Row ``k`` equals ``replication_streams(seed, start + k, (stream,))[0].random(n)``
    bit for bit.

    Parameters
    ----------
    seed : int
        Root seed, ``>= 0``.
    start, stop : int
        Replication indices.
    n : int
        Uniforms per replication.
    stream : int
        ``SENSING_STREAM`` or ``CHANNEL_STREAM``.
    method : {"auto", "numpy", "emulated"}
        ``"numpy"``: one Generator per replication (the definition);
        ``"emulated"``: the block computation; ``"auto"``: emulated for
        blocks of at least ``max(64, 3 n)`` replications (numpy below) and
        indices below 2^32, checked against numpy on the first row.

    Returns
    -------
    ndarray of float64, shape (stop - start, n)
    """
    R = stop - start
    # The emulation costs ~40 us per draw per block whatever its width (numpy
    # calls), one Generator ~16 us per replication: small blocks go to numpy.
    if method == "numpy" or (method == "auto" and R < max(64, 3 * n)):
        U = np.empty((R, n))
        if n:
            for k in range(R):
                replication_streams(seed, start + k, (stream,))[0].random(out=U[k])
        return U
    if method not in ("auto", "emulated"):
        raise SimulationError("method", method, "must be 'auto', 'numpy' or 'emulated'")
    reps = np.arange(start, stop, dtype=np.int64)
    # Filled draw-major, returned as its transpose: rows are replications.
    UT = np.empty((n, R))
    # Indices >= 2^32 take two spawn-key words: numpy path for them.
    n_small = int(np.searchsorted(reps, 2**32))
    with np.errstate(over="ignore"):
        for a in range(0, n_small, _EMULATION_BLOCK):
            b = min(a + _EMULATION_BLOCK, n_small)
            blk = np.empty((n, b - a))
            _emulated_uniforms(seed, reps[a:b].astype(np.uint64), stream, blk)
            UT[:, a:b] = blk
    for k in range(n_small, R):
        UT[:, k] = replication_streams(seed, int(reps[k]), (stream,))[0].random(n)
    U = UT.T
    if method == "auto":
        ref = replication_streams(seed, start, (stream,))[0].random(n)
        if not np.array_equal(U[0], ref):
            # Never expected (numpy's streams are stable); the definition wins.
            return sensing_uniforms(seed, start, stop, n, stream, method="numpy")
    return U


# --------------------------------------------------------------------------- #
# Chunks
# --------------------------------------------------------------------------- #
@dataclass(frozen=True)
class ChunkResult:
    """Per-replication totals of replications ``start..stop-1`` of one plan.

    Attributes
    ----------
    replication : ndarray of int64, shape (R,)
        Replication indices.
    total_aoi : ndarray of int64, shape (R,)
        Total AoI [slots].
    task_aoi, peak_aoi : ndarray of int64, shape (R, N)
        Total and peak AoI of each task [slots].
    attempted, successful, delivered : ndarray of int64, shape (R,)
        Updates whose sensing completed by T / also succeeded / also
        delivered by T.
    engine : str
        ``"vectorized"`` or ``"des"``.
    traces : tuple of Trace, optional
        One per replication with ``trace=True`` (SimPy only).
    """

    replication: IntArray
    total_aoi: IntArray
    task_aoi: IntArray
    peak_aoi: IntArray
    attempted: IntArray
    successful: IntArray
    delivered: IntArray
    engine: str
    traces: tuple[Trace, ...] | None = field(default=None, repr=False)

    def __len__(self) -> int:
        return int(self.replication.size)

    @classmethod
    def concat(cls, chunks: Sequence[ChunkResult]) -> ChunkResult:
        """Join chunks in replication order (they must share the engine)."""
        if not chunks:
            raise SimulationError("chunks", [], "needs at least one chunk")
        order = sorted(chunks, key=lambda c: int(c.replication[0]) if len(c) else -1)
        traces = None
        if all(c.traces is not None for c in order):
            traces = tuple(t for c in order for t in (c.traces or ()))
        return cls(
            replication=np.concatenate([c.replication for c in order]),
            total_aoi=np.concatenate([c.total_aoi for c in order]),
            task_aoi=np.concatenate([c.task_aoi for c in order]),
            peak_aoi=np.concatenate([c.peak_aoi for c in order]),
            attempted=np.concatenate([c.attempted for c in order]),
            successful=np.concatenate([c.successful for c in order]),
            delivered=np.concatenate([c.delivered for c in order]),
            engine=order[0].engine,
            traces=traces,
        )


def _vectorized_chunk(cp: CompiledPlan, seed: int, start: int, stop: int) -> ChunkResult:
    b = simulate_uniforms(cp, sensing_uniforms(seed, start, stop, cp.n_draws))
    return ChunkResult(np.arange(start, stop, dtype=np.int64), b.total_aoi, b.task_aoi,
                       b.peak_aoi, b.attempted, b.successful, b.delivered, "vectorized")


def _des_chunk(plan: Plan, seed: int, start: int, stop: int, link: str, trace: bool
               ) -> ChunkResult:
    des.check_plan(plan, need_positions=link != "mean")
    tables = des.channel_tables(plan) if link != "mean" else None
    R, N = stop - start, plan.scenario.n_tasks
    total = np.empty(R, dtype=np.int64)
    task = np.empty((R, N), dtype=np.int64)
    peak = np.empty((R, N), dtype=np.int64)
    counts = np.empty((3, R), dtype=np.int64)
    traces: list[Trace] = []
    for k, r in enumerate(range(start, stop)):
        sensing, chan = replication_streams(seed, r)
        res = des.simulate_replication(plan, sensing, chan, link=link, trace=trace,
                                       tables=tables, checked=True)
        total[k], task[k], peak[k] = res.total_aoi, res.task_aoi, res.peak_aoi
        counts[:, k] = (res.attempted, res.successful, res.delivered)
        if res.trace is not None:
            traces.append(res.trace)
    return ChunkResult(np.arange(start, stop, dtype=np.int64), total, task, peak,
                       counts[0], counts[1], counts[2], "des",
                       tuple(traces) if trace else None)


def _run_chunk(payload: Plan | CompiledPlan, seed: int, start: int, stop: int, link: str,
               engine: str, trace: bool) -> ChunkResult:
    if engine == "vectorized":
        cp = payload if isinstance(payload, CompiledPlan) else compile_plan(payload)
        return _vectorized_chunk(cp, seed, start, stop)
    assert not isinstance(payload, CompiledPlan)
    return _des_chunk(payload, seed, start, stop, link, trace)


def simulate_chunk(plan: Plan, seed: int, start: int, stop: int, link: str = "mean",
                   engine: str = "auto", trace: bool = False) -> ChunkResult:
    """Simulate replications ``start..stop-1`` of a plan (the low-level chunk API).

    Parameters
    ----------
    plan : Plan
        Planned (:func:`aoi_des.plan`) or synthetic.
    seed : int
        Root seed, ``>= 0``.
    start, stop : int
        Replication indices ``start <= r < stop``, ``0 <= start <= stop``.
    link : {"mean", "los-nlos", "los-nlos-shadowing"}
        BS link model (see :mod:`aoi_des.des`).
    engine : {"auto", "des", "vectorized"}
        See :func:`resolve_engine`.
    trace : bool
        Keep each replication's :class:`~aoi_des.des.Trace` (SimPy only).

    Returns
    -------
    ChunkResult
        Identical for any split of the index range into chunks.

    Raises
    ------
    SimulationError
        On a bad argument (one line naming it).
    """
    seed = _integer("seed", seed, minimum=0)
    start = _integer("start", start, minimum=0)
    stop = _integer("stop", stop, minimum=start)
    eng = resolve_engine(engine, link, trace)
    return _run_chunk(plan, seed, start, stop, link, eng, bool(trace))


# --------------------------------------------------------------------------- #
# Statistics
# --------------------------------------------------------------------------- #
@dataclass(frozen=True)
class Estimate:
    """Sample mean with its t-based confidence interval.

    Attributes
    ----------
    n : int
        Sample size.
    mean, std : float
        Sample mean and standard deviation (``ddof=1``; NaN when ``n < 2``).
    se : float
        Standard error ``std / sqrt(n)``.
    ci95_low, ci95_high : float
        ``mean -+ t_{0.975, n-1} se``.
    half_width : float
        ``t_{0.975, n-1} se``.
    """

    n: int
    mean: float
    std: float
    se: float
    ci95_low: float
    ci95_high: float
    half_width: float

    @property
    def rel_half_width(self) -> float:
        """``half_width / |mean|`` (inf when the mean is 0)."""
        if self.mean == 0:
            return math.inf if self.half_width != 0 else 0.0
        return abs(self.half_width / self.mean)

    def deviation_se(self, expected: float) -> float:
        """``(mean - expected) / se``; 0 or +-inf when ``se == 0``."""
        diff = self.mean - expected
        if self.se > 0:
            return diff / self.se
        if abs(diff) <= 1e-9 * max(1.0, abs(expected)):
            return 0.0
        return math.copysign(math.inf, diff)


def estimate(values: Any, confidence: float = 0.95) -> Estimate:
    """Mean, standard deviation and t-based CI of a sample.

    Parameters
    ----------
    values : array_like, shape (n,)
        The sample (e.g. per-replication total AoI [slots]).
    confidence : float
        Two-sided level of the interval, in (0, 1).

    Returns
    -------
    Estimate
        Attributes named ``ci95_*`` hold the interval at ``confidence``.
    """
    from scipy import stats

    if not 0.0 < confidence < 1.0:
        raise SimulationError("confidence", confidence, "must be in (0, 1)")
    x = np.asarray(values, dtype=np.float64).reshape(-1)
    n = int(x.size)
    if n == 0:
        nan = math.nan
        return Estimate(0, nan, nan, nan, nan, nan, nan)
    mean = float(np.mean(x))
    if n < 2:
        nan = math.nan
        return Estimate(n, mean, nan, nan, nan, nan, nan)
    std = float(np.std(x, ddof=1))
    se = std / math.sqrt(n)
    hw = float(stats.t.ppf(0.5 + confidence / 2.0, n - 1)) * se
    return Estimate(n, mean, std, se, mean - hw, mean + hw, hw)


def paired_difference(a: Any, b: Any, confidence: float = 0.95) -> Estimate:
    """Estimate of ``E[a - b]`` from paired samples (same replication indices).

    With common random numbers the pairs are positively correlated and the
    interval of the difference is much narrower than that of two
    independent means.

    Parameters
    ----------
    a, b : array_like, shape (n,)
        Paired per-replication values (e.g. total AoI of two policies) [slots].
    """
    xa = np.asarray(a)
    xb = np.asarray(b)
    if xa.shape != xb.shape:
        raise SimulationError("b", xb.shape, f"must have the shape of a, {xa.shape}")
    if xa.dtype.kind in "iu" and xb.dtype.kind in "iu":
        diff = xa.astype(np.int64) - xb.astype(np.int64)  # exact before the float mean
    else:
        diff = xa.astype(float) - xb.astype(float)
    return estimate(diff, confidence)


# --------------------------------------------------------------------------- #
# Results
# --------------------------------------------------------------------------- #
def _json_float(x: float) -> float | None:
    x = float(x)
    return x if math.isfinite(x) else None


@dataclass(frozen=True)
class SimulationResult:
    """Self-describing record of a Monte Carlo run.

    Attributes
    ----------
    replications : pandas.DataFrame
        One row per replication and policy. Columns: ``policy`` (categorical),
        ``replication``, ``total_aoi`` [slots], ``aoi_<task>`` (one per
        task, its total AoI [slots]), ``attempted``, ``successful``,
        ``delivered``, then ``peak_<task>`` (peak AoI of each task [slots]).
    summary : pandas.DataFrame
        One row per policy: ``policy``, ``replications``, ``mean``, ``std``,
        ``ci95_low``, ``ci95_high``, ``half_width``, ``rel_half_width``
        (of the total AoI [slots]), ``expected_exact``, ``expected_approx``
        (analytical, under the mean link), ``dev_exact_se``,
        ``dev_approx_se`` ((mean - expected) / standard error).
    task_summary : pandas.DataFrame
        The same per task: ``policy``, ``task``, ``replications``, ``mean``,
        ``std``, ``ci95_low``, ``ci95_high``, ``half_width``,
        ``expected_exact``, ``expected_approx``, ``dev_exact_se``,
        ``dev_approx_se``.
    paired : pandas.DataFrame
        One row per pair of policies (in the given order, a before b):
        ``policy_a``, ``policy_b``, ``mean_diff`` (mean of a - b [slots]),
        ``ci95_low``, ``ci95_high``, ``replications``.
    plan : dict of str to Plan
        The simulated plans.
    seed : int
        Root seed.
    engine : str
        The engine that ran (``"vectorized"`` or ``"des"``).
    link : str
        Link model.
    traces : dict of str to tuple of Trace, optional
        With ``trace=True``: per policy, one trace per replication.
    runtime_s : float
        Wall time of the simulation, planning excluded [s].
    """

    replications: pd.DataFrame
    summary: pd.DataFrame
    task_summary: pd.DataFrame
    paired: pd.DataFrame
    plan: dict[str, Plan]
    seed: int
    engine: str
    link: str
    traces: dict[str, tuple[Trace, ...]] | None = field(default=None, repr=False)
    runtime_s: float = 0.0

    def to_json_dict(self) -> dict[str, Any]:
        """Plain dict for JSON: per-policy summary, paired differences, seed, engine, link.

        Non-finite numbers (e.g. the CI of a single replication) become None.
        """
        pols = {}
        for row in self.summary.itertuples(index=False):
            pols[str(row.policy)] = {
                "mean": _json_float(row.mean),
                "ci95": [_json_float(row.ci95_low), _json_float(row.ci95_high)],
                "std": _json_float(row.std),
                "replications": int(row.replications),
                "expected_exact": _json_float(row.expected_exact),
                "expected_approx": _json_float(row.expected_approx),
                "dev_exact_se": _json_float(row.dev_exact_se),
                "dev_approx_se": _json_float(row.dev_approx_se),
            }
        paired = [
            {"policy_a": str(r.policy_a), "policy_b": str(r.policy_b),
             "mean_diff": _json_float(r.mean_diff),
             "ci95": [_json_float(r.ci95_low), _json_float(r.ci95_high)],
             "replications": int(r.replications)}
            for r in self.paired.itertuples(index=False)
        ]
        return {"policies": pols, "paired": paired, "seed": int(self.seed),
                "engine": self.engine, "link": self.link, "runtime_s": float(self.runtime_s)}

    def _tables(self) -> dict[str, pd.DataFrame]:
        return {"replications": self.replications, "summary": self.summary,
                "task_summary": self.task_summary, "paired": self.paired}

    def to_csv(self, path: str | Path) -> dict[str, Path]:
        """Write the four tables as ``<path>/<table>.csv`` (``path`` is a folder, created).

        Returns
        -------
        dict of str to Path
            Table name to file written.
        """
        return self._write(path, "csv")

    def to_parquet(self, path: str | Path) -> dict[str, Path]:
        """Write the four tables as ``<path>/<table>.parquet`` (needs pyarrow)."""
        return self._write(path, "parquet")

    def _write(self, path: str | Path, fmt: str) -> dict[str, Path]:
        folder = Path(path)
        folder.mkdir(parents=True, exist_ok=True)
        out = {}
        for name, df in self._tables().items():
            out[name] = folder / f"{name}.{fmt}"
            getattr(df, f"to_{fmt}")(out[name], index=False)
        return out


def _column_names(names: Sequence[str]) -> list[str]:
    # Task names are labels chosen by the user; make them unique column suffixes.
    if len(set(names)) == len(names):
        return list(names)
    return [f"{n}_{i}" for i, n in enumerate(names)]


def _tables(results: dict[str, ChunkResult], plans: dict[str, Plan]
            ) -> tuple[pd.DataFrame, pd.DataFrame, pd.DataFrame, pd.DataFrame]:
    import pandas as pd

    rows, summary, task_rows, paired = [], [], [], []
    policies = pd.CategoricalDtype(list(results))
    for name, res in results.items():
        p = plans[name]
        names = _column_names(p.scenario.task_names)
        # Compact columns (about 80 bytes per replication with N = 5): the
        # AoI totals need int64, the per-task peaks (<= T + A(0)) fit int32
        # and the per-replication update counts int32.
        cols: dict[str, Any] = {
            "policy": pd.Categorical.from_codes(np.full(len(res), list(results).index(name),
                                                        dtype=np.int8), dtype=policies),
            "replication": res.replication, "total_aoi": res.total_aoi}
        for k, tn in enumerate(names):
            cols[f"aoi_{tn}"] = res.task_aoi[:, k]
        cols.update(attempted=res.attempted.astype(np.int32),
                    successful=res.successful.astype(np.int32),
                    delivered=res.delivered.astype(np.int32))
        peak = res.peak_aoi.astype(np.int32) if res.peak_aoi.size and \
            res.peak_aoi.max() < 2**31 else res.peak_aoi
        for k, tn in enumerate(names):
            cols[f"peak_{tn}"] = peak[:, k]
        rows.append(pd.DataFrame(cols, copy=False))
        est = estimate(res.total_aoi)
        ex = float(expected_total_aoi(p, "exact"))
        ap = float(expected_total_aoi(p, "approx"))
        summary.append({
            "policy": name, "replications": est.n, "mean": est.mean, "std": est.std,
            "ci95_low": est.ci95_low, "ci95_high": est.ci95_high,
            "half_width": est.half_width, "rel_half_width": est.rel_half_width,
            "expected_exact": ex, "expected_approx": ap,
            "dev_exact_se": est.deviation_se(ex), "dev_approx_se": est.deviation_se(ap),
        })
        ex_t = np.asarray(expected_total_aoi(p, "exact", per_task=True))
        ap_t = np.asarray(expected_total_aoi(p, "approx", per_task=True))
        for k, tn in enumerate(p.scenario.task_names):
            e = estimate(res.task_aoi[:, k])
            task_rows.append({
                "policy": name, "task": tn, "replications": e.n, "mean": e.mean,
                "std": e.std, "ci95_low": e.ci95_low, "ci95_high": e.ci95_high,
                "half_width": e.half_width, "expected_exact": float(ex_t[k]),
                "expected_approx": float(ap_t[k]), "dev_exact_se": e.deviation_se(ex_t[k]),
                "dev_approx_se": e.deviation_se(ap_t[k]),
            })
    names_list = list(results)
    for i, a in enumerate(names_list):
        for b in names_list[i + 1:]:
            d = paired_difference(results[a].total_aoi, results[b].total_aoi)
            paired.append({"policy_a": a, "policy_b": b, "mean_diff": d.mean,
                           "ci95_low": d.ci95_low, "ci95_high": d.ci95_high,
                           "replications": d.n})
    paired_cols = ["policy_a", "policy_b", "mean_diff", "ci95_low", "ci95_high", "replications"]
    table = rows[0] if len(rows) == 1 else pd.concat(rows, ignore_index=True)
    return (table, pd.DataFrame(summary),
            pd.DataFrame(task_rows), pd.DataFrame(paired, columns=paired_cols))


# --------------------------------------------------------------------------- #
# Runner
# --------------------------------------------------------------------------- #
class _Runner:
    """Runs replication index ranges of several plans, in chunks, keeping totals."""

    def __init__(self, plans: dict[str, Plan], seed: int, link: str, engine: str, n_jobs: int,
                 chunk_size: int | None, trace: bool) -> None:
        import joblib

        self.seed, self.link, self.engine, self.trace = seed, link, engine, trace
        self.n_jobs = n_jobs
        self.workers = int(joblib.effective_n_jobs(n_jobs))
        self.chunk_size = chunk_size
        self.payload: dict[str, Plan | CompiledPlan] = {}
        for name, p in plans.items():
            if engine == "vectorized":
                self.payload[name] = compile_plan(p)
            else:
                des.check_plan(p, need_positions=link != "mean")
                self.payload[name] = p
        self.done = 0
        self.chunks: dict[str, list[ChunkResult]] = {name: [] for name in plans}
        self.seconds_per_replication: float | None = None
        self._parallel: Any = None

    def close(self) -> None:
        if self._parallel is not None:
            self._parallel.__exit__(None, None, None)
            self._parallel = None

    def _serial(self, tasks: list[tuple[str, int, int]]) -> None:
        for name, a, b in tasks:
            self.chunks[name].append(_run_chunk(self.payload[name], self.seed, a, b, self.link,
                                                self.engine, self.trace))

    def run_to(self, n: int) -> None:
        """Run replications ``done..n-1`` of every plan."""
        if n <= self.done:
            return
        P = len(self.payload)
        if self.chunk_size is None and self.seconds_per_replication is None:
            # Pilot chunk, timed; its results are kept.
            stop = min(n, self.done + _PILOT[self.engine])
            t = time.perf_counter()
            self._serial([(name, self.done, stop) for name in self.payload])
            elapsed = time.perf_counter() - t
            self.seconds_per_replication = max(elapsed / ((stop - self.done) * P), 1e-8)
            self.done = stop
            if n <= self.done:
                return
        remaining = n - self.done
        if self.chunk_size is not None:
            size = self.chunk_size
            serial = self.workers == 1
        else:
            spr = float(self.seconds_per_replication or 1e-8)
            lo = max(1, math.ceil(_CHUNK_MIN_S / spr))
            hi = max(lo, math.ceil(_CHUNK_MAX_S / spr))
            balanced = math.ceil(remaining * P / (4 * self.workers))
            size = min(hi, max(lo, balanced))
            serial = self.workers == 1 or remaining * P * spr < _SERIAL_BELOW_S
        tasks = [(name, a, min(a + size, n)) for name in self.payload
                 for a in range(self.done, n, size)]
        if serial:
            self._serial(tasks)
        else:
            import joblib

            if self._parallel is None:
                self._parallel = joblib.Parallel(n_jobs=self.n_jobs, backend="loky")
                self._parallel.__enter__()
            out = self._parallel(
                joblib.delayed(_run_chunk)(self.payload[name], self.seed, a, b, self.link,
                                           self.engine, self.trace) for name, a, b in tasks)
            for (name, _, _), res in zip(tasks, out, strict=True):
                self.chunks[name].append(res)
        self.done = n

    def totals(self, name: str) -> IntArray:
        """Total AoI of replications ``0..done-1`` of one plan, in index order."""
        return np.concatenate([c.total_aoi for c in sorted(self.chunks[name],
                                                           key=lambda c: int(c.replication[0]))])

    def results(self) -> dict[str, ChunkResult]:
        return {name: ChunkResult.concat(ch) for name, ch in self.chunks.items()}


def _resolve_policies(policy: str | Sequence[str], plans: Mapping[str, Plan] | None
                      ) -> list[str]:
    if isinstance(policy, str):
        names = list(POLICIES) if policy == "all" else [policy]
    elif isinstance(policy, Sequence) and policy and all(isinstance(p, str) for p in policy):
        names = list(policy)
    else:
        raise SimulationError("policy", policy, "must be a policy name, a list of names or 'all'")
    if len(set(names)) != len(names):
        raise SimulationError("policy", policy, "lists a policy twice")
    for n in names:
        if n not in POLICIES and (plans is None or n not in plans):
            raise SimulationError("policy", n, f"unknown policy (choose from "
                                               f"{', '.join(POLICIES)}, 'all', or a key of plans)")
    return names


def _next_batch(n: int, worst: float, target: float, max_replications: int) -> int:
    need = math.ceil(n * (worst / target) ** 2) if math.isfinite(worst) else 4 * n
    nxt = max(n + max(10, n // 10), min(math.ceil(1.1 * need), 4 * n))
    return min(max_replications, nxt)


def simulate(
    scenario: Scenario,
    policy: str | Sequence[str] = "dp",
    replications: int = 1000,
    seed: int = 0,
    n_jobs: int = -1,
    engine: str = "auto",
    link: str = "mean",
    target_rel_halfwidth: float | None = None,
    min_replications: int = 100,
    max_replications: int = 100_000,
    chunk_size: int | None = None,
    plans: Mapping[str, Plan] | None = None,
    trace: bool = False,
) -> SimulationResult:
    """Monte Carlo simulation of the total AoI of one or more policies' plans.

    Parameters
    ----------
    scenario : Scenario
        The scenario to plan and simulate.
    policy : str or list of str
        ``"dp"``, ``"greedy"``, ``"random"``, a list of them, ``"all"``
        (``dp, greedy, random``), or keys of ``plans``.
    replications : int
        Number of replications ``>= 1`` (ignored with ``target_rel_halfwidth``).
    seed : int
        Root seed ``>= 0`` of the replication streams (see the module
        docstring); also the seed of the ``random`` policy's plan.
    n_jobs : int
        joblib workers (loky); ``-1``: all cores, ``1``: in-process.
    engine : {"auto", "des", "vectorized"}
        See :func:`resolve_engine`.
    link : {"mean", "los-nlos", "los-nlos-shadowing"}
        BS link model (see :mod:`aoi_des.des`).
    target_rel_halfwidth : float, optional
        Sequential stopping: stop when the 95 % CI half-width of every
        policy's mean total AoI is at most this fraction of ``|mean|``, in
        (0, 1).
    min_replications, max_replications : int
        Bounds of the sequential run, ``2 <= min <= max``.
    chunk_size : int, optional
        Replications per dispatched chunk; default from a timed pilot chunk.
        Results do not depend on it.
    plans : mapping of str to Plan, optional
        Precomputed (or synthetic) plans by policy name, used instead of
        planning; they must belong to ``scenario``.
    trace : bool
        Keep a :class:`~aoi_des.des.Trace` per replication (SimPy engine;
        O(N T) memory each).

    Returns
    -------
    SimulationResult

    Raises
    ------
    SimulationError
        On a bad argument, with one line naming it and its value.
    """
    seed = _integer("seed", seed, minimum=0)
    link = _check_link(link)
    eng = resolve_engine(engine, link, bool(trace))
    sequential = target_rel_halfwidth is not None
    if sequential:
        tr = target_rel_halfwidth
        if isinstance(tr, bool) or not isinstance(tr, numbers.Real) or not 0.0 < float(tr) < 1.0:
            raise SimulationError("target_rel_halfwidth", tr, "must be a number in (0, 1)")
        min_replications = _integer("min_replications", min_replications, minimum=2)
        max_replications = _integer("max_replications", max_replications,
                                    minimum=min_replications)
    else:
        replications = _integer("replications", replications, minimum=1)
    if chunk_size is not None:
        chunk_size = _integer("chunk_size", chunk_size, minimum=1)
    n_jobs = _integer("n_jobs", n_jobs)
    if n_jobs == 0:
        raise SimulationError("n_jobs", n_jobs, "must be a number of workers or -1 (all cores)")
    names = _resolve_policies(policy, plans)
    chosen: dict[str, Plan] = {}
    for name in names:
        if plans is not None and name in plans:
            p = plans[name]
            if p.scenario != scenario:
                raise SimulationError(f"plans[{name!r}]", p.policy,
                                      "was planned for another scenario")
            chosen[name] = p
        else:
            chosen[name] = make_plan(scenario, name, seed=seed if name == "random" else None)

    t_start = time.perf_counter()
    runner = _Runner(chosen, seed, link, eng, n_jobs, chunk_size, bool(trace))
    try:
        if not sequential:
            runner.run_to(replications)
        else:
            assert target_rel_halfwidth is not None
            target = float(target_rel_halfwidth)
            n = min_replications
            while True:
                runner.run_to(n)
                rel = [estimate(runner.totals(name)).rel_half_width for name in chosen]
                worst = max(r if math.isfinite(r) else math.inf for r in rel)
                if worst <= target or n >= max_replications:
                    break
                n = _next_batch(n, worst, target, max_replications)
    finally:
        runner.close()
    results = runner.results()
    runner.chunks.clear()  # the joined arrays replace the chunk lists
    reps, summary, task_summary, paired = _tables(results, chosen)
    traces = {name: r.traces or () for name, r in results.items()} if trace else None
    return SimulationResult(reps, summary, task_summary, paired, chosen, seed, eng, link,
                            traces, time.perf_counter() - t_start)

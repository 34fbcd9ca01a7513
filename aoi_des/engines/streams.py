"""Random streams of the replications: the only code that knows how they are made.

Replication ``r`` of root seed ``s`` has two independent streams::

    sensing = Generator(PCG64(SeedSequence(s, spawn_key=(r, SENSING_STREAM))))
    channel = Generator(PCG64(SeedSequence(s, spawn_key=(r, CHANNEL_STREAM))))

(:func:`replication_streams`, the definition, used by the SimPy engine). A
replication's numbers depend only on ``(s, r)``, never on the order or the
worker that runs it, so results are identical for any number of workers and
any chunking. The sensing outcomes are common random numbers across link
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
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from aoi_des.errors import SimulationError

__all__ = ["CHANNEL_STREAM", "SENSING_STREAM", "replication_streams", "sensing_uniforms"]

SENSING_STREAM = 0
"""Last ``spawn_key`` element of the sensing stream."""

CHANNEL_STREAM = 1
"""Last ``spawn_key`` element of the channel stream."""

UInt64Array = NDArray[np.uint64]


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

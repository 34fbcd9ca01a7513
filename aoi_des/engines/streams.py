"""Random streams of the replications: the only code that knows how they are made.

Sensing: blocks of replications
-------------------------------
Replications are grouped in blocks of :data:`BLOCK_SIZE` (``B`` = 1024)
consecutive indices; block ``b = r // B`` of root seed ``s`` has one stream::

    Generator(PCG64(SeedSequence(s, spawn_key=(b, SENSING_STREAM))))

and the ``i``-th sensing uniform of replication ``r`` is element
``i B + (r mod B)`` of it (:func:`block_uniforms`): the block's stream, read
as an ``(n, B)`` matrix row by row, holds draw ``i`` of its replications in
row ``i``, column ``r mod B``. This column-major layout is what makes the
definition both fast and free of hidden dependencies:

* numpy draws the uniforms of many replications in bulk, ``n B`` doubles per
  ``Generator.random`` call, already draw-major as the vectorized engine
  uses them. The former definition (one SeedSequence per replication) cost
  ~10 us of seeding per replication, 60 times the draws of a paper-scenario
  plan, and was computed by a numpy transcription of SeedSequence and PCG64
  at ~5 times the cost of the draws; a block's seeding is amortized over
  ``B`` replications (0.01 us each).
* the ``i``-th number of a replication does not depend on how many numbers
  are drawn: a plan with more attempts reads further rows, not other
  columns. The sensing outcomes are common random numbers across policies,
  link models and parameter points (same replication index, same
  uniforms), which is what makes paired differences between policies much
  tighter than independent runs.
* a replication's numbers depend only on ``(s, r)``, never on the worker,
  the order of the chunks or where a chunk starts and stops (a chunk not
  aligned to blocks reads the columns it covers of each block).

The SimPy engine draws one replication at a time and a number of uniforms
known only at run time (closed-loop policies add cycles): its
:class:`SensingStream` reads column ``r mod B`` of the block, which is
drawn once (:class:`_Block`, row-extended on demand, a few kept per process)
and shared by the replications of the block and by every policy run on it.

Why ``B = 1024``: the block's seeding (~10 us) is then 0.01 us per
replication, ~6% of the draws of a paper-scenario plan (48 uniforms); a
larger block gains little and makes every block that a chunk touches only
in part (its first and last ones), and every block the SimPy engine reads
for a few replications, cost more draws (``n B``: 0.2 ms for ``n = 48``).

Channel: one stream per replication
-----------------------------------
The channel stream of replication ``r`` is
``Generator(PCG64(SeedSequence(s, spawn_key=(r, CHANNEL_STREAM))))``
(:func:`channel_stream`). Only the SimPy engine reads it (the stochastic
links), one replication at a time, mixing uniforms and normals (numpy's
ziggurat consumes a variable number of raw draws), which a column-major
layout cannot serve; its seeding (~10 us) is small against a stochastic-link
replication (hundreds of us). The ``mean`` link draws no channel number and
its replications build no channel stream.
"""

from __future__ import annotations

import functools
import threading
from collections.abc import Sequence
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

from aoi_des.caches import register_function
from aoi_des.errors import SimulationError

__all__ = ["BLOCK_SIZE", "CHANNEL_STREAM", "SENSING_STREAM", "SensingStream", "UniformStream",
           "block_generator", "block_uniforms", "channel_stream", "fill_blocks",
           "replication_streams", "sensing_stream", "sensing_uniforms", "shared_block_uniforms"]

SENSING_STREAM = 0
"""Last ``spawn_key`` element of the sensing streams (of a block)."""

CHANNEL_STREAM = 1
"""Last ``spawn_key`` element of the channel streams (of a replication)."""

BLOCK_SIZE = 1024
"""Replications per sensing block ``B`` (see the module docstring)."""

#: Rows (draws per replication) a block is first drawn with when the reader
#: does not say how many it needs; it doubles when a reader goes past them.
_FIRST_ROWS = 16
#: Blocks kept per process for the SimPy engine's readers.
_KEPT_BLOCKS = 4


class UniformStream(Protocol):
    """What the SimPy engine needs of a sensing stream: ``random()``, a uniform in [0, 1)."""

    def random(self) -> float: ...


def block_generator(seed: int, block: int) -> np.random.Generator:
    """The stream of sensing block ``block``:
    ``Generator(PCG64(SeedSequence(seed, spawn_key=(block, SENSING_STREAM))))``."""
    ss = np.random.SeedSequence(seed, spawn_key=(block, SENSING_STREAM))
    return np.random.Generator(np.random.PCG64(ss))


def block_uniforms(seed: int, block: int, n: int,
                   out: NDArray[np.float64] | None = None) -> NDArray[np.float64]:
    """The first ``n`` sensing uniforms of the replications of one block, draw-major.

    ``U[i, j]`` is the ``i``-th uniform of replication ``block B + j``
    (element ``i B + j`` of the block's stream).

    Parameters
    ----------
    seed : int
        Root seed, ``>= 0``.
    block : int
        Block index ``r // B``, ``>= 0``.
    n : int
        Uniforms per replication.
    out : ndarray of float64, shape (n, B), C-contiguous, optional
        Filled in place.

    Returns
    -------
    ndarray of float64, shape (n, BLOCK_SIZE)
    """
    if out is None:
        out = np.empty((n, BLOCK_SIZE))
    if out.size:
        block_generator(seed, block).random(out=out)
    return out


def fill_blocks(seed: int, first_block: int, out: NDArray[np.float64]) -> None:
    """``out[k] = block_uniforms(seed, first_block + k, n)`` for an ``out`` of shape (m, n, B)."""
    if out.ndim != 3 or out.shape[2] != BLOCK_SIZE:
        raise SimulationError("out", out.shape, f"must have shape (m, n, {BLOCK_SIZE})")
    if out.shape[1]:
        for k in range(out.shape[0]):
            block_generator(seed, first_block + k).random(out=out[k])


def sensing_uniforms(seed: int, start: int, stop: int, n: int) -> NDArray[np.float64]:
    """First ``n`` sensing uniforms of replications ``start..stop-1``, one row each.

    Row ``k`` equals ``sensing_stream(seed, start + k).random(n)``. The
    array is the transpose of a C-contiguous ``(n, R)`` one (the vectorized
    engine's draw-major layout).

    Returns
    -------
    ndarray of float64, shape (stop - start, n)
    """
    R = stop - start
    UT = np.empty((n, R))
    if R > 0 and n > 0:
        buf = np.empty((n, BLOCK_SIZE))
        for b in range(start // BLOCK_SIZE, (stop - 1) // BLOCK_SIZE + 1):
            a, e = max(start, b * BLOCK_SIZE), min(stop, (b + 1) * BLOCK_SIZE)
            block_uniforms(seed, b, n, buf)
            UT[:, a - start:e - start] = buf[:, a - b * BLOCK_SIZE:e - b * BLOCK_SIZE]
    return UT.T


class _Block:
    """A sensing block drawn row by row as far as its readers need (SimPy engine)."""

    def __init__(self, seed: int, block: int) -> None:
        self._gen = block_generator(seed, block)
        self._lock = threading.Lock()
        self.rows = np.empty((0, BLOCK_SIZE))

    def ensure(self, rows: int) -> None:
        """Draw the block's stream on to at least ``rows`` rows (doubling, so O(log) draws)."""
        if rows <= self.rows.shape[0]:
            return
        # Readers in other threads (a threaded backend) may extend it too:
        # the generator must continue from the rows already kept.
        with self._lock:
            have = self.rows.shape[0]
            if rows > have:
                new = max(rows, 2 * have, _FIRST_ROWS)
                # Rows have..new-1 are elements have B .. new B - 1 of the stream.
                extra = self._gen.random((new - have, BLOCK_SIZE))
                self.rows = np.concatenate([self.rows, extra])


@register_function("engines.streams.blocks", "sensing uniforms of recent replication blocks")
@functools.lru_cache(maxsize=_KEPT_BLOCKS)
def _block(seed: int, block: int) -> _Block:
    # A pure function of (seed, block), so sharing it changes no number.
    return _Block(seed, block)


def shared_block_uniforms(seed: int, block: int, n: int) -> NDArray[np.float64]:
    """``block_uniforms(seed, block, n)`` read from the process's kept copy of the block.

    The block is drawn once (as far as its readers need, :class:`_Block`) and
    shared by its readers: the vectorized engine's chunks that cover a block
    in part (a randomized policy's orders run 50 of its replications each)
    and the SimPy engine's streams. The array is the kept one: read only.

    Returns
    -------
    ndarray of float64, shape (n, BLOCK_SIZE)
    """
    b = _block(int(seed), int(block))
    b.ensure(n)
    return b.rows[:n]


class SensingStream:
    """The sensing stream of one replication: column ``r mod B`` of its block.

    A stand-in for ``numpy.random.Generator`` as far as the engines use it:
    ``random()`` (the next uniform), ``random(size)`` and ``random(out=a)``
    (the next ``size`` / ``a.size`` uniforms).

    Parameters
    ----------
    seed : int
        Root seed, ``>= 0``.
    replication : int
        Replication index, ``>= 0``.
    draws : int
        Uniforms the reader expects to need (a hint: more are drawn on demand).

    Attributes
    ----------
    replication : int
        The replication's index (the engine names it in its errors).
    """

    def __init__(self, seed: int, replication: int, draws: int = 0) -> None:
        self.replication = int(replication)
        self._block = _block(int(seed), int(replication) // BLOCK_SIZE)
        self._column = int(replication) % BLOCK_SIZE
        self._block.ensure(draws)
        self._values: list[float] = self._block.rows[:, self._column].tolist()
        self._next = 0

    def _extend(self, count: int) -> None:
        self._block.ensure(count)
        self._values = self._block.rows[:, self._column].tolist()

    def random(self, size: int | None = None, out: NDArray[np.float64] | None = None) -> Any:
        """The next uniform (a float), or the next ``size`` (or ``out.size``) as an array."""
        i = self._next
        if size is None and out is None:
            self._next = i + 1
            try:
                return self._values[i]
            except IndexError:
                self._extend(i + 1)
                return self._values[i]
        n = int(out.size) if out is not None else int(size)  # type: ignore[arg-type]
        if i + n > len(self._values):
            self._extend(i + n)
        values = np.array(self._values[i:i + n], dtype=np.float64)
        self._next = i + n
        if out is None:
            return values
        out.reshape(-1)[:] = values
        return out


def sensing_stream(seed: int, replication: int, draws: int = 0) -> SensingStream:
    """The sensing stream of one replication (:class:`SensingStream`)."""
    return SensingStream(seed, replication, draws)


def channel_stream(seed: int, replication: int) -> np.random.Generator:
    """The channel stream of one replication:
    ``Generator(PCG64(SeedSequence(seed, spawn_key=(replication, CHANNEL_STREAM))))``."""
    ss = np.random.SeedSequence(seed, spawn_key=(replication, CHANNEL_STREAM))
    return np.random.Generator(np.random.PCG64(ss))


def replication_streams(seed: int, replication: int,
                        streams: Sequence[int] = (SENSING_STREAM, CHANNEL_STREAM)
                        ) -> tuple[Any, ...]:
    """The random streams of one replication, in the order of ``streams``.

    Parameters
    ----------
    seed : int
        Root seed, ``>= 0``.
    replication : int
        Replication index, ``>= 0``.
    streams : sequence of int
        ``SENSING_STREAM`` (a :class:`SensingStream`) and/or ``CHANNEL_STREAM``
        (a ``numpy.random.Generator``); default both.

    Returns
    -------
    tuple
    """
    out: list[Any] = []
    for k in streams:
        if k == SENSING_STREAM:
            out.append(sensing_stream(seed, replication))
        elif k == CHANNEL_STREAM:
            out.append(channel_stream(seed, replication))
        else:
            raise SimulationError("streams", k, f"must be {SENSING_STREAM} (sensing) or "
                                                f"{CHANNEL_STREAM} (channel)")
    return tuple(out)

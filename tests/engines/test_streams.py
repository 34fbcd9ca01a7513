"""Tests of the replication streams (aoi_des.engines.streams): the definition and its emulation.

``replication_streams`` is the definition (numpy's SeedSequence and PCG64);
``sensing_uniforms`` computes the same numbers for a block of replications
at once, and must agree bit for bit over seeds of one to five 32-bit words
and indices across 2^32.
"""

from __future__ import annotations

import numpy as np
import pytest

from aoi_des.engines import streams
from aoi_des.engines.streams import replication_streams, sensing_uniforms


def test_replication_streams_are_the_documented_generators() -> None:
    s, c = replication_streams(42, 17)
    ref_s = np.random.Generator(np.random.PCG64(np.random.SeedSequence(42, spawn_key=(17, 0))))
    ref_c = np.random.Generator(np.random.PCG64(np.random.SeedSequence(42, spawn_key=(17, 1))))
    assert s.random(5).tolist() == ref_s.random(5).tolist()
    assert c.random(5).tolist() == ref_c.random(5).tolist()
    (only,) = replication_streams(42, 17, (streams.CHANNEL_STREAM,))
    assert only.random(3).tolist() == replication_streams(42, 17)[1].random(3).tolist()


@pytest.mark.parametrize("seed", [0, 1, 2**31 - 1, 2**32 + 5, 2**64 + 1, 2**130 + 7])
@pytest.mark.parametrize("stream", [0, 1])
def test_emulated_streams_are_bit_identical_to_numpy(seed: int, stream: int) -> None:
    for start, stop in [(0, 40), (123_456, 123_470), (2**32 - 3, 2**32 + 2)]:
        a = sensing_uniforms(seed, start, stop, 9, stream, method="emulated")
        b = sensing_uniforms(seed, start, stop, 9, stream, method="numpy")
        np.testing.assert_array_equal(a, b)
        np.testing.assert_array_equal(sensing_uniforms(seed, start, stop, 9, stream), b)


def test_emulated_streams_across_blocks() -> None:
    n = streams._EMULATION_BLOCK + 5   # crosses a block boundary
    a = sensing_uniforms(7, 3, 3 + n, 3, method="emulated")
    for k in (0, n // 2, streams._EMULATION_BLOCK - 1, streams._EMULATION_BLOCK, n - 1):
        ref = replication_streams(7, 3 + k)[0].random(3)
        np.testing.assert_array_equal(a[k], ref)

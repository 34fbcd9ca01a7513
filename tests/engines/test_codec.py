"""Stored payloads (aoi_des.engines.codec): what is decoded is what was planned."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from aoi_des.config.scenario import load_scenario
from aoi_des.engines.chunk import payload, run_chunk
from aoi_des.engines.codec import decode_payload, encode_payload
from aoi_des.engines.records import OrderInfo
from aoi_des.engines.vectorized import CompiledPlan
from aoi_des.errors import SimulationError
from aoi_des.planning.policies import plan
from aoi_des.planning.schedule import Cycle


def _same(a: object, b: object, where: str) -> None:
    if isinstance(a, tuple):
        assert isinstance(b, tuple) and len(a) == len(b), where
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            _same(x, y, f"{where}[{i}]")
    elif isinstance(a, np.ndarray):
        assert isinstance(b, np.ndarray) and a.dtype == b.dtype, where
        np.testing.assert_array_equal(a, b, err_msg=where)
    elif dataclasses.is_dataclass(a):
        assert type(a) is type(b), where
        for f in dataclasses.fields(a):
            if f.name != "scenario":
                _same(getattr(a, f.name), getattr(b, f.name), f"{where}.{f.name}")
    else:
        assert a == b and type(a) is type(b), (where, a, b)


@pytest.fixture(scope="module")
def paper_plan():
    sc = load_scenario("paper")
    return sc, plan(sc, "dp")


def test_compiled_plan_round_trip_is_exact(paper_plan):
    _, p = paper_plan
    cp = payload(p, "vectorized", "mean")
    back, info = decode_payload(encode_payload(cp))
    assert isinstance(back, CompiledPlan) and info is None
    _same(cp, back, "compiled")
    # and it runs to the same replications
    a = run_chunk(cp, 7, 0, 200, "mean", "vectorized")
    b = run_chunk(back, 7, 0, 200, "mean", "vectorized")
    np.testing.assert_array_equal(a.total_aoi, b.total_aoi)


def test_plan_round_trip_keeps_every_cycle_field(paper_plan):
    sc, p = paper_plan
    back, _ = decode_payload(encode_payload(p), sc)
    assert back.scenario is sc
    _same(p, back, "plan")
    assert [type(c) for c in back.cycles] == [Cycle] * len(p)


def test_empty_plan_round_trips():
    sc = load_scenario("paper", overrides={"timing.horizon_slots": 5})
    p = plan(sc, "greedy")
    assert len(p) == 0
    back, _ = decode_payload(encode_payload(p), sc)
    _same(p, back, "empty plan")


def test_order_info_travels_with_the_payload(paper_plan):
    _, p = paper_plan
    info = OrderInfo(3, (0, 2, 1), 1.5e9, 1.6e9, (1.0, 2.0, 3.0), (1.1, 2.1, 3.1), 1.2e9,
                     (0.5, 0.6, 0.1), None)
    _, back = decode_payload(encode_payload(payload(p, "vectorized", "mean"), info))
    assert back == info


def test_a_stored_plan_needs_its_scenario(paper_plan):
    _, p = paper_plan
    with pytest.raises(SimulationError, match="scenario"):
        decode_payload(encode_payload(p))


def test_foreign_bytes_are_refused_with_the_field():
    with pytest.raises(SimulationError, match="payload"):
        decode_payload(b"not a payload")


def _npz_payload(p) -> bytes:
    """``p`` as a store written before the present format holds it: an ``.npz``."""
    import io
    import json

    from aoi_des.engines import codec
    arrays: dict[str, np.ndarray] = {}
    meta = {"version": codec._VERSION, "kind": "plan",
            "fields": codec._plan_parts(p, arrays), "info": None}
    arrays["header"] = np.frombuffer(json.dumps(meta).encode(), dtype=np.uint8)
    buf = io.BytesIO()
    np.savez_compressed(buf, **arrays)
    return buf.getvalue()


def test_payloads_of_earlier_stores_still_decode(paper_plan):
    sc, p = paper_plan
    old = _npz_payload(p)
    assert old[:2] == b"PK"  # a zip archive
    back, _ = decode_payload(old, sc)
    _same(p, back, "plan from an .npz")
    _same(decode_payload(encode_payload(p), sc)[0], back, "both formats")


def test_a_payload_naming_an_object_array_is_refused(paper_plan):
    import json
    import zlib

    from aoi_des.engines import codec
    _, p = paper_plan
    good = encode_payload(payload(p, "vectorized", "mean"))
    body = zlib.decompress(good[len(codec._MAGIC):])
    n = int.from_bytes(body[:8], "little")
    head = json.loads(body[8:8 + n])
    head["arrays"][0][1] = "|O"
    forged = json.dumps(head).encode()
    data = codec._MAGIC + zlib.compress(len(forged).to_bytes(8, "little") + forged
                                        + body[8 + n:])
    with pytest.raises(SimulationError, match="payload"):
        decode_payload(data)
    with pytest.raises(SimulationError, match="payload"):
        decode_payload(good[:-5])  # truncated

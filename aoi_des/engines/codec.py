"""Payloads as bytes: what a campaign store keeps of a planned point, so a resume does not plan.

A campaign plans every (point, policy) once; the store keeps the payload the
workers run (:func:`aoi_des.engines.chunk.payload`): for the vectorized
engine the :class:`~aoi_des.engines.vectorized.CompiledPlan` (a few kB), for
the SimPy engine the :class:`~aoi_des.planning.schedule.Plan` with its
cycles' trajectories. An order of a randomized policy is stored with its
:class:`~aoi_des.engines.records.OrderInfo`.

The format is a JSON header (the scalar fields, and each array's name,
dtype, shape and place) followed by the arrays' raw bytes, the whole
compressed with zlib at level 1 behind a magic line. Only numeric and
boolean dtypes are read back, so a store file can never run code. A
campaign writes one payload per order of a randomized policy: this takes
about a tenth of the time of numpy's ``.npz`` (a zip archive of ``.npy``
files, deflated at level 6), in a fifth of the bytes. Payloads in ``.npz``,
as stores before this format hold them, are read as before (numpy's
loader, ``allow_pickle`` off). The codec follows the dataclasses' fields, so a field
added to a payload class is carried without a change here; a header that
does not name the payload's fields exactly (a store of another code
version) is refused with :class:`~aoi_des.errors.SimulationError`.
"""

from __future__ import annotations

import dataclasses
import io
import json
import zlib
from typing import Any

import numpy as np

from aoi_des.config.scenario import Scenario
from aoi_des.engines.records import OrderInfo
from aoi_des.engines.vectorized import CompiledPlan
from aoi_des.errors import SimulationError
from aoi_des.planning.schedule import Cycle, Plan

__all__ = ["decode_payload", "encode_payload"]

_VERSION = 1
#: The first bytes of a payload in this format (a ``.npz`` starts with ``PK``).
_MAGIC = b"aoi-des payload 2\n"
#: The dtype kinds an array may have: booleans, integers, floats (never objects).
_KINDS = "biuf"


def _fields(cls: type) -> list[str]:
    return [f.name for f in dataclasses.fields(cls)]


def _compiled_parts(cp: CompiledPlan, arrays: dict[str, np.ndarray]) -> dict[str, Any]:
    header: dict[str, Any] = {}
    for name in _fields(CompiledPlan):
        v = getattr(cp, name)
        if isinstance(v, np.ndarray):
            arrays[f"cp.{name}"] = v
        elif isinstance(v, tuple):  # a tuple of arrays (task_cycles)
            arrays[f"cp.{name}.lengths"] = np.array([len(a) for a in v], dtype=np.int64)
            arrays[f"cp.{name}.data"] = (np.concatenate(v) if v else np.zeros(0, dtype=np.int64))
        else:
            header[name] = v
    return header


def _compiled_from(header: dict[str, Any], z: Any) -> CompiledPlan:
    kw: dict[str, Any] = {}
    for f in dataclasses.fields(CompiledPlan):
        if f.name in header:
            kw[f.name] = header[f.name]
        elif f"cp.{f.name}" in z:
            kw[f.name] = z[f"cp.{f.name}"]
        else:
            lengths, data = z[f"cp.{f.name}.lengths"], z[f"cp.{f.name}.data"]
            kw[f.name] = tuple(np.split(data, np.cumsum(lengths)[:-1])) if len(lengths) else ()
    return CompiledPlan(**kw)


# Cycle fields that are arrays of one length per cycle (concatenated, with offsets).
_CYCLE_ARRAYS = ("positions_m", "tx_slots", "tx_snr_db", "tx_bits")


def _plan_parts(p: Plan, arrays: dict[str, np.ndarray], prefix: str = "") -> dict[str, Any]:
    # A fleet's plan under contention carries its dedicated plan: stored the
    # same way, its arrays under the prefix "dedicated.", its header nested.
    header = {name: getattr(p, name) for name in _fields(Plan)
              if name not in ("scenario", "cycles", "dedicated")}
    header["assumed_delivery_slots"] = list(p.assumed_delivery_slots)
    for name in ("uavs", "draw_starts"):
        header[name] = list(header[name])
    for name in _fields(Cycle):
        values = [getattr(c, name) for c in p.cycles]
        if name in _CYCLE_ARRAYS:
            arrays[f"{prefix}cycle.{name}.lengths"] = np.array([len(v) for v in values],
                                                               dtype=np.int64)
            arrays[f"{prefix}cycle.{name}.data"] = (
                np.concatenate(values) if values
                else np.zeros((0, 3) if name == "positions_m" else 0))
        else:
            arrays[f"{prefix}cycle.{name}"] = np.asarray(values)
    header["n_cycles"] = len(p.cycles)
    header["dedicated"] = (None if p.dedicated is None
                           else _plan_parts(p.dedicated, arrays, prefix + "dedicated."))
    return header


def _plan_from(header: dict[str, Any], z: Any, scenario: Scenario, prefix: str = "") -> Plan:
    n = int(header.pop("n_cycles"))
    columns: dict[str, list[Any]] = {}
    for name in _fields(Cycle):
        if name in _CYCLE_ARRAYS:
            lengths, data = z[f"{prefix}cycle.{name}.lengths"], z[f"{prefix}cycle.{name}.data"]
            columns[name] = np.split(data, np.cumsum(lengths)[:-1]) if n else []
        else:
            columns[name] = z[f"{prefix}cycle.{name}"].tolist()
    cycles = tuple(Cycle(**{name: columns[name][i] for name in columns}) for i in range(n))
    # A plan stored before fleets existed has no fleet fields: one UAV.
    for name in ("assumed_delivery_slots", "uavs", "draw_starts"):
        header[name] = tuple(int(x) for x in header.get(name, ()))
    header.setdefault("n_draws", None)
    sub = header.pop("dedicated", None)
    dedicated = None if sub is None else _plan_from(dict(sub), z, scenario, prefix + "dedicated.")
    return Plan(scenario=scenario, cycles=cycles, dedicated=dedicated, **header)


def encode_payload(work: Plan | CompiledPlan, info: OrderInfo | None = None) -> bytes:
    """A payload (and an order's figures) as bytes (:func:`decode_payload` inverts it).

    Parameters
    ----------
    work : Plan or CompiledPlan
        What :func:`aoi_des.engines.chunk.payload` made of a plan. A
        ``Plan`` is stored without its scenario (the campaign rebuilds it).
    info : OrderInfo, optional
        The figures of an order of a randomized policy.

    Returns
    -------
    bytes
    """
    arrays: dict[str, np.ndarray] = {}
    if isinstance(work, CompiledPlan):
        kind, header = "compiled", _compiled_parts(work, arrays)
    elif isinstance(work, Plan):
        kind, header = "plan", _plan_parts(work, arrays)
    else:
        raise SimulationError("payload", type(work).__name__, "cannot be stored")
    meta = {"version": _VERSION, "kind": kind, "fields": header,
            "info": None if info is None else info.record()}
    return _pack(meta, arrays)


def _pack(meta: dict[str, Any], arrays: dict[str, np.ndarray]) -> bytes:
    """``meta`` and ``arrays`` in this module's format: magic, then zlib of header and bytes."""
    table, parts, offset = [], [], 0
    for name, a in arrays.items():
        a = np.ascontiguousarray(a)
        if a.dtype.kind not in _KINDS:
            raise SimulationError("payload", f"{name}: {a.dtype}", "holds no numbers")
        table.append([name, a.dtype.str, list(a.shape), offset, a.nbytes])
        parts.append(a.tobytes())
        offset += a.nbytes
    head = json.dumps({"meta": meta, "arrays": table}).encode()
    body = b"".join([len(head).to_bytes(8, "little"), head, *parts])
    return _MAGIC + zlib.compress(body, 1)


def _unpack(data: bytes) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """What :func:`_pack` wrote (raises ValueError, KeyError or TypeError on other bytes)."""
    body = zlib.decompress(data[len(_MAGIC):])
    n = int.from_bytes(body[:8], "little")
    head = json.loads(body[8:8 + n].decode())
    start, arrays = 8 + n, {}
    for name, dtype, shape, offset, nbytes in head["arrays"]:
        dt = np.dtype(dtype)
        if dt.kind not in _KINDS:
            raise ValueError(f"array {name} has dtype {dtype}")
        raw = body[start + offset:start + offset + nbytes]
        arrays[name] = np.frombuffer(raw, dtype=dt).reshape(shape).copy()
    return head["meta"], arrays


def decode_payload(data: bytes, scenario: Scenario | None = None
                   ) -> tuple[Plan | CompiledPlan, OrderInfo | None]:
    """The payload and order figures that :func:`encode_payload` wrote.

    Parameters
    ----------
    data : bytes
    scenario : Scenario, optional
        The point's scenario; needed for a stored ``Plan``.

    Raises
    ------
    SimulationError
        Field ``payload``: bytes of another format or code version.
    """
    try:
        if data.startswith(_MAGIC):
            meta, z = _unpack(data)
            work = _work_from(meta, z, scenario)
        else:  # an .npz, as earlier stores hold
            with np.load(io.BytesIO(data), allow_pickle=False) as npz:
                meta = json.loads(bytes(npz["header"]).decode())
                work = _work_from(meta, npz, scenario)
    except SimulationError:
        raise
    except (OSError, ValueError, KeyError, TypeError, zlib.error) as e:
        raise SimulationError("payload", f"{len(data)} bytes",
                              f"is not a stored payload of this version ({e})") from None
    info = meta.get("info")
    return work, None if info is None else OrderInfo.from_record(info)


def _work_from(meta: dict[str, Any], z: Any, scenario: Scenario | None) -> Plan | CompiledPlan:
    """The payload of a decoded header and its arrays (``z``: a mapping of name to array)."""
    if meta.get("version") != _VERSION:
        raise SimulationError("payload", meta.get("version"), f"is not payload format {_VERSION}")
    header = dict(meta["fields"])
    if meta["kind"] == "compiled":
        return _compiled_from(header, z)
    if scenario is None:
        raise SimulationError("scenario", None, "a stored plan needs its scenario")
    return _plan_from(header, z, scenario)

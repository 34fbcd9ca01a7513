"""Writing result tables with the metadata that makes them reproducible.

Every file of results that aoi-des writes carries a metadata record: what
produced it (package and library versions, creation time), from which
scenario (its name, source, overrides, digest and the resolved scenario
itself) or campaign, with which seed, engine and link model. Where the
format has room for it the record travels inside the file (Parquet schema
metadata under the key ``aoi_des``, a ``metadata`` member in JSON, a text
chunk in PNG figures); a CSV file gets a JSON sidecar ``<name>.meta.json``
next to it.

This is the output half of the package's I/O: nothing else in the
experiment layer writes files except the campaign store.
"""

from __future__ import annotations

import datetime as _dt
import json
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from aoi_des.config.scenario import Scenario
from aoi_des.errors import SimulationError
from aoi_des.experiments.versions import library_versions

__all__ = ["METADATA_KEY", "jsonable", "read_metadata", "run_metadata", "scenario_metadata",
           "sidecar_path", "write_json", "write_table"]

METADATA_KEY = "aoi_des"
"""Key of the metadata record in Parquet schema metadata and PNG text chunks."""


def now() -> str:
    """UTC time, ISO 8601 with milliseconds."""
    return _dt.datetime.now(_dt.UTC).isoformat(timespec="milliseconds")


def jsonable(x: Any) -> Any:
    """``x`` with numpy scalars and arrays as Python values; NaN and inf become None."""
    if isinstance(x, Mapping):
        return {str(k): jsonable(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return jsonable(x.tolist())
    if isinstance(x, np.bool_):
        return bool(x)
    if isinstance(x, np.integer):
        return int(x)
    if isinstance(x, float | np.floating):
        v = float(x)
        return v if math.isfinite(v) else None
    if isinstance(x, Path):
        return str(x)
    return x


def scenario_metadata(scenario: Scenario) -> dict[str, Any]:
    """Name, source, overrides, digest and the resolved scenario (the file's layout)."""
    return {"name": scenario.name, "source": scenario.source,
            "overrides": {str(k): v for k, v in scenario.overrides},
            "digest": scenario.digest(), "resolved": scenario.to_dict()}


def run_metadata(scenario: Scenario | None = None, **fields: Any) -> dict[str, Any]:
    """The metadata record of a result: versions, time, scenario and the given fields.

    Parameters
    ----------
    scenario : Scenario, optional
        The scenario the results belong to.
    **fields
        Anything else that identifies the run: ``seed``, ``engine``,
        ``link``, ``policies``, ``replications`` (the rule), ``campaign``, ...
    """
    meta: dict[str, Any] = {"producer": "aoi-des", "versions": library_versions(),
                            "created_at": now()}
    if scenario is not None:
        meta["scenario"] = scenario_metadata(scenario)
    meta.update(fields)
    return jsonable(meta)


def sidecar_path(path: str | Path) -> Path:
    """``<file>.meta.json`` next to a CSV file."""
    p = Path(path)
    return p.with_name(p.name + ".meta.json")


def _parent(path: Path, argument: str) -> None:
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise SimulationError(argument, str(path), f"cannot create its folder "
                              f"({e.strerror})") from None


def write_json(obj: Any, path: str | Path, argument: str = "path") -> Path:
    """Write ``obj`` as indented JSON (numpy values converted, NaN as null)."""
    p = Path(path)
    _parent(p, argument)
    try:
        p.write_text(json.dumps(jsonable(obj), indent=2) + "\n")
    except OSError as e:
        raise SimulationError(argument, str(p), f"cannot be written ({e.strerror})") from None
    return p


def write_table(df: pd.DataFrame, path: str | Path, metadata: Mapping[str, Any],
                argument: str = "path", fmt: str | None = None) -> list[Path]:
    """Write a table as CSV (with a JSON sidecar) or Parquet (metadata inside).

    Parameters
    ----------
    df : DataFrame
    path : str or Path
        ``*.csv`` or ``*.parquet``.
    metadata : mapping
        The record (:func:`run_metadata`), plus ``table`` naming the table.
    argument : str
        Name of the caller's parameter that gave the path (for errors).
    fmt : {"csv", "parquet"}, optional
        The format; default from the suffix of ``path``.

    Returns
    -------
    list of Path
        The files written.
    """
    p = Path(path)
    suffix = f".{fmt}" if fmt is not None else p.suffix.lower()
    if suffix not in (".csv", ".parquet"):
        raise SimulationError(argument, str(p), "use a .csv or .parquet file name")
    _parent(p, argument)
    try:
        if suffix == ".csv":
            df.to_csv(p, index=False)
            side = write_json(metadata, sidecar_path(p), argument)
            return [p, side]
        _write_parquet(df, p, metadata, argument)
    except OSError as e:
        raise SimulationError(argument, str(p), f"cannot be written ({e.strerror})") from None
    return [p]


def _write_parquet(df: pd.DataFrame, path: Path, metadata: Mapping[str, Any],
                   argument: str) -> None:
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        raise SimulationError(argument, str(path), "Parquet needs pyarrow: pip install "
                              "'aoi-des[parquet]'") from None
    table = pa.Table.from_pandas(df, preserve_index=False)
    meta = dict(table.schema.metadata or {})
    meta[METADATA_KEY.encode()] = json.dumps(jsonable(dict(metadata))).encode()
    pq.write_table(table.replace_schema_metadata(meta), path)


def read_metadata(path: str | Path) -> dict[str, Any]:
    """The metadata record of a file written by :func:`write_table` or :func:`write_json`."""
    p = Path(path)
    if p.suffix.lower() == ".parquet":
        import pyarrow.parquet as pq

        raw = pq.read_schema(p).metadata or {}
        return dict(json.loads(raw[METADATA_KEY.encode()]))
    if p.suffix.lower() == ".json":
        return dict(json.loads(p.read_text()).get("metadata", {}))
    return dict(json.loads(sidecar_path(p).read_text()))

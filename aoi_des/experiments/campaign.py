"""Campaign definitions: a base scenario, a grid of parameter points, policies.

A campaign file (TOML, bundled next to the scenarios in ``scenarios/``)
describes a simulation study: which scenario to start from, which scenario
keys to vary, which policies to compare, which link model to simulate, how
many replications to run and the root seed. :func:`load_campaign` parses and
validates it and expands the grid into :class:`Point` objects; the runner
(:mod:`aoi_des.runner`) executes it into a store (:mod:`aoi_des.store`).

File format
-----------
::

    name = "fig1_total_time"          # optional (default: the file name)
    description = "..."               # optional
    scenario = "paper"                # bundled name, or a path (relative to this file)
    policies = ["dp", "greedy", "random"]
    link = "mean"                     # mean | los-nlos | los-nlos-shadowing
    engine = "auto"                   # optional: auto | vectorized | des (Monte Carlo engine)
    seed = 20240601                   # root seed (int >= 0)

    [overrides]                       # optional: applied at every point
    "timing.horizon_slots" = 6000     # dotted keys, quoted ...
    sensing.p_th = 0.99               # ... or unquoted (TOML nests them; same thing)

    [grid]                            # Cartesian product, last key varies fastest
    "timing.horizon_slots" = [10000, 20000]                        # a list of values
    "radio.snr_threshold_db" = {start = 10, stop = 40, num = 4}    # linspace, both ends
    "radio.tx_power_dbm" = {start = 10, stop = 30, step = 5}       # arange, stop included
    "sensing.xi_per_m" = {start = 1e-3, stop = 1e-1, num = 5, scale = "log"}
    "sensing.p_th" = {start = 0.9, stop = 0.9999, num = 7, scale = "log1m"}

    [[points]]                        # optional explicit extra points
    "sensing.p_th" = 0.5              # grid keys not given take the base value

    [replications]                    # either a fixed count ...
    count = 1000
    # ... or sequential stopping on the total AoI of each (point, policy):
    # relative_half_width = 0.005, min = 200, max = 20000, batch = 200,
    # confidence = 0.95

``scale = "log1m"`` spaces the values evenly in ``log10(1 - x)``: the
example gives ``1 - 10**[-1, -1.5, ..., -4]`` = 0.9, 0.968..., 0.99, ...,
0.9999, the natural axis of a success-probability threshold (Fig. 6 of the
paper). Unknown keys anywhere are rejected with the closest valid key
suggested; grid keys are checked against the scenario schema before
anything runs; values are checked per point (a point whose scenario does not
validate is recorded as failed, the others still run).

Replication r of every point and policy uses the random streams of
``(seed, r)`` (common random numbers): differences between policies and
between neighbouring points are paired. The ``random`` policy's task order
is drawn from the same root seed (the same order generator at every point).
"""

from __future__ import annotations

import copy
import dataclasses
import difflib
import hashlib
import itertools
import json
import math
import typing
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from aoi_des.errors import AoiDesError, UnknownKeyError
from aoi_des.experiments.montecarlo import ENGINES, LINK_MODELS, resolve_engine
from aoi_des.config.scenario import SECTIONS, Scenario

LINKS = LINK_MODELS
SCALES = ("linear", "log", "log1m")
TOP_KEYS = ("name", "description", "scenario", "overrides", "grid", "points", "policies",
            "link", "engine", "seed", "replications")
RANGE_KEYS = ("start", "stop", "num", "step", "scale")
REPLICATION_KEYS = ("count", "relative_half_width", "min", "max", "batch", "confidence")
#: Version of the definition layout hashed into stores (bump when its meaning changes).
DEFINITION_VERSION = 1


class CampaignError(AoiDesError, ValueError):
    """A campaign file is invalid (one line naming the key and the problem)."""


# ---------------------------------------------------------------------------
# schema helpers
# ---------------------------------------------------------------------------
def scenario_keys() -> dict[str, type]:
    """Dotted scenario keys that a grid or an override may set, with their types."""
    out: dict[str, type] = {}
    for sec, cls in SECTIONS.items():
        hints = typing.get_type_hints(cls)
        for f in dataclasses.fields(cls):
            out[f"{sec}.{f.name}"] = hints[f.name]
    return out


def _unknown(where: str, key: str, valid: Sequence[str]) -> UnknownKeyError:
    hint = difflib.get_close_matches(key, list(valid), n=1, cutoff=0.5)
    fld = f"{where}.{key}" if where else key
    sugg = (f"{where}.{hint[0]}" if where else hint[0]) if hint else None
    return UnknownKeyError(fld, sugg, list(valid))


def _check_keys(where: str, table: Mapping[str, Any], valid: Sequence[str]) -> None:
    for k in table:
        if k not in valid:
            raise _unknown(where, str(k), valid)


def _flatten_scenario_keys(where: str, table: Any, allow_top: bool = False) -> dict[str, Any]:
    """Flatten ``{"sensing": {"p_th": x}}`` and ``{"sensing.p_th": x}`` to dotted keys.

    Keys are checked against the scenario schema (``section.field``; with
    ``allow_top`` also the whole ``tasks`` list, ``name`` and ``description``).
    """
    if not isinstance(table, Mapping):
        raise CampaignError(f"{where}: must be a table of scenario keys, e.g. "
                            f"\"sensing.p_th\" = ...")
    keys = scenario_keys()
    top = ("tasks", "name", "description") if allow_top else ()
    valid = [*keys, *top]
    out: dict[str, Any] = {}
    for k, v in table.items():
        k = str(k)
        if k in top:
            out[k] = v
            continue
        if "." not in k and k in SECTIONS:
            if not isinstance(v, Mapping):
                raise CampaignError(f"{where}.{k}: must be a table of {k} keys")
            fields = [f.name for f in dataclasses.fields(SECTIONS[k])]
            for kk, vv in v.items():
                if str(kk) not in fields:
                    raise _unknown(f"{where}.{k}", str(kk), fields)
                out[f"{k}.{kk}"] = vv
            continue
        if k not in keys:
            raise _unknown(where, k, valid)
        out[k] = v
    return out


def _is_number(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool)


def _clean(v: float, tp: type) -> Any:
    """A float from a range as a plain value of the field's type (12 significant digits)."""
    if tp is int:
        return round(v)
    return float(f"{v:.12g}")


def expand_values(where: str, spec: Any, tp: type) -> list[Any]:
    """Expand one grid entry: a list of values or a range table.

    Range tables
    ------------
    ``{start, stop, num}``
        ``num`` values from ``start`` to ``stop`` inclusive, evenly spaced
        (``scale = "linear"``, the default), geometrically (``"log"``,
        both ends > 0), or evenly in ``log10(1 - x)`` (``"log1m"``, both
        ends < 1: thresholds approaching 1).
    ``{start, stop, step}``
        ``start, start + step, ...`` up to ``stop`` included (linear only).

    Integer fields get rounded values. Values are not checked against the
    scenario here (that happens per point).
    """
    if isinstance(spec, list):
        if not spec:
            raise CampaignError(f"{where}: empty list (the grid would have no points)")
        vals = list(spec)
    elif isinstance(spec, Mapping):
        _check_keys(where, spec, RANGE_KEYS)
        for k in ("start", "stop"):
            if k not in spec:
                raise CampaignError(f"{where}: a range needs 'start' and 'stop' "
                                    f"(and 'num' or 'step')")
            if not _is_number(spec[k]) or not math.isfinite(spec[k]):
                raise CampaignError(f"{where}.{k} = {spec[k]!r}: must be a finite number")
        start, stop = float(spec["start"]), float(spec["stop"])
        scale = spec.get("scale", "linear")
        if scale not in SCALES:
            hint = difflib.get_close_matches(str(scale), SCALES, n=1)
            raise CampaignError(f"{where}.scale = {scale!r}: must be one of {', '.join(SCALES)}"
                                + (f"; did you mean {hint[0]!r}?" if hint else ""))
        if ("num" in spec) == ("step" in spec):
            raise CampaignError(f"{where}: give exactly one of 'num' and 'step'")
        if "num" in spec:
            num = spec["num"]
            if isinstance(num, bool) or not isinstance(num, int) or num < 1:
                raise CampaignError(f"{where}.num = {num!r}: must be an integer >= 1")
            if num == 1 and start != stop:
                raise CampaignError(f"{where}.num = 1: needs start == stop")
            if scale == "linear":
                arr = np.linspace(start, stop, num)
            elif scale == "log":
                if start <= 0 or stop <= 0:
                    raise CampaignError(f"{where}: scale = 'log' needs start and stop > 0")
                arr = np.geomspace(start, stop, num)
            else:
                if start >= 1 or stop >= 1:
                    raise CampaignError(f"{where}: scale = 'log1m' (even in log10(1 - x)) "
                                        "needs start and stop < 1")
                arr = 1.0 - np.geomspace(1.0 - start, 1.0 - stop, num)
        else:
            step = spec["step"]
            if not _is_number(step) or not math.isfinite(step) or step == 0:
                raise CampaignError(f"{where}.step = {step!r}: must be a non-zero number")
            if scale != "linear":
                raise CampaignError(f"{where}: 'step' works with scale = 'linear' only "
                                    "(use 'num' for log scales)")
            n = math.floor((stop - start) / step + 1e-9) + 1
            if n < 1:
                raise CampaignError(f"{where}: step {step} never goes from {start} to {stop}")
            if n > 100_000:
                raise CampaignError(f"{where}: {n} values; use a coarser step")
            arr = start + step * np.arange(n)
        vals = [_clean(float(x), tp) if tp in (int, float) else float(x) for x in arr]
    else:
        raise CampaignError(f"{where} = {spec!r}: must be a list of values or a range table "
                            "{start, stop, num | step, scale}")
    seen: list[Any] = []
    for v in vals:
        if v in seen:
            raise CampaignError(f"{where}: value {v!r} appears twice"
                                + (" (after rounding to an integer)" if tp is int else ""))
        seen.append(v)
    return vals


# ---------------------------------------------------------------------------
# data objects
# ---------------------------------------------------------------------------
@dataclass(frozen=True)
class Replications:
    """How many replications each (point, policy) gets.

    Either a fixed ``count``, or sequential stopping: batches of replications
    in index order until the ``confidence`` CI half-width of the mean total
    AoI is at most ``relative_half_width`` times its absolute value, with at
    least ``min`` and at most ``max`` replications. The rule is checked at
    checkpoints ``min, c_1, c_2, ...``: after a checkpoint c that fails, the
    next is the projected need ``c (h / target)^2`` (times 1.2), at least
    ``c + batch``, at most ``4 c`` and ``max``. The checkpoints depend only
    on the stored prefix 0..c-1 of replications, so an interrupted run
    resumes to the same result. Keep ``min`` large enough for rare failed
    updates to show up: at high ``p_th`` most replications are identical, and
    a sample without a single failure has a zero-width CI.
    """

    count: int | None = None
    relative_half_width: float | None = None
    min: int = 100
    max: int = 100
    batch: int = 100
    confidence: float = 0.95

    @property
    def sequential(self) -> bool:
        return self.relative_half_width is not None

    def record(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


@dataclass(frozen=True)
class Point:
    """One parameter point of a campaign.

    Attributes
    ----------
    index : int
        Position in the expansion (grid product first, then extra points).
    overrides : dict
        The point's own dotted-key values (applied after the campaign's overrides).
    grid : dict
        Value of every grid column at this point (the base value where an
        extra point does not set it).
    origin : str
        ``"grid"`` or ``"points[i]"``.
    """

    index: int
    overrides: dict[str, Any]
    grid: dict[str, Any]
    origin: str = "grid"

    def label(self) -> str:
        return ", ".join(f"{k}={v}" for k, v in self.grid.items()) or "(base)"


@dataclass(frozen=True)
class Campaign:
    """A validated campaign (build it with :func:`load_campaign`)."""

    name: str
    description: str
    source: str
    text: str
    scenario_source: str
    base_doc: dict[str, Any]
    overrides: dict[str, Any]
    grid: dict[str, list[Any]]
    extra_points: tuple[dict[str, Any], ...]
    policies: tuple[str, ...]
    link: str
    engine: str
    seed: int
    replications: Replications
    points: tuple[Point, ...] = field(default=())

    @property
    def grid_columns(self) -> list[str]:
        """Grid keys, then keys set only by extra points, in file order."""
        cols = list(self.grid)
        for p in self.extra_points:
            cols += [k for k in p if k not in cols]
        return cols

    def definition(self) -> dict[str, Any]:
        """Everything that determines the results (hashed into stores).

        Name, description and comments are left out: they do not change any
        number. The base scenario enters as its parsed document, so editing
        the bundled scenario file also changes the definition.
        """
        return {
            "definition_version": DEFINITION_VERSION,
            "base_scenario": self.base_doc,
            "overrides": self.overrides,
            "points": [{"overrides": p.overrides} for p in self.points],
            "policies": list(self.policies),
            "link": self.link,
            "engine": self.engine,
            "seed": self.seed,
            "replications": self.replications.record(),
        }

    @property
    def definition_hash(self) -> str:
        """SHA-256 of the canonical JSON of :meth:`definition`."""
        text = json.dumps(self.definition(), sort_keys=True, separators=(",", ":"), default=str)
        return hashlib.sha256(text.encode()).hexdigest()

    @property
    def id(self) -> str:
        """Short campaign id: name and the first 12 hex digits of the definition hash."""
        return f"{self.name}-{self.definition_hash[:12]}"

    def scenario_overrides(self, point: Point) -> dict[str, Any]:
        """Campaign overrides merged with the point's values (the point wins)."""
        return {**self.overrides, **point.overrides}

    def scenario_for(self, point: Point | int) -> Scenario:
        """The validated scenario of a point (raises ScenarioError when invalid)."""
        from aoi_des.config.schema import scenario_from_dict

        p = self.points[point] if isinstance(point, int) else point
        return scenario_from_dict(copy.deepcopy(self.base_doc), self.scenario_overrides(p),
                                  source=self.scenario_source)

    def base_scenario(self) -> Scenario:
        """The base scenario with the campaign's overrides (no point values)."""
        from aoi_des.config.schema import scenario_from_dict

        return scenario_from_dict(copy.deepcopy(self.base_doc), self.overrides,
                                  source=self.scenario_source)

    @property
    def n_pairs(self) -> int:
        return len(self.points) * len(self.policies)

    def record(self) -> dict[str, Any]:
        """A JSON-able summary (``campaign show``)."""
        return {
            "name": self.name, "description": self.description, "source": self.source,
            "id": self.id, "definition_hash": self.definition_hash,
            "scenario": self.scenario_source, "overrides": self.overrides,
            "grid": self.grid, "extra_points": list(self.extra_points),
            "policies": list(self.policies), "link": self.link, "engine": self.engine,
            "seed": self.seed, "replications": self.replications.record(),
            "points": [{"point": p.index, "origin": p.origin, **p.grid} for p in self.points],
        }


# ---------------------------------------------------------------------------
# parsing
# ---------------------------------------------------------------------------
def _dotted_get(doc: Mapping[str, Any], key: str) -> Any:
    sec, _, name = key.partition(".")
    if not name:
        return doc.get(sec)
    tbl = doc.get(sec, {})
    if isinstance(tbl, Mapping) and name in tbl:
        return tbl[name]
    # Not in the file: the dataclass default.
    cls = SECTIONS[sec]
    for f in dataclasses.fields(cls):
        if f.name == name:
            if f.default is not dataclasses.MISSING:
                v = f.default
                return list(v) if isinstance(v, tuple) else v
    return None  # pragma: no cover


def _parse_replications(raw: Any) -> Replications:
    if not isinstance(raw, Mapping):
        raise CampaignError("replications: must be a table, e.g. [replications] count = 1000")
    _check_keys("replications", raw, REPLICATION_KEYS)

    def integer(k: str, minimum: int = 1) -> int | None:
        if k not in raw:
            return None
        v = raw[k]
        if isinstance(v, bool) or not isinstance(v, int) or v < minimum:
            raise CampaignError(f"replications.{k} = {v!r}: must be an integer >= {minimum}")
        return int(v)

    conf = raw.get("confidence", 0.95)
    if not _is_number(conf) or not 0 < conf < 1:
        raise CampaignError(f"replications.confidence = {conf!r}: must be in (0, 1)")
    count = integer("count", 2)
    if "relative_half_width" in raw:
        if count is not None:
            raise CampaignError("replications: give either 'count' or 'relative_half_width' "
                                "(with 'min' and 'max'), not both")
        rhw = raw["relative_half_width"]
        if not _is_number(rhw) or not math.isfinite(rhw) or rhw <= 0:
            raise CampaignError(f"replications.relative_half_width = {rhw!r}: must be > 0")
        lo = integer("min", 2)
        hi = integer("max", 2)
        if lo is None or hi is None:
            raise CampaignError("replications: sequential stopping (relative_half_width) "
                                "needs 'min' and 'max'")
        if lo > hi:
            raise CampaignError(f"replications.min = {lo}: must be <= replications.max = {hi}")
        batch = integer("batch", 1) or lo
        return Replications(None, float(rhw), lo, hi, batch, float(conf))
    if count is None:
        raise CampaignError("replications: give 'count' (fixed) or 'relative_half_width' "
                            "with 'min' and 'max' (sequential stopping)")
    for k in ("min", "max", "batch"):
        if k in raw:
            raise CampaignError(f"replications.{k}: only with relative_half_width "
                                f"(a fixed count needs no {k})")
    return Replications(count, None, count, count, count, float(conf))


def _resolve_base(source: Any, base_dir: Path | None) -> tuple[dict[str, Any], str]:
    from aoi_des.config.schema import read_toml, resolve_source

    if not isinstance(source, str) or not source:
        raise CampaignError(f"scenario = {source!r}: must be a bundled scenario name or a path")
    p = Path(source)
    looks_like_path = p.suffix == ".toml" or "/" in source
    if looks_like_path and not p.is_absolute() and base_dir is not None:
        cand = base_dir / p
        if cand.exists() or not p.exists():
            p = cand
    if looks_like_path:
        doc = read_toml(p)
        src = str(p)
    else:
        doc, src = resolve_source(source)
    if "tasks" not in doc:
        raise CampaignError(f"scenario = {source!r}: {src} is not a scenario file "
                            "(no [[tasks]])")
    return doc, src


def campaign_from_dict(
    doc: Mapping[str, Any], source: str = "<dict>", text: str = "",
    base_dir: Path | None = None,
) -> Campaign:
    """Validate a parsed campaign document and expand its points.

    Parameters
    ----------
    doc : mapping
        The parsed TOML document (layout in the module docstring).
    source : str
        Where it came from (default name, messages).
    text : str
        The file's text, kept verbatim in stores.
    base_dir : Path, optional
        Folder against which a relative ``scenario`` path is resolved.

    Raises
    ------
    CampaignError, UnknownKeyError, ScenarioError
        One line naming the key.
    """
    from aoi_des.planning.policies import POLICIES

    if "tasks" in doc:
        raise CampaignError(f"{source}: this is a scenario file ([[tasks]]), not a campaign; "
                            "a campaign names its base with scenario = \"...\"")
    _check_keys("", doc, TOP_KEYS)
    name = doc.get("name", Path(source).stem)
    if not isinstance(name, str) or not name:
        raise CampaignError(f"name = {name!r}: must be a non-empty string")
    description = doc.get("description", "")
    if not isinstance(description, str):
        raise CampaignError(f"description = {description!r}: must be a string")

    base_doc, scenario_source = _resolve_base(doc.get("scenario", "paper"), base_dir)

    overrides = _flatten_scenario_keys("overrides", doc.get("overrides", {}), allow_top=True)

    pols = doc.get("policies", ["dp"])
    if isinstance(pols, str):
        pols = [pols]
    if not isinstance(pols, list) or not pols:
        raise CampaignError(f"policies = {pols!r}: must be a non-empty list of "
                            f"{', '.join(POLICIES)}")
    for p in pols:
        if p not in POLICIES:
            hint = difflib.get_close_matches(str(p), POLICIES, n=1)
            raise CampaignError(f"policies: unknown policy {p!r} (choose from "
                                f"{', '.join(POLICIES)})"
                                + (f"; did you mean {hint[0]!r}?" if hint else ""))
    if len(set(pols)) != len(pols):
        raise CampaignError(f"policies = {pols!r}: a policy appears twice")

    link = doc.get("link", "mean")
    if link not in LINKS:
        hint = difflib.get_close_matches(str(link), LINKS, n=1)
        raise CampaignError(f"link = {link!r}: must be one of {', '.join(LINKS)}"
                            + (f"; did you mean {hint[0]!r}?" if hint else ""))
    engine = doc.get("engine", "auto")
    if not isinstance(engine, str) or engine not in ENGINES:
        raise CampaignError(f"engine = {engine!r}: must be one of {', '.join(ENGINES)}")
    try:
        resolve_engine(engine, link)
    except AoiDesError as e:
        raise CampaignError(f"engine = {engine!r}: {getattr(e, 'reason', e)}") from None
    seed = doc.get("seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise CampaignError(f"seed = {seed!r}: must be an integer >= 0")
    if "replications" not in doc:
        raise CampaignError("replications: missing table (e.g. [replications] count = 1000)")
    reps = _parse_replications(doc["replications"])

    types = scenario_keys()
    raw_grid = _flatten_scenario_keys("grid", doc.get("grid", {}))
    grid: dict[str, list[Any]] = {}
    for k, spec in raw_grid.items():
        if k in overrides:
            raise CampaignError(f"grid.{k}: also set in [overrides]; keep one")
        grid[k] = expand_values(f"grid.{k}", spec, types[k])

    raw_points = doc.get("points", [])
    if not isinstance(raw_points, list):
        raise CampaignError("points: must be an array of tables ([[points]])")
    extra: list[dict[str, Any]] = []
    for i, rp in enumerate(raw_points):
        pt = _flatten_scenario_keys(f"points[{i}]", rp)
        for k in pt:
            if k in overrides:
                raise CampaignError(f"points[{i}].{k}: also set in [overrides]; keep one")
        extra.append(pt)

    if not grid and not extra:
        raise CampaignError("the campaign has no points: give a [grid] with at least one "
                            "key, or [[points]] tables")

    base_plain: dict[str, Any] = copy.deepcopy(base_doc)
    from aoi_des.config.schema import scenario_from_dict

    # The base with the campaign's overrides must itself be a scenario: it
    # supplies the grid columns that extra points leave out, and a typo in
    # [overrides] is better reported once than at every point.
    scenario_from_dict(copy.deepcopy(base_doc), overrides, source=scenario_source)
    for k, v in overrides.items():
        if "." in k:
            sec, nm = k.split(".", 1)
            base_plain.setdefault(sec, {})[nm] = v
        else:
            base_plain[k] = v

    points: list[Point] = []
    keys = list(grid)
    cols = keys + [k for p in extra for k in p if k not in keys]
    cols = list(dict.fromkeys(cols))
    for combo in itertools.product(*(grid[k] for k in keys)) if keys else []:
        ov = dict(zip(keys, combo, strict=True))
        g = {c: ov[c] if c in ov else _dotted_get(base_plain, c) for c in cols}
        points.append(Point(len(points), ov, g, "grid"))
    for i, ov in enumerate(extra):
        g = {c: ov[c] if c in ov else _dotted_get(base_plain, c) for c in cols}
        points.append(Point(len(points), dict(ov), g, f"points[{i}]"))
    seen: dict[str, int] = {}
    for p in points:
        key = json.dumps(p.grid, sort_keys=True, default=str)
        if key in seen:
            raise CampaignError(f"{p.origin} ({p.label()}) duplicates point {seen[key]}")
        seen[key] = p.index

    return Campaign(
        name=name, description=description, source=source, text=text,
        scenario_source=scenario_source, base_doc=base_doc, overrides=overrides, grid=grid,
        extra_points=tuple(extra), policies=tuple(pols), link=link, engine=engine, seed=seed,
        replications=reps, points=tuple(points),
    )


def _apply_overrides(doc: dict[str, Any], overrides: Mapping[str, Any]) -> None:
    """``--set`` on a campaign: ``seed=3``, ``replications.count=50``,
    ``overrides.timing.horizon_slots=6000``, ``grid.sensing.p_th=[0.9, 0.99]``."""
    for key, value in overrides.items():
        head, _, rest = str(key).partition(".")
        if head not in TOP_KEYS:
            raise _unknown("", head, TOP_KEYS)
        if not rest:
            doc[head] = value
            continue
        if head not in ("overrides", "grid", "replications"):
            raise CampaignError(f"--set {key}: {head} has no sub-keys")
        tbl = doc.setdefault(head, {})
        if not isinstance(tbl, dict):
            raise CampaignError(f"{head}: must be a table")
        if head in ("overrides", "grid"):
            # Keep a single spelling of each scenario key.
            flat = _flatten_scenario_keys(head, tbl, allow_top=head == "overrides")
            flat[rest] = value
            doc[head] = flat
        else:
            tbl[rest] = value


def load_campaign(source: str | Path, overrides: Mapping[str, Any] | None = None) -> Campaign:
    """Load and validate a campaign file.

    Parameters
    ----------
    source : str or Path
        Path to a campaign TOML file, or the name of a bundled campaign
        (``"fig1_total_time"``, ``"fig6_thresholds"``, ``"approximation"``,
        ``"quick_campaign"``).
    overrides : mapping, optional
        Dotted campaign keys applied on top of the file (``--set``), e.g.
        ``{"replications.count": 50, "overrides.timing.horizon_slots": 3000}``.

    Returns
    -------
    Campaign
    """
    from aoi_des.config.schema import bundled_dir

    p = Path(source)
    if not (p.suffix == ".toml" or p.exists() or "/" in str(source)):
        cand = bundled_dir() / f"{source}.toml"
        if not cand.exists():
            names = bundled_campaigns()
            hint = difflib.get_close_matches(str(source), names, n=1)
            raise CampaignError(f"campaign {str(source)!r}: no such file or bundled campaign "
                                f"(bundled: {', '.join(names)})"
                                + (f"; did you mean {hint[0]!r}?" if hint else ""))
        p = cand
    try:
        text = p.read_text()
    except FileNotFoundError:
        raise CampaignError(f"campaign {str(p)!r}: no such file") from None
    except OSError as e:
        raise CampaignError(f"campaign {str(p)!r}: cannot be read ({e.strerror})") from None
    import tomllib

    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise CampaignError(f"campaign {str(p)!r}: TOML syntax error: {e}") from None
    if overrides:
        _apply_overrides(doc, overrides)
    return campaign_from_dict(doc, source=str(p), text=text, base_dir=p.resolve().parent)


def bundled_campaigns() -> list[str]:
    """Names of the bundled campaign files (TOML files with a ``[replications]`` table)."""
    from aoi_des.config.schema import bundled_documents

    return [name for name, doc in bundled_documents()
            if "tasks" not in doc and "replications" in doc]


__all__ = ["LINKS", "Campaign", "CampaignError", "Point", "Replications", "bundled_campaigns",
           "campaign_from_dict", "expand_values", "load_campaign", "scenario_keys"]

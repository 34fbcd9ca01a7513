"""A complete scenario: the :class:`Scenario` record, its loader and its cross-field checks.

A :class:`Scenario` gathers one object of each section of
:mod:`aoi_des.config.sections` and the task list. Scenarios are loaded from
TOML files or bundled names (:func:`load_scenario`) or built from a nested
dict in the file layout (:func:`scenario_from_dict`); the file format itself
(keys, types, overrides) is :mod:`aoi_des.config.schema`. After the sections'
own checks, :func:`validate_scenario` runs the checks that involve several
fields: positions inside the channel model's validity range, the start away
from the antenna, and a ``gamma_th`` that some point of the flight envelope
reaches.

A scenario remembers where it came from (``source``) and the dotted-key
overrides applied to it (``overrides``); these two do not take part in
equality, and :meth:`Scenario.digest` identifies the parameters alone.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from aoi_des.caches import LruCache
from aoi_des.config.schema import (
    INT64_MAX,
    coerce_value,
    merged_document,
    parse_section,
    parse_tasks,
    parse_uavs,
    resolve_source,
)
from aoi_des.config.sections import (
    SECTIONS,
    BaseStation,
    Channel,
    Fleet,
    Layout,
    Link,
    Planner,
    Radio,
    Sensing,
    Task,
    Timing,
    Uav,
    UavSpec,
    check_vector,
)
from aoi_des.errors import NO_VALUE, ScenarioError, check_mapping, check_path
from aoi_des.model import radio
from aoi_des.model.channel import AlHouraniChannel, ChannelRangeError, make_channel
from aoi_des.model.layout import draw_layout
from aoi_des.model.tr36777 import Tr36777Channel


@dataclass(frozen=True)
class Scenario:
    """A complete, validated scenario.

    Build it with :func:`load_scenario` or :func:`scenario_from_dict`; it is
    immutable (use :meth:`with_overrides` to derive a variant). The sections
    check their own fields and the constructor checks the task list;
    the cross-field checks (channel validity ranges, reachable ``gamma_th``)
    run in :func:`validate_scenario`, called by the loaders.

    Attributes
    ----------
    name, description : str
        Label and free text of the scenario.
    timing, bs, uav, sensing, radio, channel, planner, link, layout, fleet
        The sections (:mod:`aoi_des.config.sections`).
    tasks : tuple of Task
        The ground targets, at least one, no two at the same position; with
        a random ``layout.family``, the drawn ones (:func:`layout_tasks`).
    uavs : tuple of UavSpec
        A fleet's ``[[uavs]]`` tables (empty: ``fleet.size`` UAVs made from
        ``[uav]``, one by default: the paper's system).
    source : str
        Metadata: the file path or bundled name the scenario was loaded from
        (``"<dict>"`` for :func:`scenario_from_dict` without one). Not part of
        equality.
    overrides : tuple of (str, Any)
        Metadata: the dotted-key overrides applied on top of the source, in
        order (:meth:`with_overrides` appends). Not part of equality; the
        values are already in the sections.
    """

    name: str
    timing: Timing = field(default_factory=Timing)
    bs: BaseStation = field(default_factory=BaseStation)
    uav: Uav = field(default_factory=Uav)
    sensing: Sensing = field(default_factory=Sensing)
    radio: Radio = field(default_factory=Radio)
    channel: Channel = field(default_factory=Channel)
    tasks: tuple[Task, ...] = ()
    planner: Planner = field(default_factory=Planner)
    link: Link = field(default_factory=Link)
    layout: Layout = field(default_factory=Layout)
    fleet: Fleet = field(default_factory=Fleet)
    uavs: tuple[UavSpec, ...] = ()
    description: str = ""
    source: str = field(default="", compare=False)
    overrides: tuple[tuple[str, Any], ...] = field(default=(), compare=False)

    def __post_init__(self) -> None:
        if len(self.tasks) < 1:
            raise ScenarioError("tasks", [], "at least one [[tasks]] table is needed")
        for i, t in enumerate(self.tasks):
            check_vector(f"tasks[{i}].position_m", t.position_m, 2)
        seen: dict[tuple[float, float], int] = {}
        for i, t in enumerate(self.tasks):
            key = (float(t.position_m[0]), float(t.position_m[1]))
            if key in seen:
                raise ScenarioError(
                    f"tasks[{i}].position_m",
                    list(t.position_m),
                    f"duplicates tasks[{seen[key]}].position_m",
                )
            seen[key] = i
        self._check_names()
        self._check_fleet()

    def _check_fleet(self) -> None:
        names: dict[str, int] = {}
        for i, u in enumerate(self.uavs):
            if u.name in names:
                raise ScenarioError(f"uavs[{i}].name", u.name,
                                    f"duplicates uavs[{names[u.name]}].name")
            names[u.name] = i
            u.kinematics(self.uav)  # its own envelope, checked as [uav]'s
        known = [u.name for u in self.uav_specs]
        for i, t in enumerate(self.tasks):
            if t.uav and t.uav not in known:
                raise ScenarioError(f"tasks[{i}].uav", t.uav,
                                    f"is not a UAV of the fleet ({', '.join(known)})")
            if not t.uav and self.fleet.assignment == "file":
                raise ScenarioError(f"tasks[{i}].uav", NO_VALUE,
                                    "fleet.assignment = 'file': every task names its UAV")

    def _check_names(self) -> None:
        # Names label the per-task columns of every table and export: two
        # tasks with one label would mix their values.
        labels: dict[str, int] = {}
        for i, label in enumerate(self.task_names):
            if label in labels:
                j = labels[label]
                first = (f"tasks[{j}].name" if self.tasks[j].name
                         else f"tasks[{j}] (unnamed, labelled {label!r})")
                field_ = f"tasks[{i}].name" if self.tasks[i].name else f"tasks[{i}]"
                how = "" if self.tasks[i].name else f" (unnamed, labelled {label!r})"
                raise ScenarioError(field_, label, f"task name{how} duplicates {first}; "
                                    "task names must be unique")
            labels[label] = i

    # Derived values -------------------------------------------------------
    @property
    def n_tasks(self) -> int:
        """Number of tasks ``N``."""
        return len(self.tasks)

    @property
    def horizon_slots(self) -> int:
        """Horizon ``T`` [slots]."""
        return self.timing.horizon_slots

    @property
    def step_m(self) -> float:
        """Largest distance flown in one slot, ``v_max * slot_s`` [m]."""
        return self.uav.max_speed_mps * self.timing.slot_s

    @property
    def envelope_size_m(self) -> float:
        """Diagonal of the box holding the tasks, the start, the BS and the heights [m].

        No flight inside the envelope is longer; ``envelope_size_m / step_m``
        bounds the slots of any flight.
        """
        pts: list[tuple[float, ...]] = [(*t.position_m, self.uav.min_height_m)
                                        for t in self.tasks]
        pts += [tuple(self.uav.start_m), tuple(self.bs.position_m)]
        lo = [min(p[i] for p in pts) for i in range(3)]
        hi = [max(p[i] for p in pts) for i in range(3)]
        hi[2] = max(hi[2], self.uav.max_height_m)
        return math.dist(lo, hi)

    @property
    def task_names(self) -> tuple[str, ...]:
        """Task labels (``task<i>`` where no name is given)."""
        return tuple(t.name or f"task{i}" for i, t in enumerate(self.tasks))

    @cached_property
    def task_positions_m(self) -> np.ndarray:
        """Ground targets, shape (N, 3) [m] with ``z = 0``."""
        return np.array([[t.position_m[0], t.position_m[1], 0.0] for t in self.tasks])

    @property
    def bs_position_m(self) -> np.ndarray:
        """BS antenna position, shape (3,) [m]."""
        return np.asarray(self.bs.position_m, dtype=float)

    @cached_property
    def uav_specs(self) -> tuple[UavSpec, ...]:
        """The fleet's UAVs: the ``[[uavs]]`` tables, or ``fleet.size`` made from ``[uav]``.

        ``fleet.size`` UAVs stand evenly on a circle of ``fleet.start_radius_m``
        around the BS's ground point, at the height of ``[uav].start_m``, the
        first at angle 0 (with one UAV, or a radius of 0, at ``[uav].start_m``).
        """
        if self.uavs:
            return self.uavs
        k, r = self.fleet.size, self.fleet.start_radius_m
        if k == 1 or r == 0:
            return tuple(UavSpec(f"U{i + 1}", tuple(self.uav.start_m))  # type: ignore[arg-type]
                         for i in range(k))
        x0, y0 = float(self.bs.position_m[0]), float(self.bs.position_m[1])
        z = float(self.uav.start_m[2])
        return tuple(UavSpec(f"U{i + 1}", (round(x0 + r * math.cos(2 * math.pi * i / k), 3),
                                           round(y0 + r * math.sin(2 * math.pi * i / k), 3), z))
                     for i in range(k))

    @property
    def n_uavs(self) -> int:
        """``K``: UAVs of the fleet (1: the paper's system)."""
        return len(self.uav_specs)

    @cached_property
    def task_uavs(self) -> tuple[int, ...]:
        """The UAV (index into :attr:`uav_specs`) that serves each task.

        A task that names its UAV goes to it; the others by ``fleet.assignment``
        (:class:`~aoi_des.config.sections.Fleet`), by the horizontal distance
        of the task to each UAV's start; ties by the UAV's index.
        """
        specs = self.uav_specs
        index = {u.name: k for k, u in enumerate(specs)}
        out = [index[t.uav] if t.uav else -1 for t in self.tasks]
        starts = np.array([u.start_m[:2] for u in specs], dtype=float)
        free = [i for i, k in enumerate(out) if k < 0]
        if not free:
            return tuple(out)
        dist = np.linalg.norm(np.array([self.tasks[i].position_m for i in free],
                                       dtype=float)[:, None, :] - starts[None, :, :], axis=2)
        if self.fleet.assignment == "balanced":
            cap = -(-len(self.tasks) // len(specs))
            load = [out.count(k) for k in range(len(specs))]
            pairs = sorted((float(dist[a, k]), k, a) for a in range(len(free))
                           for k in range(len(specs)))
            for _, k, a in pairs:
                i = free[a]
                if out[i] < 0 and load[k] < cap:
                    out[i], load[k] = k, load[k] + 1
            for a, i in enumerate(free):  # pinned tasks filled a UAV beyond its share
                if out[i] < 0:
                    out[i] = int(np.argmin(dist[a]))
            return tuple(out)
        for a, i in enumerate(free):
            out[i] = int(np.argmin(dist[a]))
        return tuple(out)

    @cached_property
    def channel_model(self) -> AlHouraniChannel | Tr36777Channel:
        """The channel model (:mod:`aoi_des.model.channel`) of ``channel`` and ``radio``."""
        c = self.channel
        return make_channel(
            c.model,
            self.radio.carrier_hz,
            a=c.a,
            b=c.b,
            eta_los_db=c.eta_los_db,
            eta_nlos_db=c.eta_nlos_db,
            environment=c.environment,
        )

    def mean_snr_db(self, uav_positions_m: ArrayLike) -> np.ndarray:
        """Mean SNR [dB] at UAV positions of shape ``(..., 3)`` [m] (eqs. (5)-(6))."""
        pos = np.asarray(uav_positions_m, dtype=float)
        pl = self.channel_model.mean_pathloss_db(pos, self.bs_position_m)
        rx = radio.received_power_dbm(self.radio.tx_power_dbm, pl)
        return np.asarray(radio.snr_db(rx, self.radio.noise_dbm), dtype=float)

    def best_snr_in_envelope(self) -> tuple[float, np.ndarray]:
        """Best mean SNR [dB] reachable in the flight envelope, and where [m].

        The mean SNR depends on the UAV position only through its horizontal
        distance ``r`` to the antenna and its height ``z``, so the search runs
        on an (r, z) grid over ``[0, r_max] x [h_min, h_max]``, ``r_max`` the
        farthest of the start and the tasks, keeping the minimum separation
        from the antenna, then refines around the best grid point. The result
        is a function of the BS, UAV, radio and channel sections and ``r_max``
        alone, and is remembered by them in the registry of
        :mod:`aoi_des.caches` (the same numbers, not recomputed).
        """
        return best_snr_in_envelope(self)

    def to_dict(self) -> dict[str, Any]:
        """Plain nested dict in the TOML file's layout (tuples as lists); no metadata."""

        def conv(v: Any) -> Any:
            if isinstance(v, tuple):
                return [conv(x) for x in v]
            return v

        out: dict[str, Any] = {"name": self.name}
        if self.description:
            out["description"] = self.description
        for sec in SECTIONS:
            obj = getattr(self, sec)
            if sec == "layout" and not obj.random:
                continue  # the default: the task list is the layout (digests unchanged)
            if sec == "fleet" and obj == Fleet():
                continue  # the paper's one UAV (digests unchanged)
            out[sec] = {f.name: conv(getattr(obj, f.name)) for f in dataclasses.fields(obj)}
        out["tasks"] = [
            {"position_m": list(t.position_m), **({"name": t.name} if t.name else {}),
             **({"uav": t.uav} if t.uav else {})}
            for t in self.tasks
        ]
        if self.uavs:
            out["uavs"] = [{k: conv(v) for k, v in dataclasses.asdict(u).items()
                            if v is not None} for u in self.uavs]
        return out

    def digest(self) -> str:
        """SHA-256 (hex) of the canonical JSON of :meth:`to_dict`, for result metadata.

        Canonical: keys sorted, no white space, ASCII. Two scenarios with
        equal parameters have the same digest, whatever their ``source`` and
        ``overrides``.
        """
        text = json.dumps(self.to_dict(), sort_keys=True, separators=(",", ":"),
                          ensure_ascii=True)
        return hashlib.sha256(text.encode("ascii")).hexdigest()

    def with_overrides(self, overrides: Mapping[str, Any]) -> Scenario:
        """A new validated scenario with dotted-key overrides applied.

        The result keeps this scenario's ``source``; its ``overrides`` are
        this scenario's followed by the new ones.
        """
        return _from_dict(self.to_dict(), overrides, self.source, True, self.overrides)

    def __hash__(self) -> int:
        # The dataclass hash (that of the tuple of the compared fields), computed once:
        # the caches keyed by scenario hash it on every look-up, and hashing the
        # sections and tasks again each time costs more than the look-up. The
        # scenario is immutable (frozen sections, tuples of frozen records), so the
        # value never goes stale; it is not pickled (string hashes differ between
        # processes), as no cached value is.
        h = self.__dict__.get("_hash")
        if h is None:
            h = hash(tuple(getattr(self, f.name) for f in dataclasses.fields(self)
                           if f.compare))
            object.__setattr__(self, "_hash", h)
        return int(h)

    def __getstate__(self) -> dict[str, Any]:
        # cached_property values (numpy arrays, channel objects) are rebuilt
        # on demand; pickling only the fields keeps joblib transfers small. The
        # best SNR of the envelope, once searched (best_snr_in_envelope), goes
        # along: a float and a point, where the search costs tens of ms.
        state = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        if "_best_snr" in self.__dict__:
            state["_best_snr"] = self.__dict__["_best_snr"]
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        for k, v in state.items():
            object.__setattr__(self, k, v)


# ---------------------------------------------------------------------------
# Loading and cross-field checks
# ---------------------------------------------------------------------------


def _from_dict(doc: Mapping[str, Any], overrides: Mapping[str, Any] | None, source: str,
               check_reachability: bool, earlier: tuple[tuple[str, Any], ...] = ()) -> Scenario:
    d = merged_document(doc, overrides)
    sections = {sec: parse_section(sec, d.get(sec, {})) for sec in SECTIONS}
    tasks = parse_tasks(d.get("tasks", []))
    if sections["layout"].random:
        tasks = layout_tasks(sections["layout"], sections["bs"])
    uavs = parse_uavs(d.get("uavs", []))
    size = sections["fleet"].size
    if uavs and size not in (1, len(uavs)):
        raise ScenarioError("fleet.size", size, f"the [[uavs]] tables give {len(uavs)} UAVs "
                            "(fleet.size makes UAVs only without them)")
    if len(uavs) == 1:
        # One UAV is the paper's system: its table is the [uav] section (so its
        # plans, digests and results are those of that scenario, bit for bit).
        (only,) = uavs
        for i, t in enumerate(tasks):
            if t.uav and t.uav != only.name:
                raise ScenarioError(f"tasks[{i}].uav", t.uav,
                                    f"is not a UAV of the fleet ({only.name})")
        sections["uav"] = only.kinematics(sections["uav"])
        tasks = tuple(dataclasses.replace(t, uav="") for t in tasks)
        uavs = ()
    name = coerce_value("name", d.get("name", Path(source).stem), str)
    description = coerce_value("description", d.get("description", ""), str)
    sc = Scenario(name=name, description=description, tasks=tasks, uavs=uavs, source=source,
                  overrides=(*earlier, *(overrides or {}).items()), **sections)
    validate_scenario(sc, check_reachability=check_reachability)
    return sc


def task_label(i: int) -> str:
    """Name of the ``i``-th drawn task: A, B, ..., Z, then ``t27``, ``t28``, ..."""
    return chr(ord("A") + i) if i < 26 else f"t{i + 1}"


def layout_tasks(layout: Layout, bs: BaseStation) -> tuple[Task, ...]:
    """The tasks of a random layout, around the BS's ground point ``bs.position_m[:2]`` [m].

    Drawn by :func:`aoi_des.model.layout.draw_layout` from
    ``numpy.random.default_rng(numpy.random.SeedSequence(layout.seed))``;
    positions rounded to 1 mm, so that the TOML of the resolved scenario
    gives the same tasks back.
    """
    rng = np.random.default_rng(np.random.SeedSequence(layout.seed))
    xy = draw_layout(layout, rng)
    x0, y0 = float(bs.position_m[0]), float(bs.position_m[1])
    return tuple(Task(position_m=(round(x0 + float(x), 3), round(y0 + float(y), 3)),
                      name=task_label(i)) for i, (x, y) in enumerate(xy))


def scenario_from_dict(
    doc: Mapping[str, Any],
    overrides: Mapping[str, Any] | None = None,
    source: str = "<dict>",
    check_reachability: bool = True,
) -> Scenario:
    """Build and validate a Scenario from a nested dict in the file layout.

    Parameters
    ----------
    doc : mapping
        Parsed TOML document.
    overrides : mapping of str to value, optional
        Dotted keys (``{"radio.snr_threshold_db": 20}``) applied on top, in
        order; recorded in ``Scenario.overrides``.
    source : str
        Where the document came from (``Scenario.source``, and the default
        name: its stem).
    check_reachability : bool
        Run the ``gamma_th`` reachability check (costs a few ms).

    Raises
    ------
    ScenarioError
        One line naming the dotted field and the value
        (:class:`~aoi_des.errors.UnknownKeyError` for an unknown key).
    """
    return _from_dict(doc, overrides, source, check_reachability)


#: Largest slot count of a flight: slot counts must stay exact as floats (2**53).
MAX_FLIGHT_SLOTS = 2**53


def _check_representable(sc: Scenario) -> None:
    """Values that are valid one by one but whose slot counts overflow 64-bit numbers."""
    t, a0, n = sc.horizon_slots, sc.timing.initial_age_slots, sc.n_tasks
    # The largest total AoI: no update ever delivered, every age growing from A(0).
    worst = n * (t * a0 + t * (t + 1) // 2)
    if worst > INT64_MAX:
        field_, value = ("timing.initial_age_slots", a0) if a0 > t else \
            ("timing.horizon_slots", t)
        raise ScenarioError(field_, value, f"the total AoI of {n} tasks over {t} slots can "
                            f"reach {worst:.3g} slots, beyond 64-bit integers (2**63 - 1)")
    step = sc.step_m
    slots = sc.envelope_size_m / step if step > 0 else math.inf
    if not slots <= MAX_FLIGHT_SLOTS:
        raise ScenarioError("timing.slot_s", sc.timing.slot_s,
                            f"too short: the UAV moves {step:.3g} m per slot, so crossing the "
                            f"envelope ({sc.envelope_size_m:.3g} m) takes {slots:.3g} slots, "
                            "more than slot counts can represent (2**53)")


#: Searches of the best SNR kept, by their inputs (a campaign validates thousands of
#: scenarios that share their radio, BS and UAV and differ in the tasks or the horizon only).
BEST_SNR_KEPT = 256
#: The instance attribute that holds a scenario's :func:`best_snr_in_envelope` once known.
_BEST_SNR_ATTR = "_best_snr"
_BEST_SNR: LruCache[tuple[float, np.ndarray]] = LruCache(
    "config.scenario.best_snr", BEST_SNR_KEPT, "best mean SNR in the flight envelope, by the "
    "BS, UAV, radio, channel and reach")


def best_snr_in_envelope(scenario: Scenario) -> tuple[float, np.ndarray]:
    """Best mean SNR [dB] reachable in the flight envelope, and where [m].

    The mean SNR depends on the UAV position only through its horizontal
    distance ``r`` to the antenna and its height ``z``, so the search runs on
    an (r, z) grid over ``[0, r_max] x [h_min, h_max]``, ``r_max`` the
    farthest of the start and the tasks, keeping the minimum separation from
    the antenna, then refines around the best grid point. The result is a
    function of the BS, UAV, radio and channel sections and ``r_max`` alone,
    and is remembered by them (the same numbers, not recomputed).
    """
    hit = scenario.__dict__.get(_BEST_SNR_ATTR)
    if hit is None:
        bs = scenario.bs_position_m
        pts = np.vstack([scenario.task_positions_m[:, :2],
                         np.asarray(scenario.uav.start_m)[None, :2]])
        r_max = float(np.max(np.linalg.norm(pts - bs[None, :2], axis=1))) + 1.0
        key = (scenario.bs, scenario.uav, scenario.radio, scenario.channel, r_max)
        hit = _BEST_SNR.get_or_make(key, lambda: _best_snr_search(scenario, r_max))
        # Kept on the scenario too, and pickled with it (Scenario.__getstate__): a
        # campaign validates its points in the parent, and the workers that plan
        # and simulate them get the result with the scenario instead of searching
        # again (some 30 ms per layout, in every worker process).
        object.__setattr__(scenario, _BEST_SNR_ATTR, hit)
    return hit[0], hit[1].copy()


def _best_snr_search(scenario: Scenario, r_max: float) -> tuple[float, np.ndarray]:
    bs = scenario.bs_position_m
    h0, h1 = scenario.uav.min_height_m, scenario.uav.max_height_m
    sep = scenario.bs.min_separation_m

    def grid(r_lo: float, r_hi: float, z_lo: float, z_hi: float, n: int) -> np.ndarray:
        r = np.linspace(r_lo, r_hi, n)
        z = np.linspace(z_lo, z_hi, max(2, n // 2))
        rr, zz = np.meshgrid(r, z, indexing="ij")
        p = np.stack([bs[0] + rr, np.full_like(rr, bs[1]), zz], axis=-1).reshape(-1, 3)
        d = np.linalg.norm(p - bs, axis=1)
        return p[d >= sep - 1e-9]

    # Points on the separation sphere inside the envelope are candidates too.
    ang = np.linspace(-np.pi / 2, np.pi / 2, 721)
    sphere = np.stack([bs[0] + sep * np.cos(ang), np.full_like(ang, bs[1]),
                       bs[2] + sep * np.sin(ang)], axis=-1)
    sphere = sphere[(sphere[:, 2] >= h0) & (sphere[:, 2] <= h1)]
    cand = np.vstack([grid(0.0, r_max, h0, h1, 400), sphere])
    snr = scenario.mean_snr_db(cand)
    i = int(np.argmax(snr))
    best_p, best = cand[i], float(snr[i])
    dr = r_max / 399 * 2
    dz = (h1 - h0) / 199 * 2 + 1e-9
    r0 = float(np.hypot(*(best_p[:2] - bs[:2])))
    fine = grid(max(0.0, r0 - dr), min(r_max, r0 + dr), max(h0, best_p[2] - dz),
                min(h1, best_p[2] + dz), 200)
    if len(fine):
        s2 = scenario.mean_snr_db(fine)
        j = int(np.argmax(s2))
        if s2[j] > best:
            best, best_p = float(s2[j]), fine[j]
    # A copy, not a row of the grid: the cache keeps the result, and a view
    # would keep its whole candidate grid (about 2 MB) alive with it.
    return best, best_p.copy()


def validate_scenario(sc: Scenario, check_reachability: bool = True) -> None:
    """Cross-field checks: channel validity ranges and a reachable ``gamma_th``.

    Raises
    ------
    ScenarioError
        Naming the field to blame: the envelope heights, the start or a task
        position outside the channel model's range, a start inside the
        minimum separation, or ``radio.snr_threshold_db`` when no point of
        the envelope reaches it (with the best SNR and where).
    """
    _check_representable(sc)
    model = sc.channel_model
    bs = sc.bs_position_m
    h0, h1 = sc.uav.min_height_m, sc.uav.max_height_m
    # The envelope's heights first (next to the antenna, at the minimum
    # separation), so that a height outside the model's range is blamed on
    # the height and not on the first task.
    checks: list[tuple[str, Any, np.ndarray]] = [
        ("uav.min_height_m", h0, np.array([bs[0] + sc.bs.min_separation_m, bs[1], h0])),
        ("uav.max_height_m", h1, np.array([bs[0] + sc.bs.min_separation_m, bs[1], h1])),
        ("uav.start_m", list(sc.uav.start_m), np.asarray(sc.uav.start_m, dtype=float)),
    ]
    if sc.layout.random:
        # A drawn task outside the model's range is the radius's fault, not the task's.
        r = sc.layout.r_max_m
        checks.append(("layout.r_max_m", r, np.array([[bs[0] + r, bs[1], h0],
                                                       [bs[0] + r, bs[1], h1]])))
    for i, t in enumerate(sc.tasks):
        x, y = t.position_m
        checks.append((f"tasks[{i}].position_m", [x, y], np.array([[x, y, h0], [x, y, h1]])))
    starts = [(f"uavs[{i}].start_m" if sc.uavs else "fleet.start_radius_m", u.start_m)
              for i, u in enumerate(sc.uav_specs)] if sc.n_uavs > 1 or sc.uavs else []
    checks += [(fld, list(start), np.asarray(start, dtype=float)) for fld, start in starts]
    for fld, value, pts in checks:
        try:
            model.validate(pts, bs)
        except ChannelRangeError as e:
            raise ScenarioError(fld, value, f"outside the {sc.channel.model} model's range: {e}") \
                from None
    for fld, start in [("uav.start_m", sc.uav.start_m), *starts]:
        if np.linalg.norm(np.asarray(start) - bs) < sc.bs.min_separation_m:
            raise ScenarioError(fld, list(start), f"closer to the BS than bs.min_separation_m "
                                f"= {sc.bs.min_separation_m}")
    if check_reachability:
        best, where = sc.best_snr_in_envelope()
        if best < sc.radio.snr_threshold_db:
            raise ScenarioError(
                "radio.snr_threshold_db",
                sc.radio.snr_threshold_db,
                f"unreachable: the best mean SNR in the flight envelope is {best:.2f} dB, at "
                f"({where[0]:.1f}, {where[1]:.1f}, {where[2]:.1f}) m",
            )


def load_scenario(
    source: str | Path | None = None, overrides: Mapping[str, Any] | None = None
) -> Scenario:
    """Load a validated scenario.

    Parameters
    ----------
    source : str or Path, optional
        Path to a TOML file, or the name of a bundled scenario (``"paper"``,
        ``"uma_av"``, ...). None: the default paper scenario.
    overrides : mapping, optional
        Dotted keys to values, e.g. ``{"radio.snr_threshold_db": 20}``.

    Returns
    -------
    Scenario
        With ``source`` the path or bundled name and ``overrides`` the
        given overrides.

    Raises
    ------
    ScenarioError
        One line naming the field and the value.
    """
    check_path(ScenarioError, "scenario", source, allow_none=True)
    check_mapping(ScenarioError, "overrides", overrides)
    doc, src = resolve_source(source)
    return scenario_from_dict(doc, overrides=overrides, source=src)


__all__ = [
    "SECTIONS",
    "Scenario",
    "layout_tasks",
    "load_scenario",
    "scenario_from_dict",
    "task_label",
    "validate_scenario",
]

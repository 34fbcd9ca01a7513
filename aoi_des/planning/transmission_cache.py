"""Memory of the planner's transmission flights and designs for one scenario.

:class:`TransmissionCache` answers repeated requests for the transmission
flight (:mod:`aoi_des.planning.transmission`) from the same start point --
cycles of a task usually end their sensing above the target -- and
remembers the planner's results that are functions of their exact
arguments (eq. (17)'s flight times, the one-cycle designs). What it holds
never changes an answer, only its cost.
"""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Callable, Hashable
from dataclasses import fields
from typing import TYPE_CHECKING, Any, TypeVar

import numpy as np
from numpy.typing import NDArray

from aoi_des.config.link import BITS_SLACK, best_snr_in_envelope, slot_bits_scalar
from aoi_des.errors import ArgumentError
from aoi_des.model.arrays import FloatArray
from aoi_des.model.sensing import optimal_flight_time
from aoi_des.planning.transmission import (
    BOUND_MARGIN_DB,
    FlightConstants,
    TransmissionProfile,
    cannot_reach,
    flight_constants,
    transmission_profile_scalar,
)

if TYPE_CHECKING:
    from aoi_des.config.scenario import Scenario

_T = TypeVar("_T")

#: What :meth:`TransmissionCache.remember` finds for a key it does not hold.
_MISSING = object()


class TransmissionCache:
    """Transmission flights of one scenario, by start point (bounded, least recently used).

    Cycles of a task usually end their sensing flight at the same point
    (above the target at ``h_min``), so the same transmission flight is asked
    for again and again by the greedy policy, the DP and the paper's
    iterations. :meth:`profile` answers a request from a stored flight when
    that flight covers it (:meth:`TransmissionProfile.covers`), and
    otherwise computes it with :func:`transmission_profile_scalar` (going on
    from the end of a stored shorter flight from the same point) and stores
    it in place of the shorter one.

    The flight is deterministic, so what the cache holds never changes an
    answer, only its cost: a covered request gets the prefix of the longer
    flight, which is the flight it would have computed.

    It also remembers results of the planner that are functions of their
    exact arguments (:meth:`remember`): the one-cycle optimizers' designs
    by (method, task, start position, start slot, previous generation), so
    that the policies and orders of one scenario that ask for the same cycle
    (greedy's candidates, the first cycles of the random orders, the DP's
    model and first cycle) optimize it once; and the sensing flights' geometry
    by (task, start position), which no horizon changes.

    Parameters
    ----------
    max_entries : int
        Bound on the stored flights (>= 1). When a new start point would
        exceed it, the least recently used flight is dropped. A flight of
        L slots holds about 56 L bytes; the paper scenario's flights are a
        few hundred slots, so the default bound holds some tens of MB at
        most.

    Notes
    -----
    A cache serves one scenario, or several that differ only in their
    horizon ``timing.horizon_slots`` (and their names): the first call binds
    it, and a call with a scenario that differs in anything else raises
    :class:`~aoi_des.errors.ArgumentError` (field ``cache``). The flights,
    the flight times and the best SNR do not depend on the horizon (it only
    bounds how far a flight is asked for, which :meth:`profile` checks), so
    the horizons share them; a remembered result is a function of the
    horizon too unless it is remembered with ``any_horizon``.
    :func:`aoi_des.planning.policies.plan` makes a fresh cache per call
    unless one is given, so callers that plan one scenario with several
    policies, or at several horizons (a campaign's points along T), can
    share one.
    """

    def __init__(self, max_entries: int = 4096) -> None:
        if isinstance(max_entries, bool) or not isinstance(max_entries, int) or max_entries < 1:
            raise ArgumentError("max_entries", max_entries, "must be an integer >= 1")
        self.max_entries = max_entries
        self.hits = 0
        self.misses = 0
        self._scenario: Scenario | None = None
        self._physics: tuple[Any, ...] | None = None
        self._profiles: OrderedDict[tuple[float, float, float], TransmissionProfile] = \
            OrderedDict()
        self._best: tuple[float, FloatArray] | None = None
        self._bits_bound: float | None = None
        self._undelivered = False
        self._flight_times: OrderedDict[float, tuple[FloatArray, NDArray[np.bool_]]] = \
            OrderedDict()
        self._memo: OrderedDict[Hashable, Any] = OrderedDict()
        self._constants: FlightConstants | None = None

    def __len__(self) -> int:
        return len(self._profiles)

    def __repr__(self) -> str:
        return (f"TransmissionCache({len(self)}/{self.max_entries} flights, "
                f"{self.hits} hits, {self.misses} misses)")

    def clear(self) -> None:
        """Drop every stored flight (and the scenario binding)."""
        self._profiles.clear()
        self._scenario = None
        self._physics = None
        self._best = None
        self._bits_bound = None
        self._undelivered = False
        self._flight_times.clear()
        self._memo.clear()
        self._constants = None

    def remember(self, scenario: Scenario, key: Hashable, compute: Callable[[], _T], *,
                 any_horizon: bool = False) -> _T:
        """``compute()``, or what it returned for an equal ``key`` before (least recently used).

        For results that are a function of the scenario and ``key`` alone
        (the caller puts every argument in the key, floats and positions
        exactly, e.g. as bytes): a remembered one is the one that would be
        computed. The scenario's horizon is part of the key unless
        ``any_horizon`` says the result does not depend on it. At most
        ``max_entries`` results are kept.
        """
        if scenario is not self._scenario:
            self._bind(scenario)
        if not any_horizon:
            key = (scenario.timing.horizon_slots, key)
        memo = self._memo
        value = memo.get(key, _MISSING)
        if value is not _MISSING:
            memo.move_to_end(key)
            return value
        value = compute()
        memo[key] = value
        while len(memo) > self.max_entries:
            memo.popitem(last=False)
        return value

    def flight_times(self, scenario: Scenario, distance_m: float, sensing_slots: FloatArray
                     ) -> FloatArray:
        """:func:`~aoi_des.model.sensing.optimal_flight_time` [slots], remembered by distance.

        ``sensing_slots`` are whole numbers of slots (``>= 0``); the flight
        time of eq. (17) depends on the sensing time, the initial distance
        ``distance_m`` [m] and the scenario's ``xi`` and step, element by
        element, so the sensing times already solved for this distance are
        looked up and only the others solved. The cycles of the randomized
        policies' orders start again and again from the same points (where
        the same transmission flights end): most of their rows are known.
        At most ``max_entries`` distances are kept (least recently used).
        """
        Ts = np.asarray(sensing_slots, dtype=float)
        idx = Ts.astype(np.int64)
        x, done = self.flight_time_memory(scenario, distance_m,
                                          int(idx.max()) + 1 if idx.size else 0)
        todo = ~done[idx]
        if todo.any():
            rows = np.unique(idx[todo])
            x[rows] = optimal_flight_time(rows.astype(float), float(distance_m),
                                          scenario.sensing.xi_per_m, scenario.step_m)
            done[rows] = True
        return x[idx]

    def flight_time_memory(self, scenario: Scenario, distance_m: float, size: int
                           ) -> tuple[FloatArray, NDArray[np.bool_]]:
        """The memory of :meth:`flight_times` for ``distance_m`` [m]: ``(x, done)`` by sensing time.

        ``x[T_s]`` is :func:`~aoi_des.model.sensing.optimal_flight_time` of
        the sensing time ``T_s`` [slots] where ``done[T_s]``; both have at
        least ``size`` elements. A caller that solves a sensing time of this
        distance may store it there (the compiled sensing step does).
        """
        self._bind(scenario)
        key = float(distance_m)
        known = self._flight_times.get(key)
        if known is None or known[0].shape[0] < size:
            x = np.zeros(max(size, 2 * known[0].shape[0] if known is not None else size))
            done = np.zeros(x.shape[0], dtype=bool)
            if known is not None:
                x[: known[0].shape[0]], done[: known[1].shape[0]] = known
            known = (x, done)
        self._flight_times[key] = known
        self._flight_times.move_to_end(key)
        while len(self._flight_times) > self.max_entries:
            self._flight_times.popitem(last=False)
        return known

    def best_snr(self, scenario: Scenario) -> tuple[float, FloatArray]:
        """:func:`~aoi_des.config.link.best_snr_in_envelope` of the scenario, computed once."""
        self._bind(scenario)
        if self._best is None:
            self._best = best_snr_in_envelope(scenario)
        return self._best

    def cannot_deliver(self, scenario: Scenario, need_bits: float, max_slots: int,
                       start_m: FloatArray | None = None) -> bool:
        """Whether no transmission flight can carry ``need_bits`` [bit] within ``max_slots``.

        A test without flying: a slot carries at most the bits of the best
        mean SNR of the flight envelope plus :data:`BOUND_MARGIN_DB` (the
        SNR grows along a flight, which stays in the envelope), so a need
        above ``max_slots`` such slots is out of reach; a flight would
        return the same verdict. With the flight's start ``start_m`` [m],
        also the tighter bound of
        :func:`~aoi_des.planning.transmission.cannot_reach`: a flight that
        starts far from the antenna gets no closer than one step per slot.
        The bound is armed once the best SNR is known (:meth:`best_snr`) or
        a flight has come back undelivered (the case it is for: the last
        cycles of a horizon), and False before.
        """
        self._bind(scenario)
        bound = self._slot_bits_bound(scenario)
        if bound is None:
            return False
        if start_m is None:
            return bool(need_bits * (1 - BITS_SLACK) > max_slots * bound * (1 + 1e-9))
        k = self.flight_constants(scenario)
        return bool(cannot_reach(k.kind, k.channel, k.link, bound, k.bs_x, k.bs_y, start_m,
                                 float(need_bits), int(max_slots)))

    def flight_constants(self, scenario: Scenario) -> FlightConstants:
        """:func:`~aoi_des.planning.transmission.flight_constants` of the scenario, laid out once
        (none depends on the horizon)."""
        if self._constants is None:
            self._bind(scenario)
            self._constants = flight_constants(scenario)
        return self._constants

    def slot_bits_bound(self, scenario: Scenario) -> float | None:
        """The bound [bit per slot] of :meth:`cannot_deliver`, or None before it is armed."""
        self._bind(scenario)
        return self._slot_bits_bound(scenario)

    def _slot_bits_bound(self, scenario: Scenario) -> float | None:
        """The bound [bit per slot] of :meth:`cannot_deliver`, or None before it is armed."""
        if self._bits_bound is None:
            if self._best is None and not self._undelivered:
                return None
            self._bits_bound = slot_bits_scalar(
                scenario, self.best_snr(scenario)[0] + BOUND_MARGIN_DB)
        return self._bits_bound

    def _bind(self, scenario: Scenario) -> None:
        if scenario is self._scenario:
            return
        physics = sharing_key(scenario)
        if self._physics is None:
            self._physics = physics
        elif physics != self._physics:
            bound = self._scenario.name if self._scenario is not None else "?"
            raise ArgumentError("cache", self, f"serves scenario {bound!r}, not "
                                f"{scenario.name!r}, which differs in more than its horizon; "
                                "use one cache per scenario")
        self._scenario = scenario

    def stored_profile(self, scenario: Scenario, start_m: FloatArray, need_bits: float,
                       max_slots: int) -> TransmissionProfile | None:
        """:meth:`profile`'s answer when a stored flight covers the request, else None
        (nothing flown; a stored flight found counts as a hit, as :meth:`profile` counts it)."""
        _, prof, covers = self._lookup(scenario, start_m, need_bits, max_slots)
        return prof if covers else None

    def _lookup(self, scenario: Scenario, start_m: FloatArray, need_bits: float,
                max_slots: int) -> tuple[tuple[float, float, float],
                                         TransmissionProfile | None, bool]:
        """The key of ``start_m``, its stored flight (if any) and whether it covers the
        request (then counted as a hit and made the most recently used)."""
        if scenario is not self._scenario:
            self._bind(scenario)
        x = start_m.tolist() if isinstance(start_m, np.ndarray) else start_m
        key = (float(x[0]), float(x[1]), float(x[2]))
        prof = self._profiles.get(key)
        if prof is not None and prof.covers(need_bits, max_slots):
            self.hits += 1
            self._profiles.move_to_end(key)
            return key, prof, True
        return key, prof, False

    def profile(self, scenario: Scenario, start_m: FloatArray, need_bits: float,
                max_slots: int, *, give_up: bool = False) -> TransmissionProfile:
        """The transmission flight from ``start_m`` [m] for ``need_bits`` [bit], ``max_slots``.

        Same arguments and result as :func:`transmission_profile_scalar`
        (the result may be longer than asked: a stored flight that covers
        the request). With ``give_up``, once the bound of
        :meth:`cannot_deliver` is armed, a flight that cannot deliver by
        ``max_slots`` may stop before (``give_up_bits``): the result then
        does not :meth:`~TransmissionProfile.covers` the request, which is
        how the caller tells that the data are not sent in time.
        """
        key, prof, covers = self._lookup(scenario, start_m, need_bits, max_slots)
        if covers:
            assert prof is not None
            return prof
        self.misses += 1
        bound = self._slot_bits_bound(scenario) if give_up else None
        prof = transmission_profile_scalar(scenario, np.asarray(start_m, dtype=float), need_bits,
                                           max_slots, resume=prof, give_up_bits=bound,
                                           constants=self.flight_constants(scenario))
        self._undelivered = self._undelivered or bool(prof.cum_bits[-1, 0] < need_bits
                                                     and not prof.converged[0])
        self._profiles[key] = prof
        self._profiles.move_to_end(key)
        while len(self._profiles) > self.max_entries:
            self._profiles.popitem(last=False)
        return prof


def sharing_key(scenario: Scenario) -> tuple[Any, ...]:
    """What a cache's results may depend on: the scenario's compared fields but the horizon.

    Scenarios with equal keys can share one :class:`TransmissionCache`
    (hashable: campaigns group their points by it).
    """
    timing = tuple((f.name, getattr(scenario.timing, f.name)) for f in fields(scenario.timing)
                   if f.compare and f.name != "horizon_slots")
    return (timing, *(getattr(scenario, f.name) for f in fields(scenario)
                      if f.compare and f.name not in ("name", "description", "timing")))


__all__ = ["TransmissionCache", "sharing_key"]

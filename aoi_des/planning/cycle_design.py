"""The figures of one cycle design: the objective of Subproblem 1 and the sensing flight.

:func:`average_gain` is the objective every one-cycle optimizer maximizes
(eq. (13)); :class:`SensingFlight` holds the longest useful sensing flight
of a cycle and the exact figures of its designs (:meth:`SensingFlight.evaluate`);
:class:`CycleDesign` is what the optimizers return. The optimizers are in
:mod:`aoi_des.planning.cycle` and :mod:`aoi_des.planning.cycle_paper`.

References
----------
.. [1] S. Zhang, H. Zhang, L. Song, Z. Han and H. V. Poor, "Sensing and
   Communication Tradeoff Design for AoI Minimization in a Cellular Internet
   of UAVs", Section III (Subproblem 1, eqs. (12)-(13)).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

from aoi_des.caches import register_function
from aoi_des.model import geometry as geo
from aoi_des.model.arrays import FloatArray
from aoi_des.model.jit import kernel, python_max, python_min
from aoi_des.model.sensing import attempts_needed_kernel, log_failure_kernel
from aoi_des.planning.transmission import cannot_reach, delivery_offset_kernel
from aoi_des.planning.transmission_cache import TransmissionCache

if TYPE_CHECKING:
    from aoi_des.config.scenario import Scenario

__all__ = ["CycleDesign", "FlightGeometry", "SensingFlight", "average_gain", "envelope",
           "flight_geometry", "no_design_delivers", "target_m"]


@dataclass(frozen=True)
class CycleDesign:
    """A design of one cycle and its figures.

    Attributes
    ----------
    flight_slots : int
        ``k = T_s^f``, the sensing flight [slots].
    attempts : int
        ``omega``, the sensing attempts.
    transmission_slots : float
        ``T_t``, generation to delivery [slots] (``inf`` if never delivered).
    success_probability : float
        ``P`` of the update (eq. (3)) [-].
    average_gain : float
        ``G_avg`` of the design (eq. (13)) [slots].
    iterations : int
        Iterations of the paper's method that produced it (0 otherwise).
    """

    flight_slots: int
    attempts: int
    transmission_slots: float
    success_probability: float
    average_gain: float
    iterations: int = 0


def average_gain(
    probability: ArrayLike,
    generation_offset: ArrayLike,
    duration: ArrayLike,
    start_slot: int,
    previous_generation: float,
    horizon: int,
) -> NDArray[np.float64]:
    """Average AoI gain ``G_avg = P (g - g_prev) (T - d + 1) / (d - t)`` (eq. (13)).

    Parameters
    ----------
    probability : array_like
        ``P`` of the update [-].
    generation_offset : array_like
        ``T_s = g - t`` [slots].
    duration : array_like
        ``d - t`` [slots].
    start_slot : int
        ``t``, the instant the cycle starts [slot].
    previous_generation : float
        Generation instant of the previous update of the task, or its
        expectation [slot].
    horizon : int
        ``T`` [slots].

    Returns
    -------
    ndarray
        ``G_avg`` [slots], broadcast shape of the inputs; ``-inf`` where the
        delivery falls after T (the update is lost) or the duration is not a
        positive finite number.

    References
    ----------
    Subproblem 1 of [1], eq. (13), with the AoI gain ``G_n^i(t)`` of Section
    III counting the delivery slot (``T - d + 1``).
    """
    P = np.asarray(probability, dtype=float)
    Ts = np.asarray(generation_offset, dtype=float)
    D = np.asarray(duration, dtype=float)
    g = start_slot + Ts
    d = start_slot + D
    with np.errstate(invalid="ignore", divide="ignore"):
        val = P * (g - previous_generation) * (horizon - d + 1) / D
    return np.where((d <= horizon) & np.isfinite(D) & (D > 0), val, -np.inf)


@kernel
def _average_gain_scalar(P: float, Ts: float, D: float, start_slot: int,
                         previous_generation: float, horizon: int) -> float:
    """:func:`average_gain` of one design, on floats (the same arithmetic), compiled."""
    Ts, D = float(Ts), float(D)
    d = start_slot + D
    if not (d <= horizon and math.isfinite(D) and D > 0):
        return -math.inf
    return P * ((start_slot + Ts) - previous_generation) * (horizon - d + 1) / D


def target_m(sc: Scenario, task: int) -> FloatArray:
    """``sc.task_positions_m[task]`` [m], without building the other tasks' rows."""
    x, y = sc.tasks[task].position_m[:2]
    return np.array([x, y, 0.0], dtype=float)


def envelope(sc: Scenario) -> tuple[float, float, FloatArray, float]:
    """``(h_min, h_max, antenna, min separation)``: the limits of every sensing flight."""
    return (sc.uav.min_height_m, sc.uav.max_height_m, sc.bs_position_m, sc.bs.min_separation_m)


class FlightGeometry:
    """The geometry of the longest useful sensing flight from one start point to one task.

    A function of the scenario's flight envelope, step and sensing model,
    the task and the start point alone -- not of the start slot, the
    previous generation or the horizon -- so a
    :class:`~aoi_des.planning.transmission_cache.TransmissionCache` keeps
    it for every cycle of the task that starts there (:meth:`SensingFlight.of`).
    The arrays are read-only: every flight from that point shares them.
    Index ``k = 0..kmax`` is the number of flight slots.

    Attributes
    ----------
    positions_m : ndarray, shape (kmax + 1, 3)
        UAV position [m] after ``k`` flight slots.
    distance_m, closest_m : ndarray, shape (kmax + 1,)
        Distance [m] to the target after ``k`` slots, and the smallest in
        the first ``k``.
    kmax : int
        Flight slots to arrive above the target.
    log_failure, closest_log_failure : ndarray, shape (kmax + 1,)
        ``ln(1 - p)`` of one attempt at those distances (eq. (2)).
    """

    __slots__ = ("_attempts", "_attempts_some", "_p_th", "_shorter", "_xi",
                 "closest_log_failure", "closest_m", "distance_m", "kmax",
                 "log_failure", "positions_m", "sensing_cap", "tight_memory")

    def __init__(self, positions_m: FloatArray, distance_m: FloatArray, kmax: int,
                 closest_m: FloatArray, log_failure: FloatArray,
                 closest_log_failure: FloatArray, xi_per_m: float, p_th: float) -> None:
        self.positions_m, self.distance_m, self.kmax = positions_m, distance_m, kmax
        self.closest_m, self.log_failure = closest_m, log_failure
        self.closest_log_failure = closest_log_failure
        self._xi, self._p_th = xi_per_m, p_th
        self._attempts: NDArray[np.int64] | None = None
        self._attempts_some: dict[int, int] = {}
        self._shorter: NDArray[np.int64] | None = None
        # Memory of the paper's sensing step (aoi_des.planning.cycle_paper),
        # functions of the geometry alone: the last sensing time [slots] its
        # enumeration needs, and its tighter bounds' P by sensing time (nan:
        # not yet).
        self.sensing_cap: int | None = None
        self.tight_memory: FloatArray | None = None
        for a in (positions_m, distance_m, closest_m, log_failure, closest_log_failure):
            a.flags.writeable = False

    @property
    def attempts(self) -> NDArray[np.int64]:
        """Fewest attempts meeting ``p_th`` after ``k`` slots (computed on first use)."""
        if self._attempts is None:
            a = _attempts(self.distance_m, self._xi, self._p_th)
            a.flags.writeable = False
            self._attempts = a
        return self._attempts

    def attempts_at(self, k: int) -> int:
        """``attempts[k]`` alone (the paper's method asks for a few of the array, remembered)."""
        w = self._attempts_some.get(k)
        if w is None:
            w = (int(self._attempts[k]) if self._attempts is not None else
                 int(attempts_needed_kernel(float(self.distance_m[k]), self._xi, self._p_th)))
            self._attempts_some[k] = w
        return w

    def shorter_flights(self) -> NDArray[np.int64]:
        """The flight slots the paper's first step tries when the longest flight fails.

        A coarse grid of 17 flight times from ``kmax`` to 0, rounded to whole
        slots, distinct, longest first (``kmax`` itself first); a function of
        ``kmax`` alone (:func:`_shorter_flights`).
        """
        if self._shorter is None:
            self._shorter = _shorter_flights(self.kmax)
        return self._shorter


@register_function("planning.cycle_design.shorter_flights",
                   "the paper method's grid of shorter sensing flights, by kmax")
@functools.lru_cache(maxsize=4096)
def _shorter_flights(kmax: int) -> NDArray[np.int64]:
    """:meth:`FlightGeometry.shorter_flights` of a flight of ``kmax`` slots (read-only, shared:
    the cycles of an order start from a new point each, mostly with a ``kmax`` seen before)."""
    grid = np.ascontiguousarray(
        np.unique(np.linspace(kmax, 0, 17).round().astype(np.int64))[::-1])
    grid.flags.writeable = False
    return grid


@kernel
def _attempts(distance_m: FloatArray, xi: float, p_th: float) -> NDArray[np.int64]:
    # attempts_needed element by element.
    out = np.empty(distance_m.shape[0], dtype=np.int64)
    for k in range(distance_m.shape[0]):
        out[k] = attempts_needed_kernel(distance_m[k], xi, p_th)
    return out


def flight_geometry(scenario: Scenario, task: int, start_m: FloatArray,
                    cache: TransmissionCache) -> FlightGeometry:
    """:class:`FlightGeometry` of the flight from ``start_m`` [m] to task ``task``, remembered.

    ``positions_m[:k + 1]`` is :func:`aoi_des.model.geometry.sensing_flight`
    of ``k`` slots, element for element.
    """
    x0 = np.asarray(start_m, dtype=float)
    return cache.remember(scenario, ("sensing flight", int(task), x0.tobytes()),
                          lambda: _flight_geometry(scenario, task, x0, cache),
                          any_horizon=True)


def _flight_geometry(scenario: Scenario, task: int, start_m: FloatArray,
                     cache: TransmissionCache) -> FlightGeometry:
    """:class:`FlightGeometry` of the flight from ``start_m`` [m] to task ``task``."""
    target, floor, h_min, h_max, bs, sep = cache.remember(
        scenario, ("sensing target", int(task)), lambda: _sensing_target(scenario, task),
        any_horizon=True)
    xi = float(scenario.sensing.xi_per_m)
    pos, dist, closest, log_failure, closest_log_failure, kmax = _flight_points(
        np.ascontiguousarray(start_m, dtype=float), target, floor, h_min, h_max, bs, sep,
        float(scenario.step_m), xi)
    return FlightGeometry(pos, dist, int(kmax), closest, log_failure, closest_log_failure, xi,
                          float(scenario.sensing.p_th))


def _sensing_target(scenario: Scenario, task: int
                    ) -> tuple[FloatArray, float, float, float, FloatArray, float]:
    """What every sensing flight to task ``task`` reads: the target [m], the sensing height
    (:func:`~aoi_des.model.geometry.sensing_height_m`) and :func:`envelope`'s limits [m],
    as :func:`_flight_points` takes them (a function of the task and the envelope alone;
    the arrays left writeable, which nothing writes: the kernel's one specialization)."""
    target = target_m(scenario, task)
    h_min, h_max, bs, sep = envelope(scenario)
    bs = np.asarray(bs, dtype=float)
    return (target, geo.sensing_height_m(target, h_min, h_max, bs, sep), float(h_min),
            float(h_max), bs, float(sep))


@kernel
def _flight_points(start_m: FloatArray, target: FloatArray, floor_m: float, h_min: float,
                   h_max: float, bs_m: FloatArray, min_separation_m: float, step: float,
                   xi: float) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray,
                                       int]:
    """The arrays of :class:`FlightGeometry` and ``kmax``, from the flight's way-points.

    The way-points of :func:`aoi_des.model.geometry.sensing_flight_waypoints_kernel`,
    ``kmax`` as :func:`aoi_des.model.geometry.max_useful_flight_slots`
    counts it; the positions at the arc lengths ``step k``, ``k = 0..kmax``
    (:func:`aoi_des.model.geometry.positions_along_polyline`'s arithmetic,
    the legs' lengths and running sums as it computes them), their distance
    to the target (eq. (2)'s ``d``), the running closest distance and
    ``ln(1 - p)`` at both distances, element by element (the closest
    distance is one of the distances: its ``ln(1 - p)`` is reused).
    """
    way = geo.sensing_flight_waypoints_kernel(start_m, target, floor_m, h_min, h_max, bs_m,
                                              min_separation_m)
    n_legs = way.shape[0] - 1
    legs = np.empty((max(n_legs, 0), 3))
    seg = np.empty(max(n_legs, 0))
    cum = np.zeros(max(n_legs, 0) + 1)
    for i in range(n_legs):
        for c in range(3):
            legs[i, c] = way[i + 1, c] - way[i, c]
        seg[i] = math.sqrt((legs[i, 0] * legs[i, 0] + legs[i, 1] * legs[i, 1])
                           + legs[i, 2] * legs[i, 2])
        cum[i + 1] = cum[i] + seg[i]
    # polyline_length_m: the legs' lengths summed in order, 0 for one point.
    kmax = math.ceil((cum[n_legs] if n_legs > 0 else 0.0) / step - 1e-9)
    n = kmax + 1
    pos = np.empty((n, 3))
    dist = np.empty(n)
    closest = np.empty(n)
    log_failure = np.empty(n)
    closest_log_failure = np.empty(n)
    total = float(cum[n_legs])
    right = 0  # searchsorted(cum, s, "right"): s never decreases, so it only moves on
    for k in range(n):
        if n_legs == 0:
            for c in range(3):
                pos[k, c] = way[0, c]
        else:
            s = python_min(python_max(step * k, 0.0), total)
            # searchsorted(cum, s, "right") - 1, clipped to a leg.
            while right <= n_legs and cum[right] <= s:
                right += 1
            i = min(max(right - 1, 0), n_legs - 1)
            frac = (s - cum[i]) / seg[i] if seg[i] > 0 else 0.0
            for c in range(3):
                pos[k, c] = way[i, c] + frac * legs[i, c]
        dx, dy, dz = pos[k, 0] - target[0], pos[k, 1] - target[1], pos[k, 2] - target[2]
        d = math.sqrt((dx * dx + dy * dy) + dz * dz)
        dist[k] = d
        log_failure[k] = log_failure_kernel(d, xi)
        if k == 0 or d < closest[k - 1]:
            closest[k], closest_log_failure[k] = d, log_failure[k]
        else:
            closest[k], closest_log_failure[k] = closest[k - 1], closest_log_failure[k - 1]
    return pos, dist, closest, log_failure, closest_log_failure, kmax


@dataclass(frozen=True)
class SensingFlight:
    """The longest useful sensing flight of one cycle, and the exact figures of its designs.

    ``positions_m[k]`` and ``distance_m[k]`` are the UAV position [m] and its
    distance to the target [m] after ``k`` flight slots, ``k = 0..kmax``
    (arrival above the target); ``geometry`` holds them with the figures
    below (shared, read-only).
    """

    scenario: Scenario
    geometry: FlightGeometry
    start_slot: int
    previous_generation: float
    cache: TransmissionCache

    @classmethod
    def of(cls, scenario: Scenario, task: int, start_m: FloatArray, start_slot: int,
           previous_generation: float, cache: TransmissionCache | None) -> SensingFlight:
        cache = cache if cache is not None else TransmissionCache()
        return cls(scenario, flight_geometry(scenario, task, start_m, cache), start_slot,
                   previous_generation, cache)

    @property
    def positions_m(self) -> FloatArray:
        """UAV position [m] after ``k`` flight slots, shape ``(kmax + 1, 3)``."""
        return self.geometry.positions_m

    @property
    def distance_m(self) -> FloatArray:
        """Distance [m] to the target after ``k`` flight slots, ``k = 0..kmax``."""
        return self.geometry.distance_m

    @property
    def kmax(self) -> int:
        """Flight slots to arrive above the target."""
        return self.geometry.kmax

    @property
    def closest_m(self) -> FloatArray:
        """Smallest distance [m] to the target in the first ``k`` slots, ``k = 0..kmax``."""
        return self.geometry.closest_m

    @property
    def attempts(self) -> NDArray[np.int64]:
        """Fewest attempts meeting ``p_th`` after ``k`` flight slots, ``k = 0..kmax``.

        :func:`~aoi_des.model.sensing.attempts_needed` of ``distance_m``
        (element by element, so an element is the scalar call's result).
        """
        return self.geometry.attempts

    def success_probability(self, k: int, w: int) -> float:
        """``P`` of ``w`` attempts after ``k`` flight slots (eq. (3)) [-].

        :func:`~aoi_des.model.sensing.update_success_probability` at
        ``distance_m[k]``, with the same arithmetic on the stored ``ln(1 - p)``.
        """
        if w <= 0:
            return 0.0
        log_q = float(self.geometry.log_failure[k])
        if log_q == -math.inf:  # p >= 1
            return 1.0
        return float(-np.expm1(w * log_q))

    def success_probabilities(self, k: NDArray[np.int64], w: NDArray[np.int64], *,
                              closest: bool = False) -> FloatArray:
        """:meth:`success_probability` element by element (``k``, ``w`` of one shape).

        With ``closest``, at ``closest_m[k]`` instead of ``distance_m[k]``.
        """
        g = self.geometry
        log_q = (g.closest_log_failure if closest else g.log_failure)[k]
        with np.errstate(invalid="ignore"):
            out = -np.expm1(np.asarray(w, dtype=float) * log_q)
        return np.where(w > 0, np.where(log_q == -np.inf, 1.0, out), 0.0)

    def evaluate(self, k: int, w: int, iterations: int = 0, at_least: float | None = None
                 ) -> CycleDesign | None:
        """Exact figures of the design (``k`` flight slots, ``w`` attempts).

        None when it does not meet ``p_th``, cannot deliver by T (without a
        flight when :meth:`TransmissionCache.cannot_deliver` says so), or its
        gain is not finite. With ``at_least`` [slots], also None when its
        ``G_avg`` is below it: the transmission flight then stops at the
        longest upload that would still reach it (:meth:`_slots_to_reach`),
        and a design that reaches it gets its exact figures.
        """
        sc = self.scenario
        T = sc.timing.horizon_slots
        sensing = sc.sensing
        Ts = k + w * sensing.attempt_slots
        budget = T - self.start_slot - Ts
        if budget <= 0:  # no generation before T
            return None
        P = self.success_probability(k, w)
        if P < sensing.p_th:
            return None
        need = w * sensing.data_per_attempt_bits
        if at_least is not None:
            budget = min(budget, self._slots_to_reach(P, Ts, budget, at_least))
        if budget < 1:
            return None
        cache = self.cache
        start = self.geometry.positions_m[k]
        # A stored flight that answers the request is used as it is; the test
        # without flying is then needed only where its upload is longer than
        # the budget (a delivery within the budget is never refused by it).
        prof = cache.stored_profile(sc, start, need, budget)
        stored = prof is not None
        if prof is None:
            if cache.cannot_deliver(sc, need, budget, start):
                return None
            prof = cache.profile(sc, start, need, max_slots=budget, give_up=True)
            if not prof.covers(need, budget):
                return None  # the flight gave up: the data cannot be sent within the budget
        tt, G = _upload_gain(prof.cum_bits[:, 0], float(prof.tail_bits[0]), float(need), P, Ts,
                             self.start_slot, self.previous_generation, T)
        if stored and tt > budget and cache.cannot_deliver(sc, need, budget, start):
            return None
        if not math.isfinite(G) or (at_least is not None and G < at_least):
            return None
        return CycleDesign(k, w, tt, P, G, iterations)

    def may_deliver(self, ks: NDArray[np.int64]) -> NDArray[np.bool_]:
        """Per flight of ``ks`` [slots] with its fewest attempts meeting ``p_th``, whether
        :meth:`evaluate` gets past its checks before the transmission flight.

        False where ``evaluate(k, attempts[k])`` would return None without
        flying: the cycle would not generate before T, ``P < p_th``, or
        :meth:`TransmissionCache.cannot_deliver` (as armed now; armed later,
        it only refuses more). The same arithmetic, compiled
        (:func:`_may_deliver`), for the searches that try many designs of
        which most cannot fit (the last cycles of a horizon).
        """
        sc = self.scenario
        bound = self.cache.slot_bits_bound(sc)
        c = self.cache.flight_constants(sc)
        g = self.geometry
        return _may_deliver(np.ascontiguousarray(ks, dtype=np.int64), g.distance_m,
                            g.log_failure, g.positions_m, float(sc.sensing.xi_per_m),
                            float(sc.sensing.p_th), int(self.start_slot), int(sc.horizon_slots),
                            int(sc.sensing.attempt_slots),
                            float(sc.sensing.data_per_attempt_bits),
                            -1.0 if bound is None else float(bound), c.kind, c.channel, c.link,
                            c.bs_x, c.bs_y)

    def _slots_to_reach(self, P: float, Ts: int, budget: int, at_least: float) -> int:
        """The longest upload [slots] (at most ``budget``) with which ``G_avg >= at_least``.

        ``G_avg`` (eq. (13), :func:`average_gain`'s arithmetic) falls as the
        upload lengthens when the age factor ``g - g_prev`` is positive: the
        search is a bisection on the computed values (:func:`_slots_to_reach`).
        ``budget`` when the factor is not positive (no bound then).
        """
        return int(_slots_to_reach(float(P), int(Ts), int(budget), float(at_least),
                                   int(self.start_slot), float(self.previous_generation),
                                   int(self.scenario.horizon_slots)))


def no_design_delivers(scenario: Scenario, start_m: FloatArray, start_slot: int,
                       cache: TransmissionCache) -> bool:
    """Whether no design of any task's cycle from ``start_m`` [m] at ``start_slot`` delivers by T.

    True only when :meth:`SensingFlight.evaluate` would return None for
    every design (``k`` flight slots, ``omega`` attempts) of every task
    from there, so that an optimizer may answer None without looking at
    one. A design that meets ``p_th`` makes at least ``omega_0`` attempts
    (:func:`fewest_attempts_kernel`), so it generates after ``omega_0 t0`` slots
    or more and sends ``omega_0`` attempts' data or more. Its sensing point
    lies within ``k`` steps of ``start_m`` (the flight moves ``v_max t_0``
    per slot along its way-points) and its upload moves no faster, so the
    upload's slot ``j`` is flown at least ``rho_0 - (k + j) v_max t_0``
    from the antenna and at most ``z_0 + (k + j) v_max t_0`` high: its slots
    carry no more bits than the first ``k + budget <= T - t - omega_0 t0``
    slots of a flight from ``start_m`` would at the bound of
    :func:`~aoi_des.planning.transmission.cannot_reach` (the bound of each
    slot grows as the distance falls and the height rises, and the first
    ``k`` add bits). When those cannot carry ``omega_0`` attempts' data,
    none of the designs delivers in time. False before the cache's bound is
    armed (:meth:`TransmissionCache.cannot_deliver`).
    """
    bound = cache.slot_bits_bound(scenario)
    if bound is None:
        return False
    sens = scenario.sensing
    c = cache.flight_constants(scenario)
    return bool(_no_design_delivers(
        c.kind, c.channel, c.link, bound, c.bs_x, c.bs_y, np.asarray(start_m, dtype=float),
        int(start_slot), int(scenario.horizon_slots), float(scenario.uav.min_height_m),
        float(sens.xi_per_m), float(sens.p_th), int(sens.attempt_slots),
        float(sens.data_per_attempt_bits)))


@kernel
def fewest_attempts_kernel(start_height_m: float, h_min: float, xi: float, p_th: float) -> int:
    """A lower bound on the attempts of any design that meets ``p_th`` from a start at
    ``start_height_m`` [m] (:func:`no_design_delivers`).

    Every point of a sensing flight is at least ``d = min(h_min, start
    height)`` above the ground, so at least ``d`` from its target: one
    attempt there succeeds with ``p <= exp(-xi d)``, and ``omega`` attempts
    with at most the ``P`` of ``omega`` attempts at ``d``. So a design that
    meets ``p_th`` makes at least the fewest attempts that meet it at ``d``
    (:func:`~aoi_des.model.sensing.attempts_needed_kernel`), one fewer when
    the ``P`` of one fewer at ``d`` is within ``1e-12`` of ``p_th`` (a
    margin over the rounding of the computed ``P``, which the designs'
    checks compare).
    """
    d = python_max(python_min(h_min, start_height_m), 0.0)
    w = attempts_needed_kernel(d, xi, p_th)
    if w > 1 and not -math.expm1((w - 1) * log_failure_kernel(d, xi)) < p_th * (1 - 1e-12):
        w -= 1
    return max(w, 1)


@kernel
def _no_design_delivers(kind: int, channel: FloatArray, link: FloatArray, cap: float,
                        bs_x: float, bs_y: float, start_m: FloatArray, start_slot: int,
                        horizon: int, h_min: float, xi: float, p_th: float, t0: int,
                        D: float) -> bool:
    """:func:`no_design_delivers` in one compiled call (``D`` the data per attempt [bit])."""
    w0 = fewest_attempts_kernel(start_m[2], h_min, xi, p_th)
    rest = horizon - start_slot - w0 * t0
    if rest <= 0:
        return True
    return cannot_reach(kind, channel, link, cap, bs_x, bs_y, start_m, w0 * D, rest)


@kernel
def _upload_gain(cum_bits: FloatArray, tail_bits: float, need_bits: float, P: float, Ts: int,
                 start_slot: int, previous_generation: float, horizon: int
                 ) -> tuple[float, float]:
    """``(T_t, G_avg)`` [slots] of a design whose upload the running sums ``cum_bits`` carry.

    :meth:`~aoi_des.planning.transmission.TransmissionProfile.delivery_offset_scalar`
    of the need (:func:`~aoi_des.planning.transmission.delivery_offset_kernel`)
    and :func:`_average_gain_scalar` of the design, in one compiled call.
    """
    tt = delivery_offset_kernel(cum_bits, tail_bits, need_bits)
    return tt, _average_gain_scalar(P, Ts, Ts + tt, start_slot, previous_generation, horizon)


@kernel
def _slots_to_reach(P: float, Ts: int, budget: int, at_least: float, start_slot: int,
                    previous_generation: float, horizon: int) -> int:
    """:meth:`SensingFlight._slots_to_reach`'s bisection, compiled (the same arithmetic)."""
    if (start_slot + Ts) - previous_generation <= 0 or _average_gain_scalar(
            P, Ts, Ts + budget, start_slot, previous_generation, horizon) >= at_least:
        return budget
    lo, hi = 0, budget  # reaches(lo) or lo == 0; not reaches(hi)
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if _average_gain_scalar(P, Ts, Ts + mid, start_slot, previous_generation,
                                horizon) >= at_least:
            lo = mid
        else:
            hi = mid
    return lo


@kernel
def _may_deliver(ks: NDArray[np.int64], distance_m: FloatArray, log_failure: FloatArray,
                 positions_m: FloatArray, xi: float, p_th: float, start_slot: int, horizon: int,
                 t0: int, D: float, bound: float, kind: int, channel: FloatArray,
                 link: FloatArray, bs_x: float, bs_y: float) -> NDArray[np.bool_]:
    """:meth:`SensingFlight.may_deliver`: the checks of :meth:`SensingFlight.evaluate`.

    ``attempts_at`` (:func:`~aoi_des.model.sensing.attempts_needed_kernel`),
    :meth:`SensingFlight.success_probability` and
    :meth:`TransmissionCache.cannot_deliver` from the sensing point
    (``bound`` [bit per slot], < 0 when not armed; ``kind`` to ``bs_y`` the
    flight's constants, :func:`~aoi_des.planning.transmission.flight_constants`)
    in the same order, with the same operations.
    """
    out = np.zeros(ks.shape[0], dtype=np.bool_)
    for i in range(ks.shape[0]):
        k = ks[i]
        w = attempts_needed_kernel(distance_m[k], xi, p_th)
        if start_slot + k + w * t0 >= horizon:
            continue
        if w <= 0:
            P = 0.0
        else:
            log_q = log_failure[k]
            P = 1.0 if log_q == -math.inf else -math.expm1(w * log_q)
        if P < p_th:
            continue
        budget = horizon - start_slot - k - w * t0
        if budget < 1:
            continue
        if bound >= 0 and cannot_reach(kind, channel, link, bound, bs_x, bs_y, positions_m[k],
                                       w * D, budget):
            continue
        out[i] = True
    return out

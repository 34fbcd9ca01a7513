"""The paper's iterative sensing / transmission optimization of one cycle (Section IV-C).

:func:`optimize_cycle_paper` alternates a sensing step (the best flight
time and attempts for a fixed transmission time, with the flight time of the
transcendental equation (17), :func:`~aoi_des.model.sensing.optimal_flight_time`)
and a transmission step (the rate-gradient flight from the new sensing
point). :mod:`aoi_des.planning.cycle` registers it as the method ``"paper"``.

References
----------
.. [1] S. Zhang, H. Zhang, L. Song, Z. Han and H. V. Poor, "Sensing and
   Communication Tradeoff Design for AoI Minimization in a Cellular Internet
   of UAVs", Section IV (eqs. (15)-(17), Remark 1, Proposition 1).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from aoi_des.model.arrays import FloatArray
from aoi_des.model.jit import kernel, python_min
from aoi_des.model.sensing import (
    P_ROUNDS_TO_ONE,
    attempt_success_probability,
    flight_times_kernel,
)
from aoi_des.planning.cycle_design import CycleDesign, SensingFlight, no_design_delivers
from aoi_des.planning.transmission_cache import TransmissionCache

if TYPE_CHECKING:
    from aoi_des.config.scenario import Scenario

__all__ = ["TIGHT_BLOCK_SLOTS", "optimize_cycle_paper"]


def _with_iterations(design: CycleDesign, iterations: int) -> CycleDesign:
    """``dataclasses.replace(design, iterations=iterations)``, without its generic machinery."""
    return CycleDesign(design.flight_slots, design.attempts, design.transmission_slots,
                       design.success_probability, design.average_gain, iterations)


def _paper_initial_design(f: SensingFlight) -> CycleDesign | None:
    """Step 1 of the paper's method: fly to the target, fewest attempts meeting ``p_th``."""
    current = f.evaluate(f.kmax, f.geometry.attempts_at(f.kmax))
    if current is not None:
        return current
    # Not even the closest sensing point delivers in time (the horizon is
    # about to end): try shorter flights, on a coarse grid of flight times
    # (each candidate costs a transmission flight). Those that evaluate would
    # refuse before flying are skipped (most of them, at the end of a horizon).
    grid = f.geometry.shorter_flights()
    for k, ok in zip(grid.tolist(), f.may_deliver(grid).tolist(), strict=True):
        if not ok:
            continue
        current = f.evaluate(k, f.geometry.attempts_at(k))
        if current is not None:
            return current
    return None


def _sensing_times(f: SensingFlight, transmission_slots: float) -> FloatArray:
    """The sensing times ``T_s`` [slots] the sensing step enumerates (empty when none fits).

    Up to the remaining horizon, and no more attempts than make ``P`` round
    to 1 at the closest point (:func:`_last_sensing_time`).
    """
    return np.arange(f.scenario.sensing.attempt_slots,
                     _last_sensing_time(f, transmission_slots) + 1, dtype=float)


def _last_sensing_time(f: SensingFlight, transmission_slots: float) -> int:
    """The last sensing time [slots] of :func:`_sensing_times` (below ``t0``: none fits).

    The remaining horizon, or the flight to the closest point and the most
    attempts worth making (those that make ``P`` round to 1 there, or the
    fewest meeting ``p_th`` at the start), plus one attempt; the attempts, a
    function of the flight's geometry alone, are remembered on it.
    """
    sc = f.scenario
    g = f.geometry
    cap = g.sensing_cap
    if cap is None:
        t0 = sc.sensing.attempt_slots
        p_best = float(attempt_success_probability(g.distance_m[g.kmax], sc.sensing.xi_per_m))
        wcap_close = math.ceil(math.log(P_ROUNDS_TO_ONE) / math.log1p(-min(p_best, 1 - 1e-16))) \
            if p_best < 1 else 1
        cap = g.sensing_cap = g.kmax + max(wcap_close, g.attempts_at(0)) * t0 + t0
    return int(min(sc.timing.horizon_slots - f.start_slot - transmission_slots, cap))


def _step_designs(f: SensingFlight, Ts: FloatArray, transmission_slots: float
                  ) -> tuple[FloatArray, NDArray[np.int64], NDArray[np.int64]]:
    """``(G_avg, k, omega)`` of the sensing step's design at each sensing time of ``Ts``.

    The flight time of eq. (17) (:func:`~aoi_des.model.sensing.optimal_flight_time`,
    through the cache's memory of solved sensing times) rounded to the better
    neighbouring slot with the true clipped geometry, ``omega = floor((T_s - k) / t0)``; ``G_avg``
    is ``-inf`` below ``p_th`` or when the delivery passes T. Each row
    depends on its own ``T_s`` only: :func:`_row_design` of every row.
    """
    n = len(Ts)
    G, k, w = np.full(n, -np.inf), np.zeros(n, dtype=np.int64), np.zeros(n, dtype=np.int64)
    if n:
        c, x, done = _step_constants(f, Ts, transmission_slots)
        for i in range(n):
            G[i], k[i], w[i] = _row_design(c, f.geometry.log_failure, x, done, float(Ts[i]))
    return G, k, w


def _step_constants(f: SensingFlight, Ts: FloatArray, transmission_slots: float
                    ) -> tuple[FloatArray, FloatArray, NDArray[np.bool_]]:
    """The constants :func:`_row_design` reads, and the eq. (17) memory of the start distance."""
    sc = f.scenario
    d0 = float(f.distance_m[0])
    x, done = f.cache.flight_time_memory(sc, d0, int(Ts[-1]) + 1)
    c = np.array([sc.horizon_slots, sc.sensing.attempt_slots, sc.sensing.p_th, f.kmax,
                  f.start_slot, f.previous_generation, transmission_slots, d0,
                  sc.sensing.xi_per_m, sc.step_m], dtype=float)
    return c, x, done


@kernel
def _row_design(c: FloatArray, log_failure: FloatArray, x: FloatArray, done: NDArray[np.bool_],
                Ts: float) -> tuple[float, int, int]:
    """``(G_avg, k, omega)`` of the sensing step's design at the sensing time ``Ts`` [slots].

    ``c`` holds ``(T, t0, p_th, kmax, t, g_prev, T_t, d, xi, v_max t_0)``
    (:func:`_step_constants`); ``x``, ``done`` the memory of eq. (17)'s
    flight times at this distance by sensing time, filled here. The
    arithmetic of :meth:`SensingFlight.success_probabilities` and
    :func:`~aoi_des.planning.cycle_design.average_gain` on the two
    neighbouring slots of the flight time, the better kept (the floor on
    equal gains).
    """
    T, t0, p_th, kmax, start, g_prev, Tt = c[0], c[1], c[2], c[3], c[4], c[5], c[6]
    j = int(Ts)
    if not done[j]:
        row = np.empty(1)
        flight_times_kernel(np.array([Ts]), c[7], c[8], c[9], row)
        x[j] = row[0]
        done[j] = True
    k_hi = python_min(kmax, Ts - t0)
    best_G, best_k, best_w = -math.inf, 0, 0
    for side in range(2):
        xk = np.floor(x[j]) if side == 0 else np.ceil(x[j])  # floats: no int overflow
        k = int(min(max(xk, 0.0), k_hi))  # np.clip on whole numbers
        w = int((Ts - k) // t0)
        log_q = log_failure[k]
        if w > 0:
            P = 1.0 if log_q == -math.inf else -math.expm1(w * log_q)
        else:
            P = 0.0
        ts = float(k + w * t0)
        D = ts + Tt
        d = start + D
        if P >= p_th and d <= T and math.isfinite(D) and D > 0:
            G = P * ((start + ts) - g_prev) * (T - d + 1) / D
        else:
            G = -math.inf
        if side == 0 or G > best_G:
            best_G, best_k, best_w = G, k, w
    return best_G, best_k, best_w


@kernel
def _bound_of_row(c: FloatArray, P: float, ts_r: float) -> float:
    """Eq. (13) with ``P`` [-] at the best sensing time of ``(ts_r - t0, ts_r]`` [slots].

    0 when the age factor is not positive, ``-inf`` when no design of the
    row can be feasible (``P < p_th`` or every delivery after T): the
    arithmetic of :func:`~aoi_des.planning.cycle_design.average_gain`,
    monotone in ``P``.
    """
    return _bound_of_span(c, P, ts_r - c[1] + 1.0, ts_r)


@kernel
def _bound_of_span(c: FloatArray, P: float, ts_a: float, ts_b: float) -> float:
    """:func:`_bound_of_row`'s bound over the sensing times ``ts_a..ts_b`` [slots] (whole numbers).

    The largest of ``max(G_avg, 0)`` at ``P`` over the feasible sensing
    times, each computed as the row's bound computes it; ``-inf`` when
    ``P < p_th`` or none is feasible.
    """
    T, p_th, start, g_prev, Tt = c[0], c[2], c[4], c[5], c[6]
    if not P >= p_th:
        return -math.inf
    b = -math.inf
    for j in range(int(ts_b - ts_a) + 1):
        ts = ts_b - float(j)
        D = ts + Tt
        d = start + D
        if d <= T and math.isfinite(D) and D > 0:
            G = P * ((start + ts) - g_prev) * (T - d + 1) / D
            if math.isfinite(G):
                b = max(b, max(G, 0.0))
    return b


@kernel
def _cheap_probability(c: FloatArray, closest_log_failure: FloatArray, ts_r: float) -> float:
    """``P`` of :func:`_gain_bounds`: ``floor(T_s / t0)`` attempts at the closest point [-]."""
    t0, kmax = c[1], c[3]
    k_cap = int(min(kmax, ts_r - t0))
    w = int(ts_r) // int(t0)  # floor(ts_r / t0) of whole numbers, exactly
    log_q = closest_log_failure[k_cap]
    if w > 0:
        return 1.0 if log_q == -math.inf else -math.expm1(w * log_q)
    return 0.0


@kernel
def _gain_bounds(c: FloatArray, closest_log_failure: FloatArray, Ts: FloatArray) -> FloatArray:
    """:func:`_step_gain_bounds` of every sensing time (``c`` of :func:`_step_constants`)."""
    bound = np.empty(Ts.shape[0])
    for r in range(Ts.shape[0]):
        P = _cheap_probability(c, closest_log_failure, Ts[r])
        bound[r] = _bound_of_row(c, P * (1 + 1e-12), Ts[r])
    return bound


#: Flight slots per block of the tighter bound of :func:`_tight_gain_bound`.
TIGHT_BLOCK_SLOTS = 4


@kernel
def _tight_probability(c: FloatArray, closest_log_failure: FloatArray, ts_r: float) -> float:
    """``P`` of :func:`_tight_gain_bound` at the sensing time ``ts_r`` [slots] (no margin)."""
    t0, kmax = int(c[1]), c[3]
    k_cap = int(min(kmax, ts_r - c[1]))
    m = int(ts_r)
    e = 0.0
    for ka in range(0, k_cap + 1, TIGHT_BLOCK_SLOTS):
        # floor((ts_r - ka) / t0) of whole numbers, exactly, in integers.
        w = (m - ka) // t0
        if w <= 0:
            break  # fewer attempts further on: P = 0
        log_q = closest_log_failure[min(ka + TIGHT_BLOCK_SLOTS - 1, k_cap)]
        if log_q == -math.inf:
            return 1.0
        e = min(e, w * log_q)
    return -math.expm1(e)


@kernel
def _tight_probability_at(c: FloatArray, closest_log_failure: FloatArray, memory: FloatArray,
                          ts_r: float) -> float:
    """:func:`_tight_probability`, remembered in ``memory`` by sensing time (nan: not yet).

    It is a function of the flight's geometry (``closest_log_failure``,
    ``t0``, ``kmax``) and the sensing time alone, not of the cycle's start,
    previous generation or transmission time: every cycle that starts from
    the same point for the same task shares it (the geometry's memory,
    :meth:`~aoi_des.planning.cycle_design.FlightGeometry.tight_memory`).
    Sensing times past the end of ``memory`` are computed each time.
    """
    j = int(ts_r)
    if j < memory.shape[0]:
        P = memory[j]
        if not math.isnan(P):
            return P
        P = _tight_probability(c, closest_log_failure, ts_r)
        memory[j] = P
        return P
    return _tight_probability(c, closest_log_failure, ts_r)


@kernel
def _tight_gain_bound(c: FloatArray, closest_log_failure: FloatArray, ts_r: float) -> float:
    """A tighter upper bound than :func:`_gain_bounds`'s on the ``G_avg`` of one row [slots].

    The row's design flies ``k <= k_cap = min(kmax, T_s - t0)`` slots and
    makes ``floor((T_s - k) / t0)`` attempts; on each block ``[k_a, k_b]`` of
    :data:`TIGHT_BLOCK_SLOTS` flight slots, no more than ``floor((T_s - k_a)
    / t0)`` attempts, none closer than the closest point of the first
    ``k_b`` slots. So the exponent ``omega ln(1 - p)`` of the design's ``P``
    is at least the smallest of the blocks' ``floor((T_s - k_a) / t0)
    ln(1 - p_closest(k_b))`` (a product of factors each bounded, rounded
    monotonically: it holds for the computed values), and ``P`` at most
    ``-expm1`` of it, taken 1e-12 larger as in :func:`_gain_bounds`. The
    gain factor is bounded as there.
    """
    P = _tight_probability(c, closest_log_failure, ts_r)
    return _bound_of_row(c, P * (1 + 1e-12), ts_r)


@kernel
def _bound_of_block_span(c: FloatArray, P: float, ts_a: float, ts_b: float) -> float:
    """An upper bound on :func:`_bound_of_span` [slots], in O(1) operations.

    Eq. (13)'s three factors bounded one by one over the sensing times
    ``ts_a..ts_b``: the age factor ``g - g_prev`` at ``ts_b`` (it grows with
    ``T_s``), ``T - d + 1`` and the duration ``D`` at ``ts_a`` (``d`` and
    ``D`` grow with ``T_s``). Each factor is computed as
    :func:`_bound_of_span` computes it, and rounding is monotone, so the
    product bounds every computed ``max(G_avg, 0)`` of the span: a feasible
    sensing time with a positive age factor has ``0 <= P (g - g_prev) <=
    P (g_b - g_prev)``, ``1 <= T - d + 1 <= T - d_a + 1`` and ``D >= D_a >
    0``. ``-inf`` when ``ts_a`` is not feasible (then none is: ``d`` only
    grows); :func:`_bound_of_span` itself when ``D_a`` is not positive or
    the product not finite.
    """
    T, p_th, start, g_prev, Tt = c[0], c[2], c[4], c[5], c[6]
    if not P >= p_th:
        return -math.inf
    D = ts_a + Tt
    d = start + D
    if not (math.isfinite(D) and D > 0):
        return _bound_of_span(c, P, ts_a, ts_b)
    if not d <= T:
        return -math.inf
    G = P * ((start + ts_b) - g_prev) * (T - d + 1) / D
    if not math.isfinite(G):
        return _bound_of_span(c, P, ts_a, ts_b)
    return max(G, 0.0)


#: Sensing times per block of the sensing step's first bounds (:func:`_block_bound`).
ROW_BLOCK = 32


@kernel
def _block_bound(c: FloatArray, closest_log_failure: FloatArray, Ts: FloatArray, lo: int,
                 hi: int, tight: bool) -> float:
    """An upper bound on the ``G_avg`` of every row ``lo..hi - 1`` [slots].

    The rows' sensing times are consecutive whole numbers, so every design
    of the block flies no further and makes no more attempts than one of
    its last row, ``T_s = Ts[hi - 1]``: ``P`` is at most the last row's
    bound on ``P`` (:func:`_gain_bounds`'s, or with ``tight``
    :func:`_tight_gain_bound`'s; each grows with ``T_s``), and the bound is
    :func:`_bound_of_block_span`'s at that ``P`` over the sensing times of
    all the rows (at least :func:`_bound_of_row`'s of each, whose
    arithmetic is monotone in ``P``): at least every row's own bound of the
    same kind.
    """
    return _block_bound_at(c, closest_log_failure, np.empty(0), Ts, lo, hi, tight)


@kernel
def _block_bound_at(c: FloatArray, closest_log_failure: FloatArray, memory: FloatArray,
                    Ts: FloatArray, lo: int, hi: int, tight: bool) -> float:
    """:func:`_block_bound`, the tight ``P`` through :func:`_tight_probability_at`'s memory."""
    ts_hi = Ts[hi - 1]
    P = _tight_probability_at(c, closest_log_failure, memory, ts_hi) if tight \
        else _cheap_probability(c, closest_log_failure, ts_hi)
    return _bound_of_block_span(c, P * (1 + 1e-12), Ts[lo] - c[1] + 1.0, ts_hi)


@kernel
def _heap_push(keys: FloatArray, items: NDArray[np.int64], size: int, key: float, item: int
               ) -> None:
    """Add ``(key, item)`` to the max-heap of the first ``size`` entries."""
    i = size
    while i > 0:
        parent = (i - 1) // 2
        if not keys[parent] < key:
            break
        keys[i], items[i] = keys[parent], items[parent]
        i = parent
    keys[i], items[i] = key, item


@kernel
def _sift_down(keys: FloatArray, items: NDArray[np.int64], size: int, i: int) -> None:
    """Move entry ``i`` of the max-heap of ``size`` entries down to its place."""
    key, item = keys[i], items[i]
    while True:
        child = 2 * i + 1
        if child >= size:
            break
        if child + 1 < size and keys[child + 1] > keys[child]:
            child += 1
        if not keys[child] > key:
            break
        keys[i], items[i] = keys[child], items[child]
        i = child
    keys[i], items[i] = key, item


@kernel
def _heap_pop(keys: FloatArray, items: NDArray[np.int64], size: int) -> None:
    """Drop the top of the max-heap, ``size`` entries left after (the last moves down)."""
    if size > 0:
        keys[0], items[0] = keys[size], items[size]
        _sift_down(keys, items, size, 0)


@kernel
def _push_live(keys: FloatArray, items: NDArray[np.int64], size: int, key: float, item: int,
               best: float) -> int:
    """:func:`_heap_push` unless ``key`` is ``-inf`` or below ``best`` (never taken); the size."""
    if key > -math.inf and not key < best:
        _heap_push(keys, items, size, key, item)
        return size + 1
    return size


# What an entry of _best_row's heap bounds (its item is 4 x index + kind).
_BLOCK, _BLOCK_TIGHT, _ROW, _ROW_TIGHT = 0, 1, 2, 3


@kernel
def _best_row(c: FloatArray, log_failure: FloatArray, closest_log_failure: FloatArray,
              x: FloatArray, done: NDArray[np.bool_], Ts: FloatArray, memory: FloatArray
              ) -> tuple[int, int, int, int]:
    """The row of largest ``G_avg`` (the first of equals), solving the rows by falling bound.

    Best first on bounds refined lazily, in one max-heap: blocks of
    :data:`ROW_BLOCK` rows by their bound (:func:`_block_bound`), then by
    its tighter form; a block taken from the heap puts its rows in by
    their cheap bounds (:func:`_gain_bounds`), a row taken gets its tighter
    bound (:func:`_tight_gain_bound`), and a row taken with that bound is
    solved (:func:`_row_design`); until every bound left is below the best
    ``G_avg`` found. An entry's key is the smallest of its bounds and those
    of the entries it came from (each bounds it). Every row left out has a
    smaller gain than the best, and every row that could equal it was
    solved, so the pick is the full enumeration's. Returns ``(row, k,
    omega, solved)``, ``row = -1`` when no row has a finite gain. ``memory``
    remembers the tighter bounds' ``P`` (:func:`_tight_probability_at`).
    """
    n = Ts.shape[0]
    consecutive = n == 0 or Ts[n - 1] - Ts[0] == n - 1
    block = ROW_BLOCK if consecutive else 1  # a block's bound needs consecutive rows
    n_blocks = (n + block - 1) // block
    cap = 2 * (n_blocks + n) + 1
    keys = np.empty(cap)
    items = np.empty(cap, dtype=np.int64)
    size = 0
    for b in range(n_blocks):
        key = _block_bound_at(c, closest_log_failure, memory, Ts, b * block,
                              min(n, (b + 1) * block), False)
        if key > -math.inf:
            keys[size], items[size] = key, 4 * b + _BLOCK
            size += 1
    for i in range(size // 2 - 1, -1, -1):
        _sift_down(keys, items, size, i)
    best_G, best_i, best_k, best_w = -math.inf, -1, 0, 0
    solved = 0
    while size:
        key = keys[0]
        if key < best_G:
            break
        item = items[0]
        size -= 1
        _heap_pop(keys, items, size)
        kind, i = item % 4, item // 4
        if kind == _ROW_TIGHT:
            G, k, w = _row_design(c, log_failure, x, done, Ts[i])
            solved += 1
            if G > best_G or (G == best_G and G > -math.inf and i < best_i):
                best_G, best_i, best_k, best_w = G, i, k, w
            continue
        if kind == _BLOCK_TIGHT:
            for r in range(i * block, min(n, (i + 1) * block)):
                P = _cheap_probability(c, closest_log_failure, Ts[r])
                v = min(key, _bound_of_row(c, P * (1 + 1e-12), Ts[r]))
                size = _push_live(keys, items, size, v, 4 * r + _ROW, best_G)
        elif kind == _BLOCK:
            v = _block_bound_at(c, closest_log_failure, memory, Ts, i * block,
                                min(n, (i + 1) * block), True)
            size = _push_live(keys, items, size, min(key, v), 4 * i + _BLOCK_TIGHT, best_G)
        else:
            P = _tight_probability_at(c, closest_log_failure, memory, Ts[i])
            v = _bound_of_row(c, P * (1 + 1e-12), Ts[i])  # _tight_gain_bound's
            size = _push_live(keys, items, size, min(key, v), 4 * i + _ROW_TIGHT, best_G)
    return best_i, best_k, best_w, solved


def _step_gain_bounds(f: SensingFlight, Ts: FloatArray, transmission_slots: float
                      ) -> FloatArray:
    """An upper bound on the ``G_avg`` of :func:`_step_designs` at each sensing time [slots].

    A design of sensing time ``T_s`` makes ``omega <= floor(T_s / t0)``
    attempts after a flight of ``k <= min(kmax, T_s - t0)`` slots, none
    closer than the closest point of the flight's first ``min(kmax, T_s -
    t0)`` slots, so its ``P`` is at most that of ``floor(T_s / t0)``
    attempts there (taken 1e-12 larger, a margin over the rounding of the
    two evaluations); its own sensing time ``k + omega t0`` lies in
    ``(T_s - t0, T_s]``. The bound is eq. (13) with that ``P`` at the best
    of those sensing times (0 when the age factor is not positive),
    ``-inf`` where no design of the row can be feasible. The arithmetic is
    that of :func:`~aoi_des.planning.cycle_design.average_gain`, whose every
    operation is monotone in ``P``, so the bound holds for the computed
    values, not only the exact ones (:func:`_gain_bounds`).
    """
    c, _, _ = _step_constants(f, Ts, transmission_slots)
    return _gain_bounds(c, f.geometry.closest_log_failure, np.asarray(Ts, dtype=float))


#: The tighter bounds' memory of a flight asked for once: none (empty, so never written).
_NO_MEMORY = np.empty(0)


def _paper_sensing_step(f: SensingFlight, transmission_slots: float) -> tuple[int, int] | None:
    """Step 2 of the paper's method: the best (k, omega) for a fixed ``T_t``.

    Enumerates the sensing times ``T_s`` (O(T)), takes the flight time of
    each from eq. (17), rounded to the better neighbouring slot with the true
    clipped geometry, and ``omega = floor((T_s - T_s^f) / t0)``; keeps the
    largest ``G_avg`` with ``P >= p_th`` (the first of equals). None when no
    sensing time fits.

    Eq. (17) is solved only where the design can win: the rows are solved
    in the order of the upper bounds of :func:`_step_gain_bounds`, largest
    first, until the next bound is below the best ``G_avg`` found
    (:func:`_best_row`; on the paper scenario about one row in twelve). The
    rows left out are below the best, so the pick is the one of the full
    enumeration (the equation is solved element by element: a subset gives
    the same numbers). The sensing times and the constants of
    :func:`_step_constants` are laid out in the compiled call
    (:func:`_best_step_row`).
    """
    sc = f.scenario
    t0 = sc.sensing.attempt_slots
    ts_max = _last_sensing_time(f, transmission_slots)
    if ts_max < t0:
        return None
    g = f.geometry
    memory = g.tight_memory
    if memory is None:
        # The first sensing step from this point: no memory (most flights of
        # a DP's model are asked for once); from the second on, one for every
        # sensing time the step can ask for.
        memory = g.tight_memory = _NO_MEMORY
    elif memory is _NO_MEMORY:
        memory = g.tight_memory = np.full(int(g.sensing_cap or 0) + 1, np.nan)
    d0 = float(g.distance_m[0])
    x, done = f.cache.flight_time_memory(sc, d0, ts_max + 1)
    sens = sc.sensing
    i, k, w = _best_step_row(g.log_failure, g.closest_log_failure, x, done, memory,
                             sc.timing.horizon_slots, t0, sens.p_th, g.kmax, f.start_slot,
                             f.previous_generation, transmission_slots, d0, sens.xi_per_m,
                             sc.step_m, ts_max)
    if i < 0:
        return None
    return k, w


@kernel
def _best_step_row(log_failure: FloatArray, closest_log_failure: FloatArray, x: FloatArray,
                   done: NDArray[np.bool_], memory: FloatArray, T: float, t0: float,
                   p_th: float, kmax: float, start: float, g_prev: float, Tt: float, d0: float,
                   xi: float, step: float, ts_max: int) -> tuple[int, int, int]:
    """:func:`_best_row` of the sensing times ``t0..ts_max`` [slots]: ``(row, k, omega)``.

    The sensing times as :func:`_sensing_times` lays them out and the
    constants as :func:`_step_constants` does (every one a float);
    ``memory`` that of :func:`_tight_probability_at` for this flight.
    """
    Ts = np.empty(max(int(ts_max) - int(t0) + 1, 0))
    for r in range(Ts.shape[0]):
        Ts[r] = float(int(t0) + r)
    c = np.empty(10)
    c[0], c[1], c[2], c[3], c[4] = float(T), float(t0), float(p_th), float(kmax), float(start)
    c[5], c[6], c[7], c[8], c[9] = float(g_prev), float(Tt), float(d0), float(xi), float(step)
    i, k, w, _ = _best_row(c, log_failure, closest_log_failure, x, done, Ts, memory)
    return i, k, w


def optimize_cycle_paper(
    scenario: Scenario, task: int, start_m: FloatArray, start_slot: int,
    previous_generation: float, *, cache: TransmissionCache | None = None,
) -> CycleDesign | None:
    """The paper's iterative sensing / transmission optimization (Section IV-C).

    1. Start from the design that flies to the point above the target and
       makes the fewest attempts meeting ``p_th`` there; compute its
       transmission time ``T_t``.
    2. Sensing step, ``T_t`` fixed (:func:`_paper_sensing_step`): for every
       sensing time ``T_s``, the flight time from eq. (17), and the attempts
       that fill the rest of ``T_s``; keep the ``T_s`` with the largest
       ``G_avg`` and ``P >= p_th``.
    3. Transmission step: recompute the transmission from the new sensing
       position, giving a new ``T_t`` and the design's true ``G_avg``.
    4. Repeat 2-3 until ``G_avg`` changes by less than the relative
       tolerance ``planner.tolerance`` (Proposition 1) or
       ``planner.max_iterations``; return the best design seen (Proposition
       1 claims monotone growth; when an iteration lowers ``G_avg`` the
       previous design is kept and the loop stops).

    Parameters
    ----------
    scenario, task, start_m, start_slot, previous_generation, cache
        As in :func:`optimize_cycle`; the transmission flights of all the
        iterations share the cache.

    Returns
    -------
    CycleDesign or None
        None when no design delivers by T.

    References
    ----------
    Section IV of [1]: eqs. (15)-(17), Remark 1 (IV-A2), the algorithm (IV-C),
    Proposition 1 (IV-D).
    """
    cache = cache if cache is not None else TransmissionCache()
    if no_design_delivers(scenario, start_m, start_slot, cache):
        return None  # the last cycles of a horizon: proved without a flight
    f = SensingFlight.of(scenario, task, start_m, start_slot, previous_generation, cache)
    current = _paper_initial_design(f)
    if current is None:
        return None
    best = current
    it = 0
    for it in range(1, scenario.planner.max_iterations + 1):
        picked = _paper_sensing_step(f, current.transmission_slots)
        # A new design below the current one ends the loop as None does (the
        # result is the best so far, with this iteration's count), so its
        # transmission flight is flown only as far as it could still reach it.
        new = None if picked is None else f.evaluate(*picked, iterations=it,
                                                     at_least=current.average_gain)
        if new is None:
            break
        change = abs(new.average_gain - current.average_gain)
        if new.average_gain > best.average_gain:
            best = new
        if new.average_gain < current.average_gain:
            best = _with_iterations(best, it)
            break
        current = new
        if change <= scenario.planner.tolerance * max(abs(current.average_gain), 1e-300):
            break
    return _with_iterations(best, max(best.iterations, it))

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
from dataclasses import replace
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from aoi_des.model.arrays import FloatArray
from aoi_des.model.sensing import (
    P_ROUNDS_TO_ONE,
    attempt_success_probability,
)
from aoi_des.planning.cycle_design import CycleDesign, SensingFlight, average_gain
from aoi_des.planning.transmission_cache import TransmissionCache

if TYPE_CHECKING:
    from aoi_des.config.scenario import Scenario

__all__ = ["STEP_COARSE_EVERY", "optimize_cycle_paper"]


def _paper_initial_design(f: SensingFlight) -> CycleDesign | None:
    """Step 1 of the paper's method: fly to the target, fewest attempts meeting ``p_th``."""
    current = f.evaluate(f.kmax, int(f.attempts[f.kmax]))
    if current is not None:
        return current
    # Not even the closest sensing point delivers in time (the horizon is
    # about to end): try shorter flights, on a coarse grid of flight times
    # (each candidate costs a transmission flight).
    for k in np.unique(np.linspace(f.kmax, 0, 17).round().astype(int))[::-1]:
        current = f.evaluate(int(k), int(f.attempts[int(k)]))
        if current is not None:
            return current
    return None


def _sensing_times(f: SensingFlight, transmission_slots: float) -> FloatArray:
    """The sensing times ``T_s`` [slots] the sensing step enumerates (empty when none fits).

    Up to the remaining horizon, and no more attempts than make ``P`` round
    to 1 at the closest point.
    """
    sc = f.scenario
    T, t0 = sc.horizon_slots, sc.sensing.attempt_slots
    xi = sc.sensing.xi_per_m
    dist, kmax = f.distance_m, f.kmax
    p_best = float(attempt_success_probability(dist[kmax], xi))
    wcap_close = math.ceil(math.log(P_ROUNDS_TO_ONE) / math.log1p(-min(p_best, 1 - 1e-16))) \
        if p_best < 1 else 1
    w_far = int(f.attempts[0])
    ts_max = int(min(T - f.start_slot - transmission_slots,
                     kmax + max(wcap_close, w_far) * t0 + t0))
    return np.arange(t0, ts_max + 1, dtype=float)


def _step_designs(f: SensingFlight, Ts: FloatArray, transmission_slots: float
                  ) -> tuple[FloatArray, NDArray[np.int64], NDArray[np.int64]]:
    """``(G_avg, k, omega)`` of the sensing step's design at each sensing time of ``Ts``.

    The flight time of eq. (17) (:func:`~aoi_des.model.sensing.optimal_flight_time`,
    through the cache's memory of solved sensing times) rounded to the better
    neighbouring slot with the true clipped geometry, ``omega = floor((T_s - k) / t0)``; ``G_avg``
    is ``-inf`` below ``p_th`` or when the delivery passes T. Each row
    depends on its own ``T_s`` only.
    """
    sc = f.scenario
    T, t0 = sc.horizon_slots, sc.sensing.attempt_slots
    p_th = sc.sensing.p_th
    dist, kmax, Tt = f.distance_m, f.kmax, transmission_slots
    x = f.cache.flight_times(sc, float(dist[0]), Ts)
    # Both neighbouring slots at once (row 0: floor, row 1: ceil), element by element.
    k = np.clip(np.stack([np.floor(x), np.ceil(x)]), 0,
                np.minimum(kmax, Ts - t0)).astype(np.int64)
    w = ((Ts - k) // t0).astype(np.int64)
    P = f.success_probabilities(k, w)
    G = average_gain(P, k + w * t0, k + w * t0 + Tt, f.start_slot, f.previous_generation, T)
    G = np.where(P >= p_th, G, -np.inf)
    up = G[1] > G[0]
    return np.maximum(G[0], G[1]), np.where(up, k[1], k[0]), np.where(up, w[1], w[0])


def _step_gain_bounds(f: SensingFlight, Ts: FloatArray, transmission_slots: float
                      ) -> FloatArray:
    """An upper bound on the ``G_avg`` of :func:`_step_designs` at each sensing time [slots].

    A design of sensing time ``T_s`` makes ``omega <= floor(T_s / t0)``
    attempts after a flight of ``k <= min(kmax, T_s - t0)`` slots, none
    closer than the closest point of the flight's first ``min(kmax, T_s -
    t0)`` slots, so its ``P`` is at most that of ``floor(T_s / t0)``
    attempts there (taken 1e-12 larger, a margin over the rounding of the
    two evaluations); its own sensing time ``k + omega t0`` lies in
    ``(T_s - t0, T_s]``. The
    bound is eq. (13) with that ``P`` at the best of those sensing times
    (0 when the age factor is not positive), ``-inf`` where no design of
    the row can be feasible. The arithmetic is that of :func:`average_gain`,
    whose every operation is monotone in ``P``, so the bound holds for the
    computed values, not only the exact ones.
    """
    sc = f.scenario
    T, t0 = sc.horizon_slots, sc.sensing.attempt_slots
    p_th = sc.sensing.p_th
    k_cap = np.minimum(f.kmax, Ts - t0).astype(np.int64)
    P = f.success_probabilities(k_cap, (Ts // t0).astype(np.int64), closest=True) * (1 + 1e-12)
    # The sensing times Ts - back, back = 0..t0-1, as the rows of one array.
    ts = Ts[None, :] - np.arange(t0, dtype=float)[:, None]
    G = average_gain(P, ts, ts + transmission_slots, f.start_slot, f.previous_generation, T)
    bound = np.where(np.isfinite(G), np.maximum(G, 0.0), -np.inf).max(axis=0)
    return np.where(P >= p_th, bound, -np.inf)


#: The sensing step's first pass solves eq. (17) at one sensing time in this many.
STEP_COARSE_EVERY = 16


def _paper_sensing_step(f: SensingFlight, transmission_slots: float) -> tuple[int, int] | None:
    """Step 2 of the paper's method: the best (k, omega) for a fixed ``T_t``.

    Enumerates the sensing times ``T_s`` (O(T)), takes the flight time of
    each from eq. (17), rounded to the better neighbouring slot with the true
    clipped geometry, and ``omega = floor((T_s - T_s^f) / t0)``; keeps the
    largest ``G_avg`` with ``P >= p_th`` (the first of equals). None when no
    sensing time fits.

    Eq. (17) is solved only where the design can win: a first pass at one
    sensing time in :data:`STEP_COARSE_EVERY` gives a ``G_avg`` the best must
    reach, and the other sensing times are solved where the upper bound of
    :func:`_step_gain_bounds` reaches it (about one in ten on the paper
    scenario). The rows left out are below the best, so the pick is the one
    of the full enumeration (the equation is solved element by element: a
    subset gives the same numbers).
    """
    Ts = _sensing_times(f, transmission_slots)
    n = len(Ts)
    if not n:
        return None
    G = np.full(n, -np.inf)
    k = np.zeros(n, dtype=np.int64)
    w = np.zeros(n, dtype=np.int64)
    coarse = np.zeros(n, dtype=bool)
    coarse[::STEP_COARSE_EVERY] = True
    for rows in (coarse, None):
        if rows is None:
            bound = _step_gain_bounds(f, Ts, transmission_slots)
            rows = ~coarse & (bound >= G.max()) & (bound > -np.inf)
        if rows.any():
            G[rows], k[rows], w[rows] = _step_designs(f, Ts[rows], transmission_slots)
    i = int(np.argmax(G))
    if not np.isfinite(G[i]):
        return None
    return int(k[i]), int(w[i])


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
            best = replace(best, iterations=it)
            break
        current = new
        if change <= scenario.planner.tolerance * max(abs(current.average_gain), 1e-300):
            break
    return replace(best, iterations=max(best.iterations, it))

"""One update cycle: the sensing / transmission trade-off (Section IV of the paper).

A cycle of task n starts at instant ``t`` [slot] at position ``x0`` [m]:

1. **sensing flight** of ``k = T_s^f`` slots straight toward the target at
   ``v_max``, clipped to the envelope (:func:`aoi_des.model.geometry.sensing_flight`);
2. ``omega`` **sensing attempts** of ``t0`` slots while hovering;
   ``P = 1 - (1 - exp(-xi d_s))**omega`` (eqs. (2)-(3)) must reach ``p_th`` (eq. (4));
3. **transmission**: the rate-gradient flight of :mod:`aoi_des.planning.transmission`,
   which sends ``omega`` times the data per attempt (eq. (9)) in the slots whose
   SNR reaches ``gamma_th`` (eq. (8)).

The objective is the average AoI gain of Subproblem 1 (eq. (13), :func:`average_gain`)::

    G_avg = P * (g - g_prev) * (T - d + 1) / (d - t)      [slots]

with ``g = t + T_s`` the generation instant, ``d = g + T_t`` the delivery
instant and ``g_prev`` the previous generation instant of the task (the
caller passes the expected one, ``E[G]``, to make the gain the exact
reduction of the expected total AoI, or the last planned one for the
paper's P~1 gain). The ``+1`` counts the delivery slot itself, in which the
new age already holds.

*Ambiguity of the paper.* Its expanded objective (eq. (15)) writes the age
factor as ``A_n(t) + T_s + T_t``, the age just before the delivery, whereas
its definition of the AoI gain ``G_n^i`` uses the age drop
``g_i - g_{i-1} = A_n(t) + T_s``. The drop is what the update removes from
every later slot, so aoi-des uses the definition in every method.

Three methods search the designs (flight slots ``k``, attempts ``omega``):
:func:`optimize_cycle_paper` (the paper's iteration, with the flight time of
the transcendental equation (17), :func:`~aoi_des.model.sensing.optimal_flight_time`),
:func:`optimize_cycle_threshold` (aoi-des's fast search) and
:func:`optimize_cycle_brute_force` (every design on the slot grid).
:func:`optimize_cycle` runs the chosen one and :func:`build_cycle` turns its
design into a :class:`~aoi_des.planning.schedule.Cycle` with the trajectory.
Each takes an optional ``cache`` (:class:`~aoi_des.planning.transmission.TransmissionCache`)
for the transmission flights it asks for (a fresh one when not given).

Where the paper's method and the brute force differ: the equation assumes
the distance shrinks linearly, ``d - v_max T_s^f``, which holds while the
straight line toward the target is above ``h_min``; after the knee the UAV
flies horizontally and the distance shrinks more slowly. And the sensing
step holds ``T_t`` fixed although every extra attempt adds one attempt's
data to the upload. Both are measured in ``analysis/cycle_methods.py``.

References
----------
.. [1] S. Zhang, H. Zhang, L. Song, Z. Han and H. V. Poor, "Sensing and
   Communication Tradeoff Design for AoI Minimization in a Cellular Internet
   of UAVs", Section III (Subproblem 1, eqs. (12)-(13)) and Section IV
   (eqs. (15)-(17), Proposition 1).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

from aoi_des.config.link import snr_db_at
from aoi_des.config.sections import CYCLE_METHODS
from aoi_des.errors import ArgumentError, InfeasibleError, choice_error
from aoi_des.model import geometry as geo
from aoi_des.model.arrays import FloatArray
from aoi_des.model.sensing import (
    P_ROUNDS_TO_ONE,
    attempt_success_probability,
    attempts_needed,
    optimal_flight_time,
    update_success_probability,
)
from aoi_des.planning.schedule import Cycle
from aoi_des.planning.transmission import TransmissionCache, transmission_profile

if TYPE_CHECKING:
    from aoi_des.config.scenario import Scenario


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


def _envelope(sc: Scenario) -> tuple[float, float, FloatArray, float]:
    """``(h_min, h_max, antenna, min separation)``: the limits of every sensing flight."""
    return (sc.uav.min_height_m, sc.uav.max_height_m, sc.bs_position_m, sc.bs.min_separation_m)


@dataclass(frozen=True)
class _SensingFlight:
    """The longest useful sensing flight of one cycle, and the exact figures of its designs.

    ``positions_m[k]`` and ``distance_m[k]`` are the UAV position [m] and its
    distance to the target [m] after ``k`` flight slots, ``k = 0..kmax``
    (arrival above the target).
    """

    scenario: Scenario
    positions_m: FloatArray
    distance_m: FloatArray
    kmax: int
    start_slot: int
    previous_generation: float
    cache: TransmissionCache

    @classmethod
    def of(cls, scenario: Scenario, task: int, start_m: FloatArray, start_slot: int,
           previous_generation: float, cache: TransmissionCache | None) -> _SensingFlight:
        target = scenario.task_positions_m[task]
        kmax = geo.max_useful_flight_slots(start_m, target, scenario.step_m, *_envelope(scenario))
        pos = geo.sensing_flight(start_m, target, kmax, scenario.step_m, *_envelope(scenario))
        return cls(scenario, pos, geo.distance_m(pos, target), kmax, start_slot,
                   previous_generation, cache if cache is not None else TransmissionCache())

    def evaluate(self, k: int, w: int, iterations: int = 0) -> CycleDesign | None:
        """Exact figures of the design (``k`` flight slots, ``w`` attempts).

        None when it does not meet ``p_th``, cannot deliver by T, or its gain
        is not finite.
        """
        sc = self.scenario
        T = sc.horizon_slots
        t0 = sc.sensing.attempt_slots
        if self.start_slot + k + w * t0 >= T:
            return None
        P = float(update_success_probability(self.distance_m[k], sc.sensing.xi_per_m, w))
        if P < sc.sensing.p_th:
            return None
        need = w * sc.sensing.data_per_attempt_bits
        prof = self.cache.profile(sc, self.positions_m[k], need,
                                  max_slots=T - self.start_slot - k - w * t0)
        tt = float(prof.delivery_offset(np.array([need]), path=0)[0])
        Ts = k + w * t0
        G = float(average_gain(P, Ts, Ts + tt, self.start_slot, self.previous_generation, T))
        if not np.isfinite(G):
            return None
        return CycleDesign(k, w, tt, P, G, iterations)


def optimize_cycle_brute_force(
    scenario: Scenario, task: int, start_m: FloatArray, start_slot: int,
    previous_generation: float, max_attempts: int | None = None, *,
    cache: TransmissionCache | None = None,
) -> CycleDesign | None:
    """Best (flight slots, attempts) by exhaustive search on the slot grid.

    Every flight duration from 0 to the arrival above the target, and every
    number of attempts from the smallest meeting ``p_th`` up to the point
    where ``P`` rounds to 1 in double precision (more attempts can only
    lengthen the cycle) or the delivery would pass T, each with the exact
    transmission phase of its sensing position (the vectorised
    :func:`~aoi_des.planning.transmission.transmission_profile`, in blocks
    of 256 sensing positions).

    Parameters
    ----------
    scenario, task, start_m, start_slot, previous_generation
        As in :func:`optimize_cycle`.
    max_attempts : int, optional
        Cap on the attempts searched.
    cache : TransmissionCache, optional
        Unused (the search computes its flights in blocks); accepted so that
        every method takes the same arguments.

    Returns
    -------
    CycleDesign or None
        The design of largest ``G_avg`` (eq. (13)); None when no design
        delivers by T.
    """
    T = scenario.horizon_slots
    t0 = scenario.sensing.attempt_slots
    D = scenario.sensing.data_per_attempt_bits
    xi = scenario.sensing.xi_per_m
    f = _SensingFlight.of(scenario, task, start_m, start_slot, previous_generation, cache)
    ks = np.arange(f.kmax + 1)
    wmin = attempts_needed(f.distance_m, xi, scenario.sensing.p_th)
    p = attempt_success_probability(f.distance_m, xi)
    # Most attempts that fit before T after a flight of k slots.
    fit = (T - start_slot - ks) // t0
    with np.errstate(divide="ignore"):
        wcap_f = np.ceil(np.log(P_ROUNDS_TO_ONE) / np.log1p(-np.minimum(p, 1 - 1e-300)))
    wcap_f = np.minimum(np.nan_to_num(wcap_f, posinf=np.inf), fit)
    if max_attempts is not None:
        wcap_f = np.minimum(wcap_f, max_attempts)
    feasible = (wmin <= fit) & (T - start_slot - ks - wmin * t0 > 0)
    if not feasible.any():
        return None
    wcap = np.maximum(wmin, np.where(feasible, wcap_f, 0).astype(np.int64))
    best: CycleDesign | None = None
    idx = ks[feasible]
    # Transmission flights in blocks of paths, to bound the memory (L x block).
    block = 256
    for b0 in range(0, len(idx), block):
        kk = idx[b0:b0 + block]
        budget = T - start_slot - kk - wmin[kk] * t0
        prof = transmission_profile(scenario, f.positions_m[kk], wcap[kk] * D,
                                    max_slots=int(budget.max()))
        for j, k in enumerate(kk):
            w = np.arange(wmin[k], wcap[k] + 1)
            if not len(w):
                continue
            tt = prof.delivery_offset(w * D, path=j)
            Ts = k + w * t0
            P = update_success_probability(f.distance_m[k], xi, w)
            G = average_gain(P, Ts, Ts + tt, start_slot, previous_generation, T)
            i = int(np.argmax(G))
            if np.isfinite(G[i]) and (best is None or G[i] > best.average_gain):
                best = CycleDesign(int(k), int(w[i]), float(tt[i]), float(P[i]), float(G[i]))
    return best


def _paper_initial_design(f: _SensingFlight) -> CycleDesign | None:
    """Step 1 of the paper's method: fly to the target, fewest attempts meeting ``p_th``."""
    xi, p_th = f.scenario.sensing.xi_per_m, f.scenario.sensing.p_th
    current = f.evaluate(f.kmax, int(attempts_needed(f.distance_m[f.kmax], xi, p_th)))
    if current is not None:
        return current
    # Not even the closest sensing point delivers in time (the horizon is
    # about to end): try shorter flights, on a coarse grid of flight times
    # (each candidate costs a transmission flight).
    for k in np.unique(np.linspace(f.kmax, 0, 17).round().astype(int))[::-1]:
        current = f.evaluate(int(k), int(attempts_needed(f.distance_m[int(k)], xi, p_th)))
        if current is not None:
            return current
    return None


def _paper_sensing_step(f: _SensingFlight, transmission_slots: float) -> tuple[int, int] | None:
    """Step 2 of the paper's method: the best (k, omega) for a fixed ``T_t``.

    Enumerates the sensing times ``T_s`` (O(T)), takes the flight time of
    each from eq. (17), rounded to the better neighbouring slot with the true
    clipped geometry, and ``omega = floor((T_s - T_s^f) / t0)``; keeps the
    largest ``G_avg`` with ``P >= p_th``. None when no sensing time fits.
    """
    sc = f.scenario
    T, t0 = sc.horizon_slots, sc.sensing.attempt_slots
    xi, p_th = sc.sensing.xi_per_m, sc.sensing.p_th
    dist, kmax, Tt = f.distance_m, f.kmax, transmission_slots
    # Sensing times worth enumerating: up to the remaining horizon, and no
    # more attempts than make P round to 1 at the closest point.
    p_best = float(attempt_success_probability(dist[kmax], xi))
    wcap_close = math.ceil(math.log(P_ROUNDS_TO_ONE) / math.log1p(-min(p_best, 1 - 1e-16))) \
        if p_best < 1 else 1
    w_far = int(attempts_needed(dist[0], xi, p_th))
    ts_max = int(min(T - f.start_slot - Tt, kmax + max(wcap_close, w_far) * t0 + t0))
    if ts_max < t0:
        return None
    Ts = np.arange(t0, ts_max + 1, dtype=float)
    x = optimal_flight_time(Ts, float(dist[0]), xi, sc.step_m)
    cands = []
    for kk in (np.floor(x), np.ceil(x)):
        k = np.clip(kk, 0, np.minimum(kmax, Ts - t0)).astype(np.int64)
        w = ((Ts - k) // t0).astype(np.int64)
        P = update_success_probability(dist[k], xi, w)
        G = average_gain(P, k + w * t0, k + w * t0 + Tt, f.start_slot, f.previous_generation, T)
        cands.append((np.where(P >= p_th, G, -np.inf), k, w))
    (G0, k0, w0), (G1, k1, w1) = cands
    i = int(np.argmax(np.maximum(G0, G1)))
    if not np.isfinite(max(G0[i], G1[i])):
        return None
    return (int(k1[i]), int(w1[i])) if G1[i] > G0[i] else (int(k0[i]), int(w0[i]))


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
    f = _SensingFlight.of(scenario, task, start_m, start_slot, previous_generation, cache)
    current = _paper_initial_design(f)
    if current is None:
        return None
    best = current
    it = 0
    for it in range(1, scenario.planner.max_iterations + 1):
        picked = _paper_sensing_step(f, current.transmission_slots)
        new = None if picked is None else f.evaluate(*picked, iterations=it)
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


def optimize_cycle_threshold(
    scenario: Scenario, task: int, start_m: FloatArray, start_slot: int,
    previous_generation: float, patience: int = 3, *, cache: TransmissionCache | None = None,
) -> CycleDesign | None:
    """Fast near-optimal search: fly only as far as the attempts need (aoi-des, not the paper).

    For a given number of attempts ``omega``, flying on after the point
    where ``omega`` attempts first reach ``p_th`` only lengthens the cycle
    (more flight, and a longer way back to the BS) for a small gain in P.
    So the candidates are, for ``omega = omega_min`` at the closest point,
    ``omega_min + 1``, ...: the shortest flight ``k_omega`` after which
    ``omega`` attempts meet ``p_th``, each evaluated with its exact
    transmission phase. The search stops when ``G_avg`` has not improved for
    ``patience`` consecutive values of omega or no flight is needed any
    more. The brute-force optimum in the analysis (analysis/cycle_methods.py)
    has exactly this form (P just above p_th).

    Parameters
    ----------
    scenario, task, start_m, start_slot, previous_generation, cache
        As in :func:`optimize_cycle`; the transmission flights of all the
        candidates share the cache.
    patience : int
        Attempts counts tried without improvement before stopping.

    Returns
    -------
    CycleDesign or None
        None when no candidate delivers by T.
    """
    f = _SensingFlight.of(scenario, task, start_m, start_slot, previous_generation, cache)
    # Distances are non-increasing along the flight: attempts needed too.
    wmin = attempts_needed(f.distance_m, scenario.sensing.xi_per_m, scenario.sensing.p_th)
    best: CycleDesign | None = None
    worse = 0
    w = int(wmin[f.kmax])
    while True:
        k = int(np.flatnonzero(wmin <= w)[0])
        design = f.evaluate(k, w)
        if design is not None and (best is None or design.average_gain > best.average_gain):
            best = design
            worse = 0
        else:
            worse += 1
        if k == 0 or worse >= patience:
            return best
        w += 1


def build_cycle(
    scenario: Scenario, task: int, start_m: FloatArray, start_slot: int, design: CycleDesign,
    *, cache: TransmissionCache | None = None,
) -> Cycle:
    """Materialize a design into a :class:`~aoi_des.planning.schedule.Cycle` with its trajectory.

    Parameters
    ----------
    scenario, task, start_m, start_slot
        As in :func:`optimize_cycle`.
    design : CycleDesign
        Flight slots and attempts (the other figures are recomputed, except
        ``average_gain`` and ``iterations``, which are copied).
    cache : TransmissionCache, optional
        Source of the transmission flight.

    Returns
    -------
    Cycle
        Positions at every instant, the slots that carried data, their SNR
        [dB] and bits [bit].

    Raises
    ------
    InfeasibleError
        Field ``radio.snr_threshold_db``: the transmission from the sensing
        point can never carry the data.
    """
    sc = scenario
    cache = cache if cache is not None else TransmissionCache()
    t0 = sc.sensing.attempt_slots
    k, w = design.flight_slots, design.attempts
    target = sc.task_positions_m[task]
    flight = geo.sensing_flight(start_m, target, k, sc.step_m, *_envelope(sc))
    sense_pos = flight[-1]
    need = w * sc.sensing.data_per_attempt_bits
    g = start_slot + k + w * t0
    prof = cache.profile(sc, sense_pos, need, max_slots=sc.horizon_slots - g)
    lam = prof.delivery_offset(np.array([need]), path=0)[0]
    if not np.isfinite(lam):
        raise InfeasibleError(
            "radio.snr_threshold_db", sc.radio.snr_threshold_db,
            f"task {task}: the transmission from the sensing point cannot carry the data "
            "(not met where the rate-gradient flight ends)")
    lam = int(lam)
    tx_pos = prof.positions(0, lam)
    L = prof.bits.shape[0]
    idx = np.minimum(np.arange(lam), L - 1) if L else np.zeros(0, dtype=int)
    bits = np.where(np.arange(lam) < L, prof.bits[idx, 0] if L else 0.0, prof.tail_bits[0])
    snr = snr_db_at(sc, tx_pos[:-1])
    carried = bits > 0
    tx_slots = g + np.flatnonzero(carried)
    positions = np.vstack([flight, np.repeat(sense_pos[None, :], w * t0, axis=0), tx_pos[1:]])
    dist = float(geo.distance_m(sense_pos, target))
    return Cycle(
        task=int(task),
        start_slot=int(start_slot),
        sensing_start_slot=int(start_slot + k),
        attempts=int(w),
        generation_slot=int(g),
        transmission_start_slot=int(tx_slots[0]) if len(tx_slots) else int(g),
        delivery_slot=int(g + lam),
        success_probability=float(update_success_probability(dist, sc.sensing.xi_per_m, w)),
        attempt_probability=float(attempt_success_probability(dist, sc.sensing.xi_per_m)),
        sensing_distance_m=dist,
        bits_required=float(need),
        bits_sent=float(bits.sum()),
        positions_m=positions,
        tx_slots=tx_slots.astype(np.int64),
        tx_snr_db=snr[carried],
        tx_bits=bits[carried],
        average_gain=design.average_gain,
        iterations=design.iterations,
    )


OPTIMIZERS: dict[str, Callable[..., CycleDesign | None]] = {
    "paper": optimize_cycle_paper,
    "threshold": optimize_cycle_threshold,
    "brute-force": optimize_cycle_brute_force,
}
"""The one-cycle optimizers by name: the values of ``planner.cycle_method``."""


def check_cycle_method(method: str) -> None:
    """Raise :class:`~aoi_des.errors.ArgumentError` (field ``cycle_method``) for an unknown name."""
    if method not in OPTIMIZERS:
        raise choice_error(ArgumentError, "cycle_method", method, CYCLE_METHODS, "cycle method")


def optimize_cycle(
    scenario: Scenario, task: int, start_m: FloatArray | tuple[float, ...],
    start_slot: int, previous_generation: float, method: str | None = None, *,
    cache: TransmissionCache | None = None,
) -> Cycle | None:
    """Optimize and materialize one cycle; None when no design delivers by T.

    Parameters
    ----------
    scenario : Scenario
    task : int
        0-based task index.
    start_m : array_like, shape (3,)
        UAV position at the start of the cycle [m].
    start_slot : int
        Instant the cycle starts [slot].
    previous_generation : float
        Generation instant of the task's previous update (or its expectation;
        ``-A_n(0)`` before the first) [slot].
    method : {"paper", "threshold", "brute-force"}, optional
        Default: ``scenario.planner.cycle_method``.
    cache : TransmissionCache, optional
        Transmission flights shared with other calls for the same scenario
        (a fresh cache when not given).

    Returns
    -------
    Cycle or None

    Raises
    ------
    ArgumentError
        Field ``cycle_method`` for an unknown method.
    """
    method = method or scenario.planner.cycle_method
    check_cycle_method(method)
    cache = cache if cache is not None else TransmissionCache()
    x0 = np.asarray(start_m, dtype=float)
    design = OPTIMIZERS[method](scenario, task, x0, start_slot, previous_generation, cache=cache)
    if design is None:
        return None
    return build_cycle(scenario, task, x0, start_slot, design, cache=cache)


__all__ = [
    "OPTIMIZERS",
    "CycleDesign",
    "average_gain",
    "build_cycle",
    "check_cycle_method",
    "optimal_flight_time",
    "optimize_cycle",
    "optimize_cycle_brute_force",
    "optimize_cycle_paper",
    "optimize_cycle_threshold",
]

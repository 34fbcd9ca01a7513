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
the transcendental equation (17), :func:`~aoi_des.model.sensing.optimal_flight_time`;
in :mod:`aoi_des.planning.cycle_paper`),
:func:`optimize_cycle_threshold` (aoi-des's fast search) and
:func:`optimize_cycle_brute_force` (every design on the slot grid).
:func:`optimize_cycle` runs the chosen one and :func:`build_cycle` turns its
design into a :class:`~aoi_des.planning.schedule.Cycle` with the trajectory.
The objective and the figures of a design are in :mod:`aoi_des.planning.cycle_design`.
Each takes an optional ``cache`` (:class:`~aoi_des.planning.transmission_cache.TransmissionCache`)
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

import contextlib
import math
from collections.abc import Callable, Iterator
from contextvars import ContextVar
from typing import TYPE_CHECKING, NamedTuple

import numpy as np
from numpy.typing import NDArray

from aoi_des.config.sections import CYCLE_METHODS
from aoi_des.errors import ArgumentError, InfeasibleError, choice_error
from aoi_des.model import geometry as geo
from aoi_des.model.arrays import FloatArray
from aoi_des.model.channel import mean_pathloss_kernel
from aoi_des.model.jit import kernel
from aoi_des.model.sensing import (
    P_ROUNDS_TO_ONE,
    attempt_success_probability,
    optimal_flight_time,
    update_success_probability,
    update_success_probability_kernel,
)
from aoi_des.planning.cycle_design import (
    CycleDesign,
    SensingFlight,
    average_gain,
    envelope,
    flight_geometry,
    target_m,
)
from aoi_des.planning.cycle_paper import optimize_cycle_paper
from aoi_des.planning.schedule import Cycle
from aoi_des.planning.transmission import TransmissionProfile, transmission_profile
from aoi_des.planning.transmission_cache import TransmissionCache

if TYPE_CHECKING:
    from aoi_des.config.scenario import Scenario


#: Told of every brute-force search finished in its context (:func:`observe_brute_force`).
_brute_force_observer: ContextVar[Callable[[], None] | None] = ContextVar(
    "brute_force_observer", default=None)


@contextlib.contextmanager
def observe_brute_force(callback: Callable[[], None]) -> Iterator[None]:
    """Call ``callback()`` after each brute-force cycle search run inside the ``with`` block.

    One search takes seconds on the paper scenario and a plan makes tens of
    them, so the command line counts them on a progress bar; planning itself
    prints nothing. Only the searches of this process and context are seen.
    """
    token = _brute_force_observer.set(callback)
    try:
        yield
    finally:
        _brute_force_observer.reset(token)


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
    f = SensingFlight.of(scenario, task, start_m, start_slot, previous_generation, cache)
    ks = np.arange(f.kmax + 1)
    wmin = f.attempts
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
    observer = _brute_force_observer.get()
    if observer is not None:
        observer()
    return best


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
    f = SensingFlight.of(scenario, task, start_m, start_slot, previous_generation, cache)
    # Distances are non-increasing along the flight: attempts needed too.
    wmin = f.attempts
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


def _flight_and_upload(
    scenario: Scenario, task: int, start_m: FloatArray, start_slot: int, design: CycleDesign,
    cache: TransmissionCache | None,
) -> tuple[FloatArray, TransmissionProfile, int, float]:
    """The design's sensing flight [m], its transmission flight, the upload's slots and the
    sensing distance [m] (eq. (2)'s ``d``)."""
    sc = scenario
    cache = cache if cache is not None else TransmissionCache()
    k, w = design.flight_slots, design.attempts
    # geo.sensing_flight of k slots: the first k + 1 points of the longest
    # useful one (a longer flight hovers above the target). Its distance to
    # the target is the geometry's, computed as geo.distance_m computes it.
    longest = flight_geometry(sc, task, start_m, cache)
    if k <= longest.kmax:
        flight = longest.positions_m[: k + 1]
        dist = float(longest.distance_m[k])
    else:
        flight = np.ascontiguousarray(geo.sensing_flight(
            start_m, sc.task_positions_m[task], k, sc.step_m, *envelope(sc)))
        dist = float(geo.distance_m(flight[-1], target_m(sc, task)))
    need = w * sc.sensing.data_per_attempt_bits
    g = start_slot + k + w * sc.sensing.attempt_slots
    prof = cache.profile(sc, flight[-1], need, max_slots=sc.horizon_slots - g)
    lam = prof.delivery_offset_scalar(need)
    if not math.isfinite(lam):
        raise InfeasibleError(
            "radio.snr_threshold_db", sc.radio.snr_threshold_db,
            f"task {task}: the transmission from the sensing point cannot carry the data "
            "(not met where the rate-gradient flight ends)")
    return flight, prof, int(lam), dist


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
    t0 = sc.sensing.attempt_slots
    k, w = design.flight_slots, design.attempts
    flight, prof, lam, dist = _flight_and_upload(sc, task, start_m, start_slot, design, cache)
    need = w * sc.sensing.data_per_attempt_bits
    g = start_slot + k + w * t0
    xyz, slot_bits, slot_snr = _uploads(sc, prof, lam)
    positions, tx_slots, tx_bits, snr, bits_sent = _cycle_arrays(
        flight, int(w * t0), xyz, slot_bits, slot_snr, lam, int(g))
    xi = sc.sensing.xi_per_m
    # The dataclass's __init__ result, field for field in its order, without
    # the frozen class's per-field object.__setattr__ (as Cycle.shifted does):
    # a random order builds some ten cycles.
    out = object.__new__(Cycle)
    out.__dict__.update(
        task=int(task),
        start_slot=int(start_slot),
        sensing_start_slot=int(start_slot + k),
        attempts=int(w),
        generation_slot=int(g),
        transmission_start_slot=int(tx_slots[0]) if len(tx_slots) else int(g),
        delivery_slot=int(g + lam),
        success_probability=update_success_probability_kernel(dist, xi, float(w)),
        attempt_probability=math.exp(-xi * dist),
        sensing_distance_m=dist,
        bits_required=float(need),
        bits_sent=bits_sent,
        positions_m=positions,
        tx_slots=tx_slots,
        tx_snr_db=snr,
        tx_bits=tx_bits,
        average_gain=design.average_gain,
        iterations=design.iterations,
    )
    return out


def _uploads(sc: Scenario, prof: TransmissionProfile, lam: int
             ) -> tuple[FloatArray, FloatArray, FloatArray]:
    """The upload arrays of ``prof``'s first ``lam`` slots, remembered on the profile.

    ``(positions at instants 0..L [m], bits of slots 0..L-1 [bit], their
    mean SNR [dB], nan where a slot carries nothing)`` for some ``L >=
    lam``. They are functions of the flight and the slot alone, and the
    cycles of a task mostly upload along one flight (from the point above
    the target), so the slots already computed are reused and only the
    further ones computed (:func:`_upload_slots`).
    """
    memo = prof.uploads
    done = -1 if memo is None else memo[1].shape[0]
    if lam <= done:
        return memo
    n = lam if memo is None else max(lam, 2 * done)
    xyz, bits, snr = np.empty((n + 1, 3)), np.empty(n), np.empty(n)
    j0 = 0
    if memo is not None:
        xyz[:done + 1], bits[:done], snr[:done] = memo[0], memo[1], memo[2]
        j0 = done
    kind, channel = sc.channel_model.kernel_parameters()
    r = sc.radio
    link = np.array([*sc.bs_position_m, r.tx_power_dbm, r.noise_dbm], dtype=float)
    _upload_slots(prof.s[:, 0], prof.z[:, 0], prof.origin, prof.direction[0], prof.bits[:, 0],
                  float(prof.tail_bits[0]), j0, kind, channel, link, xyz, bits, snr)
    prof.uploads = (xyz, bits, snr)
    return prof.uploads


@kernel
def _upload_slots(s: FloatArray, z: FloatArray, origin: FloatArray, direction: FloatArray,
                  flown_bits: FloatArray, tail_bits: float, j0: int, kind: int,
                  channel: FloatArray, link: FloatArray, xyz: FloatArray, bits: FloatArray,
                  snr: FloatArray) -> None:
    """Slots ``j0..`` of the upload arrays of :func:`_uploads` (filled in place).

    The position at each instant (as
    :meth:`~aoi_des.planning.transmission.TransmissionProfile.positions`
    places it), the bits of each slot (the flight's, then its tail) and,
    where a slot carries data, its mean SNR [dB]:
    :func:`~aoi_des.config.link.snr_db_at`'s arithmetic (the plane
    coordinates of the position, :func:`~aoi_des.model.channel.mean_pathloss_kernel`,
    eq. (6)). ``link`` holds the antenna position [m], ``P_T`` [dBm] and
    ``sigma^2`` [dBm].
    """
    last = s.shape[0] - 1
    n_flown = flown_bits.shape[0]
    lam = bits.shape[0]
    for j in range(j0, lam + 1):
        i = min(j, last)
        x = origin[0] + s[i] * direction[0]
        y = origin[1] + s[i] * direction[1]
        h = z[i]
        xyz[j, 0], xyz[j, 1], xyz[j, 2] = x, y, h
        if j == lam:
            break
        b = flown_bits[j] if j < n_flown else tail_bits
        bits[j] = b
        snr[j] = math.nan
        if b > 0:
            dx, dy, dz = x - link[0], y - link[1], h - link[2]
            pl = mean_pathloss_kernel(kind, channel, math.hypot(dx, dy), dz, h)
            snr[j] = (link[3] - pl) - link[4]


@kernel
def _pairwise_block(a: FloatArray, lo: int, n: int) -> float:
    """numpy's ``pairwise_sum`` of ``a[lo:lo + n]``, ``n <= 128``: below 8 elements a plain loop,
    else eight interleaved running sums combined as ``((r0 + r1) + (r2 + r3)) + ((r4 + r5)
    + (r6 + r7))``, the last ``n % 8`` elements added after in order."""
    if n < 8:
        res = -0.0
        for i in range(n):
            res += a[lo + i]
        return res
    r0, r1, r2, r3 = a[lo], a[lo + 1], a[lo + 2], a[lo + 3]
    r4, r5, r6, r7 = a[lo + 4], a[lo + 5], a[lo + 6], a[lo + 7]
    i = 8
    m = n - n % 8
    while i < m:
        j = lo + i
        r0 += a[j]
        r1 += a[j + 1]
        r2 += a[j + 2]
        r3 += a[j + 3]
        r4 += a[j + 4]
        r5 += a[j + 5]
        r6 += a[j + 6]
        r7 += a[j + 7]
        i += 8
    res = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
    while i < n:
        res += a[lo + i]
        i += 1
    return res


@kernel
def _pairwise_sum(a: FloatArray, n: int) -> float:
    """``a[:n].sum()`` [the array's unit], numpy's pairwise summation step for step.

    numpy reduces a contiguous float64 array with its ``pairwise_sum``:
    blocks of at most 128 elements as :func:`_pairwise_block`, a longer
    span as the sum of its two halves (the first a multiple of 8 elements),
    each summed the same way, added to the reduction's identity 0. The
    same operations in the same order give the same bits (a test compares
    the two). The halving is walked with explicit stacks (a recursive
    kernel is not safe in numba's disk cache): a span is split, its halves
    summed, then combined left + right, as the recursion does.
    """
    spans = np.empty((200, 3), dtype=np.int64)  # (start, length, halves done)
    values = np.empty(100)
    top, n_values = 0, 0
    spans[0, 0], spans[0, 1], spans[0, 2] = 0, n, 0
    top = 1
    while top > 0:
        top -= 1
        lo, m, done = spans[top, 0], spans[top, 1], spans[top, 2]
        if m <= 128:
            values[n_values] = _pairwise_block(a, lo, m)
            n_values += 1
        elif done:
            n_values -= 1
            values[n_values - 1] = values[n_values - 1] + values[n_values]
        else:
            m2 = m // 2
            m2 -= m2 % 8
            spans[top, 0], spans[top, 1], spans[top, 2] = lo, m, 1
            spans[top + 1, 0], spans[top + 1, 1], spans[top + 1, 2] = lo + m2, m - m2, 0
            spans[top + 2, 0], spans[top + 2, 1], spans[top + 2, 2] = lo, m2, 0
            top += 3
    return 0.0 + values[0]


@kernel
def _cycle_arrays(flight: FloatArray, hover: int, xyz: FloatArray, slot_bits: FloatArray,
                  slot_snr: FloatArray, lam: int, generation: int
                  ) -> tuple[FloatArray, NDArray[np.int64], FloatArray, FloatArray, float]:
    """A cycle's arrays from its sensing flight and its upload's first ``lam`` slots.

    The positions at every instant (the flight's, ``hover`` instants at the
    sensing point, the upload's ``lam`` slots, :func:`_uploads`), the start
    instants of the upload slots that carry data (the upload starts at the
    instant ``generation``), their bits, their mean SNR [dB], and the bits
    sent [bit], ``slot_bits[:lam].sum()`` as numpy sums it (:func:`_pairwise_sum`).
    """
    k1 = flight.shape[0]
    positions = np.empty((k1 + hover + lam, 3))
    positions[:k1] = flight
    for i in range(hover):
        positions[k1 + i] = flight[k1 - 1]
    positions[k1 + hover:] = xyz[1:lam + 1]
    tx = np.empty(lam, dtype=np.int64)
    tx_bits = np.empty(lam)
    snr = np.empty(lam)
    n_tx = 0
    for j in range(lam):
        if slot_bits[j] > 0:
            tx[n_tx] = generation + j
            tx_bits[n_tx] = slot_bits[j]
            snr[n_tx] = slot_snr[j]
            n_tx += 1
    sent = _pairwise_sum(slot_bits, lam)
    return positions, tx[:n_tx].copy(), tx_bits[:n_tx].copy(), snr[:n_tx].copy(), sent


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
    x0, cache, design = _optimized(scenario, task, start_m, start_slot, previous_generation,
                                   method, cache)
    if design is None:
        return None
    return build_cycle(scenario, task, x0, start_slot, design, cache=cache)


def _optimized(scenario: Scenario, task: int, start_m: FloatArray | tuple[float, ...],
               start_slot: int, previous_generation: float, method: str | None,
               cache: TransmissionCache | None) -> tuple[FloatArray, TransmissionCache,
                                                          CycleDesign | None]:
    """The start point, the cache used and the optimizer's design (None: none delivers)."""
    method = method or scenario.planner.cycle_method
    check_cycle_method(method)
    cache = cache if cache is not None else TransmissionCache()
    x0 = np.asarray(start_m, dtype=float)
    optimizer = OPTIMIZERS[method]
    # The design is a function of these arguments alone (the cache changes
    # costs, never answers): the cache remembers it for the other policies
    # and orders of the scenario that ask for the same cycle.
    key = ("design", method, int(task), x0.tobytes(), int(start_slot),
           float(previous_generation))
    return x0, cache, cache.remember(scenario, key, lambda: optimizer(
        scenario, task, x0, start_slot, previous_generation, cache=cache))


def optimize_cycle_design(
    scenario: Scenario, task: int, start_m: FloatArray | tuple[float, ...],
    start_slot: int, previous_generation: float, method: str | None = None, *,
    cache: TransmissionCache | None = None,
) -> CycleDesign | None:
    """The design :func:`optimize_cycle` materializes, or None when none delivers by T.

    Arguments and errors as in :func:`optimize_cycle`;
    :func:`build_cycle` of the design (from ``start_m`` at ``start_slot``)
    is :func:`optimize_cycle`'s cycle, and its ``average_gain`` the cycle's.
    """
    return _optimized(scenario, task, start_m, start_slot, previous_generation, method,
                      cache)[2]


class CycleFigures(NamedTuple):
    """What the DP's cycle model needs of a cycle (:func:`optimize_cycle_figures`)."""

    duration_slots: int
    sensing_slots: int
    success_probability: float
    end_position_m: FloatArray


def optimize_cycle_figures(
    scenario: Scenario, task: int, start_m: FloatArray | tuple[float, ...],
    start_slot: int, previous_generation: float, method: str | None = None, *,
    cache: TransmissionCache | None = None,
) -> CycleFigures | None:
    """:func:`optimize_cycle`'s duration, sensing time, ``P`` and end position, without the cycle.

    The same numbers as the :class:`~aoi_des.planning.schedule.Cycle`'s
    ``duration_slots``, ``sensing_slots``, ``success_probability`` and
    ``end_position_m``, computed the same way, without materializing the
    trajectory and the transmission slots' SNR. Arguments, None and errors
    as in :func:`optimize_cycle`.
    """
    x0, cache, design = _optimized(scenario, task, start_m, start_slot, previous_generation,
                                   method, cache)
    if design is None:
        return None
    _, prof, lam, dist = _flight_and_upload(scenario, task, x0, start_slot, design, cache)
    w = design.attempts
    sensing = design.flight_slots + w * scenario.sensing.attempt_slots
    return CycleFigures(sensing + lam, sensing,
                        update_success_probability_kernel(dist, scenario.sensing.xi_per_m,
                                                          float(w)),
                        prof.position(0, lam))


__all__ = [
    "OPTIMIZERS",
    "CycleDesign",
    "CycleFigures",
    "average_gain",
    "build_cycle",
    "check_cycle_method",
    "observe_brute_force",
    "optimal_flight_time",
    "optimize_cycle",
    "optimize_cycle_brute_force",
    "optimize_cycle_design",
    "optimize_cycle_figures",
    "optimize_cycle_paper",
    "optimize_cycle_threshold",
]

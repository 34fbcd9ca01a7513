"""One update cycle: the sensing / transmission trade-off (Section IV of the paper).

A cycle of task n starts at instant ``t`` at position ``x0``:

1. **sensing flight** of ``k = T_s^f`` slots straight toward the target at
   ``v_max``, clipped to the envelope (:func:`aoi_des.geometry.sensing_flight`);
2. ``omega`` **sensing attempts** of ``t0`` slots while hovering;
   ``P = 1 - (1 - exp(-xi d_s))**omega`` must reach ``p_th``;
3. **transmission**: the UAV follows the gradient of the uplink rate at
   ``v_max`` inside the envelope, never closer to the antenna than the
   minimum separation, and transmits in every slot whose SNR reaches
   ``gamma_th`` until ``omega`` times the data per attempt is sent (eq. (9)).

The objective is the average AoI gain (Subproblem 1)::

    G_avg = P * (g - g_prev) * (T - d + 1) / (d - t)

with ``g = t + T_s`` the generation instant, ``d = g + T_t`` the delivery
instant and ``g_prev`` the previous generation instant of the task (the
caller passes the expected one, ``E[G]``, to make the gain the exact
reduction of the expected total AoI, or the last planned one for the
paper's P~1 gain). The ``+1`` counts the delivery slot itself, in which the
new age already holds.

*Ambiguity of the paper.* Its expanded objective (eq. "expanded average AoI
gain") writes the age factor as ``A_n(t) + T_s + T_t``, the age just before
the delivery, whereas its definition of the AoI gain ``G_n^i`` uses the age
drop ``g_i - g_{i-1} = A_n(t) + T_s``. The drop is what the update removes
from every later slot, so aoi-des uses the definition in both methods.

Two methods:

* :func:`optimize_cycle_paper` -- the paper's iteration. For fixed ``T_t``
  and each sensing time ``T_s``, the flight time comes from the
  transcendental equation (eq. "final Ts")::

      m ln m - (1 - m) ln(1 - m) = (1 - m)(d xi - T_s xi v_max),
      m = 1 - exp(-xi (d - v_max T_s^f)),

  solved with scipy's element-wise bracketing root finder for all ``T_s``
  at once; ``T_s`` is enumerated (O(T)); the transmission is recomputed from
  the new sensing position; repeat until ``G_avg`` changes by less than the
  tolerance (Proposition 1).
* :func:`optimize_cycle_brute_force` -- every (flight slots, attempts) pair
  on the slot grid with the exact transmission phase.

Where they differ: the equation assumes the distance shrinks linearly,
``d - v_max T_s^f``, which holds while the straight line toward the target is
above ``h_min``; after the knee the UAV flies horizontally and the distance
shrinks more slowly, down to ``h_min`` above the target, where the linear
model would still promise a distance of zero. And the sensing step holds
``T_t`` fixed although every extra attempt adds one attempt's data to the
upload. Both are measured in ``analysis/cycle_methods.py``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from aoi_des.model import channel as ch
from aoi_des.model import geometry as geo
from aoi_des.errors import ArgumentError, InfeasibleError
from aoi_des.config.link import bits_per_slot_at, snr_db_at
from aoi_des.planning.schedule import Cycle
from aoi_des.model.sensing import attempt_success_probability, attempts_needed, update_success_probability

if TYPE_CHECKING:
    from aoi_des.config.scenario import Scenario

#: Step [m] of the central differences used for the rate gradient.
GRADIENT_STEP_M = 1e-3


# ---------------------------------------------------------------------------
# Transmission phase
# ---------------------------------------------------------------------------
@dataclass
class TransmissionProfile:
    """Transmission flights from K start points, sampled at the slot boundaries.

    The mean SNR depends on the UAV position only through its horizontal
    distance to the antenna and its height, so the rate gradient lies in the
    vertical plane through the antenna and the start point: each flight is
    computed in that plane, with a signed radial coordinate ``s`` (it may
    pass over the antenna).

    Attributes
    ----------
    s, z : ndarray, shape (L + 1, K)
        Radial coordinate and height [m] at instants 0..L of the phase.
    bits : ndarray, shape (L, K)
        Bits carried by slot j (0 where SNR < gamma_th) [bit].
    snr_db : ndarray, shape (L, K)
        Mean SNR at the start of slot j [dB].
    cum_bits : ndarray, shape (L + 1, K)
        Bits carried by slots 0..j-1 [bit].
    converged : ndarray of bool, shape (K,)
        The flight reached a point where no step improves the rate; the UAV
        hovers there from then on, sending ``tail_bits`` per slot.
    tail_bits : ndarray, shape (K,)
        Bits per slot at the final point [bit].
    """

    origin: NDArray[np.float64]
    direction: NDArray[np.float64]
    s: NDArray[np.float64]
    z: NDArray[np.float64]
    bits: NDArray[np.float64]
    snr_db: NDArray[np.float64]
    cum_bits: NDArray[np.float64]
    converged: NDArray[np.bool_]
    tail_bits: NDArray[np.float64]

    def delivery_offset(self, need_bits: NDArray[np.float64] | float, path: int | None = None
                        ) -> NDArray[np.float64]:
        """Slots from the start of the phase to the delivery, for each need.

        ``need_bits`` broadcasts against the K paths (or indexes ``path``);
        the result is ``inf`` where the data can never be sent.
        """
        cum = self.cum_bits if path is None else self.cum_bits[:, [path]]
        tail = self.tail_bits if path is None else self.tail_bits[[path]]
        need = np.atleast_1d(np.asarray(need_bits, dtype=float))
        if need.ndim == 1 and cum.shape[1] == 1:
            need = need[:, None]  # (M, 1): several needs for one path
        else:
            need = np.broadcast_to(need, (need.shape[0] if need.ndim > 1 else 1, cum.shape[1]))
        L = cum.shape[0] - 1
        out = np.empty(need.shape, dtype=float)
        for k in range(cum.shape[1]):
            j = np.searchsorted(cum[:, k], need[:, k] * (1 - 1e-12), side="left")
            within = j <= L
            rest = need[:, k] - cum[L, k]
            with np.errstate(divide="ignore", invalid="ignore"):
                extra = np.where(tail[k] > 0, np.ceil(rest / tail[k] - 1e-12), np.inf)
            out[:, k] = np.where(within, j, L + extra)
        return out if path is None else out[:, 0]

    def positions(self, path: int, n_slots: int) -> NDArray[np.float64]:
        """Positions [m] at instants 0..n_slots of path ``path``, shape (n_slots+1, 3)."""
        L = self.s.shape[0] - 1
        idx = np.minimum(np.arange(n_slots + 1), L)
        s = self.s[idx, path]
        z = self.z[idx, path]
        xy = self.origin[None, :2] + s[:, None] * self.direction[path][None, :]
        return np.column_stack([xy, z])


def plane_snr_function(scenario: Scenario):
    """Mean SNR [dB] as a function of (signed radial coordinate s, height z) [m].

    The mean SNR depends on the UAV position only through its horizontal
    distance ``|s|`` to the antenna and its height ``z``. For the
    Al-Hourani model the closed form is evaluated directly (the same
    formulas as :class:`aoi_des.channel.AlHouraniChannel`, without its
    per-call checks: this function runs once per slot of every transmission
    flight); other models go through the general link budget.
    """
    bs = scenario.bs_position_m
    model = scenario.channel_model
    r = scenario.radio
    if isinstance(model, ch.AlHouraniChannel):
        a, b = model.a, model.b
        eta_l, eta_n = model.eta_los_db, model.eta_nlos_db
        l_fs = 20.0 * math.log10(model.carrier_hz) + 20.0 * math.log10(
            4.0 * math.pi / ch.SPEED_OF_LIGHT_MPS)
        offset = r.tx_power_dbm - r.noise_dbm - l_fs - eta_n
        ln_a = math.log(a)
        deg = 180.0 / math.pi

        def snr(s: NDArray[np.float64], z: NDArray[np.float64]) -> NDArray[np.float64]:
            dz = z - bs[2]
            d = np.hypot(s, dz)
            phi = np.arcsin(dz / d) * deg
            x = b * (phi - a) - ln_a
            e = np.exp(-np.abs(x))
            p_los = np.where(x >= 0.0, 1.0 / (1.0 + e), e / (1.0 + e))
            return offset - 20.0 * np.log10(d) - p_los * (eta_l - eta_n)

        return snr

    def snr_general(s: NDArray[np.float64], z: NDArray[np.float64]) -> NDArray[np.float64]:
        pts = np.stack([bs[0] + s, np.full_like(s, bs[1]), z], axis=-1)
        return snr_db_at(scenario, pts)

    return snr_general


def cached_transmission_profile(
    scenario: Scenario, start_m: NDArray[np.float64], need_bits: float, max_slots: int
) -> TransmissionProfile:
    """:func:`transmission_profile` of one start point, memoized per scenario.

    Cycles of a task usually end their sensing flight at the same point
    (above the target at ``h_min``), so the same transmission flight is
    asked for again and again by the greedy policy, the DP and the paper's
    iterations. A stored profile answers any request it covers: one that
    carried at least ``need_bits``, or that converged (its tail is known),
    or that already spans ``max_slots``.
    """
    cache: dict[tuple[float, float, float], TransmissionProfile]
    cache = scenario.__dict__.setdefault("_transmission_cache", {})
    key = (float(start_m[0]), float(start_m[1]), float(start_m[2]))
    prof = cache.get(key)
    if prof is not None and (
        prof.cum_bits[-1, 0] >= need_bits or prof.converged[0] or prof.bits.shape[0] >= max_slots
    ):
        return prof
    prof = _transmission_profile_scalar(scenario, np.asarray(start_m, dtype=float), need_bits,
                                        max_slots)
    if len(cache) > 4096:
        cache.clear()
    cache[key] = prof
    return prof


def _plane_snr_scalar(scenario: Scenario):
    """Scalar twin of :func:`plane_snr_function` on Python floats (math module)."""
    bs = scenario.bs_position_m
    model = scenario.channel_model
    r = scenario.radio
    if isinstance(model, ch.AlHouraniChannel):
        a, b = model.a, model.b
        eta_l, eta_n = model.eta_los_db, model.eta_nlos_db
        l_fs = 20.0 * math.log10(model.carrier_hz) + 20.0 * math.log10(
            4.0 * math.pi / ch.SPEED_OF_LIGHT_MPS)
        offset = r.tx_power_dbm - r.noise_dbm - l_fs - eta_n
        ln_a = math.log(a)
        deg = 180.0 / math.pi
        zb = float(bs[2])
        d_eta = eta_l - eta_n
        hypot, asin, exp, log10 = math.hypot, math.asin, math.exp, math.log10

        def snr(s: float, z: float) -> float:
            dz = z - zb
            d = hypot(s, dz)
            x = b * (asin(dz / d) * deg - a) - ln_a
            if x >= 0.0:
                p_los = 1.0 / (1.0 + exp(-x))
            else:
                e = exp(x)
                p_los = e / (1.0 + e)
            return offset - 20.0 * log10(d) - p_los * d_eta

        return snr
    vec = plane_snr_function(scenario)

    def snr_general(s: float, z: float) -> float:
        return float(vec(np.array([s]), np.array([z]))[0])

    return snr_general


def _transmission_profile_scalar(
    scenario: Scenario, start_m: NDArray[np.float64], need_bits: float, max_slots: int
) -> TransmissionProfile:
    """One transmission flight, the algorithm of :func:`transmission_profile`
    written on Python floats: a slot costs a few microseconds instead of the
    tens that numpy's per-call overhead costs on arrays of one element."""
    bs = scenario.bs_position_m
    bx, by, zb = float(bs[0]), float(bs[1]), float(bs[2])
    rx, ry = float(start_m[0]) - bx, float(start_m[1]) - by
    s0 = math.hypot(rx, ry)
    direction = np.array([[rx / s0, ry / s0]]) if s0 > 0 else np.array([[1.0, 0.0]])
    h0, h1 = scenario.uav.min_height_m, scenario.uav.max_height_m
    sep = scenario.bs.min_separation_m
    step = scenario.step_m
    thr = scenario.radio.snr_threshold_db
    h = GRADIENT_STEP_M
    factor = scenario.radio.bandwidth_hz * scenario.timing.slot_s
    snr = _plane_snr_scalar(scenario)
    hypot, sqrt, log2 = math.hypot, math.sqrt, math.log2
    s, z = s0, float(start_m[2])
    s_hist, z_hist, bits_hist, snr_hist, cum_hist = [s], [z], [], [], [0.0]
    cum = 0.0
    converged = False
    for _ in range(int(max_slots)):
        if cum >= need_bits:
            break
        snr_now = snr(s, z)
        b = factor * log2(1.0 + 10.0 ** (snr_now / 10.0)) if snr_now >= thr else 0.0
        bits_hist.append(b)
        snr_hist.append(snr_now)
        cum = cum + b
        cum_hist.append(cum)
        gs = (snr(s + h, z) - snr(s - h, z)) / (2 * h)
        gz = (snr(s, z + h) - snr(s, z - h)) / (2 * h)
        norm = hypot(gs, gz)
        if not norm > 0:
            converged = True
            s_hist.append(s)
            z_hist.append(z)
            continue
        ns = s + step * gs / norm
        nz = min(max(z + step * gz / norm, h0), h1)
        dz = nz - zb
        r = hypot(ns, dz)
        if r < sep and r > 0:
            ns, nz = ns * sep / r, zb + dz * sep / r
        nz = min(max(nz, h0), h1)
        dz = nz - zb
        if hypot(ns, dz) < sep - 1e-9:
            ns = (1.0 if ns >= 0 else -1.0) * sqrt(max(sep * sep - dz * dz, 0.0))
        mv = hypot(ns - s, nz - z)
        if mv > step * (1 + 1e-9):
            ns, nz = s + (ns - s) * step / mv, z + (nz - z) * step / mv
        bad = hypot(ns, nz - zb) < sep - 1e-6 or nz < h0 - 1e-9 or nz > h1 + 1e-9
        if bad or snr(ns, nz) <= snr_now:
            converged = True
        else:
            s, z = ns, nz
        s_hist.append(s)
        z_hist.append(z)
        if converged:
            break
    px, py = bx + s * direction[0, 0], by + s * direction[0, 1]
    tail = bits_per_slot_at(scenario, np.array([[px, py, z]]))
    return TransmissionProfile(
        origin=bs.copy(), direction=direction,
        s=np.array(s_hist)[:, None], z=np.array(z_hist)[:, None],
        bits=np.array(bits_hist, dtype=float).reshape(-1, 1),
        snr_db=np.array(snr_hist, dtype=float).reshape(-1, 1),
        cum_bits=np.array(cum_hist)[:, None], converged=np.array([converged]),
        tail_bits=np.asarray(tail, dtype=float).reshape(1),
    )


def transmission_profile(
    scenario: Scenario, starts_m: NDArray[np.float64], need_bits: NDArray[np.float64] | float,
    max_slots: int,
) -> TransmissionProfile:
    """Simulate the gradient-following transmission flights from K start points.

    Parameters
    ----------
    scenario : Scenario
    starts_m : ndarray, shape (K, 3)
        Positions where the transmission phases start (end of sensing) [m].
    need_bits : float or ndarray, shape (K,)
        Largest amount of data each path must carry [bit]; the simulation
        stops when every path has carried it, converged, or ``max_slots``.
    max_slots : int
        Longest phase simulated [slots].

    Notes
    -----
    Each slot the UAV moves ``v_max * slot_s`` along the normalized rate
    gradient (central differences); the new point is clipped to
    ``[h_min, h_max]`` and pushed out of the minimum-separation disc around
    the antenna. When the step would not increase the SNR the UAV has
    reached the best point it can reach and hovers (this makes the flight
    stop at the constrained optimum instead of oscillating around it).
    """
    starts = np.atleast_2d(np.asarray(starts_m, dtype=float))
    K = starts.shape[0]
    bs = scenario.bs_position_m
    rel = starts[:, :2] - bs[None, :2]
    s0 = np.linalg.norm(rel, axis=1)
    direction = np.where(s0[:, None] > 0, rel / np.where(s0 > 0, s0, 1.0)[:, None],
                         np.array([1.0, 0.0]))
    need = np.broadcast_to(np.asarray(need_bits, dtype=float), (K,))
    h0, h1 = scenario.uav.min_height_m, scenario.uav.max_height_m
    sep = scenario.bs.min_separation_m
    step = scenario.step_m
    thr = scenario.radio.snr_threshold_db
    h = GRADIENT_STEP_M

    snr_fn = plane_snr_function(scenario)
    s = s0.copy()
    z = starts[:, 2].copy()
    s_hist = [s.copy()]
    z_hist = [z.copy()]
    bits_hist: list[NDArray[np.float64]] = []
    snr_hist: list[NDArray[np.float64]] = []
    cum = np.zeros(K)
    cum_hist = [cum.copy()]
    converged = np.zeros(K, dtype=bool)
    slot_bits_factor = scenario.radio.bandwidth_hz * scenario.timing.slot_s
    for _ in range(int(max_slots)):
        active = ~converged & (cum < need)
        if not active.any():
            break
        # SNR at the current points and at the four gradient probes.
        S = np.concatenate([s, s + h, s - h, s, s])
        Z = np.concatenate([z, z, z, z + h, z - h])
        snr_all = snr_fn(S, Z).reshape(5, K)
        snr_now = snr_all[0]
        lin = 10.0 ** (snr_now / 10.0)
        b = np.where(snr_now >= thr, slot_bits_factor * np.log2(1.0 + lin), 0.0)
        bits_hist.append(b)
        snr_hist.append(snr_now)
        cum = cum + b
        cum_hist.append(cum.copy())
        gs = (snr_all[1] - snr_all[2]) / (2 * h)
        gz = (snr_all[3] - snr_all[4]) / (2 * h)
        norm = np.hypot(gs, gz)
        ok = norm > 0
        ns = s + np.where(ok, step * gs / np.where(ok, norm, 1.0), 0.0)
        nz = np.clip(z + np.where(ok, step * gz / np.where(ok, norm, 1.0), 0.0), h0, h1)
        # Keep the minimum separation (radial push-out in the (s, z) plane).
        dz = nz - bs[2]
        r = np.hypot(ns, dz)
        inside = r < sep
        scale = np.where(inside, sep / np.where(r > 0, r, 1.0), 1.0)
        ns = np.where(inside & (r > 0), ns * scale, ns)
        nz = np.where(inside & (r > 0), bs[2] + dz * scale, nz)
        nz = np.clip(nz, h0, h1)
        # If clipping broke the separation again, move radially in s only.
        dz = nz - bs[2]
        still = np.hypot(ns, dz) < sep - 1e-9
        ns = np.where(still, np.sign(np.where(ns == 0, 1.0, ns)) * np.sqrt(
            np.maximum(sep * sep - dz * dz, 0.0)) + 0.0, ns)
        # Never move more than one step.
        mv = np.hypot(ns - s, nz - z)
        too_far = mv > step * (1 + 1e-9)
        fac = np.where(too_far, step / np.where(mv > 0, mv, 1.0), 1.0)
        ns = np.where(too_far, s + (ns - s) * fac, ns)
        nz = np.where(too_far, z + (nz - z) * fac, nz)
        bad = (np.hypot(ns, nz - bs[2]) < sep - 1e-6) | (nz < h0 - 1e-9) | (nz > h1 + 1e-9)
        snr_next = snr_fn(ns, nz)
        stop = bad | (snr_next <= snr_now) | ~ok
        converged |= stop & active
        move = active & ~stop
        s = np.where(move, ns, s)
        z = np.where(move, nz, z)
        s_hist.append(s.copy())
        z_hist.append(z.copy())
    tail = bits_per_slot_at(scenario, np.column_stack([
        bs[0] + s * direction[:, 0], bs[1] + s * direction[:, 1], z]))
    return TransmissionProfile(
        origin=bs.copy(),
        direction=direction,
        s=np.array(s_hist),
        z=np.array(z_hist),
        bits=np.array(bits_hist).reshape(-1, K),
        snr_db=np.array(snr_hist).reshape(-1, K),
        cum_bits=np.array(cum_hist),
        converged=converged,
        tail_bits=tail,
    )


# ---------------------------------------------------------------------------
# Cycle evaluation
# ---------------------------------------------------------------------------
@dataclass(frozen=True)
class CycleDesign:
    """A design (flight slots, attempts) of one cycle and its figures."""

    flight_slots: int
    attempts: int
    transmission_slots: float
    success_probability: float
    average_gain: float
    iterations: int = 0


def average_gain(
    probability: NDArray[np.float64] | float,
    generation_offset: NDArray[np.float64] | float,
    duration: NDArray[np.float64] | float,
    start_slot: int,
    previous_generation: float,
    horizon: int,
) -> NDArray[np.float64]:
    """``G_avg = P (g - g_prev) (T - d + 1) / (d - t)`` [slots] (Subproblem 1).

    Parameters
    ----------
    probability : P of the update.
    generation_offset : ``T_s = g - t`` [slots].
    duration : ``d - t`` [slots].
    start_slot : t, the instant the cycle starts.
    previous_generation : generation instant of the previous update of the
        task (or its expectation) [slots].
    horizon : T [slots].

    Returns 0 where the delivery falls after T (the update is lost).
    """
    P = np.asarray(probability, dtype=float)
    Ts = np.asarray(generation_offset, dtype=float)
    D = np.asarray(duration, dtype=float)
    g = start_slot + Ts
    d = start_slot + D
    with np.errstate(invalid="ignore", divide="ignore"):
        val = P * (g - previous_generation) * (horizon - d + 1) / D
    return np.where((d <= horizon) & np.isfinite(D) & (D > 0), val, -np.inf)


def _sensing_geometry(scenario: Scenario, task: int, start_m: NDArray[np.float64]
                      ) -> tuple[NDArray[np.float64], NDArray[np.float64], int]:
    target = scenario.task_positions_m[task]
    sep = (scenario.bs_position_m, scenario.bs.min_separation_m)
    kmax = geo.max_useful_flight_slots(start_m, target, scenario.step_m,
                                       scenario.uav.min_height_m, scenario.uav.max_height_m, *sep)
    pos = geo.sensing_flight(start_m, target, kmax, scenario.step_m,
                             scenario.uav.min_height_m, scenario.uav.max_height_m, *sep)
    dist = geo.distance_m(pos, target)
    return pos, dist, kmax


def _evaluate_design(
    sc: Scenario, pos: NDArray[np.float64], dist: NDArray[np.float64], k: int, w: int,
    start_slot: int, previous_generation: float, iterations: int = 0,
) -> CycleDesign | None:
    """Exact figures of the design (k flight slots, w attempts) on a sensing flight.

    None when it does not meet ``p_th``, cannot deliver by T, or its gain is
    not finite. ``pos``/``dist`` are the flight's positions and distances to
    the target at every slot (:func:`_sensing_geometry`).
    """
    T = sc.horizon_slots
    t0 = sc.sensing.attempt_slots
    xi = sc.sensing.xi_per_m
    if start_slot + k + w * t0 >= T:
        return None
    P = float(update_success_probability(dist[k], xi, w))
    if P < sc.sensing.p_th:
        return None
    need = w * sc.sensing.data_per_attempt_bits
    prof = cached_transmission_profile(sc, pos[k], need, max_slots=T - start_slot - k - w * t0)
    tt = float(prof.delivery_offset(np.array([need]), path=0)[0])
    Ts = k + w * t0
    G = float(average_gain(P, Ts, Ts + tt, start_slot, previous_generation, T))
    if not np.isfinite(G):
        return None
    return CycleDesign(k, w, tt, P, G, iterations)


def optimize_cycle_brute_force(
    scenario: Scenario, task: int, start_m: NDArray[np.float64], start_slot: int,
    previous_generation: float, max_attempts: int | None = None,
) -> CycleDesign | None:
    """Best (flight slots, attempts) by exhaustive search on the slot grid.

    Every flight duration from 0 to the arrival above the target, and every
    number of attempts from the smallest meeting ``p_th`` up to the point
    where ``P`` rounds to 1 in double precision (more attempts can only
    lengthen the cycle) or the delivery would pass T, with the exact
    transmission phase of each sensing position. Returns None when no design
    delivers by T.
    """
    T = scenario.horizon_slots
    t0 = scenario.sensing.attempt_slots
    D = scenario.sensing.data_per_attempt_bits
    pos, dist, kmax = _sensing_geometry(scenario, task, start_m)
    ks = np.arange(kmax + 1)
    wmin = attempts_needed(dist, scenario.sensing.xi_per_m, scenario.sensing.p_th)
    p = attempt_success_probability(dist, scenario.sensing.xi_per_m)
    # Most attempts that fit before T after a flight of k slots.
    fit = (T - start_slot - ks) // t0
    with np.errstate(divide="ignore"):
        wcap_f = np.ceil(np.log(1e-17) / np.log1p(-np.minimum(p, 1 - 1e-300)))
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
        prof = transmission_profile(scenario, pos[kk], wcap[kk] * D, max_slots=int(budget.max()))
        for j, k in enumerate(kk):
            w = np.arange(wmin[k], wcap[k] + 1)
            if not len(w):
                continue
            tt = prof.delivery_offset(w * D, path=j)
            Ts = k + w * t0
            P = update_success_probability(dist[k], scenario.sensing.xi_per_m, w)
            G = average_gain(P, Ts, Ts + tt, start_slot, previous_generation, T)
            i = int(np.argmax(G))
            if np.isfinite(G[i]) and (best is None or G[i] > best.average_gain):
                best = CycleDesign(int(k), int(w[i]), float(tt[i]), float(P[i]), float(G[i]))
    return best


def _flight_time_equation(x: NDArray[np.float64], Ts: NDArray[np.float64], d0: float,
                          xi: float, v: float) -> NDArray[np.float64]:
    # m ln m - (1-m) ln(1-m) - (1-m)(d xi - Ts xi v) with m = 1 - exp(-xi (d - v x));
    # x [slots], v [m/slot]. Its root is the stationary point of the update's
    # success probability in the flight time, for a fixed sensing time Ts.
    one_minus_m = np.exp(-xi * (d0 - v * x))
    m = -np.expm1(-xi * (d0 - v * x))
    with np.errstate(divide="ignore", invalid="ignore"):
        mlm = np.where(m > 0, m * np.log(m), 0.0)
    return mlm - one_minus_m * np.log(one_minus_m) - one_minus_m * (d0 * xi - Ts * xi * v)


def optimal_flight_time(sensing_slots: NDArray[np.float64], distance_m: float, xi_per_m: float,
                        step_m: float) -> NDArray[np.float64]:
    """Optimal sensing-flight time ``T_s^f`` [slots] for each sensing time ``T_s``.

    Solves the paper's transcendental equation (eq. "final Ts") element-wise
    with :func:`scipy.optimize.elementwise.find_root`, under the paper's
    linear-distance model ``d(x) = d - v_max x`` (valid for ``x < d / v``).
    Where the equation has no root in ``(0, min(T_s, d / v))`` the optimum
    is at a bound: 0 when flying never helps, and ``min(T_s, d / v)``
    (arrive at the target) when it always does.
    """
    from scipy.optimize.elementwise import find_root

    Ts = np.asarray(sensing_slots, dtype=float)
    d0, xi, v = float(distance_m), float(xi_per_m), float(step_m)
    if xi == 0 or d0 == 0:
        return np.zeros_like(Ts)
    hi = np.minimum(Ts, d0 / v * (1 - 1e-12))
    # F > 0 means a longer flight still raises P (F = -q dphi/dx with
    # phi = (T_s - x) ln q the log of the failure probability), so the local
    # maxima of P are the + to - sign changes of F, and the bound hi when
    # F(hi) > 0. F can change sign twice (a maximum, then a minimum before
    # P rises again toward the target), so the sign changes are located on
    # a coarse grid, the first + to - change refined by the root finder, and
    # the better of it and the bound hi kept.
    G = 65
    grid = hi[:, None] * np.linspace(0.0, 1.0, G)[None, :]
    F = _flight_time_equation(grid, Ts[:, None], d0, xi, v)
    down = (F[:, :-1] > 0) & (F[:, 1:] <= 0)
    has = down.any(axis=1)
    out = np.where(F[:, 0] <= 0, 0.0, hi)
    if has.any():
        i = np.argmax(down[has], axis=1)
        rows = np.flatnonzero(has)
        a_, b_ = grid[rows, i], grid[rows, i + 1]
        fb = F[rows, i + 1]
        exact = fb == 0
        root = np.where(exact, b_, 0.0)
        need = ~exact
        if need.any():
            res = find_root(_flight_time_equation, (a_[need], b_[need]),
                            args=(Ts[rows][need], d0, xi, v))
            root[need] = res.x

        def log_fail(x: NDArray[np.float64], ts: NDArray[np.float64]) -> NDArray[np.float64]:
            with np.errstate(divide="ignore"):
                return (ts - x) * np.log(-np.expm1(-xi * (d0 - v * x)))

        ts = Ts[rows]
        use_root = ~(F[rows, -1] > 0) | (log_fail(root, ts) <= log_fail(hi[rows], ts))
        out[rows] = np.where(use_root, root, hi[rows])
    return out


def optimize_cycle_paper(
    scenario: Scenario, task: int, start_m: NDArray[np.float64], start_slot: int,
    previous_generation: float,
) -> CycleDesign | None:
    """The paper's iterative sensing / transmission optimization (Section IV-C).

    1. Start from the design that flies to the point above the target and
       makes the fewest attempts meeting ``p_th`` there; compute its
       transmission time ``T_t``.
    2. Sensing step, ``T_t`` fixed: for every sensing time ``T_s`` (O(T)),
       the flight time from the transcendental equation
       (:func:`optimal_flight_time`), rounded to the better neighbouring
       slot with the true clipped geometry, ``omega = floor((T_s - T_s^f)/t0)``;
       keep the ``T_s`` with the largest ``G_avg`` and ``P >= p_th``.
    3. Transmission step: recompute the transmission from the new sensing
       position, giving a new ``T_t`` and the design's true ``G_avg``.
    4. Repeat 2-3 until ``G_avg`` changes by less than the relative
       tolerance (Proposition 1) or the iteration cap; return the best
       design seen (Proposition 1 claims monotone growth; when an iteration
       lowers ``G_avg`` the previous design is kept and the loop stops).
    """
    sc = scenario
    T = sc.horizon_slots
    t0 = sc.sensing.attempt_slots
    xi = sc.sensing.xi_per_m
    p_th = sc.sensing.p_th
    pos, dist, kmax = _sensing_geometry(sc, task, start_m)
    remaining = T - start_slot

    def true_design(k: int, w: int, iters: int) -> CycleDesign | None:
        return _evaluate_design(sc, pos, dist, k, w, start_slot, previous_generation, iters)

    w0 = int(attempts_needed(dist[kmax], xi, p_th))
    current = true_design(kmax, w0, 0)
    if current is None:
        # Not even the closest sensing point delivers in time (the horizon
        # is about to end): try shorter flights, on a coarse grid of flight
        # times (each candidate costs a transmission flight).
        for k in np.unique(np.linspace(kmax, 0, 17).round().astype(int))[::-1]:
            k = int(k)
            w = int(attempts_needed(dist[k], xi, p_th))
            current = true_design(k, w, 0)
            if current is not None:
                break
        if current is None:
            return None
    best = current
    # Sensing times worth enumerating: up to the remaining horizon, and no
    # more attempts than make P round to 1 at the closest point.
    p_best = float(attempt_success_probability(dist[kmax], xi))
    wcap_close = math.ceil(math.log(1e-17) / math.log1p(-min(p_best, 1 - 1e-16))) \
        if p_best < 1 else 1
    it = 0
    for it in range(1, sc.planner.max_iterations + 1):
        Tt = current.transmission_slots
        ts_max = int(min(remaining - Tt, kmax + max(wcap_close,
                                                     int(attempts_needed(dist[0], xi, p_th))) * t0
                         + t0))
        if ts_max < t0:
            break
        Ts = np.arange(t0, ts_max + 1, dtype=float)
        x = optimal_flight_time(Ts, float(dist[0]), xi, sc.step_m)
        cands = []
        for kk in (np.floor(x), np.ceil(x)):
            k = np.clip(kk, 0, np.minimum(kmax, Ts - t0)).astype(np.int64)
            w = ((Ts - k) // t0).astype(np.int64)
            P = update_success_probability(dist[k], xi, w)
            G = average_gain(P, k + w * t0, k + w * t0 + Tt, start_slot, previous_generation, T)
            G = np.where(P >= p_th, G, -np.inf)
            cands.append((G, k, w))
        G = np.maximum(cands[0][0], cands[1][0])
        pick = cands[1][0] > cands[0][0]
        k_all = np.where(pick, cands[1][1], cands[0][1])
        w_all = np.where(pick, cands[1][2], cands[0][2])
        i = int(np.argmax(G))
        if not np.isfinite(G[i]):
            break
        new = true_design(int(k_all[i]), int(w_all[i]), it)
        if new is None:
            break
        change = abs(new.average_gain - current.average_gain)
        if new.average_gain > best.average_gain:
            best = new
        if new.average_gain < current.average_gain:
            best = CycleDesign(best.flight_slots, best.attempts, best.transmission_slots,
                               best.success_probability, best.average_gain, it)
            break
        current = new
        if change <= sc.planner.tolerance * max(abs(current.average_gain), 1e-300):
            break
    return CycleDesign(best.flight_slots, best.attempts, best.transmission_slots,
                       best.success_probability, best.average_gain,
                       max(best.iterations, it))


def optimize_cycle_threshold(
    scenario: Scenario, task: int, start_m: NDArray[np.float64], start_slot: int,
    previous_generation: float, patience: int = 3,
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
    """
    sc = scenario
    xi = sc.sensing.xi_per_m
    p_th = sc.sensing.p_th
    pos, dist, kmax = _sensing_geometry(sc, task, start_m)
    # Distances are non-increasing along the flight: attempts needed too.
    wmin = attempts_needed(dist, xi, p_th)
    best: CycleDesign | None = None
    worse = 0
    w = int(wmin[kmax])
    while True:
        ok = np.flatnonzero(wmin <= w)
        k = int(ok[0])
        design = _evaluate_design(sc, pos, dist, k, w, start_slot, previous_generation)
        if design is not None and (best is None or design.average_gain > best.average_gain):
            best = design
            worse = 0
        else:
            worse += 1
        if k == 0 or worse >= patience:
            return best
        w += 1


def build_cycle(
    scenario: Scenario, task: int, start_m: NDArray[np.float64], start_slot: int,
    design: CycleDesign,
) -> Cycle:
    """Materialize a design into a :class:`~aoi_des.plan.Cycle` with its trajectory."""
    sc = scenario
    t0 = sc.sensing.attempt_slots
    k, w = design.flight_slots, design.attempts
    target = sc.task_positions_m[task]
    flight = geo.sensing_flight(start_m, target, k, sc.step_m, sc.uav.min_height_m,
                                sc.uav.max_height_m, sc.bs_position_m, sc.bs.min_separation_m)
    sense_pos = flight[-1]
    need = w * sc.sensing.data_per_attempt_bits
    g = start_slot + k + w * t0
    prof = cached_transmission_profile(sc, sense_pos, need, max_slots=sc.horizon_slots - g)
    lam = prof.delivery_offset(np.array([need]), path=0)[0]
    if not np.isfinite(lam):
        raise InfeasibleError(
            f"task {task}: the transmission from the sensing point cannot carry the data "
            f"(gamma_th = {sc.radio.snr_threshold_db} dB not met where the rate-gradient "
            "flight ends)")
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
    p = float(attempt_success_probability(dist, sc.sensing.xi_per_m))
    return Cycle(
        task=int(task),
        start_slot=int(start_slot),
        sensing_start_slot=int(start_slot + k),
        attempts=int(w),
        generation_slot=int(g),
        transmission_start_slot=int(tx_slots[0]) if len(tx_slots) else int(g),
        delivery_slot=int(g + lam),
        success_probability=float(update_success_probability(dist, sc.sensing.xi_per_m, w)),
        attempt_probability=p,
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


def optimize_cycle(
    scenario: Scenario, task: int, start_m: NDArray[np.float64] | tuple[float, ...],
    start_slot: int, previous_generation: float, method: str | None = None,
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
        Instant the cycle starts.
    previous_generation : float
        Generation instant of the task's previous update (or its expectation;
        ``-A_n(0)`` before the first) [slots].
    method : {"paper", "threshold", "brute-force"}, optional
        Default: ``scenario.planner.cycle_method``.
    """
    method = method or scenario.planner.cycle_method
    x0 = np.asarray(start_m, dtype=float)
    if method == "paper":
        design = optimize_cycle_paper(scenario, task, x0, start_slot, previous_generation)
    elif method == "brute-force":
        design = optimize_cycle_brute_force(scenario, task, x0, start_slot, previous_generation)
    elif method == "threshold":
        design = optimize_cycle_threshold(scenario, task, x0, start_slot, previous_generation)
    else:
        raise ArgumentError(f"unknown cycle method {method!r} (paper, threshold, brute-force)")
    if design is None:
        return None
    return build_cycle(scenario, task, x0, start_slot, design)

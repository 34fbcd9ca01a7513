"""The transmission phase of an update cycle: the rate-gradient flight (Section IV-B).

After its sensing attempts the UAV uploads the data: it flies at ``v_max``
along the gradient of the uplink rate, inside the height envelope and never
closer to the antenna than the minimum separation, and each slot whose mean
SNR reaches ``gamma_th`` carries ``R t_0`` bits (eqs. (7)-(9)), until the
sensed data are sent. The paper states the rule ("the UAV moves towards the
direction with the fastest uplink rate increment ... with the maximum speed",
Section IV-B, the transmission subproblem (16)); this module computes it.

The mean SNR depends on the UAV position only through its horizontal
distance to the antenna and its height, so the gradient lies in the vertical
plane through the antenna and the start point: the flight is computed on
that plane (:func:`aoi_des.config.link.plane_snr_db`), with a signed radial
coordinate ``s`` (it may pass over the antenna) and the height ``z``.

Two twins compute the same flight:

* :func:`transmission_profile`, vectorised over K start points (the brute
  force evaluates hundreds of sensing positions at once);
* :func:`transmission_profile_scalar`, one start point, its slot loop
  compiled (:func:`_fly`; the paper's iteration, the threshold search and
  every materialized cycle ask for one flight at a time, where numpy's
  per-call overhead would dominate; a slot costs some 0.1 us).

A :class:`~aoi_des.planning.transmission_cache.TransmissionCache` answers
repeated requests for the flight from the same start point (cycles of a task
usually end their sensing above the target).

References
----------
.. [1] S. Zhang, H. Zhang, L. Song, Z. Han and H. V. Poor, "Sensing and
   Communication Tradeoff Design for AoI Minimization in a Cellular Internet
   of UAVs", Section IV-B (transmission optimization) and eqs. (7)-(9).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np
from numpy.typing import NDArray

from aoi_des.config.link import (
    BITS_SLACK,
    has_plane_snr_gradient,
    plane_bits_per_slot,
    plane_snr_db,
    plane_snr_gradient,
    slot_bits,
)
from aoi_des.model.arrays import FloatArray
from aoi_des.model.channel import (
    AL_HOURANI_KERNEL,
    al_hourani_mean_pathloss_plane_gradient,
    mean_pathloss_floor_kernel,
    plane_pathloss_kernel,
)
from aoi_des.model.jit import kernel, python_hypot, python_max, python_min
from aoi_des.model.radio import slot_bits_kernel

if TYPE_CHECKING:
    from aoi_des.config.scenario import Scenario

#: Margin [dB] over the envelope's best mean SNR in
#: :meth:`~aoi_des.planning.transmission_cache.TransmissionCache.cannot_deliver`.
BOUND_MARGIN_DB = 3.0


GRADIENT_STEP_M = 1e-3
"""Step [m] of the central differences of the rate gradient, for channels without a closed form."""


@dataclass
class TransmissionProfile:
    """Transmission flights from K start points, sampled at the slot boundaries.

    Attributes
    ----------
    origin : ndarray, shape (3,)
        Antenna position [m]; the planes pass through it.
    direction : ndarray, shape (K, 2)
        Unit horizontal direction of each plane (antenna -> start point).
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
    uploads : object
        Memory of the materialized cycles' upload arrays on path 0, kept by
        :func:`aoi_des.planning.cycle.build_cycle` (None until asked; a
        function of the arrays above, which a profile never changes).
    """

    origin: FloatArray
    direction: FloatArray
    s: FloatArray
    z: FloatArray
    bits: FloatArray
    snr_db: FloatArray
    cum_bits: FloatArray
    converged: NDArray[np.bool_]
    tail_bits: FloatArray
    uploads: Any = field(default=None, repr=False, compare=False)

    def covers(self, need_bits: float, max_slots: int) -> bool:
        """Whether this one-path profile answers a request for ``need_bits`` within ``max_slots``.

        It does when it carried at least ``need_bits``, converged (its tail
        is known), or already spans ``max_slots``: a longer simulation of the
        same deterministic flight would only extend it.
        """
        return bool(self.cum_bits[-1, 0] >= need_bits or self.converged[0]
                    or self.bits.shape[0] >= max_slots)

    def delivery_offset(self, need_bits: FloatArray | float, path: int | None = None
                        ) -> FloatArray:
        """Slots from the start of the phase to the delivery, for each need.

        ``need_bits`` [bit] broadcasts against the K paths (or indexes
        ``path``); the result [slots] is ``inf`` where the data can never be
        sent. The bits are compared with the relative slack ``BITS_SLACK``, so that a
        slot that completes the upload up to rounding completes it.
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
            j = np.searchsorted(cum[:, k], need[:, k] * (1 - BITS_SLACK), side="left")
            within = j <= L
            rest = need[:, k] - cum[L, k]
            with np.errstate(divide="ignore", invalid="ignore"):
                extra = np.where(tail[k] > 0, np.ceil(rest / tail[k] - 1e-12), np.inf)
            out[:, k] = np.where(within, j, L + extra)
        return out if path is None else out[:, 0]

    def delivery_offset_scalar(self, need_bits: float) -> float:
        """:meth:`delivery_offset` of one need on path 0, as a float (the same arithmetic,
        compiled: :func:`delivery_offset_kernel`)."""
        return delivery_offset_kernel(self.cum_bits[:, 0], float(self.tail_bits[0]),
                                      float(need_bits))

    def position(self, path: int, instant: int) -> FloatArray:
        """``positions(path, instant)[-1]``: the position [m] at one instant, shape (3,)."""
        i = min(int(instant), self.s.shape[0] - 1)
        s = self.s[i, path]
        return np.array([self.origin[0] + s * self.direction[path, 0],
                         self.origin[1] + s * self.direction[path, 1], self.z[i, path]])

    def positions(self, path: int, n_slots: int) -> FloatArray:
        """Positions [m] at instants 0..n_slots of path ``path``, shape (n_slots+1, 3)."""
        L = self.s.shape[0] - 1
        idx = np.minimum(np.arange(n_slots + 1), L)
        s = self.s[idx, path]
        z = self.z[idx, path]
        xy = self.origin[None, :2] + s[:, None] * self.direction[path][None, :]
        return np.column_stack([xy, z])


@kernel
def delivery_offset_kernel(cum_bits: FloatArray, tail_bits: float, need_bits: float) -> float:
    """Slots [slots] from the start of one path's upload to its delivery of ``need_bits`` [bit].

    :meth:`TransmissionProfile.delivery_offset` of one need on one path, on
    its running sums ``cum_bits`` (instants ``0..L``) and tail ``tail_bits``
    [bit per slot]: the first instant whose sum reaches the need (with the
    relative slack ``BITS_SLACK``), else ``L`` plus the tail's slots, ``inf``
    without a tail.
    """
    L = cum_bits.shape[0] - 1
    j = np.searchsorted(cum_bits, need_bits * (1 - BITS_SLACK), side="left")
    if j <= L:
        return float(j)
    if not tail_bits > 0:
        return math.inf
    # float(L + math.ceil(x)) of the integer L and the float x: the same one
    # rounding of the exact sum.
    return float(L) + np.ceil((need_bits - cum_bits[L]) / tail_bits - 1e-12)


def transmission_profile(
    scenario: Scenario, starts_m: FloatArray, need_bits: FloatArray | float, max_slots: int,
) -> TransmissionProfile:
    """Simulate the gradient-following transmission flights from K start points.

    Parameters
    ----------
    scenario : Scenario
        Gives the link (:mod:`aoi_des.config.link`), the envelope
        ``[h_min, h_max]``, the minimum separation and ``v_max slot_s``.
    starts_m : ndarray, shape (K, 3)
        Positions where the transmission phases start (end of sensing) [m].
    need_bits : float or ndarray, shape (K,)
        Largest amount of data each path must carry [bit]; the simulation
        stops when every path has carried it, converged, or ``max_slots``.
    max_slots : int
        Longest phase simulated [slots].

    Returns
    -------
    TransmissionProfile
        K paths.

    Notes
    -----
    Each slot the UAV moves ``v_max * slot_s`` along the normalized SNR
    gradient (the rate is increasing in the SNR, so the directions agree):
    the channel's closed form where it has one
    (:func:`~aoi_des.config.link.plane_snr_gradient`, the Al-Hourani model),
    else central differences of step :data:`GRADIENT_STEP_M`. On the paper
    scenario the closed form and the differences (whose rounding error is
    about 1e-10 of the gradient) fly the same slots with the same bits to
    about 1e-9 relative; ``tests/planning/test_transmission.py`` checks
    it. The new point
    is clipped to ``[h_min, h_max]`` and pushed out of the minimum-separation
    disc around the antenna. When the step would not increase the SNR the
    UAV has reached the best point it can reach and hovers (this makes the
    flight stop at the constrained optimum instead of oscillating around it).

    The slot loop is written out once here for arrays and once in
    :func:`_fly` (compiled) for one path, with the same arithmetic;
    ``tests/planning/test_cycle.py`` checks that the two agree.
    """
    starts = np.atleast_2d(np.asarray(starts_m, dtype=float))
    K = starts.shape[0]
    zb = scenario.bs.position_m[2]
    rel = starts[:, :2] - scenario.bs_position_m[None, :2]
    s0 = np.linalg.norm(rel, axis=1)
    # A start right above the antenna has no plane of its own: any will do.
    direction = np.where(s0[:, None] > 0, rel / np.where(s0 > 0, s0, 1.0)[:, None],
                         np.array([1.0, 0.0]))
    need = np.broadcast_to(np.asarray(need_bits, dtype=float), (K,))
    h0, h1 = scenario.uav.min_height_m, scenario.uav.max_height_m
    sep = scenario.bs.min_separation_m
    step = scenario.step_m
    h = GRADIENT_STEP_M
    analytic = has_plane_snr_gradient(scenario)
    s = s0.copy()
    z = starts[:, 2].copy()
    s_hist, z_hist = [s.copy()], [z.copy()]
    bits_hist: list[FloatArray] = []
    snr_hist: list[FloatArray] = []
    cum = np.zeros(K)
    cum_hist = [cum.copy()]
    converged = np.zeros(K, dtype=bool)
    for _ in range(int(max_slots)):
        active = ~converged & (cum < need)
        if not active.any():
            break
        if analytic:
            snr_now, gs, gz = plane_snr_gradient(scenario, s, z)
        else:
            # SNR at the current points and at the four gradient probes.
            snr_all = plane_snr_db(scenario, np.concatenate([s, s + h, s - h, s, s]),
                                   np.concatenate([z, z, z, z + h, z - h])).reshape(5, K)
            snr_now = snr_all[0]
            gs = (snr_all[1] - snr_all[2]) / (2 * h)
            gz = (snr_all[3] - snr_all[4]) / (2 * h)
        b = slot_bits(scenario, snr_now)
        bits_hist.append(b)
        snr_hist.append(snr_now)
        cum = cum + b
        cum_hist.append(cum.copy())
        norm = np.hypot(gs, gz)
        ok = norm > 0
        ns = s + np.where(ok, step * gs / np.where(ok, norm, 1.0), 0.0)
        nz = np.clip(z + np.where(ok, step * gz / np.where(ok, norm, 1.0), 0.0), h0, h1)
        ns, nz = _keep_separation(ns, nz, s, z, zb, sep, h0, h1, step)
        bad = (np.hypot(ns, nz - zb) < sep - 1e-6) | (nz < h0 - 1e-9) | (nz > h1 + 1e-9)
        stop = bad | (plane_snr_db(scenario, ns, nz) <= snr_now) | ~ok
        converged |= stop & active
        move = active & ~stop
        s = np.where(move, ns, s)
        z = np.where(move, nz, z)
        s_hist.append(s.copy())
        z_hist.append(z.copy())
    return TransmissionProfile(
        origin=scenario.bs_position_m.copy(),
        direction=direction,
        s=np.array(s_hist),
        z=np.array(z_hist),
        bits=np.array(bits_hist).reshape(-1, K),
        snr_db=np.array(snr_hist).reshape(-1, K),
        cum_bits=np.array(cum_hist),
        converged=converged,
        tail_bits=plane_bits_per_slot(scenario, s, z),
    )


def _keep_separation(ns: FloatArray, nz: FloatArray, s: FloatArray, z: FloatArray, zb: float,
                     sep: float, h0: float, h1: float, step: float
                     ) -> tuple[FloatArray, FloatArray]:
    """Proposed points moved out of the separation disc and back to one step (arrays)."""
    # Radial push-out in the (s, z) plane.
    dz = nz - zb
    r = np.hypot(ns, dz)
    inside = r < sep
    scale = np.where(inside, sep / np.where(r > 0, r, 1.0), 1.0)
    ns = np.where(inside & (r > 0), ns * scale, ns)
    nz = np.clip(np.where(inside & (r > 0), zb + dz * scale, nz), h0, h1)
    # If clipping broke the separation again, move radially in s only.
    dz = nz - zb
    still = np.hypot(ns, dz) < sep - 1e-9
    ns = np.where(still, np.sign(np.where(ns == 0, 1.0, ns)) * np.sqrt(
        np.maximum(sep * sep - dz * dz, 0.0)) + 0.0, ns)
    # Never move more than one step.
    mv = np.hypot(ns - s, nz - z)
    too_far = mv > step * (1 + 1e-9)
    fac = np.where(too_far, step / np.where(mv > 0, mv, 1.0), 1.0)
    return np.where(too_far, s + (ns - s) * fac, ns), np.where(too_far, z + (nz - z) * fac, nz)


class FlightConstants(NamedTuple):
    """What the compiled flight (:func:`_fly`) reads of a scenario, laid out once.

    A function of the scenario's link, channel, envelope and step: not of
    its horizon. A :class:`~aoi_des.planning.transmission_cache.TransmissionCache`
    keeps its scenario's (:func:`flight_constants`).
    """

    kind: int
    channel: FloatArray
    link: FloatArray
    origin: FloatArray
    bs_x: float
    bs_y: float


def flight_constants(scenario: Scenario) -> FlightConstants:
    """:class:`FlightConstants` of ``scenario``: ``(kind, channel)`` of the compiled pathloss,
    :func:`_fly`'s ``link`` array and the antenna position [m]."""
    bx, by, zb = (float(c) for c in scenario.bs.position_m)
    kind, channel = scenario.channel_model.kernel_parameters()
    r = scenario.radio
    link = np.array([zb, r.tx_power_dbm, r.noise_dbm, r.snr_threshold_db, r.bandwidth_hz,
                     scenario.timing.slot_s, scenario.uav.min_height_m,
                     scenario.uav.max_height_m, scenario.bs.min_separation_m, scenario.step_m,
                     GRADIENT_STEP_M], dtype=float)
    # Left writeable (nothing writes them): the compiled flight sees the
    # array type it sees without the constants, one specialization.
    return FlightConstants(kind, channel, link, scenario.bs_position_m.copy(), bx, by)


def transmission_profile_scalar(
    scenario: Scenario, start_m: FloatArray, need_bits: float, max_slots: int, *,
    resume: TransmissionProfile | None = None, give_up_bits: float | None = None,
    constants: FlightConstants | None = None,
) -> TransmissionProfile:
    """One transmission flight, compiled: :func:`transmission_profile` for K = 1.

    Parameters
    ----------
    scenario : Scenario
    start_m : ndarray, shape (3,)
        Position where the transmission phase starts [m].
    need_bits : float
        Data to carry [bit]; the flight stops when it is sent, at
        convergence, or after ``max_slots``.
    max_slots : int
        Longest phase simulated [slots].
    resume : TransmissionProfile, optional
        A shorter, unconverged flight from ``start_m`` (this function's
        result for a smaller need or horizon): the flight goes on from its
        last slot instead of from the start. The loop's state at a slot is a
        function of the position alone (and the bits carried so far), so
        the result is the one computed from the start.
    give_up_bits : float, optional
        An upper bound [bit] on the bits of any slot of any flight of the
        scenario (:meth:`TransmissionCache.cannot_deliver`'s). The flight
        then stops at the first slot from which the data could not be sent
        within ``max_slots`` even at that rate (with the slack of
        :meth:`TransmissionProfile.delivery_offset`): a flight that would
        not deliver by ``max_slots`` stops early, one that would is flown
        as without it. The result is then the flight's prefix, and
        :meth:`TransmissionProfile.covers` the request is False.
    constants : FlightConstants, optional
        :func:`flight_constants` of ``scenario`` (computed when not given).

    Returns
    -------
    TransmissionProfile
        One path.

    Notes
    -----
    The algorithm of :func:`transmission_profile`, slot by slot, in the
    compiled :func:`_fly` (the channel's compiled pathloss,
    :func:`aoi_des.model.channel.plane_pathloss_kernel`, or the closed-form
    gradient of the Al-Hourani model): the same operations in the same
    order as the loop on Python floats it replaced, but for the two checks
    whose outcome a bound decides (the separation disc's and the step
    length's, without their hypot), so the same flights to the last bit
    (``tests/planning/test_plan_identity.py``); ``_fly.py_func`` runs it as
    Python.
    """
    k = constants if constants is not None else flight_constants(scenario)
    rx, ry = float(start_m[0]) - k.bs_x, float(start_m[1]) - k.bs_y
    s0 = python_hypot(rx, ry)
    direction = np.array([[rx / s0, ry / s0]]) if s0 > 0 else np.array([[1.0, 0.0]])
    if resume is None:
        s_in, z_in = np.array([s0]), np.array([float(start_m[2])])
        bits_in = snr_in = np.zeros(0)
        cum_in = np.zeros(1)
    else:
        s_in, z_in = resume.s[:, 0], resume.z[:, 0]
        bits_in, snr_in, cum_in = resume.bits[:, 0], resume.snr_db[:, 0], resume.cum_bits[:, 0]
    cap = math.inf if give_up_bits is None else give_up_bits * (1 + 1e-9)
    s, z, bits, snr, cum, converged, tail = _fly(
        k.kind, k.channel, k.link, np.ascontiguousarray(s_in), np.ascontiguousarray(z_in),
        np.ascontiguousarray(bits_in), np.ascontiguousarray(snr_in),
        np.ascontiguousarray(cum_in), float(need_bits), int(max_slots), cap)
    return TransmissionProfile(
        origin=k.origin.copy(), direction=direction,
        s=s[:, None], z=z[:, None], bits=bits[:, None], snr_db=snr[:, None],
        cum_bits=cum[:, None], converged=np.array([converged]), tail_bits=np.array([tail]))


#: Margin [dB] over the rounding of the distance bound of :func:`cannot_reach`.
REACH_MARGIN_DB = 0.01

#: Pieces of the upload in which :func:`cannot_reach` bounds the bits.
REACH_PIECES = 16


@kernel
def _slot_bits_beyond(kind: int, channel: FloatArray, link: FloatArray, cap: float,
                      distance_m: float, height_m: float) -> float:
    """An upper bound [bit] on the bits of a slot flown at least ``distance_m`` [m] from the
    antenna and at most ``height_m`` [m] high: ``cap``, or less where the channel bounds
    its pathloss there (:func:`~aoi_des.model.channel.mean_pathloss_floor_kernel`, with
    the height offset ``min(height_m, h_max) - H``), with :data:`REACH_MARGIN_DB` over
    the rounding. It grows as the distance falls and as the height rises."""
    floor = mean_pathloss_floor_kernel(kind, channel, distance_m,
                                       python_min(height_m, link[7]) - link[0])
    if floor == -math.inf:
        return cap
    snr = (link[1] - floor) - link[2] + REACH_MARGIN_DB
    return python_min(cap, slot_bits_kernel(snr, link[3], link[4], link[5]))


@kernel
def cannot_reach(kind: int, channel: FloatArray, link: FloatArray, cap: float, bs_x: float,
                 bs_y: float, start_m: FloatArray, need_bits: float, n_slots: int) -> bool:
    """Whether no transmission flight from ``start_m`` [m] sends ``need_bits`` [bit] in
    ``n_slots`` slots: a test without flying, tighter than ``cap`` [bit per slot] alone.

    ``(kind, channel, link, bs_x, bs_y)`` are :func:`flight_constants`'s,
    ``cap`` a bound on the bits of any slot of any flight (the envelope's,
    :meth:`~aoi_des.planning.transmission_cache.TransmissionCache.cannot_deliver`'s).

    The bound: a flight (:func:`_fly`) moves at most ``v_max t_0`` per slot
    (a step not pushed out is one gradient step, within 1e-9 of it; one
    pushed out is shortened to it), so in slot ``j`` it is at least ``rho_0
    - j v_max t_0`` from the antenna (``rho_0`` the start's distance) and at
    most ``z_0 + j v_max t_0`` high, and its tail slots after convergence
    are too. A slot's bits grow with the SNR, which :func:`_slot_bits_beyond`
    bounds there. Cut into :data:`REACH_PIECES` pieces, each slot of a piece
    is bounded at the piece's last slot (the bound grows with ``j``): if the
    sum stays below the need (with the slack of
    :meth:`TransmissionProfile.delivery_offset` and ``1e-9`` more), no slot
    ``j <= n_slots`` of the flight reaches it, and the flight would return
    the same verdict. The start's distance is taken ``1e-12`` smaller, its
    height ``1e-9`` m higher and the step ``1e-6`` longer, margins over
    their rounding.
    """
    need_lo = need_bits * (1 - BITS_SLACK)
    if need_lo > n_slots * cap * (1 + 1e-9):
        return True
    rho = python_hypot(python_hypot(start_m[0] - bs_x, start_m[1] - bs_y),
                       start_m[2] - link[0]) * (1 - 1e-12)
    z0 = start_m[2] + 1e-9
    step = link[9] * (1 + 1e-6)
    piece = max((n_slots + REACH_PIECES - 1) // REACH_PIECES, 1)
    total = 0.0
    for a in range(0, n_slots, piece):
        b = min(n_slots, a + piece)
        total += (b - a) * _slot_bits_beyond(kind, channel, link, cap, rho - (b - 1) * step,
                                             z0 + (b - 1) * step)
        if not need_lo > total * (1 + 1e-9):
            return False
    return True


@kernel
def _plane_snr(kind: int, channel: FloatArray, link: FloatArray, s: float, z: float) -> float:
    """Mean SNR [dB] at ``(s, z)`` of the plane: ``(P_T - PL) - sigma^2`` (eq. (6))."""
    return (link[1] - plane_pathloss_kernel(kind, channel, abs(s), z - link[0], z)) - link[2]


@kernel
def _plane_snr_gradient(channel: FloatArray, link: FloatArray, s: float, z: float
                        ) -> tuple[float, float, float]:
    """Mean SNR [dB] and its gradient [dB/m] in ``(s, z)``, closed form (Al-Hourani).

    ``d|s|/ds = sign(s)`` (0 at ``s = 0``, where the two sides of the antenna
    mirror each other, as a central difference gives).
    """
    pl, d_r, d_dz = al_hourani_mean_pathloss_plane_gradient(channel, abs(s), z - link[0])
    d_s = -d_r if s > 0 else (d_r if s < 0 else 0.0)
    return (link[1] - pl) - link[2], d_s, -d_dz


@kernel
def _grown(a: FloatArray, n: int, size: int) -> FloatArray:
    """``a[:n]`` in a new array of ``size`` elements (the rest uninitialized)."""
    out = np.empty(size)
    out[:n] = a[:n]
    return out


@kernel
def _fly(kind: int, channel: FloatArray, link: FloatArray, s_in: FloatArray, z_in: FloatArray,
         bits_in: FloatArray, snr_in: FloatArray, cum_in: FloatArray, need_bits: float,
         max_slots: int, cap: float
         ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray, bool, float]:
    """The slot loop of :func:`transmission_profile_scalar`, from the flight given so far.

    ``link`` holds ``(H, P_T, sigma^2, gamma_th, W_B, t_0, h_min, h_max,
    min separation, v_max t_0, central-difference step)``; ``cap`` the
    give-up bound per slot [bit] (``inf``: never). Returns the positions,
    bits, SNRs and running sums of every slot flown (the given ones
    first), whether the flight converged, and the bits per slot at its
    last point.
    """
    zb, th, bw, slot = float(link[0]), float(link[3]), float(link[4]), float(link[5])
    h0, h1, sep, step = float(link[6]), float(link[7]), float(link[8]), float(link[9])
    h = float(link[10])
    sep_out, step_far = sep * (1 + 1e-12), step * 1e6
    analytic = kind == AL_HOURANI_KERNEL
    flown = bits_in.shape[0]
    size = max(flown, min(max_slots, flown + 256))
    s_hist = _grown(s_in, flown + 1, size + 1)
    z_hist = _grown(z_in, flown + 1, size + 1)
    cum_hist = _grown(cum_in, flown + 1, size + 1)
    bits_hist = _grown(bits_in, flown, size)
    snr_hist = _grown(snr_in, flown, size)
    s, z, cum = float(s_hist[flown]), float(z_hist[flown]), float(cum_hist[flown])
    gs = gz = gs_next = gz_next = 0.0
    if analytic:
        snr_now, gs, gz = _plane_snr_gradient(channel, link, s, z)
    else:
        snr_now = _plane_snr(kind, channel, link, s, z)
    converged = False
    # Giving up: the slots still to fly, at most cap bits each, cannot carry
    # what is left (the bound of cannot_deliver, with its slack).
    need_lo = need_bits * (1 - BITS_SLACK)
    n = flown
    for j in range(flown, max_slots):
        if cum >= need_bits or cum + (max_slots - j) * cap < need_lo:
            break
        if j == size:
            size = min(max_slots, 2 * size)
            s_hist = _grown(s_hist, j + 1, size + 1)
            z_hist = _grown(z_hist, j + 1, size + 1)
            cum_hist = _grown(cum_hist, j + 1, size + 1)
            bits_hist = _grown(bits_hist, j, size)
            snr_hist = _grown(snr_hist, j, size)
        b = slot_bits_kernel(snr_now, th, bw, slot)
        bits_hist[j] = b
        snr_hist[j] = snr_now
        cum = cum + b
        cum_hist[j + 1] = cum
        n = j + 1
        if not analytic:
            gs = (_plane_snr(kind, channel, link, s + h, z)
                  - _plane_snr(kind, channel, link, s - h, z)) / (2 * h)
            gz = (_plane_snr(kind, channel, link, s, z + h)
                  - _plane_snr(kind, channel, link, s, z - h)) / (2 * h)
        norm = python_hypot(gs, gz)
        if not norm > 0:
            converged = True
            s_hist[j + 1] = s
            z_hist[j + 1] = z
            break
        ns = s + step * gs / norm
        nz = python_min(python_max(z + step * gz / norm, h0), h1)
        dz = nz - zb
        # Outside the separation disc, the clipped point needs no push-out and
        # passes the checks below (r >= sep, h0 <= nz <= h1): they are made
        # only for a point that was pushed out or shortened to one step.
        # python_hypot is within one ulp, so r >= max(|ns|, |dz|) (1 - 2^-52):
        # a coordinate past sep_out puts the point outside, without r.
        moved = abs(ns) < sep_out and abs(dz) < sep_out
        if moved:
            r = python_hypot(ns, dz)
            moved = r < sep
        if moved:
            if r > 0:
                ns, nz = ns * sep / r, zb + dz * sep / r
            nz = python_min(python_max(nz, h0), h1)
            dz = nz - zb
            if python_hypot(ns, dz) < sep - 1e-9:
                ns = (1.0 if ns >= 0 else -1.0) * math.sqrt(python_max(sep * sep - dz * dz, 0.0))
        # A step not pushed out, from a point of the envelope, is one gradient
        # step (the height clipped toward z): its length is step to within
        # 2^-52 (|s| + |z| + 2 step) + 4 ulp, below the 1e-9 margin while
        # |s| + |z| < 1e6 step, so it is never shortened: mv is computed only
        # otherwise.
        if moved or not (h0 <= z <= h1 and abs(s) + abs(z) < step_far):
            mv = python_hypot(ns - s, nz - z)
            if mv > step * (1 + 1e-9):
                ns, nz = s + (ns - s) * step / mv, z + (nz - z) * step / mv
                moved = True
        bad = moved and (python_hypot(ns, nz - zb) < sep - 1e-6 or nz < h0 - 1e-9
                         or nz > h1 + 1e-9)
        # The SNR (and gradient) at the accepted point is the next slot's:
        # computed once.
        if bad:
            snr_next = math.nan
        elif analytic:
            snr_next, gs_next, gz_next = _plane_snr_gradient(channel, link, ns, nz)
        else:
            snr_next = _plane_snr(kind, channel, link, ns, nz)
        converged = bad or snr_next <= snr_now
        if not converged:
            s, z, snr_now, gs, gz = ns, nz, snr_next, gs_next, gz_next
        s_hist[j + 1] = s
        z_hist[j + 1] = z
        if converged:
            break
    tail = slot_bits_kernel(_plane_snr(kind, channel, link, s, z), th, bw, slot)
    return (s_hist[:n + 1].copy(), z_hist[:n + 1].copy(), bits_hist[:n].copy(),
            snr_hist[:n].copy(), cum_hist[:n + 1].copy(), converged, tail)


__all__ = [
    "BOUND_MARGIN_DB",
    "GRADIENT_STEP_M",
    "FlightConstants",
    "TransmissionProfile",
    "cannot_reach",
    "delivery_offset_kernel",
    "flight_constants",
    "transmission_profile",
    "transmission_profile_scalar",
]

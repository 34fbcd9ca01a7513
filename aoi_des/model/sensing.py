"""Probabilistic sensing model (Section II-B of the paper, eqs. (2)-(4)).

Each sensing attempt lasts ``t0`` slots and succeeds with probability
``p = exp(-xi * d)`` (eq. (2)), ``d`` the UAV-target distance; after ``omega``
independent attempts the update's sensing succeeds with probability
``P = 1 - (1 - p)**omega`` (eq. (3)), which must reach ``p_th`` (eq. (4)).

:func:`optimal_flight_time` solves the paper's transcendental equation (17):
the sensing-flight time that maximizes ``P`` for a given sensing time, when
the distance shrinks at ``v_max`` (Section IV-A1); the planner's
:func:`aoi_des.planning.cycle.optimize_cycle_paper` uses it.

References
----------
.. [1] V. V. Shakhov and I. Koo, "Experiment design for parameter estimation
   in probabilistic sensing models," IEEE Sensors J., 17(24), 2017.
.. [2] S. Zhang, H. Zhang, L. Song, Z. Han and H. V. Poor, "Sensing and
   Communication Tradeoff Design for AoI Minimization in a Cellular Internet
   of UAVs", eqs. (2)-(4) and (17).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.optimize.elementwise import find_root

from aoi_des.model.arrays import FloatArray

#: Cap on the number of attempts computed by :func:`attempts_needed` (2**53).
MAX_ATTEMPTS = float(2**53)

#: Failure probability ``(1 - p)**omega`` below which ``P`` rounds to 1 in
#: double precision: more attempts cannot raise ``P`` [-].
P_ROUNDS_TO_ONE = 1e-17


def attempt_success_probability(distance_m: ArrayLike, xi_per_m: float) -> FloatArray:
    """Success probability of one sensing attempt, ``p = exp(-xi d)`` (eq. (2)).

    Parameters
    ----------
    distance_m : array_like
        UAV-target 3-D distance [m].
    xi_per_m : float
        Sensing parameter ``xi`` [1/m] (Table I: 0.01).
    """
    return np.exp(-float(xi_per_m) * np.asarray(distance_m, dtype=float))


def update_success_probability(
    distance_m: ArrayLike, xi_per_m: float, attempts: ArrayLike
) -> FloatArray:
    """Success probability of an update after ``omega`` attempts (eq. (3)).

    ``P = 1 - (1 - p)**omega``, computed as ``-expm1(omega * log1p(-p))`` so
    that it stays accurate when ``P`` is close to 1 (p_th = 0.9999).

    Parameters
    ----------
    distance_m : array_like
        UAV-target distance at which the attempts are made [m].
    xi_per_m : float
        Sensing parameter [1/m].
    attempts : array_like of int
        Number of attempts ``omega`` (>= 0).
    """
    p = attempt_success_probability(distance_m, xi_per_m)
    w = np.asarray(attempts, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"):
        log_q = np.log1p(-np.minimum(p, 1.0))
        out = -np.expm1(w * log_q)
    return np.where(w > 0, np.where(p >= 1.0, 1.0, out), 0.0)


def attempts_needed(distance_m: ArrayLike, xi_per_m: float, p_th: float) -> NDArray[np.int64]:
    """Smallest number of attempts ``omega`` with ``P >= p_th`` (eqs. (3)-(4)).

    Parameters
    ----------
    distance_m : array_like
        UAV-target distance [m].
    xi_per_m : float
        Sensing parameter [1/m].
    p_th : float
        Threshold on the update's success probability, in (0, 1).

    Returns
    -------
    ndarray of int
        ``ceil(ln(1 - p_th) / ln(1 - p))``, corrected by one step where
        rounding would make :func:`update_success_probability` disagree, so
        that the result is exactly the smallest omega passing the same test
        the planner applies. Always >= 1.
    """
    d = np.asarray(distance_m, dtype=float)
    p = attempt_success_probability(d, xi_per_m)
    with np.errstate(divide="ignore", invalid="ignore"):
        w = np.ceil(np.log1p(-p_th) / np.log1p(-np.minimum(p, 1.0)))
    w = np.where(p >= 1.0, 1.0, w)
    # Counts beyond 2**53 (a far target with a tiny p) are capped there: they
    # are exact in double precision and no horizon can hold that many attempts.
    w = np.clip(np.nan_to_num(w, nan=1.0, posinf=MAX_ATTEMPTS), 1.0, MAX_ATTEMPTS).astype(np.int64)
    # Guard against floating-point rounding of the closed form.
    too_small = update_success_probability(d, xi_per_m, w) < p_th
    w = np.where(too_small, w + 1, w)
    lower_ok = (w > 1) & (update_success_probability(d, xi_per_m, w - 1) >= p_th)
    return np.where(lower_ok, w - 1, w)


def _flight_time_equation(x: FloatArray, Ts: FloatArray, d0: float, xi: float, v: float
                          ) -> FloatArray:
    # m ln m - (1-m) ln(1-m) - (1-m)(d xi - Ts xi v) with m = 1 - exp(-xi (d - v x));
    # x [slots], v [m/slot]. Its root is the stationary point of the update's
    # success probability in the flight time, for a fixed sensing time Ts.
    one_minus_m = np.exp(-xi * (d0 - v * x))
    m = -np.expm1(-xi * (d0 - v * x))
    with np.errstate(divide="ignore", invalid="ignore"):
        mlm = np.where(m > 0, m * np.log(m), 0.0)
    return mlm - one_minus_m * np.log(one_minus_m) - one_minus_m * (d0 * xi - Ts * xi * v)


def optimal_flight_time(sensing_slots: ArrayLike, distance_m: float, xi_per_m: float,
                        step_m: float) -> FloatArray:
    """Optimal sensing-flight time ``T_s^f`` [slots] for each sensing time ``T_s``.

    Solves the paper's transcendental equation (17) element-wise with
    :func:`scipy.optimize.elementwise.find_root`, under the paper's
    linear-distance model ``d(x) = d - v_max x`` (valid for ``x < d / v``).

    Parameters
    ----------
    sensing_slots : ndarray
        Sensing times ``T_s`` [slots].
    distance_m : float
        UAV-target distance ``d_n^i(t)`` at the start of the cycle [m].
    xi_per_m : float
        Sensing parameter ``xi`` [1/m].
    step_m : float
        Distance flown per slot, ``v_max slot_s`` [m/slot].

    Returns
    -------
    ndarray
        ``T_s^f`` [slots] (real-valued), shape of ``sensing_slots``. Where
        the equation has no root in ``(0, min(T_s, d / v))`` the optimum is
        at a bound: 0 when flying never helps, and ``min(T_s, d / v)``
        (arrive at the target) when it always does.

    Notes
    -----
    ``F > 0`` (the left minus the right side of eq. (17)) means a longer
    flight still raises ``P`` (``F = -q dphi/dx`` with
    ``phi = (T_s - x) ln q`` the log of the failure probability), so the
    local maxima of ``P`` are the + to - sign changes of ``F``, and the bound
    when ``F > 0`` there. ``F`` can change sign twice (a maximum, then a
    minimum before ``P`` rises again toward the target), so the sign changes
    are located on a grid of 65 points, the first + to - change refined by
    the root finder, and the better of it and the bound kept.

    References
    ----------
    Eq. (17) of [2], Section IV-A1.
    """
    Ts = np.asarray(sensing_slots, dtype=float)
    d0, xi, v = float(distance_m), float(xi_per_m), float(step_m)
    if xi == 0 or d0 == 0:
        return np.zeros_like(Ts)
    hi = np.minimum(Ts, d0 / v * (1 - 1e-12))
    G = 65
    grid = hi[:, None] * np.linspace(0.0, 1.0, G)[None, :]
    F = _flight_time_equation(grid, Ts[:, None], d0, xi, v)
    down = (F[:, :-1] > 0) & (F[:, 1:] <= 0)
    has = down.any(axis=1)
    out = np.where(F[:, 0] <= 0, 0.0, hi)
    if not has.any():
        return out
    i = np.argmax(down[has], axis=1)
    rows = np.flatnonzero(has)
    a_, b_ = grid[rows, i], grid[rows, i + 1]
    exact = F[rows, i + 1] == 0
    root = np.where(exact, b_, 0.0)
    need = ~exact
    if need.any():
        res = find_root(_flight_time_equation, (a_[need], b_[need]),
                        args=(Ts[rows][need], d0, xi, v))
        root[need] = res.x

    def log_fail(x: FloatArray, ts: FloatArray) -> FloatArray:
        with np.errstate(divide="ignore"):
            return (ts - x) * np.log(-np.expm1(-xi * (d0 - v * x)))

    ts = Ts[rows]
    use_root = ~(F[rows, -1] > 0) | (log_fail(root, ts) <= log_fail(hi[rows], ts))
    out[rows] = np.where(use_root, root, hi[rows])
    return out

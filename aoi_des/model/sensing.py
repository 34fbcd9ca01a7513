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

from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from aoi_des.model.arrays import FloatArray

#: Cap on the number of attempts computed by :func:`attempts_needed` (2**53).
MAX_ATTEMPTS = float(2**53)

#: Failure probability ``(1 - p)**omega`` below which ``P`` rounds to 1 in
#: double precision: more attempts cannot raise ``P`` [-].
P_ROUNDS_TO_ONE = 1e-17

_FINFO = np.finfo(float)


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
    # In place, operation for operation: -xi (d0 - v x), then
    # (mlm - (1-m) ln(1-m)) - (1-m) (d0 xi - Ts xi v), mlm = m ln m (0 unless m > 0).
    z = np.multiply(x, v)
    np.subtract(d0, z, out=z)
    np.multiply(z, -xi, out=z)
    one_minus_m = np.exp(z)
    m = np.negative(np.expm1(z, out=z), out=z)
    with np.errstate(divide="ignore", invalid="ignore"):
        mlm = np.log(m)
        np.multiply(mlm, m, out=mlm)
        np.copyto(mlm, 0.0, where=~(m > 0))
        term = np.log(one_minus_m)
    np.multiply(term, one_minus_m, out=term)
    np.subtract(mlm, term, out=mlm)
    np.multiply(one_minus_m, d0 * xi - Ts * xi * v, out=one_minus_m)
    return np.subtract(mlm, one_minus_m, out=mlm)


def _chandrupatla(func: Callable[..., FloatArray], a: FloatArray, b: FloatArray,
                  args: tuple[Any, ...]) -> FloatArray:
    """Roots of an elementwise function in the brackets ``[a, b]``, Chandrupatla's method.

    The algorithm and tolerances of :func:`scipy.optimize.elementwise.find_root`
    with its defaults (absolute tolerance 4 x the smallest normal, relative
    4 eps, function tolerance the smallest normal), operation for operation:
    the same iterates, hence the same roots, bit for bit (a test checks it).
    scipy's generic machinery costs about 1 ms per iteration whatever the
    number of elements; this loop costs a few tens of numpy calls.
    ``args`` are arrays of the shape of ``a`` or scalars. NaN where the
    bracket has no sign change.
    """
    x1 = np.array(a, dtype=float)
    x2 = np.array(b, dtype=float)
    args_ = [np.asarray(v) for v in args]
    f1 = np.asarray(func(x1, *args_), dtype=float)
    f2 = np.asarray(func(x2, *args_), dtype=float)
    xatol, xrtol, fatol = 4 * _FINFO.smallest_normal, 4 * _FINFO.eps, _FINFO.smallest_normal
    # scipy's f tolerance fatol + frtol, with frtol = 0 * min(|f1|, |f2|) of the
    # bracket's ends (NaN where one is infinite): fixed per element.
    ftol = fatol + 0 * np.minimum(np.abs(f1), np.abs(f2))
    maxiter = np.log2(_FINFO.max) - np.log2(_FINFO.smallest_normal)
    out = np.zeros(x1.shape)
    active = np.arange(x1.size)
    x3 = f3 = np.zeros(0)
    nit = 0
    while True:
        # Termination (scipy's check_termination): f tolerance, lost bracket,
        # non-finite values, then the bisect-style x tolerance.
        small = np.abs(f1) < np.abs(f2)
        xmin = np.where(small, x1, x2)
        fmin = np.where(small, f1, f2)
        stop = np.abs(fmin) <= ftol
        bad = ((np.sign(f1) == np.sign(f2))
               | ~(np.isfinite(x1) & np.isfinite(x2)) | (np.isnan(f1) & np.isnan(f2))) & ~stop
        xmin[bad] = np.nan
        dx = np.abs(x2 - x1)
        tol = np.abs(xmin) * xrtol + xatol
        stop |= bad | (dx < tol)
        if stop.any():
            out[active[stop]] = xmin[stop]
            keep = ~stop
            active = active[keep]
            x1, f1, x2, f2, ftol, dx, tol = (v[keep] for v in (x1, f1, x2, f2, ftol, dx, tol))
            if nit:
                x3, f3 = x3[keep], f3[keep]
            args_ = [v[keep] if v.ndim else v for v in args_]
        if not active.size or nit >= maxiter:
            break
        if nit:
            # Inverse quadratic interpolation where it is safe, else bisection
            # (Chandrupatla 1997, eq. 1), kept away from the ends of the bracket.
            # Computed on every element and selected (elementwise: the same
            # numbers as on the safe ones alone); clip as min(max(.)).
            with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
                xi1 = (x1 - x2) / (x3 - x2)
                phi1 = (f1 - f2) / (f3 - f2)
                alpha = (x3 - x1) / (x2 - x1)
                j = ((1 - np.sqrt(1 - xi1)) < phi1) & (phi1 < np.sqrt(xi1))
                t = np.where(j, f1 / (f1 - f2) * f3 / (f3 - f2)
                             - alpha * f1 / (f3 - f1) * f2 / (f2 - f3), 0.5)
            tl = 0.5 * tol / dx
            x = x1 + np.minimum(np.maximum(t, tl), 1 - tl) * (x2 - x1)
        else:
            x = x1 + 0.5 * (x2 - x1)
        f = np.asarray(func(x, *args_), dtype=float)
        same = np.sign(f) == np.sign(f1)
        x3, f3 = np.where(same, x1, x2), np.where(same, f1, f2)
        x2, f2 = np.where(same, x2, x1), np.where(same, f2, f1)
        x1, f1 = x, f
        nit += 1
    if active.size:
        out[active] = xmin
    return out


def optimal_flight_time(sensing_slots: ArrayLike, distance_m: float, xi_per_m: float,
                        step_m: float) -> FloatArray:
    """Optimal sensing-flight time ``T_s^f`` [slots] for each sensing time ``T_s``.

    Solves the paper's transcendental equation (17) element-wise with
    Chandrupatla's bracketed method (the iterates of
    :func:`scipy.optimize.elementwise.find_root`, in a plain numpy loop:
    :func:`_chandrupatla`), under the paper's linear-distance model
    ``d(x) = d - v_max x`` (valid for ``x < d / v``). Each element's result
    depends on its own ``T_s`` only, so a subset of sensing times gives the
    same numbers as the whole.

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
        with np.errstate(divide="ignore", invalid="ignore"):
            root[need] = _chandrupatla(_flight_time_equation, a_[need], b_[need],
                                       (Ts[rows][need], d0, xi, v))

    def log_fail(x: FloatArray, ts: FloatArray) -> FloatArray:
        with np.errstate(divide="ignore"):
            return (ts - x) * np.log(-np.expm1(-xi * (d0 - v * x)))

    ts = Ts[rows]
    use_root = ~(F[rows, -1] > 0) | (log_fail(root, ts) <= log_fail(hi[rows], ts))
    out[rows] = np.where(use_root, root, hi[rows])
    return out

"""Probabilistic sensing model (Section II-B of the paper, eqs. (2)-(4)).

Each sensing attempt lasts ``t0`` slots and succeeds with probability
``p = exp(-xi * d)`` (eq. (2)), ``d`` the UAV-target distance; after ``omega``
independent attempts the update's sensing succeeds with probability
``P = 1 - (1 - p)**omega`` (eq. (3)), which must reach ``p_th`` (eq. (4)).

References
----------
.. [1] V. V. Shakhov and I. Koo, "Experiment design for parameter estimation
   in probabilistic sensing models," IEEE Sensors J., 17(24), 2017.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

#: Cap on the number of attempts computed by :func:`attempts_needed` (2**53).
MAX_ATTEMPTS = float(2**53)


def attempt_success_probability(distance_m: ArrayLike, xi_per_m: float) -> NDArray[np.float64]:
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
) -> NDArray[np.float64]:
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

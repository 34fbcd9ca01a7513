"""Age of Information of periodic updates, in closed form (theory for the tests).

Updates generated every ``D`` slots, delivered ``d`` slots after their
generation, each successful with probability ``P``: the expected total AoI
over a finite horizon (:func:`periodic_expected_total_aoi`) and the long-run
average age (:func:`periodic_long_run_average_aoi`). They are the
closed-form references against which the recursions of
:mod:`aoi_des.model.aoi` (and the simulators) are checked; conventions
(slots, ``A(0) = a0``, a delivery at ``t`` counting in ``A(t)``) are those of
that module.

References
----------
.. [1] S. Zhang, H. Zhang, L. Song, Z. Han and H. V. Poor, "Sensing and
   Communication Tradeoff Design for AoI Minimization in a Cellular Internet of
   UAVs", Section II-D (eq. (10)).
"""

from __future__ import annotations

import math

import numpy as np

from aoi_des.model.aoi import baseline_total, int_scalar, real_scalar

__all__ = ["periodic_expected_total_aoi", "periodic_long_run_average_aoi"]

#: Below this success probability the periodic closed form is evaluated term by
#: term (see :func:`periodic_expected_total_aoi`). The series' closed sums lose about
#: ``eps / P^2`` to cancellation: at 1e-4 (the bound before) 2e-9 relative on one
#: update (``P = 1.07e-4``, found by the property test), at 1e-2 below 1e-11.
_SMALL_PROBABILITY = 1e-2


def _periodic_args(period: int, delay: int, probability: float) -> tuple[int, int, float]:
    return (int_scalar("period", period, minimum=1), int_scalar("delay", delay, minimum=0),
            real_scalar("probability", probability, minimum=0.0, maximum=1.0))


def periodic_expected_total_aoi(
    period: int,
    delay: int,
    probability: float,
    n_updates: int,
    horizon: int | None = None,
    initial_age: float = 0,
) -> float:
    """Expected total AoI of periodic updates, in closed form.

    Update ``k = 1, ..., K`` is generated at ``g_k = k D`` and delivered at
    ``k D + d``; each succeeds independently with probability ``P``;
    ``A(0) = a0``. The horizon defaults to ``T = K D + d`` (the last delivery).

    Derivation. Let ``q = 1 - P`` and ``e_k = k D - E[G_k]`` the expected lag of
    the BS's generation slot behind the newest one, ``e_0 = a0``. From
    ``E[G_k] = P k D + q E[G_{k-1}]``: ``e_k = q (D + e_{k-1})``, whose fixed
    point is ``e* = q D / P``, so ``e_k = e* + q^k (a0 - e*)``. The expected drop
    of delivery ``k`` is ``P (g_k - E[G_{k-1}]) = P (D + e_{k-1})
    = D + q^{k-1} (P a0 - q D)`` (using ``P (D + e*) = D``), in force during the
    ``w_k = c - k D`` slots ``k D + d, ..., T`` with ``c = T - d + 1``. Only the
    ``K' = min(K, floor((T - d) / D))`` deliveries with ``k D + d <= T`` count.
    Summing the arithmetic and arithmetico-geometric series::

        E[total] = T (T + 1) / 2 + a0 T - D W - (P a0 - q D) V
        W  = sum_k w_k         = K' c - D K' (K' + 1) / 2
        V  = sum_k q^{k-1} w_k = c S0 - D S1
        S0 = sum_k q^{k-1}     = (1 - q^{K'}) / P
        S1 = sum_k k q^{k-1}   = (S0 - K' q^{K'}) / P
                               = (1 - (K'+1) q^{K'} + K' q^{K'+1}) / P^2

    (all sums over ``k = 1..K'``). ``P = 0`` gives the baseline
    ``T (T + 1) / 2 + a0 T`` (no drop). For ``0 < P < 1e-2`` the last two lines
    lose precision to cancellation, so the same sum ``sum_k drop_k w_k`` is
    evaluated term by term with ``drop_k = D (1 - q^k) + P a0 q^{k-1}`` and
    ``1 - q^k = -expm1(k log1p(-P))``.

    Parameters
    ----------
    period : int
        ``D`` [slots], ``>= 1``.
    delay : int
        ``d`` [slots] between generation and delivery, ``>= 0``.
    probability : float
        ``P`` in [0, 1].
    n_updates : int
        ``K``, ``>= 0``.
    horizon : int, optional
        ``T`` [slots], ``>= 0``; default ``K D + d``.
    initial_age : float, optional
        ``a0`` [slots], ``>= 0``.

    Returns
    -------
    float
        Expected total AoI [slots]; equal to
        :func:`aoi_des.model.aoi.expected_total_aoi_exact` of the same plan.

    References
    ----------
    .. [1] Zhang et al., eq. (10).
    """
    D, dl, P = _periodic_args(period, delay, probability)
    K = int_scalar("n_updates", n_updates, minimum=0)
    T = K * D + dl if horizon is None else int_scalar("horizon", horizon, minimum=0)
    a0 = real_scalar("initial_age", initial_age, minimum=0.0)
    base = baseline_total(T, a0)
    Kp = min(K, max(0, (T - dl) // D))
    if Kp == 0 or P == 0.0:
        return float(base)
    q = 1.0 - P
    c = T - dl + 1
    if P < _SMALL_PROBABILITY:
        k = np.arange(1, Kp + 1, dtype=np.float64)
        log_q = math.log1p(-P)
        drop = D * -np.expm1(k * log_q) + P * a0 * np.exp((k - 1) * log_q)
        return float(base - math.fsum(drop * (c - k * D)))
    qK = q**Kp
    S0 = (1.0 - qK) / P
    S1 = (S0 - Kp * qK) / P
    W = Kp * c - D * Kp * (Kp + 1) / 2
    V = c * S0 - D * S1
    return float(base - D * W - (P * a0 - q * D) * V)


def periodic_long_run_average_aoi(period: int, delay: int, probability: float) -> float:
    """Long-run average AoI of periodic updates, ``d + D / P - (D + 1) / 2`` [slots].

    Justification (renewal argument). In steady state, take the slots
    ``t = k D + d + s``, ``s = 0, ..., D - 1``, between delivery ``k`` and
    delivery ``k + 1``. The BS holds update ``k - J`` where ``J`` is the number of
    consecutive failures ending at ``k``, geometric with
    ``Pr[J = j] = P q^j`` and ``E[J] = q / P``. So ``A(t) = d + s + J D`` and the
    average over one period is ``d + (D - 1) / 2 + D q / P
    = d + D / P - (D + 1) / 2``. The same limit follows from
    :func:`periodic_expected_total_aoi` divided by ``T = K D + d`` as
    ``K -> inf`` (the ``q^{K'}`` terms vanish and ``a0`` only adds O(1) to the
    total). It differs from the continuous-time ``d + D / P - D / 2`` by the
    half slot of the discrete sum. Infinite when ``P = 0``.

    Parameters
    ----------
    period, delay, probability
        As in :func:`periodic_expected_total_aoi`.

    Returns
    -------
    float
        Long-run average age [slots].

    References
    ----------
    .. [1] Zhang et al., eq. (10).
    """
    D, dl, P = _periodic_args(period, delay, probability)
    if P == 0.0:
        return math.inf
    return dl + D / P - (D + 1) / 2

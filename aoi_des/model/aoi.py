"""Age of Information of the sensing tasks (Section II-D and Section III of [1]).

Conventions
-----------
Time is slotted. Instants are ``t = 0, 1, ..., T`` with ``T`` the horizon
[slots]. The age ``A_n(t)`` of task ``n`` is evaluated at ``t = 1, ..., T`` and
the total AoI of the task is ``A_n^T = sum_{t=1}^{T} A_n(t)`` (text below
eq. (10) of [1]). ``A_n(0) = a0`` (argument ``initial_age``, default 0 as in
[1]); equivalently there is a virtual update generated at slot ``G0 = -a0``
that the BS already holds at ``t = 0``.

An update ``i`` of a task has

* a generation slot ``g_i`` [slot]: the end of its sensing, ``S_n^i + omega_n^i t0``
  in [1];
* a delivery slot ``d_i`` [slot]: the end of its transmission,
  ``T_n^i + lambda_n^i`` in [1], with ``1 <= d_i`` and ``g_i <= d_i``;
* a success probability ``P_i`` (``P_n^i`` of eq. (3) of [1]); successes of
  different updates are independent and independent of the past.

The updates of one task are given in delivery order (non-decreasing ``d_i``)
with non-decreasing ``g_i``: one UAV performs its update cycles one after the
other, so a later delivery never carries older data. Both orders are checked.

A delivery at slot ``t`` counts in ``A(t)`` (eq. (10) of [1]): on success
``A(t) = t - g_i``, otherwise ``A(t) = A(t-1) + 1``; a slot without delivery has
``A(t) = A(t-1) + 1``. Equivalently ``A(t) = t - G(t)`` with ``G(t)`` the
generation slot of the freshest successful update delivered at or before ``t``
(``G0`` if none). Several deliveries in one slot are applied in the given
order, which, generation slots being non-decreasing, is the same as keeping the
freshest successful one. Deliveries with ``d_i > T`` are ignored (the data
arrive after the horizon).

Everything is computed event by event: ``G(t)`` is piecewise constant between
deliveries, so ``sum_t A(t) = sum_t t - sum_t G(t)`` is a sum of arithmetic
series and costs O(number of updates), never O(T). Only the functions returning
a per-slot path (:func:`aoi_path_sample`, :func:`aoi_path_expected`, for plots)
touch every slot.

Writing ``w_i = T - d_i + 1`` for the number of slots ``d_i, ..., T`` at which
update ``i`` is in force, every total below has the form::

    sum_{t=1}^{T} (t + a0)  -  sum_i  drop_i * w_i,

where ``drop_i`` is the (realised or expected) increase of ``G`` (hence
decrease of the age) caused by delivery ``i``; this is the paper's "AoI gain"
view of Section III.

Ages are in slots; a total AoI (a sum of ages over slots) is also quoted in
slots, as in [1]. Slots (generation, delivery, horizon, period, delay) must be
integer-valued; integer-valued floats are accepted. Every function raises
``ValueError`` with a message naming the offending argument on bad input.

References
----------
.. [1] S. Zhang, H. Zhang, L. Song, Z. Han and H. V. Poor, "Sensing and
   Communication Tradeoff Design for AoI Minimization in a Cellular Internet of
   UAVs", Section II-D (eq. (10)) and Section III (eq. (12), AoI gain).
"""

from __future__ import annotations

import math
import numbers
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "aoi_gain",
    "aoi_path_expected",
    "aoi_path_sample",
    "average_aoi",
    "expected_aoi_reduction",
    "expected_total_aoi_approx",
    "expected_total_aoi_exact",
    "peak_aoi_sample_path",
    "per_task_expected_total_aoi",
    "periodic_expected_total_aoi",
    "periodic_long_run_average_aoi",
    "total_aoi_sample_path",
    "total_aoi_sample_paths",
]

IntArray = NDArray[np.int64]
FloatArray = NDArray[np.float64]

#: Below this success probability the periodic closed form is evaluated term by
#: term (see :func:`periodic_expected_total_aoi`).
_SMALL_PROBABILITY = 1e-4


# --------------------------------------------------------------------------- #
# Validation helpers
# --------------------------------------------------------------------------- #
def _int_array(name: str, values: ArrayLike, ndim: int | None = 1) -> IntArray:
    """Integer-valued array of slots as int64; ``ndim=None`` keeps any shape."""
    arr = np.asarray(values)
    if ndim is not None and arr.ndim != ndim:
        raise ValueError(f"{name} must be a {ndim}-D array, got shape {arr.shape}")
    if arr.size == 0:
        return arr.astype(np.int64)
    if arr.dtype == bool or arr.dtype.kind not in "iuf":
        raise ValueError(f"{name} must hold integer slot numbers, got dtype {arr.dtype}")
    if arr.dtype.kind == "f":
        if not np.all(np.isfinite(arr)):
            raise ValueError(f"{name} must be finite, got {arr!r}")
        if not np.all(arr == np.round(arr)):
            raise ValueError(f"{name} must be integer-valued slot numbers, got {arr!r}")
    return arr.astype(np.int64)


def _int_scalar(name: str, value: object, minimum: int | None = None) -> int:
    """Integer-valued scalar as a Python int, optionally bounded below."""
    if isinstance(value, bool | np.bool_):
        raise ValueError(f"{name} must be an integer, got {value!r}")
    if isinstance(value, numbers.Integral):
        out = int(value)
    elif isinstance(value, numbers.Real) and math.isfinite(value) and float(value).is_integer():
        out = int(float(value))
    else:
        raise ValueError(f"{name} must be an integer, got {value!r}")
    if minimum is not None and out < minimum:
        raise ValueError(f"{name} must be >= {minimum}, got {out}")
    return out


def _real_scalar(name: str, value: object, minimum: float | None = None) -> float:
    """Finite real scalar as a Python float, optionally bounded below."""
    if isinstance(value, bool | np.bool_) or not isinstance(value, numbers.Real):
        raise ValueError(f"{name} must be a real number, got {value!r}")
    out = float(value)
    if not math.isfinite(out):
        raise ValueError(f"{name} must be finite, got {value!r}")
    if minimum is not None and out < minimum:
        raise ValueError(f"{name} must be >= {minimum}, got {value!r}")
    return out


def _probability_array(name: str, values: ArrayLike, ndim: int | None = 1) -> FloatArray:
    arr = np.asarray(values)
    if ndim is not None and arr.ndim != ndim:
        raise ValueError(f"{name} must be a {ndim}-D array, got shape {arr.shape}")
    if arr.size and arr.dtype.kind not in "biuf":
        raise ValueError(f"{name} must hold probabilities, got dtype {arr.dtype}")
    arr = arr.astype(np.float64)
    if not np.all(np.isfinite(arr)) or np.any(arr < 0.0) or np.any(arr > 1.0):
        raise ValueError(f"{name} must lie in [0, 1], got {arr!r}")
    return arr


def _success_array(name: str, values: ArrayLike, ndim: int) -> NDArray[np.bool_]:
    arr = np.asarray(values)
    if arr.ndim != ndim:
        raise ValueError(f"{name} must be a {ndim}-D array, got shape {arr.shape}")
    if arr.size == 0 or arr.dtype == bool:
        return arr.astype(bool)
    if arr.dtype.kind not in "iuf" or not np.all((arr == 0) | (arr == 1)):
        raise ValueError(f"{name} must be boolean (or 0/1), got {arr!r}")
    return arr.astype(bool)


def _check_plan(generation: ArrayLike, delivery: ArrayLike) -> tuple[IntArray, IntArray]:
    """Validate one task's updates; return (generation, delivery) as int64 arrays."""
    g = _int_array("generation", generation)
    d = _int_array("delivery", delivery)
    if g.shape != d.shape:
        raise ValueError(
            f"generation and delivery must have the same length, got {g.size} and {d.size}"
        )
    if g.size == 0:
        return g, d
    # Slot 0 is the initial state A(0) = a0; a delivery there would contradict it.
    if np.any(d < 1):
        raise ValueError(f"delivery slots must be >= 1, got {d!r}")
    if np.any(g > d):
        i = int(np.argmax(g > d))
        raise ValueError(
            f"generation must be <= delivery; update {i} has generation {g[i]} > delivery {d[i]}"
        )
    if np.any(np.diff(d) < 0):
        raise ValueError(f"updates must be given in delivery order (non-decreasing), got {d!r}")
    # The paper's recursion replaces the age by t - g_i on success; this equals
    # "age of the freshest update" only if later deliveries never carry older data.
    if np.any(np.diff(g) < 0):
        raise ValueError(f"generation slots must be non-decreasing in delivery order, got {g!r}")
    return g, d


def _check_lengths(name: str, values: np.ndarray, n: int) -> None:
    if values.shape[-1] != n:
        raise ValueError(f"{name} must have one entry per update ({n}), got {values.shape[-1]}")


def _n_delivered(delivery: IntArray, horizon: int) -> int:
    """Number of leading updates delivered within the horizon (delivery sorted)."""
    return int(np.searchsorted(delivery, horizon, side="right"))


def _baseline_total(horizon: int, initial_age: float) -> float:
    """``sum_{t=1}^{T} (t + a0)``: the total AoI with no successful update [slots]."""
    return horizon * (horizon + 1) / 2 + initial_age * horizon


# --------------------------------------------------------------------------- #
# Sample paths
# --------------------------------------------------------------------------- #
def total_aoi_sample_path(
    generation: ArrayLike,
    delivery: ArrayLike,
    success: ArrayLike,
    horizon: int,
    initial_age: int = 0,
) -> int:
    """Total AoI ``sum_{t=1}^{T} A(t)`` of one task for one realisation (eq. (10)).

    Parameters
    ----------
    generation : array_like of int, shape (n,)
        Generation slot ``g_i`` of each update [slot], non-decreasing.
    delivery : array_like of int, shape (n,)
        Delivery slot ``d_i`` of each update [slot], non-decreasing, ``>= g_i``.
    success : array_like of bool, shape (n,)
        Whether each update succeeded.
    horizon : int
        ``T`` [slots], ``>= 0``.
    initial_age : int, optional
        ``A(0) = a0`` [slots], ``>= 0``.

    Returns
    -------
    int
        Total AoI [slots], exact (Python integer arithmetic).

    Notes
    -----
    ``sum_t (t + a0) - sum_{i successful, d_i <= T} (g_i - G_prev)(T - d_i + 1)``
    with ``G_prev`` the generation slot in force just before delivery ``i``.

    References
    ----------
    .. [1] Zhang et al., eq. (10) and the definition of ``A_n^T`` below it.
    """
    g, d = _check_plan(generation, delivery)
    s = _success_array("success", success, 1)
    _check_lengths("success", s, g.size)
    T = _int_scalar("horizon", horizon, minimum=0)
    a0 = _int_scalar("initial_age", initial_age, minimum=0)
    G = -a0
    total = T * (T + 1) // 2 + a0 * T
    k = _n_delivered(d, T)
    for gi, di, si in zip(g[:k].tolist(), d[:k].tolist(), s[:k].tolist(), strict=True):
        if si:
            total -= (gi - G) * (T - di + 1)
            G = gi
    return int(total)


def total_aoi_sample_paths(
    generation: ArrayLike,
    delivery: ArrayLike,
    success_matrix: ArrayLike,
    horizon: int,
    initial_age: int = 0,
) -> IntArray:
    """Total AoI of one task for many realisations at once (eq. (10)).

    Parameters
    ----------
    generation, delivery : array_like of int, shape (n,)
        As in :func:`total_aoi_sample_path` [slot].
    success_matrix : array_like of bool, shape (R, n)
        ``success_matrix[r, i]``: whether update ``i`` succeeded in replication ``r``.
    horizon : int
        ``T`` [slots], ``>= 0``.
    initial_age : int, optional
        ``A(0) = a0`` [slots], ``>= 0``.

    Returns
    -------
    ndarray of int64, shape (R,)
        Total AoI of each replication [slots]; row by row identical to
        :func:`total_aoi_sample_path`.

    References
    ----------
    .. [1] Zhang et al., eq. (10).
    """
    g, d = _check_plan(generation, delivery)
    s = _success_array("success_matrix", success_matrix, 2)
    _check_lengths("success_matrix", s, g.size)
    T = _int_scalar("horizon", horizon, minimum=0)
    a0 = _int_scalar("initial_age", initial_age, minimum=0)
    n_rep = s.shape[0]
    G = np.full(n_rep, -a0, dtype=np.int64)
    total = np.full(n_rep, T * (T + 1) // 2 + a0 * T, dtype=np.int64)
    # Loop over updates (few), vectorised over replications (many).
    for i in range(_n_delivered(d, T)):
        si = s[:, i]
        gi = np.int64(g[i])
        total -= np.where(si, (gi - G) * np.int64(T - d[i] + 1), 0)
        G = np.where(si, gi, G)
    return total


def peak_aoi_sample_path(
    generation: ArrayLike,
    delivery: ArrayLike,
    success: ArrayLike,
    horizon: int,
    initial_age: int = 0,
) -> int:
    """Peak AoI ``max_{1<=t<=T} A(t)`` of one task for one realisation.

    Between two successful deliveries the age grows by one per slot, so the
    maximum is reached just before a successful delivery (slot ``d_i - 1``,
    when ``>= 1``) or at ``T``; only these candidates are examined.

    Parameters
    ----------
    generation, delivery, success : array_like, shape (n,)
        As in :func:`total_aoi_sample_path`.
    horizon : int
        ``T`` [slots], ``>= 1`` (the maximum over no slot is undefined).
    initial_age : int, optional
        ``A(0) = a0`` [slots], ``>= 0``.

    Returns
    -------
    int
        Peak age [slots].

    References
    ----------
    .. [1] Zhang et al., eq. (10).
    """
    g, d = _check_plan(generation, delivery)
    s = _success_array("success", success, 1)
    _check_lengths("success", s, g.size)
    T = _int_scalar("horizon", horizon, minimum=1)
    a0 = _int_scalar("initial_age", initial_age, minimum=0)
    G = -a0
    peak: int | None = None
    k = _n_delivered(d, T)
    for gi, di, si in zip(g[:k].tolist(), d[:k].tolist(), s[:k].tolist(), strict=True):
        if si:
            # A(d_i - 1) = d_i - 1 - G; with two deliveries in one slot the second
            # candidate uses a fresher G and is therefore never the larger one.
            if di - 1 >= 1:
                cand = di - 1 - G
                peak = cand if peak is None else max(peak, cand)
            G = gi
    cand = T - G
    return int(cand if peak is None else max(peak, cand))


def average_aoi(total: ArrayLike, horizon: int) -> float | FloatArray:
    """Time-average AoI ``total / T`` [slots].

    Parameters
    ----------
    total : float or array_like
        Total AoI ``sum_{t=1}^{T} A(t)`` [slots].
    horizon : int
        ``T`` [slots], ``>= 1``.

    Returns
    -------
    float or ndarray
        Average age per slot [slots], same shape as ``total``.
    """
    T = _int_scalar("horizon", horizon, minimum=1)
    out = np.asarray(total, dtype=np.float64) / T
    return float(out) if out.ndim == 0 else out


def aoi_path_sample(
    generation: ArrayLike,
    delivery: ArrayLike,
    success: ArrayLike,
    horizon: int,
    initial_age: int = 0,
) -> IntArray:
    """Age ``A(t)`` of one realisation for ``t = 1, ..., T`` (for plots).

    Parameters
    ----------
    generation, delivery, success : array_like, shape (n,)
        As in :func:`total_aoi_sample_path`.
    horizon : int
        ``T`` [slots], ``>= 0``.
    initial_age : int, optional
        ``A(0) = a0`` [slots], ``>= 0``.

    Returns
    -------
    ndarray of int64, shape (T,)
        ``A(1), ..., A(T)`` [slots] (element ``t - 1`` is ``A(t)``).

    References
    ----------
    .. [1] Zhang et al., eq. (10).
    """
    g, d = _check_plan(generation, delivery)
    s = _success_array("success", success, 1)
    _check_lengths("success", s, g.size)
    T = _int_scalar("horizon", horizon, minimum=0)
    a0 = _int_scalar("initial_age", initial_age, minimum=0)
    g_after = np.empty(g.size + 1, dtype=np.int64)
    g_after[0] = -a0
    for i in range(g.size):
        g_after[i + 1] = g[i] if s[i] else g_after[i]
    t = np.arange(1, T + 1, dtype=np.int64)
    # Element j of g_after is G after the first j deliveries; searchsorted counts
    # the deliveries at or before t (a delivery at t counts in A(t)).
    return t - g_after[np.searchsorted(d, t, side="right")]


def aoi_path_expected(
    generation: ArrayLike,
    delivery: ArrayLike,
    probability: ArrayLike,
    horizon: int,
    initial_age: float = 0,
) -> FloatArray:
    """Expected age ``E[A(t)]`` for ``t = 1, ..., T`` (eq. (10), for plots).

    Parameters
    ----------
    generation, delivery : array_like of int, shape (n,)
        As in :func:`total_aoi_sample_path` [slot].
    probability : array_like of float, shape (n,)
        Success probability ``P_i`` of each update, in [0, 1].
    horizon : int
        ``T`` [slots], ``>= 0``.
    initial_age : float, optional
        ``A(0) = a0`` [slots], ``>= 0``.

    Returns
    -------
    ndarray of float, shape (T,)
        ``E[A(1)], ..., E[A(T)]`` [slots].

    References
    ----------
    .. [1] Zhang et al., eq. (10).
    """
    g, d = _check_plan(generation, delivery)
    p = _probability_array("probability", probability)
    _check_lengths("probability", p, g.size)
    T = _int_scalar("horizon", horizon, minimum=0)
    a0 = _real_scalar("initial_age", initial_age, minimum=0.0)
    eg = np.empty(g.size + 1)
    eg[0] = -a0
    for i in range(g.size):
        eg[i + 1] = p[i] * g[i] + (1.0 - p[i]) * eg[i]
    t = np.arange(1, T + 1, dtype=np.float64)
    return t - eg[np.searchsorted(d, t, side="right")]


# --------------------------------------------------------------------------- #
# Expected total AoI
# --------------------------------------------------------------------------- #
def expected_total_aoi_exact(
    generation: ArrayLike,
    delivery: ArrayLike,
    probability: ArrayLike,
    horizon: int,
    initial_age: float = 0,
) -> float:
    """Exact expected total AoI ``E[sum_{t=1}^{T} A(t)]`` of one task (eq. (10)).

    The paper's recursion ``E[A(t)] = P (t - g) + (1 - P)(E[A(t-1)] + 1)`` at a
    delivery slot (``E[A(t-1)] + 1`` otherwise) is exact for the expectation
    because the success of an update is independent of the past. Writing
    ``E[A(t)] = t - E[G(t)]`` it becomes ``E[G] <- P_i g_i + (1 - P_i) E[G]`` at
    each delivery, ``E[G]`` constant in between, hence

        ``E[total] = sum_t (t + a0) - sum_{d_i <= T} P_i (g_i - E[G_{i-1}]) (T - d_i + 1)``

    with ``E[G_0] = -a0``. Expanding ``g_i - E[G_{i-1}]`` gives the series of
    eq. (12) of [1] (with ``(1 - P^{i-1})^k`` replaced by the product of the
    individual failure probabilities).

    Parameters
    ----------
    generation, delivery : array_like of int, shape (n,)
        As in :func:`total_aoi_sample_path` [slot].
    probability : array_like of float, shape (n,)
        Success probability ``P_i`` of each update, in [0, 1].
    horizon : int
        ``T`` [slots], ``>= 0``.
    initial_age : float, optional
        ``A(0) = a0`` [slots], ``>= 0``.

    Returns
    -------
    float
        Expected total AoI [slots].

    References
    ----------
    .. [1] Zhang et al., eqs. (10) and (12).
    """
    g, d = _check_plan(generation, delivery)
    p = _probability_array("probability", probability)
    _check_lengths("probability", p, g.size)
    T = _int_scalar("horizon", horizon, minimum=0)
    a0 = _real_scalar("initial_age", initial_age, minimum=0.0)
    eg = -a0
    total = _baseline_total(T, a0)
    for i in range(_n_delivered(d, T)):
        total -= p[i] * (g[i] - eg) * (T - d[i] + 1)
        eg = p[i] * g[i] + (1.0 - p[i]) * eg
    return float(total)


def expected_total_aoi_approx(
    generation: ArrayLike,
    delivery: ArrayLike,
    probability: ArrayLike,
    horizon: int,
    initial_age: float = 0,
) -> float:
    """Expected total AoI under the paper's ``P ~ 1`` approximation (Subproblem 1).

    [1] approximates the age just before update ``i`` by ``g_i - g_{i-1}``
    ("given that ``P_n^{i-1}`` is close to 1", below eq. (12)): the previous
    update is assumed to have succeeded. The expected drop at delivery ``i`` is
    then ``P_i (g_i - g_{i-1})``, applied from slot ``d_i`` to ``T``:

        ``approx = sum_{t=1}^{T} (t + a0) - sum_{d_i <= T} P_i (g_i - g_{i-1}) (T - d_i + 1)``

    with ``g_0 = -a0``; each term is an :func:`aoi_gain`.

    Sign of the error. The exact drop is ``P_i (g_i - E[G_{i-1}])`` and
    ``E[G_{i-1}]`` is a convex combination of ``g_{i-1}, ..., g_1, -a0``, all
    ``<= g_{i-1}``; so the approximation *under*-credits every update after the
    first (it forgets that after a failure the previous data were older and the
    update brings a larger drop). Hence ``approx >= exact``: the approximation
    is an upper bound on the expected total AoI (pessimistic), with equality
    when every ``P = 1`` (and, for one update, always).

    Parameters
    ----------
    generation, delivery : array_like of int, shape (n,)
        As in :func:`total_aoi_sample_path` [slot].
    probability : array_like of float, shape (n,)
        Success probability ``P_i`` of each update, in [0, 1].
    horizon : int
        ``T`` [slots], ``>= 0``.
    initial_age : float, optional
        ``A(0) = a0`` [slots], ``>= 0``.

    Returns
    -------
    float
        Approximate expected total AoI [slots].

    References
    ----------
    .. [1] Zhang et al., eq. (12), the AoI gain ``G_n^i(t)`` and eq. (13).
    """
    g, d = _check_plan(generation, delivery)
    p = _probability_array("probability", probability)
    _check_lengths("probability", p, g.size)
    T = _int_scalar("horizon", horizon, minimum=0)
    a0 = _real_scalar("initial_age", initial_age, minimum=0.0)
    k = _n_delivered(d, T)
    g_prev = np.concatenate(([-a0], g[: max(k - 1, 0)].astype(np.float64)))[:k]
    gains = p[:k] * (g[:k] - g_prev) * (T - d[:k] + 1)
    return float(_baseline_total(T, a0) - np.sum(gains))


def aoi_gain(
    generation: ArrayLike,
    previous_generation: ArrayLike,
    probability: ArrayLike,
    delivery: ArrayLike,
    horizon: int,
) -> float | FloatArray:
    """AoI gain of an update, ``P (g_i - g_{i-1}) (T - d_i + 1)`` (Section III of [1]).

    This is the reduction of the (approximate, ``P ~ 1``) expected total AoI
    brought by the update: the age is lowered by ``P (g_i - g_{i-1})`` in
    expectation at each of the slots ``d_i, ..., T``. [1] writes
    ``G_n^i(t) = P (S + omega t0 - S' - omega' t0)(T - t)`` with ``t = d_i``;
    we count the delivery slot itself (factor ``T - d_i + 1``) because a delivery
    at ``t`` already counts in ``A(t)`` (eq. (10)). A delivery after ``T`` gains 0.

    Parameters
    ----------
    generation : array_like of int
        ``g_i`` [slot].
    previous_generation : array_like of int
        ``g_{i-1}`` [slot] (``-a0`` for the first update), ``<= g_i``.
    probability : array_like of float
        ``P_i`` in [0, 1].
    delivery : array_like of int
        ``d_i`` [slot], ``>= g_i``.
    horizon : int
        ``T`` [slots], ``>= 0``.

    Returns
    -------
    float or ndarray
        Gain [slots]; an array when the inputs broadcast to one.

    References
    ----------
    .. [1] Zhang et al., AoI gain ``G_n^i(t)`` (Section III) and eq. (13).
    """
    g = _int_array("generation", generation, ndim=None)
    g_prev = _int_array("previous_generation", previous_generation, ndim=None)
    if np.any(g_prev > g):
        raise ValueError(f"previous_generation must be <= generation, got {g_prev!r} > {g!r}")
    return _reduction(g, g_prev.astype(np.float64), probability, delivery, horizon)


def expected_aoi_reduction(
    generation: ArrayLike,
    expected_previous_generation: ArrayLike,
    probability: ArrayLike,
    delivery: ArrayLike,
    horizon: int,
) -> float | FloatArray:
    """Exact reduction of the expected total AoI by one update.

    ``P (g_i - E[G_{i-1}]) (T - d_i + 1)``, where ``E[G_{i-1}]`` is the expected
    generation slot held by the BS just before delivery ``i`` (the ``E[G]`` of
    :func:`expected_total_aoi_exact`). With ``E[G_{i-1}] = g_{i-1}`` it is the
    :func:`aoi_gain`; in general it is larger (see
    :func:`expected_total_aoi_approx`).

    Parameters
    ----------
    generation : array_like of int
        ``g_i`` [slot].
    expected_previous_generation : array_like of float
        ``E[G_{i-1}]`` [slot], ``<= g_i``.
    probability : array_like of float
        ``P_i`` in [0, 1].
    delivery : array_like of int
        ``d_i`` [slot], ``>= g_i``.
    horizon : int
        ``T`` [slots], ``>= 0``.

    Returns
    -------
    float or ndarray
        Reduction [slots]; an array when the inputs broadcast to one.

    References
    ----------
    .. [1] Zhang et al., eqs. (10) and (12).
    """
    g = _int_array("generation", generation, ndim=None)
    eg = np.asarray(expected_previous_generation)
    if eg.size and eg.dtype.kind not in "iuf":
        raise ValueError(f"expected_previous_generation must be real, got dtype {eg.dtype}")
    eg = eg.astype(np.float64)
    if not np.all(np.isfinite(eg)):
        raise ValueError(f"expected_previous_generation must be finite, got {eg!r}")
    # E[G] is a convex combination of earlier generation slots, so it cannot
    # exceed g_i; allow the rounding of that combination.
    if np.any(eg > g + 1e-9 * (1.0 + np.abs(g))):
        raise ValueError(f"expected_previous_generation must be <= generation, got {eg!r} > {g!r}")
    return _reduction(g, eg, probability, delivery, horizon)


def _reduction(
    g: IntArray, g_prev: FloatArray, probability: ArrayLike, delivery: ArrayLike, horizon: int
) -> float | FloatArray:
    p = _probability_array("probability", probability, ndim=None)
    d = _int_array("delivery", delivery, ndim=None)
    T = _int_scalar("horizon", horizon, minimum=0)
    try:
        g_b, gp_b, p_b, d_b = np.broadcast_arrays(g, g_prev, p, d)
    except ValueError as exc:
        raise ValueError(f"arguments do not broadcast together: {exc}") from None
    if np.any(g_b > d_b):
        raise ValueError(f"generation must be <= delivery, got {g!r} > {d!r}")
    weight = np.maximum(T - d_b + 1, 0)
    out = p_b * (g_b - gp_b) * weight
    return float(out) if out.ndim == 0 else out


def per_task_expected_total_aoi(
    task: ArrayLike,
    generation: ArrayLike,
    delivery: ArrayLike,
    probability: ArrayLike,
    n_tasks: int,
    horizon: int,
    initial_age: ArrayLike = 0,
    method: Literal["exact", "approx"] = "exact",
) -> FloatArray:
    """Expected total AoI of each of ``n_tasks`` tasks (the terms of eq. (11)).

    Parameters
    ----------
    task : array_like of int, shape (n,)
        0-based task index of each update, in ``[0, n_tasks)``.
    generation, delivery : array_like of int, shape (n,)
        Generation and delivery slots [slot]. Updates may be in any order
        overall, but those of one task must be in delivery order.
    probability : array_like of float, shape (n,)
        Success probability of each update, in [0, 1].
    n_tasks : int
        Number of tasks ``N``, ``>= 0``.
    horizon : int
        ``T`` [slots], ``>= 0``.
    initial_age : float or array_like of shape (n_tasks,), optional
        ``A_n(0)`` [slots], ``>= 0``; a scalar applies to every task.
    method : {"exact", "approx"}
        :func:`expected_total_aoi_exact` or :func:`expected_total_aoi_approx`.

    Returns
    -------
    ndarray of float, shape (n_tasks,)
        Expected total AoI of each task [slots]; a task without update gets
        ``sum_{t=1}^{T} (t + a0)``.

    References
    ----------
    .. [1] Zhang et al., eqs. (10)-(11).
    """
    if method == "exact":
        func = expected_total_aoi_exact
    elif method == "approx":
        func = expected_total_aoi_approx
    else:
        raise ValueError(f"method must be 'exact' or 'approx', got {method!r}")
    N = _int_scalar("n_tasks", n_tasks, minimum=0)
    T = _int_scalar("horizon", horizon, minimum=0)
    k = _int_array("task", task)
    g = _int_array("generation", generation)
    d = _int_array("delivery", delivery)
    p = _probability_array("probability", probability)
    if not (k.size == g.size == d.size == p.size):
        raise ValueError(
            "task, generation, delivery and probability must have the same length, got "
            f"{k.size}, {g.size}, {d.size} and {p.size}"
        )
    if np.any((k < 0) | (k >= N)):
        raise ValueError(f"task indices must lie in [0, {N}), got {k!r}")
    a0_arr = np.asarray(initial_age)
    if a0_arr.ndim == 0:
        a0_arr = np.full(N, a0_arr)
    elif a0_arr.shape != (N,):
        raise ValueError(
            f"initial_age must be a scalar or have shape ({N},), got shape {a0_arr.shape}"
        )
    out = np.empty(N)
    for n in range(N):
        mask = k == n
        try:
            out[n] = func(g[mask], d[mask], p[mask], T, a0_arr[n].item())
        except ValueError as exc:
            raise ValueError(f"task {n}: {exc}") from None
    return out


# --------------------------------------------------------------------------- #
# Closed-form theory: periodic updates
# --------------------------------------------------------------------------- #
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
    ``T (T + 1) / 2 + a0 T`` (no drop). For ``0 < P < 1e-4`` the last two lines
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
        :func:`expected_total_aoi_exact` of the same plan.

    References
    ----------
    .. [1] Zhang et al., eq. (10).
    """
    D = _int_scalar("period", period, minimum=1)
    dl = _int_scalar("delay", delay, minimum=0)
    P = _real_scalar("probability", probability, minimum=0.0)
    if P > 1.0:
        raise ValueError(f"probability must lie in [0, 1], got {probability!r}")
    K = _int_scalar("n_updates", n_updates, minimum=0)
    T = K * D + dl if horizon is None else _int_scalar("horizon", horizon, minimum=0)
    a0 = _real_scalar("initial_age", initial_age, minimum=0.0)
    base = _baseline_total(T, a0)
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
    period : int
        ``D`` [slots], ``>= 1``.
    delay : int
        ``d`` [slots], ``>= 0``.
    probability : float
        ``P`` in [0, 1].

    Returns
    -------
    float
        Long-run average age [slots].

    References
    ----------
    .. [1] Zhang et al., eq. (10).
    """
    D = _int_scalar("period", period, minimum=1)
    dl = _int_scalar("delay", delay, minimum=0)
    P = _real_scalar("probability", probability, minimum=0.0)
    if P > 1.0:
        raise ValueError(f"probability must lie in [0, 1], got {probability!r}")
    if P == 0.0:
        return math.inf
    return dl + D / P - (D + 1) / 2

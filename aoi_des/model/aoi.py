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
slots, as in [1]. Slots (generation, delivery, horizon) must be integer-valued;
integer-valued floats are accepted. Bad input raises
:class:`~aoi_des.errors.ArgumentError` (a ``ValueError``) naming the argument,
its value and the reason. :mod:`aoi_des.model.aoi_periodic` holds the closed
forms of periodic updates that the tests check these functions against.

References
----------
.. [1] S. Zhang, H. Zhang, L. Song, Z. Han and H. V. Poor, "Sensing and
   Communication Tradeoff Design for AoI Minimization in a Cellular Internet of
   UAVs", Section II-D (eq. (10)) and Section III (eq. (12), AoI gain).
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Iterator
from typing import Any, Literal, NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from aoi_des.errors import ArgumentError
from aoi_des.model.arrays import FloatArray, IntArray

__all__ = [
    "aoi_gain",
    "aoi_path_expected",
    "aoi_path_sample",
    "average_aoi",
    "expected_aoi_reduction",
    "expected_total_aoi_approx",
    "expected_total_aoi_exact",
    "mean_age_s",
    "peak_aoi_sample_path",
    "per_task_expected_total_aoi",
    "per_task_expected_total_aois",
    "total_aoi_sample_path",
    "total_aoi_sample_paths",
]


# ---------------------------------------------------------------------------
# argument checks and helpers (shared with aoi_des.model.aoi_periodic)
#
# Slots (generation, delivery, horizon, period, delay) must be integer-valued;
# integer-valued floats are accepted. Every check raises ArgumentError naming
# the argument, its value and the reason.
# ---------------------------------------------------------------------------
def _shown(arr: np.ndarray) -> Any:
    # Arrays are quoted as lists: shorter, and the error stays picklable.
    return arr.tolist() if isinstance(arr, np.ndarray) else arr


def _check_ndim(name: str, arr: np.ndarray, ndim: int | None) -> None:
    if ndim is not None and arr.ndim != ndim:
        raise ArgumentError(name, arr.shape, f"must be a {ndim}-D array")


def int_array(name: str, values: ArrayLike, ndim: int | None = 1) -> IntArray:
    """Integer-valued array of slots as int64; ``ndim=None`` keeps any shape."""
    arr = np.asarray(values)
    _check_ndim(name, arr, ndim)
    if arr.size == 0:
        return arr.astype(np.int64)
    if arr.dtype == bool or arr.dtype.kind not in "iuf":
        raise ArgumentError(name, str(arr.dtype), "must hold integer slot numbers (dtype)")
    if arr.dtype.kind == "f":
        if not np.all(np.isfinite(arr)):
            raise ArgumentError(name, _shown(arr), "must be finite")
        if not np.all(arr == np.round(arr)):
            raise ArgumentError(name, _shown(arr), "must be integer-valued slot numbers")
    return arr.astype(np.int64)


def int_scalar(name: str, value: object, minimum: int | None = None) -> int:
    """Integer-valued scalar as a Python int, optionally bounded below."""
    if isinstance(value, bool | np.bool_):
        raise ArgumentError(name, value, "must be an integer")
    if isinstance(value, numbers.Integral):
        out = int(value)
    elif isinstance(value, numbers.Real) and math.isfinite(value) and float(value).is_integer():
        out = int(float(value))
    else:
        raise ArgumentError(name, value, "must be an integer")
    if minimum is not None and out < minimum:
        raise ArgumentError(name, out, f"must be >= {minimum}")
    return out


def real_scalar(name: str, value: object, minimum: float = -math.inf,
                maximum: float = math.inf) -> float:
    """Finite real scalar as a Python float, optionally bounded."""
    if isinstance(value, bool | np.bool_) or not isinstance(value, numbers.Real):
        raise ArgumentError(name, value, "must be a real number")
    out = float(value)
    if not math.isfinite(out):
        raise ArgumentError(name, value, "must be finite")
    if out < minimum:
        raise ArgumentError(name, value, f"must be >= {minimum}")
    if out > maximum:
        raise ArgumentError(name, value, f"must lie in [{minimum:g}, {maximum:g}]")
    return out


def probability_array(name: str, values: ArrayLike, ndim: int | None = 1) -> FloatArray:
    """Probabilities in [0, 1] as float64."""
    arr = np.asarray(values)
    _check_ndim(name, arr, ndim)
    if arr.size and arr.dtype.kind not in "biuf":
        raise ArgumentError(name, str(arr.dtype), "must hold probabilities (dtype)")
    arr = arr.astype(np.float64)
    if not np.all(np.isfinite(arr)) or np.any(arr < 0.0) or np.any(arr > 1.0):
        raise ArgumentError(name, _shown(arr), "must lie in [0, 1]")
    return arr


def success_array(name: str, values: ArrayLike, ndim: int) -> NDArray[np.bool_]:
    """Boolean (or 0/1) success flags."""
    arr = np.asarray(values)
    _check_ndim(name, arr, ndim)
    if arr.size == 0 or arr.dtype == bool:
        return arr.astype(bool)
    if arr.dtype.kind not in "iuf" or not np.all((arr == 0) | (arr == 1)):
        raise ArgumentError(name, _shown(arr), "must be boolean (or 0/1)")
    return arr.astype(bool)


def updates(generation: ArrayLike, delivery: ArrayLike) -> tuple[IntArray, IntArray]:
    """Validate one task's updates; return (generation, delivery) as int64 arrays."""
    g = int_array("generation", generation)
    d = int_array("delivery", delivery)
    if g.shape != d.shape:
        raise ArgumentError("delivery", d.size,
                            f"must have the same length as generation ({g.size})")
    if g.size == 0:
        return g, d
    # Slot 0 is the initial state A(0) = a0; a delivery there would contradict it.
    if np.any(d < 1):
        raise ArgumentError("delivery", _shown(d), "slots must be >= 1")
    if np.any(g > d):
        i = int(np.argmax(g > d))
        raise ArgumentError("generation", _shown(g), f"must be <= delivery; update {i} has "
                            f"generation {g[i]} > delivery {d[i]}")
    if np.any(np.diff(d) < 0):
        raise ArgumentError("delivery", _shown(d),
                            "updates must be given in delivery order (non-decreasing)")
    # The paper's recursion replaces the age by t - g_i on success; this equals
    # "age of the freshest update" only if later deliveries never carry older data.
    if np.any(np.diff(g) < 0):
        raise ArgumentError("generation", _shown(g),
                            "must be non-decreasing in delivery order")
    return g, d


def per_update(name: str, values: np.ndarray, n: int) -> None:
    """Check that the last axis of ``values`` has one entry per update."""
    if values.shape[-1] != n:
        raise ArgumentError(name, values.shape[-1], f"must have one entry per update ({n})")


class SampleArgs(NamedTuple):
    """Checked arguments of a sample-path function."""

    generation: IntArray
    delivery: IntArray
    success: NDArray[np.bool_]
    horizon: int
    initial_age: int


class ExpectationArgs(NamedTuple):
    """Checked arguments of an expectation function."""

    generation: IntArray
    delivery: IntArray
    probability: FloatArray
    horizon: int
    initial_age: float


def sample_args(generation: ArrayLike, delivery: ArrayLike, success: ArrayLike, horizon: int,
                initial_age: int, success_name: str = "success", success_ndim: int = 1,
                min_horizon: int = 0) -> SampleArgs:
    """Check the arguments of the sample-path functions of :mod:`aoi_des.model.aoi`."""
    g, d = updates(generation, delivery)
    s = success_array(success_name, success, success_ndim)
    per_update(success_name, s, g.size)
    return SampleArgs(g, d, s, int_scalar("horizon", horizon, minimum=min_horizon),
                      int_scalar("initial_age", initial_age, minimum=0))


def expectation_args(generation: ArrayLike, delivery: ArrayLike, probability: ArrayLike,
                     horizon: int, initial_age: float) -> ExpectationArgs:
    """Check the arguments of the expectation functions of :mod:`aoi_des.model.aoi`."""
    g, d = updates(generation, delivery)
    p = probability_array("probability", probability)
    per_update("probability", p, g.size)
    return ExpectationArgs(g, d, p, int_scalar("horizon", horizon, minimum=0),
                           real_scalar("initial_age", initial_age, minimum=0.0))


def n_delivered(delivery: IntArray, horizon: int) -> int:
    """Number of leading updates delivered within the horizon (delivery sorted)."""
    return int(np.searchsorted(delivery, horizon, side="right"))


def baseline_total(horizon: int, initial_age: float) -> float:
    """``sum_{t=1}^{T} (t + a0)``: the total AoI with no successful update [slots]."""
    return horizon * (horizon + 1) / 2 + initial_age * horizon


def age_path(held: np.ndarray, delivery: IntArray, horizon: int) -> np.ndarray:
    """``A(t) = t - held[j]`` for t = 1..T, ``held[j]`` the ``G`` after the first j deliveries."""
    t = np.arange(1, horizon + 1, dtype=held.dtype)
    # searchsorted counts the deliveries at or before t (a delivery at t counts in A(t)).
    return t - held[np.searchsorted(delivery, t, side="right")]


# --------------------------------------------------------------------------- #
# Sample paths
# --------------------------------------------------------------------------- #
def total_aoi_sample_path(
    generation: ArrayLike, delivery: ArrayLike, success: ArrayLike, horizon: int,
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
    g, d, s, T, a0 = sample_args(generation, delivery, success, horizon, initial_age)
    total = T * (T + 1) // 2 + a0 * T
    for di, g_prev, gi in _successful_deliveries(g, d, s, T, a0):
        total -= (gi - g_prev) * (T - di + 1)
    return int(total)


def _successful_deliveries(
    g: IntArray, d: IntArray, s: np.ndarray, T: int, a0: int
) -> Iterator[tuple[int, int, int]]:
    """``(d_i, G before d_i, g_i)`` of each successful delivery ``d_i <= T``, in order.

    Python ints, so that the sums over them are exact.
    """
    G = -a0
    k = n_delivered(d, T)
    for gi, di, si in zip(g[:k].tolist(), d[:k].tolist(), s[:k].tolist(), strict=True):
        if si:
            yield di, G, gi
            G = gi


def total_aoi_sample_paths(
    generation: ArrayLike, delivery: ArrayLike, success_matrix: ArrayLike, horizon: int,
    initial_age: int = 0,
) -> IntArray:
    """Total AoI of one task for many realisations at once (eq. (10)).

    Arguments as in :func:`total_aoi_sample_path`, with ``success_matrix``
    (array_like of bool, shape (R, n)) in place of ``success``:
    ``success_matrix[r, i]`` is whether update ``i`` succeeded in replication ``r``.

    Returns
    -------
    ndarray of int64, shape (R,)
        Total AoI of each replication [slots]; row by row identical to
        :func:`total_aoi_sample_path`.

    References
    ----------
    .. [1] Zhang et al., eq. (10).
    """
    g, d, s, T, a0 = sample_args(generation, delivery, success_matrix, horizon, initial_age,
                                 success_name="success_matrix", success_ndim=2)
    n_rep = s.shape[0]
    G = np.full(n_rep, -a0, dtype=np.int64)
    total = np.full(n_rep, T * (T + 1) // 2 + a0 * T, dtype=np.int64)
    # Loop over updates (few), vectorised over replications (many).
    for i in range(n_delivered(d, T)):
        si = s[:, i]
        gi = np.int64(g[i])
        total -= np.where(si, (gi - G) * np.int64(T - d[i] + 1), 0)
        G = np.where(si, gi, G)
    return total


def peak_aoi_sample_path(
    generation: ArrayLike, delivery: ArrayLike, success: ArrayLike, horizon: int,
    initial_age: int = 0,
) -> int:
    """Peak AoI ``max_{1<=t<=T} A(t)`` of one task for one realisation.

    Between two successful deliveries the age grows by one per slot, so the
    maximum is reached just before a successful delivery (slot ``d_i - 1``,
    when ``>= 1``) or at ``T``; only these candidates are examined.

    Parameters
    ----------
    generation, delivery, success, initial_age
        As in :func:`total_aoi_sample_path`.
    horizon : int
        ``T`` [slots], ``>= 1`` (the maximum over no slot is undefined).

    Returns
    -------
    int
        Peak age [slots].

    References
    ----------
    .. [1] Zhang et al., eq. (10).
    """
    g, d, s, T, a0 = sample_args(generation, delivery, success, horizon, initial_age,
                                 min_horizon=1)
    G = -a0
    candidates = []
    for di, g_prev, gi in _successful_deliveries(g, d, s, T, a0):
        # A(d_i - 1) = d_i - 1 - g_prev; with two deliveries in one slot the
        # second candidate uses a fresher g_prev and is never the larger one.
        if di - 1 >= 1:
            candidates.append(di - 1 - g_prev)
        G = gi
    return int(max([*candidates, T - G]))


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
    T = int_scalar("horizon", horizon, minimum=1)
    out = np.asarray(total, dtype=np.float64) / T
    return float(out) if out.ndim == 0 else out


def mean_age_s(total: ArrayLike, horizon: int, n_tasks: int, slot_s: float
               ) -> float | FloatArray:
    """Time-average age of one task [s]: ``total * slot_s / (N T)``.

    The one time unit of the figures and reports. The paper's objective, the
    total AoI ``sum_n sum_{t=1}^{T} A_n(t)``, sums ages counted in slots over
    ``T`` slots and ``N`` tasks; divided by ``N T`` it is the mean age in
    slots, times ``slot_s`` in seconds. Being linear, it converts differences
    and interval bounds of totals the same way.

    Parameters
    ----------
    total : float or array_like
        Total AoI [slots], of all ``n_tasks`` tasks (or of one, with ``n_tasks = 1``).
    horizon : int
        ``T`` [slots], ``>= 1``.
    n_tasks : int
        Tasks summed in ``total``, ``>= 1``.
    slot_s : float
        Slot length [s], ``> 0``.

    Returns
    -------
    float or ndarray
        [s], same shape as ``total``.
    """
    T = int_scalar("horizon", horizon, minimum=1)
    N = int_scalar("n_tasks", n_tasks, minimum=1)
    if not (isinstance(slot_s, (int, float)) and math.isfinite(slot_s) and slot_s > 0):
        raise ArgumentError("slot_s", slot_s, "must be a finite number > 0 [s]")
    out = np.asarray(total, dtype=np.float64) * (float(slot_s) / (N * T))
    return float(out) if out.ndim == 0 else out


def aoi_path_sample(
    generation: ArrayLike, delivery: ArrayLike, success: ArrayLike, horizon: int,
    initial_age: int = 0,
) -> IntArray:
    """Age ``A(t)`` of one realisation for ``t = 1, ..., T`` (for plots).

    Arguments as in :func:`total_aoi_sample_path`, which sums this path over ``t``.

    Returns
    -------
    ndarray of int64, shape (T,)
        ``A(1), ..., A(T)`` [slots] (element ``t - 1`` is ``A(t)``).

    References
    ----------
    .. [1] Zhang et al., eq. (10).
    """
    g, d, s, T, a0 = sample_args(generation, delivery, success, horizon, initial_age)
    g_after = np.empty(g.size + 1, dtype=np.int64)
    g_after[0] = -a0
    for i in range(g.size):
        g_after[i + 1] = g[i] if s[i] else g_after[i]
    return age_path(g_after, d, T)


def aoi_path_expected(
    generation: ArrayLike, delivery: ArrayLike, probability: ArrayLike, horizon: int,
    initial_age: float = 0,
) -> FloatArray:
    """Expected age ``E[A(t)]`` for ``t = 1, ..., T`` (eq. (10), for plots).

    The mean of :func:`aoi_path_sample` over the successes of the updates:
    ``E[G]`` follows the recursion of :func:`expected_total_aoi_exact`, whose
    arguments this function takes.

    Returns
    -------
    ndarray of float, shape (T,)
        ``E[A(1)], ..., E[A(T)]`` [slots].

    References
    ----------
    .. [1] Zhang et al., eq. (10).
    """
    g, d, p, T, a0 = expectation_args(generation, delivery, probability, horizon, initial_age)
    eg = np.empty(g.size + 1)
    eg[0] = -a0
    for i in range(g.size):
        eg[i + 1] = p[i] * g[i] + (1.0 - p[i]) * eg[i]
    return age_path(eg, d, T)


# --------------------------------------------------------------------------- #
# Expected total AoI
# --------------------------------------------------------------------------- #
def expected_total_aoi_exact(
    generation: ArrayLike, delivery: ArrayLike, probability: ArrayLike, horizon: int,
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
    generation, delivery, horizon, initial_age
        As in :func:`total_aoi_sample_path` [slots]; ``initial_age`` may be
        fractional (a float).
    probability : array_like of float, shape (n,)
        Success probability ``P_i`` of each update, in [0, 1].

    Returns
    -------
    float
        Expected total AoI [slots].

    References
    ----------
    .. [1] Zhang et al., eqs. (10) and (12).
    """
    return _exact_total(*expectation_args(generation, delivery, probability, horizon,
                                          initial_age))


def _exact_total(g: IntArray, d: IntArray, p: FloatArray, T: int, a0: float) -> float:
    """:func:`expected_total_aoi_exact` of checked arguments."""
    # Python floats and ints: the same IEEE operations, in the same order, as
    # numpy's scalars, without their per-operation cost.
    k = n_delivered(d, T)
    return _exact_sum(g[:k].tolist(), d[:k].tolist(), p[:k].tolist(), T, a0)


def _exact_sum(gl: list[int], dl: list[int], pl: list[float], T: int, a0: float) -> float:
    """:func:`_exact_total` of the updates delivered by ``T``, as Python lists."""
    eg = -a0
    total = baseline_total(T, a0)
    for gi, di, pi in zip(gl, dl, pl, strict=True):
        total -= pi * (gi - eg) * (T - di + 1)
        eg = pi * gi + (1.0 - pi) * eg
    return float(total)


def expected_total_aoi_approx(
    generation: ArrayLike, delivery: ArrayLike, probability: ArrayLike, horizon: int,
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

    Arguments as in :func:`expected_total_aoi_exact`.

    Returns
    -------
    float
        Approximate expected total AoI [slots].

    References
    ----------
    .. [1] Zhang et al., eq. (12), the AoI gain ``G_n^i(t)`` and eq. (13).
    """
    return _approx_total(*expectation_args(generation, delivery, probability, horizon,
                                           initial_age))


def _approx_total(g: IntArray, d: IntArray, p: FloatArray, T: int, a0: float) -> float:
    """:func:`expected_total_aoi_approx` of checked arguments."""
    k = n_delivered(d, T)
    g_prev = np.concatenate(([-a0], g[: max(k - 1, 0)].astype(np.float64)))[:k]
    gains = p[:k] * (g[:k] - g_prev) * (T - d[:k] + 1)
    return float(baseline_total(T, a0) - np.sum(gains))


def aoi_gain(
    generation: ArrayLike, previous_generation: ArrayLike, probability: ArrayLike,
    delivery: ArrayLike, horizon: int,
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
    g = int_array("generation", generation, ndim=None)
    g_prev = int_array("previous_generation", previous_generation, ndim=None)
    if np.any(g_prev > g):
        raise ArgumentError("previous_generation", g_prev.tolist(),
                            f"must be <= generation = {g.tolist()}")
    return _reduction(g, g_prev.astype(np.float64), probability, delivery, horizon)


def expected_aoi_reduction(
    generation: ArrayLike, expected_previous_generation: ArrayLike, probability: ArrayLike,
    delivery: ArrayLike, horizon: int,
) -> float | FloatArray:
    """Exact reduction of the expected total AoI by one update.

    ``P (g_i - E[G_{i-1}]) (T - d_i + 1)``, where ``E[G_{i-1}]`` is the expected
    generation slot held by the BS just before delivery ``i`` (the ``E[G]`` of
    :func:`expected_total_aoi_exact`). With ``E[G_{i-1}] = g_{i-1}`` it is the
    :func:`aoi_gain`; in general it is larger (see
    :func:`expected_total_aoi_approx`).

    Parameters
    ----------
    generation, probability, delivery, horizon
        As in :func:`aoi_gain`.
    expected_previous_generation : array_like of float
        ``E[G_{i-1}]`` [slot], ``<= g_i``.

    Returns
    -------
    float or ndarray
        Reduction [slots]; an array or a float as for :func:`aoi_gain`.

    References
    ----------
    .. [1] Zhang et al., eqs. (10) and (12).
    """
    g = int_array("generation", generation, ndim=None)
    eg = np.asarray(expected_previous_generation)
    if eg.size and eg.dtype.kind not in "iuf":
        raise ArgumentError("expected_previous_generation", str(eg.dtype), "must be real (dtype)")
    eg = eg.astype(np.float64)
    if not np.all(np.isfinite(eg)):
        raise ArgumentError("expected_previous_generation", eg.tolist(), "must be finite")
    # E[G] is a convex combination of earlier generation slots, so it cannot
    # exceed g_i; allow the rounding of that combination.
    if np.any(eg > g + 1e-9 * (1.0 + np.abs(g))):
        raise ArgumentError("expected_previous_generation", eg.tolist(),
                            f"must be <= generation = {g.tolist()}")
    return _reduction(g, eg, probability, delivery, horizon)


def _reduction(
    g: IntArray, g_prev: FloatArray, probability: ArrayLike, delivery: ArrayLike, horizon: int
) -> float | FloatArray:
    p = probability_array("probability", probability, ndim=None)
    d = int_array("delivery", delivery, ndim=None)
    T = int_scalar("horizon", horizon, minimum=0)
    try:
        g_b, gp_b, p_b, d_b = np.broadcast_arrays(g, g_prev, p, d)
    except ValueError as exc:
        raise ArgumentError("generation", g.tolist(),
                            f"does not broadcast with the other arguments: {exc}") from None
    if np.any(g_b > d_b):
        raise ArgumentError("generation", g.tolist(), f"must be <= delivery = {d.tolist()}")
    weight = np.maximum(T - d_b + 1, 0)
    out = p_b * (g_b - gp_b) * weight
    return float(out) if out.ndim == 0 else out


def per_task_expected_total_aoi(
    task: ArrayLike, generation: ArrayLike, delivery: ArrayLike, probability: ArrayLike,
    n_tasks: int, horizon: int, initial_age: ArrayLike = 0,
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
    return per_task_expected_total_aois(task, generation, delivery, probability, n_tasks,
                                        horizon, initial_age, (method,))[0]


def per_task_expected_total_aois(
    task: ArrayLike, generation: ArrayLike, delivery: ArrayLike, probability: ArrayLike,
    n_tasks: int, horizon: int, initial_age: ArrayLike = 0,
    methods: tuple[Literal["exact", "approx"], ...] = ("exact", "approx"),
) -> tuple[FloatArray, ...]:
    """:func:`per_task_expected_total_aoi` of each of ``methods``, in that order.

    The arguments are checked and the updates grouped by task once for all
    the methods (a campaign takes both expectations of every plan and of
    every order of a randomized policy); each method's values are those of
    :func:`per_task_expected_total_aoi` alone [slots].
    """
    for method in methods:
        if method not in ("exact", "approx"):
            raise ArgumentError("method", method, "must be 'exact' or 'approx'")
    N = int_scalar("n_tasks", n_tasks, minimum=0)
    T = int_scalar("horizon", horizon, minimum=0)
    k = int_array("task", task)
    g = int_array("generation", generation)
    d = int_array("delivery", delivery)
    p = probability_array("probability", probability)
    if not (k.size == g.size == d.size == p.size):
        raise ArgumentError("task", k.size, "task, generation, delivery and probability must "
                            f"have the same length (got {k.size}, {g.size}, {d.size}, {p.size})")
    if np.any((k < 0) | (k >= N)):
        raise ArgumentError("task", k.tolist(), f"task indices must lie in [0, {N})")
    a0_arr = np.asarray(initial_age)
    if a0_arr.ndim == 0:
        a0_arr = np.full(N, a0_arr)
    elif a0_arr.shape != (N,):
        raise ArgumentError("initial_age", a0_arr.shape, f"must be a scalar or have shape ({N},)")
    grouped = _grouped_if_valid(k, g, d, a0_arr, N)
    if grouped is None:
        return tuple(_checked_per_task(k, g, d, p, N, T, a0_arr, m) for m in methods)
    # Every task's updates are valid: the same arithmetic as the one-task
    # functions without checking each task's arrays again.
    starts, order = grouped
    gs, ds, ps = g[order], d[order], p[order]
    # Each task's updates delivered by T lead its slice (deliveries in order): their count.
    held = np.zeros(gs.size + 1, dtype=np.int64)
    np.cumsum(ds <= T, out=held[1:])
    lo = starts[:-1].tolist()
    kn = (held[starts[1:]] - held[starts[:-1]]).tolist()
    a0s = [float(x) for x in a0_arr.tolist()]
    return tuple(_grouped_exact(gs, ds, ps, lo, kn, T, a0s) if m == "exact"
                 else _grouped_approx(gs, ds, ps, starts, k[order], lo, kn, T, a0s)
                 for m in methods)


def _grouped_exact(gs: IntArray, ds: IntArray, ps: FloatArray, lo: list[int], kn: list[int],
                   T: int, a0s: list[float]) -> FloatArray:
    """:func:`expected_total_aoi_exact` of each task of updates grouped by task
    (task ``n``'s delivered ones: ``lo[n]..lo[n] + kn[n] - 1``)."""
    gl, dl, pl = gs.tolist(), ds.tolist(), ps.tolist()
    out = np.empty(len(a0s))
    for n, (i, m) in enumerate(zip(lo, kn, strict=True)):
        out[n] = _exact_sum(gl[i:i + m], dl[i:i + m], pl[i:i + m], T, a0s[n])
    return out


def _grouped_approx(gs: IntArray, ds: IntArray, ps: FloatArray, starts: IntArray,
                    ks: IntArray, lo: list[int], kn: list[int], T: int, a0s: list[float]
                    ) -> FloatArray:
    """:func:`expected_total_aoi_approx` of each task of updates grouped by task."""
    # The approximation's gains elementwise for all tasks at once (the same
    # operations as per task), each task's summed over its own slice.
    out = np.empty(len(a0s))
    prev = np.empty(gs.size)
    prev[1:] = gs[:-1]
    firsts = starts[:-1][starts[:-1] < starts[1:]]
    prev[firsts] = [-a0s[n] for n in ks[firsts].tolist()]
    gains = ps * (gs - prev) * (T - ds + 1)
    for n, (i, m) in enumerate(zip(lo, kn, strict=True)):
        out[n] = float(baseline_total(T, a0s[n]) - np.sum(gains[i:i + m]))
    return out


def _checked_per_task(k: IntArray, g: IntArray, d: IntArray, p: FloatArray, N: int, T: int,
                      a0_arr: np.ndarray, method: str) -> FloatArray:
    """One method task by task, each task's arguments checked (the first fault named)."""
    func = expected_total_aoi_exact if method == "exact" else expected_total_aoi_approx
    out = np.empty(N)
    for n in range(N):
        mask = k == n
        try:
            out[n] = func(g[mask], d[mask], p[mask], T, a0_arr[n].item())
        except ArgumentError as exc:
            raise ArgumentError(exc.field, exc.value, f"{exc.reason} (task {n})") from None
    return out


def _grouped_if_valid(
    k: IntArray, g: IntArray, d: IntArray, a0: np.ndarray, n_tasks: int
) -> tuple[IntArray, IntArray] | None:
    """The updates grouped by task, if every task's pass :func:`updates` and its ``a0``.

    Returns the group starts (``n_tasks + 1``) into the stable permutation
    that sorts the updates by task (each task's updates keep their order),
    and that permutation. ``None`` when some task's would fail: the caller's
    per-task checks then name the first fault.
    """
    if a0.dtype.kind not in "iuf" or not np.all(np.isfinite(a0)) or np.any(a0 < 0):
        return None
    order = np.argsort(k, kind="stable")
    ks, gs, ds = k[order], g[order], d[order]
    same = ks[1:] == ks[:-1]
    if g.size and (np.any(ds < 1) or np.any(gs > ds)
                   or np.any(same & ((ds[1:] < ds[:-1]) | (gs[1:] < gs[:-1])))):
        return None
    return np.searchsorted(ks, np.arange(n_tasks + 1), side="left"), order

"""Argument checks and helpers shared by :mod:`aoi_des.model.aoi` and `.aoi_periodic`.

Slots (generation, delivery, horizon, period, delay) must be integer-valued;
integer-valued floats are accepted. Every check raises
:class:`~aoi_des.errors.ArgumentError` naming the argument, its value and
the reason.
"""

from __future__ import annotations

import math
import numbers
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from aoi_des.errors import ArgumentError
from aoi_des.model.arrays import FloatArray, IntArray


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

"""Geometry and shared pieces of the air-to-ground channel models (Section II-C).

The channel models (:mod:`aoi_des.model.channel` for Al-Hourani et al.,
:mod:`aoi_des.model.tr36777` for 3GPP TR 36.777) depend on the UAV position
only through its place relative to the BS antenna. This module holds what
they share:

* the link geometry: 3-D distance ``d_{UAV,BS}``, horizontal distance
  ``d_2D`` and elevation angle ``phi`` of positions, and the coordinates of a
  position on the vertical plane through the antenna (:func:`plane_coordinates`);
* the mean pathloss of eq. (5), the LoS-probability-weighted average of the
  LoS and NLoS pathloss in dB (:func:`los_weighted_pathloss_db`);
* :class:`ChannelRangeError`, raised by the models' ``validate``.

Positions are arrays of shape ``(..., 3)`` in metres, ``z`` being the height
above ground; every function broadcasts over the leading axes and returns an
array of shape ``(...)`` (a numpy scalar for a single position).

*The vertical plane.* The mean pathloss of every model is a function of the
horizontal distance ``r = d_2D`` to the antenna, the height offset
``dz = z - H`` above the antenna and (3GPP only) the UAV height ``z``. The
models compute the pathloss from these three numbers (their ``*_plane``
methods); the position-based methods convert positions with
:func:`plane_coordinates` and call them, so each formula is written once.

References
----------
.. [1] S. Zhang, H. Zhang, L. Song, Z. Han and H. V. Poor, "Sensing and
   Communication Tradeoff Design for AoI Minimization in a Cellular Internet
   of UAVs", Section II-C, eq. (5).
.. [2] 3GPP TR 36.777 V15.0.0, "Study on Enhanced LTE Support for Aerial
   Vehicles", Annex B (``d_2D``, ``d_3D``, ``h_UT``).
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Callable
from typing import Any, ClassVar

import numpy as np
from numpy.typing import ArrayLike

from aoi_des.errors import ArgumentError, FieldError
from aoi_des.model.arrays import FloatArray

SPEED_OF_LIGHT_MPS = 299_792_458.0
"""Speed of light in vacuum ``c`` [m/s] (exact, SI)."""


class ChannelRangeError(FieldError):
    """A position lies outside the validity range of a channel model.

    The message is one line naming the model, the quantity, its value and the
    valid range, e.g. ``"3gpp-uma-av channel: h_UT = 20 m is outside the valid
    range 22.5 m < h_UT <= 300 m"``. As a :class:`~aoi_des.errors.FieldError`
    its ``field`` is the quantity, ``value`` the value and ``reason``
    ``"outside the valid range ..."``.

    Parameters
    ----------
    model : str
        Name of the channel model (``"al-hourani"``, ``"3gpp-uma-av"``, ...).
    quantity : str
        The checked quantity, e.g. ``"h_UT"``, ``"d_2D"``, ``"distance_m"``.
    value : float
        Its offending value (the first one found for arrays).
    valid_range : str
        The valid range in words, e.g. ``"22.5 m < h_UT <= 300 m"``.
    unit : str, optional
        Unit printed after the value (default ``"m"``).
    """

    def __init__(
        self, model: str, quantity: str, value: float, valid_range: str, unit: str = "m"
    ) -> None:
        super().__init__(quantity, value, f"outside the valid range {valid_range}")
        self.model = model
        self.quantity = quantity
        self.valid_range = valid_range
        self.unit = unit
        # The model-first wording predates the FieldError family and is what
        # the scenario loader quotes inside its own error; keep it.
        self.args = (
            f"{model} channel: {quantity} = {value:.6g} {unit} is outside the valid range "
            f"{valid_range}",
        )

    def __reduce__(self) -> tuple[Any, ...]:
        return (type(self), (self.model, self.quantity, self.value, self.valid_range, self.unit))


def scalar_or_array(x: Any) -> Any:
    """``x`` as float64, a numpy scalar for 0-d results (numpy's convention)."""
    return np.asarray(x, dtype=float)[()]


def check_parameter(owner: str, name: str, value: Any, positive: bool) -> None:
    """Raise :class:`~aoi_des.errors.ArgumentError` unless ``value`` is a finite real.

    Parameters
    ----------
    owner : str
        Class whose parameter is checked (the error names ``owner.name``).
    name : str
        Parameter name.
    value : Any
        The value; booleans and strings are rejected.
    positive : bool
        Also require ``value > 0``.
    """
    ok = isinstance(value, numbers.Real) and not isinstance(value, bool)
    v = float(value) if ok else math.nan
    if not math.isfinite(v) or (positive and v <= 0.0):
        kind = "a positive finite" if positive else "a finite"
        raise ArgumentError(f"{owner}.{name}", value, f"must be {kind} number")


def _offsets(uav_m: ArrayLike, bs_m: ArrayLike) -> FloatArray:
    uav = np.asarray(uav_m, dtype=float)
    bs = np.asarray(bs_m, dtype=float)
    for name, arr in (("uav_m", uav), ("bs_m", bs)):
        if arr.ndim == 0 or arr.shape[-1] != 3:
            raise ArgumentError(name, arr.shape, "must have shape (..., 3)")
    return np.asarray(uav - bs, dtype=float)


def plane_coordinates(uav_m: ArrayLike, bs_m: ArrayLike) -> tuple[FloatArray, FloatArray,
                                                                 FloatArray]:
    """Coordinates of UAV positions on the vertical plane through the antenna.

    Parameters
    ----------
    uav_m : array_like, shape (..., 3)
        UAV positions [m].
    bs_m : array_like, shape (..., 3)
        BS antenna position(s) [m], broadcast against ``uav_m``.

    Returns
    -------
    horizontal_m, offset_m, height_m : ndarray, shape (...)
        Horizontal distance ``d_2D`` to the antenna [m], height offset
        ``z - H`` above the antenna [m], and the UAV height ``z`` (``h_UT``
        of [2]) [m].
    """
    dx = _offsets(uav_m, bs_m)
    height = np.broadcast_to(np.asarray(uav_m, dtype=float)[..., 2], dx.shape[:-1])
    return np.hypot(dx[..., 0], dx[..., 1]), dx[..., 2], np.asarray(height, dtype=float)


def distance_m(uav_m: ArrayLike, bs_m: ArrayLike) -> Any:
    """3-D distance ``d_{UAV,BS}`` [m] between the UAV and the BS antenna.

    Positions ``uav_m`` and ``bs_m`` [m] as in :func:`plane_coordinates`; the
    result has their broadcast shape ``(...)``.

    References
    ----------
    Section II-C of [1]: ``d_{UAV,BS}(t)``.
    """
    horizontal, offset, _ = plane_coordinates(uav_m, bs_m)
    return scalar_or_array(np.hypot(horizontal, offset))


def horizontal_distance_m(uav_m: ArrayLike, bs_m: ArrayLike) -> Any:
    """Horizontal (ground-projected) distance [m] between the UAV and the BS.

    This is ``d_2D`` of 3GPP TR 36.777 [2]; arguments and result as in
    :func:`distance_m`.
    """
    return scalar_or_array(plane_coordinates(uav_m, bs_m)[0])


def plane_elevation_deg(horizontal_m: ArrayLike, offset_m: ArrayLike) -> FloatArray:
    """Elevation angle [deg] from the horizontal distance and height offset [m].

    ``atan2(z - H, d_2D)``; see :func:`elevation_deg`.
    """
    return np.asarray(np.degrees(np.arctan2(offset_m, horizontal_m)), dtype=float)


def plane_elevation_deg_scalar(horizontal_m: float, offset_m: float) -> float:
    """Scalar twin of :func:`plane_elevation_deg` on Python floats [deg]."""
    return math.degrees(math.atan2(offset_m, horizontal_m))


def elevation_deg(uav_m: ArrayLike, bs_m: ArrayLike) -> Any:
    """Elevation angle of the UAV seen from the BS antenna, in degrees.

    ``phi = asin((z_uav - z_bs) / d)`` [deg] in ``[-90, 90]``, negative when
    the UAV is below the antenna and 0 where it is at the antenna (``d = 0``,
    where the angle is undefined). Arguments and result shape as in
    :func:`distance_m`.

    Notes
    -----
    Computed as ``atan2(z_uav - z_bs, d_2D)``, which equals the ``asin`` form
    of the paper for ``d > 0`` and stays accurate near +-90 deg, where
    ``asin`` amplifies the rounding of ``(z - H) / d``.

    References
    ----------
    Section II-C of [1]: ``phi(t) = sin^-1((z(t) - H) / d_{UAV,BS}(t))``.
    """
    horizontal, offset, _ = plane_coordinates(uav_m, bs_m)
    return scalar_or_array(plane_elevation_deg(horizontal, offset))


def los_weighted_pathloss_db(p_los: ArrayLike, pl_los_db: ArrayLike, pl_nlos_db: ArrayLike
                             ) -> Any:
    """Mean pathloss ``PL_a = Pr_L PL_L + (1 - Pr_L) PL_N`` [dB] (eq. (5) of [1]).

    Parameters
    ----------
    p_los : array_like
        LoS probability ``Pr_L`` [-].
    pl_los_db, pl_nlos_db : array_like
        LoS and NLoS pathloss [dB].

    Returns
    -------
    numpy.ndarray
        Mean pathloss [dB], broadcast shape of the inputs.

    Notes
    -----
    Eq. (5) averages the dB values, not the linear powers (which would give a
    lower, LoS-dominated loss); aoi-des follows the paper.
    """
    p = np.asarray(p_los, dtype=float)
    return scalar_or_array(p * np.asarray(pl_los_db) + (1.0 - p) * np.asarray(pl_nlos_db))


def los_weighted_pathloss_db_scalar(p_los: float, pl_los_db: float, pl_nlos_db: float
                                    ) -> float:
    """Scalar twin of :func:`los_weighted_pathloss_db` on Python floats [dB]."""
    return p_los * pl_los_db + (1.0 - p_los) * pl_nlos_db


class PlaneChannel:
    """Base of the channel models: position-based methods from the plane methods.

    A model implements the LoS probability and the LoS, NLoS and mean
    pathloss as functions of ``(horizontal_m, offset_m, height_m)``, the
    coordinates of :func:`plane_coordinates`; this class derives the
    methods on positions ``uav_m`` of shape ``(..., 3)`` [m] and the antenna
    position ``bs_m`` [m], which return arrays of shape ``(...)`` (numpy
    scalars for one position).

    A model whose mean pathloss has a closed-form gradient on the plane sets
    :attr:`plane_gradient` and implements :meth:`mean_pathloss_plane_gradient`
    and its scalar twin; the planner's transmission flight then follows it
    instead of central differences.
    """

    #: Whether the model implements the closed-form plane gradient.
    plane_gradient: ClassVar[bool] = False

    def mean_pathloss_plane_gradient(self, horizontal_m: ArrayLike, offset_m: ArrayLike,
                                     height_m: ArrayLike
                                     ) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Mean pathloss [dB] and its partial derivatives [dB/m] in ``d_2D`` and ``z - H``.

        The pathloss is the value of :meth:`mean_pathloss_plane_db`, operation
        for operation; the derivatives hold the height fixed apart from the
        offset (the models that have them do not depend on ``h_UT`` otherwise).
        """
        raise NotImplementedError

    def mean_pathloss_plane_gradient_scalar(self, horizontal_m: float, offset_m: float,
                                            height_m: float) -> tuple[float, float, float]:
        """Scalar twin of :meth:`mean_pathloss_plane_gradient` on Python floats."""
        raise NotImplementedError

    def mean_pathloss_plane_gradient_function_scalar(
            self) -> Callable[[float, float, float], tuple[float, float, float]]:
        """:meth:`mean_pathloss_plane_gradient_scalar` as a function ``f(horizontal_m,
        offset_m, height_m)``, its constants bound (for a caller that evaluates it every
        slot); the same numbers."""
        return self.mean_pathloss_plane_gradient_scalar

    def los_probability_plane(self, horizontal_m: ArrayLike, offset_m: ArrayLike,
                              height_m: ArrayLike) -> FloatArray:
        """LoS probability [-] on the plane through the antenna."""
        raise NotImplementedError

    def pathloss_los_plane_db(self, horizontal_m: ArrayLike, offset_m: ArrayLike,
                              height_m: ArrayLike) -> FloatArray:
        """LoS pathloss [dB] on the plane through the antenna."""
        raise NotImplementedError

    def pathloss_nlos_plane_db(self, horizontal_m: ArrayLike, offset_m: ArrayLike,
                               height_m: ArrayLike) -> FloatArray:
        """NLoS pathloss [dB] on the plane through the antenna."""
        raise NotImplementedError

    def mean_pathloss_plane_db(self, horizontal_m: ArrayLike, offset_m: ArrayLike,
                               height_m: ArrayLike) -> FloatArray:
        """Mean pathloss ``P_LoS PL_LoS + (1 - P_LoS) PL_NLoS`` [dB] (eq. (5) of [1]).

        Parameters
        ----------
        horizontal_m : array_like
            Horizontal distance ``d_2D`` from the antenna [m].
        offset_m : array_like
            Height offset ``z - H`` above the antenna [m].
        height_m : array_like
            UAV height ``h_UT`` [m] (unused by models that depend on the
            position relative to the antenna only).

        Returns
        -------
        numpy.ndarray
            Mean pathloss [dB], broadcast shape of the inputs.
        """
        raise NotImplementedError

    def los_probability(self, uav_m: ArrayLike, bs_m: ArrayLike) -> Any:
        """LoS probability [-] at UAV positions, shape ``(...)``."""
        return scalar_or_array(self.los_probability_plane(*plane_coordinates(uav_m, bs_m)))

    def pathloss_los_db(self, uav_m: ArrayLike, bs_m: ArrayLike) -> Any:
        """LoS pathloss [dB] at UAV positions, shape ``(...)``."""
        return scalar_or_array(self.pathloss_los_plane_db(*plane_coordinates(uav_m, bs_m)))

    def pathloss_nlos_db(self, uav_m: ArrayLike, bs_m: ArrayLike) -> Any:
        """NLoS pathloss [dB] at UAV positions, shape ``(...)``."""
        return scalar_or_array(self.pathloss_nlos_plane_db(*plane_coordinates(uav_m, bs_m)))

    def mean_pathloss_db(self, uav_m: ArrayLike, bs_m: ArrayLike) -> Any:
        """Mean pathloss ``P_LoS PL_LoS + (1 - P_LoS) PL_NLoS`` [dB] (eq. (5) of [1])."""
        return scalar_or_array(self.mean_pathloss_plane_db(*plane_coordinates(uav_m, bs_m)))


__all__ = [
    "SPEED_OF_LIGHT_MPS",
    "ChannelRangeError",
    "PlaneChannel",
    "check_parameter",
    "distance_m",
    "elevation_deg",
    "horizontal_distance_m",
    "los_weighted_pathloss_db",
    "los_weighted_pathloss_db_scalar",
    "plane_coordinates",
    "plane_elevation_deg",
    "plane_elevation_deg_scalar",
    "scalar_or_array",
]

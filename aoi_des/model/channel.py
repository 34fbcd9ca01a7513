"""Air-to-ground channel of the UAV-BS uplink (Section II-C of the paper).

Two pathloss models share one interface (:class:`ChannelModel`):

* :class:`AlHouraniChannel`, the model used by the paper (Al-Hourani et al.
  2014): LoS probability as a logistic function of the elevation angle, and
  free-space pathloss plus a mean excess loss ``eta`` for LoS and NLoS links;
* :class:`~aoi_des.model.tr36777.Tr36777Channel`, the 3GPP TR 36.777
  (Release 15) aerial-UE models UMa-AV, UMi-AV and RMa-AV of Annex B (Tables
  B-1 and B-2), offered as an alternative standardised channel.

Both combine LoS and NLoS pathloss into the mean pathloss of eq. (5) of the
paper, an average *in dB* weighted by the LoS probability. The radio
functions that turn a pathloss into received power, SNR, rate and bits
(eqs. (6)-(9)) are in :mod:`aoi_des.model.radio`; the link geometry shared by
the models is in :mod:`aoi_des.model.channel_base` (and re-exported here).

Every model computes its pathloss on the vertical plane through the antenna,
from the horizontal distance ``r`` [m], the height offset ``z - H`` [m] and
the UAV height ``z`` [m] (methods ``*_plane``, vectorised, and
``mean_pathloss_plane_db_scalar``, the same formula at one point, compiled:
:func:`plane_pathloss_kernel`, which the planner's slot-by-slot transmission
flight calls through each model's ``kernel_parameters()``); the methods on
positions of shape ``(..., 3)`` [m] are built on them.

The pathloss methods never check validity ranges, so that a link can be
evaluated at any position where the formula is defined (e.g. along a flight
path). Range checks live in ``validate``, which the scenario loader calls on
the positions the UAV can occupy; it raises :class:`ChannelRangeError`.

References
----------
.. [1] S. Zhang, H. Zhang, L. Song, Z. Han and H. V. Poor, "Sensing and
   Communication Tradeoff Design for AoI Minimization in a Cellular Internet
   of UAVs", Section II-C, eqs. (5)-(9).
.. [2] A. Al-Hourani, S. Kandeepan and A. Jamalipour, "Modeling air-to-ground
   path loss for low altitude platforms in urban environments", Proc. IEEE
   GLOBECOM, Austin, TX, Dec. 2014.
.. [3] A. Al-Hourani, S. Kandeepan and S. Lardner, "Optimal LAP altitude for
   maximum coverage", IEEE Wireless Commun. Lett., vol. 3, no. 6, 2014.
.. [4] 3GPP TR 36.777 V15.0.0, "Study on Enhanced LTE Support for Aerial
   Vehicles", Annex B, Table B-1 (LoS probability) and Table B-2 (pathloss).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, ClassVar, Protocol

import numpy as np
from numpy.typing import ArrayLike

from aoi_des.errors import ArgumentError, choice_error
from aoi_des.model.channel_base import (
    SPEED_OF_LIGHT_MPS,
    ChannelRangeError,
    FloatArray,
    PlaneChannel,
    check_parameter,
    distance_m,
    elevation_deg,
    horizontal_distance_m,
    los_weighted_pathloss_db,
    plane_elevation_deg,
    scalar_or_array,
)
from aoi_des.model.jit import kernel, python_hypot
from aoi_des.model.tr36777 import (
    TR36777_KERNEL,
    TR36777_VARIANTS,
    Tr36777Channel,
    tr36777_mean_pathloss,
    tr36777_mean_pathloss_plane_db,
)

ENVIRONMENT_PRESETS: dict[str, tuple[float, float, float, float]] = {
    "suburban": (4.88, 0.43, 0.1, 21.0),
    "urban": (9.61, 0.16, 1.0, 20.0),
    "dense-urban": (12.08, 0.11, 1.6, 23.0),
    "highrise": (27.23, 0.08, 2.3, 34.0),
}
"""Al-Hourani environments: ``(a, b, eta_los_db, eta_nlos_db)``.

``a`` and ``b`` [-] (with the elevation in degrees) are the S-curve fit of
[3]; ``eta_los_db`` and ``eta_nlos_db`` [dB] are the mean excess losses that
[2] fitted at 2 GHz. At other carriers the eta values are an extrapolation.
"""

MODEL_NAMES = ("al-hourani", *(f"3gpp-{v}" for v in TR36777_VARIANTS))
"""Channel model names accepted by :func:`make_channel`."""

ENVIRONMENT_NAMES = ("custom", *ENVIRONMENT_PRESETS)
"""Environment names accepted by :func:`make_channel` (``custom`` = explicit a, b, eta)."""

# 20 log10(4 pi / c) [dB], the constant part of the free-space pathloss.
_FSPL_CONSTANT_DB = 20.0 * math.log10(4.0 * math.pi / SPEED_OF_LIGHT_MPS)

# d(20 log10 d)/d(ln d) [dB]: the free-space pathloss grows by this per e-fold of distance.
_FSPL_SLOPE_DB = 20.0 / math.log(10.0)


# ---------------------------------------------------------------------------
# Al-Hourani et al. (the paper's model)
# ---------------------------------------------------------------------------


def free_space_pathloss_db(distance_m: ArrayLike, carrier_hz: ArrayLike) -> Any:
    """Free-space pathloss ``20 log10(d) + 20 log10(f) + 20 log10(4 pi / c)``.

    Parameters
    ----------
    distance_m : array_like
        Distance [m]; ``d = 0`` gives ``-inf``.
    carrier_hz : array_like
        Carrier frequency [Hz].

    Returns
    -------
    numpy.ndarray
        Pathloss [dB], broadcast shape of the inputs.

    References
    ----------
    Section II-C of [1]: ``L_FS + 20 log(d_{UAV,BS})`` with
    ``L_FS = 20 log(f) + 20 log(4 pi / c)``.
    """
    d = np.asarray(distance_m, dtype=float)
    l_fs = 20.0 * np.log10(np.asarray(carrier_hz, dtype=float)) + _FSPL_CONSTANT_DB
    return scalar_or_array(20.0 * np.log10(d) + l_fs)


def _logistic(z: FloatArray) -> FloatArray:
    # 1 / (1 + exp(-z)) without overflow for large |z|.
    e = np.exp(-np.abs(z))
    return np.asarray(np.where(z >= 0.0, 1.0 / (1.0 + e), e / (1.0 + e)), dtype=float)


def al_hourani_los_probability(elevation_deg: ArrayLike, a: ArrayLike, b: ArrayLike) -> Any:
    """LoS probability of Al-Hourani et al.: ``1 / (1 + a exp(-b (phi - a)))``.

    Parameters
    ----------
    elevation_deg : array_like
        Elevation angle ``phi`` [deg] (in degrees, as in the fit of ``a``, ``b``).
    a, b : array_like
        Environment parameters ``alpha``, ``beta`` [-], both > 0.

    Returns
    -------
    numpy.ndarray
        LoS probability [-] in (0, 1), increasing in the elevation (values
        closer to 0 or 1 than the float resolution round to 0 or 1).

    Raises
    ------
    ArgumentError
        If ``a`` or ``b`` is not a positive finite number.

    Notes
    -----
    Evaluated as the logistic ``sigma(b (phi - a) - ln a)``, which is the same
    function written so that it never overflows. The S-curve was fitted for
    elevations in (0, 90] deg; for negative elevations (UAV below the antenna)
    the formula is extrapolated.

    References
    ----------
    Section II-C of [1]: ``Pr_L(t)``; [2], [3].
    """
    a_ = np.asarray(a, dtype=float)
    b_ = np.asarray(b, dtype=float)
    for name, given, arr in (("a", a, a_), ("b", b, b_)):
        if not (np.all(np.isfinite(arr)) and np.all(arr > 0.0)):
            raise ArgumentError(name, given, "must be a positive finite number")
    return scalar_or_array(_los_logistic(np.asarray(elevation_deg, dtype=float), a_, b_))


def _los_logistic(phi: ArrayLike, a: ArrayLike, b: ArrayLike) -> FloatArray:
    # The S-curve without the parameter checks, for channels that made them once.
    z = np.asarray(b, dtype=float) * (np.asarray(phi, dtype=float) - a) - np.log(a)
    return _logistic(np.asarray(z, dtype=float))


#: ``kind`` of :meth:`AlHouraniChannel.kernel_parameters` (:func:`plane_snr_kernel`).
AL_HOURANI_KERNEL = 0


@kernel
def _al_hourani_pathloss(c: np.ndarray, horizontal_m: float, offset_m: float, distance_m: float
                         ) -> tuple[float, float]:
    """Mean pathloss [dB] of eq. (5) and the LoS probability [-] at one point (compiled).

    ``c`` as in :func:`al_hourani_mean_pathloss_plane_gradient`, ``distance_m``
    the 3-D distance [m] of the horizontal distance and height offset [m].
    """
    fspl = 20.0 * math.log10(distance_m) + c[3]
    x = c[0] * (math.degrees(math.atan2(offset_m, horizontal_m)) - c[1]) - c[2]
    e = math.exp(-abs(x))
    p = 1.0 / (1.0 + e) if x >= 0.0 else e / (1.0 + e)
    return p * (fspl + c[4]) + (1.0 - p) * (fspl + c[5]), p


@kernel
def al_hourani_mean_pathloss_plane_gradient(c: np.ndarray, horizontal_m: float, offset_m: float
                                            ) -> tuple[float, float, float]:
    """Mean pathloss [dB] of eq. (5) and its gradient [dB/m] at one point of the plane (compiled).

    ``c`` is :meth:`AlHouraniChannel.kernel_parameters`'s array
    ``(b, a, ln a, FSPL offset, eta_LoS, eta_NLoS, (eta_LoS - eta_NLoS) b 180 / pi)``.
    The formulas of :meth:`AlHouraniChannel.mean_pathloss_plane_gradient`
    (free-space pathloss, the logistic of :func:`al_hourani_los_probability`,
    eq. (5)), operation for operation on one point; a test checks the two
    agree. Returns ``(PL, dPL/dr, dPL/ddz)``.
    """
    r, dz = horizontal_m, offset_m
    pl, p = _al_hourani_pathloss(c, r, dz, python_hypot(r, dz))
    k = c[6] * (p * (1.0 - p))
    inv = 1.0 / (r * r + dz * dz)
    return pl, (_FSPL_SLOPE_DB * r - k * dz) * inv, (_FSPL_SLOPE_DB * dz + k * r) * inv


@kernel
def mean_pathloss_floor_kernel(kind: int, c: np.ndarray, distance_m: float, max_offset_m: float
                               ) -> float:
    """A lower bound [dB] on the mean pathloss at least ``distance_m`` [m] from the antenna.

    Over every point whose 3-D distance to the antenna is at least
    ``distance_m`` and whose height offset ``z - H`` is at most
    ``max_offset_m`` [m] (at most the flight envelope's ``h_max - H``); ``-inf``
    when the channel ``(kind, c)`` (``kernel_parameters()``) offers no such
    bound (the TR 36.777 models) or ``distance_m`` is not positive. Non-decreasing in
    ``distance_m``.

    Al-Hourani (eq. (5)): ``PL = FSPL(d) + eta_NLoS + Pr_L (eta_LoS - eta_NLoS)``.
    The free-space term grows with ``d``; ``Pr_L``, a logistic of the
    elevation with ``b > 0``, grows with the elevation, whose sine ``dz / d``
    is at most ``max(max_offset_m, 0) / distance_m`` there. So the pathloss
    is at least ``FSPL(distance_m) + eta_NLoS + min(0, (eta_LoS - eta_NLoS)
    Pr_L(phi_max))``, computed with :func:`al_hourani_mean_pathloss_plane_gradient`'s
    formulas (the caller adds a margin over their rounding).
    """
    if kind != AL_HOURANI_KERNEL or not distance_m > 0.0:
        return -math.inf
    fspl = 20.0 * math.log10(distance_m) + c[3]
    sine = min(max(max_offset_m, 0.0) / distance_m, 1.0)
    x = c[0] * (math.degrees(math.asin(sine)) - c[1]) - c[2]
    e = math.exp(-abs(x))
    p = 1.0 / (1.0 + e) if x >= 0.0 else e / (1.0 + e)
    return fspl + c[5] + min(0.0, (c[4] - c[5]) * p)


@kernel
def plane_pathloss_kernel(kind: int, c: np.ndarray, horizontal_m: float, offset_m: float,
                          height_m: float) -> float:
    """Mean pathloss [dB] at one point of the plane of the channel ``(kind, c)`` (compiled).

    ``(kind, c)`` is the channel's ``kernel_parameters()``: the planner's
    compiled loops evaluate any channel through this one function.
    """
    if kind == AL_HOURANI_KERNEL:
        return al_hourani_mean_pathloss_plane_gradient(c, horizontal_m, offset_m)[0]
    return tr36777_mean_pathloss_plane_db(c, horizontal_m, offset_m, height_m)


@kernel
def mean_pathloss_kernel(kind: int, c: np.ndarray, horizontal_m: float, offset_m: float,
                         height_m: float) -> float:
    """Mean pathloss [dB] at one point as the channels' vector methods compute it (compiled).

    :meth:`PlaneChannel.mean_pathloss_plane_db` of the channel ``(kind, c)``
    (``kernel_parameters()``) at one point, operation for operation: the
    formulas of :func:`plane_pathloss_kernel` with the 3-D distance of the C
    library's ``hypot``, which ``numpy.hypot`` calls, where the flight's
    kernels reproduce CPython's ``math.hypot`` (the two differ in the last
    bit for about one point in 200). A test checks it against the vector
    methods, bit for bit, for both families.
    """
    d_3d = math.hypot(horizontal_m, offset_m)
    if kind == AL_HOURANI_KERNEL:
        return _al_hourani_pathloss(c, horizontal_m, offset_m, d_3d)[0]
    return tr36777_mean_pathloss(c, horizontal_m, offset_m, height_m, d_3d)


@dataclass(frozen=True)
class AlHouraniChannel(PlaneChannel):
    """Air-to-ground channel of Al-Hourani et al., as used by the paper.

    ``PL_LoS = FSPL(d) + eta_LoS`` and ``PL_NLoS = FSPL(d) + eta_NLoS``
    (the paper writes ``L_FS + 20 log d + eta``, which is the free-space
    pathloss of :func:`free_space_pathloss_db` plus ``eta``), with the LoS
    probability of :func:`al_hourani_los_probability` at the elevation of the
    UAV seen from the BS antenna.

    Parameters
    ----------
    carrier_hz : float
        Carrier frequency ``f`` [Hz].
    a, b : float
        Environment parameters ``alpha``, ``beta`` of the LoS probability [-]
        (elevation in degrees), both > 0.
    eta_los_db, eta_nlos_db : float
        Mean excess pathloss of LoS and NLoS links [dB].

    Notes
    -----
    Validity range: ``d > 0``. The model was fitted for a UAV above the
    ground terminal, elevation in (0, 90] deg; negative elevations (UAV below
    the BS antenna) are accepted and evaluated by the same formulas, an
    extrapolation that gives a low LoS probability. The model depends on the
    position relative to the antenna only: the ``height_m`` argument of the
    plane methods is unused.

    References
    ----------
    Section II-C and eq. (5) of [1]; [2]; [3].
    """

    carrier_hz: float
    a: float
    b: float
    eta_los_db: float
    eta_nlos_db: float

    name: ClassVar[str] = "al-hourani"
    plane_gradient: ClassVar[bool] = True
    # Constants of the scalar twin, derived once in __post_init__.
    _fspl_offset_db: float = field(init=False, repr=False, compare=False)
    _ln_a: float = field(init=False, repr=False, compare=False)
    _kernel: FloatArray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        for fld in ("carrier_hz", "a", "b"):
            check_parameter("AlHouraniChannel", fld, getattr(self, fld), positive=True)
        for fld in ("eta_los_db", "eta_nlos_db"):
            check_parameter("AlHouraniChannel", fld, getattr(self, fld), positive=False)
        object.__setattr__(self, "_fspl_offset_db",
                           20.0 * math.log10(self.carrier_hz) + _FSPL_CONSTANT_DB)
        object.__setattr__(self, "_ln_a", math.log(self.a))
        constants = np.array([self.b, self.a, self._ln_a, self._fspl_offset_db, self.eta_los_db,
                              self.eta_nlos_db,
                              (self.eta_los_db - self.eta_nlos_db) * self.b * (180.0 / math.pi)])
        constants.flags.writeable = False
        object.__setattr__(self, "_kernel", constants)

    @classmethod
    def from_environment(cls, name: str, carrier_hz: float) -> AlHouraniChannel:
        """Channel with the parameters of a preset of :data:`ENVIRONMENT_PRESETS`.

        Parameters
        ----------
        name : str
            ``"suburban"``, ``"urban"``, ``"dense-urban"`` or ``"highrise"``.
        carrier_hz : float
            Carrier frequency [Hz].

        Raises
        ------
        ArgumentError
            For an unknown environment name (field ``environment``; the
            message lists the valid ones).
        """
        if name not in ENVIRONMENT_PRESETS:
            raise choice_error(ArgumentError, "environment", name, ENVIRONMENT_PRESETS,
                               "al-hourani environment")
        a, b, eta_los_db, eta_nlos_db = ENVIRONMENT_PRESETS[name]
        return cls(carrier_hz, a, b, eta_los_db, eta_nlos_db)

    def los_probability_plane(self, horizontal_m: ArrayLike, offset_m: ArrayLike,
                              height_m: ArrayLike = 0.0) -> FloatArray:
        """LoS probability ``Pr_L`` [-] at horizontal distance and height offset [m]."""
        return _los_logistic(plane_elevation_deg(horizontal_m, offset_m), self.a, self.b)

    def _fspl_plane_db(self, horizontal_m: ArrayLike, offset_m: ArrayLike) -> Any:
        return free_space_pathloss_db(np.hypot(horizontal_m, offset_m), self.carrier_hz)

    def pathloss_los_plane_db(self, horizontal_m: ArrayLike, offset_m: ArrayLike,
                              height_m: ArrayLike = 0.0) -> FloatArray:
        """LoS pathloss ``PL_L = FSPL(d) + eta_LoS`` [dB]."""
        return np.asarray(self._fspl_plane_db(horizontal_m, offset_m) + self.eta_los_db)

    def pathloss_nlos_plane_db(self, horizontal_m: ArrayLike, offset_m: ArrayLike,
                               height_m: ArrayLike = 0.0) -> FloatArray:
        """NLoS pathloss ``PL_N = FSPL(d) + eta_NLoS`` [dB]."""
        return np.asarray(self._fspl_plane_db(horizontal_m, offset_m) + self.eta_nlos_db)

    def mean_pathloss_plane_db(self, horizontal_m: ArrayLike, offset_m: ArrayLike,
                               height_m: ArrayLike = 0.0) -> FloatArray:
        """Mean pathloss ``PL_a = Pr_L PL_L + (1 - Pr_L) PL_N`` [dB] (eq. (5) of [1]).

        Arguments as in :meth:`PlaneChannel.mean_pathloss_plane_db`; the
        height is unused.
        """
        fspl = self._fspl_plane_db(horizontal_m, offset_m)
        p = self.los_probability_plane(horizontal_m, offset_m)
        return np.asarray(los_weighted_pathloss_db(p, fspl + self.eta_los_db,
                                                   fspl + self.eta_nlos_db))

    def mean_pathloss_plane_db_scalar(self, horizontal_m: float, offset_m: float,
                                      height_m: float = 0.0) -> float:
        """Scalar twin of :meth:`mean_pathloss_plane_db` on floats [dB] (the compiled kernel).

        :func:`al_hourani_mean_pathloss_plane_gradient`'s pathloss: the same
        operations as the vector path (:func:`free_space_pathloss_db`, the
        logistic of :func:`al_hourani_los_probability` and eq. (5)); a test
        checks that the two agree.
        """
        return float(al_hourani_mean_pathloss_plane_gradient(
            self._kernel, float(horizontal_m), float(offset_m))[0])

    def kernel_parameters(self) -> tuple[int, FloatArray]:
        """``(kind, constants)`` of the compiled pathloss (:func:`plane_pathloss_kernel`)."""
        return AL_HOURANI_KERNEL, self._kernel

    def mean_pathloss_plane_gradient(self, horizontal_m: ArrayLike, offset_m: ArrayLike,
                                     height_m: ArrayLike = 0.0
                                     ) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Mean pathloss [dB] (:meth:`mean_pathloss_plane_db`) and its gradient [dB/m].

        With ``rho^2 = r^2 + dz^2``, ``PL = FSPL + eta_NLoS + Pr_L (eta_LoS - eta_NLoS)``
        and the elevation ``phi = atan2(dz, r)`` [deg]::

            dPL/dr  = (20 / ln 10 * r  - k dz) / rho^2
            dPL/ddz = (20 / ln 10 * dz + k r ) / rho^2
            k = (eta_LoS - eta_NLoS) * b * 180 / pi * Pr_L (1 - Pr_L)

        (the logistic's derivative is ``Pr_L (1 - Pr_L)``, and ``d phi / dr =
        -dz / rho^2``, ``d phi / ddz = r / rho^2`` in radians). Returns
        ``(PL, dPL/dr, dPL/ddz)``, broadcast shape of the inputs.
        """
        r = np.asarray(horizontal_m, dtype=float)
        dz = np.asarray(offset_m, dtype=float)
        fspl = self._fspl_plane_db(r, dz)
        p = self.los_probability_plane(r, dz)
        pl = np.asarray(los_weighted_pathloss_db(p, fspl + self.eta_los_db,
                                                 fspl + self.eta_nlos_db))
        k = (self.eta_los_db - self.eta_nlos_db) * self.b * (180.0 / math.pi) * (p * (1.0 - p))
        inv = 1.0 / (r * r + dz * dz)
        return pl, (_FSPL_SLOPE_DB * r - k * dz) * inv, (_FSPL_SLOPE_DB * dz + k * r) * inv

    def mean_pathloss_plane_gradient_scalar(self, horizontal_m: float, offset_m: float,
                                            height_m: float = 0.0
                                            ) -> tuple[float, float, float]:
        """Scalar twin of :meth:`mean_pathloss_plane_gradient` (the compiled kernel).

        :func:`al_hourani_mean_pathloss_plane_gradient`: the pathloss is
        :meth:`mean_pathloss_plane_db_scalar`'s, and the gradient the formula
        of the vector method.
        """
        pl, d_r, d_dz = al_hourani_mean_pathloss_plane_gradient(
            self._kernel, float(horizontal_m), float(offset_m))
        return float(pl), float(d_r), float(d_dz)

    def mean_pathloss_plane_gradient_function_scalar(
            self) -> Callable[[float, float, float], tuple[float, float, float]]:
        """:meth:`mean_pathloss_plane_gradient_scalar` as a function of the point."""
        return self.mean_pathloss_plane_gradient_scalar

    def validate(self, uav_m: ArrayLike, bs_m: ArrayLike) -> None:
        """Check that every position is in the validity range (``d > 0``).

        Raises
        ------
        ChannelRangeError
            Naming the first offending distance.
        """
        d = np.atleast_1d(np.asarray(distance_m(uav_m, bs_m), dtype=float))
        bad = ~(np.isfinite(d) & (d > 0.0))
        if np.any(bad):
            value = float(d[bad][0])
            raise ChannelRangeError(self.name, "distance_m", value, "0 m < distance_m")

    def valid_range_text(self) -> str:
        """Validity range in words."""
        return (
            "al-hourani: UAV-BS distance > 0 m; fitted for elevations in (0, 90] deg, "
            "negative elevations (UAV below the antenna) are extrapolated"
        )


# ---------------------------------------------------------------------------
# Interface and factory
# ---------------------------------------------------------------------------


class ChannelModel(Protocol):
    """Interface shared by :class:`AlHouraniChannel` and :class:`Tr36777Channel`.

    The position methods take UAV positions ``uav_m`` of shape ``(..., 3)``
    [m] and the BS antenna position ``bs_m`` of shape ``(3,)`` [m], and
    return an array of shape ``(...)``. The plane methods take the
    horizontal distance to the antenna, the height offset ``z - H`` and the
    UAV height ``z`` [m] (broadcast together); the ``_scalar`` method takes
    and returns Python floats.
    """

    @property
    def name(self) -> str: ...

    def los_probability(self, uav_m: ArrayLike, bs_m: ArrayLike) -> Any: ...

    def pathloss_los_db(self, uav_m: ArrayLike, bs_m: ArrayLike) -> Any: ...

    def pathloss_nlos_db(self, uav_m: ArrayLike, bs_m: ArrayLike) -> Any: ...

    def mean_pathloss_db(self, uav_m: ArrayLike, bs_m: ArrayLike) -> Any: ...

    def mean_pathloss_plane_db(self, horizontal_m: ArrayLike, offset_m: ArrayLike,
                               height_m: ArrayLike) -> FloatArray: ...

    def mean_pathloss_plane_db_scalar(self, horizontal_m: float, offset_m: float,
                                      height_m: float) -> float: ...

    def validate(self, uav_m: ArrayLike, bs_m: ArrayLike) -> None: ...

    def valid_range_text(self) -> str: ...


def make_channel(
    model: str,
    carrier_hz: float,
    a: float | None = None,
    b: float | None = None,
    eta_los_db: float | None = None,
    eta_nlos_db: float | None = None,
    environment: str = "custom",
) -> AlHouraniChannel | Tr36777Channel:
    """Build a channel model by name.

    Parameters
    ----------
    model : str
        One of :data:`MODEL_NAMES`: ``"al-hourani"``, ``"3gpp-uma-av"``,
        ``"3gpp-umi-av"``, ``"3gpp-rma-av"``.
    carrier_hz : float
        Carrier frequency [Hz].
    a, b : float, optional
        Al-Hourani environment parameters [-]; required with
        ``environment="custom"``.
    eta_los_db, eta_nlos_db : float, optional
        Al-Hourani excess losses [dB]; required with ``environment="custom"``.
    environment : str
        One of :data:`ENVIRONMENT_NAMES`. For ``al-hourani``, a preset name
        replaces ``a``, ``b``, ``eta_los_db`` and ``eta_nlos_db`` by the
        values of :data:`ENVIRONMENT_PRESETS` (given values are ignored).

    Returns
    -------
    AlHouraniChannel or Tr36777Channel

    Raises
    ------
    ArgumentError
        For an unknown model or environment name (field ``model`` or
        ``environment``; the message lists the valid names), or a missing
        Al-Hourani parameter with ``environment="custom"``.

    Notes
    -----
    The 3GPP models have no free parameters: ``a``, ``b``, ``eta_*`` and
    ``environment`` are ignored for them (a scenario file always carries
    the Al-Hourani fields, with defaults).
    """
    if model not in MODEL_NAMES:
        raise choice_error(ArgumentError, "model", model, MODEL_NAMES, "channel model")
    if environment not in ENVIRONMENT_NAMES:
        raise choice_error(ArgumentError, "environment", environment, ENVIRONMENT_NAMES,
                           "channel environment")
    if model != "al-hourani":
        return Tr36777Channel(carrier_hz, model.removeprefix("3gpp-"))
    if environment != "custom":
        return AlHouraniChannel.from_environment(environment, carrier_hz)
    if a is None or b is None or eta_los_db is None or eta_nlos_db is None:
        given = {"a": a, "b": b, "eta_los_db": eta_los_db, "eta_nlos_db": eta_nlos_db}
        missing = ", ".join(k for k, v in given.items() if v is None)
        raise ArgumentError("environment", environment,
                            f"an al-hourani channel with environment 'custom' needs {missing}")
    return AlHouraniChannel(carrier_hz, a, b, eta_los_db, eta_nlos_db)


__all__ = [
    "AL_HOURANI_KERNEL",
    "ENVIRONMENT_NAMES",
    "ENVIRONMENT_PRESETS",
    "MODEL_NAMES",
    "SPEED_OF_LIGHT_MPS",
    "TR36777_KERNEL",
    "TR36777_VARIANTS",
    "AlHouraniChannel",
    "ChannelModel",
    "ChannelRangeError",
    "Tr36777Channel",
    "al_hourani_los_probability",
    "al_hourani_mean_pathloss_plane_gradient",
    "distance_m",
    "elevation_deg",
    "free_space_pathloss_db",
    "horizontal_distance_m",
    "make_channel",
    "mean_pathloss_floor_kernel",
    "mean_pathloss_kernel",
    "plane_pathloss_kernel",
]

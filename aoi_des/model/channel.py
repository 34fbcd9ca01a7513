"""Air-to-ground channel of the UAV-BS uplink (Section II-C of the paper).

Two pathloss models share one interface (:class:`ChannelModel`):

* :class:`AlHouraniChannel`, the model used by the paper (Al-Hourani et al.
  2014): LoS probability as a logistic function of the elevation angle, and
  free-space pathloss plus a mean excess loss ``eta`` for LoS and NLoS links;
* :class:`Tr36777Channel`, the 3GPP TR 36.777 (Release 15) aerial-UE models
  UMa-AV, UMi-AV and RMa-AV of Annex B (Tables B-1 and B-2), offered as an
  alternative standardised channel.

Both combine LoS and NLoS pathloss into the mean pathloss of eq. (5) of the
paper, an average *in dB* weighted by the LoS probability. The radio functions
at the bottom (:func:`received_power_dbm`, :func:`snr_db`, :func:`rate_bps`,
:func:`bits_per_slot`) turn a pathloss into received power (eq. (6)), SNR and
rate (eq. (7)).

Positions are arrays of shape ``(..., 3)`` in metres, ``z`` being the height
above ground; every function broadcasts over the leading axes and returns an
array of shape ``(...)`` (a numpy scalar for a single position).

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
import numbers
from dataclasses import dataclass
from typing import Any, ClassVar, Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from aoi_des.errors import AoiDesError

FloatArray = NDArray[np.float64]

SPEED_OF_LIGHT_MPS = 299_792_458.0
"""Speed of light in vacuum ``c`` [m/s] (exact, SI)."""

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

MODEL_NAMES = ("al-hourani", "3gpp-uma-av", "3gpp-umi-av", "3gpp-rma-av")
"""Channel model names accepted by :func:`make_channel`."""

ENVIRONMENT_NAMES = ("custom", *ENVIRONMENT_PRESETS)
"""Environment names accepted by :func:`make_channel` (``custom`` = explicit a, b, eta)."""

TR36777_VARIANTS = ("uma-av", "umi-av", "rma-av")
"""Scenarios of 3GPP TR 36.777 Annex B accepted by :class:`Tr36777Channel`."""


class ChannelRangeError(AoiDesError, ValueError):
    """A position lies outside the validity range of a channel model.

    The message is one line naming the model, the quantity, its value and the
    valid range, e.g. ``"3gpp-uma-av channel: h_UT = 20 m is outside the valid
    range 22.5 m < h_UT <= 300 m"``.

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
        self.model = model
        self.quantity = quantity
        self.value = value
        self.valid_range = valid_range
        super().__init__(
            f"{model} channel: {quantity} = {value:.6g} {unit} is outside the valid range "
            f"{valid_range}"
        )


def _scalar_or_array(x: Any) -> Any:
    # numpy convention: a scalar for 0-d results, an ndarray otherwise.
    return np.asarray(x, dtype=float)[()]


def _offsets(uav_m: ArrayLike, bs_m: ArrayLike) -> FloatArray:
    uav = np.asarray(uav_m, dtype=float)
    bs = np.asarray(bs_m, dtype=float)
    if uav.ndim == 0 or uav.shape[-1] != 3:
        raise ValueError(f"uav_m must have shape (..., 3), got {uav.shape}")
    if bs.ndim == 0 or bs.shape[-1] != 3:
        raise ValueError(f"bs_m must have shape (..., 3), got {bs.shape}")
    return np.asarray(uav - bs, dtype=float)


# ---------------------------------------------------------------------------
# Geometry
# ---------------------------------------------------------------------------


def distance_m(uav_m: ArrayLike, bs_m: ArrayLike) -> Any:
    """3-D distance ``d_{UAV,BS}`` between the UAV and the BS antenna.

    Parameters
    ----------
    uav_m : array_like, shape (..., 3)
        UAV positions [m].
    bs_m : array_like, shape (..., 3)
        BS antenna position(s) [m], broadcast against ``uav_m``.

    Returns
    -------
    numpy.ndarray, shape (...)
        Distance [m].

    References
    ----------
    Section II-C of [1]: ``d_{UAV,BS}(t)``.
    """
    dx = _offsets(uav_m, bs_m)
    return _scalar_or_array(np.hypot(np.hypot(dx[..., 0], dx[..., 1]), dx[..., 2]))


def horizontal_distance_m(uav_m: ArrayLike, bs_m: ArrayLike) -> Any:
    """Horizontal (ground-projected) distance between the UAV and the BS.

    This is ``d_2D`` of 3GPP TR 36.777 [4].

    Parameters
    ----------
    uav_m : array_like, shape (..., 3)
        UAV positions [m].
    bs_m : array_like, shape (..., 3)
        BS antenna position(s) [m].

    Returns
    -------
    numpy.ndarray, shape (...)
        Horizontal distance [m].
    """
    dx = _offsets(uav_m, bs_m)
    return _scalar_or_array(np.hypot(dx[..., 0], dx[..., 1]))


def elevation_deg(uav_m: ArrayLike, bs_m: ArrayLike) -> Any:
    """Elevation angle of the UAV seen from the BS antenna, in degrees.

    ``phi = asin((z_uav - z_bs) / d)``, negative when the UAV is below the
    antenna.

    Parameters
    ----------
    uav_m : array_like, shape (..., 3)
        UAV positions [m].
    bs_m : array_like, shape (..., 3)
        BS antenna position(s) [m].

    Returns
    -------
    numpy.ndarray, shape (...)
        Elevation angle [deg] in ``[-90, 90]``; 0 where the UAV is at the
        antenna (``d = 0``, where the angle is undefined).

    Notes
    -----
    Computed as ``atan2(z_uav - z_bs, d_2D)``, which equals the ``asin`` form
    of the paper for ``d > 0`` and stays accurate near +-90 deg, where
    ``asin`` amplifies the rounding of ``(z - H) / d``.

    References
    ----------
    Section II-C of [1]: ``phi(t) = sin^-1((z(t) - H) / d_{UAV,BS}(t))``.
    """
    dx = _offsets(uav_m, bs_m)
    horizontal = np.hypot(dx[..., 0], dx[..., 1])
    return _scalar_or_array(np.degrees(np.arctan2(dx[..., 2], horizontal)))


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
    f = np.asarray(carrier_hz, dtype=float)
    l_fs = 20.0 * np.log10(f) + 20.0 * math.log10(4.0 * math.pi / SPEED_OF_LIGHT_MPS)
    return _scalar_or_array(20.0 * np.log10(d) + l_fs)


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
    ValueError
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
    if not (np.all(np.isfinite(a_)) and np.all(a_ > 0.0)):
        raise ValueError(f"al-hourani parameter a must be a positive finite number, got {a!r}")
    if not (np.all(np.isfinite(b_)) and np.all(b_ > 0.0)):
        raise ValueError(f"al-hourani parameter b must be a positive finite number, got {b!r}")
    phi = np.asarray(elevation_deg, dtype=float)
    return _scalar_or_array(_logistic(b_ * (phi - a_) - np.log(a_)))


def _mean_pathloss_db(p_los: ArrayLike, pl_los_db: ArrayLike, pl_nlos_db: ArrayLike) -> Any:
    # Eq. (5) of [1] averages the dB values, not the linear powers (which
    # would give a lower, LoS-dominated loss); we follow the paper.
    p = np.asarray(p_los, dtype=float)
    return _scalar_or_array(p * np.asarray(pl_los_db) + (1.0 - p) * np.asarray(pl_nlos_db))


def _check_number(owner: str, field_name: str, value: Any, positive: bool) -> None:
    ok = isinstance(value, numbers.Real) and not isinstance(value, bool)
    v = float(value) if ok else math.nan
    if not math.isfinite(v) or (positive and v <= 0.0):
        kind = "a positive finite" if positive else "a finite"
        raise ValueError(f"{owner}: {field_name} must be {kind} number, got {value!r}")


class ChannelModel(Protocol):
    """Interface shared by :class:`AlHouraniChannel` and :class:`Tr36777Channel`.

    Every method takes UAV positions ``uav_m`` of shape ``(..., 3)`` [m] and
    the BS antenna position ``bs_m`` of shape ``(3,)`` [m], and returns an
    array of shape ``(...)``.
    """

    @property
    def name(self) -> str: ...

    def los_probability(self, uav_m: ArrayLike, bs_m: ArrayLike) -> Any: ...

    def pathloss_los_db(self, uav_m: ArrayLike, bs_m: ArrayLike) -> Any: ...

    def pathloss_nlos_db(self, uav_m: ArrayLike, bs_m: ArrayLike) -> Any: ...

    def mean_pathloss_db(self, uav_m: ArrayLike, bs_m: ArrayLike) -> Any: ...

    def validate(self, uav_m: ArrayLike, bs_m: ArrayLike) -> None: ...

    def valid_range_text(self) -> str: ...


@dataclass(frozen=True)
class AlHouraniChannel:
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
    extrapolation that gives a low LoS probability.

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

    def __post_init__(self) -> None:
        for fld in ("carrier_hz", "a", "b"):
            _check_number("AlHouraniChannel", fld, getattr(self, fld), positive=True)
        for fld in ("eta_los_db", "eta_nlos_db"):
            _check_number("AlHouraniChannel", fld, getattr(self, fld), positive=False)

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
        ValueError
            For an unknown environment name (the message lists the valid ones).
        """
        if name not in ENVIRONMENT_PRESETS:
            raise ValueError(
                f"unknown al-hourani environment {name!r}; valid environments: "
                f"{', '.join(ENVIRONMENT_PRESETS)}"
            )
        a, b, eta_los_db, eta_nlos_db = ENVIRONMENT_PRESETS[name]
        return cls(carrier_hz, a, b, eta_los_db, eta_nlos_db)

    def los_probability(self, uav_m: ArrayLike, bs_m: ArrayLike) -> Any:
        """LoS probability ``Pr_L`` [-] (Section II-C of [1]), shape ``(...)``."""
        return al_hourani_los_probability(elevation_deg(uav_m, bs_m), self.a, self.b)

    def pathloss_los_db(self, uav_m: ArrayLike, bs_m: ArrayLike) -> Any:
        """LoS pathloss ``PL_L = FSPL(d) + eta_LoS`` [dB], shape ``(...)``."""
        return free_space_pathloss_db(distance_m(uav_m, bs_m), self.carrier_hz) + self.eta_los_db

    def pathloss_nlos_db(self, uav_m: ArrayLike, bs_m: ArrayLike) -> Any:
        """NLoS pathloss ``PL_N = FSPL(d) + eta_NLoS`` [dB], shape ``(...)``."""
        return free_space_pathloss_db(distance_m(uav_m, bs_m), self.carrier_hz) + self.eta_nlos_db

    def mean_pathloss_db(self, uav_m: ArrayLike, bs_m: ArrayLike) -> Any:
        """Mean pathloss ``PL_a = Pr_L PL_L + (1 - Pr_L) PL_N`` [dB] (eq. (5) of [1])."""
        fspl = free_space_pathloss_db(distance_m(uav_m, bs_m), self.carrier_hz)
        p = self.los_probability(uav_m, bs_m)
        return _mean_pathloss_db(p, fspl + self.eta_los_db, fspl + self.eta_nlos_db)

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
# 3GPP TR 36.777 Annex B (aerial UEs)
# ---------------------------------------------------------------------------


def _log10_height(height_m: FloatArray, low_m: float, high_m: float) -> FloatArray:
    # The height-dependent coefficients of Tables B-1/B-2 are evaluated at the
    # height clamped to the row's applicability interval: outside it the
    # table gives no aerial formula (the terrestrial TR 38.901 rows apply
    # below, nothing above 300 m), and the clamp keeps the link computation
    # finite and continuous there. validate() rejects such heights.
    return np.asarray(np.log10(np.clip(height_m, low_m, high_m)), dtype=float)


def _tr36777_los_shape(d_2d_m: FloatArray, d1_m: FloatArray, p1_m: FloatArray) -> FloatArray:
    # Table B-1: 1 for d_2D <= d1, else d1/d_2D + exp(-d_2D/p1) (1 - d1/d_2D).
    # The second branch equals 1 at d_2D = d1, so evaluating it at
    # max(d_2D, d1) gives both branches without a division by zero.
    d = np.maximum(d_2d_m, d1_m)
    ratio = d1_m / d
    return np.asarray(ratio + np.exp(-d / p1_m) * (1.0 - ratio), dtype=float)


@dataclass(frozen=True)
class _Tr36777Range:
    h_min_m: float  # exclusive
    h_max_m: float  # inclusive
    d_2d_max_m: float  # inclusive


_TR36777_RANGES = {
    "uma-av": _Tr36777Range(22.5, 300.0, 4000.0),
    "umi-av": _Tr36777Range(22.5, 300.0, 4000.0),
    "rma-av": _Tr36777Range(10.0, 300.0, 10000.0),
}


@dataclass(frozen=True)
class Tr36777Channel:
    """3GPP TR 36.777 (Release 15) aerial-UE channel, Annex B.

    ``h_UT`` is the UAV height above ground (``z`` of ``uav_m``), ``d_2D``
    the horizontal and ``d_3D`` the 3-D distance to the BS antenna [m], and
    ``f_c`` the carrier in GHz. LoS probability (Table B-1), with
    ``P(d_2D) = 1`` for ``d_2D <= d1`` and
    ``d1/d_2D + exp(-d_2D/p1) (1 - d1/d_2D)`` beyond:

    * UMa-AV, 22.5 m < h_UT <= 100 m: ``p1 = 4300 log10(h_UT) - 3800``,
      ``d1 = max(460 log10(h_UT) - 700, 18)``; 100 m < h_UT <= 300 m: 1.
    * UMi-AV, 22.5 m < h_UT <= 300 m: ``p1 = 233.98 log10(h_UT) - 0.95``,
      ``d1 = max(294.05 log10(h_UT) - 432.94, 18)``.
    * RMa-AV, 10 m < h_UT <= 40 m: ``p1 = max(15021 log10(h_UT) - 16053, 1000)``,
      ``d1 = max(1350.8 log10(h_UT) - 1602, 18)``; 40 m < h_UT <= 300 m: 1.

    Pathloss [dB] (Table B-2):

    * UMa-AV LoS (22.5 m < h_UT <= 300 m, d_2D <= 4 km):
      ``28.0 + 22 log10(d_3D) + 20 log10(f_c)``;
      NLoS (10 m < h_UT <= 100 m, d_2D <= 4 km):
      ``-17.5 + (46 - 7 log10(h_UT)) log10(d_3D) + 20 log10(40 pi f_c / 3)``.
    * UMi-AV LoS (22.5 m < h_UT <= 300 m, d_2D <= 4 km):
      ``max(PL_FS, 30.9 + (22.25 - 0.5 log10(h_UT)) log10(d_3D) + 20 log10(f_c))``
      with the free-space loss ``PL_FS = 20 log10(40 pi d_3D f_c / 3)``;
      NLoS: ``max(PL_LoS, 32.4 + (43.2 - 7.6 log10(h_UT)) log10(d_3D) + 20 log10(f_c))``.
    * RMa-AV LoS (10 m < h_UT <= 300 m, d_2D <= 10 km):
      ``max(23.9 - 1.8 log10(h_UT), 20) log10(d_3D) + 20 log10(40 pi f_c / 3)``;
      NLoS: ``max(PL_LoS, -12 + (35 - 5.3 log10(h_UT)) log10(d_3D)
      + 20 log10(40 pi f_c / 3))``.

    Parameters
    ----------
    carrier_hz : float
        Carrier frequency [Hz] (``f_c = carrier_hz / 1e9`` in the formulas).
    variant : str
        ``"uma-av"``, ``"umi-av"`` or ``"rma-av"``.

    Notes
    -----
    Validity ranges, checked by :meth:`validate` (which the pathloss methods
    do not call):

    * UMa-AV, UMi-AV: 22.5 m < h_UT <= 300 m and d_2D <= 4 km;
    * RMa-AV: 10 m < h_UT <= 300 m and d_2D <= 10 km;
    * all: d_3D > 0 (the formulas take ``log10(d_3D)``).

    Below these heights TR 36.777 refers to the terrestrial models of TR
    38.901, which are not implemented. Outside an applicability interval the
    height-dependent coefficients are evaluated at ``h_UT`` clamped to it. In
    particular UMa-AV NLoS is defined only up to 100 m: above, the NLoS
    pathloss is evaluated at ``h_UT = 100 m``, which does not affect the mean
    pathloss since ``P_LoS = 1`` there. UMa-AV NLoS is *not* floored at the
    LoS pathloss (unlike UMi-AV and RMa-AV), as in the table.

    Table B-1 was derived for BS antenna heights of 25 m (UMa-AV), 10 m
    (UMi-AV) and 35 m (RMa-AV); other BS heights are accepted. The free-space
    terms use the TR's ``40 pi / 3`` (``c = 3e8 m/s``) rather than the exact
    ``c``, a 0.006 dB difference. The TR does not define a mean pathloss;
    :meth:`mean_pathloss_db` uses eq. (5) of [1] for comparability with the
    paper's model.

    References
    ----------
    [4], Table B-1 and Table B-2; eq. (5) of [1].
    """

    carrier_hz: float
    variant: str

    def __post_init__(self) -> None:
        _check_number("Tr36777Channel", "carrier_hz", self.carrier_hz, positive=True)
        if self.variant not in TR36777_VARIANTS:
            raise ValueError(
                f"unknown TR 36.777 variant {self.variant!r}; valid variants: "
                f"{', '.join(TR36777_VARIANTS)}"
            )

    @property
    def name(self) -> str:
        """Model name as in :func:`make_channel`, e.g. ``"3gpp-uma-av"``."""
        return f"3gpp-{self.variant}"

    @property
    def _fc_ghz(self) -> float:
        return self.carrier_hz / 1e9

    def _geometry(self, uav_m: ArrayLike, bs_m: ArrayLike) -> tuple[FloatArray, ...]:
        dx = _offsets(uav_m, bs_m)
        h_ut = np.asarray(np.asarray(uav_m, dtype=float)[..., 2], dtype=float)
        h_ut = np.broadcast_to(h_ut, dx.shape[:-1])
        d_2d = np.hypot(dx[..., 0], dx[..., 1])
        d_3d = np.hypot(d_2d, dx[..., 2])
        return h_ut, d_2d, d_3d

    def _los_probability(self, h_ut: FloatArray, d_2d: FloatArray) -> FloatArray:
        if self.variant == "uma-av":
            lh = _log10_height(h_ut, 22.5, 100.0)
            p1 = 4300.0 * lh - 3800.0
            d1 = np.maximum(460.0 * lh - 700.0, 18.0)
            p = _tr36777_los_shape(d_2d, d1, p1)
            return np.asarray(np.where(h_ut > 100.0, 1.0, p), dtype=float)
        if self.variant == "umi-av":
            lh = _log10_height(h_ut, 22.5, 300.0)
            p1 = 233.98 * lh - 0.95
            d1 = np.maximum(294.05 * lh - 432.94, 18.0)
            return _tr36777_los_shape(d_2d, d1, p1)
        lh = _log10_height(h_ut, 10.0, 40.0)  # rma-av
        p1 = np.maximum(15021.0 * lh - 16053.0, 1000.0)
        d1 = np.maximum(1350.8 * lh - 1602.0, 18.0)
        p = _tr36777_los_shape(d_2d, d1, p1)
        return np.asarray(np.where(h_ut > 40.0, 1.0, p), dtype=float)

    def _pathloss_los(self, h_ut: FloatArray, d_3d: FloatArray) -> FloatArray:
        fc = self._fc_ghz
        ld = np.log10(d_3d)
        if self.variant == "uma-av":
            # Note 1 of Table B-2: no breakpoint for aerial UEs up to 4 km.
            return np.asarray(28.0 + 22.0 * ld + 20.0 * math.log10(fc), dtype=float)
        if self.variant == "umi-av":
            lh = _log10_height(h_ut, 22.5, 300.0)
            pl_fs = 20.0 * np.log10(40.0 * math.pi * d_3d * fc / 3.0)
            pl = 30.9 + (22.25 - 0.5 * lh) * ld + 20.0 * math.log10(fc)
            return np.asarray(np.maximum(pl_fs, pl), dtype=float)
        lh = _log10_height(h_ut, 10.0, 300.0)  # rma-av
        slope = np.maximum(23.9 - 1.8 * lh, 20.0)
        return np.asarray(slope * ld + 20.0 * math.log10(40.0 * math.pi * fc / 3.0), dtype=float)

    def _pathloss_nlos(self, h_ut: FloatArray, d_3d: FloatArray) -> FloatArray:
        fc = self._fc_ghz
        ld = np.log10(d_3d)
        if self.variant == "uma-av":
            lh = _log10_height(h_ut, 10.0, 100.0)
            return np.asarray(
                -17.5 + (46.0 - 7.0 * lh) * ld + 20.0 * math.log10(40.0 * math.pi * fc / 3.0),
                dtype=float,
            )
        pl_los = self._pathloss_los(h_ut, d_3d)
        if self.variant == "umi-av":
            lh = _log10_height(h_ut, 22.5, 300.0)
            pl = 32.4 + (43.2 - 7.6 * lh) * ld + 20.0 * math.log10(fc)
            return np.asarray(np.maximum(pl_los, pl), dtype=float)
        lh = _log10_height(h_ut, 10.0, 300.0)  # rma-av
        pl = -12.0 + (35.0 - 5.3 * lh) * ld + 20.0 * math.log10(40.0 * math.pi * fc / 3.0)
        return np.asarray(np.maximum(pl_los, pl), dtype=float)

    def los_probability(self, uav_m: ArrayLike, bs_m: ArrayLike) -> Any:
        """LoS probability [-] of Table B-1 of [4], shape ``(...)``."""
        h_ut, d_2d, _ = self._geometry(uav_m, bs_m)
        return _scalar_or_array(self._los_probability(h_ut, d_2d))

    def pathloss_los_db(self, uav_m: ArrayLike, bs_m: ArrayLike) -> Any:
        """LoS pathloss [dB] of Table B-2 of [4], shape ``(...)``."""
        h_ut, _, d_3d = self._geometry(uav_m, bs_m)
        return _scalar_or_array(self._pathloss_los(h_ut, d_3d))

    def pathloss_nlos_db(self, uav_m: ArrayLike, bs_m: ArrayLike) -> Any:
        """NLoS pathloss [dB] of Table B-2 of [4], shape ``(...)``.

        For UMa-AV above 100 m (outside the NLoS row) it is evaluated at
        ``h_UT = 100 m``; ``P_LoS = 1`` there, so the mean pathloss ignores it.
        """
        h_ut, _, d_3d = self._geometry(uav_m, bs_m)
        return _scalar_or_array(self._pathloss_nlos(h_ut, d_3d))

    def mean_pathloss_db(self, uav_m: ArrayLike, bs_m: ArrayLike) -> Any:
        """Mean pathloss ``P_LoS PL_LoS + (1 - P_LoS) PL_NLoS`` [dB] (eq. (5) of [1])."""
        h_ut, d_2d, d_3d = self._geometry(uav_m, bs_m)
        return _mean_pathloss_db(
            self._los_probability(h_ut, d_2d),
            self._pathloss_los(h_ut, d_3d),
            self._pathloss_nlos(h_ut, d_3d),
        )

    def validate(self, uav_m: ArrayLike, bs_m: ArrayLike) -> None:
        """Check that every position is in the validity range of the variant.

        Raises
        ------
        ChannelRangeError
            Naming the first offending quantity (``h_UT``, then ``d_2D``,
            then ``d_3D``) and its value.
        """
        rng = _TR36777_RANGES[self.variant]
        h_ut, d_2d, d_3d = (np.atleast_1d(x) for x in self._geometry(uav_m, bs_m))
        bad_h = ~(np.isfinite(h_ut) & (h_ut > rng.h_min_m) & (h_ut <= rng.h_max_m))
        if np.any(bad_h):
            raise ChannelRangeError(
                self.name,
                "h_UT",
                float(h_ut[bad_h][0]),
                f"{rng.h_min_m:g} m < h_UT <= {rng.h_max_m:g} m",
            )
        bad_d2 = ~(np.isfinite(d_2d) & (d_2d <= rng.d_2d_max_m))
        if np.any(bad_d2):
            raise ChannelRangeError(
                self.name, "d_2D", float(d_2d[bad_d2][0]), f"d_2D <= {rng.d_2d_max_m:g} m"
            )
        bad_d3 = ~(d_3d > 0.0)
        if np.any(bad_d3):
            raise ChannelRangeError(self.name, "d_3D", float(d_3d[bad_d3][0]), "0 m < d_3D")

    def valid_range_text(self) -> str:
        """Validity range in words."""
        rng = _TR36777_RANGES[self.variant]
        return (
            f"{self.name}: UAV height {rng.h_min_m:g} m < h_UT <= {rng.h_max_m:g} m, "
            f"horizontal distance d_2D <= {rng.d_2d_max_m / 1000:g} km, d_3D > 0 m "
            f"(3GPP TR 36.777 Tables B-1, B-2)"
        )


# ---------------------------------------------------------------------------
# Factory
# ---------------------------------------------------------------------------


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
    ValueError
        For an unknown model or environment name (the message lists the valid
        names), or a missing Al-Hourani parameter with ``environment="custom"``.

    Notes
    -----
    The 3GPP models have no free parameters: ``a``, ``b``, ``eta_*`` and
    ``environment`` are ignored for them (a scenario file always carries
    the Al-Hourani fields, with defaults).
    """
    if model not in MODEL_NAMES:
        raise ValueError(f"unknown channel model {model!r}; valid models: {', '.join(MODEL_NAMES)}")
    if environment not in ENVIRONMENT_NAMES:
        raise ValueError(
            f"unknown channel environment {environment!r}; valid environments: "
            f"{', '.join(ENVIRONMENT_NAMES)}"
        )
    if model != "al-hourani":
        return Tr36777Channel(carrier_hz, model.removeprefix("3gpp-"))
    if environment != "custom":
        return AlHouraniChannel.from_environment(environment, carrier_hz)
    given = {"a": a, "b": b, "eta_los_db": eta_los_db, "eta_nlos_db": eta_nlos_db}
    missing = [k for k, v in given.items() if v is None]
    if missing:
        raise ValueError(f"al-hourani channel with environment 'custom' needs {', '.join(missing)}")
    assert a is not None and b is not None  # for mypy; checked above
    assert eta_los_db is not None and eta_nlos_db is not None
    return AlHouraniChannel(carrier_hz, a, b, eta_los_db, eta_nlos_db)


# ---------------------------------------------------------------------------
# Radio: received power, SNR, rate (eqs. (6)-(9))
# ---------------------------------------------------------------------------


def db_to_linear(value_db: ArrayLike) -> Any:
    """``10 ** (value_db / 10)``: a power ratio [dB] to linear [-]."""
    return _scalar_or_array(np.power(10.0, np.asarray(value_db, dtype=float) / 10.0))


def linear_to_db(value_linear: ArrayLike) -> Any:
    """``10 log10(value_linear)``: a linear power ratio [-] to dB."""
    return _scalar_or_array(10.0 * np.log10(np.asarray(value_linear, dtype=float)))


def received_power_dbm(tx_power_dbm: ArrayLike, pathloss_db: ArrayLike) -> Any:
    """Received power ``P_R = P_T / 10^(PL_a / 10)``, in dB units.

    Parameters
    ----------
    tx_power_dbm : array_like
        Transmit power ``P_T`` of the UAV [dBm].
    pathloss_db : array_like
        Mean pathloss ``PL_a`` [dB].

    Returns
    -------
    numpy.ndarray
        Received power ``P_T - PL_a`` [dBm].

    References
    ----------
    Eq. (6) of [1].
    """
    return _scalar_or_array(np.asarray(tx_power_dbm, dtype=float) - np.asarray(pathloss_db))


def snr_db(received_power_dbm: ArrayLike, noise_dbm: ArrayLike) -> Any:
    """Signal-to-noise ratio ``gamma = P_R / sigma^2``, in dB.

    Parameters
    ----------
    received_power_dbm : array_like
        Received power ``P_R`` [dBm].
    noise_dbm : array_like
        Noise power ``sigma^2`` over the subchannel [dBm].

    Returns
    -------
    numpy.ndarray
        SNR [dB].

    References
    ----------
    Section II-C of [1], the definition of ``gamma(t)`` after eq. (6).
    """
    return _scalar_or_array(np.asarray(received_power_dbm, dtype=float) - np.asarray(noise_dbm))


def rate_bps(snr_db: ArrayLike, bandwidth_hz: ArrayLike) -> Any:
    """Shannon rate ``R = W_B log2(1 + gamma)``.

    Parameters
    ----------
    snr_db : array_like
        SNR ``gamma`` [dB].
    bandwidth_hz : array_like
        Subchannel bandwidth ``W_B`` [Hz].

    Returns
    -------
    numpy.ndarray
        Rate [bit/s].

    Notes
    -----
    Evaluated as ``W_B log1p(gamma) / ln 2``, accurate at low SNR where
    ``1 + gamma`` rounds to 1.

    References
    ----------
    Eq. (7) of [1].
    """
    gamma = np.power(10.0, np.asarray(snr_db, dtype=float) / 10.0)
    return _scalar_or_array(np.asarray(bandwidth_hz, dtype=float) * np.log1p(gamma) / math.log(2))


def bits_per_slot(rate_bps: ArrayLike, slot_s: ArrayLike) -> Any:
    """Bits sent in one slot of length ``t_0`` at rate ``R``: ``R t_0``.

    Parameters
    ----------
    rate_bps : array_like
        Rate ``R(t)`` [bit/s].
    slot_s : array_like
        Slot length ``t_0`` [s].

    Returns
    -------
    numpy.ndarray
        Bits per slot [bit].

    References
    ----------
    Eq. (9) of [1] sums the rate over the slots of a transmission against
    the sensed data ``R_s omega t_0`` [bit]; slot ``t`` carries ``R(t) t_0``.
    """
    return _scalar_or_array(np.asarray(rate_bps, dtype=float) * np.asarray(slot_s, dtype=float))

"""Link budget of the UAV-BS uplink (Section II-C, eqs. (5)-(8)).

Ties a scenario's channel model (:mod:`aoi_des.channel`) to its BS and radio
settings: mean pathloss (dB average of LoS and NLoS, eq. (5)), received power
(eq. (6)), SNR, rate ``W log2(1 + SNR)`` (eq. (7)) and bits per slot.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

from aoi_des.model import channel as ch

if TYPE_CHECKING:
    from aoi_des.config.scenario import Scenario

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class LinkBudget:
    """Link budget at an array of UAV positions (all arrays of shape ``(...)``).

    Attributes
    ----------
    distance_m : UAV-antenna 3-D distance [m].
    elevation_deg : elevation angle of the UAV seen from the antenna [deg].
    los_probability : probability of a LoS link [-].
    pathloss_db : mean pathloss, eq. (5) [dB].
    snr_db : mean SNR [dB].
    rate_bps : rate at the mean SNR, eq. (7) [bit/s].
    """

    distance_m: FloatArray
    elevation_deg: FloatArray
    los_probability: FloatArray
    pathloss_db: FloatArray
    snr_db: FloatArray
    rate_bps: FloatArray


def snr_db_at(scenario: Scenario, uav_positions_m: ArrayLike) -> FloatArray:
    """Mean SNR [dB] at UAV positions of shape ``(..., 3)`` [m] (eqs. (5)-(6))."""
    pos = np.asarray(uav_positions_m, dtype=float)
    pl = scenario.channel_model.mean_pathloss_db(pos, scenario.bs_position_m)
    rx = ch.received_power_dbm(scenario.radio.tx_power_dbm, pl)
    return np.asarray(ch.snr_db(rx, scenario.radio.noise_dbm), dtype=float)


def bits_per_slot_at(scenario: Scenario, uav_positions_m: ArrayLike) -> FloatArray:
    """Bits sent in one slot [bit] at UAV positions, 0 where ``SNR < gamma_th`` (eqs. (7)-(8))."""
    snr = snr_db_at(scenario, uav_positions_m)
    rate = ch.rate_bps(snr, scenario.radio.bandwidth_hz)
    bits = np.asarray(ch.bits_per_slot(rate, scenario.timing.slot_s), dtype=float)
    return np.where(snr >= scenario.radio.snr_threshold_db, bits, 0.0)


def link_budget(scenario: Scenario, uav_positions_m: ArrayLike) -> LinkBudget:
    """Link budget of the scenario's channel at UAV positions.

    Parameters
    ----------
    scenario : Scenario
        Gives the channel model, the BS position and the radio settings.
    uav_positions_m : array_like, shape (..., 3)
        UAV positions [m]. Any position is accepted (this is a link
        computation, not a flight check); the flight envelope is enforced
        where flights are planned.

    Returns
    -------
    LinkBudget
        Arrays of shape ``(...)``.
    """
    pos = np.asarray(uav_positions_m, dtype=float)
    bs = scenario.bs_position_m
    model = scenario.channel_model
    pl = np.asarray(model.mean_pathloss_db(pos, bs), dtype=float)
    snr = np.asarray(ch.snr_db(ch.received_power_dbm(scenario.radio.tx_power_dbm, pl),
                               scenario.radio.noise_dbm), dtype=float)
    return LinkBudget(
        distance_m=np.asarray(ch.distance_m(pos, bs), dtype=float),
        elevation_deg=np.asarray(ch.elevation_deg(pos, bs), dtype=float),
        los_probability=np.asarray(model.los_probability(pos, bs), dtype=float),
        pathloss_db=pl,
        snr_db=snr,
        rate_bps=np.asarray(ch.rate_bps(snr, scenario.radio.bandwidth_hz), dtype=float),
    )


def best_snr_in_envelope(scenario: Scenario) -> tuple[float, FloatArray]:
    """Best mean SNR [dB] reachable in the flight envelope, and where [m].

    The mean SNR depends on the UAV position only through its horizontal
    distance ``r`` to the antenna and its height ``z``, so the search runs on
    an (r, z) grid over ``[0, r_max] x [h_min, h_max]``, ``r_max`` the
    farthest of the start and the tasks, keeping the minimum separation from
    the antenna, then refines around the best grid point.
    """
    bs = scenario.bs_position_m
    pts = np.vstack([scenario.task_positions_m[:, :2], np.asarray(scenario.uav.start_m)[None, :2]])
    r_max = float(np.max(np.linalg.norm(pts - bs[None, :2], axis=1))) + 1.0
    h0, h1 = scenario.uav.min_height_m, scenario.uav.max_height_m
    sep = scenario.bs.min_separation_m

    def grid(r_lo: float, r_hi: float, z_lo: float, z_hi: float, n: int) -> FloatArray:
        r = np.linspace(r_lo, r_hi, n)
        z = np.linspace(z_lo, z_hi, max(2, n // 2))
        rr, zz = np.meshgrid(r, z, indexing="ij")
        p = np.stack([bs[0] + rr, np.full_like(rr, bs[1]), zz], axis=-1).reshape(-1, 3)
        d = np.linalg.norm(p - bs, axis=1)
        return p[d >= sep - 1e-9]

    # Points on the separation sphere inside the envelope are candidates too.
    ang = np.linspace(-np.pi / 2, np.pi / 2, 721)
    sphere = np.stack([bs[0] + sep * np.cos(ang), np.full_like(ang, bs[1]),
                       bs[2] + sep * np.sin(ang)], axis=-1)
    sphere = sphere[(sphere[:, 2] >= h0) & (sphere[:, 2] <= h1)]
    cand = np.vstack([grid(0.0, r_max, h0, h1, 400), sphere])
    snr = snr_db_at(scenario, cand)
    i = int(np.argmax(snr))
    best_p, best = cand[i], float(snr[i])
    dr = r_max / 399 * 2
    dz = (h1 - h0) / 199 * 2 + 1e-9
    r0 = float(np.hypot(*(best_p[:2] - bs[:2])))
    fine = grid(max(0.0, r0 - dr), min(r_max, r0 + dr), max(h0, best_p[2] - dz),
                min(h1, best_p[2] + dz), 200)
    if len(fine):
        s2 = snr_db_at(scenario, fine)
        j = int(np.argmax(s2))
        if s2[j] > best:
            best, best_p = float(s2[j]), fine[j]
    return best, best_p

"""Write ``channel_reference.csv``: reference values of the channel models.

An independent re-derivation of the formulas of ``aoi_des/model/channel.py``
and ``aoi_des/model/tr36777.py``, written from the sources in plain ``math``
(one position at a time, the table rows as explicit if/else branches, the
elevation as ``asin`` like the paper) and sharing no code with the package.
``tests/model/test_channel.py`` reads the CSV and compares the package against it.

Sources
-------
* Al-Hourani model: Section II-C of Zhang et al., "Sensing and Communication
  Tradeoff Design for AoI Minimization in a Cellular Internet of UAVs";
  presets from Al-Hourani et al. (GLOBECOM 2014, IEEE WCL 2014).
* 3GPP TR 36.777 V15.0.0 Annex B, Table B-1 (LoS probability) and Table B-2
  (pathloss), aerial-UE rows.

Run from the repository root::

    python tests/data/make_channel_reference.py
"""

from __future__ import annotations

import csv
import math
from pathlib import Path

C = 299_792_458.0  # m/s

PRESETS = {  # a, b, eta_los_db, eta_nlos_db
    "suburban": (4.88, 0.43, 0.1, 21.0),
    "urban": (9.61, 0.16, 1.0, 20.0),
    "dense-urban": (12.08, 0.11, 1.6, 23.0),
    "highrise": (27.23, 0.08, 2.3, 34.0),
}

COLUMNS = [
    "model",
    "environment",
    "a",
    "b",
    "eta_los_db",
    "eta_nlos_db",
    "carrier_hz",
    "uav_x_m",
    "uav_y_m",
    "uav_z_m",
    "bs_x_m",
    "bs_y_m",
    "bs_z_m",
    "distance_m",
    "horizontal_distance_m",
    "elevation_deg",
    "los_probability",
    "pathloss_los_db",
    "pathloss_nlos_db",
    "mean_pathloss_db",
]


def geometry(uav, bs):
    dx, dy, dz = (u - b for u, b in zip(uav, bs, strict=True))
    d2 = math.sqrt(dx * dx + dy * dy)
    d3 = math.sqrt(dx * dx + dy * dy + dz * dz)
    phi = math.degrees(math.asin(dz / d3))  # paper: phi = sin^-1((z - H) / d)
    return d3, d2, phi


def al_hourani(uav, bs, f_hz, a, b, eta_los, eta_nlos):
    d, _, phi = geometry(uav, bs)
    p = 1.0 / (1.0 + a * math.exp(-b * (phi - a)))
    fspl = 20.0 * math.log10(4.0 * math.pi * d * f_hz / C)
    los = fspl + eta_los
    nlos = fspl + eta_nlos
    return p, los, nlos


def los_shape(d2, d1, p1):
    if d2 <= d1:
        return 1.0
    return d1 / d2 + math.exp(-d2 / p1) * (1.0 - d1 / d2)


def tr36777(variant, uav, bs, f_hz):
    d3, d2, _ = geometry(uav, bs)
    h = uav[2]
    fc = f_hz / 1e9
    lg = math.log10
    if variant == "uma-av":
        if h <= 100.0:
            p = los_shape(d2, max(460.0 * lg(h) - 700.0, 18.0), 4300.0 * lg(h) - 3800.0)
        else:
            p = 1.0
        los = 28.0 + 22.0 * lg(d3) + 20.0 * lg(fc)
        # The NLoS row stops at 100 m; above it the package evaluates the row
        # at 100 m (documented convention, irrelevant to the mean: P_LoS = 1).
        hn = min(h, 100.0)
        nlos = -17.5 + (46.0 - 7.0 * lg(hn)) * lg(d3) + 20.0 * lg(40.0 * math.pi * fc / 3.0)
    elif variant == "umi-av":
        p = los_shape(d2, max(294.05 * lg(h) - 432.94, 18.0), 233.98 * lg(h) - 0.95)
        free_space = 20.0 * lg(40.0 * math.pi * d3 * fc / 3.0)
        los = max(free_space, 30.9 + (22.25 - 0.5 * lg(h)) * lg(d3) + 20.0 * lg(fc))
        nlos = max(los, 32.4 + (43.2 - 7.6 * lg(h)) * lg(d3) + 20.0 * lg(fc))
    elif variant == "rma-av":
        if h <= 40.0:
            p = los_shape(
                d2, max(1350.8 * lg(h) - 1602.0, 18.0), max(15021.0 * lg(h) - 16053.0, 1000.0)
            )
        else:
            p = 1.0
        los = max(23.9 - 1.8 * lg(h), 20.0) * lg(d3) + 20.0 * lg(40.0 * math.pi * fc / 3.0)
        nlos = max(
            los, -12.0 + (35.0 - 5.3 * lg(h)) * lg(d3) + 20.0 * lg(40.0 * math.pi * fc / 3.0)
        )
    else:
        raise ValueError(variant)
    return p, los, nlos


# (environment, carrier, bs, uav positions)
AL_HOURANI_CASES = [
    (
        env,
        2e9,
        (0.0, 0.0, 0.0),
        [
            (100.0, 0.0, 50.0),
            (300.0, 0.0, 100.0),
            (30.0, 40.0, 120.0),
            (1000.0, -500.0, 60.0),
            (0.0, 0.0, 200.0),
        ],
    )
    for env in PRESETS
] + [
    # BS antenna on a mast: includes a UAV below the antenna (negative elevation).
    (
        "urban",
        2e9,
        (10.0, -20.0, 25.0),
        [(-200.0, 150.0, 10.0), (400.0, 300.0, 25.0), (50.0, 50.0, 300.0)],
    ),
    # custom parameters at another carrier
    ("custom", 2.4e9, (0.0, 0.0, 25.0), [(150.0, 0.0, 100.0), (2500.0, 1000.0, 80.0)]),
]
CUSTOM = (12.0, 0.135, 1.0, 20.0)

TR36777_CASES = [
    (
        "uma-av",
        2e9,
        (0.0, 0.0, 25.0),
        [
            (500.0, 0.0, 50.0),
            (50.0, 0.0, 30.0),
            (10.0, 0.0, 60.0),
            (2000.0, 1000.0, 80.0),
            (3000.0, 0.0, 150.0),
            (0.0, 3999.0, 299.0),
        ],
    ),
    ("uma-av", 0.7e9, (100.0, 100.0, 25.0), [(900.0, -300.0, 90.0), (1500.0, 100.0, 40.0)]),
    (
        "umi-av",
        2e9,
        (0.0, 0.0, 10.0),
        [(200.0, 0.0, 50.0), (1000.0, 0.0, 300.0), (10.0, 0.0, 25.0), (3000.0, 2000.0, 120.0)],
    ),
    # tall BS just below the UAV: short d_3D, where the free-space floor binds
    ("umi-av", 2e9, (0.0, 0.0, 280.0), [(10.0, 0.0, 300.0)]),
    ("umi-av", 0.7e9, (0.0, 0.0, 10.0), [(700.0, 700.0, 60.0)]),
    (
        "rma-av",
        2e9,
        (0.0, 0.0, 35.0),
        [
            (100.0, 0.0, 50.0),
            (5000.0, 0.0, 50.0),
            (500.0, 0.0, 20.0),
            (9000.0, 4000.0, 300.0),
            (300.0, 0.0, 35.0),
            (2000.0, 0.0, 15.0),
        ],
    ),
    ("rma-av", 0.7e9, (0.0, 0.0, 35.0), [(3000.0, 3000.0, 30.0)]),
]


def rows():
    for env, f, bs, uavs in AL_HOURANI_CASES:
        a, b, el, en = CUSTOM if env == "custom" else PRESETS[env]
        for uav in uavs:
            d3, d2, phi = geometry(uav, bs)
            p, los, nlos = al_hourani(uav, bs, f, a, b, el, en)
            yield [
                "al-hourani",
                env,
                a,
                b,
                el,
                en,
                f,
                *uav,
                *bs,
                d3,
                d2,
                phi,
                p,
                los,
                nlos,
                p * los + (1.0 - p) * nlos,
            ]
    for variant, f, bs, uavs in TR36777_CASES:
        for uav in uavs:
            d3, d2, phi = geometry(uav, bs)
            p, los, nlos = tr36777(variant, uav, bs, f)
            yield [
                f"3gpp-{variant}",
                "",
                "",
                "",
                "",
                "",
                f,
                *uav,
                *bs,
                d3,
                d2,
                phi,
                p,
                los,
                nlos,
                p * los + (1.0 - p) * nlos,
            ]


def fmt(v):
    return repr(v) if isinstance(v, float) else str(v)


def main() -> None:
    out = Path(__file__).with_name("channel_reference.csv")
    with out.open("w", newline="") as fh:
        w = csv.writer(fh, lineterminator="\n")
        w.writerow(COLUMNS)
        for r in rows():
            w.writerow([fmt(v) for v in r])
    print(f"wrote {out}")


if __name__ == "__main__":
    main()

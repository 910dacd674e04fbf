"""Resources of the stand-in FMU, laid out as in BOPTEST's ``wrapped.fmu``.

BOPTEST's FMU carries its test-case data in ``resources/``: CSV files with a ``time`` column
(seconds of the year) and columns named after its forecast points (BOPTEST's
``data/categories.json``), each point in exactly one file, in SI units (weather at the weather
bus, radiation included, so nothing is shifted when reading it), plus ``kpis.json``,
``days.json`` and ``config.json``. The data here are synthetic, deterministic and of the right
order of magnitude for Copenhagen, not a copy of BOPTEST's: a year at 900 s, weather from
smooth formulas (seasonal, daily and synoptic cycles, a cloud cover that dims a clear-sky
model), solar geometry as the Modelica weather reader computes it, the prices BOPTEST quotes for
this test case, round emission factors, a weekday occupancy schedule, BOPTEST's comfort bounds.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd

from cpbo_lite.config import DAY_S, DK1_PRICE_SHAPE_EUR_PER_KWH, T0_K, YEAR_S

STEP_S = 900
LAT, LON, TIME_ZONE_S = np.radians(55.63), np.radians(12.67), 3600.0
SIGMA = 5.670374419e-8  # W/(m2 K4)


def _sun(t: np.ndarray) -> dict[str, np.ndarray]:
    """Solar geometry at t [s of the year] (the Modelica Buildings weather reader's formulas)."""
    bt = np.radians(360.0 * ((t + DAY_S) / DAY_S - 81.0) / 364.0)
    eqn_tim = 60.0 * (9.87 * np.sin(2 * bt) - 7.53 * np.cos(bt) - 1.5 * np.sin(bt))
    sol_tim = t + eqn_tim + LON * 43200.0 / np.pi - TIME_ZONE_S
    hou = sol_tim * 2 * np.pi / DAY_S - np.pi
    dec = np.arcsin(-np.sin(np.radians(23.45)) * np.cos((t / DAY_S + 10.0) * 2 * np.pi / 365.25))
    zen = np.arccos(np.clip(np.cos(LAT) * np.cos(dec) * np.cos(hou) + np.sin(LAT) * np.sin(dec),
                            -1.0, 1.0))  # fmt: skip
    return {"solTim": sol_tim, "solHouAng": hou, "solDec": dec, "solZen": zen,
            "solAlt": np.pi / 2 - zen, "cloTim": t}  # fmt: skip


def weather(t: np.ndarray) -> pd.DataFrame:
    """Every weather point of BOPTEST's forecast at t [s], SI units (K, W/m2, rad, Pa, 1)."""
    day = t / DAY_S
    frac = day % 1.0
    sun = _sun(t)
    n_tot = np.clip(0.6 + 0.3 * np.sin(2 * np.pi * day / 3.7 + 1.0) * np.cos(2 * np.pi * day / 9.3)
                    + 0.1 * np.sin(2 * np.pi * day / 1.3), 0.0, 1.0)  # fmt: skip
    t_dry = (
        8.0
        - 7.5 * np.cos(2 * np.pi * (day - 20.0) / 365.0)
        + 3.0 * (1.0 - 0.5 * n_tot) * np.cos(2 * np.pi * (frac - 15.0 / 24.0))
        + 3.0 * np.sin(2 * np.pi * day / 6.3)
        + 1.5 * np.sin(2 * np.pi * day / 2.9 + 0.5)
    )
    rel_hum = np.clip(0.78 - 0.1 * np.cos(2 * np.pi * (frac - 3.0 / 24.0)) + 0.1 * n_tot, 0.3, 1.0)
    g = np.log(rel_hum) + 17.62 * t_dry / (243.12 + t_dry)  # Magnus form
    t_dew = 243.12 * g / (17.62 - g)
    t_wet = (t_dry * np.arctan(0.151977 * np.sqrt(100 * rel_hum + 8.313659))  # Stull (2011)
             + np.arctan(t_dry + 100 * rel_hum) - np.arctan(100 * rel_hum - 1.676331)
             + 0.00391838 * (100 * rel_hum) ** 1.5 * np.arctan(0.023101 * 100 * rel_hum)
             - 4.686035)  # fmt: skip
    n_opa = 0.8 * n_tot
    n10 = 10 * n_opa
    eps_sky = (0.787 + 0.764 * np.log((t_dew + T0_K) / T0_K)) * (
        1 + 0.0224 * n10 - 0.0035 * n10**2 + 0.00028 * n10**3
    )
    t_sky = (t_dry + T0_K) * eps_sky**0.25
    cz = np.cos(sun["solZen"])
    clear = np.where(cz > 0, 1098.0 * cz * np.exp(-0.057 / np.maximum(cz, 1e-3)), 0.0)  # Haurwitz
    ghi = clear * (1.0 - 0.75 * n_tot**3.4)  # Kasten and Czeplak
    dif = ghi * np.clip(0.2 + 0.75 * n_tot, 0.0, 1.0)
    dni = np.where(cz > 0.05, (ghi - dif) / np.maximum(cz, 0.05), 0.0)
    return pd.DataFrame(
        {
            "TDryBul": t_dry + T0_K, "TDewPoi": t_dew + T0_K, "TWetBul": t_wet + T0_K,
            "relHum": rel_hum, "pAtm": 101325.0 + 900.0 * np.sin(2 * np.pi * day / 5.1),
            "HGloHor": ghi, "HDifHor": dif, "HDirNor": dni, "HHorIR": SIGMA * t_sky**4,
            "TBlaSky": t_sky, "nTot": n_tot, "nOpa": n_opa, "ceiHei": 300.0 + 5000.0 * (1 - n_tot),
            "winSpe": np.maximum(0.0, 5.0 + 2.5 * np.sin(2 * np.pi * day / 4.3) + np.sin(2 * np.pi * frac)),
            "winDir": np.mod(3.9 + 1.2 * np.sin(2 * np.pi * day / 7.7), 2 * np.pi),
            "lat": np.full_like(t, LAT), "lon": np.full_like(t, LON), **sun,
        },
        index=pd.Index(t, name="time"),
    )  # fmt: skip


def _weekday_daytime(t: np.ndarray, start_h: float, end_h: float) -> np.ndarray:
    h = (t % DAY_S) / 3600.0
    return ((t // DAY_S) % 7 < 5) & (h >= start_h) & (h < end_h)


def tables(t: np.ndarray) -> dict[str, pd.DataFrame]:
    """The stand-in's CSV tables by file name (BOPTEST's file and column names)."""
    idx = pd.Index(t, name="time")
    hour = ((t % DAY_S) // 3600).astype(int)
    day_night = np.where((hour >= 7) & (hour < 22), 0.05253, 0.03857)
    occ = np.where(
        _weekday_daytime(t, 8.0, 17.0), 500.0, np.where(_weekday_daytime(t, 7.0, 19.0), 100.0, 4.0)
    )
    occupied = _weekday_daytime(t, 7.0, 19.0)
    one = np.ones_like(t)
    return {
        "weather.csv": weather(t),
        "prices.csv": pd.DataFrame({
            "PriceElectricPowerConstant": 0.04281 * one, "PriceElectricPowerDynamic": day_night,
            "PriceElectricPowerHighlyDynamic": np.asarray(DK1_PRICE_SHAPE_EUR_PER_KWH)[hour],
            "PriceDistrictHeatingPower": 0.0828 * one}, index=idx),
        "emissions.csv": pd.DataFrame({
            "EmissionsElectricPower": 0.209 * one, "EmissionsDistrictHeatingPower": 0.1163 * one,
            "EmissionsGasPower": 0.18 * one, "EmissionsBiomassPower": 0.0 * one,
            "EmissionsSolarThermalPower": 0.0 * one}, index=idx),
        "occupancy_internalgains.csv": pd.DataFrame({
            "InternalGainsRad[1]": 38.4 * occ, "Occupancy[1]": occ,
            "InternalGainsLat[1]": 19.2 * occ, "InternalGainsCon[1]": 38.4 * occ}, index=idx),
        "bounds.csv": pd.DataFrame({
            "LowerSetp[1]": np.where(occupied, 21.0, 15.0) + T0_K, "UpperSetp[1]": (26.0 + T0_K) * one,
            "UpperCO2[1]": 1000.0 * one}, index=idx),
    }  # fmt: skip


JSONS: dict[str, dict] = {
    "kpis.json": {"AirZoneTemperature[1]": ["reaTZon_y"], "DistrictHeatingPower": ["reaQHea_y"],
                  "ElectricPower": ["ahu_reaPFanExt_y", "ahu_reaPFanSup_y", "reaPPum_y"],
                  "CO2Concentration[1]": ["reaCO2Zon_y"]},
    "days.json": {"peak_heat_day": 42, "typical_heat_day": 308},
    "config.json": {"name": "singlezone_commercial_hydronic", "area": 8500.0, "start_time": 0.0,
                    "warmup_period": 0.0, "step": 3600.0},
}  # fmt: skip


def write_resources(folder: str | Path) -> list[Path]:
    """Write the resources (a year at 900 s, both ends included) into ``folder``; returns the
    files. The same call always writes the same bytes."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    t = np.arange(0, YEAR_S + 1, STEP_S, dtype=float)
    paths = []
    for name, df in tables(t).items():
        df.to_csv(folder / name, float_format="%.8g", lineterminator="\n")
        paths.append(folder / name)
    for name, obj in JSONS.items():
        (folder / name).write_text(json.dumps(obj, indent=1) + "\n")
        paths.append(folder / name)
    return paths

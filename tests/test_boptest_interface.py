"""Our FMU against BOPTEST's interface: every name of the contract with BOPTEST's causality, type
and unit (our additions may stay; the stand-in for BOPTEST's wrapped.fmu has exactly these),
the applied-signal outputs ``<name>_y``, the weather station, the forecast points in the
resources; and the contract check itself, on injected faults."""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from boptest_contract import (
    OVERRIDES,
    forecast_point_problems,
    load_forecast_points,
    load_variables,
    variable_mismatches,
)

from cpbo_lite import config
from cpbo_lite.building import Building
from cpbo_lite.emulator import build
from cpbo_lite.emulator import variables as V
from cpbo_lite.inputs import FORECAST_COLUMNS

DAY = config.DAY_S
K0 = config.T0_K


@pytest.fixture(params=["ours", "standin"])
def which(request: pytest.FixtureRequest) -> tuple[str, Path]:
    """Our emulator, or the stand-in for BOPTEST's wrapped.fmu (tests/standin_fmu/)."""
    name = "emulator_fmu" if request.param == "ours" else "standin_fmu"
    return request.param, request.getfixturevalue(name)


def test_fmu_has_every_name_of_boptest_interface(which, boptest_interface: Path) -> None:
    """Our emulator has every name of BOPTEST's interface (its additions may stay); the
    stand-in has exactly BOPTEST's interface."""
    kind, fmu = which
    expected = load_variables(boptest_interface)
    assert len(expected) == 18 + 9 + 38  # inputs and activations, their _y, measurements
    problems = variable_mismatches(fmu, expected, extras_allowed=kind == "ours")
    assert not problems, f"the FMU ({kind}) differs from BOPTEST's interface:\n" + "\n".join(
        problems
    )


def test_contract_check_names_every_mismatch(boptest_interface: Path, tmp_path: Path) -> None:
    """Faults injected into a model description each give one message naming the variable."""
    reals = [v for v in V.real_variables() if v.name != "oveValRad_y"]
    reals = [
        replace(v, unit="1") if v.name == "reaTZon_y"
        else replace(v, max=308.15) if v.name == "oveTZonSet_u"
        else v
        for v in reals
    ]  # fmt: skip
    bools = [
        V.Var(name="dbg_ovePum_activate", kind="bool_parameter") if v.name == "ovePum_activate"
        else v
        for v in V.bool_variables()
    ]  # fmt: skip
    xml = tmp_path / "modelDescription.xml"
    xml.write_text(build.model_description("{00000000-0000-0000-0000-000000000000}", reals, bools))
    problems = variable_mismatches(xml, load_variables(boptest_interface), extras_allowed=False)
    msgs = "\n".join(problems)
    assert "oveValRad_y: missing (get_inputs.json (oveValRad_u's applied signal)" in msgs
    assert "reaTZon_y: unit is '1', get_measurements.json says 'K'" in msgs
    assert "oveTZonSet_u: max is '308.15', get_inputs.json says 303.15" in msgs
    assert "ovePum_activate: missing" in msgs
    assert "reaEHea_y: not in BOPTEST's interface (output)" in msgs
    assert "par_hCon: not in BOPTEST's interface (parameter)" in msgs
    assert len([p for p in problems if "not in BOPTEST" not in p]) == 4


def test_resources_hold_forecast_points_in_boptest_units(which, boptest_interface: Path) -> None:
    """Forecast points are columns of the resources' CSV files, each in one file, in BOPTEST's
    units. The stand-in serves every point of BOPTEST's; ours those the pipeline reads and
    the weather file's (our resources carry the weather file's points, the heating price and
    the occupancy; BOPTEST's FMU also has the electricity prices, emissions, comfort bounds
    and the weather reader's derived points)."""
    kind, fmu = which
    points = load_forecast_points(boptest_interface)
    required = FORECAST_COLUMNS if kind == "ours" else points
    problems, absent = forecast_point_problems(fmu, points, required=required)
    assert not problems, "\n".join(problems)
    if kind == "standin":
        assert absent == []
    else:
        assert {"TDryBul", "HGloHor", "winDir", "HHorIR", "ceiHei", "Occupancy[1]"} <= (
            set(points) - set(absent)
        )


def _reset_curve_k(t_out_k: np.ndarray) -> np.ndarray:
    """Supply water setpoint [K] of the outdoor reset curve (emulator facts)."""
    return K0 + np.clip(55.0 + (t_out_k - K0 + 20.0) * (35.0 - 55.0) / 30.0, 35.0, 55.0)


def test_applied_signals_under_baseline_control(emulator_fmu: Path) -> None:
    with Building(emulator_fmu) as b:
        b.reset(35 * DAY)  # a Monday
        for _ in range(2 * 96):
            b.step()
        h = b.history.iloc[1:]
    hour = (h.index.to_numpy() % DAY) / 3600.0
    np.testing.assert_array_equal(h["oveTZonSet_y"], h["reaTZonSet_y"])
    assert np.allclose(h["oveTZonSet_y"][(hour > 6) & (hour < 18)], 22.0 + K0)
    assert np.allclose(h["oveTZonSet_y"][(hour > 20) | (hour < 2)], 19.0 + K0)
    np.testing.assert_allclose(h["dh_oveTSupSetHea_y"], _reset_curve_k(h["weaSta_reaWeaTDryBul_y"]))
    # the fans' speeds give the measured flows; the extract follows the supply
    np.testing.assert_allclose(
        h["ahu_reaFloSupAir_y"], np.maximum(0.0, 36.094 * h["ahu_oveFanSup_y"] - 5.611), atol=1e-9
    )
    np.testing.assert_allclose(
        h["ahu_reaFloExtAir_y"], np.maximum(0.0, 32.616 * h["ahu_oveFanRet_y"] - 2.093), atol=1e-9
    )
    np.testing.assert_allclose(h["ahu_reaFloExtAir_y"], h["ahu_reaFloSupAir_y"], atol=1e-9)
    assert (h["ahu_oveFanSup_y"] >= 0.3).all() and (h["ahu_oveFanSup_y"] > 0.31).any()
    assert (h["ovePum_y"] == 50000.0).all() and (h["oveCO2ZonSet_y"] == 970.0).all()
    assert np.allclose(h["oveTSupSetAir_y"], 20.0 + K0)
    np.testing.assert_array_equal(h["oveValCoi_y"], h["reaValCoi_y"])
    # the valve command of the PI, which the actuator follows with its 120 s lag
    cmd, pos = h["oveValRad_y"].to_numpy(), h["reaValRad_y"].to_numpy()
    assert cmd.min() >= 0.0 and cmd.max() <= 1.0 and cmd.max() > 0.5
    assert np.corrcoef(cmd, pos)[0, 1] > 0.99
    assert 0.0 < np.abs(cmd - pos).max() < 0.2


def test_applied_signals_report_the_overrides(emulator_fmu: Path) -> None:
    with Building(emulator_fmu) as b:
        b.reset(36 * DAY)
        for _ in range(8):
            out = b.step(OVERRIDES)
    for u, value in OVERRIDES.items():
        assert out[V.applied_name(u)] == pytest.approx(value, rel=1e-12), u
    assert out["reaValRad_y"] == pytest.approx(0.37, abs=1e-9)  # the actuator has arrived
    assert out["ahu_reaFloSupAir_y"] == pytest.approx(36.094 * 0.6 - 5.611)
    assert out["ahu_reaFloExtAir_y"] == pytest.approx(32.616 * 0.5 - 2.093)
    assert out["dh_reaTSupHyd_y"] <= 318.0 + 1e-9


def test_weather_station_outputs(emulator_fmu: Path) -> None:
    """The weaSta_* outputs: the resources' weather at the FMU's time, BOPTEST's units, and a
    sun consistent with the one the physics uses (solar altitude)."""
    with Building(emulator_fmu) as b:
        b.reset(35 * DAY)
        for _ in range(3 * 96):
            b.step()
        h = b.history
        wea = pd.read_csv(b.resources / "weather.csv").set_index("time")
    t = h.index.to_numpy()
    for col in ("TDryBul", "TDewPoi", "pAtm", "HHorIR", "nTot", "nOpa", "ceiHei", "winSpe",
                "winDir", "relHum"):  # fmt: skip
        ref = np.interp(t % config.YEAR_S, wea.index.to_numpy(), wea[col].to_numpy())
        np.testing.assert_allclose(h[f"weaSta_reaWea{col[0].upper()}{col[1:]}_y"], ref, rtol=1e-12)
    lat, lon = h["weaSta_reaWeaLat_y"], h["weaSta_reaWeaLon_y"]
    assert np.allclose(lat, math.radians(55.63)) and np.allclose(lon, math.radians(12.67))
    alt, zen = h["weaSta_reaWeaSolAlt_y"], h["weaSta_reaWeaSolZen_y"]
    dec, hou = h["weaSta_reaWeaSolDec_y"], h["weaSta_reaWeaSolHouAng_y"]
    np.testing.assert_allclose(alt + zen, math.pi / 2, atol=1e-12)
    np.testing.assert_allclose(
        np.sin(alt), np.sin(lat) * np.sin(dec) + np.cos(lat) * np.cos(dec) * np.cos(hou), atol=1e-9
    )
    np.testing.assert_array_equal(h["weaSta_reaWeaCloTim_y"], t % config.YEAR_S)
    # solar time = clock time + longitude correction to UTC+1 + equation of time (|.| < 17 min)
    lag = h["weaSta_reaWeaSolTim_y"] - t - (12.67 - 15.0) * 240.0
    assert (lag.abs() < 17 * 60).all()
    np.testing.assert_allclose(hou, 2 * np.pi * h["weaSta_reaWeaSolTim_y"] / DAY - np.pi)
    assert (dec.abs() < math.radians(23.5)).all()
    tdb, twb = h["weaSta_reaWeaTDryBul_y"], h["weaSta_reaWeaTWetBul_y"]
    assert (h["weaSta_reaWeaTDewPoi_y"] <= twb + 1e-6).all() and (twb <= tdb + 1e-9).all()
    assert (h["weaSta_reaWeaTBlaSky_y"] < tdb).all() and (
        h["weaSta_reaWeaTBlaSky_y"] > tdb - 40
    ).all()
    assert h["weaSta_reaWeaWinDir_y"].between(0.0, 2 * math.pi).all()

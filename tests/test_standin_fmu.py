"""The stand-in for BOPTEST's wrapped.fmu (``tests/standin_fmu/``): a valid FMI 2.0
co-simulation FMU (its interface and resources against BOPTEST's are checked in
``test_boptest_interface.py``), whose crude physics responds sanely, and whose ``<name>_y``
outputs report the signals applied."""

from __future__ import annotations

import hashlib
import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from boptest_contract import OVERRIDES
from fmpy import read_model_description
from fmpy.validation import validate_fmu

from cpbo_lite import config
from cpbo_lite.building import Building
from cpbo_lite.emulator.variables import applied_name
from cpbo_lite.inputs import heating_price

DAY = config.DAY_S
K0 = config.T0_K


def _sha256(p: Path) -> str:
    return hashlib.sha256(p.read_bytes()).hexdigest()


def test_standin_is_a_valid_fmi2_cosimulation_fmu(standin_fmu: Path) -> None:
    """fmpy's validation finds nothing wrong, and it is a co-simulation FMU named as BOPTEST's
    that saves its state (that it has exactly BOPTEST's interface, none of our emulator's
    additions, is checked in test_boptest_interface.py)."""
    assert validate_fmu(str(standin_fmu)) == []
    md = read_model_description(str(standin_fmu))
    assert md.fmiVersion == "2.0" and md.coSimulation.modelIdentifier == "wrapped"
    assert md.coSimulation.canGetAndSetFMUstate


def _day(b: Building, overrides: dict[str, float] | None = None) -> pd.DataFrame:
    n0 = len(b.history)
    for _ in range(96):
        b.step(overrides)
    return b.history.iloc[n0:]


def test_a_day_with_and_without_overrides(standin_fmu: Path) -> None:
    before = _sha256(standin_fmu)
    with Building(standin_fmu) as b:
        b.reset(36 * DAY)  # a Tuesday
        base = _day(b)
        over = _day(b, OVERRIDES)
        fc = b.forecast(4)
        now = b.history.iloc[-1]
    assert _sha256(standin_fmu) == before  # read, never written
    for h in (base, over):
        assert np.isfinite(h.drop(columns=list(OVERRIDES)).to_numpy()).all()
        assert h["reaTZon_y"].between(10 + K0, 30 + K0).all()
        assert h["reaCO2Zon_y"].between(400.0, 2000.0).all()
        assert (h["reaQHea_y"] >= 0).all() and (h["reaPPum_y"] > 0).all()
    # baseline: BOPTEST's setpoint schedule held within a kelvin or so while occupied
    hour = (base.index.to_numpy() % DAY) / 3600.0
    occupied = base["reaTZon_y"][(hour >= 9) & (hour < 19)] - K0
    assert occupied.mean() == pytest.approx(22.0, abs=1.0)
    assert 20e3 < base["reaQHea_y"].mean() < 340e3
    # overrides: the applied signals are the overrides, and the plant follows them
    for u, value in OVERRIDES.items():
        assert np.allclose(over[applied_name(u)].iloc[1:], value, rtol=1e-12), u
    assert np.allclose(over["ahu_reaFloSupAir_y"].iloc[1:], 36.1 * 0.6 - 5.6)
    assert np.allclose(over["ahu_reaFloExtAir_y"].iloc[1:], 32.6 * 0.5 - 2.1)
    assert np.allclose(over["dh_reaTSupHyd_y"].iloc[1:], 318.0)
    # the weather forecast comes from its resources: the outdoor temperature of the weather
    # station now; the price is the project's, not the 0.0828 EUR/kWh of its resources
    assert fc["TDryBul"].iloc[0] == pytest.approx(now["weaSta_reaWeaTDryBul_y"], rel=1e-9)
    np.testing.assert_array_equal(fc["PriceDistrictHeatingPower"], heating_price(fc.index))


def test_the_zone_warms_when_the_valve_opens(standin_fmu: Path) -> None:
    with Building(standin_fmu) as b:
        b.reset(40 * DAY, warmup_s=DAY)
        closed = _day(b, {"oveValRad_u": 0.0})
        st = b.get_state()
        opened = _day(b, {"oveValRad_u": 1.0})
        b.set_state(st)
        shut = _day(b, {"oveValRad_u": 0.0})
    tz_open, tz_shut = opened["reaTZon_y"].to_numpy(), shut["reaTZon_y"].to_numpy()
    assert closed["reaTZon_y"].iloc[-1] < closed["reaTZon_y"].iloc[0] - 1.0  # cools, valve shut
    assert tz_open[-1] > tz_open[0] + 2.0  # warms with the valve open
    assert (tz_open[1:] > tz_shut[1:]).all()
    assert opened["reaQHea_y"].mean() > shut["reaQHea_y"].mean() + 100e3  # the radiator's heat
    assert (opened["dh_reaTRetHyd_y"].iloc[1:] < opened["dh_reaTSupHyd_y"].iloc[1:]).all()


def test_applied_signals_follow_the_baseline_controllers(standin_fmu: Path) -> None:
    with Building(standin_fmu) as b:
        b.reset(35 * DAY)  # a Monday
        h = pd.concat([_day(b), _day(b)])
    t = h.index.to_numpy()
    hour, weekday = (t % DAY) / 3600.0, (t // DAY) % 7
    on = ((weekday == 0) & (hour >= 3) & (hour < 19)) | ((weekday == 1) & (hour >= 5) & (hour < 19))
    # evaluated at the start of the last internal minute of each step
    on_before = np.roll(on, 1)
    sure = on == on_before
    assert np.allclose(h["oveTZonSet_y"][sure], np.where(on, 22.0, 19.0)[sure] + K0)
    cmd = h["oveValRad_y"]
    assert cmd.between(0.0, 1.0).all() and cmd.max() == 1.0 and cmd.min() == 0.0
    below = (h["oveTZonSet_y"] - h["reaTZon_y"]) > 1.0
    assert (cmd[below] > 0.2).all()  # the PI opens the valve when the zone is cold
    assert h["ahu_oveFanSup_y"].between(0.3, 1.0).all()
    assert np.allclose(h["ahu_reaFloExtAir_y"], h["ahu_reaFloSupAir_y"], atol=1e-9)
    assert (h["ovePum_y"] == 50000.0).all() and (h["oveCO2ZonSet_y"] == 970.0).all()
    assert np.allclose(h["oveTSupSetAir_y"], 293.15)
    assert h["dh_oveTSupSetHea_y"].between(35 + K0, 55 + K0).all()
    assert h["oveValCoi_y"].between(0.0, 1.0).all()
    assert np.allclose(h["weaSta_reaWeaLat_y"], math.radians(55.63))


# --- an FMU that cannot save its state ------------------------------------------------------
def _without_state(fmu: Path, out: Path) -> Path:
    """A copy of ``fmu`` whose model description says it cannot save its state."""
    import zipfile

    with zipfile.ZipFile(fmu) as src, zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as dst:
        for item in src.infolist():
            data = src.read(item.filename)
            if item.filename == "modelDescription.xml":
                text = data.decode()
                assert 'canGetAndSetFMUstate="true"' in text
                data = text.replace('canGetAndSetFMUstate="true"',
                                    'canGetAndSetFMUstate="false"').encode()  # fmt: skip
            dst.writestr(item, data)
    return out


def test_an_fmu_without_state_is_said_so_and_the_mpc_week_still_runs(
    standin_fmu: Path, tmp_path: Path
) -> None:
    """Notebook 02's MPC week needs the state after the warm-up twice (MPC, then baseline):
    without ``canGetAndSetFMUstate`` the warm-up is replayed, with the same result."""
    from standin_building import standin_arx

    from cpbo_lite.building import FMUError, check_fmu
    from cpbo_lite.experiments import run_closed_loop

    plain = _without_state(standin_fmu, tmp_path / "nostate.fmu")
    info, info_plain = check_fmu(standin_fmu), check_fmu(plain)
    assert info.can_save_state and not info.can_serialize_state
    assert not info_plain.can_save_state and not info_plain.can_serialize_state
    assert any("canGetAndSetFMUstate is false" in line for line in info_plain.capabilities())
    assert not any("canGetAndSetFMUstate" in line for line in info.capabilities())
    before = _sha256(plain)
    model = standin_arx()
    runs = {}
    for name, path in (("saves", standin_fmu), ("replays", plain)):
        with Building(path) as b:
            if name == "replays":
                with pytest.raises(FMUError, match="cannot save its state"):
                    b.reset(36 * DAY)
                    b.get_state()
            runs[name] = run_closed_loop(b, model, (0.0990, 22.0), start_day=37, days=1,
                                         warmup_start_day=36)  # fmt: skip
    assert _sha256(plain) == before
    pd.testing.assert_frame_equal(runs["saves"].baseline, runs["replays"].baseline)
    for col in ("valve", "y_next_c", "q_mean_w"):
        np.testing.assert_array_equal(runs["saves"].mpc[col], runs["replays"].mpc[col])

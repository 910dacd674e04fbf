"""The Building wrapper: stepping, overrides, history, forecasts, state, errors."""

from __future__ import annotations

import gc
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from cpbo_lite import building, config, inputs
from cpbo_lite.building import (
    Building,
    FMUError,
    check_fmu,
    ensure_fmu,
    open_building,
)
from cpbo_lite.engine import excitation_policy, run_steps, total_energy_kwh
from cpbo_lite.excitation import ExcitationSettings
from cpbo_lite.inputs import FORECAST_COLUMNS

DAY = config.DAY_S


@pytest.fixture()
def bld(emulator_fmu: Path):
    with Building(emulator_fmu) as b:
        b.reset(35 * DAY, warmup_s=DAY)
        yield b


def test_reset_warmup_and_steps(bld: Building) -> None:
    assert bld.time == 36 * DAY
    for _ in range(4):
        out = bld.step()
    assert bld.time == 36 * DAY + 4 * 900
    h = bld.history
    assert list(h.index) == [36 * DAY + k * 900.0 for k in range(5)]
    assert h.index.name == "time"
    assert out["reaTZon_y"] == h["reaTZon_y"].iloc[-1]
    # BOPTEST units: kelvin and watts
    assert 285 < h["reaTZon_y"].min() and h["reaTZon_y"].max() < 300
    assert (h["reaQHea_y"] >= 0).all()


def test_a_steps_outputs_are_its_row_of_the_history(bld: Building) -> None:
    """What step() returns is the step's row of the history by output name, a mapping that
    later steps do not change."""
    first = bld.step({"oveValRad_u": 0.3})
    kept = dict(first)
    second = bld.step()
    h = bld.history
    assert list(first) == bld.outputs and len(first) == len(bld.outputs)
    for out, row in ((first, h.iloc[-2]), (second, h.iloc[-1])):
        assert {n: out[n] for n in bld.outputs} == {n: float(row[n]) for n in bld.outputs}
    assert dict(first) == kept and first != second
    assert "reaTZon_y" in first and "oveValRad_u" not in first
    assert first.get("oveValRad_u", -1.0) == -1.0 and first.get("reaTZon_y") == kept["reaTZon_y"]
    with pytest.raises(KeyError):
        first["oveValRad_u"]


def test_override_applies_for_one_step_and_is_recorded(bld: Building) -> None:
    bld.step({"oveValRad_u": 0.7})
    bld.step()
    h = bld.history
    # row at t holds what was applied from t on: the override in row 0, baseline (NaN) after
    assert h["oveValRad_u"].iloc[0] == 0.7
    assert np.isnan(h["oveValRad_u"].iloc[1])
    assert h["oveValRad_y"].iloc[1] == 0.7  # BOPTEST's applied signal: the override
    assert h["reaValRad_y"].iloc[1] == pytest.approx(0.7, abs=0.01)  # after 120 s lag
    # Tuesday 00:15, zone above the 19 C night setpoint: the baseline PI closes the valve
    assert h["oveValRad_y"].iloc[2] < 0.05 and h["reaValRad_y"].iloc[2] < 0.05


def test_reset_again_starts_afresh(bld: Building) -> None:
    first = bld.reset(40 * DAY)
    bld.step({"oveValRad_u": 1.0})
    again = bld.reset(40 * DAY)
    assert first == again
    assert len(bld.history) == 1
    assert again["reaTZon_y"] == pytest.approx(293.15)  # 20 C everywhere at the start


@pytest.mark.parametrize(
    ("overrides", "match"),
    [
        ({"oveFoo_u": 1.0}, "unknown input 'oveFoo_u'"),
        ({"oveValRad_activate": 1.0}, "unknown input 'oveValRad_activate'"),
        ({"oveValRad_u": 1.5}, r"oveValRad_u must be in \[0.0, 1.0\]"),
        ({"oveValRad_u": float("nan")}, "oveValRad_u must be in"),
        ({"oveTZonSet_u": 22.0}, r"oveTZonSet_u must be in \[283.15, 303.15\] K"),
        ({"ovePum_u": "high"}, "ovePum_u must be a number"),
    ],
)
def test_bad_overrides_raise_naming_variable_and_range(bld: Building, overrides, match) -> None:
    t = bld.time
    with pytest.raises(ValueError, match=match):
        bld.step(overrides)
    assert bld.time == t  # nothing was stepped


def test_times_outside_the_year_raise(emulator_fmu: Path) -> None:
    with Building(emulator_fmu) as b:
        with pytest.raises(ValueError, match="start_time_s must be in"):
            b.reset(-1.0)
        with pytest.raises(ValueError, match="start_time_s must be in"):
            b.reset(config.YEAR_S)
        with pytest.raises(ValueError, match="beyond the year"):
            b.reset(config.YEAR_S - DAY, warmup_s=2 * DAY)
        with pytest.raises(RuntimeError, match="reset"):
            b.step()
        b.reset(config.YEAR_S - 900)
        b.step()
        with pytest.raises(ValueError, match="beyond the year"):
            b.step()


def test_unknown_parameter_raises(emulator_fmu: Path) -> None:
    with pytest.raises(ValueError, match="'par_nope' is not a parameter"):
        Building(emulator_fmu, parameters={"par_nope": 1.0})


def test_forecast_matches_what_the_fmu_then_simulates(bld: Building) -> None:
    """The forecast is read from the FMU's own resources, so it equals the weather the FMU
    reports at those times, and the price equals the project's heating price."""
    n = 64
    fc = bld.forecast(n)
    assert list(fc.columns) == ["TDryBul", "HGloHor", "PriceDistrictHeatingPower"]
    assert list(fc.index) == [bld.time + 900.0 * k for k in range(n)]  # from now, as BOPTEST
    for _ in range(n):
        bld.step()
    h = bld.history.loc[fc.index]
    np.testing.assert_allclose(fc["TDryBul"], h["weaSta_reaWeaTDryBul_y"], rtol=0, atol=1e-9)
    np.testing.assert_allclose(fc["HGloHor"], h["weaSta_reaWeaHGloHor_y"], rtol=0, atol=1e-6)
    np.testing.assert_allclose(fc["PriceDistrictHeatingPower"], inputs.heating_price(fc.index),
                               rtol=0, atol=1e-6)  # fmt: skip
    assert fc["HGloHor"].max() > 50  # a daytime is in the 16 h window
    with pytest.raises(ValueError, match="n_steps"):
        bld.forecast(0)


def test_state_restore_cuts_history_and_repeats(bld: Building) -> None:
    bld.step()
    st = bld.get_state()
    n = len(bld.history)
    a = [bld.step({"oveValRad_u": 0.4})["reaTZon_y"] for _ in range(8)]
    bld.set_state(st)
    assert bld.time == st.time and len(bld.history) == n
    b = [bld.step({"oveValRad_u": 0.4})["reaTZon_y"] for _ in range(8)]
    assert a == b
    with pytest.raises(ValueError, match="get_state"):
        bld.set_state("not a state")


def test_close_and_context_manager(emulator_fmu: Path) -> None:
    with Building(emulator_fmu) as b:
        b.reset(50 * DAY)
        tmp = b.resources
        assert (tmp / "weather.csv").is_file()
    assert not tmp.exists()
    with pytest.raises(RuntimeError, match="closed"):
        b.reset(50 * DAY)
    b.close()  # idempotent


def test_default_builds_or_finds_our_fmu(emulator_fmu: Path) -> None:
    with Building() as b:
        assert b.path == emulator_fmu
        assert "oveValRad_u" in b.inputs and "reaTZon_y" in b.outputs


def test_cpbo_fmu_points_the_artifact_at_another_fmu(
    emulator_fmu: Path, tmp_path: Path, monkeypatch
) -> None:
    """``CPBO_FMU`` replaces our emulator everywhere the notebooks open the building (for
    BOPTEST's own wrapped.fmu, which has the same variable names)."""
    other = tmp_path / "wrapped.fmu"
    shutil.copy(emulator_fmu, other)
    before = other.read_bytes()
    monkeypatch.setenv("CPBO_FMU", str(other))
    assert config.fmu_path() == other
    with open_building("fmu") as b:
        assert Path(b.path) == other
    # our emulator is still built where it always is, never over the user's FMU
    assert config.emulator_fmu_path() == emulator_fmu
    assert ensure_fmu() == emulator_fmu and other.read_bytes() == before
    # a relative CPBO_FMU is relative to the repository root, not the working directory
    monkeypatch.setenv("CPBO_FMU", "data/some.fmu")
    monkeypatch.chdir(tmp_path)
    assert config.fmu_path() == config.repo_root() / "data" / "some.fmu"


def test_without_a_meter_the_energy_integrates_30_s_samples_within_1_pct(
    emulator_fmu: Path,
) -> None:
    """An FMU without an energy meter (BOPTEST's) gets its heat energy from reaQHea_y sampled
    every 30 s within each 900 s step, as BOPTEST's KPIs integrate it. On our FMU, over a week
    of bang-bang excitation (the valve jumps between 0 and 1), that agrees with our meter
    reaEHea_y within 1 %, where the end-of-step samples alone are off by several %."""
    weeks = {}
    for use_meter in (True, False):
        with Building(emulator_fmu, use_energy_meter=use_meter) as b:
            b.reset(35 * DAY, warmup_s=DAY)
            assert b.energy_source == ("reaEHea_y" if use_meter else "reaQHea_y every 30 s")
            weeks[use_meter] = run_steps(b, b.time, 7 * 96, excitation_policy(ExcitationSettings()))
    meter_kwh, sampled_kwh = (total_energy_kwh(weeks[m]) for m in (True, False))
    end_of_step_kwh = weeks[True]["reaQHea_y"].sum() * 900 / 3.6e6
    assert 10_000 < meter_kwh < 25_000
    assert sampled_kwh == pytest.approx(meter_kwh, rel=0.01)
    assert abs(end_of_step_kwh / meter_kwh - 1) > 0.03  # why the sampling is needed


def test_sampled_energy_follows_reset_and_state(emulator_fmu: Path) -> None:
    with Building(emulator_fmu, use_energy_meter=False) as b:
        b.reset(40 * DAY)
        assert b.heat_energy_j == 0.0
        b.step({"oveValRad_u": 1.0})
        e1 = b.heat_energy_j
        assert e1 > 0
        st = b.get_state()
        b.step({"oveValRad_u": 1.0})
        e2 = b.heat_energy_j
        b.set_state(st)
        assert b.heat_energy_j == e1
        b.step({"oveValRad_u": 1.0})
        assert b.heat_energy_j == e2
        b.reset(40 * DAY)
        assert b.heat_energy_j == 0.0


def _reference_forecast(b: Building, t: np.ndarray) -> dict[str, np.ndarray]:
    """The forecast at times ``t`` straight from the FMU's weather table (irradiation read
    1800 s late on our emulator), and the project's heating price, which is the price of every
    run whatever its FMU's resources say."""
    wea = pd.read_csv(b.resources / "weather.csv").set_index("time")
    tw = wea.index.to_numpy(float)
    return {
        "TDryBul": np.interp(np.mod(t, config.YEAR_S), tw, wea["TDryBul"].to_numpy(float)),
        "HGloHor": np.interp(np.mod(t + 1800.0, config.YEAR_S), tw,
                             wea["HGloHor"].to_numpy(float)),  # fmt: skip
        "PriceDistrictHeatingPower": inputs.heating_price(t),
    }


def test_forecast_arrays_equal_the_resource_tables(emulator_fmu: Path) -> None:
    """The forecast is exactly the interpolation of the FMU's resources, irradiation read
    1800 s late on our emulator, with the project's price (how windows are served on and off
    the step grid is tested in test_inputs.py)."""
    n, start_s = 65, 36 * DAY + 450.0
    with Building(emulator_fmu) as b:
        b.reset(start_s)
        fc = b.forecast_arrays(n)
        t = start_s + 900.0 * np.arange(n)
        np.testing.assert_array_equal(fc.time, t)
        ref = _reference_forecast(b, t)
        for c in FORECAST_COLUMNS:
            np.testing.assert_array_equal(fc[c], ref[c])
        pd.testing.assert_frame_equal(b.forecast(n), fc.to_frame())


def test_serialised_state_continues_exactly_in_another_instance(emulator_fmu: Path) -> None:
    """The bytes of serialize_state() put a fresh instance where the first one is: the same
    outputs now and the same trajectory under the same overrides."""
    valves = np.random.default_rng(1).uniform(size=48)
    with Building(emulator_fmu) as a, Building(emulator_fmu) as b:
        assert a.can_serialize_state
        a.reset(35 * DAY, warmup_s=DAY)
        for v in valves[:8]:
            a.step({"oveValRad_u": float(v)})
        data, t = a.serialize_state(), a.time
        out_b = b.deserialize_state(data, t)
        assert out_b == dict(a.history.iloc[-1][a.outputs])
        ya = [a.step({"oveValRad_u": float(v)})["reaTZon_y"] for v in valves[8:]]
        yb = [b.step({"oveValRad_u": float(v)})["reaTZon_y"] for v in valves[8:]]
        assert ya == yb and b.time == a.time
        assert len(b.history) == len(valves) - 8 + 1  # the history starts at the state
        with pytest.raises(ValueError, match="serialised state"):
            b.deserialize_state(data[:-1], t)  # truncated: the FMU rejects it


# --- nothing leaks: instances and extracted folders ---------------------------------------
@pytest.fixture()
def private_tmp(tmp_path: Path, monkeypatch) -> Path:
    """A temporary-files folder of this test's own (where Buildings extract their FMU)."""
    d = tmp_path / "tmp"
    d.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(d))
    return d


def extracted(folder: Path) -> list[Path]:
    """The Buildings' extracted FMU folders in ``folder``."""
    return sorted(folder.glob("cpbo_building_*"))


def test_a_failed_constructor_leaves_nothing(
    emulator_fmu: Path, private_tmp: Path, monkeypatch
) -> None:
    """An FMU whose instantiation fails is an FMUError naming the FMU and the cause; an
    interrupt is passed on as it is; either way no folder is left."""

    def fail(self, *a, **k):
        raise RuntimeError("instantiate failed")

    monkeypatch.setattr(building.FMU2Slave, "instantiate", fail)
    with pytest.raises(
        FMUError, match=rf"FMU {emulator_fmu}: cannot be instantiated \(instantiate failed"
    ):
        Building(emulator_fmu)
    assert extracted(private_tmp) == []
    with pytest.raises(FMUError, match="cannot be instantiated"):
        check_fmu(emulator_fmu, instantiate=True)
    assert extracted(private_tmp) == []

    def interrupted(self, *a, **k):
        raise KeyboardInterrupt

    monkeypatch.setattr(building.FMU2Slave, "instantiate", interrupted)
    with pytest.raises(KeyboardInterrupt):
        Building(emulator_fmu)
    assert extracted(private_tmp) == []


def test_a_failed_extraction_leaves_nothing(
    emulator_fmu: Path, private_tmp: Path, monkeypatch
) -> None:
    def extract(path, folder):
        (Path(folder) / "half").write_bytes(b"x")  # part of the FMU was written
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(building, "extract", extract)
    with pytest.raises(FMUError, match="No space left on device"):
        Building(emulator_fmu)
    assert extracted(private_tmp) == []


def test_a_checked_instantiation_leaves_nothing(emulator_fmu: Path, private_tmp: Path) -> None:
    assert check_fmu(emulator_fmu, instantiate=True).ours
    assert extracted(private_tmp) == []


def test_an_unclosed_building_is_cleaned_when_collected(
    emulator_fmu: Path, private_tmp: Path
) -> None:
    b = Building(emulator_fmu)
    b.reset(35 * DAY)
    assert len(extracted(private_tmp)) == 1
    del b
    gc.collect()
    assert extracted(private_tmp) == []


_LEAVE_OPEN = """
import sys, time
from cpbo_lite.building import Building
b = Building(sys.argv[1])
b.reset(35 * 86400)
print("ready", flush=True)
if sys.argv[2] == "wait":
    time.sleep(60)
"""


def test_an_unclosed_building_is_cleaned_at_exit(emulator_fmu: Path, tmp_path: Path) -> None:
    env = {**os.environ, "TMPDIR": str(tmp_path)}
    out = subprocess.run([sys.executable, "-c", _LEAVE_OPEN, str(emulator_fmu), "exit"],
                         env=env, capture_output=True, text=True, check=True)  # fmt: skip
    assert "ready" in out.stdout
    assert extracted(tmp_path) == []


def test_a_killed_process_s_folder_is_removed_later(
    emulator_fmu: Path, private_tmp: Path, monkeypatch
):
    """``kill -9`` leaves a 3.5 MB extracted FMU behind; the next Building removes it (but
    never the folder of a live one)."""
    env = {**os.environ, "TMPDIR": str(private_tmp)}
    proc = subprocess.Popen([sys.executable, "-c", _LEAVE_OPEN, str(emulator_fmu), "wait"],
                            env=env, stdout=subprocess.PIPE, text=True)  # fmt: skip
    try:
        assert proc.stdout.readline().strip() == "ready"
        (left,) = extracted(private_tmp)
        monkeypatch.setattr(building, "STALE_AFTER_S", 0.0)
        with Building(emulator_fmu) as b:  # its owner is alive: kept
            assert left in extracted(private_tmp) and b.resources.is_dir()
    finally:
        proc.kill()
        proc.wait()
    with Building(emulator_fmu) as b:
        assert extracted(private_tmp) == [b.resources.parent]


def test_a_live_building_of_this_process_is_kept(
    emulator_fmu: Path, private_tmp: Path, monkeypatch
) -> None:
    """A Building opened while another of the same process (and thread) is alive leaves the
    other's folder alone, however old it is."""
    monkeypatch.setattr(building, "STALE_AFTER_S", 0.0)
    with Building(emulator_fmu) as a, Building(emulator_fmu) as b:
        assert a.resources.is_dir() and b.resources.is_dir()
        assert len(extracted(private_tmp)) == 2


def test_the_daily_loop_closes_its_building(emulator_fmu: Path, private_tmp: Path) -> None:
    from cpbo_lite import tuning

    cfg = tuning.RunConfig(method="baseline", n_days=1, warmup_start_day=41,
                           fmu_path=str(emulator_fmu))  # fmt: skip
    assert len(tuning.simulate(cfg).days) == 1
    assert extracted(private_tmp) == []


def test_a_named_fmu_of_ours_built_from_other_inputs_is_refused_never_rebuilt(
    emulator_fmu: Path, weather_file: Path, tmp_path: Path, monkeypatch
) -> None:
    """CPBO_FMU naming a copy of our emulator while CPBO_WEATHER_FILE names another weather
    file than it was built from: run_fmu refuses it in one line saying what differs and how to
    rebuild, and leaves the file as it was; with the weather it was built from it is used."""
    from test_emulator import warmer_february_day

    from cpbo_lite.building import FMUError, run_fmu

    user = tmp_path / "mine.fmu"
    shutil.copy(emulator_fmu, user)
    before = user.read_bytes()
    monkeypatch.setenv("CPBO_FMU", str(user))
    assert run_fmu() == user
    warm = warmer_february_day(weather_file, tmp_path / "warm.mos")
    monkeypatch.setenv(config.ENV_WEATHER_FILE, str(warm))
    with pytest.warns(UserWarning), pytest.raises(FMUError) as e:
        run_fmu()
    msg = str(e.value)
    assert msg.startswith(f"FMU {user} (named by CPBO_FMU): built from a weather file with "
                          f"sha256 ") and f"not from {warm}" in msg and "\n" not in msg
    assert f"python -m cpbo_lite.emulator.build --out {user}" in msg
    assert user.read_bytes() == before

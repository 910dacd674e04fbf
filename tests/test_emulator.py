"""Our FMU: FMI validity, physics (energy balance, valve), numerics, robustness, memory safety."""

from __future__ import annotations

import math
import os
import subprocess
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from emulator_harness import build_harness
from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave
from fmpy.validation import validate_fmu

from cpbo_lite import config, inputs
from cpbo_lite.building import Building
from cpbo_lite.emulator import build

DAY = config.DAY_S
#: Constant weather, no sun, no occupants (test-only parameters of the FMU).
STEADY = {"dbg_constWea": True, "dbg_TDryBul": 273.15, "dbg_solSca": 0.0, "dbg_occSca": 0.0}


def test_the_fmus_occupants_are_boptests_measured_series(emulator_fmu: Path, occupancy_file: Path,
                                                         tmp_path: Path) -> None:  # fmt: skip
    """resources/occupancy.csv carries BOPTEST's series (peaks near 116 kW of gains on some
    weekdays, about 32 occupants at weekends), not one average weekday replayed."""
    extract(str(emulator_fmu), str(tmp_path / "x"))
    occ = pd.read_csv(tmp_path / "x" / "resources" / "occupancy.csv").set_index("time")
    ref = inputs.read_occupancy(occupancy_file)
    year = occ.loc[: config.YEAR_S]
    np.testing.assert_allclose(year.to_numpy(), ref.loc[year.index].to_numpy(), atol=1e-6)
    daily_peak = occ["Occupancy[1]"].loc[: config.YEAR_S - 1].groupby(
        (occ.loc[: config.YEAR_S - 1].index // DAY).astype(int)).max()  # fmt: skip
    weekdays = daily_peak[daily_peak.index % 7 < 5]
    assert weekdays.std() > 0.1 * weekdays.mean()  # the days differ: a measured series


def test_fmpy_validation_reports_no_problems(emulator_fmu: Path) -> None:
    """fmpy's validation finds nothing wrong and the FMU saves its state (the names, types,
    units and ranges of BOPTEST's interface are checked in test_boptest_interface.py)."""
    assert validate_fmu(str(emulator_fmu)) == []
    assert read_model_description(str(emulator_fmu)).coSimulation.canGetAndSetFMUstate


def _steady(fmu: Path, valve: float, days: int = 60) -> dict[str, float]:
    """Outputs after ``days`` at a fixed valve under constant weather (3600 s steps)."""
    with Building(fmu, parameters=STEADY, step_s=3600.0) as b:
        b.reset(35 * DAY)
        for _ in range(days * 24):
            out = b.step({"oveValRad_u": valve})
        return out


def test_energy_balance_at_steady_state(emulator_fmu: Path) -> None:
    out = _steady(emulator_fmu, 0.5)
    q, loss = out["reaQHea_y"], out["dbg_QLos_y"]
    # the plant's heat equals the modelled losses (envelope, infiltration, net ventilation,
    # pipes) once nothing is stored any more: 60 days is > 5 building time constants
    assert abs(q - loss) / q < 0.01, (q, loss)
    # and those losses match the facts' overall coefficients: windows (glazing + frame),
    # walls 0.23, roof 0.19, infiltration 1.27 kW/K to outdoors, 0.75 kW/K to 10 C ground,
    # the AHU's unrecovered share of ventilation, and pipe losses. The radiant share heats the
    # surfaces a little above the air, hence a 3 % band.
    tz, to = out["reaTZon_y"], 273.15
    ua_win = 1408 * (0.9 * 1.85 + 0.1 * 1.4)
    ua_out = ua_win + 230 + 190 + 1.26 * 1005
    v = out["ahu_reaFloSupAir_y"]
    vent = 1.2 * v * 1005 * (tz - out["ahu_reaTHeaRec_y"])
    expected = ua_out * (tz - to) + 750 * (tz - 283.15) + vent + out["reaQPip_y"]
    assert abs(q - expected) / q < 0.03, (q, expected)


def test_closed_valve_takes_radiator_power_to_zero(emulator_fmu: Path) -> None:
    with Building(emulator_fmu, parameters=STEADY) as b:
        b.reset(35 * DAY)
        for _ in range(96):
            b.step({"oveValRad_u": 1.0})
        q_open = b.history["reaQRad_y"].iloc[-1]
        for _ in range(96):
            out = b.step({"oveValRad_u": 0.0})
    assert q_open > 100e3
    assert out["reaValRad_y"] == 0.0
    # no water flows into the radiator loop, so the plant heats only the AHU coil ...
    assert out["reaQHea_y"] == pytest.approx(out["reaQCoi_y"], abs=1e-6)
    # ... and the stored heat of the radiator is gone after a day (< 0.2 % of nominal)
    assert out["reaQRad_y"] < 0.002 * 340e3


def test_more_valve_warmer_zone(emulator_fmu: Path) -> None:
    temps = [_steady(emulator_fmu, v, days=10)["reaTZon_y"] for v in (0.1, 0.3, 0.6, 1.0)]
    assert np.all(np.diff(temps) > 0.05), temps


def _run(fmu: Path, seed: int, days: float = 2.0) -> tuple[Building, object]:
    rng = np.random.default_rng(seed)
    b = Building(fmu)
    b.reset(40 * DAY, warmup_s=DAY)
    for _ in range(int(days * 96)):
        b.step({"oveValRad_u": float(rng.uniform())} if rng.uniform() < 0.7 else None)
    return b, b.history


def test_same_inputs_same_outputs_to_the_bit(emulator_fmu: Path) -> None:
    b1, h1 = _run(emulator_fmu, seed=3)
    b2, h2 = _run(emulator_fmu, seed=3)
    b1.close()
    b2.close()
    assert h1.equals(h2)
    assert np.array_equal(h1.to_numpy(), h2.to_numpy(), equal_nan=True)


def test_save_restore_reproduces_a_day_exactly(emulator_fmu: Path) -> None:
    rng = np.random.default_rng(7)
    valves = rng.uniform(size=96)
    with Building(emulator_fmu) as b:
        b.reset(42 * DAY, warmup_s=2 * DAY)
        st = b.get_state()
        runs = []
        for _ in range(2):
            b.set_state(st)
            for v in valves:
                b.step({"oveValRad_u": float(v)})
            runs.append(b.history)
    assert runs[0].equals(runs[1])
    assert len(runs[0]) == 97


@pytest.mark.parametrize("step_s", [30.0, 3600.0])
def test_any_communication_step_from_30_to_3600_s(emulator_fmu: Path, step_s: float) -> None:
    """Stable and consistent: a baseline day at 30 s or 3600 s steps matches 900 s steps
    (the internal step is at most 60 s in all cases; only the PI sampling differs)."""
    def day(step: float):
        with Building(emulator_fmu, step_s=step) as b:
            b.reset(36 * DAY)
            for _ in range(int(DAY / step)):
                b.step()
            h = b.history
        return h[np.isin(h.index, np.arange(36 * DAY, 37 * DAY + 1, 3600.0))]["reaTZon_y"]

    ref, got = day(900.0), day(step_s)
    assert np.all(np.isfinite(got))
    assert np.max(np.abs(ref.to_numpy() - got.to_numpy())) < 0.05


@pytest.fixture()
def raw(emulator_fmu: Path, tmp_path: Path):
    md = read_model_description(str(emulator_fmu))
    d = extract(str(emulator_fmu), str(tmp_path / "x"))
    s = FMU2Slave(guid=md.guid, unzipDirectory=d, modelIdentifier=md.coSimulation.modelIdentifier,
                  instanceName="raw")  # fmt: skip
    s.instantiate()
    s.setupExperiment(startTime=35 * DAY)
    s.enterInitializationMode()
    s.exitInitializationMode()
    yield s, {v.name: v.valueReference for v in md.modelVariables}
    s.terminate()
    s.freeInstance()


def test_nan_input_is_an_fmi_error_and_ignored(raw) -> None:
    s, vr = raw
    s.setReal([vr["oveValRad_u"]], [0.4])
    with pytest.raises(FMICallException):
        s.setReal([vr["oveValRad_u"]], [math.nan])
    assert s.getReal([vr["oveValRad_u"]]) == [0.4]
    s.doStep(35 * DAY, 900.0)
    assert math.isfinite(s.getReal([vr["reaTZon_y"]])[0])


def test_out_of_range_input_is_clamped_with_a_warning(raw) -> None:
    s, vr = raw
    s.setReal([vr["oveValRad_u"]], [7.0])  # fmi2Warning: fmpy does not raise
    assert s.getReal([vr["oveValRad_u"]]) == [1.0]
    s.setReal([vr["dh_oveTSupSetHea_u"]], [1e6])
    assert s.getReal([vr["dh_oveTSupSetHea_u"]]) == [333.15]  # BOPTEST's maximum
    s.setBoolean([vr["oveValRad_activate"], vr["dh_oveTSupSetHea_activate"]], [True, True])
    s.doStep(35 * DAY, 900.0)
    out = s.getReal([vr["reaValRad_y"], vr["dh_reaTSupHyd_y"]])
    assert out[0] == pytest.approx(1.0, abs=1e-2)  # after the 120 s actuator lag
    # at most the clamped 60 C setpoint, less where the 590 kW exchanger caps it when the full
    # flow comes back cold
    assert 313.15 < out[1] <= 333.15 + 1e-9


def test_bad_calls_are_fmi_errors(raw) -> None:
    s, vr = raw
    with pytest.raises(FMICallException):
        s.setReal([vr["reaTZon_y"]], [300.0])  # an output
    with pytest.raises(FMICallException):
        s.doStep(35 * DAY, -900.0)
    with pytest.raises(FMICallException):
        s.doStep(36 * DAY, 900.0)  # not the FMU's time
    with pytest.raises(FMICallException):
        s.setReal([vr["par_QRadNom"]], [1e5])  # parameter after initialisation
    s.doStep(35 * DAY, 900.0)


@pytest.mark.slow
def test_a_week_under_address_sanitizer_runs_clean(emulator_fmu: Path, tmp_path: Path) -> None:
    """The C harness (tests/emulator_harness.c) drives the FMI functions for a week under ASan
    + UBSan: bad inputs, state save/serialise/restore, reset; any memory error or leak fails
    the run."""
    try:
        exe = build_harness(tmp_path / "asan")
    except RuntimeError as e:
        pytest.skip(f"cannot build with -fsanitize=address here: {e}")
    res_dir = tmp_path / "x"
    extract(str(emulator_fmu), str(res_dir))
    env = {**os.environ, "ASAN_OPTIONS": "detect_leaks=1:abort_on_error=0:exitcode=23"}
    r = subprocess.run([str(exe), str(res_dir / "resources"), "7"], capture_output=True,
                       text=True, timeout=120, env=env)  # fmt: skip
    assert r.returncode == 0, r.stderr[-4000:]
    assert "7 days OK" in r.stdout


def test_build_is_skipped_when_nothing_changed(emulator_fmu: Path) -> None:
    mtime = emulator_fmu.stat().st_mtime_ns
    assert build.build_fmu(emulator_fmu) == emulator_fmu
    assert emulator_fmu.stat().st_mtime_ns == mtime
    assert build.stale(emulator_fmu) is None


def warmer_february_day(weather: Path, dest: Path, day: int = 40, kelvin: float = 3.0) -> Path:
    """A copy of the ``.mos`` weather file ``weather`` with the dry-bulb temperature of one
    February day (``day`` of the year) ``kelvin`` warmer."""
    out = []
    for line in weather.read_text(encoding="latin-1").splitlines(keepends=True):
        f = line.split("\t")
        if not line.startswith(("#", "double")) and len(f) > 2 \
                and day * DAY <= float(f[0]) < (day + 1) * DAY:  # fmt: skip
            f[1] = f"{float(f[1]) + kelvin:.1f}"
            line = "\t".join(f)
        out.append(line)
    dest.write_text("".join(out), encoding="latin-1")
    return dest


def copy_fmu(fmu: Path, folder: Path) -> Path:
    """A copy of our FMU and its stamp in ``folder`` (the stamp then describes the copy)."""
    folder.mkdir(parents=True, exist_ok=True)
    out = folder / fmu.name
    out.write_bytes(fmu.read_bytes())
    build.stamp_path(out).write_bytes(build.stamp_path(fmu).read_bytes())
    return out


def test_a_damaged_fmu_is_rebuilt_by_the_build_and_by_ensure_fmu(
    emulator_fmu: Path, tmp_path: Path, capsys
) -> None:
    """One flipped byte of the built FMU: the stamp (which covers the FMU's sha256) says so,
    and both the build's command line and ensure_fmu rebuild it, byte for byte as before."""
    from cpbo_lite.building import check_fmu, ensure_fmu
    from cpbo_lite.files import file_sha256

    fmu = copy_fmu(emulator_fmu, tmp_path)
    good = file_sha256(fmu)
    for heal in (lambda: build.main(["--out", str(fmu)]), lambda: ensure_fmu(fmu)):
        data = bytearray(fmu.read_bytes())
        data[len(data) // 2] ^= 0xFF
        fmu.write_bytes(bytes(data))
        assert "damaged" in build.stale(fmu)
        heal()
        assert file_sha256(fmu) == good and build.stale(fmu) is None
    assert capsys.readouterr().out.strip().endswith(": built")
    assert check_fmu(fmu).sha256 == good
    assert [p.name for p in tmp_path.iterdir() if ".tmp-" in p.name] == []  # written atomically


def test_a_changed_weather_file_rebuilds_the_fmu_and_is_recorded(
    emulator_fmu: Path, weather_file: Path, tmp_path: Path, monkeypatch
) -> None:
    """CPBO_WEATHER_FILE pointing at a copy with one February day 3 K warmer: the FMU is stale
    (built from another weather file), ensure_fmu rebuilds it from the new file, whose sha256
    the FMU then records and whose warmer day its resources hold."""
    from cpbo_lite.building import check_fmu, ensure_fmu
    from cpbo_lite.files import file_sha256

    fmu = copy_fmu(emulator_fmu, tmp_path / "fmu")
    warm = warmer_february_day(weather_file, tmp_path / "warm.mos")
    assert check_fmu(fmu).built_from["weather"]["sha256"] == file_sha256(weather_file)
    monkeypatch.setenv(config.ENV_WEATHER_FILE, str(warm))
    with pytest.warns(inputs.InputFileWarning):
        assert "another weather file" in build.stale(fmu)
        ensure_fmu(fmu)
    info = check_fmu(fmu)
    assert info.built_from["weather"] == {"sha256": file_sha256(warm), "pinned": False}
    assert info.sha256 != file_sha256(emulator_fmu) and build.stale(fmu) is None
    extract(str(fmu), str(tmp_path / "x"))
    extract(str(emulator_fmu), str(tmp_path / "y"))
    new, old = (pd.read_csv(tmp_path / d / "resources" / "weather.csv", index_col="time")
                ["TDryBul"] for d in ("x", "y"))  # fmt: skip
    noon = 40 * DAY + 12 * 3600
    assert new[noon] - old[noon] == pytest.approx(3.0)
    assert new[10 * DAY] == old[10 * DAY]


def test_a_missing_or_garbage_input_file_is_one_clear_error(
    emulator_fmu: Path, weather_file: Path, tmp_path: Path, monkeypatch, capsys
) -> None:
    """A missing CPBO_WEATHER_FILE and a garbage CPBO_OCCUPANCY_FILE are refused by
    ensure_fmu (the kind's error naming the variable or the file) and by the build's command
    line in one line, the FMU left as it was."""
    from cpbo_lite.building import ensure_fmu

    fmu = copy_fmu(emulator_fmu, tmp_path / "fmu")
    before = fmu.read_bytes()
    monkeypatch.setenv(config.ENV_WEATHER_FILE, str(tmp_path / "missing.mos"))
    with pytest.raises(inputs.WeatherFileError, match=r"CPBO_WEATHER_FILE=.*missing.mos does not"):
        ensure_fmu(fmu)
    monkeypatch.setenv(config.ENV_WEATHER_FILE, str(weather_file))
    garbage = tmp_path / "occupancy.csv"
    garbage.write_text("time,Occupancy[1]\n0,x\n")
    monkeypatch.setenv(config.ENV_OCCUPANCY_FILE, str(garbage))
    with pytest.warns(inputs.InputFileWarning), pytest.raises(inputs.OccupancyFileError,
                                                               match=str(garbage)):  # fmt: skip
        ensure_fmu(fmu)
    with pytest.warns(inputs.InputFileWarning):
        assert build.main(["--out", str(fmu)]) == 1
    err = capsys.readouterr().err.strip()
    assert err.startswith("[build] error: occupancy file") and "\n" not in err
    assert fmu.read_bytes() == before


def test_a_bad_weather_file_is_one_line_from_the_build_command(tmp_path, monkeypatch, capsys):
    bad = tmp_path / "weather.mos"
    bad.write_text("not a weather table\n")
    monkeypatch.setenv(config.ENV_WEATHER_FILE, str(bad))
    with pytest.warns(inputs.InputFileWarning):
        assert build.main(["--out", str(tmp_path / "x.fmu")]) == 1
    err = capsys.readouterr().err.strip()
    assert err.startswith("[build] error: ") and str(bad) in err and "\n" not in err, err
    assert not (tmp_path / "x.fmu").exists()


def test_a_failed_download_is_one_line_saying_how_to_provide_the_file(tmp_path, monkeypatch,
                                                                     capsys):  # fmt: skip
    """No CPBO_WEATHER_FILE, nothing cached and no network: one line naming the variable."""
    monkeypatch.delenv(config.ENV_WEATHER_FILE, raising=False)
    monkeypatch.setenv(config.ENV_DATA_DIR, str(tmp_path / "data"))

    def offline(*args, **kwargs):
        raise OSError("Network is unreachable")

    monkeypatch.setattr(inputs.urllib.request, "urlopen", offline)
    assert build.main(["--out", str(tmp_path / "x.fmu")]) == 1
    err = capsys.readouterr().err.strip()
    assert err.startswith("[build] error: could not download the weather file") and "\n" not in err
    assert f"{config.ENV_WEATHER_FILE}=" in err
